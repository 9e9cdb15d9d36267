"""One self-contained HTML page of a study: every table and figure its runs support, and each
row's provenance and config.

:func:`build` reads the run directories under a folder and returns the page: a section per
declared study (:mod:`ctrl_bench.studies.registry`) whose runs are there, in the registry's
order (the thesis tables with the thesis's values beside, the claims of the mpQL and herding
studies, Table 6.2), then a study table per env for the runs no other study reads; each
table's tidy data (its CSV, every column) under it; the study's figures drawn from those
runs, embedded as PNG; and per row where each run came from (``run.json``) and its
``config.yaml``. Every table is rendered from its structured form
(:mod:`ctrl_bench.studies.table`). Nothing outside the page is referenced, and nothing in it
changes from one build to the next unless the runs do (no clock time, no paths but the ones
given and the runs' own). :func:`write` writes it atomically.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path

from ctrl_bench import __version__, plots
from ctrl_bench.agents import catalog
from ctrl_bench.io import atomic_write
from ctrl_bench.results import (
    Run,
    SampleRun,
    TableError,
    find_runs,
    find_sample_runs,
    row_key,
    row_label,
    row_order,
)
from ctrl_bench.run.rundir import MISSING, differences, strictly_same
from ctrl_bench.studies import registry
from ctrl_bench.studies import table as structured
from ctrl_bench.studies.base import Found, Options, Study
from ctrl_bench.studies.table import StudyTable

OPTIONS = Options(paper=True, stats="full")  # every table with the thesis's values beside
STYLE = """
body { font: 14px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; color: #222;
       max-width: 1300px; margin: 1.5em auto; padding: 0 1.5em; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.3em; border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 2em; }
