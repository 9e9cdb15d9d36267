"""Calibration of a declared grid of settings against the thesis's printed rows.

A grid file (``conf/calibration/*.yaml``) names the Hydra overrides of the rows to fit (one
list per reward), the free parameters and the structural variants with their values, and the
targets: the thesis's printed mean and std of each (reward, metric). :func:`run` trains every
point of the product, in this process's pool, and appends each (point, reward)'s sessions to a
CSV as it finishes, so an interrupted calibration resumes where it stopped; :func:`losses`
scores each point by the sum of squared z-scores against the targets (both sides' standard
errors) and :func:`render` ranks them. Nothing here chooses between points: the protocol does
(``results/tabular/calibration/PROTOCOL.md``).
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
import yaml

from ctrl_bench import metrics
from ctrl_bench.checks import ConfigError
from ctrl_bench.paths import conf_dir  # the configs, as ctrl_bench.cli finds them
from ctrl_bench.run.records import GOAL, RETURN

if TYPE_CHECKING:
    from ctrl_bench.studies.table import StudyTable

METRICS = ("E_t", "J_avg", "J_avg_t", "k_s", "e_s", "J_greedy")
GRID_KEYS = ("base", "tie", "learning", "structural", "targets", "thesis_sessions",
             "missing_penalty", "absent_penalty", "reproduced_loss")  # fmt: skip
OPTIONAL_KEYS = ("title", "labels")  # the table's heading; a label per reward for its columns


class CalibrationError(ValueError):
    """A grid file or a results file that cannot be used: one line, exit code 2."""


# --- the grid ----------------------------------------------------------------------------------


def load_grid(path: Path) -> dict:
    """The grid file, checked: its keys, one override list per reward, lists of values."""
    path = Path(path)
    try:
        grid = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise CalibrationError(f"{path}: cannot read the grid ({e})") from None
    if (
        not isinstance(grid, dict)
        or not set(GRID_KEYS) <= set(grid)
        or not set(grid) <= {*GRID_KEYS, *OPTIONAL_KEYS}
    ):
        have = sorted(grid) if isinstance(grid, dict) else type(grid).__name__
        raise CalibrationError(
            f"{path}: a grid has the keys {', '.join(GRID_KEYS)} (and may have "
            f"{', '.join(OPTIONAL_KEYS)}); got {have}"
        )
    if not isinstance(grid.get("labels", {}), dict):
        raise CalibrationError(f"{path}: labels must map each reward to its columns' label")
    for part in ("learning", "structural"):
        for key, values in grid[part].items():
            if not isinstance(values, list) or not values:
                raise CalibrationError(f"{path}: {part}.{key} must be a non-empty list")
    rewards = set(grid["base"])
    for t in grid["targets"]:
        if len(t) != 4 or t[0] not in rewards or t[1] not in METRICS:
            raise CalibrationError(
                f"{path}: target {t}: [reward in {sorted(rewards)}, metric in "
                f"{', '.join(METRICS)}, mean, std]"
            )
    return grid


def points(grid: dict) -> list[dict]:
    """Every point of the grid's product (learning, then structural keys), in file order."""
    axes = {**grid["learning"], **grid["structural"]}
    keys = list(axes)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*axes.values())]


def point_id(point: dict) -> str:
    """A point's name: its ``key=value`` pairs in grid order, space-separated."""
    return " ".join(f"{k}={_text(v)}" for k, v in point.items())


def _text(v) -> str:
    return str(v).lower() if isinstance(v, bool) else str(v)


def _set(cfg: dict, key: str, value) -> None:
    node = cfg
    *parents, leaf = key.split(".")
    for p in parents:
        node = node[p]
    if leaf not in node:
        raise CalibrationError(f"grid key {key}: not a key of the composed config")
    node[leaf] = value


def _get(cfg: dict, key: str):
    node = cfg
    for p in key.split("."):
        node = node[p]
    return node


