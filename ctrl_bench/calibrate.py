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
import math
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
import yaml

from ctrl_bench import io, metrics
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
        grid = yaml.safe_load(path.read_bytes().decode("utf-8"))
    except OSError as e:
        raise CalibrationError(
            f"{path}: cannot read the grid ({e.strerror or type(e).__name__})"
        ) from None
    except UnicodeDecodeError as e:
        raise CalibrationError(
            f"{path}: not a grid file (byte {e.start} is not UTF-8 text)"
        ) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        what = getattr(e, "problem", None) or type(e).__name__
        raise CalibrationError(f"{path}: not YAML ({where}{' '.join(str(what).split())})") from None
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


def _train(pid: str, reward: str, spec, progress=None) -> list[dict]:
    """One (point, reward): every session, in this worker; per-session metrics."""
    from ctrl_bench.run import run_session, session_seeds

    rows = []  # spec: built and checked in the parent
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
        if progress is not None:
            progress(s, spec.episodes)
    return rows


class CalibrationInterrupted(SystemExit):
    """Ctrl-C or SIGTERM stopped ``calibrate run``: the jobs finished are saved, the line
    saying so is printed, and the exit code is 130 (a rerun resumes). A SystemExit, so that
    the command line, which turns only CalibrationError into exit 2, lets it through."""

    def __init__(self, message: str):
        from ctrl_bench.run.console import EXIT_INTERRUPTED

        super().__init__(EXIT_INTERRUPTED)
        self.message = message


