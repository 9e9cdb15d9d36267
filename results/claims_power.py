"""Sessions per row for the claims ledger (results/claims/RULES.md), chosen by power from the
committed runs.

    .venv/bin/python results/claims_power.py            # the tables RULES.md quotes
    .venv/bin/python results/claims_power.py --tests    # and every sub-test's own S

Reads only committed files: the tables' CSVs (the thesis's printed means and stds are in
them) and the packed runs under results/ (per-session records). For every sub-test of the
ledger it computes the sessions per row at which the test has 80% power, by the rules of
RULES.md, section 4:

- difference (Welch) and log-rank sub-tests: the S at which Welch's test (two-sided,
  alpha = 0.05) finds the thesis's own difference with 80% power, once from the thesis's
  printed stds (as results/statistics/power.md) and once from the committed runs' stds
  (times censored at the budget, as the ledger reads them); the larger of the two;
- equivalence (non-inferiority) sub-tests: the S at which the 95% Welch interval lies inside
  the margin (above -margin) with 80% probability when the true difference is 0, from the
  committed runs' stds;
- share sub-tests: the S at which the 95% Clopper-Pearson interval excludes 1/2 with 80%
  probability when the true share is 0.15 (or 0.85); universal sub-tests: the S at which an
  unbroken record bounds the share of failures below 10% (95% Clopper-Pearson);
- level (ratio) sub-tests: the S at which the 95% interval of the ratio lies inside the band
  with 80% probability when the true ratio is the thesis's (normal approximation of the log
  ratio, from the committed runs' coefficients of variation).

Then per study: the largest S any of its sub-tests needs, raised to the issue's floor and cut
at the cap (the sub-tests that need more are listed: underpowered at the cap), and its cost by
the cost model of RULES.md.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import pandas as pd
import yaml
from scipy import stats as st

from ctrl_bench.metrics import average_return_after, terminal_episode
from ctrl_bench.stats import sessions_needed, welch_power
from ctrl_bench.studies.claims_studies import (
    POWER,
    UNIVERSAL_S,
    _smallest,
    equiv_power,
    ratio_power,
    s_equiv,
    s_ratio,
    s_share,
)

R = Path(__file__).resolve().parent

# --- the committed per-session records ----------------------------------------------------


def _sessions(run: Path) -> pd.DataFrame:
    """Per session: E_t (None when never), E_t censored at E, J_avg, J_avg,t, J_late (the mean
    return of the last E/10 episodes), the mean tutor share of the last E/10 episodes, and k_s
    (censored at N), e_s, J_greedy from control.csv."""
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    e, n = int(cfg["episodes"]), int(cfg["steps"])
    ep = pd.read_csv(run / "episodes.csv.gz")
    out = []
    for s, g in ep.groupby("session"):
        g = g.sort_values("episode")
        ret, e_t = g["return"].to_numpy(), terminal_episode(g["goal"].to_numpy())
        out.append({
            "session": int(s), "E_t": e_t, "E_t_c": e_t if e_t is not None else e,
            "J_avg": float(ret.mean()), "J_avg_t": average_return_after(ret, e_t),
            "J_late": float(ret[-max(1, e // 10):].mean()),
            "tutor_late": float(g["tutor_share"].to_numpy()[-max(1, e // 10):].mean()),
        })  # fmt: skip
    df = pd.DataFrame(out)
    if (run / "control.csv").exists():
        ctl = pd.read_csv(run / "control.csv")
        df = df.merge(ctl, on="session", how="left")
        df["k_s_c"] = df["k_s"].fillna(n)
    return df


def _pool(*globs: str) -> pd.DataFrame:
    runs = sorted({p for g in globs for p in R.glob(g) if (p / "episodes.csv.gz").exists()})
    if not runs:
        raise SystemExit(f"no packed runs for {globs}")
    return pd.concat([_sessions(p).assign(run=str(p.relative_to(R))) for p in runs])


def _csv(path: str) -> pd.DataFrame:
    return pd.read_csv(R / path).set_index(["row", "metric"])


TAB = "tabular/runs/table5_{}/row={}"
FAST = "deep/fast/runs/table5_{}/row={}"
REF = "deep/runs/table5_{}/row={}"
ROWS_38 = ["ql", "ctql", "pctql_0.001", "pctql_0.005", "pctql_0.01", "pctql_0.05", "pctql_0.1"]
ROWS_39 = ["ql", "pctql_0.001", "pctql_0.005", "pctql_0.01", "pctql_0.05", "pctql_0.1"]
LABEL = (
    {"ql": "QL", "ctql": "CTQL", "dqn": "DQN"}
    | {f"pctql_{w}": f"pCTQL (ω = {w})" for w in ("0.001", "0.005", "0.01", "0.05", "0.1")}
    | {f"ctdqn_{w}": f"CT-DQN (ω = {w})" for w in ("0.01", "0.05", "0.1")}
)


def load() -> dict:
    d = {"t51": {r: _pool(TAB.format(1, r)) for r in ROWS_38},
         "t52": {r: _pool(TAB.format(2, r)) for r in ROWS_39}}  # fmt: skip
    deep = ["dqn", "ctdqn_0.01", "ctdqn_0.05", "ctdqn_0.1"]
    # deep rows: every committed session of the row at the table's config, on either engine
    d["t55"] = {r: _pool(FAST.format(5, r), REF.format(5, r)) for r in deep}
    d["t55"]["dqn"] = pd.concat([d["t55"]["dqn"], _pool("deep/engine_check/runs*/*")])
    d["t57"] = {r: _pool(FAST.format(7, r), REF.format(7, r) + ",session=*") for r in deep}
    d["ladder"] = {t: _pool(f"beyond/tutor_quality/runs/ctdqn/tutor={t}")
                   for t in ("lunar_vertical_0.25", "lunar_heuristic")}  # fmt: skip
    d["herd"] = {a: _pool(f"herding/runs/{a}") for a in ("tutor", "ql", "ctql")}
    d["car"] = {r: _pool(REF.format(9, r) + ",session=*") for r in ("dqn", "ctdqn_0.05")}
    d["csv"] = {k: _csv(f"tabular/table5_{k}.csv") for k in (1, 2, 3, 4)} | {
        k: _csv(f"deep/table5_{k}.csv") for k in (5, 6, 7, 8)} | {
        9: _csv("carracing/table5_9.csv"), 10: _csv("carracing/table5_10.csv")}  # fmt: skip
    return d


# --- power: the helpers live with the ledger's study (ctrl_bench.studies.claims_studies) -------


def _std(x) -> float:
    x = pd.Series(x, dtype=float).dropna()
    return float(x.std(ddof=1))


def _thesis(tab, row, metric):
    rec = tab.loc[(row, metric)]
    return float(rec["thesis_mean"]), float(rec["thesis_std"])


# --- the ledger's sub-tests --------------------------------------------------------------------


def tests(d: dict) -> list[dict]:
    out: list[dict] = []

    def diff(cid, study, a, b, metric, thesis_d, t_sd, ours, kind="Welch", scale_shared=True):
        """A difference sub-test: thesis_d the thesis's difference a - b, t_sd its two stds
        (None: not printed), ours the two committed samples (None: no committed sample)."""
        s_t = sessions_needed(thesis_d, *t_sd) if t_sd else None
        s_o = sessions_needed(thesis_d, _std(ours[0]), _std(ours[1])) if (
            ours is not None and scale_shared) else None  # fmt: skip
        need = max([s for s in (s_t, s_o) if s is not None], default=None)
        sds = [x for x in ((tuple(t_sd) if t_sd else None),
                           ((_std(ours[0]), _std(ours[1])) if ours is not None and scale_shared
                            else None)) if x is not None]  # fmt: skip
        power = lambda n: min(welch_power(thesis_d, x[0], n, x[1], n) for x in sds)  # noqa: E731
        out.append(dict(claim=cid, study=study, test=kind, compared=f"{a} - {b}",
                        metric=metric, thesis_diff=thesis_d, S_thesis_sd=s_t, S_our_sd=s_o,
                        S_needed=need, power=power))  # fmt: skip

    def equiv(cid, study, a, b, metric, margin, ours, one_sided=False, what=""):
        s1, s2 = _std(ours[0]), _std(ours[1])
        need = s_equiv(margin, s1, s2, one_sided)
        out.append(dict(claim=cid, study=study,
                        test="non-inferiority" if one_sided else "equivalence",
                        compared=f"{a} - {b}", metric=metric, thesis_diff=None,
                        margin=f"{'-' if one_sided else '±'}{margin:.3g} ({what})",
                        S_needed=need,
                        power=lambda n: equiv_power(margin, s1, s2, n, one_sided)))  # fmt: skip

    def fixed(cid, study, kind, compared, metric, need):
        out.append(dict(claim=cid, study=study, test=kind, compared=compared, metric=metric,
                        S_needed=need))  # fmt: skip

    c = d["csv"]
    # Chapter 4: mpQL (universal claims)
    fixed("C01", "mpql", "universal", "mpQL", "exploration share, last episode", UNIVERSAL_S)
    fixed("C02", "mpql", "universal", "mpQL", "greedy: in G before k_s, e_s < d_bar", UNIVERSAL_S)
    # Tables 5.1, 5.3 (reward 3.8)
    t = d["t51"]
    for cid, r in (("C03a", "ctql"), ("C03b", "pctql_0.05")):
        (m1, s1), (m0, s0) = _thesis(c[1], LABEL[r], "E_t"), _thesis(c[1], "QL", "E_t")
        diff(
            cid,
            "t51",
            LABEL[r],
            "QL",
            "E_t",
            m1 - m0,
            (s1, s0),
            (t[r]["E_t_c"], t["ql"]["E_t_c"]),
            "log-rank",
        )
    for cid, r in (("C04a", "ctql"), ("C04b", "pctql_0.01")):
        (m1, s1), (m0, s0) = _thesis(c[1], LABEL[r], "J_avg"), _thesis(c[1], "QL", "J_avg")
        diff(
            cid,
            "t51",
            LABEL[r],
            "QL",
            "J_avg",
            m1 - m0,
            (s1, s0),
            (t[r]["J_avg"], t["ql"]["J_avg"]),
        )
    for cid, m in (("C05a", "J_avg"), ("C05b", "J_avg_t")):
        (m1, s1) = _thesis(c[1], LABEL["pctql_0.1"], m)
        (m0, s0) = _thesis(c[1], LABEL["pctql_0.001"], m)
        diff(
            cid,
            "t51",
            LABEL["pctql_0.1"],
            LABEL["pctql_0.001"],
            m,
            m1 - m0,
            (s1, s0),
            (t["pctql_0.1"][m], t["pctql_0.001"][m]),
        )
    fixed("C06", "t51", "universal", "CTQL", "tutor share, last E/10 episodes", UNIVERSAL_S)
    # Tables 5.2, 5.4 (reward 3.9)
    t = d["t52"]
    ql_et = float(t["ql"]["E_t_c"].mean())
    equiv(
        "C07",
        "t52",
        LABEL["pctql_0.01"],
        "QL",
        "E_t",
        0.2 * ql_et,
        (t["pctql_0.01"]["E_t_c"], t["ql"]["E_t_c"]),
        what="20% of QL's mean",
    )
    subs = [("C08a", "pctql_0.01", "J_avg"), ("C08b", "pctql_0.01", "J_avg_t")] + [
        (f"C08{x}", f"pctql_{w}", "J_avg")
        for x, w in zip("cdef", ("0.001", "0.005", "0.05", "0.1"), strict=True)
    ]
    for cid, r, m in subs:
        (m1, s1), (m0, s0) = _thesis(c[2], LABEL[r], m), _thesis(c[2], "QL", m)
        diff(cid, "t52", LABEL[r], "QL", m, m1 - m0, (s1, s0), (t[r][m], t["ql"][m]))
    # k_s equivalence, both rewards
    for key, rows, letters in (("t51", ROWS_38[1:], "abcdef"), ("t52", ROWS_39[1:], "ghijk")):
        t = d[key]
        base = float(t["ql"]["k_s_c"].mean())
        for x, r in zip(letters, rows, strict=True):
            equiv(
                f"C09{x}",
                key,
                LABEL[r],
                "QL",
                "k_s (censored at N)",
                0.2 * base,
                (t[r]["k_s_c"], t["ql"]["k_s_c"]),
                what="20% of QL's mean",
            )
    # lowest e_s/x_max: the thesis's standardised difference (x_max unstated: scales differ)
    for cid, key, tab, best, rows in (
        ("C10a", "t51", c[3], "ctql", ROWS_38),
        ("C10b", "t52", c[4], "pctql_0.01", ROWS_39),
    ):
        for r in rows:
            if r == best:
                continue
            (m1, s1), (m0, s0) = (
                _thesis(tab, LABEL[best], "e_s_over_xmax"),
                _thesis(tab, LABEL[r], "e_s_over_xmax"),
            )
            diff(
                cid,
                key,
                LABEL[best],
                LABEL[r],
                "e_s/x_max",
                m1 - m0,
                (s1, s0),
                None,
                scale_shared=False,
            )
    fixed(
        "C11a", "tutors", "universal", "pendulum tutor alone", "E_t never, k_s never", UNIVERSAL_S
    )
    fixed("C11b", "alone", "share", "lander tutor alone (episodes)", "return >= 200", s_share())
    # Tables 5.5, 5.6 (deep pendulum)
    t, ct = d["t55"], ("ctdqn_0.01", "ctdqn_0.05", "ctdqn_0.1")
    dqn = t["dqn"]
    for x, r in zip("abc", ct, strict=True):
        equiv(
            f"C12{x}",
            "t55",
            LABEL[r],
            "DQN",
            "E_t",
            0.2 * float(dqn["E_t_c"].mean()),
            (t[r]["E_t_c"], dqn["E_t_c"]),
            what="20% of DQN's mean",
        )
    for x, r in zip("def", ct, strict=True):
        equiv(
            f"C12{x}",
            "t55",
            LABEL[r],
            "DQN",
            "J_avg",
            0.1 * abs(float(dqn["J_avg"].mean())),
            (t[r]["J_avg"], dqn["J_avg"]),
            one_sided=True,
            what="10% of |DQN's mean|",
        )
    i = 0
    for m, share, what in (("k_s_c", 0.2, "20%"), ("e_s", 0.2, "20%"), ("J_greedy", 0.1, "10%")):
        for r in ct:
            equiv(
                f"C13{'abcdefghi'[i]}",
                "t55",
                LABEL[r],
                "DQN",
                m,
                share * abs(float(dqn[m].mean())),
                (t[r][m], dqn[m]),
                what=f"{what} of DQN's mean",
            )
            i += 1
    # Tables 5.7, 5.8 (lander, fast engine)
    t = d["t57"]
    for cid, r in (("C14a", "ctdqn_0.01"), ("C14b", "ctdqn_0.05")):
        (m1, s1), (m0, s0) = _thesis(c[7], LABEL[r], "E_t"), _thesis(c[7], "DQN", "E_t")
        diff(
            cid,
            "t57",
            LABEL[r],
            "DQN",
            "E_t",
            m1 - m0,
            (s1, s0),
            (t[r]["E_t_c"], t["dqn"]["E_t_c"]),
            "log-rank",
        )
    # level claims: power for the interval of the ratio to lie in the band at the thesis's ratio
    for cid, m, lo, hi, r_true, what in (
        ("C15", "E_t_c", 0.4, 0.6, 324 / 665, "E_t ratio in [0.4, 0.6]"),
        ("C16", "J_avg", 2.0, math.inf, 155.7 / 60.1, "J_avg ratio > 2"),
    ):
        x, y = t["ctdqn_0.05"][m], t["dqn"][m]
        cv1, cv2 = _std(x) / float(x.mean()), _std(y) / float(y.mean())
        out.append(
            dict(
                claim=cid,
                study="t57",
                test="level (ratio)",
                compared="CT-DQN (ω = 0.05) / DQN",
                metric=what,
                thesis_diff=r_true,
                S_needed=s_ratio(r_true, lo, hi, cv1, cv2),
                power=lambda n, a=(r_true, lo, hi, cv1, cv2): ratio_power(*a, n),
            )
        )
    for cid, r in (("C17a", "ctdqn_0.01"), ("C17b", "ctdqn_0.05")):
        equiv(
            cid,
            "t57",
            LABEL[r],
            "DQN",
            "J_avg_t",
            0.1 * float(t["dqn"]["J_avg_t"].mean()),
            (t[r]["J_avg_t"], t["dqn"]["J_avg_t"]),
            what="10% of DQN's mean",
        )
    fixed("C18", "t57", "share", "CT-DQN (ω = 0.1)", "goal streak held within E", s_share())
    fixed("C19a", "t57", "share", "DQN", "snapshot lands (k_s exists)", s_share())
    for x, r in zip("bcd", ("ctdqn_0.01", "ctdqn_0.05", "ctdqn_0.1"), strict=True):
        fixed(f"C19{x}", "t57", "share", LABEL[r], "snapshot lands (k_s exists)", s_share())
    for x, r in zip("efg", ("ctdqn_0.01", "ctdqn_0.05", "ctdqn_0.1"), strict=True):
        (m1, s1), (m0, s0) = _thesis(c[8], LABEL[r], "J_greedy"), _thesis(c[8], "DQN", "J_greedy")
        diff(
            f"C19{x}",
            "t57",
            LABEL[r],
            "DQN",
            "J_greedy",
            m1 - m0,
            (s1, s0),
            (t[r]["J_greedy"], t["dqn"]["J_greedy"]),
        )
    # ω = 0.1's late return below ω = 0.05's: the thesis prints no late return; its nearest
    # printed difference stands in (lander J_avg, pendulum J_avg,t)
    (m1, s1), (m0, s0) = (
        _thesis(c[7], LABEL["ctdqn_0.1"], "J_avg"),
        _thesis(c[7], LABEL["ctdqn_0.05"], "J_avg"),
    )
    diff(
        "C20a",
        "t57",
        LABEL["ctdqn_0.1"],
        LABEL["ctdqn_0.05"],
        "J_late",
        m1 - m0,
        None,
        (d["t57"]["ctdqn_0.1"]["J_late"], d["t57"]["ctdqn_0.05"]["J_late"]),
    )
    (m1, s1), (m0, s0) = (
        _thesis(c[5], LABEL["ctdqn_0.1"], "J_avg_t"),
        _thesis(c[5], LABEL["ctdqn_0.05"], "J_avg_t"),
    )
    diff(
        "C20b",
        "t55",
        LABEL["ctdqn_0.1"],
        LABEL["ctdqn_0.05"],
        "J_late",
        m1 - m0,
        None,
        (d["t55"]["ctdqn_0.1"]["J_late"], d["t55"]["ctdqn_0.05"]["J_late"]),
    )
    # Tables 5.9, 5.10 (car racing: S stays 2; the S a settling verdict needs)
    t = d["car"]
    (m1, s1), (m0, s0) = _thesis(c[9], LABEL["ctdqn_0.05"], "J_avg"), _thesis(c[9], "DQN", "J_avg")
    diff(
        "C21a",
        "car",
        LABEL["ctdqn_0.05"],
        "DQN",
        "J_avg",
        m1 - m0,
        (s1, s0),
        (t["ctdqn_0.05"]["J_avg"], t["dqn"]["J_avg"]),
    )
    (m1, s1), (m0, s0) = (
        _thesis(c[10], LABEL["ctdqn_0.05"], "J_greedy"),
        _thesis(c[10], "DQN", "J_greedy"),
    )
    diff(
        "C21b",
        "car",
        LABEL["ctdqn_0.05"],
        "DQN",
        "J_greedy",
        m1 - m0,
        (s1, s0),
        (t["ctdqn_0.05"]["J_greedy"], t["dqn"]["J_greedy"]),
    )
    # herding
    for cid, who in (("C22a", "tutor alone"), ("C22b", "QL, E = 5000"), ("C23", "CTQL, episode 1")):
        fixed(cid, "herding", "share", who, "target settled in the goal", s_share())
    h = d["herd"]["ctql"]
    dt = 0.05
    after = (h["k_s_c"] * dt).to_numpy()
    m, s = float(after.mean()), _std(after)
    need = _smallest(
        lambda n: st.norm.cdf((10 - m) / (s / math.sqrt(n)) - st.t.ppf(0.975, n - 1)) >= POWER
    )
    fixed(
        "C24a", "herding", "level (one sample)", "CTQL, E = 200", "mean settling time < 10 s", need
    )
    fixed(
        "C24b", "herding", "level", "CTQL, E = 200 / episode 1", "settling-time ratio <= 0.18", None
    )
    # tutor quality: the thesis prints no size; half the thesis's lander gain at ω = 0.05
    lad = d["ladder"]
    for x, m, gain in (("a", "J_avg", 155.7 - 60.1), ("b", "J_greedy", 189.8 - (-82.5))):
        diff(
            f"C25{x}",
            "ladder",
            "heuristic",
            "K_y x 0.25",
            m,
            gain / 2,
            None,
            (lad["lunar_heuristic"][m], lad["lunar_vertical_0.25"][m]),
        )
    # Chapter 6: 10,000 samples (the size), not chosen by power
    for cid in ("C26a", "C26b", "C26c", "C27a", "C27b", "C27c", "C28a", "C28b", "C28c"):
        fixed(cid, "epidemic", "Monte Carlo", "scenarios", "Table 6.2", None)
    return out


# --- the studies ---------------------------------------------------------------------------------

# study: (what, rows, floor, cap, CPU-seconds per session, packed kB per session). Costs from
# the committed runs' run.json / PROVENANCE.md on this 2-core machine (RULES.md, section 4):
# tabular 97.3 s x 2 cores / 130 sessions; mpQL 4.9 s x 2 / 10; deep pendulum (fast) 51 s x 2
# / 12; lander (fast) 983 s x 2 / 12; ladder 826 s x 2 / 9; lander (reference) 19-29 min a
# session; herding 590 s / 3 (QL), 17 s / 3 (CTQL), 3 s / 3 (tutor), averaged over its 3 rows;
# Table 6.2 about 13 s x 2 processes a scenario; car racing 11.8-13.4 h a session.
STUDIES = {
    "mpql": ("mpQL, Figures 4.1-4.2", 1, 30, 200, 1.0, 25),
    "t51": ("Tables 5.1/5.3, reward (3.8)", 7, 30, 60, 1.5, 85),
    "t52": ("Tables 5.2/5.4, reward (3.9)", 6, 30, 60, 1.5, 85),
    "tutors": ("pendulum tutor alone and random, E = 100", 2, 30, 36, 0.1, 2),
    "t55": ("Tables 5.5/5.6, deep pendulum, fast engine", 4, 30, 250, 8.5, 6),
    "t57": ("Tables 5.7/5.8, lander, fast engine", 4, 20, 60, 164.0, 35),
    "t57ref": (
        "Tables 5.7/5.8, DQN and CT-DQN (ω = 0.05), reference engine",
        2,
        10,
        10,
        1500.0,
        35,
    ),
    "ladder": ("tutor-quality ladder, 3 new tutors (fast engine)", 3, 10, 30, 184.0, 35),
    "alone": ("the 4 lander tutors alone: S counts episodes (1 session)", 4, 100, 100, 0.01, 0.3),
    "herding": ("herding: tutor alone, QL E = 5000, CTQL E = 200", 3, 20, 60, 68.0, 50),
    "epidemic": (
        "Table 6.2: 3 scenarios + 2 at C_min 0.10, runs of 10,000 samples",
        5,
        1,
        1,
        26.0,
        400,
    ),
    "car": ("Tables 5.9/5.10, car racing (stays at S = 2 here)", 2, 2, 2, 43200.0, 30),
}


def choose(ts: list[dict]) -> pd.DataFrame:
    """S = the largest S a sub-test of the study needs, raised to the floor, cut at the cap;
    the sub-tests that need more than the cap are listed (underpowered at the cap)."""
    rows = []
    for key, (what, nrows, floor, cap, cpu, kb) in STUDIES.items():
        mine = [t for t in ts if t["study"] == key and t["S_needed"] is not None]
        need = max([t["S_needed"] for t in mine], default=None)
        s = min(cap, max(floor, need or 0))
        over = sorted({t["claim"] for t in mine if t["S_needed"] > cap})
        sessions = s * nrows
        rows.append(dict(study=key, what=what, rows=nrows, S_power=need, floor=floor, cap=cap,
                         S=s, sessions=sessions, cpu_h=sessions * cpu / 3600,
                         packed_MB=sessions * kb / 1000, over_cap=", ".join(over)))  # fmt: skip
    return pd.DataFrame(rows)


def _md(df: pd.DataFrame) -> str:
    """A Markdown table (pandas' to_markdown needs tabulate, not a dependency here)."""

    def cell(v):
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return "-"
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
        return str(v)

    lines = ["| " + " | ".join(df.columns) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in df.itertuples(index=False)]
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tests", action="store_true", help="print every sub-test's S too")
    a = ap.parse_args(argv)
    d = load()
    ts = tests(d)
    chosen = choose(ts)
    if a.tests:
        s_of = chosen.set_index("study")["S"]
        for t in ts:
            f = t.pop("power", None)
            n = int(s_of[t["study"]])
            t["S"] = n
            t["power_at_S"] = round(f(n), 2) if f is not None and n >= 2 else None
        df = pd.DataFrame(ts)
        cols = [
            "claim",
            "study",
            "test",
            "compared",
            "metric",
            "thesis_diff",
            "S_thesis_sd",
            "S_our_sd",
            "margin",
            "S_needed",
            "S",
            "power_at_S",
        ]
        print(
            _md(
                df.reindex(columns=cols)
                .astype(object)
                .where(df.reindex(columns=cols).notna(), None)
            )
        )
        print()
    print(_md(chosen.astype(object).where(chosen.notna(), None)))
    tot = chosen[chosen.study != "car"]
    ses = tot[~tot.study.isin(["alone", "epidemic"])]  # those count episodes and runs
    print(
        f"\nall but car racing: {int(ses.sessions.sum())} sessions, 4 x 100 tutor episodes and "
        f"5 Monte Carlo runs; {tot.cpu_h.sum():.1f} CPU-hours, {tot.packed_MB.sum():.0f} MB packed"
    )


if __name__ == "__main__":
    main()
