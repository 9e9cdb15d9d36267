"""Damaged or mixed results make no table: one line naming the file (or the row and key), exit 2.

A real tiny run (QL, S = 2, E = 20) is made once per seed; each test damages a copy of it.
"""

import gzip
import shutil

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import run_cli

from ctrl_bench import results, tables
from ctrl_bench.scenarios import herding_studies
from ctrl_bench.tables import TableError

TINY = ["algo=ql", "sessions=2", "episodes=20"]


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """Two real runs of one config but the seed: {seed: run folder}."""
    base = tmp_path_factory.mktemp("runs")
    for seed in (0, 1):
        run_cli("run", *TINY, f"seed={seed}", f"out={base / f'seed{seed}'}", check=True)
    return {0: base / "seed0", 1: base / "seed1"}


def _copy(src, root, name="a"):
    dst = root / name
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("sessions"))
    return dst


def _edit_config(run, **changes):
    """Set dotted keys of a run's config.yaml (value None: remove the key)."""
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    for dotted, value in changes.items():
        *parents, leaf = dotted.split("__")
        node = cfg
        for p in parents:
            node = node[p]
        if value is None:
            node.pop(leaf, None)
        else:
            node[leaf] = value
    (run / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))


def _refused(proc, *needles):
    """Exit code 2 and exactly one line on stderr, naming each of ``needles``."""
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def _table(cli, root, table="5.1"):
    return cli("table", table, "--runs", root, "--stats", "welch")  # the main table only


# --- record counts -----------------------------------------------------------------------------


