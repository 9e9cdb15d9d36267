"""Studies declare themselves (ctrl_bench.studies): the registry finds every declaration, the
built-in ones beside their scenarios and a user's own module's; the command line takes its
choices and help from it; the structured table's four renderings agree cell for cell."""

import csv
import io
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from ctrl_bench import cli, report, tables
from ctrl_bench.run.records import CONTROL_COLUMNS, EPISODE_COLUMNS
from ctrl_bench.studies import registry
from ctrl_bench.studies.base import Figure, Options, Select, Study
from ctrl_bench.studies.table import Cell, StudyTable, Table, html, latex, markdown, tex_escape
from ctrl_bench.studies.table import csv as to_csv

ROOT = Path(__file__).resolve().parent.parent
COMMITTED = ROOT / "results" / "deep" / "runs" / "table5_5"
THESIS = [f"5.{i}" for i in range(1, 11)]


# --- the registry ----------------------------------------------------------------------------


def test_every_study_has_a_key_a_title_and_a_line_of_help():
    found = registry.studies()
    assert [s.key for s in found][: len(THESIS)] == THESIS  # in the thesis's order
    assert {"mpql", "herding", "6.2", "calibration", "study"} <= set(registry.study_keys())
    assert len(set(registry.study_keys())) == len(found)
    for study in found:
        for text in (study.key, study.title, study.help):
            assert isinstance(text, str) and text.strip() and "\n" not in text, study
        assert callable(study.select) and callable(study.table)
    assert [s.key for s in found if s.leftover] == ["study"]


def test_every_figure_is_declared_once_with_a_line_of_help():
    figures = registry.figures()
    assert list(figures) == ["4.1", "4.2", "5.2", "5.3", "5.4", "5.5", "5.6", "5.7", "5.8",
                             "5.9", "5.10", "5.12", "6.3", "6.4", "study"]  # fmt: skip
    for key, fig in figures.items():
        assert fig.key == key and fig.help and callable(fig.draw)
    assert [k for k, f in figures.items() if f.reads == "nothing"] == ["5.9"]
    # one declaration drawn with two tables
    assert registry.get("5.1").figures == registry.get("5.3").figures
    with pytest.raises(tables.TableError, match="no Figure 9.9"):
        registry.figure("9.9")
    with pytest.raises(tables.TableError, match="no study '9.9'"):
        registry.get("9.9")


