"""Runs end to end: the results files, determinism, both engines, multirun."""

import json

import pandas as pd
import pytest

from ctrl_bench.run.records import CONTROL_COLUMNS, EPISODE_COLUMNS


def test_ctql_run_writes_four_files_and_is_reproducible(cli, tmp_path):
    args = ["run", "env=pendulum", "algo=ctql", "sessions=2", "episodes=30", "seed=3"]
    cli(*args, f"out={tmp_path}/a", check=True)
    cli(*args, f"out={tmp_path}/b", check=True)
    a = tmp_path / "a"
    for f in ("config.yaml", "episodes.csv", "control.csv", "run.json"):
        assert (a / f).is_file(), f
    ep = pd.read_csv(a / "episodes.csv")
    assert len(ep) == 60 and list(ep.columns) == EPISODE_COLUMNS
    assert ep["session"].tolist() == [0] * 30 + [1] * 30
    assert ep["episode"].tolist() == list(range(1, 31)) * 2
    assert ep["length"].eq(400).all() and ep["goal"].isin([0, 1]).all()
    assert ep["tutor_share"].between(0, 1).all() and ep["tutor_share"].iloc[0] > 0.3  # Q0 = 0
    assert list(pd.read_csv(a / "control.csv").columns) == CONTROL_COLUMNS
    run = json.loads((a / "run.json").read_text())
    for key in (
        "command",
        "git_commit",
        "versions",
        "started",
        "finished",
        "wall_seconds",
        "cpu_count",
    ):
        assert key in run
    assert [s["session"] for s in run["sessions"]] == [0, 1]
    assert set(run["sessions"][0]) == {"session", "E_t", "J_avg", "J_avg_t"}
    assert (a / "episodes.csv").read_bytes() == (tmp_path / "b" / "episodes.csv").read_bytes()
    # another seed gives other records
    cli(*args[:-1], "seed=4", f"out={tmp_path}/c", check=True)
    assert (a / "episodes.csv").read_bytes() != (tmp_path / "c" / "episodes.csv").read_bytes()


def test_parallel_sessions_equal_sequential(cli, tmp_path):
    args = ["run", "algo=pctql", "sessions=3", "episodes=20", "seed=5"]
    cli(*args, "jobs=1", f"out={tmp_path}/seq", check=True)
    cli(*args, "jobs=2", f"out={tmp_path}/par", check=True)
    for f in ("episodes.csv", "control.csv"):
        assert (tmp_path / "seq" / f).read_bytes() == (tmp_path / "par" / f).read_bytes()


@pytest.mark.parametrize("algo", ["ql", "ctql", "pctql", "tutor", "random", "mpql"])
def test_fast_and_gym_engines_give_the_same_records(algo, tmp_path):
    from ctrl_bench import cli as cli_mod

    for engine in ("fast", "gym"):
        cli_mod.main(
            [
                "run",
                f"algo={algo}",
                "sessions=1",
                "episodes=25",
                "seed=11",
                "jobs=1",
                f"engine={engine}",
                f"out={tmp_path}/{engine}",
            ]
        )
    for f in ("episodes.csv", "control.csv", "greedy.csv"):
        fast = (tmp_path / "fast" / f).read_bytes()
        assert fast == (tmp_path / "gym" / f).read_bytes(), f


def test_multirun_writes_one_run_per_combination(cli, tmp_path):
    proc = cli(
        "run", "-m", "algo=ql,ctql", "sessions=2", "episodes=5", "checkpoint_every=0",
        f"out={tmp_path}", check=True
    )  # fmt: skip
    dirs = sorted(p.name for p in tmp_path.iterdir() if p.is_dir())
    assert dirs == ["algo=ctql", "algo=ql"]  # checkpoint_every names no folder: a rerun resumes
    for d in dirs:
        assert len(pd.read_csv(tmp_path / d / "episodes.csv")) == 10
    assert "algo=ql" in proc.stdout


def test_experiment_preset_sweeps_every_row(cli, tmp_path):
    cli(
        "run",
        "experiment=table5_2",
        "sessions=2",
        "episodes=3",
        "steps=50",
        f"out={tmp_path}",
        check=True,
    )
    dirs = sorted(p.name for p in tmp_path.iterdir() if p.is_dir())
    assert dirs == sorted(
        ["row=ql"] + [f"row=pctql_{w}" for w in ("0.001", "0.005", "0.01", "0.05", "0.1")]
    )


