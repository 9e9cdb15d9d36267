"""Launchers, sessions split across jobs, resume after SIGKILL, faults, refusals."""

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
from conftest import ROOT

from ctrl_bench import tables

FILES = ("episodes.csv", "control.csv", "greedy.csv")
TINY = ["sessions=2", "episodes=10", "steps=100", "seed=1"]


def _same_records(a, b):
    for f in FILES:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f"{a}/{f} != {b}/{f}"


@pytest.fixture(scope="module")
def sequential(tmp_path_factory):
    """The reference: each algo as a plain single run, sessions one after another."""
    from conftest import run_cli

    root = tmp_path_factory.mktemp("seq")
    for algo in ("ql", "ctql"):
        run_cli("run", f"algo={algo}", *TINY, "jobs=1", f"out={root}/{algo}", check=True)
    return root


def test_joblib_sweep_equals_sequential(cli, sequential, tmp_path):
    cli("run", "-m", "algo=ql,ctql", *TINY, f"out={tmp_path}", check=True)  # default: joblib
    cfg = (tmp_path / "multirun.yaml").read_text()
    assert "JoblibLauncher" in cfg
    for algo in ("ql", "ctql"):
        _same_records(tmp_path / f"algo={algo}", sequential / algo)


def test_submitit_local_sweep_equals_sequential(cli, sequential, tmp_path):
    cli(
        "run",
        "-m",
        "hydra/launcher=slurm_local",
        "algo=ql,ctql",
        *TINY,
        f"out={tmp_path}",
        check=True,
    )
    assert (tmp_path / ".submitit").is_dir()
    for algo in ("ql", "ctql"):
        _same_records(tmp_path / f"algo={algo}", sequential / algo)


def test_sessions_split_across_jobs_pool_into_the_same_table(cli, sequential, tmp_path):
    cli("run", "-m", "session=0,1", "algo=ql", *TINY, f"out={tmp_path}", check=True)
    parts = [pd.read_csv(tmp_path / f"algo=ql,session={i}" / "episodes.csv") for i in (0, 1)]
    assert parts[0]["session"].eq(0).all() and parts[1]["session"].eq(1).all()
    whole = pd.read_csv(sequential / "ql" / "episodes.csv")
    pd.testing.assert_frame_equal(pd.concat(parts, ignore_index=True), whole)
    split = tables.build("5.1", tmp_path)
    ref = tables.build("5.1", sequential / "ql")
    pd.testing.assert_frame_equal(split.drop(columns="p_value"), ref.drop(columns="p_value"))


def test_a_session_counted_twice_is_an_error(cli, sequential, tmp_path):
    import shutil

    shutil.copytree(sequential / "ql", tmp_path / "a")
    shutil.copytree(sequential / "ql", tmp_path / "b")
    with pytest.raises(tables.TableError, match="twice"):
        tables.build("5.1", tmp_path)


def _wait_for(path, proc, timeout=60.0):
    t0 = time.time()
    while not path.exists():
        assert proc.poll() is None, "the run ended before it could be interrupted"
        assert time.time() - t0 < timeout
        time.sleep(0.02)


def test_sigkill_then_rerun_gives_the_uninterrupted_records(cli, tmp_path):
    args = [
        "run",
        "algo=pctql",
        "engine=gym",
        "sessions=4",
        "episodes=40",
        "steps=200",
        "seed=7",
        "jobs=1",
    ]
    cli(*args, f"out={tmp_path}/whole", check=True)
    cmd = [sys.executable, "-m", "ctrl_bench.cli", *args, f"out={tmp_path}/killed"]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    _wait_for(tmp_path / "killed" / "sessions" / "session_0000.npz", proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    killed = tmp_path / "killed"
    assert not (killed / "episodes.csv").exists()  # no half-written results
    assert not list(killed.rglob("*.tmp"))
    cli(*args, f"out={killed}", check=True)
    _same_records(killed, tmp_path / "whole")
    run = json.loads((killed / "run.json").read_text())
    assert 0 in run["sessions_resumed"] and len(run["sessions_resumed"]) < 4


def test_rerun_of_a_finished_run_reuses_it(cli, sequential):
    before = (sequential / "ql" / "episodes.csv").read_bytes()
    cli("run", "algo=ql", *TINY, "jobs=1", f"out={sequential}/ql", check=True)
    run = json.loads((sequential / "ql" / "run.json").read_text())
    assert run["sessions_resumed"] == [0, 1]
    assert (sequential / "ql" / "episodes.csv").read_bytes() == before
    first = run["history"][0]  # the run that trained the sessions keeps its provenance
    assert first["sessions_resumed"] == [] and first["git_commit"] == run["git_commit"]
    assert first["started"] <= run["started"]


def test_a_different_config_is_refused_unless_fresh(cli, tmp_path):
    cli("run", "algo=ql", *TINY, f"out={tmp_path}", check=True)
    proc = cli("run", "algo=ql", *TINY[:1], "episodes=12", *TINY[2:], f"out={tmp_path}")
    assert proc.returncode == 2
    assert "episodes: 10 -> 12" in proc.stderr and "fresh=true" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    cli(
        "run",
        "algo=ql",
        *TINY[:1],
        "episodes=12",
        *TINY[2:],
        "fresh=true",
        f"out={tmp_path}",
        check=True,
    )
    assert len(pd.read_csv(tmp_path / "episodes.csv")) == 24


def test_a_numerical_fault_names_session_and_episode(cli, tmp_path):
    # a prize of 1e308 paid everywhere overflows the return to inf in the first episode
    proc = cli(
        "run",
        "algo=ql",
        "sessions=1",
        "episodes=5",
        "env.prize=1e308",
        "env.prize_radius=100",
        f"out={tmp_path}",
    )
    assert proc.returncode == 3
    assert "session 0, episode 1" in proc.stderr and "infinite" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_ray_launcher_sweep(cli, sequential, tmp_path):
    pytest.importorskip(
        "hydra_plugins.hydra_ray_launcher",
        reason="Ray launcher not installed: pip install -e '.[ray]'",
    )
    ray = pytest.importorskip("ray")
    try:
        ray.init(num_cpus=1, include_dashboard=False)
        ray.shutdown()
    except Exception as e:  # noqa: BLE001
        pytest.skip(f"a local Ray instance cannot start here: {e}")
    proc = cli(
        "run",
        "-m",
        "hydra/launcher=ray_cluster",
        "+hydra.launcher.ray.init.num_cpus=2",
        "+hydra.launcher.ray.init.include_dashboard=false",
        "algo=ql,ctql",
        *TINY,
        f"out={tmp_path}",
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    for algo in ("ql", "ctql"):
        _same_records(tmp_path / f"algo={algo}", sequential / algo)
