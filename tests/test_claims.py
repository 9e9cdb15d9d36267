"""The claims ledger (results/claims/RULES.md; ctrl-bench table claims): the definitions hold
RULES.md's 28 claims, 80 sub-claims and 89 tests; each test kind's verdict rule on synthetic
cases (RULES.md section 3); sub-claims and claims combined; Holm's step-down; admission of the
settling read's runs (section 5); and the whole table from a tiny runs folder, pending where
a study's runs are missing, byte-stable."""

import csv
import io
import json
import shutil
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from ctrl_bench import tables
from ctrl_bench.results import TableError
from ctrl_bench.studies import claims_studies as cs
from ctrl_bench.studies import registry
from ctrl_bench.studies.base import Found

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results"


def _normal(mean, sd, n, seed):
    return np.random.default_rng(seed).normal(mean, sd, n)


# --- the definitions ---------------------------------------------------------------------------


def test_the_definitions_hold_the_rules_claims_and_tests():
    defs = cs.definitions()
    claims = defs["claims"]
    assert [c["id"] for c in claims] == [f"C{i:02d}" for i in range(1, 29)]
    assert sum(len(c["subs"]) for c in claims) == 80
    specs = cs.specs(defs)
    assert len(specs) == 89 and len({s.key for s in specs}) == 89
    kinds = Counter(s.kind for s in specs)
    # RULES.md 2.4: 41 D/L/MC difference tests, 29 E/NI, 3 R, 9 P, 6 U, 1 O
    assert kinds["D"] + kinds["L"] + kinds["MC"] == 41
    assert kinds["E"] + kinds["NI"] == 29
    assert (kinds["R"], kinds["P"], kinds["U"], kinds["O"]) == (3, 9, 6, 1)
    for s in specs:  # every row and study a test names is defined
        assert s.data in defs["datasets"], s.key
        for side in ("a", "b"):
            if s.get(side):
                assert s.get(side) in defs["rows"], s.key
        if s.kind in ("D", "L", "MC", "P", "O"):
            assert s.get("side") in ("<", ">"), s.key
        if s.kind in ("E", "NI"):
            assert s.get("margin") > 0, s.key
    for step in defs["ladder"]:
        for data, row in (step["alone"], step["tutored"]):
            assert data in defs["datasets"] and row in defs["rows"]
    assert set(defs["crosscheck"]["tests"]) <= {s.key for s in specs}


def test_the_study_is_registered_after_the_thesis_tables():
    study = registry.get("claims")
    assert "claims" in registry.study_keys()
    assert study.order > registry.get("5.10").order
    # its select reads a results folder with claims/runs/ and nothing else
    assert cs.find_ledger(Found(RESULTS))[0].root == RESULTS
    assert cs.find_ledger(Found(RESULTS / "tabular")) == []


def test_a_folder_without_claims_runs_has_no_ledger(tmp_path):
    assert cs.find_ledger(Found(tmp_path)) == []
    with pytest.raises(TableError, match="no claims ledger"):
        tables.study_table("claims", tmp_path)


# --- the verdict rule, test kind by test kind (RULES.md section 3) -----------------------------


def test_a_difference_on_the_thesis_side_is_reproduced_the_other_contradicted():
    low, high = _normal(0, 1, 30, 1), _normal(3, 1, 30, 2)
    assert cs.diff_test(high, low, ">")["verdict"] == cs.REPRODUCED
    assert cs.diff_test(high, low, "<")["verdict"] == cs.CONTRADICTED
    assert cs.diff_test(low, high, "<")["verdict"] == cs.REPRODUCED
    same = cs.diff_test(_normal(0, 1, 30, 3), _normal(0.1, 1, 30, 4), ">")
    assert same["ci_low"] < 0 < same["ci_high"] and same["verdict"] == cs.INCONCLUSIVE
    r = cs.diff_test(high, low, ">")  # Welch's interval decides, the bootstrap's beside
    assert r["ci_low"] > 0 and r["boot_low"] > 0 and not r["disagree"]
    assert 0 < r["p_value"] < 1e-6


def test_a_difference_without_spread_is_exact():
    r = cs.diff_test([2.0, 2.0, 2.0], [1.0, 1.0, 1.0], ">")
    assert r["ci_low"] == r["ci_high"] == 1.0 and r["verdict"] == cs.REPRODUCED
    assert r["p_value"] is None


