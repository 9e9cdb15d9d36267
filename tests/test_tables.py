"""Welch tables and figures from (synthetic and real) run directories."""

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy import stats as st

from ctrl_bench import cli, stats, tables
from ctrl_bench.tables import TableError


def test_welch_against_scipy_on_known_data():
    a, b = [1.0, 2.0, 3.0, 4.0, 5.0], [2.0, 4.0, 6.0, 8.0, 11.0]
    assert stats.welch_p(a, b) == pytest.approx(st.ttest_ind(a, b, equal_var=False).pvalue)
    # by hand: t = (3 - 6.2) / sqrt(2.5/5 + 12.2/5), Welch-Satterthwaite dof
    va, vb = 2.5 / 5, 12.2 / 5
    t = (3 - 6.2) / np.sqrt(va + vb)
    dof = (va + vb) ** 2 / (va**2 / 4 + vb**2 / 4)
    assert stats.welch_p(a, b) == pytest.approx(2 * st.t.sf(abs(t), dof))
    assert stats.welch_p([1.0, None, 2.0], [3.0]) is None  # too few values
    assert stats.mean_std([1.0, None, 3.0]) == (2.0, pytest.approx(np.sqrt(2)), 2)
    assert stats.mean_std([4.0]) == (4.0, None, 1)


def _fake_run(root, name, algo, omega, returns, goals, k_s, reward="prize"):
    d = root / name
    d.mkdir(parents=True)
    cfg = {
        "env": {"name": "pendulum", "reward": reward, "x_max": 10.0},
        "algo": {"name": algo},
        "omega": omega,
    }
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    rows = []
    for s, (rets, gs) in enumerate(zip(returns, goals, strict=True)):
        for e, (r, g) in enumerate(zip(rets, gs, strict=True), start=1):
            rows.append(
                {
                    "session": s,
                    "episode": e,
                    "return": r,
                    "length": 10,
                    "goal": g,
                    "tutor_share": 0.0,
                    "random_share": 0.0,
                }
            )
    pd.DataFrame(rows).to_csv(d / "episodes.csv", index=False)
    pd.DataFrame(
        {
            "session": range(len(k_s)),
            "k_s": k_s,
            "e_s": [1.0] * len(k_s),
            "J_greedy": [0.0] * len(k_s),
        }
    ).to_csv(d / "control.csv", index=False)
    return d


@pytest.fixture
def runs(tmp_path):
    g = [1] * 20
    _fake_run(
        tmp_path, "ql", "ql", 0.01, [[1.0] * 20, [2.0] * 20, [3.0] * 20], [g, g, g], [10, 12, 14]
    )
    _fake_run(
        tmp_path,
        "ctql",
        "ctql",
        0.01,
        [[10.0] * 20, [11.0] * 20, [12.0] * 20],
        [g, g, [0] * 20],
        [11, 13, None],
    )
    _fake_run(tmp_path, "other", "ql", 0.01, [[0.0] * 20], [g], [1], reward="gym")
    return tmp_path


def test_table_rows_welch_bold_and_na(runs):
    tidy = tables.build("5.1", runs)
    assert list(dict.fromkeys(tidy["row"])) == ["QL", "CTQL"]  # the gym-reward run is not 5.1
    j = tidy.set_index(["row", "metric"])
    assert j.loc[("QL", "J_avg"), "mean"] == pytest.approx(2.0)
    assert j.loc[("CTQL", "J_avg"), "mean"] == pytest.approx(11.0)
    p = st.ttest_ind([10.0, 11.0, 12.0], [1.0, 2.0, 3.0], equal_var=False).pvalue
    assert j.loc[("CTQL", "J_avg"), "p_value"] == pytest.approx(p)
    assert j.loc[("CTQL", "J_avg"), "significant"]
    assert j.loc[("CTQL", "E_t"), "n"] == 2  # one session never reached the goal
    assert j.loc[("QL", "E_t"), "mean"] == 11
    md = tables.render("5.1", runs)
    assert "**11 ± 1**" in md and "(2/3)" in md
    md = tables.render("5.1", runs, paper=True)
    assert "2726 ± 742" in md and "(thesis)" in md
    assert "p_value" in tables.render("5.1", runs, fmt="csv")
    tex = tables.render("5.1", runs, fmt="tex")
    assert r"\textbf" in tex and r"E\_t" in tex and r"(80\%)" in tex  # escaped for LaTeX
    assert "detectable (80%)" not in tex
    ctrl = tables.build("5.3", runs).set_index(["row", "metric"])
    assert ctrl.loc[("QL", "k_s"), "mean"] == pytest.approx(12.0)
    assert ctrl.loc[("QL", "e_s_over_xmax"), "mean"] == pytest.approx(10.0)  # 100 * 1 / 10


