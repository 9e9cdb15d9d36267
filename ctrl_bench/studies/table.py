"""A structured table: a header, rows of cells (text with flags: bold, a thesis's value), a
caption and notes. Markdown, LaTeX, CSV and HTML are renderings of it (:func:`markdown`,
:func:`latex`, :func:`csv`, :func:`html`); a study's table function returns a
:class:`StudyTable`, the tables it shows and its tidy data, both structured.

The cell texts are the same in every rendering: Markdown adds ``**..**`` around a bold cell,
LaTeX escapes its special characters and adds ``\\textbf{..}``, HTML escapes and adds ``<b>``,
CSV writes the texts alone.
"""

from __future__ import annotations

import csv as _csv
import html as _html
import io
from dataclasses import dataclass, field

import pandas as pd

FORMATS = ("md", "tex", "csv")  # what ``ctrl-bench table --format`` writes


@dataclass(frozen=True)
class Cell:
    """One cell of a table (or of its header).

    :param text: what it says, the same in every rendering
    :param bold: a significant difference (Welch's test against the baseline row)
    :param thesis: a value printed in the thesis, beside ours (or the header of such a column)
    """

    text: str
    bold: bool = False
    thesis: bool = False


def _cells(values) -> tuple[Cell, ...]:
    return tuple(v if isinstance(v, Cell) else Cell(str(v)) for v in values)


@dataclass(frozen=True)
class Table:
    """A table: its header, its rows, the caption under it and notes after the caption.

    :param header: the column titles (strings are taken as plain cells)
    :param rows: the rows, each as many cells as the header (strings are taken as plain cells)
    :param caption: one line that says what the table holds; empty: none
    :param notes: further lines after the caption (the claims a table tests, ...)
    :param heading: a heading above the table (a Markdown ``##`` line, an HTML ``<h4>``);
        empty: none
    """

    header: tuple[Cell, ...]
    rows: tuple[tuple[Cell, ...], ...] = ()
    caption: str = ""
    notes: tuple[str, ...] = ()
    heading: str = ""

    def __post_init__(self):
        # frozen: normalise through object.__setattr__, so that builders may pass plain lists
        object.__setattr__(self, "header", _cells(self.header))
        object.__setattr__(self, "rows", tuple(_cells(r) for r in self.rows))
        object.__setattr__(self, "notes", tuple(self.notes))
        for i, row in enumerate(self.rows):
            if len(row) != len(self.header):
                raise ValueError(f"row {i} has {len(row)} cells, the header {len(self.header)}")

    @classmethod
    def from_frame(cls, frame: pd.DataFrame, float_format: str | None = None) -> Table:
        """A data frame as a table of its columns, each cell the text pandas writes for it in
        a CSV (``DataFrame.to_csv(index=False, float_format=...)``): so the tidy CSV of a study
        is, byte for byte, the one pandas writes, and the HTML page shows the same texts."""
        text = frame.to_csv(index=False, float_format=float_format)
        records = list(_csv.reader(io.StringIO(text)))
        if not records:
            return cls(())
        return cls(tuple(records[0]), tuple(tuple(r) for r in records[1:]))

    def texts(self) -> list[list[str]]:
        """The header's and the rows' cell texts, as lists (the header first)."""
        return [[c.text for c in self.header], *([c.text for c in r] for r in self.rows)]


@dataclass(frozen=True)
class StudyTable:
    """What a study's table function returns.

    :param tables: the tables a reader sees (Markdown, LaTeX, HTML), in order
    :param tidy: the tidy data, every column (what ``--format csv`` writes and the report's
        tidy tables hold)
    :param title: a line above the tables, where the study's title depends on its runs
        (the study table of any env names its env and baseline); empty: none
    :param frame: the tidy data as a data frame (for callers that compute with it)
    :param intro: a paragraph between the title and the tables (what the cells are); empty:
        none
    """

    tables: tuple[Table, ...]
    tidy: Table
    title: str = ""
    frame: pd.DataFrame | None = field(default=None, compare=False, repr=False)
    intro: str = ""

    def render(self, fmt: str) -> str:
        """The study's output as ``md`` (its title, then its tables one after the other), ``tex``
        (the title as a comment, then the tabulars) or ``csv`` (the tidy data)."""
        if fmt == "csv":
            return csv(self.tidy)
        if fmt == "md":
            head = "".join(f"{line}\n\n" for line in (self.title, self.intro) if line)
            return head + "\n".join(markdown(t) for t in self.tables)
        if fmt == "tex":
            head = "".join(f"% {line}\n" for line in (self.title, self.intro) if line)
            return head + "\n".join(latex(t) for t in self.tables)
        raise ValueError(f"format {fmt!r}: one of {', '.join(FORMATS)}")


