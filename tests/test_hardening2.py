"""Hardening, second round (issue #48): the calibration's output (one writer, duplicated,
torn or non-finite rows, SIGTERM), session files without a fingerprint, a damaged run.json, a
folder that is not a run folder, the epidemic env's arguments and actions, and the faults
that must be one line and exit 2 (a memory estimate, a choice of numbers, a symlink loop, a
name too long, a grid that is not UTF-8 or not YAML, a plain-pickle checkpoint)."""

import json
import math
import os
import pickle
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium
import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import ROOT, alive, descendants, run_cli

from ctrl_bench import calibrate
from ctrl_bench import cli as cli_mod
from ctrl_bench.scenarios import epidemic as ep

TINY = ["algo=ql", "sessions=2", "episodes=20", "jobs=1", "seed=0"]


def _grid(episodes=20, steps=100, engine="fast") -> dict:
    """The small grid: 2 x 2 over algo.alpha and algo.gamma, QL on the pendulum."""
    return {
        "base": {"pend": ["env=pendulum", "algo=ql", f"episodes={episodes}", f"steps={steps}",
                          f"engine={engine}"]},
        "tie": {},
        "learning": {"algo.alpha": [0.1, 0.5], "algo.gamma": [0.95, 0.99]},
        "structural": {},
        "targets": [["pend", "J_avg", -500.0, 50.0], ["pend", "E_t", 10.0, 5.0]],
        "thesis_sessions": 10,
        "missing_penalty": 4.0,
        "absent_penalty": 100.0,
        "reproduced_loss": 15.51,
    }  # fmt: skip


SLOW_GRID = _grid(episodes=100, steps=200, engine="gym")  # about 2 s a (point, reward) job


def _one_line(proc_or_err) -> str:
    err = proc_or_err if isinstance(proc_or_err, str) else proc_or_err.stderr
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture
def cli(in_process_cli):
    """``ctrl-bench`` in this process (conftest's in_process_cli)."""
    return in_process_cli


def _popen(args):
    return subprocess.Popen(
        [sys.executable, "-m", "ctrl_bench.cli", *map(str, args)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_line(proc, text: str, timeout=120.0) -> str:
    """Read ``proc``'s stderr until a line holding ``text``; the lines read, joined."""
    seen = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        line = proc.stderr.readline()
        if not line:
            raise AssertionError(f"ended before {text!r}:\n{''.join(seen)}")
        seen.append(line)
        if text in line:
            return "".join(seen)
    raise AssertionError(f"no {text!r} in {timeout} s")


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The small grid's file and a calibration CSV of it (S = 2), made once."""
    d = tmp_path_factory.mktemp("small")
    grid = d / "grid.yaml"
    grid.write_text(yaml.safe_dump(_grid()))
    csv = d / "c.csv"
    calibrate.run(grid, csv, sessions=2, seed=1, jobs=1, log=open(os.devnull, "w"))  # noqa: SIM115
    return grid, csv


# --- 1. one calibration per output -------------------------------------------------------------


def test_a_second_calibration_on_one_out_is_refused(tmp_path):
    grid = tmp_path / "g.yaml"
    grid.write_text(yaml.safe_dump(SLOW_GRID))
    out = tmp_path / "c.csv"
    args = ["calibrate", "run", "--grid", grid, "--out", out, "--sessions", 2, "--jobs", 1]
    first = _popen(args)
    try:
        _wait_for_line(first, "jobs to run")
        second = run_cli(*args)
        assert second.returncode == 2, second.stderr
        line = _one_line(second)
        assert str(out) in line and "in use by another ctrl-bench process" in line
        assert f"pid {first.pid}" in line
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=60)
    if out.exists():
        calibrate.read(out)  # whatever the first one saved, once each


# --- 2. a duplicated calibration CSV -----------------------------------------------------------


def test_a_calibration_csv_with_duplicated_sessions_is_refused_everywhere(small, tmp_path, cli):
    grid, csv = small
    text = csv.read_text()
    dup = tmp_path / "dup.csv"  # what two calibrations on one --out leave: every job twice
    dup.write_text(text + "".join(text.splitlines(keepends=True)[1:]))
    for args in (["calibrate", "table", "--grid", grid, "--screening", dup],
                 ["calibrate", "best", "--grid", grid, "--results", dup]):  # fmt: skip
        proc = cli(*args)
        assert proc.returncode == 2, proc.stdout
        line = _one_line(proc)
        assert str(dup) in line and "session 0" in line and "2 times" in line
    folder = tmp_path / "cal"
    folder.mkdir()
    shutil.copy(dup, folder / "screening.csv")
    (folder / "screening.json").write_text(json.dumps({"grid": str(grid)}))
    proc = cli("table", "calibration", "--runs", folder)
    assert proc.returncode == 2 and "2 times" in _one_line(proc)
    with pytest.raises(calibrate.CalibrationError, match="2 times"):
        calibrate.run(grid, dup, sessions=2, seed=1, jobs=1)
    short = tmp_path / "short.csv"  # a (point, reward) with fewer sessions than it declares
    short.write_text("".join(text.splitlines(keepends=True)[:-1]))
    with pytest.raises(calibrate.CalibrationError, match="1 session.* declares 2"):
        calibrate.read(short)
    assert cli("calibrate", "table", "--grid", grid, "--screening", csv).returncode == 0


# --- 3. a session file without a fingerprint ---------------------------------------------------


def _strip_fingerprint(path: Path) -> None:
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k != "fingerprint"}
    with open(path, "wb") as f:
        np.savez(f, **arrays)