def test_intervals_that_disagree_are_flagged_and_welch_decides():
    # two sessions a row: Welch's interval is wide, the bootstrap's narrow
    r = cs.diff_test([3.0, 12.0], [0.0, 1.0], ">")
    assert r["verdict"] == cs.INCONCLUSIVE and r["boot_low"] > 0 and r["disagree"]


def test_equivalence_inside_and_outside_the_band():
    b = _normal(0, 1, 200, 6)
    a = b.copy()  # a - b is the shift; Welch's interval about +-0.2 around it
    assert cs.equivalence_test(a, b, 1.0)["verdict"] == cs.REPRODUCED
    assert cs.equivalence_test(a + 5, b, 1.0)["verdict"] == cs.CONTRADICTED
    assert cs.equivalence_test(a + 1, b, 1.0)["verdict"] == cs.INCONCLUSIVE  # straddles m
    wide = cs.equivalence_test([-10.0, 0.0, 10.0], [-10.0, 0.0, 10.0], 1.0)
    assert wide["verdict"] == cs.INCONCLUSIVE  # holds 0, but not inside the band
    assert cs.equivalence_verdict(-1.0, 1.0, 1.0) == cs.REPRODUCED  # the band's edges count
    assert cs.equivalence_verdict(1.01, 2.0, 1.0) == cs.CONTRADICTED


def test_noninferiority_reads_the_lower_end_only():
    b = _normal(0, 1, 200, 10)
    a = b.copy()
    assert cs.equivalence_test(a + 3, b, 1.0, one_sided=True)["verdict"] == cs.REPRODUCED
    assert cs.equivalence_test(a - 3, b, 1.0, one_sided=True)["verdict"] == cs.CONTRADICTED
    assert cs.equivalence_test(a - 1, b, 1.0, one_sided=True)["verdict"] == cs.INCONCLUSIVE
    assert cs.noninferiority_verdict(-0.9, 5.0, 1.0) == cs.REPRODUCED


def test_a_ratio_inside_and_outside_its_band():
    a, b = _normal(50, 2, 40, 11), _normal(100, 4, 40, 12)
    half = cs.ratio_test(a, b, (0.4, 0.6))
    assert abs(half["estimate"] - 0.5) < 0.02 and half["verdict"] == cs.REPRODUCED
    assert 0.4 <= half["ci_low"] < half["ci_high"] <= 0.6
    assert cs.ratio_test(a, b, (2, None))["verdict"] == cs.CONTRADICTED  # "> 2": far below
    assert cs.ratio_test(2.5 * b, b, (2, None))["verdict"] == cs.REPRODUCED
    assert cs.ratio_test(a, b, (None, 0.18))["verdict"] == cs.CONTRADICTED
    assert cs.ratio_test(a, b, (0.45, 0.5))["verdict"] == cs.INCONCLUSIVE  # straddles an edge
    # a baseline whose mean, or a resample's, is <= 0 gives no ratio
    assert cs.ratio_test(a, [-1.0, -2.0, 0.5], (0.4, 0.6))["verdict"] == cs.INCONCLUSIVE
    noisy = cs.ratio_test(a, [-10.0, 12.0, 1.0, 0.5], (0.4, 0.6))
    assert noisy["verdict"] == cs.INCONCLUSIVE and "resample" in noisy["note"]
    # paired: sessions resampled with both of their values; the same seed every time
    paired = cs.ratio_test(a, 2 * a, (0.4, 0.6), paired=True)
    assert paired["ci_low"] == pytest.approx(0.5) and paired["verdict"] == cs.REPRODUCED
    assert cs.ratio_ci(a, b) == cs.ratio_ci(a, b)


def test_a_share_against_one_half():
    assert cs.share_test([0] * 18 + [1] * 2, "<")["verdict"] == cs.REPRODUCED
    assert cs.share_test([1] * 18 + [0] * 2, "<")["verdict"] == cs.CONTRADICTED
    assert cs.share_test([1] * 18 + [0] * 2, ">")["verdict"] == cs.REPRODUCED
    few = cs.share_test([0, 0, 0], "<")  # 0/3: Clopper-Pearson [0, 0.71] holds 1/2
    assert few["verdict"] == cs.INCONCLUSIVE and few["ci_high"] > 0.5
    assert cs.clopper_pearson(3, 20) == pytest.approx((0.03207, 0.37893), abs=1e-4)


def test_a_universal_claim_falls_to_one_counterexample():
    assert cs.universal_test(0, 36)["verdict"] == cs.REPRODUCED
    one = cs.universal_test(1, 10_000)
    assert one["verdict"] == cs.CONTRADICTED and one["breaks"] == 1
    assert one["ci_low"] > 0.999  # the share that keeps it, reported beside


