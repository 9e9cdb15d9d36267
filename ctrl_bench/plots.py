"""Thesis figures from run directories (matplotlib, Agg backend).

- 4.1: mpQL's share of exploratory steps per episode, mean ± std across sessions;
- 4.2: distance of mpQL's greedy trajectories from the goal, mean ± 2 std across sessions;
- 5.6: return per episode (moving average), QL / CTQL / pCTQL (omega = 0.01), reward (3.8);
- 5.2-5.5: herding, radial coordinates of herder and target against time: the tutor alone,
  QL's greedy policy after training, CTQL's first episode, CTQL's greedy policy after training;
- 5.7: tutor share per episode (moving average), CTQL / pCTQL (omega = 0.01), reward (3.8);
- 5.8 and 5.10: return per episode of DQN and CT-DQN, pendulum (window 10) and lander (100);
- 5.9: the lander under the tutor alone and without control (no runs needed);
- 5.12: return per episode of DQN and CT-DQN (omega = 0.05), car racing (window 50).

The learning curves (4.1, 5.6, 5.7, 5.8, 5.10, 5.12) draw the mean across sessions with a band
``band="std"`` (± one std across sessions, the default) or ``band="ci"`` (a 95% percentile
bootstrap confidence interval of that mean, sessions resampled; see ``smoothed``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ctrl_bench.results import (
    TableError,
    check_one_config,
    config_value,
    find_runs,
    greedy_errors,
    read_trajectories,
    row_key,
    row_label,
    row_order,
)

WINDOW = 100  # moving average over the last 100 episodes (trailing window), as in the captions
TUTORED_ROWS = [("ql", None), ("ctql", None), ("pctql", 0.01)]
BANDS = ("std", "ci")
BAND_TITLES = {"std": "mean ± std", "ci": "mean and 95% bootstrap CI"}
CI_LEVEL = 0.95
CI_RESAMPLES = 2000
CI_SEED = 0  # every curve's resamples start from this seed: its band is the same whatever
# other curves share the figure, and the figure is the same from one call to the next
CI_CHUNK = 1 << 21  # at most this many bootstrap means (episodes x resamples) at once: 16 MiB


def _check_band(band):
    if band not in BANDS:
        raise TableError(f"band={band!r}: one of {', '.join(BANDS)}")


def bootstrap_ci(
    values: np.ndarray,
    level: float = CI_LEVEL,
    n_resamples: int = CI_RESAMPLES,
    seed: int = CI_SEED,
) -> tuple[np.ndarray, np.ndarray]:
    """Percentile bootstrap CI of the mean of each row of ``values`` (episodes x sessions).

    Each resample draws the sessions (columns) with replacement, the same draw for every row:
    the resample of a whole session's curve. NaN (an episode a session lacks) is left out of
    the means, as ``DataFrame.mean`` does; a row with no value gets NaN bounds. The rows are
    taken in chunks of at most ``CI_CHUNK`` means, so memory stays bounded whatever the
    number of episodes. With one session every resample is that session: zero width.
    """
    x = np.asarray(values, dtype=float)
    n_rows, n = x.shape
    low, high = np.full(n_rows, np.nan), np.full(n_rows, np.nan)
    if n == 0:
        return low, high
    rng = np.random.default_rng(seed)
    # counts[b, j]: how many times resample b drew session j; its means: x @ counts[b] / n
    draws = rng.integers(0, n, size=(n_resamples, n))
    counts = np.zeros((n_resamples, n))
    np.add.at(counts, (np.arange(n_resamples)[:, None], draws), 1.0)
    q = [50 * (1 - level), 50 * (1 + level)]
    step = max(1, CI_CHUNK // n_resamples)
    for i in range(0, n_rows, step):
        chunk = x[i : i + step]
        seen = ~np.isnan(chunk)
        if seen.all():
            means = chunk @ (counts.T / n)
            low[i : i + step], high[i : i + step] = np.percentile(means, q, axis=1)
            continue
        with np.errstate(invalid="ignore", divide="ignore"):
            means = (np.where(seen, chunk, 0.0) @ counts.T) / (seen @ counts.T)
        # a row with no value keeps NaN bounds; in the others, a resample that drew only
        # missing sessions has no mean (NaN): nanpercentile leaves it out
        rows = seen.any(axis=1)
        if rows.any():
            bounds = np.nanpercentile(means[rows], q, axis=1)
            low[i : i + step][rows], high[i : i + step][rows] = bounds
    return low, high


def smoothed(
    episodes: pd.DataFrame, column: str, window: int = WINDOW, band: str = "std"
) -> pd.DataFrame:
    """Per session: trailing moving average of ``column``; then mean and std across sessions,
    indexed by episode. ``band="ci"`` adds ``ci_low`` and ``ci_high``, the 95% bootstrap CI of
    that mean (``bootstrap_ci``; zero width with one session)."""
    _check_band(band)
    wide = episodes.pivot(index="episode", columns="session", values=column).sort_index()
    ma = wide.rolling(window, min_periods=1).mean()
    out = pd.DataFrame({"mean": ma.mean(axis=1), "std": ma.std(axis=1, ddof=1).fillna(0.0)})
    if band == "ci":
        out["ci_low"], out["ci_high"] = bootstrap_ci(ma.to_numpy())
    return out


def _select(runs, wanted, reward=None, env="pendulum"):
    """Runs grouped by the wanted (algo, omega) rows; omega None matches any. The runs of one
    row are pooled: they must be of one config (results.check_one_config)."""
    found = {}
    for run in runs:
        if run.config["env"].get("name") != env:
            continue
        if reward is not None and run.config["env"].get("reward") != reward:
            continue
        key = row_key(run.config)
        for w in wanted:
            if key[0] == w[0] and (w[1] is None or np.isclose(key[1], w[1])):
                found.setdefault(w, []).append(run)
    for w, rs in found.items():
        check_one_config(row_label(w), rs)
    return found


def _band(ax, x, mean, low, high, label):
    ax.plot(x, mean, label=label, lw=1.2)
    ax.fill_between(x, low, high, alpha=0.25)


def _curve(ax, s, scale, label, band):
    """One learning curve from ``smoothed``: its mean, and the band asked for."""
    mean = scale * s["mean"]
    if band == "ci":
        low, high = scale * s["ci_low"], scale * s["ci_high"]
    else:
        spread = scale * s["std"]
        low, high = mean - spread, mean + spread
    _band(ax, s.index.to_numpy(), mean, low, high, label)


def _per_episode(
    figure,
    runs,
    column,
    ylabel,
    wanted,
    title,
    ax,
    scale=1.0,
    reward="prize",
    env="pendulum",
    window=WINDOW,
    band="std",
):
    found = _select(runs, wanted, reward=reward, env=env)
    if not found:
        raise TableError(f"no runs for Figure {figure} (env={env}, reward={reward}, {wanted})")
    for w in wanted:
        if w in found:
            ep = pd.concat([r.episodes for r in found[w]], ignore_index=True)
            _curve(ax, smoothed(ep, column, window, band), scale, row_label(w), band)
    ax.set_xlabel("episode")
    ax.set_ylabel(ylabel)
    ax.set_title(
        f"Figure {figure}: {title}\n"
        f"moving average of {window} episodes, {BAND_TITLES[band]} across sessions",
        fontsize=10,
    )
    ax.legend()


def fig_5_6(runs, ax, band="std"):
    _per_episode(
        "5.6",
        runs,
        "return",
        "J_e (return per episode)",
        TUTORED_ROWS,
        "Return per episode, reward (3.8)",
        ax,
        band=band,
    )


def fig_5_7(runs, ax, band="std"):
    _per_episode(
        "5.7",
        runs,
        "tutor_share",
        "tutor share of steps (%)",
        TUTORED_ROWS[1:],
        "Share of steps the tutor acted, reward (3.8)",
        ax,
        scale=100.0,
        band=band,
    )


DEEP_ROWS = [("dqn", None), ("ctdqn", 0.01), ("ctdqn", 0.05), ("ctdqn", 0.1)]


def fig_5_8(runs, ax, band="std"):
    _per_episode(
        "5.8",
        runs,
        "return",
        "J_e (return per episode)",
        DEEP_ROWS,
        "Return per episode, pendulum, DQN and CT-DQN",
        ax,
        reward="gym",
        window=10,
        band=band,
    )


def fig_5_10(runs, ax, band="std"):
    _per_episode(
        "5.10",
        runs,
        "return",
        "J_e (return per episode)",
        DEEP_ROWS,
        "Return per episode, lunar lander, DQN and CT-DQN",
        ax,
        reward=None,
        env="lunar",
        band=band,
    )


def fig_5_12(runs, ax, band="std"):
    _per_episode(
        "5.12",
        runs,
        "return",
        "J_e (return per episode)",
        [("dqn", None), ("ctdqn", 0.05)],
        "Return per episode, car racing, DQN and CT-DQN",
        ax,
        reward=None,
        env="carracing",
        window=50,
        band=band,
    )


def fig_5_9(runs, ax, velocities=((-2.0, 0.0), (-1.0, -1.0), (0.0, -2.0), (1.0, -1.0), (2.0, 0.0))):
    """The lander under the tutor alone (solid) and with no control (dotted), one colour per
    initial velocity, on one fixed ground (seed 0); ``runs`` is not used."""
    import matplotlib.pyplot as plt

    from ctrl_bench.scenarios import lunar

    fig = ax.figure
    fig.set_size_inches(11, 4)
    ax.remove()
    ax_xy, ax_v = fig.subplots(1, 2)
    tutor = lunar.LunarTutor([[470, 474.7, 0, 0], [0, 0, 470, 474.7]])
    env = lunar.Lunar().make_deep_env(1000)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, v0 in enumerate(velocities):
        for policy, style in ((tutor, "-"), (lambda obs: lunar.NOOP, ":")):
            xy, speed = lunar.rollout(env, policy, seed=0, velocity=v0)
            ax_xy.plot(xy[:, 0], xy[:, 1], style, color=colors[i % len(colors)], lw=1.2)
            ax_v.plot(
                np.arange(len(speed)),
                speed,
                style,
                color=colors[i % len(colors)],
                lw=1.2,
                label=f"v0 = {v0}" if style == "-" else None,
            )
    ax_xy.plot([-0.2, 0.2], [0, 0], "k", lw=3)
    ax_xy.set_xlabel("x")
    ax_xy.set_ylabel("y")
    ax_xy.set_title("(a) trajectories: tutor alone (solid), no control (dotted)", fontsize=10)
    ax_v.set_xlabel("step")
    ax_v.set_ylabel("|v|")
    ax_v.set_title("(b) linear speed", fontsize=10)
    ax_v.legend(fontsize=8)
    for a in (ax_xy, ax_v):
        a.grid(alpha=0.3)
    fig.suptitle("Figure 5.9: the lander under the tutor alone and without control", fontsize=11)


def _mpql_runs(figure, runs):
    found = _select(runs, [("mpql", None)])
    if not found:
        raise TableError(f"no mpql runs for Figure {figure}")
    return found[("mpql", None)]


def fig_4_1(runs, ax, band="std"):
    mp = _mpql_runs("4.1", runs)
    ep = pd.concat([r.episodes for r in mp], ignore_index=True)
    if "explore_share" not in ep:
        raise TableError(f"{mp[0].path}: episodes have no explore_share column")
    _curve(ax, smoothed(ep, "explore_share", window=1, band=band), 100, "mpQL", band)
    ax.set_xlabel("episode")
    ax.set_ylabel("exploratory steps (%)")
    n = ep["session"].nunique()
    ax.set_title(
        "Figure 4.1: share of steps under the exploration policy\n"
        f"{BAND_TITLES[band]} across {n} sessions",
        fontsize=10,
    )
    ax.legend()


def fig_4_2(runs, ax):
    mp = _mpql_runs("4.2", runs)
    wide = greedy_errors(mp)
    for col in wide.columns:
        ax.plot(wide.index, wide[col], color="0.6", lw=0.4)
    mean, std = wide.mean(axis=1), wide.std(axis=1, ddof=1).fillna(0.0)
    low, high = mean - 2 * std, mean + 2 * std
    _band(ax, wide.index.to_numpy(), mean, low, high, "mean ± 2 std (grey: each controller)")
    d_bar, k_s = config_value(mp[0], "algo.d_bar"), config_value(mp[0], "algo.k_s")
    ax.axhline(d_bar, color="k", ls="--", lw=1, label=f"d_bar = {d_bar}")
    ax.axvline(k_s, color="r", ls=":", lw=1, label=f"k_s = {k_s}")
    ax.set_xlabel("step k")
    ax.set_ylabel("||x_k - x*||")
    ax.set_title(
        f"Figure 4.2: distance from the goal of the {wide.shape[1]} trained greedy controllers",
        fontsize=10,
    )
    ax.legend()


def _csv(run, name):
    return read_trajectories(run, name, ["x1", "x2"])


def _herding_figure(figure, runs, ax, algo, file, what):
    mine = [
        r
        for r in runs
        if r.config["env"].get("name") == "herding" and r.config["algo"]["name"] == algo
    ]
    if not mine:
        raise TableError(f"no herding runs of algo={algo} for Figure {figure}")
    for r in mine:
        config_value(r, "episodes", whole=True)
    run = min(mine, key=lambda r: (r.config["episodes"], str(r.path)))
    traj = _csv(run, file)
    traj = traj[traj["session"] == traj["session"].min()].dropna()
    dt = float(config_value(run, "env.dt"))
    rho_g = config_value(run, "env.rho_g")
    t = traj["k"].to_numpy() * dt
    ax.plot(t, traj["x1"], "k", lw=1.3, label="herder |x_h|")
    ax.plot(t, traj["x2"], "r", lw=1.3, label="target |x_t|")
    ax.axhline(rho_g, color="g", lw=1.2, label="goal radius rho_g")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("radial coordinate (m)")
    e = run.config["episodes"]
    ax.set_title(f"Figure {figure}: {what.format(E=e)} (session 0)", fontsize=10)
    ax.legend()


def fig_5_2(runs, ax):
    _herding_figure("5.2", runs, ax, "tutor", "greedy.csv", "the tutor alone")


def fig_5_3(runs, ax):
    _herding_figure("5.3", runs, ax, "ql", "greedy.csv", "QL's greedy policy after {E} episodes")


def fig_5_4(runs, ax):
    _herding_figure("5.4", runs, ax, "ctql", "first_episode.csv", "CTQL in its first episode")


def fig_5_5(runs, ax):
    _herding_figure(
        "5.5", runs, ax, "ctql", "greedy.csv", "CTQL's greedy policy after {E} episodes"
    )


def study_axes(runs, rows: list[str], title: str, ax, band: str = "std") -> None:
    """Return per episode of each row (labels ``rows``, in that order) of a study of any env:
    per session a trailing moving average over max(1, E // 20) episodes, then mean and the
    band across sessions (the sessions of pooled runs kept apart)."""
    groups: dict = {}
    for run in runs:
        groups.setdefault(row_label(row_key(run.config)), []).append(run)
    n_episodes = max(int(r.episodes["episode"].max()) for r in runs)
    window = max(1, n_episodes // 20)
    for label in rows:
        frames = []
        for i, run in enumerate(groups.get(label, [])):
            ep = run.episodes[["session", "episode", "return"]].copy()
            ep["session"] = [f"{i}/{int(s)}" for s in ep["session"]]
            frames.append(ep)
        if frames:
            _curve(ax, smoothed(pd.concat(frames, ignore_index=True), "return", window, band),
                   1.0, label, band)  # fmt: skip
    ax.set_xlabel("episode")
    ax.set_ylabel("J_e (return per episode)")
    ax.set_title(
        f"{title}: return per episode\nmoving average of {window} episodes (trailing), "
        f"{BAND_TITLES[band]} across sessions",
        fontsize=10,
    )
    ax.legend(fontsize=8)


def fig_study(runs, ax, band="std"):
    """``ctrl-bench plot study``: :func:`study_axes` of every row under --runs, one env."""
    if not runs:
        raise TableError("no runs")
    envs = {(r.config["env"]["name"], r.config["env"].get("id")) for r in runs}
    if len(envs) > 1:
        raise TableError(f"runs of {len(envs)} envs: a study figure is of one env")
    name, env_id = envs.pop()
    keys = sorted({row_key(r.config) for r in runs}, key=row_order)
    study_axes(runs, [row_label(k) for k in keys], env_id or name, ax, band)


FIGURES = {
    "study": fig_study,
    "4.1": fig_4_1,
    "4.2": fig_4_2,
    "5.2": fig_5_2,
    "5.3": fig_5_3,
    "5.4": fig_5_4,
    "5.5": fig_5_5,
    "5.6": fig_5_6,
    "5.7": fig_5_7,
    "5.8": fig_5_8,
    "5.9": fig_5_9,
    "5.10": fig_5_10,
    "5.12": fig_5_12,
}
NEEDS_NO_RUNS = ("5.9",)
# learning curves: take ``band``
BAND_FIGURES = ("4.1", "5.6", "5.7", "5.8", "5.10", "5.12", "study")


def render(figure: str, root: Path, output: Path | None = None, band: str = "std") -> Path:
    """Draw ``figure`` from the runs under ``root`` into ``output`` (default: ``root``/figN_M.png).

    ``band`` ("std" or "ci") is the learning curves' band (``BAND_FIGURES``); the other figures
    have none, and ``band="ci"`` for them is a TableError.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _check_band(band)
    if band != "std" and figure not in BAND_FIGURES and figure in {*FIGURES, *EPIDEMIC_FIGURES}:
        raise TableError(
            f"Figure {figure} has no learning-curve band: band={band} applies to Figures "
            f"{', '.join(BAND_FIGURES)}"
        )
    if figure in EPIDEMIC_FIGURES:
        return _render_epidemic(figure, Path(root), output)
    runs = [] if figure in NEEDS_NO_RUNS else find_runs(Path(root))
    fig, ax = plt.subplots(figsize=(7, 4))
    try:
        if figure in BAND_FIGURES:
            FIGURES[figure](runs, ax, band=band)
        else:
            FIGURES[figure](runs, ax)
    except TableError as e:
        plt.close(fig)
        raise TableError(f"{root}: {e}") from None
    if figure not in NEEDS_NO_RUNS:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    output = Path(output) if output else Path(root) / f"fig{figure.replace('.', '_')}.png"
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=120)
    plt.close(fig)
    return output