def lock_path(out: Path) -> Path:
    """The lock file of a calibration CSV: ``.NAME.lock`` beside it."""
    return Path(out).with_name(f".{Path(out).name}.lock")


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
    same S, seed and E are skipped (resume). Provenance goes to ``out`` with ``.json``: each
    invocation, recorded as it starts (``running``) and completed as it ends (``finished``,
    ``interrupted``, ``failed``; one a SIGKILL ended becomes ``killed``).

    One process writes ``out`` at a time: it holds an OS lock on ``.NAME.lock`` beside it.
    Ctrl-C and SIGTERM stop the workers with it; the jobs finished are saved, one line says
    so and the exit code is 130 (:class:`CalibrationInterrupted`).

    :raises CalibrationError: a bad grid, a damaged ``out``, another process writing it
    """
    from ctrl_bench.run.pool import sigterm_as_interrupt

    try:
        with sigterm_as_interrupt():
            return _run(grid_path, out, sessions, seed, only, jobs, episodes, log)
    except KeyboardInterrupt:  # before any training: nothing to save
        message = "interrupted before any training started; rerun the same command to start it"
        print(f"ctrl-bench: {message}", file=sys.stderr, flush=True)
        raise CalibrationInterrupted(message) from None


def _run(grid_path, out, sessions, seed, only, jobs, episodes, log) -> Path:
    """:func:`run`, SIGTERM raising KeyboardInterrupt: the grid, the lock, the training."""
    from ctrl_bench.run.rundir import FileLock, RunDirError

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
    if out.is_dir():
        raise CalibrationError(f"--out {out}: is a folder; name a CSV file")
    lock = FileLock(
        lock_path(out), sys.argv, str(out), f"--out {out}",
        "one calibration writes a CSV at a time; wait for it or stop it, or name another --out",
    )  # fmt: skip
    try:
        lock.__enter__()
    except RunDirError as e:
        raise CalibrationError(str(e)) from None
    try:
        return _run_locked(grid_path, grid, bases, todo, out, sessions, seed, jobs, episodes,
                           log)  # fmt: skip
    finally:
        lock.__exit__(None, None, None)


def _run_locked(grid_path, grid, bases, todo, out, sessions, seed, jobs, episodes, log) -> Path:
    from ctrl_bench.config import build_spec
    from ctrl_bench.run import pool
    from ctrl_bench.run.provenance import git_commit, load_record, machine, package_versions

    done = set()
    if out.exists():
        old = read(out)  # every row whole and each (point, reward) complete, or refused
        if len(old):
            first = old.iloc[0]
            e_new = int(episodes if episodes is not None else bases[next(iter(bases))]["episodes"])
            held = (int(first["sessions"]), int(first["seed"]), int(first["episodes"]))
            if held != (sessions, seed, e_new):
                raise CalibrationError(
                    f"{out}: holds S = {held[0]}, seed {held[1]}, E = {held[2]}; this run is "
                    f"S = {sessions}, seed {seed}, E = {e_new} (name another --out)"
                )
            done = set(old.groupby(["point", "reward"]).size().index)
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
    n_jobs = max(1, min(jobs or pool.usable_cores(), len(tasks) or 1))
    prov = out.with_suffix(".json")
    record = load_record(prov) or {}  # a damaged one is kept aside, with a warning
    history = [
        {**h, "status": "killed"} if isinstance(h, dict) and h.get("status") == "running" else h
        for h in record.get("history", [])
    ]  # under the lock: an invocation still "running" was killed
    mine = {"status": "running", "command": sys.argv, "git_commit": commit, "started": started,
            "pid": os.getpid(), "jobs": len(tasks), "workers": n_jobs, "machine": machine(),
            "versions": package_versions()}  # fmt: skip
    head = {"grid": str(grid_path), "sessions": sessions, "seed": seed}

    def record_as(status: str, saved: int) -> None:
        mine.update(status=status, saved=saved, wall_seconds=round(time.perf_counter() - t0, 1))
        io.write_json(prov, {**head, "history": [*history, mine]})

    try:
        record_as("running", 0)
    except io.WriteError as e:
        raise CalibrationError(str(e)) from None
    print(f"calibrate: {len(tasks)} (point, reward) jobs to run, {len(done)} done", file=log,
          flush=True)  # fmt: skip
    saved = 0

    def keep(rows: list[dict]) -> None:
        nonlocal saved
        with pool.signals_held():  # a stop lands after the rows are appended, never mid-row
            pd.DataFrame(rows).to_csv(out, mode="a", header=not out.exists(), index=False)
        saved += 1
        if saved % 20 == 0 or saved == len(tasks):
            rate = saved / (time.perf_counter() - t0)
            left = (len(tasks) - saved) / rate / 60
            print(f"calibrate: {saved}/{len(tasks)} jobs, {left:.1f} min left", file=log,
                  flush=True)  # fmt: skip

    progress = pool.Progress(len(tasks), 1, "calibrate", quiet=True, log_every=math.inf)
    rescued: list = []
    try:
        try:
            for rows in pool.imap(_train, tasks, n_jobs, progress, rescued):
                keep(rows)
        except BaseException:
            for rows in rescued:  # finished in a worker as the run was stopped: kept all the same
                keep(rows)
            raise
        finally:
            progress.close()
    except KeyboardInterrupt:
        _best_effort(record_as, "interrupted", saved)
        message = (
            f"interrupted: {saved} of {len(tasks)} (point, reward) jobs saved in {out}; rerun "
            "the same command to resume"
        )
        print(f"ctrl-bench: {message}", file=sys.stderr, flush=True)
        raise CalibrationInterrupted(message) from None
    except BaseException:
        _best_effort(record_as, "failed", saved)
        raise
    try:
        record_as("finished", saved)
    except io.WriteError as e:
        raise CalibrationError(str(e)) from None
    return out


def _best_effort(record_as, status: str, saved: int) -> None:
    """Record how an invocation ended while it is stopping (a write error is not raised)."""
    import contextlib

    with contextlib.suppress(OSError):  # io.WriteError is an OSError
        record_as(status, saved)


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


# no metric of a calibration comes near this in size: they are episode and step counts,
# returns (sums of bounded rewards over the episodes a run can hold) and errors, and the loss
# squares them (a value near 1e154 overflows it; one near 1e12 already swamps any std). A value
# beyond it is a damaged row, not a result.
MAX_MAGNITUDE = 1e12
RUN_COLUMNS = ("sessions", "seed", "episodes")  # one run of calibrate run: one of each per file
_MISSING = {"", "nan", "-nan", "na", "null", "none"}  # an empty cell or NaN: a missing value


def read(csv: Path) -> pd.DataFrame:
    """A calibration CSV, checked: every row whole, each metric a finite number of a sane size
    or missing (empty or NaN), one (S, seed, E) in the file, and each (point, reward) with its
    S sessions, each once.

    :raises CalibrationError: naming the file, the line or the (point, reward), and why
    """
    import csv as csv_module
    import io as _io

    csv = Path(csv)
    try:
        text = csv.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise CalibrationError(f"{csv}: no such file") from None
    except OSError as e:
        why = e.strerror or type(e).__name__
        raise CalibrationError(f"{csv}: cannot read it ({why})") from None
    except UnicodeDecodeError as e:
        why = f"byte {e.start} is not UTF-8"
        raise CalibrationError(f"{csv}: not a calibration CSV ({why})") from None
    reader = csv_module.reader(_io.StringIO(text))
    try:
        header = next(reader, [])
        rows = [(reader.line_num, r) for r in reader if r]
    except csv_module.Error as e:
        raise CalibrationError(f"{csv}: line {reader.line_num}: not CSV ({e})") from None
    need = {"point", "reward", "session", *RUN_COLUMNS, *METRICS}
    if not need <= set(header):
        raise CalibrationError(f"{csv}: not a calibration CSV (columns {sorted(need)})")
    col = {name: i for i, name in enumerate(header)}
    runs: set = set()
    groups: dict = {}
    for line, r in rows:
        if len(r) != len(header):
            raise CalibrationError(
                f"{csv}: line {line} has {len(r)} fields, the header {len(header)} (a torn or "
                "damaged row: remove it, or rerun its point)"
            )
        for m in METRICS:
            _check_metric(csv, line, m, r[col[m]])
        ints = {k: _integer(csv, line, k, r[col[k]]) for k in ("session", *RUN_COLUMNS)}
        runs.add(tuple(ints[k] for k in RUN_COLUMNS))
        groups.setdefault((r[col["point"]], r[col["reward"]]), []).append(ints["session"])
    if len(runs) > 1:
        shown = "; ".join(f"S = {a}, seed {b}, E = {c}" for a, b, c in sorted(runs)[:2])
        raise CalibrationError(f"{csv}: holds rows of more than one run ({shown})")
    declared = next(iter(runs))[0] if runs else 0
    for (pid, reward), sessions in groups.items():
        seen: dict = {}
        for k in sessions:
            seen[k] = seen.get(k, 0) + 1
        twice = [k for k, n in seen.items() if n > 1]
        if twice:
            raise CalibrationError(
                f"{csv}: point {pid}, reward {reward}, session {twice[0]} appears "
                f"{seen[twice[0]]} times (two calibrations on one --out?): keep each row once"
            )
        if len(seen) != declared or not set(seen) <= set(range(declared)):
            n = len(seen)
            raise CalibrationError(
                f"{csv}: point {pid}, reward {reward} has {n} session{'s' if n != 1 else ''} "
                f"({', '.join(map(str, sorted(seen)))}); the sessions column declares "
                f"{declared} (a damaged file: remove its rows, or rerun it)"
            )
    return pd.read_csv(_io.StringIO(text))


def _check_metric(csv: Path, line: int, name: str, cell: str) -> None:
    if cell.strip().lower() in _MISSING:
        return
    try:
        v = float(cell)
    except ValueError:
        raise CalibrationError(f"{csv}: line {line}: {name}={cell} is not a number") from None
    if math.isinf(v):
        raise CalibrationError(
            f"{csv}: line {line}: {name}={cell} is not a finite number (a missing value is an "
            "empty cell or nan)"
        )
    if abs(v) > MAX_MAGNITUDE:
        raise CalibrationError(
            f"{csv}: line {line}: {name}={cell} is beyond any metric's size "
            f"(|value| <= {MAX_MAGNITUDE:g}): a damaged row"
        )


def _integer(csv: Path, line: int, name: str, cell: str) -> int:
    try:
        v = float(cell)
        ok = v.is_integer() and v >= 0
    except ValueError:
        ok = False
    if not ok:
        raise CalibrationError(
            f"{csv}: line {line}: {name}={cell} is not a count (an integer >= 0)"
        )
    return int(v)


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
