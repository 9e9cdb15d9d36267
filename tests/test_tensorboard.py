"""log=tensorboard: TensorBoard events per session under the run folder (the records per
episode, the session's metrics, stable-baselines3's own logger on engine=gym), and the records
themselves unchanged."""

import pytest

from ctrl_bench import cli

pytest.importorskip("tensorboard")


def _scalars(folder) -> dict:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(folder))
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def test_tabular_sessions_log_each_episode_and_their_metrics(tmp_path):
    args = ["run", "env=pendulum", "algo=ctql", "sessions=2", "episodes=8", "jobs=1"]
    assert cli.main([*args, f"out={tmp_path}/plain"]) == 0
    assert cli.main([*args, "log=tensorboard", f"out={tmp_path}/tb"]) == 0
    plain, logged = tmp_path / "plain", tmp_path / "tb"
    assert (plain / "episodes.csv").read_bytes() == (logged / "episodes.csv").read_bytes()
    assert not (plain / "tensorboard").exists()
    for k in (0, 1):
        got = _scalars(logged / "tensorboard" / f"session_{k:04d}" / "episodes")
        assert [s for s, _ in got["episode/return"]] == list(range(1, 9))
        assert {"episode/tutor_share", "episode/goal", "learning/J_avg",
                "control/J_greedy"} <= set(got)  # fmt: skip
        assert all(0.0 <= v <= 1.0 for _, v in got["episode/tutor_share"])
    # fresh=true clears the logs with the rest of the run
    assert cli.main([*args, "log=tensorboard", "fresh=true", "sessions=1",
                     f"out={tmp_path}/tb"]) == 0  # fmt: skip
    assert not (logged / "tensorboard" / "session_0001").exists()


def test_stable_baselines3s_logger_writes_beside_the_episodes(tmp_path):
    args = ["run", "env=lunar", "algo=ctdqn", "engine=gym", "omega=0.3", "sessions=1",
            "episodes=5", "env.steps=40", "log=tensorboard", f"out={tmp_path}"]  # fmt: skip
    assert cli.main(args) == 0
    lib = _scalars(tmp_path / "tensorboard" / "session_0000" / "trainer")
    assert "train/loss" in lib and "rollout/exploration_rate" in lib
    mine = _scalars(tmp_path / "tensorboard" / "session_0000" / "episodes")
    assert len(mine["episode/tutor_share"]) == 5


def test_log_takes_tensorboard_or_null(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["run", "log=wandb", f"out={tmp_path}"])
    assert e.value.code == 2 and "log" in capsys.readouterr().err