def base_configs(grid: dict) -> dict:
    """The composed, resolved config of each reward's rows (``grid["base"]``)."""
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    out = {}
    for reward, overrides in grid["base"].items():
        try:
            with initialize_config_dir(version_base=None, config_dir=str(conf_dir())):
                composed = compose("config", overrides=list(overrides))
            cfg = OmegaConf.to_container(composed, resolve=True)
        except (HydraException, OmegaConfBaseException) as e:
            msg = " ".join(str(e).split())
            raise CalibrationError(f"base.{reward} {list(overrides)}: {msg}") from None
        cfg.pop("hydra", None)
        out[reward] = cfg
    return out


def config_for(base: dict, grid: dict, point: dict, sessions: int, seed: int, episodes=None):
    """One reward's config at ``point``: the grid's keys set, the tied keys copied."""
    cfg = copy.deepcopy(base)
    for key, value in point.items():
        _set(cfg, key, value)
    for key, source in (grid.get("tie") or {}).items():
        _set(cfg, key, _get(cfg, source))
    cfg["sessions"], cfg["seed"] = int(sessions), int(seed)
    if episodes is not None:
        cfg["episodes"] = int(episodes)
    return cfg


# --- training ----------------------------------------------------------------------------------


def _train(task) -> list[dict]:
    """One (point, reward): every session, in this worker; per-session metrics."""
    from ctrl_bench.run import run_session, session_seeds

    pid, reward, spec = task  # built and checked in the parent
    rows = []
    for s, seq in enumerate(session_seeds(spec.seed, spec.sessions)):
        raw = run_session(spec, s, seq)
        out = raw["out"]
        learn = metrics.learning_metrics(out[:, RETURN], out[:, GOAL].astype(bool))
        k_s, e_s, j_g = (None if np.isnan(v) else float(v) for v in raw["control"])
        rows.append(
            {"point": pid, "reward": reward, "session": s, "seed": spec.seed,
             "sessions": spec.sessions, "episodes": spec.episodes, "steps": spec.steps,
             **learn, "k_s": k_s, "e_s": e_s, "J_greedy": j_g}
        )  # fmt: skip
    return rows


def run(
    grid_path: Path,
    out: Path,
    sessions: int,
    seed: int,
    only: list[str] | None = None,
    jobs: int | None = None,
    episodes: int | None = None,
    log=sys.stderr,
) -> Path:
    """Train every point of the grid (or the points named in ``only``) on every reward and
    append their sessions to the CSV ``out``; (point, reward) pairs already there with the
    same S, seed and E are skipped (resume). Provenance goes to ``out`` with ``.json``."""
    from ctrl_bench.config import build_spec
    from ctrl_bench.run.pool import usable_cores
    from ctrl_bench.run.provenance import git_commit, machine, package_versions

    grid = load_grid(grid_path)
    bases = base_configs(grid)
    todo = points(grid)
    if only is not None:
        by_id = {point_id(p): p for p in todo}
        missing = [i for i in only if i not in by_id]
        if missing:
            raise CalibrationError(f"point not in {grid_path}: {missing[0]}")
        todo = [by_id[i] for i in only]
    out = Path(out)
    done = set()
    if out.exists():
        old = pd.read_csv(out)
        if len(old):
            first = old.iloc[0]
            e_new = int(episodes if episodes is not None else bases[next(iter(bases))]["episodes"])
            held = (int(first["sessions"]), int(first["seed"]), int(first["episodes"]))
            if held != (sessions, seed, e_new):
                raise CalibrationError(
                    f"{out}: holds S = {held[0]}, seed {held[1]}, E = {held[2]}; this run is "
                    f"S = {sessions}, seed {seed}, E = {e_new} (name another --out)"
                )
            counts = old.groupby(["point", "reward"]).size()
            partial = [k for k, n in counts.items() if n != sessions]
            if partial:
                raise CalibrationError(
                    f"{out}: {partial[0]} has {counts[partial[0]]} sessions, not {sessions} "
                    "(a damaged file: remove those rows)"
                )
            done = set(counts.index)
    tasks = []
    for p in todo:
        for reward, base in bases.items():
            pid = point_id(p)
            if (pid, reward) in done:
                continue
            cfg = config_for(base, grid, p, sessions, seed, episodes)
            try:
                spec = build_spec(cfg)  # every config is checked before any training
            except ConfigError as e:
                raise CalibrationError(f"point {pid}, reward {reward}: {e}") from None
            tasks.append((pid, reward, spec))
    started, t0 = time.strftime("%Y-%m-%dT%H:%M:%S%z"), time.perf_counter()
    commit = git_commit()  # the code that trains, as it is now
    out.parent.mkdir(parents=True, exist_ok=True)
    print(f"calibrate: {len(tasks)} (point, reward) jobs to run, {len(done)} done", file=log)
    n_jobs = jobs or usable_cores()
    with ProcessPoolExecutor(max_workers=n_jobs) as pool:
        futures = [pool.submit(_train, t) for t in tasks]
        for i, f in enumerate(as_completed(futures), start=1):
            rows = pd.DataFrame(f.result())
            rows.to_csv(out, mode="a", header=not out.exists(), index=False)
            if i % 20 == 0 or i == len(tasks):
                rate = i / (time.perf_counter() - t0)
                print(
                    f"calibrate: {i}/{len(tasks)} jobs, {(len(tasks) - i) / rate / 60:.1f} min "
                    "left",
                    file=log,
                    flush=True,
                )
    prov = out.with_suffix(".json")
    history = json.loads(prov.read_text()).get("history", []) if prov.exists() else []
    history.append({"command": sys.argv, "git_commit": commit, "started": started,
                    "wall_seconds": round(time.perf_counter() - t0, 1), "jobs": len(tasks),
                    "workers": n_jobs, "machine": machine(),
                    "versions": package_versions()})  # fmt: skip
    prov.write_text(json.dumps({"grid": str(grid_path), "sessions": sessions, "seed": seed,
                                "history": history}, indent=2) + "\n")  # fmt: skip
    return out


