"""The claims ledger (``results/claims/RULES.md``, issue #45): the thesis's 28 qualitative claims,
each test of each sub-claim read twice by the rules' verdict rule, once on the committed runs
at the thesis's S (the *thesis-S read*) and once on the new runs of ``claims/runs/`` at the S
the rules fixed by power (the *settling read*, the verdict of record):

    ctrl-bench table claims --runs results               (Markdown; --format csv: the tidy data)

The claims, their rows, metrics, tests, margins and bands are data
(``ctrl_bench/data/claims.yaml``, written from RULES.md sections 1-4 and 6; RULES.md itself is
never read). The tests are RULES.md 2.2's: D (Welch's interval of a difference of means, the
percentile bootstrap beside), L (log-rank on times censored at the budget), E and NI (Welch's
interval against a margin), R (a ratio of means and its bootstrap interval against a band),
P (a share and its Clopper-Pearson interval against 1/2), U (a guarantee: the count of sessions
breaking it), O (a one-sample t interval against a bound) and MC (D over Monte Carlo samples).
The verdicts follow RULES.md section 3: reproduced, contradicted or inconclusive per test;
reproduced for a sub-claim or claim when every part is, contradicted when one is ("in part"
beside a reproduced one), inconclusive otherwise. A study whose new runs are not all packed
reads "pending (runs not finished)", never a guess.

The study is chosen by its own select: it reads a results folder with ``claims/runs/`` under
it, and nothing else (``ctrl-bench report`` of any other folder leaves it out).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from scipy import stats as st

from ctrl_bench import metrics, stats, tables
from ctrl_bench.results import (
    TableError,
    find_sample_runs,
    greedy_errors,
    load_config,
    load_run,
)
from ctrl_bench.run.rundir import dotted
from ctrl_bench.studies.base import Found, Options, Study
from ctrl_bench.studies.table import StudyTable, Table

ALPHA, POWER = 0.05, 0.8
SHARE_TRUE = 0.15  # the true share at which a share test's power is computed (RULES.md 4.1)
UNIVERSAL_S = 36  # 0.9 ** 36 < 0.025: 36 of 36 bounds the failure share below 10% (4.1)
RATIO_SEED = 0  # the ratio's bootstrap draws from this seed, as ctrl_bench.stats does
READS = ("thesis-S", "settling")
REFERENCE = " (reference engine)"  # the cross-check's reads: "thesis-S (reference engine)"
CLAIMS_DIR = "claims"  # under --runs: claims/runs/ holds the settling read's runs

# verdicts
REPRODUCED, CONTRADICTED, INCONCLUSIVE = "reproduced", "contradicted", "inconclusive"
IN_PART = "contradicted, in part"
PENDING = "pending (runs not finished)"
NO_READ = "no read (no committed run)"
DECIDED = (REPRODUCED, CONTRADICTED, INCONCLUSIVE)


# --- the definitions ---------------------------------------------------------------------------


@cache
def definitions() -> dict:
    """The ledger's definitions (``ctrl_bench/data/claims.yaml``)."""
    text = resources.files("ctrl_bench").joinpath("data/claims.yaml").read_text(encoding="utf-8")
    return yaml.safe_load(text)


@dataclass(frozen=True)
class Spec:
    """One test of the ledger, as the data define it (see claims.yaml's header)."""

    key: str  # unique: the sub-claim's id, and "vs <row>" where a sub-claim has several tests
    claim: str
    sub: str
    kind: str
    data: str
    raw: dict = field(compare=False, repr=False)

    def get(self, name, default=None):
        return self.raw.get(name, default)


def specs(defs: dict | None = None) -> list[Spec]:
    """Every test, in the ledger's order."""
    defs = defs or definitions()
    out = []
    for c in defs["claims"]:
        for s in c["subs"]:
            many = len(s["tests"]) > 1
            for t in s["tests"]:
                key = f"{s['id']} vs {defs['rows'][t['b']]['label']}" if many else s["id"]
                out.append(Spec(key, c["id"], s["id"], t["kind"], t["data"], t))
    return out


# --- power (RULES.md 4.1; results/claims_power.py reads these too) ------------------------------


def _se_df(s1, s2, n, n2=None):
    n2 = n if n2 is None else n2
    v1, v2 = s1**2 / n, s2**2 / n2
    se = math.sqrt(v1 + v2)
    df = (v1 + v2) ** 2 / (v1**2 / (n - 1) + v2**2 / (n2 - 1)) if se > 0 else min(n, n2) - 1
    return se, df


def _smallest(ok, cap=100_000) -> int | None:
    n = 2
    while n <= cap:
        if ok(n):
            return n
        n = n + 1 if n < 200 else int(n * 1.05) + 1
    return None


def equiv_power(margin, s1, s2, n, one_sided=False, n2=None) -> float:
    """P(the 95% Welch interval lies within +-margin, or above -margin if one_sided) at a true
    difference of 0 and n (and n2) sessions per row (normal approximation of the estimate)."""
    se, df = _se_df(s1, s2, n, n2)
    if se == 0:
        return 1.0
    z = (margin - st.t.ppf(1 - ALPHA / 2, df) * se) / se
    if z <= 0:
        return 0.0
    return float(st.norm.cdf(z) if one_sided else 2 * st.norm.cdf(z) - 1)


def s_equiv(margin, s1, s2, one_sided=False) -> int | None:
    """Sessions per row for that probability to reach 80%."""
    return _smallest(lambda n: equiv_power(margin, s1, s2, n, one_sided) >= POWER)


def share_power(n: int, p: float = SHARE_TRUE) -> float:
    """P(the 95% Clopper-Pearson interval of a share of n excludes 1/2) at a true share p (by
    symmetry the same for 1 - p)."""
    k = np.arange(n + 1)
    upper = st.beta.ppf(1 - ALPHA / 2, k + 1, n - k)
    upper[k == n] = 1.0
    return float(st.binom.pmf(k, n, p)[upper < 0.5].sum())


def s_share(p=SHARE_TRUE) -> int:
    """Sessions for that probability to reach 80%."""
    return _smallest(lambda n: share_power(n, p) >= POWER)


def ratio_power(r_true, lo, hi, cv1, cv2, n, n2=None) -> float:
    """P(the 95% interval of mean1 / mean2 lies inside [lo, hi]) at a true ratio r_true, from the
    normal approximation of the log ratio (delta method: se^2 = cv1^2 / n + cv2^2 / n2)."""
    n2 = n if n2 is None else n2
    se = math.sqrt(cv1**2 / n + cv2**2 / n2)
    z = st.norm.ppf(1 - ALPHA / 2)
    up = st.norm.cdf((math.log(hi) - math.log(r_true)) / se - z) if hi < math.inf else 1.0
    down = st.norm.cdf((math.log(r_true) - math.log(lo)) / se - z) if lo > 0 else 1.0
    return max(0.0, up + down - 1.0)


def s_ratio(r_true, lo, hi, cv1, cv2) -> int | None:
    return _smallest(lambda n: ratio_power(r_true, lo, hi, cv1, cv2, n) >= POWER)


def bound_power(mean, std, bound, n) -> float:
    """P(the one-sample 95% t interval's upper end is below ``bound``) at the true ``mean`` and
    ``std`` (normal approximation)."""
    if std == 0:
        return 1.0 if mean < bound else 0.0
    return float(st.norm.cdf((bound - mean) / (std / math.sqrt(n)) - st.t.ppf(0.975, n - 1)))


# --- the tests and their verdicts (RULES.md 2.2 and 3) ------------------------------------------


def _excludes(lo, hi) -> str | None:
    """The side of 0 an interval lies on: ">" above, "<" below, None where it holds 0."""
    if lo > 0:
        return ">"
    if hi < 0:
        return "<"
    return None