def test_the_logrank_test_reads_censored_times():
    sooner = [12, 15, 11, 14, 13, 12, 16, 11, 13, 14]
    later = [40, 55, None, 48, None, 60, 44, None, 52, 47]  # None: never, censored at E = 100
    r = cs.logrank_test(sooner, later, 100, 100, "<")
    assert r["statistic"] > 0 and r["p_value"] < 0.05 and r["verdict"] == cs.REPRODUCED
    assert r["km_a"] == 13 and r["km_b"] == 52
    assert r["estimate"] < 0  # Welch's on the times counted as E beside
    assert cs.logrank_test(later, sooner, 100, 100, "<")["verdict"] == cs.CONTRADICTED
    alike = cs.logrank_test(sooner, list(reversed(sooner)), 100, 100, "<")
    assert alike["verdict"] == cs.INCONCLUSIVE
    never = cs.logrank_test([None, None], [None, None], 100, 100, "<")
    assert never["p_value"] is None and never["verdict"] == cs.INCONCLUSIVE


def test_a_bound_on_one_mean():
    assert cs.bound_test(_normal(7, 1, 20, 13), 10)["verdict"] == cs.REPRODUCED
    assert cs.bound_test(_normal(13, 1, 20, 14), 10)["verdict"] == cs.CONTRADICTED
    assert cs.bound_test([9.0, 11.0, 9.5], 10)["verdict"] == cs.INCONCLUSIVE


def test_sub_claims_and_claims_combine_their_parts():
    R, C, I, P = cs.REPRODUCED, cs.CONTRADICTED, cs.INCONCLUSIVE, cs.PENDING
    assert cs.combine([R, R]) == R
    assert cs.combine([R, I]) == I
    assert cs.combine([C, I]) == C
    assert cs.combine([R, C]) == cs.IN_PART
    assert cs.combine([cs.IN_PART, I]) == cs.IN_PART
    assert cs.combine([R, P]) == P  # never a guess while runs are missing
    assert cs.combine([cs.NO_READ, R]) == R  # a part without a read counts for nothing
    assert cs.combine([cs.NO_READ]) == cs.NO_READ


def test_holm_steps_down():
    kept = cs.holm({"a": 0.001, "b": 0.02, "c": 0.03, "d": 0.5})
    assert kept == {"a": True, "b": False, "c": False, "d": False}
    assert cs.holm({"a": 0.01, "b": 0.02}) == {"a": True, "b": True}


def test_the_power_helpers():
    assert cs.s_share() == 15  # RULES.md 4.1
    assert cs.share_power(15) >= 0.8 > cs.share_power(14)
    assert cs.equiv_power(1.0, 1.0, 1.0, 200) > cs.equiv_power(1.0, 1.0, 1.0, 20)
    assert cs.bound_power(8.0, 1.0, 10.0, 3) < cs.bound_power(8.0, 1.0, 10.0, 10)
    assert cs.sig(1234.5) == "1230" and cs.sig(0.012345) == "0.0123"
    assert cs.sig(-2.5, sign=True) == "-2.50" and cs.sig(2.5, sign=True) == "+2.50"


# --- the table from a tiny runs folder -----------------------------------------------------------

TINY = {
    "rules_commit": "0000000",
    "rules_date": "2026-01-01T00:00:00+00:00",
    "datasets": {
        "tab": {
            "title": "a tiny table",
            "thesis": "committed/tab",
            "thesis_S": "3",
            "settling": {"folder": "claims/runs/tab", "S": 12, "seed": 7, "episodes": 30,
                         "steps": 10, "engine": "fast"},  # fmt: skip
        },
        "later": {
            "title": "not run yet",
            "thesis": None,
            "thesis_S": "-",
            "settling": {"folder": "claims/runs/later", "S": 4, "seed": 8, "episodes": 30,
                         "steps": 10, "engine": "fast"},  # fmt: skip
        },
    },
    "rows": {
        "base": {"label": "QL", "match": {"algo.name": "ql"}},
        "tutored": {"label": "pCTQL (ω = 0.1)", "match": {"algo.name": "pctql", "omega": 0.1}},
    },
    "claims": [
        {"id": "X01", "source": "Table 1", "claim": "the tutor helps",
         "thesis": "it says so", "subs": [
             {"id": "X01a", "tests": [{"kind": "D", "data": "tab", "a": "tutored", "b": "base",
                                       "metric": "J_avg", "side": ">"}]},
             {"id": "X01b", "tests": [{"kind": "L", "data": "tab", "a": "tutored", "b": "base",
                                       "metric": "E_t", "side": "<"}]}]},
        {"id": "X02", "source": "Fig. 1", "claim": "the tutor is let go", "thesis": "so",
         "subs": [{"id": "X02", "tests": [{"kind": "U", "data": "tab", "a": "tutored",
                                           "what": "late share < 0.001",
                                           "all": [["tutor_late", "<", 0.001]]}]}]},
        {"id": "X03", "source": "Fig. 2", "claim": "it settles", "thesis": "so",
         "subs": [{"id": "X03", "tests": [{"kind": "P", "data": "tab", "a": "tutored",
                                           "metric": "settles", "side": ">", "what": "k_s"}]}]},
        {"id": "X04", "source": "Table 2", "claim": "later", "thesis": "so",
         "subs": [{"id": "X04", "tests": [{"kind": "D", "data": "later", "a": "tutored",
                                           "b": "base", "metric": "J_avg", "side": ">"}]}]},
    ],
}  # fmt: skip


