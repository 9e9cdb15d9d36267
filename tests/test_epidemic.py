"""The network model of Italy (Chapter 6): conservation, one day by hand, the controls'
hysteresis and minimum time, the Latin hypercube."""

import numpy as np
import pandas as pd
import pytest
from conftest import conf_env, conf_tutor

from ctrl_bench.scenarios import epidemic as ep

ENV = conf_env("epidemic")  # the scenario's keys as conf/env/epidemic.yaml states them
COST_TERMS = ENV["cost_terms"]


@pytest.fixture(scope="module")
def data():
    return ep.load_data()


def test_the_data_are_the_twenty_regions_with_fluxes_that_leave_room_on_the_diagonal(data):
    assert data.M == 20 and data.regions[0] == "abruzzo" and data.regions[-1] == "veneto"
    assert 59e6 < data.population.sum() < 61e6
    assert (data.icu_beds > 0).all() and np.all(np.diag(data.flux) == 0)
    phi = ep.flux_matrix(data.flux, None, 0.3)[0]
    assert np.allclose(phi.sum(axis=1), 1.0) and (np.diag(phi) > 0.9).all()


@pytest.mark.parametrize("tutor", ["regional", "national", "lockdown", "open"])
def test_the_whole_population_is_conserved_every_day(data, tutor):
    p = ep.sample_parameters(data, "identified", samples=8, spread=0.2, seed=1)
    x = ep.initial_state(data, p["I0"])
    total = ep.population_total(x)
    ctl = conf_tutor(f"epidemic_{tutor}")
    locked = np.broadcast_to(ctl.reset((8, 1) if ctl.national else (8, 20)), (8, 20))
    rho = np.where(locked, p["rho"], np.minimum(1, 3 * p["rho"]))
    for t in range(60):
        fluxes = ep.Fluxes(data.flux, locked if t % 2 else None, 0.3)  # on, cut or not
        x = ep.step(x, rho, fluxes, {k: p[k] for k in ep.RATES}, data.icu_beds)
        np.testing.assert_allclose(ep.population_total(x), total, rtol=1e-9)
        assert all((x[k] >= 0).all() for k in ep.COMPARTMENTS)


def test_one_day_by_hand_for_two_regions():
    flux = np.array([[0.0, 0.1], [0.05, 0.0]])
    phi = ep.flux_matrix(flux, None, 0.3)[0]
    assert np.allclose(phi, [[0.9, 0.1], [0.05, 0.95]])
    x = {"S": np.array([[900.0, 1800.0]]), "I": np.array([[50.0, 100.0]]),
         "Q": np.array([[20.0, 40.0]]), "H": np.array([[10.0, 30.0]]),
         "D": np.array([[5.0, 6.0]]), "R": np.array([[15.0, 24.0]])}  # fmt: skip
    rho = np.array([[0.5, 0.25]])
    p = {"alpha": np.array([0.1, 0.2]), "psi": np.array([0.02, 0.03]),
         "kappa_H": np.array([0.01, 0.02]), "kappa_Q": np.array([0.05, 0.04]),
         "eta_Q": np.array([0.03, 0.01]), "eta_H": np.array([0.06, 0.07])}  # fmt: skip
    beds = np.array([2.0, 100.0])
    new = ep.step(x, rho, ep.Fluxes(flux), p, beds)
    # by hand: N^p_j = sum_k phi_kj (S + I + R)_k, then the force on each region's susceptibles
    sir = [900 + 50 + 15, 1800 + 100 + 24]
    Np = [0.9 * sir[0] + 0.05 * sir[1], 0.1 * sir[0] + 0.95 * sir[1]]
    met = [0.9 * 50 + 0.05 * 100, 0.1 * 50 + 0.95 * 100]
    f0 = 0.4 * (0.5 * 0.9 * met[0] / Np[0] + 0.25 * 0.1 * met[1] / Np[1])
    f1 = 0.4 * (0.5 * 0.05 * met[0] / Np[0] + 0.25 * 0.95 * met[1] / Np[1])
    zeta0 = 0.0168 + 0.0068 * min(0.1 * 10 / 2, 1)  # region 0: ICU ratio 0.5
    zeta1 = 0.0168 + 0.0068 * min(0.1 * 30 / 100, 1)
    want = {
        "S": [900 - 900 * f0, 1800 - 1800 * f1],
        "I": [50 + 900 * f0 - (0.07 + 0.1 + 0.02) * 50,
              100 + 1800 * f1 - (0.07 + 0.2 + 0.03) * 100],
        "Q": [20 + 0.1 * 50 - (0.01 + 0.03) * 20 + 0.05 * 10,
              40 + 0.2 * 100 - (0.02 + 0.01) * 40 + 0.04 * 30],
        "H": [10 + 0.01 * 20 + 0.02 * 50 - (0.06 + 0.05 + zeta0) * 10,
              30 + 0.02 * 40 + 0.03 * 100 - (0.07 + 0.04 + zeta1) * 30],
        "D": [5 + zeta0 * 10, 6 + zeta1 * 30],
        "R": [15 + 0.07 * 50 + 0.03 * 20 + 0.06 * 10, 24 + 0.07 * 100 + 0.01 * 40 + 0.07 * 30],
    }  # fmt: skip
    for k, v in want.items():
        np.testing.assert_allclose(new[k][0], v, rtol=1e-12, err_msg=k)


