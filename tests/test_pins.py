"""Pinned records of a tiny run of every scenario and agent family, so that moving code around
(the Scenario interface) cannot change what a run records without a test saying so.

The pins under ``tests/pins/`` were written by the code of commit 866f50d (before the
hardening of the runner; the ``_fast`` ones by the fast deep engine's first commit) and are
compared to 7 significant digits, the precision a rounding difference between two kinds of CPU
leaves alone on runs this short. To write them anew after
a change that is meant to change records: ``python tests/test_pins.py``.
"""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ctrl_bench.run.rundir import RUN_FILES

PINS = Path(__file__).resolve().parent / "pins"
FILES = tuple(f for f in RUN_FILES if f.endswith(".csv"))  # every records file a run writes
DEEP = ["sessions=1", "episodes=2", "jobs=1", "algo.buffer_size=500", "algo.batch_size=8"]
RUNS = {
    "pendulum_ql": ["algo=ql", "sessions=2", "episodes=25", "seed=1"],
    "pendulum_ctql": ["algo=ctql", "sessions=2", "episodes=25", "seed=2"],
    "pendulum_pctql_gym": ["algo=pctql", "omega=0.1", "sessions=1", "episodes=10",
                           "engine=gym", "env.reward=gym", "seed=3"],
    "pendulum_mpql": ["algo=mpql", "sessions=1", "episodes=10", "steps=300", "seed=4"],
    "pendulum_tutor": ["algo=tutor", "sessions=1", "episodes=3", "seed=5"],
    "pendulum_random": ["algo=random", "sessions=1", "episodes=3", "seed=6"],
    "herding_ctql": ["env=herding", "algo=ctql", "sessions=1", "episodes=2", "steps=300",
                     "seed=7"],
    # the deep reference engine (stable-baselines3), pinned before the fast engine existed
    "pendulum_ctdqn": ["env=pendulum", "algo=ctdqn", "omega=0.2", "steps=60", "engine=gym",
                       "algo.snapshot_episode=1", "seed=8", *DEEP],
    "lunar_ctdqn": ["env=lunar", "algo=ctdqn", "omega=0.2", "steps=80", "engine=gym",
                    "algo.snapshot_episode=1", "seed=9", *DEEP],
    "lunar_dqn": ["env=lunar", "algo=dqn", "steps=80", "algo.snapshot_episode=1", "seed=10",
                  "engine=gym", *DEEP],
    "carracing_ctdqn": ["env=carracing", "algo=ctdqn", "omega=0.5", "steps=25",
                        "env.eval_tracks=1", "env.eval_steps=15", "algo.snapshot_episode=1",
                        "checkpoint_every=0", "seed=11", *DEEP],
    # the fast deep engine (sessions in lockstep), pinned when it was written
    "pendulum_ctdqn_fast": ["env=pendulum", "algo=ctdqn", "omega=0.2", "steps=60",
                            "algo.snapshot_episode=1", "seed=8", *DEEP, "sessions=2"],
    "lunar_dqn_fast": ["env=lunar", "algo=dqn", "steps=80", "algo.snapshot_episode=1",
                       "seed=10", *DEEP, "sessions=2"],
    # pinned by the code of 9efa535, before the runner became a package
    "epidemic_regional": ["env=epidemic", "algo=tutor", "tutor=epidemic_regional",
                          "env.samples=12", "env.days=6", "sessions=2", "jobs=1", "seed=12"],
    "pendulum_ctsac": ["env=pendulum_continuous", "algo=ctsac", "omega=0.3", "steps=40",
                       "algo.learning_starts=20", "algo.net_arch=[16]",
                       "algo.snapshot_episode=1", "seed=13", *DEEP],
    "pendulum_cttd3": ["env=pendulum_continuous", "algo=cttd3", "omega=0.3", "steps=40",
                       "algo.learning_starts=20", "algo.net_arch=[16]",
                       "algo.snapshot_episode=1", "seed=14", *DEEP],
    "lunar_ctqrdqn": ["env=lunar", "algo=ctqrdqn", "omega=0.2", "steps=80",
                      "algo.snapshot_episode=1", "algo.kwargs.policy_kwargs.n_quantiles=5",
                      "seed=15", *DEEP],
}  # fmt: skip


def _run(name: str, out: Path) -> dict[str, pd.DataFrame]:
    from ctrl_bench import cli

    cli.main(["run", *RUNS[name], f"out={out}"])
    return {f: pd.read_csv(out / f) for f in FILES if (out / f).exists()}


@pytest.mark.parametrize("name", sorted(RUNS))
def test_a_tiny_run_records_what_its_pin_says(name, tmp_path):
    got = _run(name, tmp_path / name)
    pinned = sorted(p.name.split("__")[1] for p in PINS.glob(f"{name}__*.csv"))
    assert pinned, f"no pin for {name}: python tests/test_pins.py"
    assert sorted(got) == pinned, "the run writes other files than its pin"
    for f in pinned:
        want = pd.read_csv(PINS / f"{name}__{f}")
        have = got[f]
        assert list(have.columns) == list(want.columns), f
        assert have.shape == want.shape, f
        for col in want.columns:
            if not pd.api.types.is_numeric_dtype(want[col]):  # names (regions): exactly
                assert have[col].tolist() == want[col].tolist(), f"{name}: {f}, column {col}"
                continue
            a, b = have[col].to_numpy(dtype=float), want[col].to_numpy(dtype=float)
            np.testing.assert_allclose(a, b, rtol=1e-7, atol=1e-9, equal_nan=True,
                                       err_msg=f"{name}: {f}, column {col}")  # fmt: skip


def _write_pins(names) -> None:
    import tempfile

    PINS.mkdir(exist_ok=True)
    for name in names:
        for old in PINS.glob(f"{name}__*.csv"):
            old.unlink()
        with tempfile.TemporaryDirectory() as tmp:
            for f, df in _run(name, Path(tmp) / name).items():
                df.to_csv(PINS / f"{name}__{f}", index=False, float_format="%.17g")
        print(f"pinned {name}")


if __name__ == "__main__":
    _write_pins(sys.argv[1:] or sorted(RUNS))