h3 { font-size: 1.1em; margin-top: 1.5em; }
h4 { font-size: 1em; margin: 1.2em 0 0.3em; }
code, pre { font: 12px/1.4 ui-monospace, "SF Mono", Menlo, Consolas, monospace; }
pre { background: #f6f6f6; padding: 0.6em; overflow-x: auto; }
.meta { color: #555; margin-top: 0; }
.scroll { overflow-x: auto; margin: 0.5em 0; }
table { border-collapse: collapse; font-size: 13px; }
th, td { border: 1px solid #ccc; padding: 2px 7px; text-align: left; vertical-align: top; }
th { background: #f0f0f0; }
table.md td { white-space: nowrap; }
table.md th { min-width: 4em; }
table.md .thesis { color: #666; background: #fafafa; }
table.md th.thesis { background: #f3f3f3; }
table.tidy { font-size: 11px; }
table.tidy td { white-space: nowrap; }
table.prov th { width: 9em; font-weight: normal; color: #555; }
p.caption { font-size: 12.5px; color: #444; max-width: 75em; }
p.note, p.none { color: #8a4b00; }
p.diff { margin: 0.2em 0; }
summary { cursor: pointer; color: #1a4f8a; margin: 0.4em 0; }
.figures { display: grid; grid-template-columns: repeat(auto-fill, minmax(560px, 1fr));
           gap: 1em; margin: 1em 0; }
figure { margin: 0; }
figure.wide { grid-column: 1 / -1; }
figure img { width: 100%; max-width: 840px; border: 1px solid #ddd; }
figure.wide img { max-width: 100%; }
.run { margin: 0.5em 0 1em 1em; }
nav ul { columns: 2; }
"""


@dataclass
class Section:
    """One table of the page: its structured tables and tidy data, its figures, or why it is
    missing."""

    key: str  # the data-table name: "5.1", "mpql", "study:CartPole-v1"
    title: str
    table: StudyTable | None = None
    figures: list[tuple[str, bytes]] = field(default_factory=list)  # (caption, PNG)
    notes: list[str] = field(default_factory=list)  # figures not drawn, and why
    error: str | None = None  # the table could not be built: why


# --- reading the study ---------------------------------------------------------------------


def load_study(root: Path) -> tuple[list[Run], list[SampleRun]]:
    """Every run under ``root``: those with episodes (:func:`results.load_run`, checked) and the
    epidemic's Monte Carlo runs (``samples.csv``). A damaged run is a TableError naming it."""
    root = Path(root)
    if not root.is_dir():
        raise TableError(f"{root}: no such directory")
    samples = find_sample_runs(root)
    runs = find_runs(root)
    if not runs and not samples:
        raise TableError(f"{root}: no runs (no run folder with a config.yaml under it)")
    return runs, samples


def _env_of(run: Run) -> tuple[str, str | None]:
    env = run.config["env"]
    return env["name"], env.get("id")


# --- the sections --------------------------------------------------------------------------


def _add_figures(
    section: Section, study: Study, found: Found, drawn: set[str] | None = None
) -> None:
    """Draw the study's figures from the runs in ``found`` (each once on the page where
    ``drawn`` is given; a figure that needs no runs is not of them: left out)."""
    for fig in study.figures:
        if fig.reads == "nothing" or (drawn is not None and fig.key in drawn):
            continue
        if drawn is not None:
            drawn.add(fig.key)
        # the study table of any env's figure: its legend beside the axes, off the curves (the
        # thesis's figures are drawn as they are under results/, their legends inside)
        legend = "beside" if study.leftover else "inside"
        try:
            png = plots.png(fig, found, legend=legend)
            section.figures.append((fig.caption or f"Figure {fig.key}", png))
        except TableError as e:
            section.notes.append(f"Figure {fig.key} not drawn: {e}")


def _section(study: Study, found: Found, runs: list, key: str, title: str) -> Section:
    section = Section(key, title)
    try:
        section.table = study.build(found, OPTIONS, runs)
    except TableError as e:  # its errors name the runs where they are
        section.error = str(e)
    return section


def sections(root: Path, runs: list[Run], samples: list[SampleRun]) -> list[Section]:
    """The tables the runs support, in the registry's order (thesis Tables 5.1-5.10, the mpQL
    and herding claims, Table 6.2), then, per study that takes the runs none of those read (the
    study table of any env), one section per env of those runs."""
    root = Path(root)
    found = Found(root, runs, samples)
    out, read, drawn = [], set(), set()
    studies = registry.studies()
    for study in studies:
        if study.leftover:
            continue
        mine = study.select(found)
        if not mine:
            continue
        read.update(r.path for r in mine)
        section = _section(study, found, mine, study.key, study.title)
        if section.error is None:
            _add_figures(section, study, found, drawn)
        out.append(section)
    envs: dict = {}
    for run in runs:
        if run.path not in read:
            envs.setdefault(_env_of(run), []).append(run)
    for study in (s for s in studies if s.leftover):
        for env in sorted(envs, key=lambda e: (e[0], e[1] or "")):
            label = env[1] if env[1] is not None else env[0]
            group = Found(root, envs[env], [])
            key, title = f"{study.key}:{label}", f"{study.title}: {label}"
            section = _section(study, group, envs[env], key, title)
            if section.error is None:
                section.title = section.table.title or section.title
                _add_figures(section, study, group)  # each env's own figures
            out.append(section)
    return out


# --- HTML ----------------------------------------------------------------------------------


def _esc(text) -> str:
    return html.escape(str(text), quote=True)


def _anchor(key: str) -> str:
    return "t-" + re.sub(r"[^A-Za-z0-9_.-]", "-", key)


def _png(data: bytes, alt: str) -> str:
    b64 = base64.b64encode(data).decode("ascii")
    return f'<img alt="{_esc(alt)}" src="data:image/png;base64,{b64}">'


def _png_width(data: bytes) -> int:
    """The width in pixels a PNG's header gives (0 if it is no PNG)."""
    if data[:8] != b"\x89PNG\r\n\x1a\n" or len(data) < 24:
        return 0
    return int.from_bytes(data[16:20], "big")


# what a metric's name means, on the page only: a tooltip on its column header and a line
# under each table that shows it (the Markdown, LaTeX and CSV tables are unchanged)
GLOSSARY = {
    "J^pi_g": "the return of the greedy policy evaluated after training (a rollout of the "
    "learned policy with no exploratory and no tutor action): the control metric",
}


def _explained_html(table: structured.Table) -> str:
    """A shown table as HTML, each header cell of a :data:`GLOSSARY` metric with its meaning
    as a tooltip (``title``), and a line under the table for each such metric it shows (in
    its header or its cells)."""
    texts = {c.text for row in (table.header, *table.rows) for c in row}
    used = [m for m in GLOSSARY if any(t == m or t.startswith(f"{m} ") for t in texts)]
    if used:
        lines = tuple(f"{m}: {GLOSSARY[m]}." for m in used)
        table = dataclasses.replace(table, notes=(*table.notes, *lines))
    out = structured.html(table, wrap="scroll")
    for m in used:
        pattern = rf'<th( class="thesis")?>({re.escape(_esc(m))}(?: [^<]*)?)</th>'
        title = f' title="{_esc(f"{m}: {GLOSSARY[m]}")}">'
        out = re.sub(pattern, lambda g, t=title: f"<th{g[1] or ''}{t}{g[2]}</th>", out)
    return out


def _section_html(s: Section) -> str:
    parts = [f'<section id="{_anchor(s.key)}">', f"<h2>{_esc(s.title)}</h2>"]
    if s.error is not None:
        parts.append(f'<p class="note">Not built: {_esc(s.error)}</p>')
        return "\n".join([*parts, "</section>"])
    if s.table.intro:
        parts.append(f"<p>{_esc(s.table.intro)}</p>")
    parts += [_explained_html(t) for t in s.table.tables]
    tidy = s.table.tidy
    parts += [
        "<details>",
        f"<summary>Tidy data: {len(tidy.rows)} lines, every column (as <code>ctrl-bench table "
        f"--format csv</code> writes it)</summary>",
        f'<div class="scroll">{structured.html(tidy, "tidy", {"data-table": s.key})}</div>',
        "</details>",
    ]
    if s.figures:
        parts.append('<div class="figures">')
        for caption, data in s.figures:  # the figure's own title says what it is
            wide = ' class="wide"' if _png_width(data) > 1000 else ""
            parts.append(f"<figure{wide}>{_png(data, caption)}</figure>")
        parts.append("</div>")
    parts += [f'<p class="note">{_esc(n)}</p>' for n in s.notes]
    return "\n".join([*parts, "</section>"])


# --- provenance and config per row ------------------------------------------------------------


def _value(v) -> str:
    text = "absent" if v is MISSING else json.dumps(v, default=str, ensure_ascii=False)
    return text if len(text) <= 60 else text[:57] + "..."


NOT_COMPARED = ("out",)  # where a run was written, not what it ran


# read only by an algorithm with a tutor: the tutor's keys and epsilon^c of its policy (5.2)
TUTOR_KEYS = ("tutor", "algo.epsilon_c")
OMEGA = "omega"  # read only by an algorithm whose rows differ by it (pCTQL, CT-DQN, ...)


def config_changes(a: dict, b: dict) -> list[tuple[str, str, str]]:
    """Every key (dotted, sorted) whose value differs between two configs, but ``out``, with
    both values (``absent`` where a config lacks it)."""
    found = differences(a, b, NOT_COMPARED, defaults=False, equal=strictly_same)
    return [(key, _value(va), _value(vb)) for key, va, vb in found]


def _under(key: str, node: str) -> bool:
    return key == node or key.startswith(f"{node}.")


def reads(config: dict, key: str) -> bool:
    """Whether the algorithm of a run of ``config`` reads the dotted ``key`` (as far as its
    declaration, :class:`ctrl_bench.agents.base.Algorithm`, says): ``algo.*`` only where the
    config's own ``algo`` node has it; the ``tutor.*`` keys and ``algo.epsilon_c`` only where
    the algorithm is tutored (a user's class: with omega > 0); ``omega`` only where its rows
    differ by omega; every other key (``env.*``, ``sessions``, ...) always. An algorithm with
    no declaration found reads every key."""
    decl = catalog.of_config(config)
    if decl is None:
        return True
    if key == OMEGA:
        return decl.omega_rows
    if any(_under(key, k) for k in TUTOR_KEYS):
        omega = config.get(OMEGA)
        user = decl.family == "deep" and decl.model is None
        tutored = decl.tutored or (user and isinstance(omega, int | float) and omega > 0)
        if not tutored:
            return False
    if _under(key, "algo"):
        node = config.get("algo")
        for part in key.split(".")[1:]:
            if not isinstance(node, dict) or part not in node:
                return False
            node = node[part]
    return True


def row_changes(a: dict, b: dict) -> tuple[list[tuple[str, str, str]], int]:
    """:func:`config_changes` from ``a`` to ``b`` in the keys the algorithm of ``b`` reads
    (:func:`reads`), and how many other keys differ."""
    changes = config_changes(a, b)
    shown = [c for c in changes if reads(b, c[0])]
    return shown, len(changes) - len(shown)


def _changes_html(changes, against: str, unread: int = 0) -> str:
    """The line of a row's (or run's) config changes; ``unread``: how many keys also differ
    that its algorithm does not read (counted, not listed)."""
    rest = ""
    if unread:
        keys = f"{unread} other key{'s' * (unread > 1)} differ{'s' * (unread == 1)}"
        rest = f"; {keys}, which this row's algorithm does not read"
    if not changes:
        what = " in what this row's algorithm reads" if unread else ""
        return (
            f'<p class="diff">Config: the same as {_esc(against)}{what} (but <code>out</code>)'
            f"{rest}.</p>"
        )
    text = "; ".join(f"<code>{_esc(k)}</code>: {_esc(a)} → {_esc(b)}" for k, a, b in changes)
    return f'<p class="diff">Config differs from {_esc(against)} in: {text}{rest}.</p>'


def provenance(path: Path) -> dict | str:
    """What ``run.json`` records of where a run came from (the fields the page shows), or a
    line saying why there is none."""
    file = Path(path) / "run.json"
    if not file.exists():
        return "no provenance recorded (no run.json)"
    try:
        info = json.loads(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as e:
        return f"no provenance recorded (run.json unreadable: {' '.join(str(e).split())})"
    if not isinstance(info, dict):
        return "no provenance recorded (run.json is not a mapping)"
    machine = info.get("machine") if isinstance(info.get("machine"), dict) else {}
    command = info.get("command")
    if isinstance(command, list):
        command = shlex.join(str(c) for c in command)
    versions = info.get("versions")
    if isinstance(versions, dict):
        versions = ", ".join(f"{k} {v}" for k, v in versions.items())
    cpu = machine.get("cpu")
    count = machine.get("cpu_count", info.get("cpu_count"))
    if cpu is not None or count is not None:
        cpu = f"{cpu if cpu is not None else '-'} ({count if count is not None else '-'} cores)"
    wall = info.get("wall_seconds")
    if isinstance(wall, int | float) and not isinstance(wall, bool):
        wall = f"{wall:g} s"
    fields = {
        "command": command,
        "git commit": info.get("git_commit"),
        "status": info.get("status"),
        "machine": cpu,
        "platform": machine.get("platform"),
        "started": info.get("started"),
        "finished": info.get("finished"),
        "wall time": wall,
        "engine": info.get("engine"),
        "versions": versions,
    }
    return {k: v for k, v in fields.items() if v is not None and (k != "status" or v)}


def _provenance_html(path: Path) -> str:
    prov = provenance(path)
    if isinstance(prov, str):
        return f'<p class="none">{_esc(prov)}</p>'
    rows = "\n".join(
        f"<tr><th>{_esc(k)}</th><td>"
        + (f"<code>{_esc(v)}</code>" if k in ("command", "git commit") else _esc(v))
        + "</td></tr>"
        for k, v in prov.items()
    )
    return f'<table class="prov">\n{rows}\n</table>'


@dataclass
class _Entry:
    path: Path
    config: dict
    sessions: list[int]


def _group_key(config: dict) -> tuple[str, str]:
    env = config["env"]
    name = env.get("name")
    if env.get("id") is not None:
        return name, f"{name}, {env['id']}"
    if env.get("reward") is not None:
        return name, f"{name}, reward {env['reward']}"
    return name, str(name)


def _row_of(config: dict) -> tuple[tuple, str]:
    """A run's row: (sort key, label); (algo, omega) unless a study declares its rows (the
    epidemic's are its scenarios)."""
    for study in registry.studies():
        declared = study.rows(config) if study.rows is not None else None
        if declared is not None:
            return declared
    key = row_key(config)
    return (*row_order(key), key[0]), row_label(key)


def _sessions_text(sessions: list[int]) -> str:
    if not sessions:
        return "no sessions"
    if sessions == list(range(sessions[0], sessions[-1] + 1)) and len(sessions) > 2:
        return f"sessions {sessions[0]}–{sessions[-1]} ({len(sessions)})"
    return f"session{'s' * (len(sessions) > 1)} {', '.join(map(str, sessions))}"


def _config_text(path: Path) -> str:
    return (path / "config.yaml").read_text(encoding="utf-8")


def _runs_html(root: Path, entries: list[_Entry]) -> str:
    groups: dict = {}
    for e in entries:
        groups.setdefault(_group_key(e.config), {}).setdefault(_row_of(e.config), []).append(e)
    parts = [
        '<section id="runs">',
        "<h2>Runs: provenance and config per row</h2>",
        "<p>Each row's config is compared with the first row's of its env, and each run's with "
        "its row's first run, in the keys the row's algorithm reads: its own <code>algo.*</code> "
        "keys, <code>tutor.*</code> and <code>algo.epsilon_c</code> where it has a tutor, "
        "<code>omega</code> where its rows differ by omega, and every other key; the keys it "
        "does not read are counted, not listed.</p>",
    ]
    for gkey in sorted(groups, key=lambda k: (k[0] or "", k[1])):
        rows = groups[gkey]
        parts.append(f"<h3>{_esc(gkey[1])}</h3>")
        ordered = sorted(rows, key=lambda r: (r[0], r[1]))
        first_label, first = ordered[0][1], rows[ordered[0]][0]
        for rkey in ordered:
            es = rows[rkey]
            n = sum(len(e.sessions) for e in es)
            parts.append(
                f"<h4>{_esc(rkey[1])} <small>({len(es)} run{'s' * (len(es) > 1)}, {n} "
                f"session{'s' * (n != 1)})</small></h4>"
            )
            if es[0] is first:
                parts.append(
                    '<p class="diff">Config: the first row here; the others are compared '
                    "with it.</p>"
                )
            else:
                changes, unread = row_changes(first.config, es[0].config)
                parts.append(_changes_html(changes, first_label, unread))
            for e in es:
                rel = e.path.relative_to(root).as_posix() if e.path != root else "."
                parts.append('<div class="run">')
                parts.append(f"<p><code>{_esc(rel)}</code>: {_sessions_text(e.sessions)}</p>")
                if e is not es[0]:
                    changes, unread = row_changes(es[0].config, e.config)
                    parts.append(_changes_html(changes, "the row's first run", unread))
                parts.append(_provenance_html(e.path))
                parts.append(
                    f"<details><summary>config.yaml</summary><pre>{_esc(_config_text(e.path))}"
                    "</pre></details>"
                )
                parts.append("</div>")
    parts.append("</section>")
    return "\n".join(parts)


# --- the page ------------------------------------------------------------------------------


def build(root: Path) -> str:
    """The HTML page of the study under ``root`` (see the module's docstring).

    :raises TableError: ``root`` is missing, holds no runs, or a run in it is damaged
    """
    root = Path(root)
    runs, samples = load_study(root)
    entries = [
        _Entry(r.path, r.config, sorted(int(s) for s in r.episodes["session"].unique()))
        for r in runs
    ]
    entries += [
        _Entry(s.path, s.config, sorted(int(x) for x in s.samples["session"].unique()))
        for s in samples
    ]
    entries.sort(key=lambda e: str(e.path))
    n_sessions = sum(len(e.sessions) for e in entries)
    n_rows = len({(_group_key(e.config), _row_of(e.config)) for e in entries})
    secs = sections(root, runs, samples)
    toc = "\n".join(
        f'<li><a href="#{_anchor(s.key)}">{_esc(s.title)}</a>'
        + (" (not built)" if s.error is not None else "")
        + "</li>"
        for s in secs
    )
    body = [
        "<h1>ctrl-bench report</h1>",
        f'<p class="meta">Runs under <code>{_esc(root.as_posix())}</code>: {len(entries)} '
        f"run{'s' * (len(entries) != 1)}, {n_sessions} session{'s' * (n_sessions != 1)}, in "
        f"{n_rows} row{'s' * (n_rows != 1)}. Built by ctrl-bench {_esc(__version__)} from the "
        "runs' results files alone; every table's tidy data is under it.</p>",
        f'<nav><ul>\n{toc}\n<li><a href="#runs">Runs: provenance and config per row</a></li>'
        "\n</ul></nav>",
        *(_section_html(s) for s in secs),
        _runs_html(root, entries),
    ]
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>ctrl-bench report: {_esc(root.as_posix())}</title>\n"
        f"<style>{STYLE}</style>\n</head>\n<body>\n" + "\n".join(body) + "\n</body>\n</html>\n"
    )


def write(root: Path, output: Path | None = None) -> Path:
    """Build the page of the runs under ``root`` and write it to ``output`` (default:
    ``root``/report.html) atomically; returns the path.

    :raises TableError: as :func:`build`, or ``output`` is a folder
    :raises ctrl_bench.io.WriteError: the file cannot be written
    """
    root = Path(root)
    output = Path(output) if output is not None else root / "report.html"
    if output.is_dir():
        raise TableError(f"{output}: is a folder; name a file")
    page = build(root)
    return atomic_write(output, lambda tmp: tmp.write_text(page, encoding="utf-8"))
