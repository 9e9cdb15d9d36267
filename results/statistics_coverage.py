"""How often the tables' 95% intervals of a difference of means hold, by the number of sessions
S per row: the percentile bootstrap (ctrl_bench.stats.diff_ci) beside Welch's t interval
(stats.welch_ci), over simulated rows of known difference. Writes a Markdown table.

    python results/statistics_coverage.py --output results/statistics/coverage.md

Deterministic (seeded): `make tables` rebuilds the file byte for byte.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ctrl_bench import stats

SIZES = (2, 3, 5, 10, 20)
REPLICATIONS = 1000
# (name, draw(rng, n) for the row, draw for the baseline, the true difference of means)
CASES = (
    (
        "normal, stds 1 and 2",
        lambda rng, n: rng.normal(1.0, 1.0, n),
        lambda rng, n: rng.normal(0.0, 2.0, n),
        1.0,
    ),
    (
        "lognormal (skewed), sigma 1",
        lambda rng, n: rng.lognormal(0.0, 1.0, n),
        lambda rng, n: rng.lognormal(0.0, 1.0, n) - 0.5,
        0.5,
    ),
)


def coverage(draw_a, draw_b, true: float, n: int, seed: int) -> tuple[float, float]:
    rng = np.random.default_rng(seed)
    boot = welch = 0
    for _ in range(REPLICATIONS):
        a, b = draw_a(rng, n), draw_b(rng, n)
        lo, hi = stats.diff_ci(a, b)
        boot += lo <= true <= hi
        lo, hi = stats.welch_ci(a, b)
        welch += lo <= true <= hi
    return boot / REPLICATIONS, welch / REPLICATIONS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--output", type=Path, required=True)
    out = ap.parse_args().output
    lines = [
        "# Coverage of the 95% intervals of a difference of means, by S",
        "",
        f"{REPLICATIONS} simulated pairs of rows per cell (S sessions each, seeded); the share "
        "whose interval holds the true difference. Nominal: 95% (binomial sd about 0.7 points). "
        f"Bootstrap: percentile, {stats.RESAMPLES} resamples, each row resampled on its own, as "
        "in the tables; Welch: Welch's t interval. Built by `results/statistics_coverage.py`.",
        "",
        "| distribution | " + " | ".join(f"S = {n}: bootstrap / Welch" for n in SIZES) + " |",
        "|---|" + "---|" * len(SIZES),
    ]
    for i, (name, draw_a, draw_b, true) in enumerate(CASES):
        cells = []
        for n in SIZES:
            boot, welch = coverage(draw_a, draw_b, true, n, seed=1000 * i + n)
            cells.append(f"{100 * boot:.1f}% / {100 * welch:.1f}%")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