def test_a_locked_down_regions_fluxes_are_cut_once():
    flux = np.array([[0.0, 0.1, 0.2], [0.05, 0.0, 0.1], [0.3, 0.1, 0.0]])
    locked = np.array([[True, True, False]])
    phi = ep.flux_matrix(flux, locked, 0.3)[0]
    assert phi[0, 1] == pytest.approx(0.03) and phi[1, 0] == pytest.approx(0.015)  # both locked
    assert phi[0, 2] == pytest.approx(0.06) and phi[2, 1] == pytest.approx(0.03)
    np.testing.assert_allclose(phi.sum(axis=1), 1.0)


def test_the_bang_bang_rule_has_hysteresis_and_a_minimum_time():
    ctl = ep.RegionalFeedback(c_max=0.2, c_min=0.05, min_days=3, flux_factor=0.3)
    assert ctl.reset((1,)).tolist() == [True]  # every region starts locked down
    ratios = [0.01, 0.01, 0.01, 0.01, 0.10, 0.19, 0.20, 0.30, 0.04, 0.04, 0.04, 0.04]
    got = [bool(ctl(np.array([r]))[0]) for r in ratios]
    # locked on days 1-3 whatever the ratio (min_days), reopens on day 4 (0.01 < c_min); 0.10
    # and 0.19 lie in the band; 0.20 reaches c_max on the reopening's third day, too soon; it
    # locks on the fourth (0.30); 0.04 cannot reopen it until that decision is 4 days old
    assert got == [True, True, True, False, False, False, False, True, True, True, True, False]
    assert ep.RegionalFeedback(0.2, 0.05, 7, 0.3)(np.array([0.05])).tolist() == [True]  # not below


def test_the_national_rule_switches_every_region_together(data):
    p = ep.sample_parameters(data, "identified", samples=1, spread=0)
    year = ep.simulate(data, p, conf_tutor("epidemic_national"), 120, COST_TERMS)
    # all regions locked down or open together: the cost is a whole number of national days
    days_locked = year.metrics["economic_cost_meur"].iloc[0] / data.cost.sum()
    assert days_locked == pytest.approx(round(days_locked), abs=1e-6)


def test_latin_hypercube_samples_stay_within_the_spread_and_hit_each_stratum_once(data):
    n, spread = 50, 0.2
    p = ep.sample_parameters(data, "thesis", samples=n, spread=spread, seed=3)
    nominal = {**data.parameters["thesis"], "I0": data.initial["I0"]}
    for k in (*ep.RATES, "I0"):
        lo, hi = nominal[k] * (1 - spread), nominal[k] * (1 + spread)
        assert ((p[k] >= lo - 1e-12) & (p[k] <= hi + 1e-12)).all(), k
        for i in np.flatnonzero(nominal[k] > 0):  # a zero nominal value has no strata
            u = (p[k][:, i] / nominal[k][i] - (1 - spread)) / (2 * spread)
            strata = np.floor(u * n).astype(int)
            assert sorted(strata) == list(range(n)), (k, i)
    assert (p["rho"] == data.parameters["thesis"]["rho"]).all()  # rho is not sampled
    again = ep.sample_parameters(data, "thesis", samples=n, spread=spread, seed=3)
    assert all((again[k] == p[k]).all() for k in p)
    nominal_only = ep.sample_parameters(data, "thesis", samples=5, spread=0)
    assert nominal_only["alpha"].shape == (1, 20)


