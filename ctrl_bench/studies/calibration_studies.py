"""The calibration study: a declared grid of settings scored against the thesis's rows
(:mod:`ctrl_bench.calibrate`), read from the folder ``ctrl-bench calibrate run`` wrote.

A *calibration folder* holds ``screening.csv`` (with ``screening.json`` beside it, which names
the grid file) and, after the reruns at the thesis's scale, ``candidates.csv``:

    ctrl-bench table calibration --runs results/tabular/calibration
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ctrl_bench import calibrate
from ctrl_bench.paths import project_root
from ctrl_bench.results import TableError
from ctrl_bench.studies.base import Options, Study

SCREENING, CANDIDATES = "screening.csv", "candidates.csv"
PROJECT = project_root()  # a grid named relative to the project's root (conf/ is in it)


@dataclass(frozen=True)
class Calibration:
    """One calibration folder: where it is, its grid (as recorded, and the file found), its
    screening CSV and its candidates CSV (None before the reruns)."""

    path: Path
    grid: str
    grid_file: Path
    screening: Path
    candidates: Path | None


def _grid_file(recorded: str, folder: Path) -> Path:
    """The grid file a calibration's record names: as given (relative to the working folder),
    else relative to the project's root or to the folder."""
    for base in (Path.cwd(), PROJECT, folder):
        if (base / recorded).is_file():
            return base / recorded
    raise TableError(f"{folder}: its grid {recorded} is not found (name the folder it is in)")


def find_calibrations(root: Path) -> list[Calibration]:
    """Every calibration folder under ``root`` (``root`` itself included), in path order."""
    out = []
    root = Path(root)
    for csv in sorted([*root.glob(SCREENING), *root.rglob(f"*/{SCREENING}")]):
        folder = csv.parent
        record = csv.with_suffix(".json")
        try:
            grid = json.loads(record.read_text())["grid"]
        except (OSError, ValueError, KeyError, TypeError):
            raise TableError(f"{record}: cannot read the grid it names") from None
        cand = folder / CANDIDATES
        out.append(
            Calibration(
                folder, grid, _grid_file(grid, folder), csv, cand if cand.exists() else None
            )
        )
    return out


def _table(found: list[Calibration], root: Path, options: Options):
    if len(found) != 1:
        where = ", ".join(str(c.path) for c in found)
        raise TableError(
            f"{root}: {len(found)} calibration folders ({where}); name one with --runs"
        )
    c = found[0]
    try:
        return calibrate.study_table(c.grid_file, c.screening, c.candidates, shown=c.grid)
    except calibrate.CalibrationError as e:
        raise TableError(str(e)) from None


STUDIES = (
    Study(
        key="calibration",
        title="Calibration: a declared grid scored against the thesis's rows",
        help="a calibration folder (ctrl-bench calibrate run): its screening and candidates",
        select=lambda found: find_calibrations(found.root),
        table=_table,
        order=90.0,
    ),
)
