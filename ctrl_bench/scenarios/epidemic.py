"""Chapter 6: the network SIQHDR model of the COVID-19 epidemic in Italy and its controls.

Twenty regions, each with susceptible S, undetected infected I, quarantined Q, hospitalised H,
deceased D and recovered R (eq. 6.7), one step a day, coupled by the daily commuting fluxes
phi_ij through the free-to-move population (6.8); the mortality rises with the ICU occupancy
0.1 H_i / T_i^H (6.10). The controls act on the social-distancing parameter rho_i and on the
fluxes: the regional bang-bang feedback on each region's ICU ratio (6.11), the same rule on the
national ratio, a national lockdown all year, and no measures. Everything is vectorised over
Monte Carlo samples (arrays of shape (samples, regions)), drawn by a Latin hypercube per region
within +-spread of the nominal parameters (Appendix A.2).

The data the thesis does not print (populations, ICU beds, fluxes, the state on 3 May 2020,
costs) are in ``ctrl_bench/data/epidemic/`` with their source.

This module holds the model, the sampling, the controls and the metrics of Table 6.2; the
scenario wiring (``env=epidemic``), the table, the figures and a gymnasium env build on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import gymnasium as gym
import numpy as np
import pandas as pd

from ctrl_bench.agents.catalog import of_config
from ctrl_bench.checks import ConfigError, choice, integer, is_int, is_real, real
from ctrl_bench.scenarios.base import Scenario

# constants of the model (ctrl_bench/data/epidemic/README.md)
BETA = 0.4  # infection rate, every region
GAMMA = 0.07  # recovery rate of the undetected infected, every region
ZETA0 = 0.0168  # mortality of the hospitalised with free ICU beds (6.10)
ZETAB = 0.0068  # its increase as the ICUs fill (6.10)
ICU_SHARE = 0.1  # ICU patients = 0.1 H (6.10)
COMPARTMENTS = ("S", "I", "Q", "H", "D", "R")
RATES = ("alpha", "psi", "kappa_H", "kappa_Q", "eta_Q", "eta_H")  # sampled, with I0 (A.2)
PARAMETER_SETS = {"thesis": "", "identified": "_ph2"}  # column suffix in regions.csv
SHARES = ("I", "Q", "ICU", "R", "D")  # the daily records: shares of each region's population
NATIONAL = "italy"  # daily.csv's row of the whole country (sums over the regions / N)
METRICS = ("total_cases", "total_deaths", "max_hospitalized", "days_over_capacity",
           "regions_over_capacity", "economic_cost_meur")  # fmt: skip


@dataclass(frozen=True)
class Data:
    """The regions' data: names, N_i, T_i^H, the state on day 0, the two parameter sets, the
    flux matrix without its diagonal (road plus rail, sea and air), the daily lockdown costs."""

    regions: tuple[str, ...]
    population: np.ndarray
    icu_beds: np.ndarray
    initial: dict  # I0, Q0, H0, R0, D0: arrays (M,)
    parameters: dict  # set name -> {rho, alpha, ...: arrays (M,)}
    flux: np.ndarray  # (M, M), zero diagonal
    cost: np.ndarray  # M euro per day in lockdown
    extra_cost: np.ndarray  # the authors' second cost term

    @property
    def M(self) -> int:
        return len(self.regions)


def _csv(name: str) -> pd.DataFrame:
    with resources.files("ctrl_bench").joinpath(f"data/epidemic/{name}").open() as f:
        return pd.read_csv(f)


@lru_cache(maxsize=1)
def load_data() -> Data:
    """The packaged data of the 20 regions."""
    reg = _csv("regions.csv")
    names = tuple(reg["region"])
    flux = np.zeros((len(names), len(names)))
    for name in ("flux_road.csv", "flux_rail_sea_air.csv"):
        f = _csv(name).set_index("from")
        if tuple(f.index) != names or tuple(f.columns) != names:
            raise ValueError(f"{name}: regions not in the order of regions.csv")
        flux += f.to_numpy(dtype=float)
    np.fill_diagonal(flux, 0.0)
    params = {
        key: {p: reg[f"{p}{suffix}"].to_numpy(dtype=float) for p in ("rho", *RATES)}
        for key, suffix in PARAMETER_SETS.items()
    }
    return Data(
        regions=names,
        population=reg["population"].to_numpy(dtype=float),
        icu_beds=reg["icu_beds"].to_numpy(dtype=float),
        initial={k: reg[k].to_numpy(dtype=float) for k in ("I0", "Q0", "H0", "R0", "D0")},
        parameters=params,
        flux=flux,
        cost=reg["lockdown_cost_meur_per_day"].to_numpy(dtype=float),
        extra_cost=reg["lockdown_extra_cost_meur_per_day"].to_numpy(dtype=float),
    )


# --- parameters: nominal, or a Latin hypercube per region (Appendix A.2) ----------------------


def sample_parameters(data: Data, params: str, samples: int, spread: float, seed: int = 0) -> dict:
    """Arrays (samples, M) of rho and the six rates, and I0: each region's own Latin hypercube
    over (alpha, psi, kappa_H, kappa_Q, eta_Q, eta_H, I0), each uniform within +-spread of its
    nominal value; ``spread=0`` gives the nominal values, one sample.

    :param params: ``thesis`` (Table 6.1 as printed) or ``identified`` (the authors' set)
    :param seed: the root seed; region i's hypercube draws from its i-th spawned stream
    """
    from scipy.stats import qmc

    nominal = {**data.parameters[params], "I0": data.initial["I0"]}
    names = (*RATES, "I0")
    if spread == 0:
        return {k: v[None, :].copy() for k, v in nominal.items()}
    out = {k: np.empty((samples, data.M)) for k in names}
    out["rho"] = np.repeat(nominal["rho"][None, :], samples, axis=0)
    streams = np.random.SeedSequence(seed).spawn(data.M)
    for i, stream in enumerate(streams):
        u = qmc.LatinHypercube(d=len(names), rng=np.random.default_rng(stream)).random(samples)
        for j, k in enumerate(names):
            out[k][:, i] = nominal[k][i] * (1.0 + spread * (2.0 * u[:, j] - 1.0))
    return out


# --- the model (6.7)-(6.10) ----------------------------------------------------------------------


def initial_state(data: Data, I0: np.ndarray) -> dict:
    """The state on day 0, arrays (samples, M); S = N - I - Q - H - R - D."""
    n = I0.shape[0]
    x = {k: np.repeat(data.initial[f"{k}0"][None, :], n, axis=0) for k in ("Q", "H", "R", "D")}
    x["I"] = np.asarray(I0, dtype=float).copy()
    x["S"] = data.population[None, :] - x["I"] - x["Q"] - x["H"] - x["R"] - x["D"]
    return x


def flux_matrix(flux: np.ndarray, locked: np.ndarray | None, factor: float) -> np.ndarray:
    """Phi of each sample, (samples, M, M): the off-diagonal fluxes, those into or out of a
    locked-down region multiplied by ``factor`` (once, even between two locked ones), and the
    diagonal phi_ii = 1 - the rest of row i, so that every row sums to 1.

    :param locked: (samples, M) booleans, or None: no region cuts its fluxes
    """
    if locked is None:
        phi = flux[None, :, :].copy()
    else:
        cut = locked[:, :, None] | locked[:, None, :]
        phi = flux[None, :, :] * np.where(cut, factor, 1.0)
    idx = np.arange(flux.shape[0])
    phi[:, idx, idx] = 1.0 - phi.sum(axis=2)
    return phi


class Fluxes:
    """The day's Phi without forming it per sample: phi_ij = F_ij (c + (1 - c) o_i o_j) off the
    diagonal, o the regions whose fluxes are not cut (1 - locked), c the cut factor, and
    phi_ii = 1 - the rest of row i. :meth:`into` and :meth:`out_of` are the two products (6.7a)
    and (6.8) need, as (samples, M) @ (M, M) matrix products; they equal
    :func:`flux_matrix`'s Phi to rounding (a test checks it).

    :param flux: F, the off-diagonal fluxes (M, M), zero diagonal
    :param locked: (samples, M) booleans, or None: no region cuts its fluxes
    :param factor: c
    """

    def __init__(self, flux: np.ndarray, locked: np.ndarray | None = None, factor: float = 1.0):
        self.F, self.c = flux, float(factor)
        rows = flux.sum(axis=1)
        if locked is None:
            self.o = None
            self.d = 1.0 - rows
        else:
            self.o = 1.0 - np.asarray(locked, dtype=float)
            self.d = 1.0 - self.c * rows - (1.0 - self.c) * self.o * (self.o @ flux.T)

    def into(self, v: np.ndarray) -> np.ndarray:
        """sum_k phi_kj v_k, for every j: what region j receives of a quantity v."""
        if self.o is None:
            return v @ self.F + self.d * v
        c, o = self.c, self.o
        return c * (v @ self.F) + (1.0 - c) * o * ((v * o) @ self.F) + self.d * v

    def out_of(self, z: np.ndarray) -> np.ndarray:
        """sum_j phi_ij z_j, for every i: what region i's people meet of z where they go."""
        if self.o is None:
            return z @ self.F.T + self.d * z
        c, o = self.c, self.o
        return c * (z @ self.F.T) + (1.0 - c) * o * ((o * z) @ self.F.T) + self.d * z


def mortality(H: np.ndarray, icu_beds: np.ndarray) -> np.ndarray:
    """zeta(H_i) of (6.10): ZETA0 + ZETAB min(0.1 H_i / T_i^H, 1)."""
    return ZETA0 + ZETAB * np.minimum(ICU_SHARE * H / icu_beds, 1.0)


def step(x: dict, rho: np.ndarray, fluxes: Fluxes, p: dict, icu_beds: np.ndarray) -> dict:
    """One day of (6.7): the next state from ``x`` (arrays (samples, M)), rho (samples, M),
    the day's :class:`Fluxes` and the rates ``p`` (arrays broadcastable to (samples, M))."""
    S, I, Q, H, D, R = (x[k] for k in COMPARTMENTS)
    free = fluxes.into(S + I + R)  # N^p_j (6.8)
    met = fluxes.into(I)  # the infected who meet in j
    force = BETA * fluxes.out_of(rho * met / free)  # per susceptible of i
    new = S * force
    zeta = mortality(H, icu_beds)
    a, psi, kH, kQ, eQ, eH = (p[k] for k in RATES)
    return {
        "S": S - new,  # (6.7a)
        "I": I + new - (GAMMA + a + psi) * I,  # (6.7b)
        "Q": Q + a * I - (kH + eQ) * Q + kQ * H,  # (6.7c)
        "H": H + kH * Q + psi * I - (eH + kQ + zeta) * H,  # (6.7d)
        "D": D + zeta * H,  # (6.7e)
        "R": R + GAMMA * I + eQ * Q + eH * H,  # (6.7f)
    }


# --- the controls: tutors from ICU ratios to lockdown decisions -------------------------------


class RegionalFeedback:
    """The bang-bang rule (6.11) with hysteresis and a minimum time, for every region (or, with
    ``national``, for the country as one region): lock down when the ICU ratio reaches
    ``c_max``, reopen when it falls below ``c_min``, and reverse a decision only once it has
    been kept for more than ``min_days`` days. Every region starts locked down (3 May 2020).

    Called with the ICU ratios of one day, (samples, M) (or a single sample's (M,)), it returns
    the lockdown decisions for the next day, booleans of the same shape; :meth:`reset` starts
    a new run. The ratio of the national rule is sum(0.1 H) / sum(T^H), which the caller
    passes as ``icu`` and ``beds`` to :meth:`national_ratio`.

    :param c_max: the ICU ratio that locks a region down
    :param c_min: the ratio below which it reopens
    :param min_days: days a decision is kept before it may be reversed
    :param flux_factor: the fluxes into and out of a locked-down region are multiplied by this
    :param national: one decision for all regions, on the national ratio
    """

    cuts_fluxes = True

    def __init__(self, c_max, c_min, min_days, flux_factor, national=False):
        c_max, c_min, min_days = float(c_max), float(c_min), int(min_days)
        if not 0.0 <= c_min <= c_max:
            raise ValueError(f"need 0 <= c_min <= c_max, got c_min={c_min}, c_max={c_max}")
        if min_days < 0:
            raise ValueError(f"min_days={min_days}: must be >= 0")
        if not 0.0 <= float(flux_factor) <= 1.0:
            raise ValueError(f"flux_factor={flux_factor}: must lie in [0, 1]")
        self.c_max, self.c_min, self.min_days = c_max, c_min, min_days
        self.flux_factor, self.national = float(flux_factor), bool(national)
        self.locked = self.days = None

    def reset(self, shape) -> np.ndarray:
        """Start a run: every region locked down; the decisions in force on day 0."""
        self.locked = np.ones(shape, dtype=bool)
        self.days = np.zeros(shape, dtype=np.int64)
        return self.locked.copy()

    def __call__(self, ratio) -> np.ndarray:
        ratio = np.asarray(ratio, dtype=float)
        if self.locked is None or self.locked.shape != ratio.shape:
            self.reset(ratio.shape)
        self.days += 1
        may = self.days > self.min_days
        lock = ~self.locked & may & (ratio >= self.c_max)
        reopen = self.locked & may & (ratio < self.c_min)
        switch = lock | reopen
        self.locked = self.locked ^ switch
        self.days[switch] = 0
        return self.locked.copy()


class Always:
    """A fixed decision all year: every region locked down (``locked=True``: the national
    lockdown of Figure 6.4, fluxes at their pre-lockdown level) or none (no measures)."""

    def __init__(self, locked: bool):
        self.value = bool(locked)
        self.cuts_fluxes = False
        self.flux_factor = 1.0
        self.national = False

    def reset(self, shape) -> np.ndarray:
        return np.full(shape, self.value)

    def __call__(self, ratio) -> np.ndarray:
        return np.full(np.shape(ratio), self.value)


def epidemic_regional(c_max, c_min, min_days, flux_factor) -> RegionalFeedback:
    """The regional feedback (6.11), each region on its own ICU ratio."""
    return RegionalFeedback(c_max, c_min, min_days, flux_factor, national=False)


def epidemic_national(c_max, c_min, min_days, flux_factor) -> RegionalFeedback:
    """The same rule on the national ICU ratio: all regions switch together."""
    return RegionalFeedback(c_max, c_min, min_days, flux_factor, national=True)


def epidemic_lockdown() -> Always:
    """Every region locked down all year, fluxes at their pre-lockdown level."""
    return Always(True)


def epidemic_open() -> Always:
    """No measures: every region open all year."""
    return Always(False)


# --- a year of the model, and Table 6.2's metrics ------------------------------------------------


@dataclass
class Year:
    """What one simulated year leaves: the last state, per-sample metrics, and the per-day,
    per-region mean and std across samples of each compartment's share of the population
    (I, Q, ICU = 0.1 H, R, D)."""

    last: dict
    metrics: pd.DataFrame
    mean: dict  # name -> (days, M)
    std: dict
    mean_sq: dict  # the mean of the squares, for pooling chunks of samples exactly
    national_mean: dict  # name -> (days,): the country's share (sums over the regions / N)
    national_mean_sq: dict


class Table62:
    """Table 6.2's metrics of each sample, accumulated day by day (a year of states never needs
    storing): :meth:`day` takes each day's state, :meth:`lockdown` each step's decisions in
    force, :meth:`result` the per-sample frame.

    - total cases: I + Q + H + R + D summed over the regions on the last day;
    - total deaths: D summed over the regions on the last day;
    - max hospitalised: the national peak of ICU patients, 0.1 H summed over the regions;
    - days over capacity: the longest run of consecutive days with that sum above sum T^H;
    - regions over capacity: the regions whose peak 0.1 H_i exceeds their T_i^H;
    - economic cost: the daily cost of every region in lockdown, summed over the steps.

    :param icu_beds: T_i^H, (M,)
    :param cost: the daily lockdown cost of each region, (M,)
    """

    def __init__(self, icu_beds: np.ndarray, cost: np.ndarray):
        self.beds, self.cost = icu_beds, cost
        self.last = None

    def day(self, x: dict) -> None:
        icu = ICU_SHARE * x["H"]
        nat = icu.sum(axis=1)
        over = nat > self.beds.sum()
        if self.last is None:
            self.peak_region, self.peak = icu.copy(), nat.copy()
            self.run = over.astype(np.int64)
            self.longest = self.run.copy()
            self.total_cost = np.zeros(nat.shape)
        else:
            self.peak_region = np.maximum(self.peak_region, icu)
            self.peak = np.maximum(self.peak, nat)
            self.run = np.where(over, self.run + 1, 0)
            self.longest = np.maximum(self.longest, self.run)
        self.last = x

    def lockdown(self, locked: np.ndarray) -> None:
        self.total_cost = self.total_cost + (locked * self.cost).sum(axis=1)

    def result(self) -> pd.DataFrame:
        x = self.last
        return pd.DataFrame(
            {
                "sample": np.arange(len(self.peak)),
                "total_cases": (x["I"] + x["Q"] + x["H"] + x["R"] + x["D"]).sum(axis=1),
                "total_deaths": x["D"].sum(axis=1),
                "max_hospitalized": self.peak,
                "days_over_capacity": self.longest,
                "regions_over_capacity": (self.peak_region > self.beds).sum(axis=1),
                "economic_cost_meur": self.total_cost,
            }
        )


def simulate(data: Data, p: dict, tutor, days: int, cost_terms: int) -> Year:
    """Run the model ``days`` days (days - 1 steps) under ``tutor``'s decisions.

    Timing: on day t, rho follows the decisions in force (every region locked down on day 0),
    the fluxes follow the previous day's decisions (pre-lockdown fluxes on day 0), and the
    decisions for day t + 1 come from day t's ICU ratios. A region in lockdown on day t costs
    its daily cost on that step (``cost_terms=2`` adds the authors' second cost term).

    :param p: :func:`sample_parameters`' arrays (rho and the rates, (samples, M); I0)
    """
    n, M = p["I0"].shape
    rho_lo = p["rho"]
    rho_hi = np.minimum(1.0, 3.0 * rho_lo)  # the relaxed value of (6.11)
    rates = {k: p[k] for k in RATES}
    x = initial_state(data, p["I0"])
    beds, pop = data.icu_beds, data.population
    shape = (n, 1) if getattr(tutor, "national", False) else (n, M)
    locked = np.broadcast_to(tutor.reset(shape), (n, M))
    flux_locked = None  # day 0: pre-lockdown fluxes
    factor = tutor.flux_factor
    table = Table62(beds, data.cost + (data.extra_cost if cost_terms == 2 else 0.0))
    shares = SHARES
    s1 = {k: np.zeros((days, M)) for k in shares}
    s2 = {k: np.zeros((days, M)) for k in shares}
    n1 = {k: np.zeros(days) for k in shares}
    n2 = {k: np.zeros(days) for k in shares}

    def note(t, x):
        table.day(x)
        for k in shares:
            count = ICU_SHARE * x["H"] if k == "ICU" else x[k]
            v = count / pop
            s1[k][t] = v.mean(axis=0)
            s2[k][t] = (v * v).mean(axis=0)
            w = count.sum(axis=1) / pop.sum()
            n1[k][t], n2[k][t] = w.mean(), (w * w).mean()

    note(0, x)
    for t in range(days - 1):
        rho = np.where(locked, rho_lo, rho_hi)
        fluxes = Fluxes(data.flux, flux_locked if tutor.cuts_fluxes else None, factor)
        table.lockdown(locked)
        icu = ICU_SHARE * x["H"]
        ratio = icu.sum(axis=1, keepdims=True) / beds.sum() if tutor.national else icu / beds
        decided = np.broadcast_to(tutor(ratio), (n, M))
        x = step(x, rho, fluxes, rates, beds)
        flux_locked, locked = locked, decided
        note(t + 1, x)
    std = {k: np.sqrt(np.maximum(s2[k] - s1[k] ** 2, 0.0)) for k in shares}
    return Year(last=x, metrics=table.result(), mean=s1, std=std, mean_sq=s2,
                national_mean=n1, national_mean_sq=n2)  # fmt: skip


def population_total(x: dict) -> np.ndarray:
    """S + I + Q + H + D + R over the regions, per sample."""
    return sum(x[k] for k in COMPARTMENTS).sum(axis=1)


# --- the gymnasium env: one sample of the model as a control problem ---------------------------


class ItalyEpidemicEnv(gym.Env):
    """The network model of Italy as a control problem: each day, which regions are locked down.

    ## Action space

    | | meaning |
    |---|---|
    | `MultiBinary(20)` | 1: the region is locked down tomorrow (rho_i low, its fluxes cut) |

    ## Observation space

    `Box(0, inf, (20, 5), float64)`: per region (alphabetical, `ctrl_bench.scenarios.epidemic.
    load_data().regions`), the shares S_i / N_i, I_i / N_i, Q_i / N_i, H_i / N_i of its
    population and its ICU ratio 0.1 H_i / T_i^H.

    ## Rewards

    -(the day's new deaths + ``cost_weight`` x the day's lockdown cost in M euro).

    ## Starting state

    3 May 2020 (day 0): every region locked down, the nominal parameters of the chosen set
    (``params``), I0 as estimated. Deterministic: the model has no noise.

    ## Episode end

    Truncated after ``days - 1`` steps (a year: 364). The decisions follow the timing of
    :func:`simulate`: an action chosen on day t's observation is in force on day t + 1, and the
    fluxes follow the previous day's decisions; so a tutor driving this env reproduces
    :func:`simulate` with ``spread=0``. ``info["cost"]`` and ``info["deaths"]``: the day's.

    :param params: ``identified`` (the authors' set) or ``thesis`` (Table 6.1 as printed)
    :param days: the horizon
    :param cost_weight: deaths per M euro of lockdown cost in the reward
    :param flux_factor: the fluxes of a locked-down region are multiplied by this
    """

    metadata = {"render_modes": []}

    def __init__(self, params="identified", days=365, cost_weight=0.0, flux_factor=0.3):
        if not isinstance(params, str) or params not in PARAMETER_SETS:
            raise ValueError(f"params={params!r}: one of {sorted(PARAMETER_SETS)}")
        if not is_int(days) or days < 2:
            raise ValueError(f"days={days!r}: an integer >= 2 (the horizon; a year is 365)")
        if not is_real(cost_weight) or cost_weight < 0:
            raise ValueError(f"cost_weight={cost_weight!r}: a finite number >= 0")
        if not is_real(flux_factor) or not 0.0 <= flux_factor <= 1.0:
            raise ValueError(f"flux_factor={flux_factor!r}: a number in [0, 1]")
        self.data = load_data()
        self.p = sample_parameters(self.data, params, samples=1, spread=0)
        self.days, self.cost_weight = int(days), float(cost_weight)
        self.flux_factor = float(flux_factor)
        M = self.data.M
        self.action_space = gym.spaces.MultiBinary(M)
        self.observation_space = gym.spaces.Box(0.0, np.inf, (M, 5), np.float64)

    def _obs(self) -> np.ndarray:
        x, d = self.x, self.data
        shares = [x[k][0] / d.population for k in ("S", "I", "Q", "H")]
        return np.stack([*shares, ICU_SHARE * x["H"][0] / d.icu_beds], axis=1)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = initial_state(self.data, self.p["I0"])
        self.locked = np.ones((1, self.data.M), dtype=bool)
        self.flux_locked = None
        self.t = 0
        return self._obs(), {"day": 0}

    def step(self, action):
        d, p = self.data, self.p
        decided = self._decisions(action).reshape(1, d.M)
        rho = np.where(self.locked, p["rho"], np.minimum(1.0, 3.0 * p["rho"]))
        cost = float((self.locked * d.cost).sum())
        fluxes = Fluxes(d.flux, self.flux_locked, self.flux_factor)
        deaths_before = self.x["D"].sum()
        self.x = step(self.x, rho, fluxes, {k: p[k] for k in RATES}, d.icu_beds)
        self.flux_locked, self.locked = self.locked, decided
        self.t += 1
        deaths = float(self.x["D"].sum() - deaths_before)
        reward = -(deaths + self.cost_weight * cost)
        truncated = self.t >= self.days - 1
        return (
            self._obs(),
            reward,
            False,
            truncated,
            {"day": self.t, "cost": cost, "deaths": deaths},
        )

    def _decisions(self, action) -> np.ndarray:
        """``action`` as booleans, where it is one of the action space's: M values, each 0 or
        1 (booleans, integers or floats); else ValueError."""
        try:
            a = np.asarray(action)
            ok = a.shape == (self.data.M,) and (
                a.dtype == bool
                or np.issubdtype(a.dtype, np.number)
                and bool(np.isin(a, (0, 1)).all())
            )
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(
                f"action {action!r} is not in the action space MultiBinary({self.data.M}): "
                f"{self.data.M} values, each 0 or 1"
            )
        return a.astype(bool)


class ObservationFeedback:
    """The regional (or national) feedback of :class:`RegionalFeedback` on the env's
    observation: reads the ICU ratios (column 4), returns the MultiBinary action. Call
    :meth:`reset` at each episode's start (the rule has memory: the days a decision is kept).

    :param c_max, c_min, min_days: as :class:`RegionalFeedback`'s (``conf/tutor/
        epidemic_regional.yaml`` has the thesis's)
    :param national: decide on the national ratio (the env's beds weigh the regions)
    """

    def __init__(self, c_max, c_min, min_days, national=False):
        # the env cuts the fluxes itself (its flux_factor): the rule's factor is not read here
        self.rule = RegionalFeedback(c_max, c_min, min_days, 1.0, national=national)
        self.beds = load_data().icu_beds
        self.reset()

    def reset(self) -> None:
        self.rule.reset((1,) if self.rule.national else (load_data().M,))

    def __call__(self, obs) -> np.ndarray:
        ratio = np.asarray(obs, dtype=float)[:, 4]
        if self.rule.national:
            ratio = np.array([(ratio * self.beds).sum() / self.beds.sum()])
        locked = self.rule(ratio)
        return np.broadcast_to(locked, (len(self.beds),)).astype(np.int8)


# --- the scenario: env=epidemic, the controls as tutors (algo=tutor) --------------------------


@dataclass(frozen=True)
class Epidemic(Scenario):
    """The Monte Carlo of Chapter 6 as a ctrl-bench scenario: ``algo=tutor`` with one of the
    controls (``tutor=epidemic_regional``, ``epidemic_national``, ``epidemic_lockdown``,
    ``epidemic_open``). The samples are split among the run's S sessions (session i takes its
    share of the one hypercube drawn from the run's seed), so sessions run in parallel and a
    stopped run resumes; each leaves its rows of ``samples.csv`` (Table 6.2's metrics per
    sample) and ``daily.csv`` (per day and region, the sum and sum of squares over its samples
    of each share in :data:`SHARES`, for means and stds across all samples; region
    :data:`NATIONAL` is the country's).

    :param days: the horizon, one step a day (365)
    :param params: ``identified`` or ``thesis`` (:data:`PARAMETER_SETS`)
    :param samples: Monte Carlo samples (10,000)
    :param spread: each sampled parameter within +-spread of nominal; 0: the nominal ones only
    :param cost_terms: 1: the daily lockdown cost; 2: with the authors' second term

    The values are stated once, in ``conf/env/epidemic.yaml``.
    """

    days: int
    params: str
    samples: int
    spread: float
    cost_terms: int

    episodic = False

    @property
    def tabular(self) -> bool:
        return True

    @classmethod
    def from_config(cls, cfg: dict) -> Epidemic:
        integer(cfg, "env.days", 2)
        choice(cfg, "env.params", set(PARAMETER_SETS))
        integer(cfg, "env.samples", 1)
        real(cfg, "env.spread", 0.0, 1.0, hi_open=True)
        choice(cfg, "env.cost_terms", {1, 2})
        e = cfg["env"]
        if cfg.get("steps") != e["days"]:
            raise ConfigError("steps", cfg.get("steps"), f"one step a day: env.days = {e['days']}")
        n = e["samples"] if e["spread"] > 0 else 1
        if isinstance(cfg.get("sessions"), int) and cfg["sessions"] > n:
            raise ConfigError(
                "sessions", cfg["sessions"], f"at most the {n} samples (each session takes some)"
            )
        return cls(
            days=int(e["days"]),
            params=str(e["params"]),
            samples=int(e["samples"]),
            spread=float(e["spread"]),
            cost_terms=int(e["cost_terms"]),
        )

    # memory per Monte Carlo sample, in arrays of (samples, M) float64: a worker draws every
    # sample's parameters (8 arrays and the hypercube's draws: 10), and a day of the model on
    # its share holds the state, the next one and their temporaries (50, measured: about 7 kB
    # a sample for M = 20); the parent keeps each sample's row of samples.csv (400 bytes)
    PARAMETER_ARRAYS, MODEL_ARRAYS, RECORD_BYTES = 10, 50, 400

    def memory_need(self, cfg: dict, workers: int) -> tuple[int, str]:
        """The bytes a run of ``cfg`` needs at its peak, with ``workers`` sessions at once, and
        the key that sets it (``env.samples``), for the runs' memory check."""
        M = load_data().M
        n = self.samples if self.spread > 0 else 1
        sessions = int(cfg["sessions"])
        share = -(-n // sessions)
        per_worker = n * self.PARAMETER_ARRAYS * M * 8 + share * self.MODEL_ARRAYS * M * 8
        return workers * per_worker + n * self.RECORD_BYTES, "env.samples"

    def check_agent(self, cfg: dict) -> None:
        declared = of_config(cfg)  # the tutor alone: a policy that needs a tutor
        if declared is None or not (declared.family == "policy" and declared.tutored):
            raise ConfigError(
                "algo", cfg["algo"]["name"], "env=epidemic runs algo=tutor: its controls are "
                "tutors (tutor=epidemic_regional, epidemic_national, epidemic_lockdown, "
                "epidemic_open)",
            )  # fmt: skip

    def check_tutor(self, tutor, cfg: dict) -> None:
        if not all(hasattr(tutor, a) for a in ("reset", "flux_factor", "cuts_fluxes")):
            raise ConfigError(
                "tutor._target_", cfg["tutor"]["_target_"],
                "a control of ctrl_bench.scenarios.epidemic (epidemic_regional, ...): it "
                "decides lockdowns from ICU ratios",
            )  # fmt: skip

    def _share(self, spec, session: int) -> slice:
        n = self.samples if self.spread > 0 else 1
        bounds = np.linspace(0, n, spec.sessions + 1).round().astype(int)
        return slice(int(bounds[session]), int(bounds[session + 1]))

    def run_tabular(self, spec, session, seed, progress=None) -> dict:
        """Session ``session``'s share of the samples, a year each under the tutor."""
        data = load_data()
        p = sample_parameters(data, self.params, self.samples, self.spread, seed=spec.seed)
        part = self._share(spec, session)
        year = simulate(
            data, {k: v[part] for k, v in p.items()}, self.make_tutor(spec.tutor),
            days=self.days, cost_terms=self.cost_terms,
        )  # fmt: skip
        n = part.stop - part.start
        m = year.metrics
        table = np.column_stack([np.arange(part.start, part.stop), m[list(METRICS)].to_numpy()])
        if progress is not None:
            progress(session, spec.episodes)
        return {
            "session": session,
            "samples": table,
            "daily_sum": np.stack(
                [np.column_stack([year.mean[k], year.national_mean[k]]) * n for k in SHARES],
                axis=-1,
            ),
            "daily_sumsq": np.stack(
                [np.column_stack([year.mean_sq[k], year.national_mean_sq[k]]) * n for k in SHARES],
                axis=-1,
            ),
            "count": np.array(n),
        }

    def fits(self, saved: dict, spec) -> bool:
        if not {"samples", "daily_sum", "daily_sumsq", "count"} <= set(saved):
            return False
        M = load_data().M
        return (
            saved["daily_sum"].shape == (self.days, M + 1, len(SHARES))
            and saved["samples"].ndim == 2
            and saved["samples"].shape[1] == 1 + len(METRICS)
        )

    def records(self, session: int, result: dict) -> dict:
        """``samples.csv`` and ``daily.csv`` rows of one session."""
        rows = result["samples"]
        samples = pd.DataFrame(rows[:, 1:], columns=list(METRICS))
        samples.insert(0, "sample", rows[:, 0].astype(np.int64))
        samples.insert(0, "session", session)
        for k in ("days_over_capacity", "regions_over_capacity"):
            samples[k] = samples[k].astype(np.int64)
        days, M, _ = result["daily_sum"].shape
        regions = (*load_data().regions, NATIONAL)
        daily = pd.DataFrame(
            {
                "session": session,
                "day": np.repeat(np.arange(days), M),
                "region": np.tile(regions, days),
                "count": int(result["count"]),
            }
        )
        for j, k in enumerate(SHARES):
            daily[f"{k}_sum"] = result["daily_sum"][:, :, j].ravel()
            daily[f"{k}_sumsq"] = result["daily_sumsq"][:, :, j].ravel()
        return {"samples.csv": samples, "daily.csv": daily}