def test_the_national_lockdown_costs_364_days_of_every_region(data):
    p = ep.sample_parameters(data, "identified", samples=1, spread=0)
    year = ep.simulate(data, p, ep.epidemic_lockdown(), ENV["days"], COST_TERMS)
    # thesis Table 6.2: 610,480 +- 0 M euro, 364 steps of a 365-day run
    assert year.metrics["economic_cost_meur"].iloc[0] == pytest.approx(364 * data.cost.sum())
    assert round(year.metrics["economic_cost_meur"].iloc[0]) == 610480


def test_the_fast_flux_products_equal_the_explicit_matrix(data):
    rng = np.random.default_rng(0)
    locked = rng.random((6, 20)) < 0.4
    v, z = rng.random((6, 20)) * 1e5, rng.random((6, 20))
    for cut in (None, locked):
        phi = ep.flux_matrix(data.flux, cut, 0.3)
        fast = ep.Fluxes(data.flux, cut, 0.3)
        np.testing.assert_allclose(fast.into(v), np.einsum("nkj,nk->nj", phi, v), rtol=1e-12)
        np.testing.assert_allclose(fast.out_of(z), np.einsum("nij,nj->ni", phi, z), rtol=1e-12)


@pytest.mark.filterwarnings("ignore:.*probably too high")  # the ICU ratio has no upper bound
def test_the_gymnasium_env_passes_the_checker():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    env = gym.make("ctrl_bench/ItalyEpidemic-v0", days=10).unwrapped
    check_env(env, skip_render_check=True)


@pytest.mark.parametrize("national", [False, True])
def test_the_tutor_driving_the_env_gives_the_vectorised_models_year(data, national):
    env = ep.ItalyEpidemicEnv(params="identified", days=200)
    rule = conf_tutor("epidemic_regional")  # the thesis's c_max, c_min, min_days
    tutor = ep.ObservationFeedback(rule.c_max, rule.c_min, rule.min_days, national=national)
    obs, _ = env.reset(seed=0)
    tutor.reset()
    total_cost = 0.0
    done = False
    while not done:
        obs, _, _, done, info = env.step(tutor(obs))
        total_cost += info["cost"]
    p = ep.sample_parameters(data, "identified", samples=1, spread=0)
    make = "epidemic_national" if national else "epidemic_regional"
    year = ep.simulate(data, p, conf_tutor(make), 200, COST_TERMS)
    for k in ep.COMPARTMENTS:
        np.testing.assert_allclose(env.x[k], year.last[k], rtol=1e-9, err_msg=k)
    assert total_cost == pytest.approx(year.metrics["economic_cost_meur"].iloc[0], rel=1e-12)


def test_each_table_6_2_metric_on_a_synthetic_trajectory():
    beds, cost = np.array([10.0, 20.0]), np.array([1.5, 2.0])
    table = ep.Table62(beds, cost)
    zero = np.zeros((1, 2))
    # ICU = 0.1 H: national capacity 30, over it on days 1-2 (35) but not on day 4 (30, equal);
    # region 0 peaks at 25 > 10, region 1 at 20, its capacity (not over)
    icu_per_day = [[5, 5], [25, 10], [20, 15], [1, 1], [10, 20], [0, 0]]
    for k, icu in enumerate(icu_per_day):
        x = {"S": zero + 100, "I": zero + k, "Q": zero + 1, "H": 10 * np.array([icu], float),
             "R": zero + 2, "D": zero + k}  # fmt: skip
        table.day(x)
    for locked in ([True, True], [True, False], [False, False]):
        table.lockdown(np.array([locked]))
    m = table.result().iloc[0]
    assert m["total_cases"] == pytest.approx(2 * (5 + 1 + 0 + 2 + 5))  # the last day's I+Q+H+R+D
    assert m["total_deaths"] == pytest.approx(10)
    assert m["max_hospitalized"] == pytest.approx(35)
    assert m["days_over_capacity"] == 2  # the longest run of days over
    assert m["regions_over_capacity"] == 1
    assert m["economic_cost_meur"] == pytest.approx(3.5 + 1.5)


