"""The herding search's verdicts (results/herding_search.py) on hand-made stage CSVs."""

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd

PATH = Path(__file__).resolve().parent.parent / "results" / "herding_search.py"
spec = importlib.util.spec_from_file_location("herding_search", PATH)
hs = importlib.util.module_from_spec(spec)
spec.loader.exec_module(hs)

NA = np.nan


def rows(point, algo, k_s, first_goal, first_time):
    return [
        {"point": point, "algo": algo, "session": s, "k_s": k, "goal_first": g,
         "settling_first": t, "settling_greedy": k * 0.05 if k == k else NA}
        for s, (k, g, t) in enumerate(zip(k_s, first_goal, first_time, strict=True))
    ]  # fmt: skip


def test_the_grid_is_the_protocols_162_settings_and_ql_ignores_the_tutors_gain():
    pts = hs.settings()
    assert len(pts) == 162
    assert len({hs.ql_key(p) for p in pts}) == 54


def test_stage_one_passes_a_failing_tutor_and_orders_by_slow_first_episodes():
    a, b, c = (hs.calibrate.point_id(p) for p in hs.settings()[:3])
    s1 = pd.DataFrame(
        rows(a, "tutor", [NA] * 3, [0] * 3, [NA] * 3)
        + rows(a, "ctql", [10, 10, 10], [1, 1, 0], [20.0, 40.0, NA])
        + rows(b, "tutor", [NA] * 3, [0] * 3, [NA] * 3)
        + rows(b, "ctql", [10, 10, 10], [1, 1, 1], [50.0, 60.0, 70.0])
        + rows(c, "tutor", [NA, NA, 100], [0, 0, 1], [NA, NA, 5.0])  # one success: fails claim 1
        + rows(c, "ctql", [10] * 3, [1] * 3, [90.0] * 3)
    )
    assert hs.stage2_settings(s1) == [b, a]


def test_claim_four_counts_a_first_episode_that_never_settled_as_slow():
    p = hs.settings()[0]
    a = hs.calibrate.point_id(p)
    s1 = pd.DataFrame(
        rows(a, "tutor", [NA] * 3, [0] * 3, [NA] * 3)
        + rows(a, "ctql", [10] * 3, [1] * 3, [40.0] * 3)
    )
    ql = rows(hs.ql_key(p), "ql", [NA, NA, 50], [0] * 3, [NA] * 3)
    # greedy 5 s, 5 s, 15 s; first episodes 12 s (too fast), never settled, 80 s
    ct = rows(a, "ctql", [100, 100, 300], [1, 0, 1], [12.0, NA, 80.0])
    v = hs.verdicts_stage2(pd.DataFrame(ql + ct), s1).iloc[0]
    assert (v["ctql_fast"], v["ctql_fast_slow_first"]) == (2, 1)
    assert v["claim1"] and v["claim2"] and v["claim3"] and not v["claim4"]
    ct[0]["settling_first"] = 30.0  # at the floor: slow enough
    v = hs.verdicts_stage2(pd.DataFrame(ql + ct), s1).iloc[0]
    assert v["claim4"] and v["all_four"]
