"""The pendulum's structural variants (env.x0_random, env.prize_norm, env.discretisation) and
`ctrl-bench calibrate`: its points, its loss, resume and the ranking table."""

import dataclasses
import io
import math
import shutil

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import pendulum_scenario

from ctrl_bench import calibrate, cli
from ctrl_bench.checks import ConfigError
from ctrl_bench.config import build_spec
from ctrl_bench.run import run_session, session_seeds
from ctrl_bench.scenarios import pendulum as pend


def test_interval_discretisation_maps_to_the_left_end_of_the_cell():
    sc = pendulum_scenario(discretisation="interval")
    p = sc.params(pend.PolePlacementTutor([5.83, 1.83]))
    th, thd = pend.theta_grid(), pend.theta_dot_grid()
    rng = np.random.default_rng(0)
    xs = np.concatenate([rng.uniform(-math.pi, math.pi, 300), th[:-1]])  # grid points too
    vs = np.concatenate([rng.uniform(-8, 8, 302), thd[:-1]])
    for x1, x2 in zip(xs, vs, strict=True):
        i, j = divmod(int(pend.state_index(x1, x2, p)), thd.size)
        assert th[i] <= x1 < th[i + 1] and thd[j] <= x2 < thd[j + 1]
    assert pend.state_index(0.0, 0.0, p) == np.flatnonzero(th == 0)[0] * thd.size + 18
    assert divmod(int(pend.state_index(-4.0, -9.0, p)), thd.size) == (0, 0)  # below g_0: cell 0
    near = sc.params(pend.PolePlacementTutor([5.83, 1.83]))
    near = near._replace(theta_mid=pend.midpoints(th), theta_dot_mid=pend.midpoints(thd))
    assert pend.state_index(0.005, 0.0, p) != pend.state_index(-0.005, 0.0, p)
    assert pend.state_index(0.005, 0.0, near) == pend.state_index(-0.005, 0.0, near)


def test_prize_on_the_angle_alone():
    r = pend.reward
    # |theta| = 0.01 < 0.05 but ||x|| > 0.05: the angle variant pays, the state one does not
    base = (0.1, 0.0) + (0.01, 1.0)
    d = 0.01 - (0.0001 + 0.1)
    assert r(0, *base, 0.0, 5.0, 0.05) == pytest.approx(d)
    assert r(0, *base, 0.0, 5.0, 0.05, True) == pytest.approx(d + 5.0)
    assert r(1, *base, 0.0, 5.0, 0.05, True) == r(1, *base, 0.0, 5.0, 0.05)  # (3.9): no prize


def _cfg(**env):
    cfg = cli.compose(
        ["experiment=table5_1", "row=ql", "episodes=30", "sessions=1"], validate=False
    )
    cfg["env"].update(env)
    return cfg


def test_random_start_trains_from_resets_and_evaluates_from_x0():
    fixed = build_spec(_cfg())
    rand = build_spec(_cfg(x0_random=True))
    a, b = (
        run_session(fixed, 0, session_seeds(0, 1)[0]),
        run_session(rand, 0, session_seeds(0, 1)[0]),
    )
    assert not np.array_equal(a["out"], b["out"])  # the training episodes differ
    assert b["traj"][0, 0] == pytest.approx(-math.pi) and b["traj"][0, 1] == 0.0  # x0
    again = run_session(rand, 0, session_seeds(0, 1)[0])
    assert np.array_equal(again["out"], b["out"])  # same seed, same records


def test_both_engines_give_the_same_records_with_a_random_start():
    fast = build_spec(_cfg(x0_random=True) | {"episodes": 3})
    gym = build_spec(_cfg(x0_random=True) | {"episodes": 3, "engine": "gym"})
    a = run_session(fast, 0, session_seeds(0, 1)[0])
    b = run_session(gym, 0, session_seeds(0, 1)[0])
    assert np.array_equal(a["out"], b["out"]) and np.allclose(a["traj"], b["traj"])


def test_variant_keys_are_validated():
    with pytest.raises(ConfigError, match="env.prize_norm"):
        build_spec(_cfg(prize_norm="theta"))
    with pytest.raises(ConfigError, match="env.discretisation"):
        build_spec(_cfg(discretisation="floor"))
    with pytest.raises(ConfigError, match="env.x0_random"):
        build_spec(_cfg(x0_random="yes"))
    with pytest.raises(ValueError, match="discretisation"):
        dataclasses.replace(pendulum_scenario(), discretisation="floor")


GRID = {
    "base": {"prize": ["experiment=table5_1", "row=ql"], "gym": ["experiment=table5_2", "row=ql"]},
    "tie": {"algo.epsilon_c": "algo.epsilon"},
    "learning": {"algo.alpha": [0.5, 0.8]},
    "structural": {"env.prize_norm": ["state", "angle"]},
    "targets": [["prize", "J_avg", 10.0, 2.0], ["gym", "k_s", 100.0, 10.0]],
    "thesis_sessions": 10,
    "missing_penalty": 4.0,
    "absent_penalty": 100.0,
    "reproduced_loss": 15.51,
}