# --- Chapter 6: the epidemic (runs of env=epidemic, their daily.csv) ---------------------------

EPIDEMIC_COLOURS = {"I": "tab:blue", "Q": "m", "ICU": "r", "R": "g", "D": "k"}
EPIDEMIC_LABELS = {"I": "infected", "Q": "quarantined", "ICU": "in ICU (0.1 H)",
                   "R": "recovered", "D": "deceased"}  # fmt: skip


def _epidemic_run(runs, tutor: str, figure: str):
    found = [r for r in runs if r.config["env"].get("name") == "epidemic"
             and r.config["tutor"].get("name") == tutor and r.daily is not None]  # fmt: skip
    if not found:
        raise TableError(f"no env=epidemic run of tutor {tutor} with daily.csv for Figure {figure}")
    return found[0]


def _epidemic_panel(ax, stats, region, shares, title, capacity=None):
    rows = stats[stats["region"] == region]
    day = rows["day"].to_numpy()
    for k in shares:
        m, s = rows[f"{k}_mean"].to_numpy(), rows[f"{k}_std"].to_numpy()
        ax.plot(day, m, color=EPIDEMIC_COLOURS[k], lw=1, label=EPIDEMIC_LABELS[k])
        low = np.maximum(m - 2 * s, 0.0)  # a share is never negative
        ax.fill_between(day, low, m + 2 * s, color=EPIDEMIC_COLOURS[k], alpha=0.25, lw=0)
    if capacity is not None:
        ax.axhline(capacity, color="k", ls="--", lw=0.8, label="ICU capacity T^H / N")
    ax.set_title(title, fontsize=8)
    ax.tick_params(labelsize=6)
    ax.grid(alpha=0.3)