def test_mpql_run_records_its_design_and_exploration(cli, tmp_path):
    cli("run", "algo=mpql", "sessions=1", "episodes=40", "steps=600", f"out={tmp_path}", check=True)
    run = json.loads((tmp_path / "run.json").read_text())
    design = run["design"]
    assert set(design) == {
        "U_out",
        "U_in",
        "L_in",
        "gamma",
        "k_s",
        "k_p",
        "sigma",
        "c_in",
        "c_exit",
    }
    assert design["k_s"] == 500 and design["sigma"] == 1000.0 and design["c_in"] > 0
    ep = pd.read_csv(tmp_path / "episodes.csv")
    assert ep["explore_share"].iloc[0] == 1.0  # Q0 = 0 <= sigma: explores everywhere
    assert ep["tutor_share"].eq(0).all()
    greedy = pd.read_csv(tmp_path / "greedy.csv")
    assert len(greedy) == 601 and greedy["k"].tolist() == list(range(601))
    # Figures 4.1 and 4.2 and the claims table come from these files
    from ctrl_bench import plots, tables

    for fig in ("4.1", "4.2"):
        assert plots.render(fig, tmp_path, tmp_path / f"{fig}.png").read_bytes()[:4] == b"\x89PNG"
    claims = tables.render("mpql", tmp_path)
    assert "Claim 1" in claims and "Claim 2" in claims
    from ctrl_bench.scenarios.pendulum_studies import mpql_sessions

    per_session = mpql_sessions(tmp_path)
    assert per_session["explore_share_last"].iloc[0] == ep["explore_share"].iloc[-1]


@pytest.mark.parametrize(
    "args",
    [
        ["env=pendulum", "algo=ctdqn", "omega=0.1", "env.reward=gym", "steps=100"],
        ["env=lunar", "algo=ctdqn", "omega=0.05", "steps=150", "algo.snapshot_episode=2"],
    ],
)
@pytest.mark.parametrize("engine", ["gym", "fast"])
def test_deep_runs_are_reproducible(cli, tmp_path, args, engine):
    common = ["run", *args, "sessions=1", "episodes=3", "seed=2", "algo.batch_size=16",
              f"engine={engine}"]  # fmt: skip
    cli(*common, f"out={tmp_path}/a", check=True)
    cli(*common, f"out={tmp_path}/b", check=True)
    for f in ("episodes.csv", "control.csv", "greedy.csv"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    ep = pd.read_csv(tmp_path / "a" / "episodes.csv")
    assert len(ep) == 3 and ep["tutor_share"].gt(0).any()
    # their table and figure come from these files
    from ctrl_bench import plots, tables

    lunar = "env=lunar" in args
    table, fig = ("5.8", "5.10") if lunar else ("5.6", "5.8")
    assert "CT-DQN (ω = " in tables.render(table, tmp_path / "a")
    assert plots.render(fig, tmp_path / "a", tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"


def test_a_preset_sweep_combines_with_a_command_line_sweep(cli, tmp_path):
    """experiment=... sets MULTIRUN itself: session=0,1 needs no -m, and every job is checked."""
    cli(
        "run",
        "experiment=demo",
        "session=0,1",
        "sessions=2",
        "episodes=2",
        "steps=20",
        f"out={tmp_path}/ok",
        check=True,
    )
    assert len([p for p in (tmp_path / "ok").iterdir() if p.is_dir()]) == 6
    bad = cli("run", "experiment=demo", "session=0,5", "sessions=2", f"out={tmp_path}/bad")
    assert bad.returncode == 2 and "session=5" in bad.stderr
    assert not (tmp_path / "bad").exists()


def test_progress_logs_a_line_now_and_then_when_not_on_a_terminal(capsys):
    from ctrl_bench.run.pool import Progress

    quiet_for_an_hour = Progress(1, 10, "run", log_every=3600)
    quiet_for_an_hour.episodes(0, 4)
    quiet_for_an_hour.close()
    assert capsys.readouterr().err == ""  # a short run writes nothing to its log

    every_call = Progress(2, 10, "run", quiet=True, log_every=0)  # quiet: no bar, lines
    every_call.episodes(0, 4)
    every_call.session_done()
    every_call.episodes(1, 3)
    every_call.close()
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("run: 4/20 episodes, sessions 0/2 done")
    assert lines[1].startswith("run: 7/20 episodes, sessions 1/2 done")


def test_progress_command_reads_checkpoints_and_finished_sessions(tmp_path, capsys):
    import numpy as np
    import torch

    from ctrl_bench.cli import main

    sessions = tmp_path / "row=dqn" / "sessions"
    sessions.mkdir(parents=True)
    out = np.zeros((6, 4))
    out[:, 0] = [1, 3, 5, 7, 0, 0]  # a checkpoint after 4 of 6 episodes; the rest not run
    torch.save({"out": out, "e": 4, "shape": out.shape}, sessions / "session_0000.ckpt")
    done = np.full((6, 4), 2.0)
    np.savez(sessions / "session_0001.npz", out=done, traj=np.zeros((1, 3)), control=np.zeros(3))
    (sessions / "session_0002.ckpt").write_bytes(b"torn")

    assert main(["progress", "--runs", str(tmp_path), "--block", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "session 0: 4/6 episodes, checkpoint" in lines[0]
    assert lines[0].endswith("mean return per 2: 2.0 6.0")  # episodes 5-6 are not counted
    assert "session 1: 6/6 episodes, finished" in lines[1]
    assert lines[1].endswith("mean return per 2: 2.0 2.0 2.0")
    assert "session 2: unreadable (" in lines[2]  # torn: said, and the others still shown

    with pytest.raises(SystemExit):
        main(["progress", "--runs", str(tmp_path / "row=dqn" / "nothing")])