def _write_run(
    folder: Path, algo: str, seed: int, sessions: int, good: bool, session=None, env="toy"
):
    """A run of ``sessions`` sessions (or its one ``session``) of 30 episodes of 10 steps; the
    good ones earn more, hold the goal streak from episode 1, stop calling the tutor and
    settle."""
    folder.mkdir(parents=True)
    cfg = {"env": {"name": env, "x_max": 1.0},
           "algo": {"name": algo}, "omega": 0.1, "sessions": sessions, "episodes": 30,
           "steps": 10, "seed": seed, "engine": "fast", "session": session}  # fmt: skip
    (folder / "config.yaml").write_text(yaml.safe_dump(cfg))
    rng = np.random.default_rng(seed + (1 if good else 2) + 10 * (session or 0))
    ep, ctl = [], []
    for s in range(sessions) if session is None else [session]:
        start = 1 if good else 10 + s % 5
        for e in range(1, 31):
            goal = int(e >= start and (good or s % 4 != 0))  # a quarter never get there
            ret = (5.0 if good else 0.0) + rng.normal(0, 1)
            tutor = 0.0 if good and e > 20 else 0.3
            ep.append((s, e, ret, 10, goal, tutor, 0.0, 0.0))
        ctl.append((s, 4 if good else None, 0.1 if good else None, ret))
    cols = ["session", "episode", "return", "length", "goal", "tutor_share", "random_share",
            "explore_share"]  # fmt: skip
    pd.DataFrame(ep, columns=cols).to_csv(folder / "episodes.csv", index=False)
    pd.DataFrame(ctl, columns=["session", "k_s", "e_s", "J_greedy"]).to_csv(
        folder / "control.csv", index=False
    )
    record = {"status": "finished", "started": "2026-06-01T00:00:00+00:00"}
    (folder / "run.json").write_text(json.dumps(record))


@pytest.fixture
def tiny(tmp_path, monkeypatch):
    """A results folder with the tiny ledger's committed (S = 3) and settling (S = 12) runs:
    at the thesis's S the tutored row is the worse one, at the settling S the better."""
    root = tmp_path / "results"
    # another env name than the new runs': the report's study of any env draws each apart
    _write_run(root / "committed/tab/row=ql", "ql", 0, 3, good=True, env="toy_committed")
    _write_run(root / "committed/tab/row=pctql", "pctql", 0, 3, good=False, env="toy_committed")
    _write_run(root / "claims/runs/tab/row=ql", "ql", 7, 12, good=False)
    _write_run(root / "claims/runs/tab/row=pctql", "pctql", 7, 12, good=True)
    monkeypatch.setattr(cs, "definitions", lambda: TINY)
    return root


def _verdicts(frame: pd.DataFrame, read: str) -> dict:
    mine = frame[frame["read"] == read]
    return dict(zip(mine["test"], mine["verdict"], strict=True))


