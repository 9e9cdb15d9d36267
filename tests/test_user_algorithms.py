"""A user's own off-policy class from config alone: ``algo=sb3 algo.class=MODULE:CLASS``."""

import json

import pandas as pd
import pytest

from ctrl_bench import cli

TINY = ["env=pendulum_continuous", "sessions=1", "episodes=2", "steps=40", "jobs=1", "seed=3",
        "+algo.kwargs.learning_starts=10", "+algo.kwargs.batch_size=8",
        "+algo.kwargs.buffer_size=500", "+algo.kwargs.policy_kwargs={net_arch: [16]}"]  # fmt: skip


def _run(tmp_path, *args):
    cli.main(["run", "algo=sb3", *TINY, *args, f"out={tmp_path}"])
    return pd.read_csv(tmp_path / "episodes.csv"), json.loads((tmp_path / "run.json").read_text())


def test_an_sb3_contrib_class_is_tutored_from_config(tmp_path):
    episodes, run = _run(tmp_path, "algo.class=sb3_contrib:TQC", "tutor=pendulum_continuous",
                         "omega=0.5")  # fmt: skip
    assert run["trainer"].startswith("sb3_contrib:TQC")
    steps = episodes["length"].sum()
    tutor = (episodes["tutor_share"] * episodes["length"]).sum()
    # 10 warm-up steps of 80 are random; of the other 70, about half the tutor's (binomial sd 4)
    assert 20 <= tutor <= 50, tutor
    assert (episodes["random_share"] * episodes["length"]).sum() == 10
    assert steps == 80


def test_omega_zero_needs_no_tutor_and_the_tutor_never_acts(tmp_path):
    episodes, _ = _run(tmp_path, "algo.class=stable_baselines3:SAC", "tutor=none", "omega=0")
    assert (episodes["tutor_share"] == 0).all()


@pytest.mark.parametrize(
    ("args", "key"),
    [
        (["algo.class=sb3_contrib:NoSuchClass"], "algo.class"),
        (["algo.class=stable_baselines3:PPO"], "algo.class"),  # on-policy: no exploration hook
        (["algo.class=sb3_contrib:TQC", "+algo.kwargs.no_such_argument=1"], "algo.kwargs"),
        (["algo.class=sb3_contrib:TQC", "tutor=none", "omega=0.3"], "tutor._target_"),
    ],
)
def test_a_bad_user_class_is_one_line(args, key, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["run", "algo=sb3", *TINY, *args, f"out={tmp_path}"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and key in err, err