def test_env_epidemic_runs_from_the_command_line_and_builds_table_6_2(tmp_path):
    from ctrl_bench import cli, tables

    base = ["env=epidemic", "algo=tutor", "env.samples=12", "env.days=40", "sessions=2",
            "episodes=1", "jobs=1"]  # fmt: skip
    for tutor in ("epidemic_regional", "epidemic_lockdown"):
        assert cli.main(["run", *base, f"tutor={tutor}", f"out={tmp_path}/runs/{tutor}"]) == 0
    samples = pd.read_csv(tmp_path / "runs" / "epidemic_regional" / "samples.csv")
    assert sorted(samples["sample"]) == list(range(12)) and set(samples["session"]) == {0, 1}
    daily = pd.read_csv(tmp_path / "runs" / "epidemic_regional" / "daily.csv")
    assert len(daily) == 2 * 40 * 21 and daily.groupby("day")["count"].sum().eq(12 * 21).all()
    italy = daily[daily["region"] == "italy"].groupby("day")[["D_sum", "count"]].sum()
    np.testing.assert_allclose(  # the country's deaths share on the last day, per sample
        italy["D_sum"].iloc[-1] / 12, (samples["total_deaths"] / 60359546).mean(), rtol=1e-8
    )
    text = tables.render("6.2", tmp_path / "runs", paper=True)
    assert "| Intermittent regional |" in text and "| National lockdown |" in text
    assert "610480" in text  # the thesis's lockdown cost beside ours
    # the sessions' share of the samples equals one run of all of them in one process
    p = ep.sample_parameters(ep.load_data(), "identified", samples=12, spread=0.2, seed=0)
    whole = ep.simulate(ep.load_data(), p, conf_tutor("epidemic_regional"), 40, COST_TERMS)
    whole = whole.metrics
    np.testing.assert_allclose(
        samples.sort_values("sample")["total_deaths"], whole["total_deaths"], rtol=1e-9
    )  # the CSV keeps 10 significant digits


@pytest.mark.parametrize(
    "args,key",
    [
        (["algo=ql"], "algo"),
        (["algo=tutor", "steps=10"], "steps"),
        (["algo=tutor", "env.samples=3", "sessions=4"], "sessions"),
        (["algo=tutor", "env.params=other"], "env.params"),
        (["algo=tutor", "tutor=cartpole_lqr"], "tutor._target_"),
        (["algo=tutor", "tutor.c_min=0.5"], "tutor._target_"),  # above c_max
    ],
)
def test_bad_epidemic_input_is_one_line(args, key, tmp_path, capsys):
    from ctrl_bench import cli

    with pytest.raises(SystemExit) as exc:
        cli.main(["run", "env=epidemic", *args, f"out={tmp_path}/run"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{key}=" in err, err


def test_figures_6_3_and_6_4_are_drawn_from_the_runs(tmp_path):
    from ctrl_bench import cli, plots

    base = ["env=epidemic", "algo=tutor", "env.samples=6", "env.days=30", "sessions=1",
            "episodes=1", "jobs=1"]  # fmt: skip
    for tutor in ("epidemic_regional", "epidemic_national", "epidemic_lockdown"):
        assert cli.main(["run", *base, f"tutor={tutor}", f"out={tmp_path}/runs/{tutor}"]) == 0
    for figure in ("6.3", "6.4"):
        out = plots.render(figure, tmp_path / "runs", tmp_path / f"fig{figure}.png")
        assert out.stat().st_size > 10_000
    with pytest.raises(plots.TableError, match="tutor national"):
        plots.render("6.3", tmp_path / "runs" / "epidemic_regional", tmp_path / "x.png")


def test_the_gymnasium_envs_defaults_are_the_scenarios_yaml():
    """gymnasium.make("ctrl_bench/ItalyEpidemic-v0") takes no config: its keyword defaults
    are the gymnasium-facing copy of the yaml's values, and must say the same."""
    import inspect

    defaults = {k: v.default for k, v in inspect.signature(ep.ItalyEpidemicEnv).parameters.items()}
    assert defaults["params"] == ENV["params"] and defaults["days"] == ENV["days"]
    assert defaults["flux_factor"] == conf_tutor("epidemic_regional").flux_factor
