"""The HTML report (ctrl_bench.report): its tables hold the tidy CSV exactly, its figures are
embedded PNGs, each row's provenance is there, nothing outside the page is referenced, and it
is the same byte for byte when rebuilt."""

import base64
import csv
import io
import json
from html.parser import HTMLParser
from pathlib import Path

import pandas as pd
import pytest
import yaml

from ctrl_bench import cli, report, tables
from ctrl_bench.results import TableError
from ctrl_bench.run.records import CONTROL_COLUMNS, EPISODE_COLUMNS
from ctrl_bench.studies import generic_studies
from ctrl_bench.studies.table import Cell, Table, html

ROOT = Path(__file__).resolve().parent.parent
COMMITTED = ROOT / "results" / "deep" / "runs" / "table5_5"
E, S = 20, 3


class Page(HTMLParser):
    """What the tests read from a page: the tidy tables (cells as text), the images' sources,
    the text and every tag name."""

    def __init__(self, text: str):
        super().__init__(convert_charrefs=True)
        self.tidy: dict[str, list[list[str]]] = {}
        self.images: list[str] = []
        self.tags: list[str] = []
        self.text: list[str] = []
        self._table = None  # the data-table name of the tidy table being read
        self._row = None
        self._cell = None
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append(tag)
        if tag == "table" and "tidy" in (a.get("class") or "").split():
            self._table = a["data-table"]
            assert self._table not in self.tidy, f"two tidy tables named {self._table}"
            self.tidy[self._table] = []
        elif tag == "tr" and self._table is not None:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []
        elif tag == "img":
            self.images.append(a["src"])

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell))
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self.tidy[self._table].append(self._row)
            self._row = None
        elif tag == "table" and self._table is not None:
            self._table = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        self.text.append(data)


def _records(text: str) -> list[list[str]]:
    return list(csv.reader(io.StringIO(text)))


def _pendulum_run(root, name, algo, returns, goals, k_s, run_json=None):
    """A hand-made pendulum run, reward (3.8) (as tests/test_tables.py makes them)."""
    d = root / name
    d.mkdir(parents=True)
    cfg = {"env": {"name": "pendulum", "reward": "prize", "x_max": 10.0}, "algo": {"name": algo}}
    cfg.update(omega=0.01, seed=0, out=str(d))
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    ep = [
        (s, e, r, 10, g, 0.5 * (algo != "ql"), 0.0, 0.0)
        for s, (rets, gs) in enumerate(zip(returns, goals, strict=True))
        for e, (r, g) in enumerate(zip(rets, gs, strict=True), start=1)
    ]
    pd.DataFrame(ep, columns=EPISODE_COLUMNS).to_csv(d / "episodes.csv", index=False)
    ctrl = [(s, k, 1.0, 0.0) for s, k in enumerate(k_s)]
    pd.DataFrame(ctrl, columns=CONTROL_COLUMNS).to_csv(d / "control.csv", index=False)
    if run_json is not None:
        (d / "run.json").write_text(json.dumps(run_json))
    return d


def _gym_run(root, name, algo, returns, env_id="CartPole-v1", omega=None):
    """A hand-made run of a gymnasium env: ``returns[s]`` plus the episode number each episode;
    no error signal (as tests/test_results.py makes them)."""
    d = root / name
    d.mkdir(parents=True)
    cfg = {"env": {"name": "gym", "id": env_id}, "algo": {"name": algo}, "omega": omega}
    cfg.update(seed=0, sessions=S, episodes=E, steps=4)
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    ep = [
        (s, e, returns[s] + e, 4, int(e > 10), 0.0, 0.0, 0.0)
        for s in range(S)
        for e in range(1, E + 1)
    ]
    pd.DataFrame(ep, columns=EPISODE_COLUMNS).to_csv(d / "episodes.csv", index=False)
    ctrl = [(s, None, None, returns[s]) for s in range(S)]
    pd.DataFrame(ctrl, columns=CONTROL_COLUMNS).to_csv(d / "control.csv", index=False)
    return d


PROVENANCE = {
    "command": ["ctrl-bench", "run", "algo=ql", "out=runs/ql"],
    "git_commit": "0123456789abcdef0123456789abcdef01234567",
    "versions": {"python": "3.11.7", "ctrl-bench": "0.1.0"},
    "machine": {"platform": "Linux-x", "cpu": "Test CPU 9000", "cpu_count": 7},
    "started": "2026-01-02T03:04:05+00:00",
    "finished": "2026-01-02T03:09:05+00:00",
    "wall_seconds": 300.5,
    "engine": "fast",
}


