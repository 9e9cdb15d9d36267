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


def _docs_example(marker: str) -> str:
    """The code block after ``<!-- marker -->`` in docs/extending.md."""
    from conftest import ROOT

    text = (ROOT / "docs" / "extending.md").read_text()
    block = text.split(f"<!-- {marker} -->", 1)[1]
    return block.split("```python\n", 1)[1].split("```", 1)[0]


def test_the_docs_sarsa_agent_runs_from_a_users_module(tmp_path):
    """The worked example of docs/extending.md, from a module on PYTHONPATH, in a subprocess
    as a user runs it; its rows in the study table carry its own name."""
    import os
    import subprocess
    import sys

    (tmp_path / "sarsa_agent.py").write_text(_docs_example("sarsa-example"))
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    out = tmp_path / "run"
    args = ["env=gym", "env.id=CliffWalking-v1", "steps=60", "algo=agent",
            "algo._target_=sarsa_agent.make_sarsa", "algo.name=sarsa", "+algo.kwargs.epsilon=0.2",
            "sessions=2", "episodes=30", "jobs=1", f"out={out}"]  # fmt: skip
    cmd = [sys.executable, "-m", "ctrl_bench.cli"]
    proc = subprocess.run([*cmd, "run", *args], env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    episodes = pd.read_csv(out / "episodes.csv")
    assert len(episodes) == 60 and set(episodes["session"]) == {0, 1}
    assert episodes["random_share"].between(0.05, 0.5).all()  # epsilon 0.2 acts
    # it learns: the last episodes fall off the cliff less than the first (return -100 a fall)
    first = episodes[episodes["episode"] <= 5]["return"].mean()
    last = episodes[episodes["episode"] > 25]["return"].mean()
    assert last > first
    table = subprocess.run([*cmd, "table", "study", "--runs", str(out)], env=env,
                           capture_output=True, text=True)  # fmt: skip
    assert table.returncode == 0 and "sarsa" in table.stdout, table.stderr


def test_a_users_agent_needs_a_name_of_its_own(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["run", "env=gym", "env.id=CliffWalking-v1", "algo=agent",
                  "algo._target_=numpy.zeros", "algo.name=ql", f"out={tmp_path}"])  # fmt: skip
    assert e.value.code == 2 and "algo.name" in capsys.readouterr().err