def test_all_na_metric_prints_na(tmp_path):
    _fake_run(tmp_path, "ql", "ql", 0.0, [[1.0] * 5, [2.0] * 5], [[0] * 5, [0] * 5], [None, None])
    md = tables.render("5.1", tmp_path)
    assert md.count("N.A.") == 2  # E_t and J_avg,t


def test_corrupted_episodes_csv_gives_a_clear_error(runs, capsys):
    bad = runs / "ql" / "episodes.csv"
    bad.write_text("session,episode,return\n0,1,abc\n0,2")
    with pytest.raises(TableError, match="episodes.csv"):
        tables.build("5.1", runs)
    with pytest.raises(SystemExit) as exc:
        cli.main(["table", "5.1", "--runs", str(runs)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "episodes.csv" in err and len(err.strip().splitlines()) == 1


def test_no_runs_is_an_error(tmp_path):
    with pytest.raises(TableError, match="no runs"):
        tables.build("5.2", tmp_path)


def test_figures_from_runs(runs, tmp_path):
    from ctrl_bench import plots

    out = plots.render("5.6", runs, tmp_path / "f.png")
    assert out.read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(TableError):
        plots.render("5.7", runs / "other")  # only a gym-reward QL run: nothing to draw


def test_paper_values_cover_tables_5_1_to_5_4():
    p = tables.paper_values()
    assert set(p["table"]) == {f"5.{i}" for i in range(1, 11)} | {"6.2"}
    chapter5 = p[p["table"] != "6.2"]
    assert len(chapter5) == 7 * 3 + 6 * 3 + 7 * 2 + 6 * 2 + 4 * 3 * 4 + 2 + 2
    assert len(p[p["table"] == "6.2"]) == 3 * 6  # three scenarios, six metrics
    row = p[(p["table"] == "5.1") & (p["algorithm"] == "CTQL") & (p["metric"] == "E_t")]
    assert (row["mean"].iloc[0], row["std"].iloc[0]) == (2028, 241)


def test_a_study_figure_of_any_env(runs, tmp_path):
    import matplotlib.pyplot as plt

    from ctrl_bench import plots
    from ctrl_bench.results import find_runs
    from ctrl_bench.studies import generic_studies

    out = plots.render("study", runs, tmp_path / "s.png")
    assert out.read_bytes()[:4] == b"\x89PNG"
    fig, ax = plt.subplots()
    generic_studies.fig_study(find_runs(runs), ax)
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels[:2] == ["QL", "CTQL"]  # every row, in the tables' order
    plt.close(fig)
    other = _fake_run(tmp_path / "mixed", "lunar", "dqn", 0.0, [[1.0]], [[0]], [None])
    cfg = yaml.safe_load((other / "config.yaml").read_text())
    cfg["env"]["name"] = "lunar"
    (other / "config.yaml").write_text(yaml.safe_dump(cfg))
    _fake_run(tmp_path / "mixed", "pend", "ql", 0.0, [[1.0]], [[0]], [None])
    with pytest.raises(TableError, match="envs"):
        plots.render("study", tmp_path / "mixed", tmp_path / "m.png")


def test_figure_5_9_needs_no_runs(tmp_path):
    from ctrl_bench import plots

    out = plots.render("5.9", tmp_path, tmp_path / "f59.png")
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_thesis_na_cells_print_na():
    p = tables.paper_values()
    na = p[(p["table"] == "5.7") & (p["algorithm"] == "CT-DQN") & (p["omega"] == 0.1)]
    assert na.set_index("metric")["mean"].isna().to_dict() == {
        "E_t": True,
        "J_avg": False,
        "J_avg_t": True,
    }


def _car_run(root, name, algo, omega, returns, track_returns):
    d = root / name
    d.mkdir(parents=True)
    cfg = {"env": {"name": "carracing"}, "algo": {"name": algo}, "omega": omega}
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    pd.DataFrame(
        [
            {"session": s, "episode": e, "return": r, "length": 1000, "goal": 0}
            for s, rets in enumerate(returns)
            for e, r in enumerate(rets, start=1)
        ]
    ).to_csv(d / "episodes.csv", index=False)
    means = [float(np.mean(t)) for t in track_returns]
    pd.DataFrame(
        {"session": range(len(means)), "k_s": None, "e_s": None, "J_greedy": means}
    ).to_csv(d / "control.csv", index=False)
    pd.DataFrame(
        [
            {"session": s, "track": i, "seed": 1_000_000 + i, "return": r, "length": 1000}
            for s, t in enumerate(track_returns)
            for i, r in enumerate(t)
        ]
    ).to_csv(d / "tracks.csv", index=False)


def test_car_racing_tables_pool_the_evaluation_tracks(tmp_path):
    rng = np.random.default_rng(0)
    dqn_tracks = [rng.normal(100, 50, 30), rng.normal(110, 50, 30)]
    ct_tracks = [rng.normal(400, 50, 30), rng.normal(390, 50, 30)]
    _car_run(tmp_path, "dqn", "dqn", 0.05, [[1.0, 2.0], [2.0, 3.0]], dqn_tracks)
    _car_run(tmp_path, "ct", "ctdqn", 0.05, [[5.0, 6.0], [6.0, 8.0]], ct_tracks)
    t10 = tables.build("5.10", tmp_path).set_index(["row", "metric"])
    per_track = t10.loc[("CT-DQN (ω = 0.05)", "J_greedy_tracks")]
    pooled = np.concatenate(ct_tracks)
    assert per_track["n"] == 60
    assert per_track["mean"] == pytest.approx(pooled.mean())
    assert per_track["std"] == pytest.approx(pooled.std(ddof=1))
    assert per_track["p_value"] == pytest.approx(
        st.ttest_ind(pooled, np.concatenate(dqn_tracks), equal_var=False).pvalue
    )
    per_session = t10.loc[("CT-DQN (ω = 0.05)", "J_greedy")]
    assert per_session["n"] == 2
    assert per_session["mean"] == pytest.approx(np.mean([t.mean() for t in ct_tracks]))
    t9 = tables.build("5.9", tmp_path).set_index(["row", "metric"])
    assert list(t9.index.get_level_values("metric").unique()) == ["J_avg"]
    assert t9.loc[("DQN", "J_avg"), "thesis_mean"] == pytest.approx(363.7)
    md = tables.render("5.10", tmp_path, paper=True)
    assert "J^pi_g per track" in md and "728.0 ± 294.5" in md


def test_tables_carry_interval_estimates_and_censored_times(runs):
    tidy = tables.build("5.1", runs).set_index(["row", "metric"])
    j = tidy.loc[("CTQL", "J_avg")]
    assert j["diff"] == pytest.approx(9.0)
    assert j["diff_ci_low"] <= 9.0 <= j["diff_ci_high"]
    ci = st.ttest_ind([10.0, 11.0, 12.0], [1.0, 2.0, 3.0], equal_var=False).confidence_interval()
    assert (j["welch_ci_low"], j["welch_ci_high"]) == pytest.approx((ci.low, ci.high))
    assert j["p_better"] == 1.0 and j["better"] == "higher"
    assert j["min_detectable_80"] == pytest.approx(stats.min_detectable(1.0, 3, 1.0, 3))
    assert pd.isna(j["iqm"])  # S = 3: no interquartile mean
    assert pd.isna(tidy.loc[("QL", "J_avg"), "diff"])  # the baseline has no difference
    e = tidy.loc[("CTQL", "E_t")]
    assert e["better"] == "lower" and e["censored"] == 1 and e["km_median"] == 11
    assert e["logrank_p"] == pytest.approx(stats.logrank_p([11, 11, None], [11, 11, 11], 21, 21))
    # P(better) ranks the session that never got there last: 6 ties of 9 pairs, 3 losses
    assert e["p_better"] == pytest.approx(3 / 9)
    # the thesis's own difference and the S its printed stds need to detect it
    assert j["thesis_diff"] == pytest.approx(1195 - 1110)
    assert j["thesis_S_80"] == stats.sessions_needed(85.0, 58.0, 39.0)
    csv = tables.render("5.1", runs, fmt="csv").splitlines()[0]
    for col in tables.INTERVAL_COLUMNS + ("thesis_diff", "thesis_S_80"):
        assert col in csv.split(",")


def test_stats_option_chooses_what_markdown_shows(runs, capsys):
    full = tables.render("5.1", runs)
    assert "Welch 95% CI" in full and "KM median" in full
    assert "+9 [" in full  # CTQL's J_avg difference with its interval
    welch = tables.render("5.1", runs, stats_shown="welch")
    assert "Welch 95% CI" not in welch and welch in full
    with pytest.raises(TableError, match="stats="):
        tables.render("5.1", runs, stats_shown="bayes")
    assert cli.main(["table", "5.1", "--runs", str(runs), "--stats", "welch"]) == 0
    assert "KM median" not in capsys.readouterr().out