def test_the_table_reads_both_reads_and_waits_for_missing_runs(tiny):
    doc = tables.study_table("claims", tiny)
    frame = doc.frame
    assert _verdicts(frame, "settling") == {
        "X01a": cs.REPRODUCED, "X01b": cs.REPRODUCED, "X02": cs.REPRODUCED,
        "X03": cs.REPRODUCED, "X04": cs.PENDING,
    }  # fmt: skip
    thesis = _verdicts(frame, "thesis-S")
    assert thesis["X01a"] == cs.CONTRADICTED and thesis["X02"] == cs.CONTRADICTED
    assert thesis["X04"] == cs.NO_READ
    x01 = frame[(frame["read"] == "settling") & (frame["test"] == "X01a")].iloc[0]
    assert x01["S_a"] == 12 and x01["ci_low"] > 0 and x01["holm"] == "survives"
    assert x01["claim_verdict"] == cs.REPRODUCED
    md = doc.render("md")
    assert "| X04 | Table 2 | later |" in md and "pending (runs not finished)" in md
    assert "## Verdicts per claim" in md and "## Counts" in md
    counts = cs.counts({"tests": frame, **_agg(frame)})
    settling = counts[(counts["read"] == "settling") & (counts["level"] == "claims")].iloc[0]
    assert (settling["reproduced"], settling["pending"]) == (3, 1)
    # the tidy CSV: one line per (test, read), the same bytes every time
    text = doc.render("csv")
    assert len(list(csv.DictReader(io.StringIO(text)))) == 10
    assert tables.study_table("claims", tiny).render("csv") == text
    assert tables.study_table("claims", tiny).render("md") == md


def _agg(frame):
    subs, claims = cs._aggregate(frame, TINY)
    return {"subs": subs, "claims": claims}


def test_runs_the_rules_do_not_admit_are_named(tiny):
    cfg_path = tiny / "claims/runs/tab/row=ql/config.yaml"
    cfg = yaml.safe_load(cfg_path.read_text())
    cfg["seed"] = 99
    cfg_path.write_text(yaml.safe_dump(cfg))
    frame = tables.study_table("claims", tiny).frame
    v = _verdicts(frame, "settling")
    assert v["X01a"].startswith("not admitted") and "seed=99" in v["X01a"]
    assert v["X03"] == cs.REPRODUCED  # the other row's tests stand


def test_a_study_packed_in_part_is_pending(tiny):
    # the row trained session by session (one folder each, as the lander's batches), 7 of the
    # 12 packed so far
    shutil.rmtree(tiny / "claims/runs/tab/row=ql")
    for k in range(7):
        _write_run(tiny / f"claims/runs/tab/row=ql,session={k}", "ql", 7, 12, False, session=k)
    frame = tables.study_table("claims", tiny).frame
    v = _verdicts(frame, "settling")
    assert v["X01a"] == v["X01b"] == cs.PENDING and v["X03"] == cs.REPRODUCED
    note = frame[(frame["read"] == "settling") & (frame["test"] == "X01a")]["note"].iloc[0]
    assert note == "7 of 12 sessions packed"
    for k in range(7, 12):  # all packed: read
        _write_run(tiny / f"claims/runs/tab/row=ql,session={k}", "ql", 7, 12, False, session=k)
    v = _verdicts(tables.study_table("claims", tiny).frame, "settling")
    assert v["X01a"] == cs.REPRODUCED
    _write_run(tiny / "claims/runs/tab/row=ql,session=3,again", "ql", 7, 12, False, session=3)
    v = _verdicts(tables.study_table("claims", tiny).frame, "settling")
    assert v["X01a"] == "not admitted: a session of QL appears twice"


# --- the committed runs ----------------------------------------------------------------------


def test_a_committed_test_reads_as_the_committed_tables_do():
    defs = cs.definitions()
    ctx = cs.Context(cs.Reader(RESULTS), defs, tables.paper_values())
    spec = next(s for s in cs.specs(defs) if s.key == "C05a")
    r = cs.evaluate(spec, ctx, "thesis-S")
    # Table 5.1's pCTQL (ω = 0.1) - (ω = 0.001), J_avg, at the committed S = 10
    committed = pd.read_csv(RESULTS / "tabular" / "table5_1.csv")
    rows = committed[committed["metric"] == "J_avg"].set_index("row")["mean"]
    diff = rows["pCTQL (ω = 0.1)"] - rows["pCTQL (ω = 0.001)"]
    assert r["estimate"] == pytest.approx(diff, rel=1e-5)  # the CSV has 6 digits
    assert (r["S_a"], r["S_b"], r["verdict"]) == (10, 10, cs.REPRODUCED)
    assert 0.99 < r["power"] <= 1.0


def test_the_report_page_has_the_ledger_only_where_its_runs_are(tiny, tmp_path):
    from ctrl_bench import report

    page = report.build(tiny)
    assert '<section id="t-claims">' in page and "pending (runs not finished)" in page
    plain = tmp_path / "plain"
    shutil.copytree(tiny / "committed", plain)  # runs, but no claims/runs/ under the folder
    assert '<section id="t-claims">' not in report.build(plain)