def test_a_fingerprint_less_session_file_is_refused_in_a_run_that_writes_them(cli, tmp_path):
    cli("run", *TINY, f"out={tmp_path}/a", check=True)
    cli("run", *TINY[:-1], "seed=1", f"out={tmp_path}/b", check=True)
    planted = tmp_path / "a" / "sessions" / "session_0001.npz"
    shutil.copy(tmp_path / "b" / "sessions" / "session_0001.npz", planted)
    _strip_fingerprint(planted)  # another seed's file, its fingerprint removed
    proc = cli("run", *TINY, f"out={tmp_path}/a")
    assert proc.returncode == 2, proc.stderr
    line = _one_line(proc)
    assert str(planted) in line and "no fingerprint" in line


def test_a_run_older_than_fingerprints_still_resumes(cli, tmp_path):
    """A folder as runs before fingerprints left it (the committed car-racing sessions): no
    fingerprint in any session file, no run.json, or one that predates fingerprints."""
    old, whole = tmp_path / "old", tmp_path / "whole"
    cli("run", *TINY, f"out={whole}", check=True)
    cli("run", *TINY, f"out={old}", check=True)
    for p in (old / "sessions").glob("session_*.npz"):
        _strip_fingerprint(p)
    (old / "run.json").unlink()
    (old / "sessions" / "session_0001.npz").unlink()  # one left to train
    cli("run", *TINY, f"out={old}", check=True)
    assert (old / "episodes.csv").read_bytes() == (whole / "episodes.csv").read_bytes()
    # the rerun's run.json now records a version that writes fingerprints: the old file,
    # older than that invocation, is still taken; a file written since then without one is not
    cli("run", *TINY, f"out={old}", check=True)
    late = old / "sessions" / "session_0001.npz"
    _strip_fingerprint(late)
    later = time.time() + 5  # well after the first recorded start (whole seconds: + 1 s slack)
    os.utime(late, (later, later))
    proc = cli("run", *TINY, f"out={old}")
    assert proc.returncode == 2 and str(late) in _one_line(proc)


# --- 4. SIGTERM stops a calibration ------------------------------------------------------------


def test_sigterm_stops_a_calibration_and_its_workers_and_it_stays_in_the_history(tmp_path):
    grid = tmp_path / "g.yaml"
    grid.write_text(yaml.safe_dump(SLOW_GRID))
    out = tmp_path / "c.csv"
    args = ["calibrate", "run", "--grid", grid, "--out", out, "--sessions", 2, "--jobs", 2]
    proc = _popen(args)
    _wait_for_line(proc, "jobs to run")
    t0 = time.monotonic()
    while len(kids := [k for k in descendants(proc.pid) if alive(k)]) < 2:
        assert proc.poll() is None and time.monotonic() - t0 < 60, "no workers started"
        time.sleep(0.1)
    time.sleep(1.0)
    kids = descendants(proc.pid)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    line = _one_line(err.split("jobs to run, 0 done\n", 1)[-1])
    assert re.search(r"interrupted: \d of 4 \(point, reward\) jobs saved in ", line), line
    assert "rerun the same command" in line
    time.sleep(0.5)
    assert not [k for k in kids if alive(k)], "calibration workers outlived the run"
    history = json.loads(out.with_suffix(".json").read_text())["history"]
    assert history[-1]["status"] == "interrupted" and history[-1]["command"][-4:] == [
        "--sessions", "2", "--jobs", "2"]  # fmt: skip
    if out.exists():
        calibrate.read(out)  # no row torn by the stop


def test_a_killed_calibration_is_kept_in_the_history(tmp_path):
    grid = tmp_path / "g.yaml"
    grid.write_text(yaml.safe_dump(SLOW_GRID))
    out = tmp_path / "c.csv"
    record = out.with_suffix(".json")
    record.write_text(json.dumps({"grid": str(grid), "sessions": 2, "seed": 1, "history": [
        {"status": "running", "command": ["killed-by-test"], "pid": 1}]}))  # fmt: skip
    small = tmp_path / "small.yaml"
    small.write_text(yaml.safe_dump(_grid()))
    calibrate.run(small, out, sessions=2, seed=1, jobs=1, log=open(os.devnull, "w"))  # noqa: SIM115
    history = json.loads(record.read_text())["history"]
    assert [h["status"] for h in history] == ["killed", "finished"]