def _epidemic_grid(fig, run, shares, national_runs):
    from ctrl_bench.results import daily_stats
    from ctrl_bench.scenarios.epidemic import NATIONAL, load_data

    data = load_data()
    stats = daily_stats(run)
    axes = fig.subplots(5, 5)
    for ax in axes.flat[len(data.regions) + len(national_runs) :]:
        ax.axis("off")
    for i, region in enumerate(data.regions):
        _epidemic_panel(axes.flat[i], stats, region, shares, region.capitalize(),
                        data.icu_beds[i] / data.population[i])  # fmt: skip
    for j, (title, r) in enumerate(national_runs):
        ax = axes.flat[len(data.regions) + j]
        _epidemic_panel(ax, daily_stats(r), NATIONAL, shares, title,
                        data.icu_beds.sum() / data.population.sum())  # fmt: skip
    axes.flat[0].legend(fontsize=5, loc="upper right")
    n = int(run.samples.shape[0])
    for ax in axes[-1]:
        ax.set_xlabel("day from 3 May 2020", fontsize=6)
    return n


def fig_6_3(runs, fig):
    """Intermittent regional measures: I, Q and ICU shares per region (mean ± 2 std over the
    samples, the ICU capacity dashed), the country under them, and under national measures."""
    regional = _epidemic_run(runs, "regional", "6.3")
    national = _epidemic_run(runs, "national", "6.3")
    n = _epidemic_grid(fig, regional, ("I", "Q", "ICU"),
                       [("Italy, regional measures", regional),
                        ("Italy, national measures", national)])  # fmt: skip
    fig.suptitle(f"Figure 6.3: intermittent regional measures, mean ± 2 std over {n} samples",
                 fontsize=10)  # fmt: skip


def fig_6_4(runs, fig):
    """National lockdown all year: every share per region and for the country."""
    lockdown = _epidemic_run(runs, "lockdown", "6.4")
    n = _epidemic_grid(fig, lockdown, ("I", "Q", "ICU", "R", "D"),
                       [("Italy, national lockdown", lockdown)])  # fmt: skip
    fig.suptitle(f"Figure 6.4: national lockdown, mean ± 2 std over {n} samples", fontsize=10)


EPIDEMIC_FIGURES = {"6.3": fig_6_3, "6.4": fig_6_4}


def _render_epidemic(figure: str, root: Path, output: Path | None) -> Path:
    import matplotlib.pyplot as plt

    from ctrl_bench.results import find_sample_runs

    fig = plt.figure(figsize=(14, 11))
    try:
        EPIDEMIC_FIGURES[figure](find_sample_runs(root), fig)
    except TableError as e:
        plt.close(fig)
        raise TableError(f"{root}: {e}") from None
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    output = Path(output) if output else root / f"fig{figure.replace('.', '_')}.png"
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=110)
    plt.close(fig)
    return output