def test_points_are_the_declared_product():
    pts = calibrate.points(GRID)
    assert [calibrate.point_id(p) for p in pts] == [
        "algo.alpha=0.5 env.prize_norm=state",
        "algo.alpha=0.5 env.prize_norm=angle",
        "algo.alpha=0.8 env.prize_norm=state",
        "algo.alpha=0.8 env.prize_norm=angle",
    ]
    base = {"algo": {"epsilon": 0.02, "epsilon_c": 0.05, "alpha": 0.1},
            "env": {"prize_norm": "state"}, "sessions": 1, "seed": 0}  # fmt: skip
    cfg = calibrate.config_for(base, GRID, pts[1], sessions=3, seed=7)
    assert cfg["algo"]["alpha"] == 0.5 and cfg["env"]["prize_norm"] == "angle"
    assert cfg["algo"]["epsilon_c"] == 0.02 and (cfg["sessions"], cfg["seed"]) == (3, 7)
    grid2 = {**GRID, "learning": {"algo.alpha": [0.5], "algo.epsilon": [0.02]}}
    pid = "algo.alpha=0.5 algo.epsilon=0.02 env.prize_norm=angle"
    assert calibrate.overrides(grid2, pid) == [
        "algo.alpha=0.5", "algo.epsilon=0.02", "env.prize_norm=angle", "algo.epsilon_c=0.02"
    ]  # fmt: skip
    with pytest.raises(calibrate.CalibrationError, match="not a key"):
        calibrate.config_for(base, {**GRID, "tie": {}}, {"env.nope": 1}, 1, 0)


def test_loss_by_hand():
    rows = []
    for s, (j, k) in enumerate([(12.0, 100.0), (14.0, None)]):
        rows.append({"point": "a", "reward": "prize", "session": s, "J_avg": j, "k_s": None})
        rows.append({"point": "a", "reward": "gym", "session": s, "J_avg": None, "k_s": k})
    df = pd.DataFrame(rows)
    got = calibrate.losses(df, GRID).iloc[0]
    z = (13.0 - 10.0) / math.sqrt(2.0 / 2 + 4.0 / 10)  # std of [12, 14] is sqrt(2)
    # k_s: one session (its std taken as the thesis's), one missing
    zk = (100.0 - 100.0) / math.sqrt(10.0**2 / 1 + 10.0**2 / 10)
    assert got["prize:J_avg:z"] == pytest.approx(z)
    assert got["gym:k_s:z"] == pytest.approx(zk)
    assert got["missing"] == 1
    assert got["loss"] == pytest.approx(z**2 + zk**2 + 4.0)


def test_calibrate_runs_resumes_and_ranks(tmp_path, capsys):
    grid = tmp_path / "grid.yaml"
    grid.write_text(yaml.safe_dump(GRID))
    out = tmp_path / "screen.csv"
    calibrate.run(grid, out, sessions=2, seed=1, jobs=1, episodes=20)
    df = pd.read_csv(out)
    assert len(df) == 4 * 2 * 2  # points x rewards x sessions
    assert set(df["episodes"]) == {20}
    calibrate.run(grid, out, sessions=2, seed=1, jobs=1, episodes=20)  # all done: nothing added
    assert len(pd.read_csv(out)) == len(df)
    assert (tmp_path / "screen.json").exists()
    with pytest.raises(calibrate.CalibrationError, match="seed"):
        calibrate.run(grid, out, sessions=2, seed=2, jobs=1, episodes=20)
    text = calibrate.render(grid, out, out)
    ranked = calibrate.losses(df, GRID)
    assert f"`{ranked['point'].iloc[0]}`" in text.split("## Candidates")[1]
    assert "Chosen (lowest loss)" in text and "Runner-up" in text
    assert calibrate.top(out, GRID, 2) == list(ranked["point"].head(2))
    assert cli.main(["calibrate", "table", "--grid", str(grid), "--screening", str(out)]) == 0
    assert "## Screening: 4 settings" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        cli.main(["calibrate", "table", "--grid", str(grid), "--screening", "nope.csv"])
    assert e.value.code == 2

    # the calibration is a registered study: `ctrl-bench table calibration` reads its folder
    folder = tmp_path / "cal"
    folder.mkdir()
    (folder / "screening.csv").write_bytes(out.read_bytes())
    (folder / "screening.json").write_text(f'{{"grid": "{grid}"}}')
    assert cli.main(["table", "calibration", "--runs", str(folder)]) == 0
    assert capsys.readouterr().out == calibrate.render(grid, out)
    (folder / "candidates.csv").write_bytes(out.read_bytes())
    assert cli.main(["table", "calibration", "--runs", str(folder), "--format", "csv"]) == 0
    tidy = pd.read_csv(io.StringIO(capsys.readouterr().out))
    assert list(tidy["stage"].unique()) == ["screening", "candidates"] and len(tidy) == 2 * 4
    assert all(g["loss"].is_monotonic_increasing for _, g in tidy.groupby("stage"))
    shutil.copytree(folder, tmp_path / "cal2")
    with pytest.raises(SystemExit) as e:  # two calibrations under one --runs: name one
        cli.main(["table", "calibration", "--runs", str(tmp_path)])
    assert e.value.code == 2
    assert "2 calibration folders" in capsys.readouterr().err
