"""Saved agents: each session of a run keeps its trained agent (save_model), stable-baselines3's
``load`` opens a deep one, and ``ctrl-bench eval`` replays the greedy rollout the run recorded,
plays more episodes and records a video."""

import shutil
import zipfile

import numpy as np
import pandas as pd
import pytest

from ctrl_bench import cli
from ctrl_bench.agents.ctdqn import CTDQN
from ctrl_bench.run import store

TINY_LANDER = ["env=lunar", "algo=ctdqn", "omega=0.3", "sessions=2", "episodes=2",
               "env.steps=60", "jobs=1"]  # fmt: skip


def _run(out, *args):
    assert cli.main(["run", *args, f"out={out}"]) == 0


def _eval(capsys, *args) -> str:
    capsys.readouterr()
    assert cli.main(["eval", *map(str, args)]) == 0
    return capsys.readouterr().out


def _recorded(run, session, metric="J_greedy") -> float:
    return float(pd.read_csv(run / "control.csv").set_index("session").loc[session, metric])


def test_a_tabular_run_keeps_its_q_tables_and_eval_replays_the_greedy_rollout(tmp_path, capsys):
    run = tmp_path / "ctql"
    _run(run, "env=pendulum", "algo=ctql", "sessions=2", "episodes=30", "jobs=1")
    for k in (0, 1):
        path, meta = store.find_agent(run, k)
        assert path.name == f"agent_{k:04d}.npz" and meta["kind"] == "qtable"
        assert meta["fingerprint"] == store.session_fingerprint(run, k)
        with np.load(path) as z:
            assert z["Q"].ndim == 2 and np.abs(z["Q"]).sum() > 0  # it learned something
    text = _eval(capsys, "--runs", run)
    for k in (0, 1):
        line = next(ln for ln in text.splitlines() if ln.startswith(f"session {k}:"))
        assert f"J_greedy {_recorded(run, k):.6g} (run: {_recorded(run, k):.6g})" in line
    # resumed: nothing trained again, the agents stay as they were
    before = {p.name: p.read_bytes() for p in (run / "sessions").glob("agent_*")}
    _run(run, "env=pendulum", "algo=ctql", "sessions=2", "episodes=30", "jobs=1")
    assert {p.name: p.read_bytes() for p in (run / "sessions").glob("agent_*")} == before
    # a tabular agent has no model to play or film
    with pytest.raises(SystemExit) as e:
        cli.main(["eval", "--runs", str(run), "--episodes", "2"])
    assert e.value.code == 2


def test_save_model_false_keeps_none_and_eval_says_so(tmp_path, capsys):
    run = tmp_path / "ql"
    _run(run, "env=pendulum", "algo=ql", "sessions=1", "episodes=5", "save_model=false")
    assert not list((run / "sessions").glob("agent_*"))
    with pytest.raises(SystemExit) as e:
        cli.main(["eval", "--runs", str(run)])
    assert e.value.code == 2 and "no saved agent" in capsys.readouterr().err
    # the records do not depend on it: the same run with agents kept resumes this one
    _run(run, "env=pendulum", "algo=ql", "sessions=1", "episodes=5")
    assert not list((run / "sessions").glob("agent_*"))  # nothing was trained again


def test_a_fast_engine_agent_loads_with_ctdqn_load_and_replays_the_runs_greedy_return(
    tmp_path, capsys
):
    run = tmp_path / "lander"
    _run(run, *TINY_LANDER)
    path, meta = store.find_agent(run, 1)
    assert path.name == "agent_0001.zip" and meta["class"] == "ctrl_bench.agents.ctdqn:CTDQN"
    with zipfile.ZipFile(path) as z:  # stable-baselines3's own members, and ours
        assert {"data", "policy.pth", store.AGENT_META} <= set(z.namelist())
    model = CTDQN.load(path, device="cpu")
    assert model.num_timesteps > 0 and model.observation_space.shape == (8,)
    obs = np.zeros(8, dtype=np.float32)
    assert model.predict(obs, deterministic=True)[0] in range(4)
    # E = 2 < the snapshot episode (500): the recorded greedy rollout is the final agent's
    text = _eval(capsys, "--runs", run, "--session", 1, "--episodes", 2, "--deterministic")
    want = _recorded(run, 1)
    assert f"J_greedy {want:.6g} (run: {want:.6g})" in text and "2 episodes: return" in text
    assert text.count("session ") == 1


def test_the_reference_engines_agent_replays_too_and_a_video_is_written(tmp_path, capsys):
    pytest.importorskip("imageio_ffmpeg")
    run = tmp_path / "gym"
    _run(run, *TINY_LANDER, "engine=gym", "sessions=1")
    want = _recorded(run, 0)
    video = tmp_path / "clip" / "lander.mp4"
    text = _eval(capsys, "--runs", run, "--video", video)
    assert f"J_greedy {want:.6g} (run: {want:.6g})" in text and video.stat().st_size > 1000
    import imageio_ffmpeg

    frames = imageio_ffmpeg.read_frames(str(video))
    info = next(frames)
    assert info["size"] == (600, 400) and sum(1 for _ in frames) >= 2


def test_a_foreign_agent_file_is_refused(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    _run(a, "env=pendulum", "algo=ql", "sessions=1", "episodes=5", "seed=1")
    _run(b, "env=pendulum", "algo=ql", "sessions=1", "episodes=5", "seed=2")
    shutil.copy(a / "sessions" / "agent_0000.npz", b / "sessions" / "agent_0000.npz")
    with pytest.raises(SystemExit) as e:
        cli.main(["eval", "--runs", str(b)])
    assert e.value.code == 2 and "another config or seed" in capsys.readouterr().err
