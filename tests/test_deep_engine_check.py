"""The engine check's verdicts (results/deep_engine_check.py) on hand-made session metrics."""

import importlib.util
from pathlib import Path

import numpy as np

PATH = Path(__file__).resolve().parent.parent / "results" / "deep_engine_check.py"
spec = importlib.util.spec_from_file_location("deep_engine_check", PATH)
dec = importlib.util.module_from_spec(spec)
spec.loader.exec_module(dec)


def sessions(n: int, mean: float, sd: float, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).normal(mean, sd, n)


def test_the_check_needs_both_no_difference_and_a_narrow_interval():
    ref = sessions(10, 100.0, 1.0, 0)
    assert dec.check(sessions(10, 100.0, 1.0, 1), ref)[3]  # tight and equal: holds
    p, _, _, ok = dec.check(sessions(10, 103.0, 1.0, 1), ref)  # 3% apart, tight: p small
    assert p < 0.05 and not ok
    p, ci, tol, ok = dec.check(sessions(10, 100.0, 30.0, 1), sessions(10, 100.0, 30.0, 0))
    assert p > 0.05 and tol < ci[1] - ci[0] and not ok  # equal means, too wide at S = 10


def metrics(n: int, mean: float, sd: float, seed: int) -> dict:
    return {k: sessions(n, mean, sd, seed + i) for i, (k, _) in enumerate(dec.METRICS)}


def test_the_calibration_counts_ordered_pairs_of_disjoint_groups_and_their_verdicts():
    # two seeds of 25 and 20 sessions an engine: groups of 10 -> 2 + 2 (a remainder left out)
    tight = [metrics(25, 100.0, 1.0, 0), metrics(20, 100.0, 1.0, 10)]
    wide = [metrics(25, 100.0, 40.0, 20), metrics(20, 100.0, 40.0, 30)]
    assert [len(dec.groups(d, 10)) for d in tight] == [2, 2]
    rows = dec.calibration(tight, wide)
    assert len(rows) == 5
    cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows[2:]]
    assert [c[:2] for c in cells] == [["gym against gym", "12"], ["fast against fast", "12"],
                                      ["fast against gym", "16"]]  # fmt: skip
    assert cells[0][-1] == "100%"  # the tight engine holds against itself, every pair
    assert cells[1][-1] == "0%" and cells[2][-1] == "0%"  # the wide one never does