# --- scoring -----------------------------------------------------------------------------------


def losses(frame: pd.DataFrame, grid: dict) -> pd.DataFrame:
    """Per point: the loss L (sum of squared z-scores plus the penalties for missing values),
    each target's mean and z, and the count of missing (target, session) values; by L."""
    n_t = int(grid["thesis_sessions"])
    rows = []
    for pid, g in frame.groupby("point", sort=False):
        row = {"point": pid, "missing": 0}
        total = 0.0
        for reward, metric, mean_t, std_t in grid["targets"]:
            v = g.loc[g["reward"] == reward, metric].to_numpy(dtype=float)
            sessions = len(v)
            v = v[~np.isnan(v)]
            name = f"{reward}:{metric}"
            row["missing"] += sessions - v.size
            total += grid["missing_penalty"] * (sessions - v.size)
            if v.size == 0:
                row[f"{name}:mean"], row[f"{name}:z"] = np.nan, np.nan
                total += grid["absent_penalty"]
                continue
            s = float(np.std(v, ddof=1)) if v.size > 1 else float(std_t)
            m = float(v.mean())
            z = (m - mean_t) / math.sqrt(s**2 / v.size + std_t**2 / n_t)
            row[f"{name}:mean"], row[f"{name}:z"] = m, z
            total += z * z
        row["loss"] = total
        row["sessions"] = int(g["session"].nunique())
        rows.append(row)
    df = pd.DataFrame(rows).sort_values(["loss", "point"], kind="stable")
    return df.reset_index(drop=True)


def top(csv: Path, grid: dict, k: int) -> list[str]:
    """The ``k`` points of lowest loss in a results CSV."""
    return list(losses(read(csv), grid)["point"].head(k))


def overrides(grid: dict, pid: str) -> list[str]:
    """The command-line overrides that run point ``pid`` with ``ctrl-bench run``: its keys and
    the grid's tied keys (``key=value``, Hydra's syntax)."""
    by_id = {point_id(p): p for p in points(grid)}
    if pid not in by_id:
        raise CalibrationError(f"point not in the grid: {pid}")
    point = by_id[pid]
    out = [f"{k}={_text(v)}" for k, v in point.items()]
    for key, source in (grid.get("tie") or {}).items():
        if source not in point:
            raise CalibrationError(f"tie {key}: {source} is not a key of the grid's points")
        out.append(f"{key}={_text(point[source])}")
    return out


def read(csv: Path) -> pd.DataFrame:
    csv = Path(csv)
    if not csv.exists():
        raise CalibrationError(f"{csv}: no such file")
    df = pd.read_csv(csv)
    need = {"point", "reward", "session", *METRICS}
    if not need <= set(df.columns):
        raise CalibrationError(f"{csv}: not a calibration CSV (columns {sorted(need)})")
    return df