def test_episodes_cut_mid_line(cli, made, tmp_path):
    run = _copy(made[0], tmp_path)
    ep = run / "episodes.csv"
    data = ep.read_bytes()
    cut = data.rindex(b"\n", 0, len(data) // 2) + 7  # inside a line, half way through the file
    ep.write_bytes(data[:cut])
    _refused(_table(cli, tmp_path), str(ep), "truncated")


@pytest.mark.parametrize("drop", [1, 3, 8, 20])
def test_episodes_last_line_cut_anywhere(made, tmp_path, drop):
    """The partial last row may parse (NaN, or a shorter number): refused all the same."""
    run = _copy(made[0], tmp_path)
    ep = run / "episodes.csv"
    ep.write_bytes(ep.read_bytes()[:-drop])
    with pytest.raises(TableError, match="episodes.csv: truncated"):
        tables.build("5.1", tmp_path)


def test_episodes_cut_at_a_line_end_counts_the_records(cli, made, tmp_path):
    run = _copy(made[0], tmp_path)
    ep = run / "episodes.csv"
    lines = ep.read_text().splitlines(keepends=True)
    ep.write_text("".join(lines[:-7]))  # whole lines: 33 of the 40 records
    msg = _refused(_table(cli, tmp_path), str(ep))
    assert msg.endswith(": 33 records, the run's config (sessions=2, episodes=20) needs 40")


def test_missing_episode_row(cli, made, tmp_path):
    run = _copy(made[0], tmp_path)
    ep = run / "episodes.csv"
    lines = ep.read_text().splitlines(keepends=True)
    del lines[5]  # session 0, episode 5
    ep.write_text("".join(lines))
    _refused(
        _table(cli, tmp_path),
        f"{ep}: 39 records, the run's config (sessions=2, episodes=20) needs 40",
    )


def test_a_row_of_another_session_in_place_of_one(made, tmp_path):
    """The right count, but not the right records: session 0 episode 5 twice, no episode 6."""
    run = _copy(made[0], tmp_path)
    ep = pd.read_csv(run / "episodes.csv")
    ep.loc[5, "episode"] = 5
    ep.to_csv(run / "episodes.csv", index=False)
    with pytest.raises(TableError, match="session 0, episode 5 appears more than once"):
        tables.build("5.1", tmp_path)


def test_episodes_gz_cut_short(made, tmp_path):
    run = _copy(made[0], tmp_path)
    data = gzip.compress((run / "episodes.csv").read_bytes())
    (run / "episodes.csv").unlink()
    (run / "episodes.csv.gz").write_bytes(data[: len(data) // 2])
    with pytest.raises(TableError, match=r"episodes\.csv\.gz: cannot read it"):
        tables.build("5.1", tmp_path)


def test_control_missing_a_session(cli, made, tmp_path):
    run = _copy(made[0], tmp_path)
    ctrl = run / "control.csv"
    lines = ctrl.read_text().splitlines(keepends=True)
    ctrl.write_text("".join(lines[:-1]))
    _refused(_table(cli, tmp_path, "5.3"), f"{ctrl}: 1 records", "needs 2")


def test_control_csv_missing_is_named(cli, made, tmp_path):
    run = _copy(made[0], tmp_path)
    (run / "control.csv").unlink()
    _refused(_table(cli, tmp_path), f"{run / 'control.csv'}: missing")


def test_a_one_session_folder_holds_that_session(made, tmp_path):
    """session=i: only session i of S ran in the folder; its records must be that session's."""
    run = _copy(made[0], tmp_path)
    _edit_config(run, session=1)
    for name in ("episodes.csv", "control.csv", "greedy.csv"):
        df = pd.read_csv(run / name)
        df[df["session"] == 1].to_csv(run / name, index=False)
    tidy = tables.build("5.1", tmp_path)
    assert set(tidy["sessions"]) == {1}
    results.greedy_errors(results.find_runs(tmp_path))  # its greedy.csv is whole too
    _edit_config(run, session=0)  # the same records under another session's config
    with pytest.raises(TableError, match="session 1, episode 1 .* is not one of the records"):
        tables.build("5.1", tmp_path)


# --- non-finite values -------------------------------------------------------------------------


def test_inf_return(cli, made, tmp_path):
    run = _copy(made[0], tmp_path)
    ep = pd.read_csv(run / "episodes.csv")
    ep.loc[3, "return"] = np.inf
    ep.to_csv(run / "episodes.csv", index=False)
    assert "inf" in (run / "episodes.csv").read_text()
    _refused(_table(cli, tmp_path), str(run / "episodes.csv"), "'return'", "inf")


def test_inf_in_control_csv(cli, made, tmp_path):
    run = _copy(made[0], tmp_path)
    ctrl = pd.read_csv(run / "control.csv")
    ctrl.loc[0, "J_greedy"] = -np.inf
    ctrl.to_csv(run / "control.csv", index=False)
    _refused(_table(cli, tmp_path, "5.3"), str(run / "control.csv"), "'J_greedy'", "-inf")


def test_empty_control_cells_still_mean_does_not_exist(made, tmp_path):
    run = _copy(made[0], tmp_path)
    ctrl = pd.read_csv(run / "control.csv")
    ctrl[["k_s", "e_s"]] = np.nan
    ctrl.to_csv(run / "control.csv", index=False)
    t = tables.build("5.3", tmp_path).set_index("metric")
    assert t.loc["k_s", "n"] == 0 and t.loc["J_greedy", "n"] == 2
    ctrl.loc[0, "session"] = np.nan  # but a session is always there
    ctrl.to_csv(run / "control.csv", index=False)
    with pytest.raises(
        TableError, match="control.csv: empty or non-numeric cell in column 'session'"
    ):
        tables.build("5.3", tmp_path)


def test_greedy_csv_inf_or_missing(made, tmp_path):
    run = _copy(made[0], tmp_path)
    g = pd.read_csv(run / "greedy.csv")
    g.loc[10, "error"] = np.inf
    g.to_csv(run / "greedy.csv", index=False)
    with pytest.raises(TableError, match=r"greedy\.csv: infinite value inf in column 'error'"):
        results.greedy_errors(results.find_runs(tmp_path))
    g.drop(index=10).to_csv(run / "greedy.csv", index=False)
    with pytest.raises(TableError, match=r"greedy\.csv: 801 records.*needs 802"):
        results.greedy_errors(results.find_runs(tmp_path))
    (run / "greedy.csv").unlink()
    with pytest.raises(TableError, match=r"greedy\.csv: missing"):
        results.greedy_errors(results.find_runs(tmp_path))
    with pytest.raises(TableError, match=r"first_episode\.csv: missing"):
        herding_studies._csv(results.find_runs(tmp_path)[0], "first_episode.csv")


def _car_run(root, name, tracks_per_session, algo="dqn"):
    d = root / name
    d.mkdir(parents=True)
    cfg = {
        "env": {"name": "carracing", "eval_tracks": 3},
        "algo": {"name": algo},
        "omega": 0.05,
        "sessions": 2,
        "episodes": 2,
        "steps": 1000,
    }
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    pd.DataFrame(
        [
            {"session": s, "episode": e, "return": 1.0, "length": 1000, "goal": 0}
            for s in range(2)
            for e in (1, 2)
        ]
    ).to_csv(d / "episodes.csv", index=False)
    pd.DataFrame({"session": [0, 1], "k_s": None, "e_s": None, "J_greedy": [1.0, 2.0]}).to_csv(
        d / "control.csv", index=False
    )
    pd.DataFrame(
        [
            {"session": s, "track": t, "seed": 1_000_000 + t, "return": 5.0, "length": 1000}
            for s, n in enumerate(tracks_per_session)
            for t in range(n)
        ]
    ).to_csv(d / "tracks.csv", index=False)
    return d


def test_car_racing_tracks_are_counted(tmp_path):
    _car_run(tmp_path, "whole", [3, 3])
    assert tables.build("5.10", tmp_path).set_index("metric").loc["J_greedy_tracks", "n"] == 6
    _car_run(tmp_path, "short", [3, 2], algo="ctdqn")
    with pytest.raises(
        TableError,
        match=r"short/tracks\.csv: 5 records, the run's config \(sessions=2, eval_tracks=3\)",
    ):
        tables.build("5.10", tmp_path)
    shutil.rmtree(tmp_path / "short")
    (tmp_path / "whole" / "tracks.csv").unlink()
    with pytest.raises(TableError, match=r"whole/tracks\.csv: missing"):
        tables.build("5.10", tmp_path)


# --- config.yaml -------------------------------------------------------------------------------


def test_config_env_is_a_number(cli, made, tmp_path):
    run = _copy(made[0], tmp_path)
    (run / "config.yaml").write_text("env: 5\nalgo:\n  name: ql\n")
    _refused(_table(cli, tmp_path), f"{run / 'config.yaml'}: env is 5, not a mapping with a name")


def test_config_is_a_list(made, tmp_path):
    run = _copy(made[0], tmp_path)
    (run / "config.yaml").write_text("- env\n- algo\n")
    with pytest.raises(TableError, match="config.yaml: not a ctrl-bench run config"):
        tables.build("5.1", tmp_path)


def test_config_not_utf8(cli, made, tmp_path):
    run = _copy(made[0], tmp_path)
    (run / "config.yaml").write_bytes(b"env:\n  name: pendul\xff\xfem\n")
    _refused(_table(cli, tmp_path), f"{run / 'config.yaml'}: not UTF-8")


def test_config_not_yaml_is_one_line(cli, made, tmp_path):
    run = _copy(made[0], tmp_path)
    (run / "config.yaml").write_text("env: [\n  name: x\n")
    _refused(_table(cli, tmp_path), f"{run / 'config.yaml'}: not valid YAML")


# --- pooling -----------------------------------------------------------------------------------


def test_runs_of_one_row_differing_in_alpha(cli, made, tmp_path):
    a, b = _copy(made[0], tmp_path, "a"), _copy(made[1], tmp_path, "b")
    _edit_config(b, algo__alpha=0.5)
    msg = (
        f"row QL: runs {a}/ and {b}/ differ in algo.alpha (0.8 vs 0.5): pool only runs of one "
        "config (put the others under another --runs)"
    )
    assert _refused(_table(cli, tmp_path)).endswith(msg)
    _refused(cli("plot", "5.6", "--runs", tmp_path, "--output", tmp_path / "f.png"), msg)


def test_runs_of_one_row_differing_in_tutor_gain(cli, made, tmp_path):
    a, b = _copy(made[0], tmp_path, "a"), _copy(made[1], tmp_path, "b")
    _edit_config(b, tutor__K=[6.0, 1.83])
    _refused(_table(cli, tmp_path), f"runs {a}/ and {b}/ differ in tutor.K ([5.83, 1.83] vs")


def test_runs_of_different_seeds_pool_into_one_row(cli, made, tmp_path):
    _copy(made[0], tmp_path, "a")
    b = _copy(made[1], tmp_path, "b")
    _edit_config(b, out="/elsewhere", jobs=4, checkpoint_every=5)  # none changes records
    proc = _table(cli, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "(S = 4)" in proc.stdout and proc.stdout.count("| QL |") == 1
    tidy = tables.build("5.1", tmp_path)
    assert set(tidy["sessions"]) == {4}


def test_a_key_added_later_equals_its_default(made, tmp_path):
    """rundir.NEW_KEY_DEFAULTS: algo.policy missing from one config, "mlp" in the other."""
    _copy(made[0], tmp_path, "a")
    b = _copy(made[1], tmp_path, "b")
    _edit_config(b, algo__policy="mlp")
    assert set(tables.build("5.1", tmp_path)["sessions"]) == {4}
    _edit_config(b, algo__policy="cnn")
    with pytest.raises(TableError, match=r"differ in algo\.policy \(absent vs 'cnn'\)"):
        tables.build("5.1", tmp_path)


def test_a_key_only_one_config_has_is_a_difference(made, tmp_path):
    _copy(made[0], tmp_path, "a")
    b = _copy(made[1], tmp_path, "b")
    _edit_config(b, engine=None)
    with pytest.raises(TableError, match=r"differ in engine \('fast' vs absent\)"):
        tables.build("5.1", tmp_path)


def test_every_message_is_one_line():
    assert str(TableError("a\n  b\nc")) == "a b c"