@pytest.fixture
def study(tmp_path):
    """Tables 5.1 and 5.3 (QL, CTQL; QL with run.json), and a CartPole study (DQN, CT-DQN)."""
    root = tmp_path / "study"
    g = [0] * 5 + [1] * 15
    _pendulum_run(
        root / "pend",
        "ql",
        "ql",
        [[float(s + e % 3) for e in range(E)] for s in range(S)],
        [g] * S,
        [10, 12, 14],
        run_json=PROVENANCE,
    )
    _pendulum_run(
        root / "pend",
        "ctql",
        "ctql",
        [[10.0 + s + e % 2 for e in range(E)] for s in range(S)],
        [g, g, [0] * E],
        [11, 13, None],
    )
    _gym_run(root / "gym", "dqn", "dqn", [10.0, 12.0, 14.0])
    _gym_run(root / "gym", "ct", "ctdqn", [30.0, 40.0, 50.0], omega=0.05)
    return root


def test_page_holds_every_table_figure_and_row(study):
    text = report.build(study)
    page = Page(text)
    # the tidy tables are the CSV, cell for cell
    assert list(page.tidy) == ["5.1", "5.3", "study:CartPole-v1"]
    for key in ("5.1", "5.3"):
        assert page.tidy[key] == _records(tables.render(key, study, fmt="csv"))
    assert page.tidy["study:CartPole-v1"] == _records(
        generic_studies.render_study(study / "gym", fmt="csv")
    )
    # the human-readable tables, their captions and the thesis's values beside
    words = "".join(page.text)
    assert "Table 5.1: Learning metrics, inverted pendulum, reward (3.8)" in words
    assert "E_t (thesis)" in words and "Δ vs baseline" in words
    assert "Study: CartPole-v1, learning and control metrics against DQN" in words
    # figures 5.6 and 5.7 once (under Table 5.1), and the study's learning curve
    assert len(page.images) == 3
    for src in page.images:
        head, _, data = src.partition(",")
        assert head == "data:image/png;base64"
        assert base64.b64decode(data, validate=True).startswith(b"\x89PNG\r\n\x1a\n")
    # provenance per row, and its absence said
    assert "ctrl-bench run algo=ql out=runs/ql" in words
    assert PROVENANCE["git_commit"] in words and "Test CPU 9000 (7 cores)" in words
    for v in ("2026-01-02T03:04:05+00:00", "2026-01-02T03:09:05+00:00", "300.5 s", "fast"):
        assert v in words
    assert words.count("no provenance recorded") == 3  # ctql, dqn, ct
    assert "pend/ql" in words and "gym/ct" in words  # each run, relative to the folder
    # each config whole, and what the rows' configs differ in
    assert 'algo.name: "ql" → "ctql"' in words
    assert 'algo.name: "dqn" → "ctdqn"; omega: null → 0.05' in words
    assert text.count("<summary>config.yaml</summary>") == 4
    # self-contained, header
    assert "<link" not in text and 'src="http' not in text and "<script" not in text
    assert {"script", "link", "iframe"}.isdisjoint(page.tags)
    assert f"{study.as_posix()}" in words and "4 runs, 12 sessions" in words


def test_page_is_the_same_when_rebuilt(study, tmp_path):
    a = report.write(study, tmp_path / "a.html").read_bytes()
    b = report.write(study, tmp_path / "b.html").read_bytes()
    assert a == b


def test_committed_runs_of_table_5_5():
    page = Page(report.build(COMMITTED))
    assert list(page.tidy) == ["5.5", "5.6"]  # the same runs: both tables of the deep pendulum
    for key in page.tidy:
        assert page.tidy[key] == _records(tables.render(key, COMMITTED, fmt="csv"))
    assert len(page.images) == 1  # Figure 5.8
    words = "".join(page.text)
    for row in ("dqn", "ctdqn_0.01", "ctdqn_0.05", "ctdqn_0.1"):
        info = json.loads((COMMITTED / f"row={row}" / "run.json").read_text())
        assert info["git_commit"] in words and " ".join(info["command"]) in words
        assert info["started"] in words and info["finished"] in words
    assert "no provenance recorded" not in words