def side_verdict(lo: float, hi: float, side: str) -> str:
    """D and MC: Welch's interval of a - b against 0, on the thesis's ``side``."""
    found = _excludes(lo, hi)
    if found is None:
        return INCONCLUSIVE
    return REPRODUCED if found == side else CONTRADICTED


def equivalence_verdict(lo: float, hi: float, margin: float) -> str:
    """E: the interval inside [-m, m], entirely outside it, or neither."""
    if lo >= -margin and hi <= margin:
        return REPRODUCED
    if lo > margin or hi < -margin:
        return CONTRADICTED
    return INCONCLUSIVE


def noninferiority_verdict(lo: float, hi: float, margin: float) -> str:
    """NI: the lower end above -m, the upper end below -m, or neither."""
    if lo > -margin:
        return REPRODUCED
    if hi < -margin:
        return CONTRADICTED
    return INCONCLUSIVE


def band_verdict(lo: float, hi: float, band) -> str:
    """R: the ratio's interval inside the band (None: unbounded on that side), entirely outside
    it, or neither."""
    b_lo, b_hi = band
    inside = (b_lo is None or lo >= b_lo) and (b_hi is None or hi <= b_hi)
    if inside:
        return REPRODUCED
    if (b_hi is not None and lo > b_hi) or (b_lo is not None and hi < b_lo):
        return CONTRADICTED
    return INCONCLUSIVE


def share_verdict(lo: float, hi: float, side: str) -> str:
    """P: the share's interval entirely on the thesis's side of 1/2, on the other, or over it."""
    if hi < 0.5:
        found = "<"
    elif lo > 0.5:
        found = ">"
    else:
        return INCONCLUSIVE
    return REPRODUCED if found == side else CONTRADICTED


def logrank_verdict(p: float | None, statistic: float | None, side: str = "<") -> str:
    """L: p < alpha with the statistic's sign on the thesis's side (> 0: the row sooner)."""
    if p is None or statistic is None or p >= ALPHA:
        return INCONCLUSIVE
    found = "<" if statistic > 0 else ">"
    return REPRODUCED if found == side else CONTRADICTED


def bound_verdict(lo: float, hi: float, bound: float, side: str = "<") -> str:
    """O: the interval's upper end below the bound (or lower end above, for side ">")."""
    if side == "<":
        return REPRODUCED if hi < bound else CONTRADICTED if lo >= bound else INCONCLUSIVE
    return REPRODUCED if lo > bound else CONTRADICTED if hi <= bound else INCONCLUSIVE


def clopper_pearson(k: int, n: int) -> tuple[float, float]:
    ci = st.binomtest(int(k), int(n)).proportion_ci(confidence_level=0.95, method="exact")
    return float(ci.low), float(ci.high)


def _welch(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float | None, str]:
    """Welch's interval of mean(a) - mean(b) and its p; with no spread in either row the
    difference is known exactly: the interval is that point (p undefined)."""
    d = float(a.mean() - b.mean())
    ci = stats.welch_ci(a, b)
    if ci is None:
        return d, d, None, "no spread in either row: the difference is exact"
    return ci[0], ci[1], stats.welch_p(a, b), ""


def _need(a: np.ndarray, b: np.ndarray | None = None) -> None:
    if a.size < 2 or (b is not None and b.size < 2):
        raise ValueError("fewer than two values in a row")


def diff_test(a, b, side: str) -> dict:
    """D (and MC): Welch's interval decides; the bootstrap's beside it."""
    a, b = stats.present(a), stats.present(b)
    _need(a, b)
    lo, hi, p, note = _welch(a, b)
    boot = stats.diff_ci(a, b)
    verdict = side_verdict(lo, hi, side)
    disagree = boot is not None and _excludes(*boot) != _excludes(lo, hi)
    return dict(estimate=float(a.mean() - b.mean()), ci_low=lo, ci_high=hi,
                boot_low=boot[0] if boot else None, boot_high=boot[1] if boot else None,
                p_value=p, verdict=verdict, disagree=disagree, note=note)  # fmt: skip


def equivalence_test(a, b, margin: float, one_sided: bool = False) -> dict:
    """E (NI with ``one_sided``): Welch's interval of a - b against the margin."""
    a, b = stats.present(a), stats.present(b)
    _need(a, b)
    lo, hi, p, note = _welch(a, b)
    boot = stats.diff_ci(a, b)
    rule = noninferiority_verdict if one_sided else equivalence_verdict
    verdict = rule(lo, hi, margin)
    disagree = boot is not None and rule(*boot, margin) != verdict
    return dict(estimate=float(a.mean() - b.mean()), ci_low=lo, ci_high=hi,
                boot_low=boot[0] if boot else None, boot_high=boot[1] if boot else None,
                p_value=p, verdict=verdict, disagree=disagree, note=note)  # fmt: skip


def logrank_test(a, b, censor_a: float, censor_b: float, side: str = "<") -> dict:
    """L: the log-rank test of the times a and b (None or NaN: censored at the budget), with
    the Kaplan-Meier medians and Welch's interval of the times counted as the budget beside."""
    x, y = stats.censored(a, censor_a), stats.censored(b, censor_b)
    if len(x) < 2 or len(y) < 2:
        raise ValueError("fewer than two sessions in a row")
    p = statistic = None
    if stats._events(x) + stats._events(y) > 0:
        res = st.logrank(x, y)
        if not math.isnan(res.pvalue):
            p, statistic = float(res.pvalue), float(res.statistic)
    ac = np.array([censor_a if v is None or pd.isna(v) else v for v in a], dtype=float)
    bc = np.array([censor_b if v is None or pd.isna(v) else v for v in b], dtype=float)
    lo, hi, _p, _note = _welch(ac, bc)
    return dict(estimate=float(ac.mean() - bc.mean()), ci_low=lo, ci_high=hi,
                p_value=p, statistic=statistic, verdict=logrank_verdict(p, statistic, side),
                km_a=stats.km_median(a, censor_a), km_b=stats.km_median(b, censor_b),
                disagree=False, note="")  # fmt: skip


def ratio_ci(a, b, paired: bool = False) -> tuple[float, float, bool]:
    """The 95% percentile-bootstrap interval of mean(a) / mean(b): each row resampled on its own
    (``paired``: sessions resampled with both values), 5000 resamples from seed 0; and whether
    a resample's mean of b is <= 0 (the ratio is then undefined)."""
    rng = np.random.default_rng(RATIO_SEED)
    if paired:
        idx = rng.integers(0, a.size, (stats.RESAMPLES, a.size))
        ma, mb = a[idx].mean(axis=1), b[idx].mean(axis=1)
    else:
        ma = a[rng.integers(0, a.size, (stats.RESAMPLES, a.size))].mean(axis=1)
        mb = b[rng.integers(0, b.size, (stats.RESAMPLES, b.size))].mean(axis=1)
    bad = bool((mb <= 0).any())
    with np.errstate(divide="ignore", invalid="ignore"):
        lo, hi = np.percentile(ma / mb, [2.5, 97.5])
    return float(lo), float(hi), bad


def ratio_test(a, b, band, paired: bool = False) -> dict:
    """R: the ratio of the means and its bootstrap interval against the band; inconclusive when
    the baseline's mean, or a resample's, is <= 0."""
    if paired:
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        keep = ~(np.isnan(a) | np.isnan(b))
        a, b = a[keep], b[keep]
    else:
        a, b = stats.present(a), stats.present(b)
    _need(a, b)
    if b.mean() <= 0:
        return dict(estimate=None, verdict=INCONCLUSIVE, disagree=False,
                    note="the baseline's mean is <= 0: no ratio")  # fmt: skip
    lo, hi, bad = ratio_ci(a, b, paired)
    note = "a resample's baseline mean is <= 0: no ratio" if bad else ""
    verdict = INCONCLUSIVE if bad else band_verdict(lo, hi, band)
    return dict(estimate=float(a.mean() / b.mean()), ci_low=lo, ci_high=hi, verdict=verdict,
                disagree=False, note=note)  # fmt: skip