# --- 5. a run.json that does not parse ---------------------------------------------------------


def test_a_run_json_that_does_not_parse_is_kept_aside_with_one_warning(cli, tmp_path):
    cli("run", *TINY, f"out={tmp_path}", check=True)
    (tmp_path / "run.json").write_text('{"status": "finished", "history": [{"comm')
    proc = cli("run", *TINY, f"out={tmp_path}")
    assert proc.returncode == 0, proc.stderr
    line = _one_line(proc)
    kept = list(tmp_path.glob("run.json.damaged-*"))
    assert len(kept) == 1 and kept[0].read_text().endswith('[{"comm')
    assert line.startswith("ctrl-bench: warning:") and str(kept[0]) in line
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "finished"
    cli("run", *TINY, f"out={tmp_path}", check=True)  # a folder holding it is still a run's


# --- 6. a folder that is not a run folder ------------------------------------------------------


def test_a_folder_holding_other_files_is_not_made_a_run_folder(cli, tmp_path):
    home = tmp_path / "home"
    (home / "photos").mkdir(parents=True)
    (home / "notes.txt").write_text("mine")
    before = sorted(p.name for p in home.iterdir())
    for extra in ([], ["fresh=true"]):
        proc = cli("run", *TINY, *extra, f"out={home}")
        assert proc.returncode == 2, proc.stderr
        line = _one_line(proc)
        assert f"out={home}" in line and "not a run folder" in line and "notes.txt" in line
        assert sorted(p.name for p in home.iterdir()) == before  # nothing written there
    empty = tmp_path / "empty"
    empty.mkdir()
    cli("run", *TINY, f"out={empty}", check=True)  # an empty folder becomes one
    sweep = ["run", "-m", "seed=0,1", "algo=ql", "sessions=1", "episodes=5", "jobs=1"]
    cli(*sweep, f"out={tmp_path}/sweep", check=True)
    cli(*sweep, f"out={tmp_path}/sweep", check=True)  # its root holds runs: they resume


# --- 7. torn and non-finite rows of a calibration CSV ------------------------------------------


def _damaged(csv: Path, tmp_path: Path, how: str) -> tuple[Path, str]:
    lines = csv.read_text().splitlines(keepends=True)
    header = lines[0].rstrip("\n").split(",")
    col = header.index("J_avg")
    if how == "torn":  # a row cut short mid-file, as a killed writer or a bad edit leaves it
        cut = lines[3].rstrip("\n").split(",")
        lines[3] = ",".join(cut[: col + 1]) + "\n"
        why = "line 4 has"
    else:
        value = {"inf": "inf", "-inf": "-inf", "huge": "-1e308", "text": "abc"}[how]
        cells = lines[3].rstrip("\n").split(",")
        cells[col] = value
        lines[3] = ",".join(cells) + "\n"
        why = f"line 4: J_avg={value}"
    out = tmp_path / f"{how}.csv"
    out.write_text("".join(lines))
    return out, why


@pytest.mark.parametrize("how", ["torn", "inf", "-inf", "huge", "text"])
def test_a_torn_or_non_finite_calibration_csv_is_refused(small, tmp_path, cli, how):
    grid, csv = small
    bad, why = _damaged(csv, tmp_path, how)
    for args in (["calibrate", "table", "--grid", grid, "--screening", bad],
                 ["calibrate", "best", "--grid", grid, "--results", bad]):  # fmt: skip
        proc = cli(*args)
        assert proc.returncode == 2, proc.stdout
        line = _one_line(proc)
        assert str(bad) in line and why in line


def test_nan_in_a_calibration_csv_stays_a_missing_value(small, tmp_path):
    grid, csv = small
    df = pd.read_csv(csv)
    df.loc[0, "J_avg"] = math.nan
    nan = tmp_path / "nan.csv"
    nan.write_text(df.to_csv(index=False).replace(",,", ",nan,", 1))
    ranked = calibrate.losses(calibrate.read(nan), yaml.safe_load(grid.read_text()))
    assert ranked["missing"].sum() >= 1 and np.isfinite(ranked["loss"]).all()


# --- 8, 9. the epidemic env's arguments and actions --------------------------------------------