def test_structured_tables_become_html():
    out = html(Table(["a", "b <x>"], [[Cell("1 ± 2", bold=True), "c & d"]], "A caption."))
    assert "<th>b &lt;x&gt;</th>" in out and "<td><b>1 ± 2</b></td>" in out
    assert "<td>c &amp; d</td>" in out and '<p class="caption">A caption.</p>' in out


def test_a_table_that_fails_says_why(study):
    # a second QL run of another config under the same folder: Tables 5.1 and 5.3 refuse it
    _pendulum_run(study / "pend", "ql2", "ql", [[0.0] * E], [[1] * E], [1])
    cfg = yaml.safe_load((study / "pend" / "ql2" / "config.yaml").read_text())
    cfg["env"]["x_max"] = 5.0
    (study / "pend" / "ql2" / "config.yaml").write_text(yaml.safe_dump(cfg))
    page = Page(report.build(study))
    assert list(page.tidy) == ["study:CartPole-v1"]
    assert "".join(page.text).count("Not built: row QL: runs") == 2


def test_errors(tmp_path):
    with pytest.raises(TableError, match="no such directory"):
        report.build(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(TableError, match="no runs"):
        report.build(tmp_path / "empty")


@pytest.mark.parametrize("case", ["missing", "empty", "folder"])
def test_cli_errors_are_one_line(study, tmp_path, capsys, case):
    args = {
        "missing": ["--runs", str(tmp_path / "missing")],
        "empty": ["--runs", str(tmp_path / "empty")],
        "folder": ["--runs", str(study), "-o", str(tmp_path)],
    }[case]
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit) as exc:
        cli.main(["report", *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("ctrl-bench: error: ") and err.count("\n") == 1


def test_cli_writes_the_page(study, capsys):
    assert cli.main(["report", "--runs", str(study)]) == 0
    path = study / "report.html"
    assert capsys.readouterr().out.strip() == str(path)
    assert path.read_text(encoding="utf-8") == report.build(study)  # the page is no run


# --- what the page shows beyond the tables' own renderings ------------------------------------

CONFIGS = {
    "ql": {"algo": {"name": "ql", "alpha": 0.8, "epsilon_c": 0.05}, "tutor": {"name": "pp"}},
    "ctql": {"algo": {"name": "ctql", "alpha": 0.8, "epsilon_c": 0.05}, "tutor": {"name": "pp"}},
    "pctql": {"algo": {"name": "pctql", "epsilon_c": 0.05}, "tutor": {"name": "pp"}},
    "mpql": {"algo": {"name": "mpql", "d_bar": 0.3, "epsilon_c": 0.0}},
    "dqn": {"algo": {"name": "dqn", "epsilon": 0.02}},
    "ctdqn": {"algo": {"name": "ctdqn", "epsilon": 0.02}, "tutor": {"name": "lqr"}},
    "sb3": {"algo": {"name": "sb3", "class": "sb3_contrib:TQC"}, "tutor": {"name": "lqr"}},
    "mine": {"algo": {"name": "mine", "_target_": "no.such.Declaration"}},
}


def _config(name, omega=0.01):
    return {"env": {"name": "pendulum", "x_max": 8.0}, **CONFIGS[name], "omega": omega, "seed": 0}


@pytest.mark.parametrize(
    "name, key, read",
    [
        ("ql", "algo.alpha", True),  # its own algo node's keys
        ("ql", "algo.d_bar", False),  # not in its algo node: another algorithm's
        ("ql", "algo.epsilon_c", False),  # the tutor policy's (5.2): tutored algorithms only
        ("ql", "tutor.name", False),
        ("ql", "omega", False),
        ("ql", "env.x_max", True),  # every other key
        ("ql", "seed", True),
        ("ctql", "algo.epsilon_c", True),
        ("ctql", "tutor.name", True),
        ("ctql", "omega", False),  # CTQL's rows do not differ by omega
        ("pctql", "omega", True),
        ("pctql", "algo.alpha", False),
        ("mpql", "algo.d_bar", True),
        ("mpql", "algo.epsilon_c", False),
        ("dqn", "omega", False),
        ("dqn", "tutor.name", False),
        ("ctdqn", "omega", True),
        ("ctdqn", "tutor.name", True),
        ("sb3", "omega", True),
        ("sb3", "tutor.name", True),  # a user's class with omega > 0 is tutored
        ("mine", "tutor.name", True),  # no declaration found: every key
        ("mine", "algo.anything", True),
    ],
)
def test_a_row_is_compared_in_the_keys_its_algorithm_reads(name, key, read):
    assert report.reads(_config(name), key) is read


def test_a_user_class_without_omega_reads_no_tutor():
    assert not report.reads(_config("sb3", omega=0.0), "tutor.name")


def test_row_changes_leave_out_and_count_what_the_row_does_not_read():
    changes, unread = report.row_changes(_config("mpql"), _config("ql"))
    assert changes == [
        ("algo.alpha", "absent", "0.8"),
        ("algo.name", '"mpql"', '"ql"'),
    ]
    assert unread == 3  # algo.d_bar (absent from QL's node), algo.epsilon_c, tutor.name
    changes, unread = report.row_changes(_config("ql"), _config("ctql", omega=0.05))
    assert [k for k, _, _ in changes] == ["algo.name"] and unread == 1  # omega
    line = report._changes_html(changes, "QL", unread)
    assert "1 other key differs, which this row's algorithm does not read" in line
    line = report._changes_html([], "QL", 2)
    assert "the same as QL in what this row's algorithm reads" in line
    assert "2 other keys differ" in line
    assert "which" not in report._changes_html([], "QL", 0)


def test_the_page_lists_only_the_keys_a_row_reads(study):
    d = study / "gym" / "qr"
    _gym_run(study / "gym", "qr", "qrdqn", [5.0, 6.0, 7.0], omega=0.1)
    cfg = yaml.safe_load((d / "config.yaml").read_text())
    cfg["tutor"] = {"name": "lqr"}  # QR-DQN reads neither its tutor nor omega
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    words = "".join(Page(report.build(study)).text)
    assert (
        'Config differs from DQN in: algo.name: "dqn" → "qrdqn"; 2 other keys differ, which '
        "this row's algorithm does not read." in words
    )
    assert 'algo.name: "dqn" → "ctdqn"; omega: null → 0.05.' in words  # CT-DQN reads omega


def test_the_greedy_return_is_explained_on_the_page_only(study):
    text = report.build(study)
    gloss = report.GLOSSARY["J^pi_g"]
    title = f'title="J^pi_g: {gloss}"'
    assert f"<th {title}>J^pi_g</th>" in text  # Table 5.3's header, the study's
    assert f'<th class="thesis" {title}>J^pi_g (thesis)</th>' in text
    # a line under each table that shows it: Table 5.3 and its intervals, the study's two
    assert text.count(f'<p class="caption">J^pi_g: {gloss}.</p>') == 4
    assert gloss not in tables.render("5.3", study, fmt="md")  # the Markdown is unchanged
    assert gloss not in generic_studies.render_study(study / "gym")


def test_a_window_of_one_episode_is_no_moving_average(study):
    from ctrl_bench import plots

    assert plots.smoothing_text(1) == "no moving average"
    assert plots.smoothing_text(100) == "moving average of 100 episodes"
    import matplotlib.pyplot as plt

    runs = report.load_study(study / "gym")[0]
    fig, ax = plt.subplots()
    try:
        generic_studies.fig_study(runs, ax)  # E = 20 episodes: a window of max(1, 20 // 20)
        title = ax.get_title()
    finally:
        plt.close(fig)
    assert "no moving average, mean ± std across sessions" in title
    assert "1 episodes" not in title and "trailing" not in title


@pytest.mark.parametrize("legend", ["inside", "beside"])
def test_the_study_figure_legend_beside_the_curves_on_the_page(study, legend):
    import matplotlib.pyplot as plt

    from ctrl_bench import plots
    from ctrl_bench.studies import registry
    from ctrl_bench.studies.base import Found

    fig = plots.draw(registry.figure("study"), Found(study / "gym"), legend=legend)
    try:
        fig.canvas.draw()
        (ax,) = fig.axes
        box = ax.get_legend().get_window_extent()
        axes, page = ax.get_window_extent(), fig.bbox
        size = tuple(fig.get_size_inches())
    finally:
        plt.close(fig)
    assert size == registry.figure("study").size  # the figure's size kept
    if legend == "inside":  # `ctrl-bench plot study` (committed under results/beyond/)
        assert axes.x0 <= box.x0 and box.x1 <= axes.x1
    else:  # off the axes, to their right, and inside the figure (not cut off)
        assert box.x0 > axes.x1 and box.x1 <= page.x1 and box.y1 <= page.y1
    with pytest.raises(TableError, match="legend='below'"):
        plots.draw(registry.figure("study"), Found(study / "gym"), legend="below")
