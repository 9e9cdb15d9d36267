"""Figures 5.6 and 5.7 from run directories (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ctrl_bench.tables import TableError, find_runs, row_key, row_label

# figure -> (column, y label, rows plotted, title)
FIGURES = {
    "5.6": (
        "return",
        "J_e (return per episode)",
        [("ql", None), ("ctql", None), ("pctql", 0.01)],
        "Return per episode, reward (3.8)",
    ),
    "5.7": (
        "tutor_share",
        "tutor share of steps (%)",
        [("ctql", None), ("pctql", 0.01)],
        "Share of steps the tutor acted, reward (3.8)",
    ),
}
WINDOW = 100  # moving average over the last 100 episodes (trailing window), as in the captions


def smoothed(episodes: pd.DataFrame, column: str, window: int = WINDOW) -> pd.DataFrame:
    """Per session: trailing moving average of ``column``; then mean and std across sessions."""
    wide = episodes.pivot(index="episode", columns="session", values=column).sort_index()
    ma = wide.rolling(window, min_periods=1).mean()
    return pd.DataFrame({"mean": ma.mean(axis=1), "std": ma.std(axis=1, ddof=1).fillna(0.0)})


def render(figure: str, root: Path, output: Path | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    column, ylabel, wanted, title = FIGURES[figure]
    runs = [r for r in find_runs(Path(root)) if r.config["env"].get("reward") == "prize"]
    found = {}
    for run in runs:
        key = row_key(run.config)
        for w in wanted:
            if key[0] == w[0] and (w[1] is None or np.isclose(key[1], w[1])):
                found.setdefault(w, []).append(run.episodes)
    if not found:
        raise TableError(f"{root}: no runs for Figure {figure} (reward prize, {wanted})")
    fig, ax = plt.subplots(figsize=(7, 4))
    for w in wanted:
        if w not in found:
            continue
        ep = pd.concat(found[w], ignore_index=True)
        s = smoothed(ep, column)
        scale = 100.0 if column == "tutor_share" else 1.0
        x = s.index.to_numpy()
        ax.plot(x, scale * s["mean"], label=row_label(w), lw=1.2)
        ax.fill_between(
            x, scale * (s["mean"] - s["std"]), scale * (s["mean"] + s["std"]), alpha=0.25
        )
    ax.set_xlabel("episode")
    ax.set_ylabel(ylabel)
    ax.set_title(
        f"Figure {figure}: {title}\nmoving average of {WINDOW} episodes, mean ± std across sessions",
        fontsize=10,
    )
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    output = Path(output) if output else Path(root) / f"fig{figure.replace('.', '_')}.png"
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=120)
    plt.close(fig)
    return output