@pytest.mark.parametrize(
    "kwargs,word",
    [
        ({"days": 0}, "days"), ({"days": -10}, "days"), ({"days": 2.5}, "days"),
        ({"days": True}, "days"), ({"cost_weight": math.nan}, "cost_weight"),
        ({"cost_weight": -1e9}, "cost_weight"), ({"cost_weight": math.inf}, "cost_weight"),
        ({"flux_factor": math.nan}, "flux_factor"), ({"flux_factor": -3}, "flux_factor"),
        ({"flux_factor": 50}, "flux_factor"),
    ],
)  # fmt: skip
def test_the_epidemic_env_checks_its_arguments(kwargs, word):
    with pytest.raises(ValueError, match=word):
        ep.ItalyEpidemicEnv(**kwargs)
    with pytest.raises(ValueError, match=word):
        gymnasium.make("ctrl_bench/ItalyEpidemic-v0", **kwargs)


@pytest.mark.parametrize("action", [np.full(20, 2), np.full(20, np.nan), np.full(20, -1),
                                    np.ones(19, dtype=np.int8), np.full(20, 0.5)])  # fmt: skip
def test_the_epidemic_env_refuses_actions_outside_its_space(action):
    env = ep.ItalyEpidemicEnv(days=5)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="MultiBinary"):
        env.step(action)
    for ok in (np.ones(20, dtype=np.int8), np.zeros(20, dtype=bool), [1] * 20):
        env.step(ok)  # its space's own actions, and the same as a list or booleans


# --- 11. the epidemic's memory, estimated first ------------------------------------------------


def test_epidemic_samples_beyond_memory_are_refused_before_anything_starts(tmp_path, monkeypatch):
    proc = run_cli("run", "env=epidemic", "algo=tutor", "env.samples=10000000000", "sessions=1",
                   "jobs=1", f"out={tmp_path}/run")  # fmt: skip
    assert proc.returncode == 2
    line = _one_line(proc)
    assert "env.samples=10000000000 is not allowed" in line and "memory" in line
    assert not (tmp_path / "run").exists()
    from ctrl_bench import config

    monkeypatch.setattr(config, "memory_bytes", lambda: 4 * 2**30)  # a 4 GB machine
    base = ["env=epidemic", "algo=tutor", "sessions=2", "jobs=2", f"out={tmp_path}/x"]
    with pytest.raises(config.ConfigError, match="env.samples=1000000 .*memory"):
        cli_mod.compose([*base, "env.samples=1000000"])  # about 11 GB: it would not fit
    cli_mod.compose([*base, "env.samples=10000"])  # the thesis's 10,000 fit


# --- 12-15. one line and exit 2 ----------------------------------------------------------------


def test_a_choice_between_numbers_is_one_line(cli, tmp_path):
    for value in ("3", "[1]", "true"):
        proc = cli("run", "env=epidemic", "algo=tutor", f"env.cost_terms={value}",
                   f"out={tmp_path}/run")  # fmt: skip
        assert proc.returncode == 2, proc.stderr
        line = _one_line(proc)
        assert "env.cost_terms=" in line and "one of 1, 2" in line


def test_out_a_symlink_loop_is_one_line(cli, tmp_path):
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    for out in (loop, loop / "run"):
        proc = cli("run", *TINY, f"out={out}")
        assert proc.returncode == 2, proc.stderr
        line = _one_line(proc)
        assert f"out={out}" in line and "symbolic links" in line
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere")
    proc = cli("run", *TINY, f"out={dangling}")
    assert proc.returncode == 2 and "link to nothing" in _one_line(proc)


def test_out_a_name_too_long_is_one_line(cli, tmp_path):
    for out in (tmp_path / ("a" * 300), tmp_path / "new" / ("b" * 300) / "run"):
        proc = cli("run", *TINY, f"out={out}")
        assert proc.returncode == 2, proc.stderr
        line = _one_line(proc)
        assert "is not allowed" in line and "too long" in line


@pytest.mark.parametrize(
    "content", [b"base: {pend: [env=pendulum]}\ntitle: caf\xe9\n", b"base: [\n  - a: b\n c\n"]
)
def test_a_grid_that_is_not_utf8_or_not_yaml_is_one_line(small, tmp_path, cli, content):
    _, csv = small
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(content)
    for args in (["calibrate", "table", "--grid", bad, "--screening", csv],
                 ["calibrate", "run", "--grid", bad, "--out", tmp_path / "c.csv"]):  # fmt: skip
        proc = cli(*args)
        assert proc.returncode == 2, proc.stderr
        assert str(bad) in _one_line(proc)


# --- 16. a plain-pickle checkpoint -------------------------------------------------------------


def test_a_plain_pickle_checkpoint_is_refused_in_one_line(tmp_path):
    sessions = tmp_path / "run" / "sessions"
    sessions.mkdir(parents=True)
    ckpt = sessions / "session_0000.ckpt"
    with open(ckpt, "wb") as f:
        pickle.dump({"training": {}, "e": 2, "out": [1.0]}, f, protocol=4)
    proc = run_cli("progress", "--runs", tmp_path / "run")
    assert proc.returncode == 2
    line = _one_line(proc)
    assert str(ckpt) in line and "without running code" in line