def test_the_built_in_studies_live_beside_their_scenarios():
    names = [n for n in registry.module_names() if n.startswith("ctrl_bench.")]
    assert names == [
        "ctrl_bench.studies.calibration_studies",
        "ctrl_bench.studies.claims_studies",
        "ctrl_bench.studies.generic_studies",
        "ctrl_bench.scenarios.carracing_studies",
        "ctrl_bench.scenarios.epidemic_studies",
        "ctrl_bench.scenarios.herding_studies",
        "ctrl_bench.scenarios.lunar_studies",
        "ctrl_bench.scenarios.pendulum_studies",
    ]
    # only the study modules are read, not the scenarios beside them (nor torch): a line of
    # help costs no engine
    code = (
        "import sys; from ctrl_bench.studies import registry; registry.studies(); "
        "print(sorted(m for m in sys.modules if m.startswith(('ctrl_bench.scenarios.', "
        "'torch', 'Box2D'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == repr([n for n in names if n.startswith("ctrl_bench.scen")])


@pytest.mark.parametrize("command,listed", [("table", "study_keys"), ("plot", "figure_keys")])
def test_help_lists_every_key(command, listed, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main([command, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for key in getattr(registry, listed)():
        assert re.search(rf"^  {re.escape(key)} +\S", out, re.M), key  # a line of its own
    if command == "table":
        for study in registry.studies():
            assert study.help in " ".join(out.split()), study.key


def test_a_declaration_is_one_line_of_help():
    with pytest.raises(ValueError, match="help must be one line"):
        Study("x", "X", "two\nlines", Select(), lambda runs, root, options: None)
    with pytest.raises(ValueError, match="reads 'everything'"):
        Figure("x", print, reads="everything")


# --- a user's own study module ---------------------------------------------------------------

USER_MODULE = """
from ctrl_bench.studies.base import Figure, Options, Select, Study
from ctrl_bench.studies.table import StudyTable, Table


def table(runs, root, options):
    rows = [[r.path.name, r.config["algo"]["name"]] for r in runs]
    shown = Table(["run", "algo"], rows, "The runs of my study.")
    return StudyTable((shown,), shown)


def draw(runs, ax):
    ax.plot([0, 1], [0, len(runs)], label="runs")


STUDIES = (
    Study("KEY", "My study of the cart", "my own study of the cart", Select(env="gym"), table,
          figures=(Figure("KEY.1", draw, "my figure"),), order=50),
)
"""


def _run(root: Path, algo: str) -> Path:
    d = root / algo
    d.mkdir(parents=True)
    cfg = {"env": {"name": "gym", "id": "CartPole-v1"}, "algo": {"name": algo}, "omega": 0.1}
    cfg.update(seed=0, sessions=1, episodes=2, steps=4)
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    ep = [(0, e, 1.0 * e, 4, 0, 0.0, 0.0, 0.0) for e in (1, 2)]
    pd.DataFrame(ep, columns=EPISODE_COLUMNS).to_csv(d / "episodes.csv", index=False)
    pd.DataFrame([(0, None, None, 2.0)], columns=CONTROL_COLUMNS).to_csv(
        d / "control.csv", index=False
    )
    return d


@pytest.fixture
def user_study(tmp_path, monkeypatch):
    """A module of the user's own, ``<name>.py`` on the path, named in CTRL_BENCH_STUDIES."""
    name = f"user_studies_{abs(hash(str(tmp_path))) % 10**8}"
    key = f"cart{abs(hash(name)) % 1000}"
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / f"{name}.py").write_text(USER_MODULE.replace("KEY", key))
    monkeypatch.syspath_prepend(str(tmp_path / "lib"))
    monkeypatch.setenv(registry.ENV_VAR, name)
    yield key
    sys.modules.pop(name, None)


def test_a_user_module_exposing_studies_is_found(user_study, tmp_path, capsys):
    key = user_study
    assert key in registry.study_keys() and f"{key}.1" in registry.figure_keys()
    assert registry.study_keys()[-1] == "study"  # by its order: before the study of any env
    with pytest.raises(SystemExit):
        cli.main(["table", "--help"])
    assert "my own study of the cart" in capsys.readouterr().out
    runs = tmp_path / "runs"
    _run(runs, "ctdqn")
    assert cli.main(["table", key, "--runs", str(runs)]) == 0
    out = capsys.readouterr().out
    assert out == "| run | algo |\n|---|---|\n| ctdqn | ctdqn |\n\nThe runs of my study.\n"
    assert cli.main(["plot", f"{key}.1", "--runs", str(runs), "-o", str(tmp_path / "f.png")]) == 0
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
    page = report.build(runs)
    assert "My study of the cart" in page and "Study: CartPole-v1" not in page  # it read them


def test_a_key_declared_twice_is_an_error(user_study, tmp_path, monkeypatch):
    first = registry.module_names()[-1]
    twin = f"{first}_twin"
    (tmp_path / "lib" / f"{twin}.py").write_text((tmp_path / "lib" / f"{first}.py").read_text())
    monkeypatch.setenv(registry.ENV_VAR, f"{first}, {twin}, {first}")  # once each
    assert registry.module_names()[-2:] == [first, twin]
    with pytest.raises(registry.StudyError, match=f"'{user_study}' is declared twice, in {first}"):
        registry.studies()
    sys.modules.pop(twin, None)


def test_a_module_that_does_not_import_is_named(monkeypatch):
    monkeypatch.setenv(registry.ENV_VAR, "no_such_module_of_studies")
    with pytest.raises(registry.StudyError, match="no_such_module_of_studies: cannot import"):
        registry.studies()


def test_installed_packages_declare_theirs_by_entry_point(user_study, monkeypatch):
    name = registry.module_names()[-1]
    monkeypatch.delenv(registry.ENV_VAR)

    class EntryPoint:
        module = name

    monkeypatch.setattr(registry, "entry_points", lambda group: [EntryPoint()])
    assert registry.module_names()[-1] == name and user_study in registry.study_keys()


# --- the structured table and its renderings ------------------------------------------------


class _Cells(HTMLParser):
    def __init__(self, text):
        super().__init__(convert_charrefs=True)
        self.rows, self._row, self._cell = [], None, None
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self._row.append("".join(self._cell))
            self._cell = None
        elif tag == "tr":
            self.rows.append(self._row)

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _from_markdown(text):
    lines = [line for line in text.splitlines() if line.startswith("|")]
    rows = [[c.strip() for c in line.strip("|").split(" | ")] for line in lines]
    del rows[1]  # |---|
    return [[re.sub(r"^\*\*(.*)\*\*$", r"\1", c) for c in r] for r in rows]


def _latex_cells(text):
    lines = [line for line in text.splitlines() if line.endswith(r" \\")]
    return [line[: -len(r" \\")].split(" & ") for line in lines]


def _from_latex(text):
    return [[re.sub(r"^\\textbf\{(.*)\}$", r"\1", c) for c in r] for r in _latex_cells(text)]


def _agree(table: Table):
    texts = table.texts()
    assert _from_markdown(markdown(table)) == texts
    assert list(csv.reader(io.StringIO(to_csv(table)))) == texts
    assert _Cells(html(table)).rows == texts
    assert _from_latex(latex(table)) == [[tex_escape(c) for c in r] for r in texts]
    bold = [[c.bold for c in r] for r in table.rows]
    assert [[c.startswith(r"\textbf{") for c in r] for r in _latex_cells(latex(table))[1:]] == bold
    assert html(table).count("<b>") == markdown(table).count("**") // 2 == sum(map(sum, bold))


def test_the_four_renderings_agree_on_the_cells():
    table = Table(
        ["Algorithm", Cell("J (thesis)", thesis=True), "e_s/x_max (%)"],
        [
            ["CT-DQN (ω = 0.05)", Cell("1.0 ± 2.0", bold=True, thesis=True), "> 5 <6"],
            ['a, "quoted" & <tagged>', Cell("N.A."), Cell("3 (2/3)", bold=True)],
        ],
        caption="A caption, with a comma.",
        notes=("A note.",),
    )
    _agree(table)
    assert html(table).count('class="thesis"') == 2
    assert markdown(table).endswith("\n\nA caption, with a comma.\nA note.\n")


def test_the_renderings_of_a_thesis_table_agree():
    doc = tables.study_table("5.5", COMMITTED, Options(paper=True))
    assert len(doc.tables) == 2 and doc.frame is not None
    for table in doc.tables:
        _agree(table)
    assert to_csv(doc.tidy) == tables.render("5.5", COMMITTED, fmt="csv")
    assert doc.render("md") == tables.render("5.5", COMMITTED, paper=True)


def test_the_tidy_table_is_what_pandas_writes():
    frame = pd.DataFrame(
        {
            "text": ["a,b", 'say "x"', "two\nlines", ""],
            "value": [1.0, np.nan, 1 / 3, 1e-9],
            "whole": pd.array([1, None, 3, 4], dtype="Int64"),
            "flag": [True, False, True, False],
            "maybe": [None, 0.5, None, 2.0],
        }
    )
    tidy = Table.from_frame(frame, "%.6g")
    assert to_csv(tidy) == frame.to_csv(index=False, float_format="%.6g")
    assert tidy.rows[0][0].text == "a,b" and tidy.rows[1][1].text == ""
    doc = StudyTable((tidy,), tidy)
    assert doc.render("csv") == frame.to_csv(index=False, float_format="%.6g")
    with pytest.raises(ValueError, match="format 'rst'"):
        doc.render("rst")
