"""The learning curves' band: mean ± std (the default) or a 95% bootstrap CI of the mean."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from ctrl_bench import plots
from ctrl_bench.results import TableError, find_runs
from ctrl_bench.scenarios import pendulum_studies


def _episodes(curves):
    """episodes.csv rows of one run: ``curves[s][e]`` is session s's return at episode e + 1."""
    return pd.DataFrame(
        [
            {"session": s, "episode": e, "return": r}
            for s, curve in enumerate(curves)
            for e, r in enumerate(curve, start=1)
        ]
    )


def _deep_run(root, name, algo, omega, curves):
    """A pendulum run of gym reward (Figure 5.8's), one session per curve."""
    d = root / name
    d.mkdir(parents=True)
    cfg = {"env": {"name": "pendulum", "reward": "gym"}, "algo": {"name": algo}, "omega": omega}
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    ep = _episodes(curves).assign(length=10, goal=0, tutor_share=0.1, random_share=0.0)
    ep.to_csv(d / "episodes.csv", index=False)
    n = len(curves)
    pd.DataFrame(
        {"session": range(n), "k_s": [None] * n, "e_s": [1.0] * n, "J_greedy": [0.0] * n}
    ).to_csv(d / "control.csv", index=False)
    return d


@pytest.fixture
def deep_runs(tmp_path):
    rng = np.random.default_rng(3)
    base = np.linspace(-3000.0, -300.0, 30)
    _deep_run(tmp_path, "dqn", "dqn", 0.0, [base + rng.normal(0, 200, 30) for _ in range(4)])
    _deep_run(tmp_path, "ctdqn", "ctdqn", 0.05, [base + rng.normal(0, 50, 30) for _ in range(4)])
    return tmp_path


def test_ci_of_shifted_sessions_lies_between_them_and_holds_the_mean():
    base = np.sin(np.arange(200) / 10.0)
    shifts = np.array([-2.0, -1.0, 0.0, 0.5, 3.0])
    ep = _episodes([base + c for c in shifts])
    s = plots.smoothed(ep, "return", window=5, band="ci")
    ma = pd.Series(base).rolling(5, min_periods=1).mean().to_numpy()
    assert np.allclose(s["mean"], ma + shifts.mean())
    low, high = s["ci_low"].to_numpy(), s["ci_high"].to_numpy()
    eps = 1e-9
    assert np.all(ma + shifts.min() - eps <= low) and np.all(high <= ma + shifts.max() + eps)
    assert np.all(low < s["mean"]) and np.all(s["mean"] < high)
    # a constant shift: the resampled means, hence the bounds, are the curve shifted too
    assert np.allclose(low - ma, low[0] - ma[0]) and np.allclose(high - ma, high[0] - ma[0])
    # the same seed every call: the same band
    again = plots.smoothed(ep, "return", window=5, band="ci")
    assert again["ci_low"].equals(s["ci_low"]) and again["ci_high"].equals(s["ci_high"])


def test_one_session_has_a_zero_width_ci():
    ep = _episodes([np.arange(50.0) ** 0.5])
    s = plots.smoothed(ep, "return", window=3, band="ci")
    assert s["ci_low"].equals(s["mean"]) and s["ci_high"].equals(s["mean"])


def test_ci_narrows_with_more_and_less_spread_sessions():
    rng = np.random.default_rng(7)

    def width(n, sd):
        ep = _episodes([rng.normal(0.0, sd, 100) for _ in range(n)])
        s = plots.smoothed(ep, "return", window=10, band="ci")
        return (s["ci_high"] - s["ci_low"]).mean()

    assert width(20, 1.0) < width(4, 1.0)
    assert width(4, 0.2) < width(4, 1.0)


def test_ci_handles_missing_episodes_and_long_runs_in_chunks(monkeypatch):
    x = np.random.default_rng(0).normal(size=(40, 6))
    low, high = plots.bootstrap_ci(x)
    monkeypatch.setattr(plots, "CI_CHUNK", 3 * plots.CI_RESAMPLES)  # 3 episodes a chunk
    assert np.array_equal(plots.bootstrap_ci(x), (low, high))
    x[20:, 4:] = np.nan  # two sessions stop at episode 20, all of them at 35
    x[35:] = np.nan
    low2, high2 = plots.bootstrap_ci(x)
    assert np.allclose(low2[:20], low[:20]) and np.isfinite(low2[20:35]).all()
    assert np.isnan(low2[35:]).all() and np.isnan(high2[35:]).all()


def test_default_band_is_unchanged():
    ep = _episodes([[1.0, 2.0, 3.0], [3.0, 2.0, 1.0]])
    s = plots.smoothed(ep, "return", window=2)
    assert list(s.columns) == ["mean", "std"]
    assert s["mean"].tolist() == [2.0, 2.0, 2.0]
    assert s["std"].to_numpy() == pytest.approx([np.sqrt(2), np.sqrt(0.5), np.sqrt(0.5)])
    with pytest.raises(ValueError, match="band='sem'"):
        plots.smoothed(ep, "return", band="sem")


def test_render_ci_of_figure_5_8(deep_runs, tmp_path):
    std = plots.render("5.8", deep_runs, tmp_path / "std.png")
    assert plots.render("5.8", deep_runs, tmp_path / "default.png", band="std").read_bytes() == (
        std.read_bytes()
    )
    ci = plots.render("5.8", deep_runs, tmp_path / "ci.png", band="ci")
    assert ci.read_bytes()[:4] == b"\x89PNG" and ci.read_bytes() != std.read_bytes()
    again = plots.render("5.8", deep_runs, tmp_path / "ci2.png", band="ci")
    assert again.read_bytes() == ci.read_bytes()  # a fixed seed: the same figure


@pytest.mark.parametrize("band", ["std", "ci"])
def test_title_names_the_band(deep_runs, band):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    pendulum_studies.fig_5_8(find_runs(deep_runs), ax, band=band)
    title = ax.get_title()
    plt.close(fig)
    want = {"std": "mean ± std", "ci": "mean and 95% bootstrap CI"}[band]
    assert f"moving average of 10 episodes, {want} across sessions" in title


@pytest.mark.parametrize("figure", ["5.9", "4.2", "6.3"])
def test_figures_without_a_learning_curve_refuse_the_ci(tmp_path, figure):
    with pytest.raises(TableError, match=f"Figure {figure} has no learning-curve band"):
        plots.render(figure, tmp_path, tmp_path / "f.png", band="ci")
    assert not (tmp_path / "f.png").exists()


def test_render_refuses_an_unknown_band(deep_runs, tmp_path):
    with pytest.raises(TableError, match="band='sem': one of std, ci"):
        plots.render("5.8", deep_runs, tmp_path / "f.png", band="sem")


def test_render_ci_from_the_committed_deep_runs(tmp_path):
    runs = Path(__file__).resolve().parent.parent / "results" / "deep" / "runs" / "table5_5"
    out = plots.render("5.8", runs, tmp_path / "fig5_8_ci.png", band="ci")
    assert out.read_bytes()[:4] == b"\x89PNG"
