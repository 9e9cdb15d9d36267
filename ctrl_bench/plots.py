"""Figures from run directories (matplotlib, Agg backend): the shared machinery of the learning
curves, and :func:`render`, which draws any declared figure by its key.

Which figures there are, what each draws and from which runs is declared with the studies
(:class:`ctrl_bench.studies.base.Figure`, in ``ctrl_bench/scenarios/*_studies.py`` and
:mod:`ctrl_bench.studies.generic_studies`); nothing here names a scenario or an algorithm.

The learning curves draw the mean across sessions with a band ``band="std"`` (± one std
across sessions, the default) or ``band="ci"`` (a 95% percentile bootstrap confidence interval
of that mean, sessions resampled; see ``smoothed``).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd

from ctrl_bench.results import TableError, check_one_config, row_key, row_label
from ctrl_bench.studies import registry
from ctrl_bench.studies.base import Figure, Found

WINDOW = 100  # moving average over the last 100 episodes (trailing window), as in the captions
BANDS = ("std", "ci")
BAND_TITLES = {"std": "mean ± std", "ci": "mean and 95% bootstrap CI"}
LEGENDS = ("inside", "beside")  # where draw puts the axes' legends (see draw)
CI_LEVEL = 0.95
CI_RESAMPLES = 2000
CI_SEED = 0  # every curve's resamples start from this seed: its band is the same whatever
# other curves share the figure, and the figure is the same from one call to the next
CI_CHUNK = 1 << 21  # at most this many bootstrap means (episodes x resamples) at once: 16 MiB


def smoothing_text(window: int) -> str:
    """How a learning curve of ``window`` is smoothed, in a figure's title: "moving average
    of N episodes", or "no moving average" (each episode's own value) for a window of 1."""
    if window == 1:
        return "no moving average"
    return f"moving average of {window} episodes"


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


def select(runs, wanted, env, reward=None):
    """Runs of ``env`` (and ``reward``, where given) grouped by the wanted (algo, omega) rows;
    omega None matches any. The runs of one row are pooled: they must be of one config
    (results.check_one_config)."""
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


def plot_band(ax, x, mean, low, high, label):
    """A line ``mean`` over ``x`` and the area between ``low`` and ``high`` around it."""
    ax.plot(x, mean, label=label, lw=1.2)
    ax.fill_between(x, low, high, alpha=0.25)


def curve(ax, s, scale, label, band):
    """One learning curve from ``smoothed``: its mean, and the band asked for."""
    mean = scale * s["mean"]
    if band == "ci":
        low, high = scale * s["ci_low"], scale * s["ci_high"]
    else:
        spread = scale * s["std"]
        low, high = mean - spread, mean + spread
    plot_band(ax, s.index.to_numpy(), mean, low, high, label)


def per_episode(
    figure,
    runs,
    column,
    ylabel,
    wanted,
    title,
    ax,
    *,
    env,
    reward=None,
    scale=1.0,
    window=WINDOW,
    band="std",
):
    """Learning curves of ``column`` per episode, one per wanted (algo, omega) row of the
    runs of ``env`` (and ``reward``): the trailing moving average over ``window`` episodes,
    its mean and band across sessions."""
    found = select(runs, wanted, env, reward)
    if not found:
        raise TableError(f"no runs for Figure {figure} (env={env}, reward={reward}, {wanted})")
    for w in wanted:
        if w in found:
            ep = pd.concat([r.episodes for r in found[w]], ignore_index=True)
            curve(ax, smoothed(ep, column, window, band), scale, row_label(w), band)
    ax.set_xlabel("episode")
    ax.set_ylabel(ylabel)
    ax.set_title(
        f"Figure {figure}: {title}\n{smoothing_text(window)}, {BAND_TITLES[band]} across sessions",
        fontsize=10,
    )
    ax.legend()


# --- drawing a declared figure -------------------------------------------------------------


def band_figures() -> list[str]:
    """The figures that take a band: the learning curves."""
    return [k for k, f in registry.figures().items() if f.band]


def _legends_beside(fig) -> None:
    """Move every axes' legend off its curves: beside the axes, on the right, its top at the
    axes' top (the figure's size kept: ``tight_layout`` narrows the axes to make room)."""
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is not None:
            leg.set_loc("upper left")
            leg.set_bbox_to_anchor((1.02, 1.0), transform=ax.transAxes)


def draw(figure: Figure | str, found: Found, band: str = "std", legend: str = "inside"):
    """The matplotlib figure of a declared figure, drawn from the runs in ``found`` (the kind
    it reads); the caller saves and closes it. ``legend="beside"`` moves the legends the
    figure draws off its axes, to their right (``inside``: where the figure puts them).

    :raises TableError: the band does not apply to it, or its runs are not there (the message
        names the folder)
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _check_band(band)
    if legend not in LEGENDS:
        raise TableError(f"legend={legend!r}: one of {', '.join(LEGENDS)}")
    decl = registry.figure(figure) if isinstance(figure, str) else figure
    if band != "std" and not decl.band:
        raise TableError(
            f"Figure {decl.key} has no learning-curve band: band={band} applies to Figures "
            f"{', '.join(band_figures())}"
        )
    runs = {"episodes": lambda: found.runs, "samples": lambda: found.samples,
            "nothing": list}[decl.reads]()  # fmt: skip
    if decl.whole:
        fig = plt.figure(figsize=decl.size)
        target = ax = fig
    else:
        fig, ax = plt.subplots(figsize=decl.size)
        target = ax
    try:
        if decl.band:
            decl.draw(runs, target, band=band)
        else:
            decl.draw(runs, target)
    except TableError as e:
        plt.close(fig)
        raise TableError(f"{found.root}: {e}") from None
    if not decl.whole and decl.reads != "nothing":
        ax.grid(alpha=0.3)
    if legend == "beside":
        _legends_beside(fig)
    if decl.rect is None:
        fig.tight_layout()
    else:
        fig.tight_layout(rect=decl.rect)
    return fig


def render(figure: str, root: Path, output: Path | None = None, band: str = "std") -> Path:
    """Draw ``figure`` from the runs under ``root`` into ``output`` (default: ``root``/figN_M.png).

    ``band`` ("std" or "ci") is the learning curves' band (:func:`band_figures`); the other
    figures have none, and ``band="ci"`` for them is a TableError.
    """
    import matplotlib.pyplot as plt

    decl = registry.figure(figure)
    fig = draw(decl, Found(Path(root)), band)
    output = Path(output) if output else Path(root) / f"fig{figure.replace('.', '_')}.png"
    output.parent.mkdir(parents=True, exist_ok=True)
    try:
        fig.savefig(output, dpi=decl.dpi)
    finally:
        plt.close(fig)
    return output


def png(figure: Figure, found: Found, band: str = "std", legend: str = "inside") -> bytes:
    """A declared figure drawn from the runs in ``found``, as PNG bytes (``legend``: as in
    :func:`draw`)."""
    import matplotlib.pyplot as plt

    fig = draw(figure, found, band, legend)
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=figure.dpi)
    finally:
        plt.close(fig)
    return buf.getvalue()