def _fmt(v, dec=0) -> str:
    return "-" if v is None or pd.isna(v) else f"{v:.{dec}f}"


def study_table(
    grid_path: Path,
    screening: Path,
    candidates: Path | None = None,
    head: int = 20,
    shown: str | None = None,
) -> StudyTable:
    """The calibration as a structured table: the screening's ``head`` best points and, with
    ``candidates``, the reruns at the thesis's scale with the chosen setting and the runner-up;
    its tidy data is every point's loss, z-scores and means (a ``stage`` column says which
    file). ``shown``: the grid's path as the text names it (default: ``grid_path``)."""
    from ctrl_bench.studies.table import StudyTable, Table

    grid = load_grid(grid_path)
    names = [f"{r}:{m}" for r, m, _mu, _s in grid["targets"]]
    labels = grid.get("labels") or {}
    short = [f"{m} ({labels.get(r, r)})" for r, m, _mu, _s in grid["targets"]]
    header = ["rank", "setting", "L", "missing", *short]

    def rows(df: pd.DataFrame, n: int) -> list[list[str]]:
        return [
            [str(i + 1), f"`{r['point']}`", f"{r['loss']:.1f}", str(int(r["missing"]))]
            + [f"{_fmt(r[f'{k}:mean'])} ({_fmt(r[f'{k}:z'], 1)})" for k in names]
            for i, r in df.head(n).iterrows()
        ]

    thesis = " | ".join(f"{mu:g} ± {s:g}" for _r, _m, mu, s in grid["targets"])
    scr = losses(read(screening), grid)
    s_n = int(read(screening)["sessions"].iloc[0])
    title = grid.get("title") or f"Calibration of {Path(grid_path).stem}"
    intro = (
        f"Protocol: `PROTOCOL.md`. Grid: `{shown or grid_path}` ({len(points(grid))} settings). "
        "Each cell: our mean (its z-score against the thesis, both standard errors); L = sum "
        f"of z^2 + {grid['missing_penalty']:g} per missing (target, session) value. Thesis: "
        f"{thesis}."
    )
    tables = [
        Table(
            header,
            rows(scr, head),
            heading=f"Screening: {len(scr)} settings, S = {s_n} per reward, the {head} of "
            "lowest loss",
        )
    ]
    tidy = [scr.assign(stage="screening")]
    if candidates is not None:
        cand = losses(read(candidates), grid)
        c_n = int(read(candidates)["sessions"].iloc[0])
        z_ok = cand[[f"{k}:z" for k in names]].abs().le(2).all(axis=1)
        ok = z_ok & cand["loss"].le(grid["reproduced_loss"]) & cand["missing"].eq(0)
        chosen = (
            f"Chosen (lowest loss): `{cand['point'].iloc[0]}`, L = {cand['loss'].iloc[0]:.1f}."
            + (
                f" Runner-up: `{cand['point'].iloc[1]}`, L = {cand['loss'].iloc[1]:.1f}."
                if len(cand) > 1
                else ""
            )
        )
        verdict = (
            f"Reproduced (every |z| <= 2 and L <= {grid['reproduced_loss']:g}, nothing "
            f"missing): {'yes' if ok.iloc[0] else 'no'} for the chosen setting; "
            f"{int(ok.sum())} of {len(cand)} candidates."
        )
        tables.append(
            Table(
                header,
                rows(cand, len(cand)),
                heading=f"Candidates at the thesis's scale: S = {c_n} per reward, fresh seeds",
                caption=chosen,
                notes=(verdict,),
            )
        )
        tidy.append(cand.assign(stage="candidates"))
    frame = pd.concat(tidy, ignore_index=True)
    frame = frame[["stage", *[c for c in frame.columns if c != "stage"]]]
    return StudyTable(
        tuple(tables), Table.from_frame(frame), title=f"# {title}", intro=intro, frame=frame
    )


def render(grid_path: Path, screening: Path, candidates: Path | None = None, head: int = 20):
    """Markdown: :func:`study_table` rendered (``ctrl-bench calibrate table``)."""
    return study_table(grid_path, screening, candidates, head).render("md")