# --- Markdown ------------------------------------------------------------------------------


def _md(cell: Cell) -> str:
    return f"**{cell.text}**" if cell.bold else cell.text


def markdown(table: Table) -> str:
    """A pipe table, then (after a blank line) its caption and notes, one a line."""
    n = len(table.header)
    out = [f"## {table.heading}", ""] if table.heading else []
    out += [f"| {' | '.join(_md(c) for c in table.header)} |", "|" + "|".join(["---"] * n) + "|"]
    out += [f"| {' | '.join(_md(c) for c in r)} |" for r in table.rows]
    after = [line for line in (table.caption, *table.notes) if line]
    if after:
        out += ["", *after]
    return "\n".join(out) + "\n"


# --- LaTeX ---------------------------------------------------------------------------------

TEX = {"%": r"\%", "_": r"\_", "^": r"\^{}", ">": "$>$", "<": "$<$", "Δ": r"$\Delta$",
       "ω": r"$\omega$", "≥": r"$\geq$", "#": r"\#", "&": r"\&", "±": r"$\pm$"}  # fmt: skip


def tex_escape(text: str) -> str:
    """A cell's text for LaTeX: its special characters escaped."""
    return "".join(TEX.get(ch, ch) for ch in text)


def _tex(cell: Cell) -> str:
    text = tex_escape(cell.text)
    return rf"\textbf{{{text}}}" if cell.bold else text


def latex(table: Table) -> str:
    """A tabular, its caption (and notes) as comments: the caption above, the notes below."""
    header = [_tex(c) for c in table.header]
    cols = "l" + "c" * (len(header) - 1)
    body = "\n".join(" & ".join(_tex(c) for c in r) + r" \\" for r in table.rows)
    head = " & ".join(header) + r" \\"
    caption = "".join(
        f"% {line.replace(chr(10), ' ')}\n" for line in (table.heading, table.caption) if line
    )
    notes = "".join(f"% {n}\n" for n in table.notes)
    return (
        f"{caption}\\begin{{tabular}}{{{cols}}}\n\\hline\n{head}\n\\hline\n{body}\n"
        f"\\hline\n\\end{{tabular}}\n{notes}"
    )


# --- CSV -----------------------------------------------------------------------------------


def csv(table: Table) -> str:
    """The header and the rows' texts as CSV: quoted only where needed, one ``\\n`` a line (the
    dialect pandas writes)."""
    buf = io.StringIO()
    writer = _csv.writer(buf, lineterminator="\n")
    if table.header:
        writer.writerow([c.text for c in table.header])
    writer.writerows([c.text for c in r] for r in table.rows)
    return buf.getvalue()


# --- HTML ----------------------------------------------------------------------------------


def _esc(text) -> str:
    return _html.escape(str(text), quote=True)


def _html_cell(cell: Cell, tag: str) -> str:
    mark = ' class="thesis"' if cell.thesis else ""
    text = f"<b>{_esc(cell.text)}</b>" if cell.bold else _esc(cell.text)
    return f"<{tag}{mark}>{text}</{tag}>"


def html(
    table: Table, css: str = "md", attrs: dict[str, str] | None = None, wrap: str | None = None
) -> str:
    """A ``<table class=css>`` (with ``attrs``), a thesis's values marked ``class="thesis"``,
    bold cells in ``<b>``, inside a ``<div class=wrap>`` where ``wrap`` is given; its caption
    and notes follow as ``<p class="caption">``."""
    attr = f' class="{_esc(css)}"' + "".join(f' {k}="{_esc(v)}"' for k, v in (attrs or {}).items())
    if not table.header and not table.rows:
        out = f"<table{attr}></table>"
    else:
        head = "".join(_html_cell(c, "th") for c in table.header)
        rows = "\n".join(
            "<tr>" + "".join(_html_cell(c, "td") for c in r) + "</tr>" for r in table.rows
        )
        out = f"<table{attr}>\n<thead><tr>{head}</tr></thead>\n<tbody>\n{rows}\n</tbody></table>"
    if wrap is not None:
        out = f'<div class="{_esc(wrap)}">{out}</div>'
    if table.heading:
        out = f"<h4>{_esc(table.heading)}</h4>\n{out}"
    lines = [line for line in (table.caption, *table.notes) if line]
    return "\n".join([out, *(f'<p class="caption">{_esc(line)}</p>' for line in lines)])