def share_test(outcomes, side: str) -> dict:
    """P: the share of units with the outcome and its Clopper-Pearson interval against 1/2."""
    x = stats.present(outcomes)
    if x.size == 0:
        raise ValueError("no units")
    k, n = int(x.sum()), int(x.size)
    lo, hi = clopper_pearson(k, n)
    return dict(estimate=k / n, ci_low=lo, ci_high=hi, k=k, n_units=n,
                verdict=share_verdict(lo, hi, side), disagree=False, note="")  # fmt: skip


def universal_test(breaks: int, n: int) -> dict:
    """U: decided by the count of units that break the guarantee; the Clopper-Pearson interval
    of the share that keeps it is reported."""
    if n == 0:
        raise ValueError("no units")
    lo, hi = clopper_pearson(n - breaks, n)
    return dict(estimate=(n - breaks) / n, ci_low=lo, ci_high=hi, k=n - breaks, n_units=n,
                breaks=breaks, verdict=REPRODUCED if breaks == 0 else CONTRADICTED,
                disagree=False, note="")  # fmt: skip


def bound_test(x, bound: float, side: str = "<") -> dict:
    """O: the one-sample 95% t interval of the mean against the bound."""
    x = stats.present(x)
    _need(x)
    if np.ptp(x) == 0:
        lo = hi = float(x[0])
    else:
        ci = st.ttest_1samp(x, bound).confidence_interval(0.95)
        lo, hi = float(ci.low), float(ci.high)
    return dict(estimate=float(x.mean()), ci_low=lo, ci_high=hi,
                verdict=bound_verdict(lo, hi, bound, side), disagree=False, note="")  # fmt: skip


def combine(verdicts: list[str]) -> str:
    """A sub-claim's (or claim's) verdict from its parts' (RULES.md 3): pending while any part
    is; else of the decided parts, contradicted when any is ("in part" beside a reproduced one),
    reproduced when all are, inconclusive otherwise; a part without a read counts for nothing
    (all without one: that)."""
    if not verdicts:
        return NO_READ
    if any(v == PENDING for v in verdicts):
        return PENDING
    decided = [v for v in verdicts if v in DECIDED or v == IN_PART]
    if not decided:
        return verdicts[0]
    contra = [v for v in decided if v in (CONTRADICTED, IN_PART)]
    if contra:
        some = any(v in (REPRODUCED, IN_PART) for v in decided)
        return IN_PART if some else CONTRADICTED
    return REPRODUCED if all(v == REPRODUCED for v in decided) else INCONCLUSIVE


def holm(p_values: dict) -> dict:
    """Holm's step-down at alpha over ``p_values`` (key -> p): key -> whether it is rejected."""
    order = sorted(p_values, key=lambda k: (p_values[k], str(k)))
    m, out, going = len(order), {}, True
    for i, key in enumerate(order):
        going = going and p_values[key] <= ALPHA / (m - i)
        out[key] = going
    return out


# --- reading the runs ----------------------------------------------------------------------------


class Unavailable(Exception):
    """A read's runs for a test are not there (pending, no read, not run, not admitted)."""

    def __init__(self, verdict: str, why: str = ""):
        super().__init__(why or verdict)
        self.verdict, self.why = verdict, why


def _matches(config: dict, match: dict) -> bool:
    for key, want in match.items():
        have = dotted(config, key, None)
        if isinstance(want, float) or key == "omega":
            try:
                if not np.isclose(float(have), float(want)):
                    return False
            except (TypeError, ValueError):
                return False
        elif have != want:
            return False
    return True


def _has(path: Path, name: str) -> bool:
    return (path / name).exists() or (path / f"{name}.gz").exists()


def _session_frame(run) -> pd.DataFrame:
    """Every metric the ledger reads, per session of one run (RULES.md 2.1)."""
    cfg = run.config
    e, n = int(cfg["episodes"]), int(cfg["steps"])
    df = tables.session_metrics(run).set_index("session")
    for col in ("E_t", "k_s", "e_s", "e_s_over_xmax", "J_greedy", "J_avg_t"):
        if col in df:
            df[col] = pd.to_numeric(df[col], errors="coerce")
    ep = run.episodes.sort_values(["session", "episode"])
    groups = ep.groupby("session")
    late = max(1, e // 10)
    df["E_t_c"] = df["E_t"].fillna(e)
    df["has_E_t"] = df["E_t"].notna().astype(float)
    df["J_late"] = groups["return"].apply(lambda r: float(r.to_numpy()[-late:].mean()))
    if "tutor_share" in ep:
        df["tutor_late"] = groups["tutor_share"].apply(lambda r: float(r.to_numpy()[-late:].mean()))
    if "explore_share" in ep:
        df["explore_last"] = groups["explore_share"].last().astype(float)
    first = ep[ep["episode"] == 1].set_index("session")
    df["first_goal"] = first["goal"].astype(float)
    df["k_s_c"] = df["k_s"].fillna(n)
    df["settles"] = df["k_s"].notna().astype(float)
    dt = cfg["env"].get("dt")
    if isinstance(dt, int | float):
        df["settle_s"] = df["k_s_c"] * float(dt)
        if "settling_time" in first:
            df["first_settle_s"] = first["settling_time"].astype(float).fillna(n * float(dt))
    if run.tracks is not None:  # the greedy return: the session's mean over the fixed tracks
        df["J_greedy"] = run.tracks.groupby("session")["return"].mean()
        df["J_greedy_tracks"] = [
            run.tracks.loc[run.tracks["session"] == s, "return"].to_numpy(float) for s in df.index
        ]
    d_bar = cfg.get("algo", {}).get("d_bar")
    if isinstance(d_bar, int | float):
        errors = greedy_errors([run])
        stay, after = [], []
        for s in df.index:
            err = errors[(str(run.path), s)].to_numpy()
            k = metrics.settling_step(err, float(d_bar))
            stay.append(np.nan if k is None else k)
            after.append(np.nan if k is None else metrics.steady_state_error(err, k))
        df["k_stay"], df["e_s_stay"] = stay, after
    df["seed"] = cfg.get("seed")
    return df.reset_index()


@dataclass
class RowData:
    """A row's runs under one read: per-session metrics (per sample for Monte Carlo runs), the
    per-episode returns, the folders read."""

    sessions: pd.DataFrame
    episodes: pd.DataFrame | None
    paths: list[Path]
    configs: list[dict]

    def values(self, metric: str) -> np.ndarray:
        if metric == "episode_return":
            return self.episodes["return"].to_numpy(dtype=float)
        if metric not in self.sessions:
            raise ValueError(f"no metric {metric} in {', '.join(str(p) for p in self.paths)}")
        return self.sessions[metric].to_numpy(dtype=float)

    def budget(self, metric: str) -> float:
        """The budget a time without an event is censored at: E for E_t, N for k_s."""
        key = "episodes" if metric == "E_t" else "steps"
        return float(max(int(c[key]) for c in self.configs))

    @property
    def size(self) -> int:
        return len(self.sessions)


class Reader:
    """Reads the runs under ``root`` once each: the configs under a folder, a row's runs there."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self._configs: dict[Path, list[tuple[Path, dict]]] = {}
        self._frames: dict[Path, tuple] = {}

    def configs(self, folder: Path) -> list[tuple[Path, dict]]:
        if folder not in self._configs:
            found = []
            if folder.is_dir():
                for cfg in sorted(folder.rglob("config.yaml")):
                    if ".hydra" in cfg.parts or not (
                        _has(cfg.parent, "episodes.csv") or _has(cfg.parent, "samples.csv")
                    ):
                        continue
                    found.append((cfg.parent, load_config(cfg)))
            self._configs[folder] = found
        return self._configs[folder]

    def _frame(self, path: Path):
        if path not in self._frames:
            if _has(path, "samples.csv") and not _has(path, "episodes.csv"):
                run = find_sample_runs(path)[0]
                samples = run.samples.assign(seed=run.config.get("seed"))
                self._frames[path] = (samples, None)
            else:
                run = load_run(path)
                self._frames[path] = (_session_frame(run), run.episodes)
        return self._frames[path]

    def runs(self, folders: list[str], match: dict) -> list[tuple[Path, dict]]:
        out = []
        for folder in folders:
            out += [(p, c) for p, c in self.configs(self.root / folder) if _matches(c, match)]
        return out

    def row(self, folders: list[str], match: dict) -> RowData | None:
        found = self.runs(folders, match)
        if not found:
            return None
        frames, eps = [], []
        for path, _cfg in found:
            f, e = self._frame(path)
            frames.append(f.assign(run=str(path)))
            if e is not None:
                eps.append(e)
        return RowData(
            pd.concat(frames, ignore_index=True),
            pd.concat(eps, ignore_index=True) if eps else None,
            [p for p, _ in found],
            [c for _, c in found],
        )


def _run_record(path: Path) -> dict:
    try:
        return json.loads((path / "run.json").read_text())
    except (OSError, ValueError):
        return {}


def admit(reader: Reader, dataset: dict, row_id: str, row: dict, defs: dict) -> RowData:
    """A row of the settling read, if RULES.md section 5 admits it: its runs finished, started
    after the rules' first commit, of the study's seed, S, E, N and engine, holding sessions
    0..S-1 exactly once (samples: the study's count). Raises Unavailable: pending while runs
    are missing or unfinished, not admitted otherwise."""
    rules = dataset["settling"]
    if "not_run" in rules:
        raise Unavailable(rules["not_run"])
    found = reader.runs([rules["folder"]], row["match"])
    if not found:
        raise Unavailable(PENDING, f"no run of {row['label']} under {rules['folder']}")
    for path, cfg in found:
        rec = _run_record(path)
        if rec.get("status") != "finished":
            raise Unavailable(PENDING, f"{path}: not finished")
        if str(rec.get("started", "")) < defs["rules_date"]:
            raise Unavailable(f"not admitted: {path} started before the rules")
        want = {"seed": rules.get("seed"), "steps": rules.get("steps"),
                "engine": rules.get("engine"), "sessions": rules.get("S")}  # fmt: skip
        e = rules.get("episodes")
        want["episodes"] = e.get(row_id) if isinstance(e, dict) else e
        for key, value in want.items():
            if value is not None and cfg.get(key) != value:
                raise Unavailable(
                    f"not admitted: {path} has {key}={cfg.get(key)}, the rules {value}"
                )
    data = reader.row([rules["folder"]], row["match"])
    if "samples" in rules:
        if data.size != rules["samples"]:
            raise Unavailable(f"not admitted: {data.size} samples, the rules {rules['samples']}")
        return data
    sessions = data.sessions["session"].astype(int)
    if sessions.duplicated().any():
        raise Unavailable(f"not admitted: a session of {row['label']} appears twice")
    if sorted(sessions) != list(range(rules["S"])):
        if set(sessions) <= set(range(rules["S"])):
            raise Unavailable(PENDING, f"{len(sessions)} of {rules['S']} sessions packed")
        raise Unavailable(f"not admitted: sessions outside 0..{rules['S'] - 1}")
    return data


# --- one test, one read ------------------------------------------------------------------------


@dataclass
class Context:
    """What evaluating the tests needs: the reader, the definitions, the thesis's printed
    values."""

    reader: Reader
    defs: dict
    paper: pd.DataFrame
    _rows: dict = field(default_factory=dict)
    _power: dict = field(default_factory=dict)

    def power(self, spec: Spec):
        """The test's power model (:func:`power_model`), built once."""
        if spec.key not in self._power:
            self._power[spec.key] = power_model(spec, self)
        return self._power[spec.key]

    def row(self, read: str, data: str, row_id: str) -> RowData:
        """A row's data under a read (raises Unavailable)."""
        key = (read, data, row_id)
        if key not in self._rows:
            try:
                self._rows[key] = self._load(read, data, row_id)
            except Unavailable as e:
                self._rows[key] = e
        got = self._rows[key]
        if isinstance(got, Unavailable):
            raise got
        return got

    def _load(self, read: str, data: str, row_id: str) -> RowData:
        dataset, row = self.defs["datasets"][data], self.defs["rows"][row_id]
        if read == "settling":
            return admit(self.reader, dataset, row_id, row, self.defs)
        if read == "power":
            folders = dataset.get("power") or ([dataset["thesis"]] if dataset["thesis"] else [])
        else:
            folders = [dataset["thesis"]] if dataset["thesis"] else []
        if not folders:
            raise Unavailable(NO_READ)
        got = self.reader.row(folders, row["match"])
        if got is None:
            raise Unavailable(NO_READ, f"no run of {row['label']} under {', '.join(folders)}")
        return got

    def ranked(self, read: str) -> tuple[tuple[str, str], tuple[str, str], str]:
        """C25's rows: the CT-DQN rows of the best and the worst tutor alone (by its mean
        return, RULES.md 1), and the ranking in words."""
        means = []
        for step in self.defs["ladder"]:
            alone = self.row(read, *step["alone"])
            means.append((float(alone.values("J_avg").mean()), step))
        means.sort(key=lambda m: m[0])
        worst, best = means[0][1], means[-1][1]
        words = " < ".join(
            f"{self.defs['rows'][s['alone'][1]]['label'].removesuffix(' alone')} ({m:.0f})"
            for m, s in means
        )
        return tuple(best["tutored"]), tuple(worst["tutored"]), words


def _rows_of(spec: Spec, ctx: Context, read: str) -> tuple[tuple, tuple | None, str]:
    """The (data, row) of a and b for a read, and a note."""
    if spec.get("ranked"):
        best, worst, words = ctx.ranked(read)
        return best, worst, f"tutors alone, mean return: {words}"
    a = (spec.data, spec.get("a"))
    b = (spec.data, spec.get("b")) if spec.get("b") else None
    return a, b, ""


def label(ctx: Context, row: tuple | None) -> str:
    return "" if row is None else ctx.defs["rows"][row[1]]["label"]


def compared_text(spec: Spec, ctx: Context, rows_a: tuple, rows_b: tuple | None) -> str:
    """The rows a test compares: "a - b", "a / b" for a ratio, the row alone."""
    if rows_b is None:
        return label(ctx, rows_a)
    if rows_a == rows_b:
        return f"{label(ctx, rows_a)}, paired"
    return f"{label(ctx, rows_a)} {'/' if spec.kind == 'R' else '-'} {label(ctx, rows_b)}"


def _units(spec: Spec, data: RowData) -> np.ndarray:
    """A P test's outcomes, one per unit (session or episode), as 0/1."""
    values = data.values(spec.get("metric"))
    op, value = spec.get("op"), spec.get("value")
    if op is None:
        return values
    ok = {">=": values >= value, "<": values < value, "==": values == value}[op]
    return ok.astype(float)


def _breaks(conditions, data: RowData) -> np.ndarray:
    """Per session (sample): whether it breaks any of a U test's conditions (a missing value
    breaks every condition but "absent")."""
    broken = np.zeros(data.size, dtype=bool)
    for metric, op, *value in conditions:
        x = data.values(metric)
        value = value[0] if value else None
        if op == "absent":
            broken |= ~np.isnan(x)
        elif op == "==":
            broken |= np.isnan(x) | (x != value)
        elif op == "<":
            broken |= np.isnan(x) | ~(x < value)
        else:
            raise ValueError(f"unknown condition {op!r}")
    return broken


def _thesis_cells(spec: Spec, ctx: Context):
    """The thesis's printed means and stds of a and b for the test's thesis cells, or None."""
    t = spec.get("thesis")
    if not t:
        return None
    paper = ctx.paper[(ctx.paper["table"] == t["table"]) & (ctx.paper["metric"] == t["metric"])]
    out = []
    for cell in (t["a"], t["b"]):
        rows = paper[paper["algorithm"] == cell[0]]
        if len(cell) > 1:
            rows = rows[np.isclose(rows["omega"].fillna(-1), float(cell[1]))]
        else:
            rows = rows[rows["omega"].isna()]
        if rows.empty or pd.isna(rows["mean"].iloc[0]):
            return None
        out.append((float(rows["mean"].iloc[0]), float(rows["std"].iloc[0])))
    return out


def _std(x) -> float:
    x = stats.present(x)
    return float(x.std(ddof=1)) if x.size > 1 else float("nan")


def power_model(spec: Spec, ctx: Context):
    """The test's power at n sessions per row (n1, n2) for the thesis's own difference, by
    RULES.md 4.1 (the committed runs' stds, and the thesis's where printed); None where the
    rules give none (U, MC, C24b's paired ratio)."""
    kind, metric = spec.kind, spec.get("metric")
    if kind == "P":
        return lambda n1, n2=None: share_power(n1)
    if kind in ("U", "MC") or (kind == "R" and spec.get("paired")):
        return None
    try:
        if spec.get("ranked"):
            a, b, _ = _rows_of(spec, ctx, "thesis-S")
            ours = [ctx.row("thesis-S", *a), ctx.row("thesis-S", *b)]
        else:
            ours = [ctx.row("power", spec.data, spec.get("a"))]
            if spec.get("b"):
                ours.append(ctx.row("power", spec.data, spec.get("b")))
    except Unavailable:
        ours = None
    pm = "E_t_c" if kind == "L" else metric
    if kind in ("D", "L"):
        cells = _thesis_cells(spec, ctx)
        d = cells[0][0] - cells[1][0] if cells else spec.get("thesis_diff")
        sds = []
        if cells and not any(math.isnan(c[1]) for c in cells):
            sds.append((cells[0][1], cells[1][1]))
        if ours is not None and spec.get("power_sd") != "thesis":
            sds.append((_std(ours[0].values(pm)), _std(ours[1].values(pm))))
        sds = [s for s in sds if not any(math.isnan(x) for x in s)]
        if d is None or not sds:
            return None
        return lambda n1, n2=None: min(
            stats.welch_power(d, s1, n1, s2, n1 if n2 is None else n2) for s1, s2 in sds
        )
    if ours is None:
        return None
    if kind in ("E", "NI"):
        s1, s2 = _std(ours[0].values(metric)), _std(ours[1].values(metric))
        m = float(spec.get("margin"))
        return lambda n1, n2=None: equiv_power(m, s1, s2, n1, kind == "NI", n2)
    if kind == "R":
        x, y = stats.present(ours[0].values(metric)), stats.present(ours[1].values(metric))
        cv1, cv2 = _std(x) / float(x.mean()), _std(y) / float(y.mean())
        lo, hi = spec.get("band")
        lo, hi = lo or 0.0, math.inf if hi is None else hi
        r = float(spec.get("thesis_ratio"))
        return lambda n1, n2=None: ratio_power(r, lo, hi, cv1, cv2, n1, n2)
    if kind == "O":
        x = stats.present(ours[0].values(metric))
        m, s, bound = float(x.mean()), _std(x), float(spec.get("bound"))
        return lambda n1, n2=None: bound_power(m, s, bound, n1)
    return None


def _power_fields(spec: Spec, ctx: Context, n1: int | None, n2: int | None) -> dict:
    f = ctx.power(spec)
    if f is None or not n1 or n1 < 2 or (n2 is not None and n2 < 2):
        return {"power": None}
    return {"power": float(f(n1, n2))}


def evaluate(spec: Spec, ctx: Context, read: str) -> dict:
    """One test under one read (``thesis-S`` or ``settling``; ``data`` overrides the test's
    study, for the cross-check): its estimate, intervals, p, power and verdict."""
    base = {"test": spec.key, "claim": spec.claim, "sub_claim": spec.sub, "kind": spec.kind,
            "read": read}  # fmt: skip
    try:
        rows_a, rows_b, note = _rows_of(spec, ctx, read)
        base["compared"] = compared_text(spec, ctx, rows_a, rows_b)
        a = ctx.row(read, *rows_a)
        b = ctx.row(read, *rows_b) if rows_b else None
    except Unavailable as e:
        return {**base, "verdict": e.verdict, "note": e.why}
    base["S_a"], base["S_b"] = a.size, (b.size if b is not None else None)
    base["runs"] = "; ".join(
        sorted({str(p.relative_to(ctx.reader.root)) for p in a.paths + (b.paths if b else [])})
    )
    metric, kind, side = spec.get("metric"), spec.kind, spec.get("side")
    try:
        if kind in ("D", "MC"):
            out = diff_test(a.values(metric), b.values(metric), side)
            if kind == "MC":
                out["mc"] = "; ".join(
                    f"{label(ctx, r)} {_mc_text(d.values(metric))}"
                    for r, d in ((rows_a, a), (rows_b, b))
                )
            if spec.get("per_track"):
                pa = np.concatenate(list(a.sessions["J_greedy_tracks"]))
                pb = np.concatenate(list(b.sessions["J_greedy_tracks"]))
                lo, hi, p, _n = _welch(pa, pb)
                out["per_track"] = (
                    f"per track ({pa.size} and {pb.size} track runs pooled, decides nothing): "
                    f"{sig(pa.mean() - pb.mean(), sign=True)} [{sig(lo, sign=True)}, "
                    f"{sig(hi, sign=True)}], p = {pval(p)}"
                )
        elif kind == "L":
            out = logrank_test(a.values(metric), b.values(metric), a.budget(metric),
                               b.budget(metric), side)  # fmt: skip
        elif kind in ("E", "NI"):
            out = equivalence_test(a.values(metric), b.values(metric), float(spec.get("margin")),
                                   one_sided=kind == "NI")  # fmt: skip
            if spec.get("times"):
                t = spec.get("times")
                p = stats.logrank_p(a.values(t), b.values(t), a.budget(t), b.budget(t))
                out["logrank_p"] = p
                out["km_a"] = stats.km_median(a.values(t), a.budget(t))
                out["km_b"] = stats.km_median(b.values(t), b.budget(t))
        elif kind == "R":
            mb = spec.get("metric_b") or metric
            out = ratio_test(a.values(metric), b.values(mb), spec.get("band"),
                             bool(spec.get("paired")))  # fmt: skip
        elif kind == "P":
            out = share_test(_units(spec, a), side)
        elif kind == "U":
            datas = [a] + [ctx.row(read, spec.data, r) for r in spec.get("also", [])]
            broken = np.concatenate([_breaks(spec.get("all"), d) for d in datas])
            out = universal_test(int(broken.sum()), int(broken.size))
        elif kind == "O":
            out = bound_test(a.values(metric), float(spec.get("bound")), side)
        else:
            raise ValueError(f"unknown test kind {kind!r}")
    except Unavailable as e:
        return {**base, "verdict": e.verdict, "note": e.why}
    except ValueError as e:
        out = {"verdict": INCONCLUSIVE, "note": f"undefined: {e}", "disagree": False}
    n1 = a.size
    n2 = b.size if b is not None and not spec.get("paired") else None
    if kind == "P" and spec.get("unit") == "episodes":
        n1 = out.get("n_units")
    out.update(_power_fields(spec, ctx, n1, n2))
    if note:
        out["note"] = "; ".join(x for x in (note, out.get("note")) if x)
    return {**base, **out}


def _mc_text(x) -> str:
    x = stats.present(x)
    half = 1.96 * float(x.std(ddof=1)) / math.sqrt(x.size) if x.size > 1 else 0.0
    return f"{sig(x.mean())} ± {sig(half)} (MC)"


# --- the whole ledger ---------------------------------------------------------------------------


@dataclass
class Ledger:
    """A results folder holding the ledger's runs (``claims/runs/`` under it)."""

    path: Path
    root: Path


def find_ledger(found: Found) -> list[Ledger]:
    """The study's select: the folder itself when it has ``claims/runs/`` under it, else
    nothing (so the report of any other folder leaves the study out)."""
    root = Path(found.root)
    return [Ledger(root / CLAIMS_DIR, root)] if (root / CLAIMS_DIR / "runs").is_dir() else []


def _s80(f) -> int | None:
    return None if f is None else _smallest(lambda n: f(n) >= POWER)


def build(root: Path, defs: dict | None = None) -> dict:
    """Every test under both reads (and the cross-check's), with the sub-claims', claims' and
    Holm's verdicts: {"tests": frame, "subs": frame, "claims": frame, "cross": frame}."""
    defs = defs or definitions()
    ctx = Context(Reader(Path(root)), defs, tables.paper_values())
    all_specs = specs(defs)
    lines = []
    for read in READS:
        for spec in all_specs:
            r = evaluate(spec, ctx, read)
            f = ctx.power(spec)
            r["S_80"] = {"P": s_share(), "U": UNIVERSAL_S}.get(spec.kind) or _s80(f)
            lines.append(r)
    cross = defs.get("crosscheck") or {}
    by_key = {s.key: s for s in all_specs}
    for read in READS:
        for key in cross.get("tests", []):
            s = by_key[key]
            ref = Spec(
                s.key, s.claim, s.sub, s.kind, cross["data"], {**s.raw, "data": cross["data"]}
            )
            r = evaluate(ref, ctx, read)
            r["read"] = read + REFERENCE
            lines.append(r)
    tests = pd.DataFrame(lines)
    for col in TIDY_COLUMNS:
        if col not in tests:
            tests[col] = None
    tests["holm"] = None
    for read in READS:
        mine = tests[(tests["read"] == read) & tests["kind"].isin(["D", "L", "MC"])]
        mine = mine[mine["verdict"].isin(DECIDED)]
        ps = {i: float(p) for i, p in mine["p_value"].items() if p is not None and pd.notna(p)}
        for i, ok in holm(ps).items():
            tests.at[i, "holm"] = "survives" if ok else "does not survive"
    tests = _add_power_notes(tests)
    subs, claims = _aggregate(tests, defs)
    tests["sub_claim_verdict"] = [
        subs.loc[(r.sub_claim, r.read), "verdict"] if r.read in READS else None
        for r in tests.itertuples()
    ]
    tests["claim_verdict"] = [
        claims.loc[(r.claim, r.read), "verdict"] if r.read in READS else None
        for r in tests.itertuples()
    ]
    return {"tests": tests, "subs": subs, "claims": claims, "ctx": ctx}


def _add_power_notes(tests: pd.DataFrame) -> pd.DataFrame:
    under = []
    for r in tests.itertuples():
        p = r.power
        under.append(
            bool(r.verdict == INCONCLUSIVE and p is not None and pd.notna(p) and p < POWER)
        )
    tests["underpowered"] = under
    return tests


def _aggregate(tests: pd.DataFrame, defs: dict):
    subs, claims = [], []
    for read in READS:
        mine = tests[tests["read"] == read]
        for c in defs["claims"]:
            parts = []
            for s in c["subs"]:
                v = combine(list(mine[mine["sub_claim"] == s["id"]]["verdict"]))
                subs.append({"sub_claim": s["id"], "claim": c["id"], "read": read, "verdict": v})
                parts.append(v)
            claims.append({"claim": c["id"], "read": read, "verdict": combine(parts)})
    subs = pd.DataFrame(subs).set_index(["sub_claim", "read"])
    claims = pd.DataFrame(claims).set_index(["claim", "read"])
    return subs, claims


# --- rendering ---------------------------------------------------------------------------------


def sig(v, n: int = 3, sign: bool = False) -> str:
    """A number to ``n`` significant figures, without an exponent between 1e-4 and 1e6."""
    if v is None or (isinstance(v, float) and math.isnan(v)) or pd.isna(v):
        return "-"
    v = float(v)
    if math.isinf(v):
        return ("+" if sign and v > 0 else "") + ("∞" if v > 0 else "-∞")
    if v == 0:
        return "0"
    e = math.floor(math.log10(abs(v)))
    if e >= n - 1:
        text = f"{round(v, -(e - n + 1)):.0f}"
    elif e >= -4:
        text = f"{v:.{n - 1 - e}f}"
    else:
        text = f"{v:.{n - 1}e}"
    return f"+{text}" if sign and v > 0 else text


def pval(p) -> str:
    if p is None or pd.isna(p):
        return "-"
    return "< 1e-300" if p == 0 else f"{p:.2g}"


def side_text(spec: Spec) -> str:
    k, side = spec.kind, spec.get("side")
    if k in ("D", "MC"):
        return f"{side} 0"
    if k == "L":
        return "row sooner" if side == "<" else "row later"
    if k == "E":
        return f"within ±{sig(spec.get('margin'))}"
    if k == "NI":
        return f"above -{sig(spec.get('margin'))}"
    if k == "R":
        lo, hi = spec.get("band")
        if lo is not None and hi is not None:
            return f"ratio in [{sig(lo)}, {sig(hi)}]"
        return f"ratio > {sig(lo)}" if lo is not None else f"ratio ≤ {sig(hi)}"
    if k == "P":
        return f"share {side} 1/2"
    if k == "U":
        return "no unit breaks it"
    if k == "O":
        return f"mean {side} {sig(spec.get('bound'))}"
    return ""


# the metrics in words (RULES.md 2.1), as the tables of the thesis name them
METRIC_WORDS = {
    "E_t_c": "E_t (none: E)",
    "k_s_c": "k_s (none: N)",
    "J_avg_t": "J_avg,t",
    "J_greedy": "J^pi_g",
    "e_s_over_xmax": "e_s/x_max (%)",
    "J_late": "J_late (last E/10 episodes)",
    "settle_s": "settling time (s; none: N dt)",
    "first_settle_s": "that of episode 1",
    "economic_cost_meur": "economic cost (M€)",
    "max_hospitalized": "peak ICU patients",
    "total_deaths": "total deaths",
    "total_cases": "total cases",
    "regions_over_capacity": "regions over ICU capacity",
}


def metric_text(spec: Spec) -> str:
    """The metric a test reads, in words."""
    if spec.kind in ("U", "P"):
        return spec.get("what", spec.get("metric"))
    m = METRIC_WORDS.get(spec.get("metric"), spec.get("metric"))
    if spec.get("metric_b"):
        return f"{m} / {METRIC_WORDS.get(spec.get('metric_b'), spec.get('metric_b'))}"
    return m


def _interval(r) -> str:
    lo, hi = r.get("ci_low"), r.get("ci_high")
    if lo is None or pd.isna(lo):
        return "-"
    signed = r["kind"] in ("D", "MC", "E", "NI", "L")
    return f"[{sig(lo, sign=signed)}, {sig(hi, sign=signed)}]"


def _estimate(r) -> str:
    k = r["kind"]
    est = r.get("estimate")
    if est is None or pd.isna(est):
        return "-"
    if k in ("P", "U"):
        text = f"{int(r['k'])}/{int(r['n_units'])} = {sig(est)} {_interval(r)}"
        if k == "U":
            text = f"breaks {int(r['breaks'])} of {int(r['n_units'])}; keeps {text}"
        return text
    if k == "L":
        z = r.get("statistic")
        text = f"z = {sig(z, sign=True)}" if z is not None and pd.notna(z) else "no event"
        return (
            f"{text}; KM medians {sig(r.get('km_a'))} / {sig(r.get('km_b'))}; Δ (censored at "
            f"the budget) {sig(est, sign=True)} {_interval(r)}"
        )
    signed = k in ("D", "MC", "E", "NI")
    return f"{sig(est, sign=signed)} {_interval(r)}"


def _boot(r) -> str:
    lo = r.get("boot_low")
    if lo is None or pd.isna(lo):
        return "-"
    return f"[{sig(lo, sign=True)}, {sig(r['boot_high'], sign=True)}]"


def _power(r) -> str:
    p = r.get("power")
    s80 = r.get("S_80")
    text = "-" if p is None or pd.isna(p) else f"{p:.2f}"
    if s80 is not None and pd.notna(s80):
        text += f" (80% at {int(s80)})"
    return text


def _notes(r) -> str:
    out = []
    if r.get("disagree") is True:
        out.append("intervals disagree")
    if r.get("underpowered") is True:
        out.append("underpowered at this S")
    if r.get("logrank_p") is not None and pd.notna(r.get("logrank_p")):
        out.append(
            f"log-rank p {pval(r['logrank_p'])}, KM medians {sig(r.get('km_a'))} / "
            f"{sig(r.get('km_b'))}"
        )
    for key in ("mc", "per_track", "note"):
        v = r.get(key)
        if isinstance(v, str) and v:
            out.append(v)
    return "; ".join(out)


def _s(r) -> str:
    a, b = r.get("S_a"), r.get("S_b")
    if a is None or pd.isna(a):
        return "-"
    if b is None or pd.isna(b) or r["kind"] == "R" and a == b:
        return str(int(a))
    return f"{int(a)} / {int(b)}"


def _short(v: str) -> str:
    return {REPRODUCED: "repr.", CONTRADICTED: "contr.", IN_PART: "contr. in part",
            INCONCLUSIVE: "inconcl.", PENDING: "pending", NO_READ: "no read"}.get(
        v, "not run" if v.startswith("not run") else v)  # fmt: skip


def _tests_table(tests: pd.DataFrame, read: str, by_key: dict) -> Table:
    mine = tests[tests["read"] == read]
    header = ["test", "kind", "a - b (or row)", "metric", "thesis's side", "S",
              "estimate [95%]", "bootstrap 95%", "p", "power at S (S for 80%)", "verdict",
              "Holm", "notes"]  # fmt: skip
    rows = []
    for _, r in mine.iterrows():
        spec = by_key[r["test"]]
        rows.append([
            r["test"], r["kind"], r.get("compared") or "", metric_text(spec), side_text(spec),
            _s(r), _estimate(r), _boot(r), pval(r.get("p_value")), _power(r), r["verdict"],
            r.get("holm") or "", _notes(r),
        ])  # fmt: skip
    n = mine["holm"].notna().sum()
    caption = (
        f"The {read} read, test by test: estimate, its deciding 95% interval (D, E, NI, MC: "
        "Welch's; L: the log-rank statistic, Kaplan-Meier medians and Welch's interval of the "
        "times counted as the budget; R: the percentile bootstrap; P, U: Clopper-Pearson; O: "
        "one-sample t), the percentile bootstrap beside, p (Welch's; L: the log-rank's), the "
        "power its S had for the thesis's own difference (RULES.md 4.1) and the S for 80%, the "
        f"verdict, and Holm's step-down at 0.05 over the {n} difference tests (D, L, MC) this "
        "read decides (of 41)."
    )
    return Table(header, rows, caption, heading=f"Tests, {read} read")


def _read_s(defs: dict, spec: Spec, read: str, tests: pd.DataFrame) -> str:
    ds = defs["datasets"][spec.data]
    if read == "settling":
        s = ds["settling"]
        if "not_run" in s:
            return "-"
        return f"{s['samples']:,} samples" if "samples" in s else str(s["S"])
    mine = tests[(tests["read"] == read) & (tests["claim"] == spec.claim)]["S_a"].dropna()
    if not len(mine):
        return "-"
    n = int(mine.max())
    return f"{n:,} samples" if "samples" in ds["settling"] else str(n)


def _claims_table(out: dict, defs: dict) -> Table:
    tests, subs, claims = out["tests"], out["subs"], out["claims"]
    first = {}
    for s in specs(defs):
        first.setdefault(s.claim, s)
    header = ["claim", "source", "the claim, in our words", "the thesis: S; what it concluded",
              "thesis-S read: S, verdict", "settling read: S, verdict",
              "sub-claims (thesis-S / settling)"]  # fmt: skip
    rows = []
    for c in defs["claims"]:
        spec = first[c["id"]]
        ds = defs["datasets"][spec.data]
        v = {read: claims.loc[(c["id"], read), "verdict"] for read in READS}
        parts = []
        if len(c["subs"]) > 1 or len(c["subs"][0]["tests"]) > 1:
            for s in c["subs"]:
                a, b = (_short(subs.loc[(s["id"], read), "verdict"]) for read in READS)
                parts.append(f"{s['id'][3:] or s['id']}: {a} / {b}")
        rows.append([
            c["id"], c["source"], c["claim"], f"S = {ds['thesis_S']}; {c['thesis']}",
            f"{_read_s(defs, spec, 'thesis-S', tests)}: {v['thesis-S']}",
            f"{_read_s(defs, spec, 'settling', tests)}: {v['settling']}",
            "; ".join(parts),
        ])  # fmt: skip
    caption = (
        "Per claim: the verdict of each read by RULES.md section 3 (a claim is reproduced when "
        'every sub-claim is, contradicted when one is, "in part" beside a reproduced one, '
        "inconclusive otherwise; pending while its study's new runs are not all packed). The "
        "thesis-S read is of the committed runs, seen before the rules (not pre-registered); the "
        "settling read, of results/claims/runs/, is the verdict of record."
    )
    return Table(header, rows, caption, heading="Verdicts per claim")


CATEGORIES = ("reproduced", "contradicted", "inconclusive", "pending", "other")


def _category(v: str) -> str:
    if v == REPRODUCED:
        return "reproduced"
    if v in (CONTRADICTED, IN_PART):
        return "contradicted"
    if v == INCONCLUSIVE:
        return "inconclusive"
    if v == PENDING:
        return "pending"
    return "other"


def counts(out: dict) -> pd.DataFrame:
    """The verdicts counted per read, at the claim, sub-claim and test level."""
    rows = []
    tests = out["tests"]
    for read in READS:
        for level, verdicts in (
            ("claims", out["claims"].xs(read, level="read")["verdict"]),
            ("sub-claims", out["subs"].xs(read, level="read")["verdict"]),
            ("tests", tests[tests["read"] == read]["verdict"]),
        ):
            cats = pd.Series([_category(v) for v in verdicts])
            row = {"read": read, "level": level, "total": len(cats)}
            row.update({c: int((cats == c).sum()) for c in CATEGORIES})
            rows.append(row)
    return pd.DataFrame(rows)


def _counts_table(out: dict) -> Table:
    df = counts(out)
    header = ["read", "level", "total", *CATEGORIES]
    rows = [[r["read"], r["level"], str(r["total"]), *(str(r[c]) for c in CATEGORIES)]
            for _, r in df.iterrows()]  # fmt: skip
    others = sorted({v for v in out["tests"]["verdict"] if _category(v) == "other"})
    caption = (
        'The verdicts counted (contradicted includes "in part"; other: '
        + ("; ".join(others) if others else "none")
        + '). Inconclusive is never "no difference": the data do not decide at this S.'
    )
    return Table(header, rows, caption, heading="Counts")


def _cross_table(out: dict, defs: dict) -> Table | None:
    cross = defs.get("crosscheck")
    if not cross:
        return None
    tests, ctx = out["tests"], out["ctx"]
    by_key = {s.key: s for s in specs(defs)}
    header = ["test", "read", "fast engine: S, verdict", "reference engine: S, verdict",
              "agreement", "fast - reference, per row [Welch 95%]"]  # fmt: skip
    rows = []
    for read in READS:
        for key in cross["tests"]:
            spec = by_key[key]
            fast = tests[(tests["read"] == read) & (tests["test"] == key)].iloc[0]
            ref = tests[(tests["read"] == read + REFERENCE) & (tests["test"] == key)].iloc[0]
            rows.append([
                key, read, f"{_s(fast)}: {fast['verdict']}", f"{_s(ref)}: {ref['verdict']}",
                agreement(fast["verdict"], ref["verdict"]),
                _engine_diff(ctx, spec, cross["data"], read),
            ])  # fmt: skip
    caption = (
        "The reference-engine cross-check (RULES.md section 6): the reference engine's verdict "
        "beside the fast engine's, agree (the same), compatible (one inconclusive) or disagree "
        "(one reproduced, the other contradicted); a disagreement is an engine difference and "
        "changes no verdict."
    )
    return Table(header, rows, caption, heading="Cross-check: fast and reference engines")


def agreement(fast: str, ref: str) -> str:
    if fast not in DECIDED or ref not in DECIDED:
        return "pending" if PENDING in (fast, ref) else "-"
    if fast == ref:
        return "agree"
    if INCONCLUSIVE in (fast, ref):
        return "compatible"
    return "disagree"


def _engine_diff(ctx: Context, spec: Spec, ref_data: str, read: str) -> str:
    parts = []
    metric = spec.get("metric")
    for row_id in [spec.get("a"), spec.get("b")]:
        if not row_id:
            continue
        try:
            f = ctx.row(read, spec.data, row_id).values(metric)
            r = ctx.row(read, ref_data, row_id).values(metric)
        except Unavailable:
            return "-"
        f, r = stats.present(f), stats.present(r)
        if f.size < 2 or r.size < 2:
            parts.append(f"{label(ctx, (spec.data, row_id))}: -")
            continue
        lo, hi, _p, _n = _welch(f, r)
        d = float(f.mean() - r.mean())
        parts.append(
            f"{label(ctx, (spec.data, row_id))} {METRIC_WORDS.get(metric, metric)}: "
            f"{sig(d, sign=True)} "
            f"[{sig(lo, sign=True)}, {sig(hi, sign=True)}]"
        )
    return "; ".join(parts)


def _car_table(out: dict, defs: dict) -> Table | None:
    cars = [s for s in specs(defs) if "not_run" in defs["datasets"][s.data]["settling"]]
    if not cars:
        return None
    tests = out["tests"]
    header = ["test", "thesis-S read: S, verdict", "power at S", "S a row for 80%",
              "settling read"]  # fmt: skip
    rows, need = [], []
    for spec in cars:
        r = tests[(tests["read"] == "thesis-S") & (tests["test"] == spec.key)].iloc[0]
        s80 = r.get("S_80")
        if s80 is not None and pd.notna(s80):
            need.append(int(s80))
        p = r.get("power")
        rows.append([
            spec.key, f"{_s(r)}: {r['verdict']}", "-" if p is None or pd.isna(p) else f"{p:.2f}",
            "-" if s80 is None or pd.isna(s80) else str(int(s80)),
            defs["datasets"][spec.data]["settling"]["not_run"],
        ])  # fmt: skip
    s = defs["datasets"][cars[0].data]["settling"]
    notes = (
        f"A settling verdict needs {max(need) if need else '?'} sessions a row (the largest S "
        f"above). The command: `{s['command']}`; {s['where']}.",
    )
    return Table(header, rows, "Car racing: the verdict the rules give at the committed S.",
                 notes, heading="Car racing (C21)")  # fmt: skip


TIDY_COLUMNS = ("test", "claim", "sub_claim", "kind", "read", "compared", "runs", "S_a", "S_b",
                "estimate", "ci_low", "ci_high", "boot_low", "boot_high", "p_value", "statistic",
                "km_a", "km_b", "logrank_p", "k", "n_units", "breaks", "power", "S_80",
                "verdict", "disagree", "underpowered", "holm", "sub_claim_verdict",
                "claim_verdict", "note")  # fmt: skip


def tidy_frame(out: dict, defs: dict) -> pd.DataFrame:
    tests = out["tests"].copy()
    by_key = {s.key: s for s in specs(defs)}
    tests["metric"] = [metric_text(by_key[k]) for k in tests["test"]]
    tests["thesis_side"] = [side_text(by_key[k]) for k in tests["test"]]
    extra = []
    for r in tests.itertuples():
        parts = [x for x in (getattr(r, "mc", None), getattr(r, "per_track", None)) if
                 isinstance(x, str) and x]  # fmt: skip
        extra.append("; ".join(parts) if parts else None)
    tests["detail"] = extra
    cols = [c for c in TIDY_COLUMNS if c not in ("compared",)]
    cols = cols[:5] + ["compared", "metric", "thesis_side"] + cols[5:] + ["detail"]
    frame = tests.reindex(columns=cols)
    for col in ("S_a", "S_b", "k", "n_units", "breaks", "S_80"):
        frame[col] = pd.array(frame[col].map(_int_or_na), dtype="Int64")
    for col in ("disagree", "underpowered"):
        frame[col] = frame[col].map(lambda v: None if v is None or pd.isna(v) else bool(v))
    return frame


def _int_or_na(v):
    return pd.NA if v is None or pd.isna(v) else int(v)


def claims_table(found: list[Ledger], root: Path, options: Options) -> StudyTable:
    """The ledger's StudyTable: the verdicts per claim, the counts, each read's tests, the
    cross-check and car racing; its tidy data one line per (test, read)."""
    if not found:
        raise TableError(
            f"{root}: no claims ledger here (no {CLAIMS_DIR}/runs/ under it); name the results "
            "folder: --runs results"
        )
    defs = definitions()
    out = build(found[0].root, defs)
    by_key = {s.key: s for s in specs(defs)}
    shown = [_claims_table(out, defs), _counts_table(out)]
    shown += [_tests_table(out["tests"], read, by_key) for read in READS]
    shown += [t for t in (_cross_table(out, defs), _car_table(out, defs)) if t is not None]
    c = counts(out).set_index(["read", "level"])

    def line(read):
        r = c.loc[(read, "claims")]
        return ", ".join(f"{r[k]} {k}" for k in CATEGORIES if r[k]) or "none"

    intro = (
        "Built by `ctrl-bench table claims --runs results` from the data of "
        "ctrl_bench/data/claims.yaml (written from results/claims/RULES.md; nothing here reads "
        "it) and the packed runs: the thesis-S read on the committed runs RULES.md section 6 "
        "names, the settling read on results/claims/runs/ (admitted by section 5: finished, "
        "started after the rules' first commit, of the study's seed, S, E, N and engine, every "
        "session 0..S-1 once; the ancestry and clean checkout are in each study's "
        f"PROVENANCE.md). Claims at the thesis's S: {line('thesis-S')}; at the settling S: "
        f"{line('settling')}."
    )
    frame = tidy_frame(out, defs)
    return StudyTable(
        tuple(shown), Table.from_frame(frame, tables.CSV_FLOAT), frame=frame, intro=intro,
        title="The claims ledger: the thesis's claims at its S and at the settling S",
    )  # fmt: skip


STUDIES = (
    Study(
        key="claims",
        title="The claims ledger (results/claims/RULES.md): verdicts at both reads",
        help="the claims ledger (RULES.md): each claim's verdict at the thesis's and settling S",
        select=find_ledger,
        table=claims_table,
        order=95.0,
    ),
)
