"""Reading run directories: a run's config and results files, checked whole and consistent.

A run directory holds ``config.yaml``, ``episodes.csv``, ``control.csv``, ``greedy.csv`` (and
``first_episode.csv`` on the herding, ``tracks.csv`` on car racing); any results file may be
committed gzipped (``.csv.gz``). :func:`find_runs` loads every run under a folder;
:func:`check_one_config` says whether runs may be pooled into one row. The tables
(:mod:`ctrl_bench.tables`) and figures (:mod:`ctrl_bench.plots`) both read runs through here.
The column names come from :mod:`ctrl_bench.run.records`, the module that writes them.
"""

from __future__ import annotations

import gzip
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from ctrl_bench.agents.catalog import of_config
from ctrl_bench.run.records import CONTROL_COLUMNS, EPISODE_COLUMNS, GREEDY_COLUMNS, TRACK_COLUMNS
from ctrl_bench.run.rundir import IGNORED_FOR_RESUME, MISSING, differences, dotted, is_number


class TableError(ValueError):
    """Missing, unreadable or inconsistent results; the message names the file, on one line."""

    def __init__(self, message: object = ""):
        # one line whatever it quotes (a YAML or pandas error spans several)
        super().__init__(" ".join(str(message).split()))


# --- the rows runs are grouped into: (algo, omega) ---------------------------------------------


def row_key(config: dict) -> tuple[str, float | None]:
    """The row a run belongs to: its algo, and its omega where its declaration says rows
    differ by omega (:class:`ctrl_bench.agents.base.Algorithm`)."""
    algo = config["algo"]["name"]
    declared = of_config(config)
    by_omega = declared is not None and declared.omega_rows
    return algo, (float(config["omega"]) if by_omega else None)


def algo_label(name: str) -> str:
    """The table label its declaration gives an algo name (the name where none does)."""
    declared = of_config({"algo": {"name": name}})
    return declared.label if declared is not None else name


def row_label(key: tuple[str, float | None]) -> str:
    algo, omega = key
    return algo_label(algo) + (f" (ω = {omega:g})" if omega is not None else "")


def row_order(key: tuple[str, float | None]) -> tuple[int, float]:
    """Sort key of rows: by their declaration's order (undeclared algos last), then omega."""
    declared = of_config({"algo": {"name": key[0]}})
    return (declared.order if declared is not None else 9), key[1] or 0


# --- loading -----------------------------------------------------------------------------------


@dataclass
class Run:
    path: Path
    config: dict
    episodes: pd.DataFrame
    control: pd.DataFrame
    tracks: pd.DataFrame | None = None  # car racing: the greedy returns per evaluation track


def _of(record: list[str], *names: str) -> list[str]:
    """``names``, each a column of ``record`` (a column list of :mod:`ctrl_bench.run.records`), in
    its order."""
    unknown = [n for n in names if n not in record]
    if unknown:
        raise AssertionError(f"{unknown} are not columns of {record}")
    return [c for c in record if c in names]


# the columns the tables and figures read, which every run must have; the others may be absent
# (hand-made runs, runs made before a column was added)
REQUIRED = {
    "episodes": _of(EPISODE_COLUMNS, "session", "episode", "return", "goal"),
    "control": list(CONTROL_COLUMNS),
    "tracks": _of(TRACK_COLUMNS, "session", "track", "return"),
}
# cells that may be empty, meaning "does not exist" (the goal was never held, no goal condition);
# infinity is legitimate nowhere
NULLABLE = {
    "episodes": ("settling_time",),  # herding: empty where the target never reached G
    "control": tuple(_of(CONTROL_COLUMNS, "k_s", "e_s", "J_greedy")),
    "tracks": (),
}
# greedy.csv, first_episode.csv: a rollout that ended early leaves the state cells after its
# last step empty (herding, the lander); its session and step k are always there
TRAJECTORY_KEYS = tuple(_of(GREEDY_COLUMNS, "session", "k"))


def _read_csv(path: Path, required: list[str]) -> pd.DataFrame:
    """A results table that is whole: readable, its last line ended, the ``required`` columns
    there. Cells are checked by :func:`_check_cells`."""
    try:
        df = pd.read_csv(path)
        complete = _ends_with_newline(path)
    except Exception as e:  # pandas raises many kinds for a damaged file
        raise TableError(f"{path}: cannot read it ({type(e).__name__}: {e})") from None
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise TableError(f"{path}: missing columns {missing}")
    if not complete:  # every writer ends the file with a newline: this one was cut short
        raise TableError(
            f"{path}: truncated: its last line (record {len(df)}) has no end, the file was cut "
            "short"
        )
    return df


def _ends_with_newline(path: Path) -> bool:
    if str(path).endswith(".gz"):
        last = b""
        with gzip.open(path, "rb") as f:
            while chunk := f.read(1 << 20):
                last = chunk[-1:]
        return last == b"\n"
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        if f.tell() == 0:
            return False
        f.seek(-1, os.SEEK_END)
        return f.read(1) == b"\n"


def _check_cells(path: Path, df: pd.DataFrame, nullable=(), keys=None) -> None:
    """Every column numeric; no infinite cell; no empty one but in ``nullable`` columns (or,
    with ``keys``, in every column but those)."""
    for col in df.columns:
        values = df[col]
        if not pd.api.types.is_numeric_dtype(values) or pd.api.types.is_bool_dtype(values):
            bad = pd.to_numeric(values, errors="coerce").isna() & values.notna()
            where = f" (line {int(np.argmax(bad.to_numpy())) + 2})" if bad.any() else ""
            raise TableError(f"{path}: column {col!r} is not numeric{where}")
        x = values.to_numpy(dtype=float)
        inf = np.isinf(x)
        if inf.any():
            i = int(np.argmax(inf))
            raise TableError(
                f"{path}: infinite value {x[i]} in column {col!r} (line {i + 2}): the run is "
                "damaged (only empty cells mean 'does not exist')"
            )
        may_be_empty = col not in keys if keys is not None else col in nullable
        nan = np.isnan(x)
        if nan.any() and not may_be_empty:
            i = int(np.argmax(nan))
            raise TableError(f"{path}: empty or non-numeric cell in column {col!r} (line {i + 2})")


def _whole(path: Path, df: pd.DataFrame, cols: tuple[str, ...]) -> None:
    for col in cols:
        x = df[col].to_numpy(dtype=float)
        frac = x != np.round(x)
        if frac.any():
            i = int(np.argmax(frac))
            raise TableError(f"{path}: {col} {x[i]:g} is not a whole number (line {i + 2})")


# --- the run's config --------------------------------------------------------------------------

_MISSING = object()


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _get(config: dict, key: str, default=_MISSING):
    return dotted(config, key, default)


def _short(v) -> str:
    text = repr(v) if isinstance(v, str) else str(v)
    return text if len(text) <= 60 else text[:57] + "..."


def load_config(cfg_path: Path) -> dict:
    """A run's ``config.yaml``, checked for what the tables read from it."""
    try:
        data = cfg_path.read_bytes()
    except OSError as e:
        raise TableError(f"{cfg_path}: cannot read it ({e.strerror or type(e).__name__})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise TableError(
            f"{cfg_path}: not UTF-8 text (byte {e.start}: {data[e.start : e.start + 1]!r})"
        ) from None
    try:
        config = yaml.safe_load(text)
    except Exception as e:  # yaml.YAMLError, or a constructor's ValueError
        raise TableError(f"{cfg_path}: not valid YAML ({type(e).__name__}: {e})") from None
    if not isinstance(config, dict):
        raise TableError(
            f"{cfg_path}: not a ctrl-bench run config (it holds {type(config).__name__} "
            f"{_short(config)}, not a mapping of keys with env and algo)"
        )
    for section in ("env", "algo"):
        node = config.get(section, _MISSING)
        if node is _MISSING:
            raise TableError(f"{cfg_path}: not a ctrl-bench run config (no {section})")
        if not isinstance(node, dict) or not isinstance(node.get("name"), str):
            raise TableError(
                f"{cfg_path}: {section} is {_short(node)}, not a mapping with a name "
                f"({section}.name)"
            )
    for key in ("sessions", "episodes", "steps", "env.eval_tracks"):
        v = _get(config, key, None)
        if v is not None and not (_is_int(v) and v >= 1):
            raise TableError(f"{cfg_path}: {key} is {_short(v)}, not a positive whole number")
    session = config.get("session")
    if session is not None:
        sessions = config.get("sessions")
        if not _is_int(session) or session < 0 or (sessions is not None and session >= sessions):
            raise TableError(
                f"{cfg_path}: session is {_short(session)}, not one of the sessions 0.."
                f"{sessions - 1 if sessions is not None else 'S-1'} (or null: all of them)"
            )
    omega = config.get("omega")
    declared = of_config(config)
    by_omega = declared is not None and declared.omega_rows
    if (omega is not None or by_omega) and not is_number(omega):
        raise TableError(f"{cfg_path}: omega is {_short(omega)}, not a number")
    x_max = config["env"].get("x_max")
    if x_max is not None and not (is_number(x_max) and x_max > 0):
        raise TableError(f"{cfg_path}: env.x_max is {_short(x_max)}, not a positive number")
    return config


def config_value(run: Run, dotted: str, whole: bool = False):
    """A number the tables or figures read from a run's config (its path named if unusable)."""
    v = _get(run.config, dotted)
    ok = is_number(v) and (not whole or float(v).is_integer())
    if not ok:
        what = "missing" if v is _MISSING else f"{_short(v)}, not a {'whole ' * whole}number"
        raise TableError(f"{run.path / 'config.yaml'}: {dotted} is {what}")
    return v


def expected_sessions(config: dict) -> list[int] | None:
    """The sessions a run folder holds: all S, or the one its ``session`` names; None when the
    config says neither."""
    if config.get("session") is not None:
        return [int(config["session"])]
    if config.get("sessions") is not None:
        return list(range(int(config["sessions"])))
    return None


def _config_terms(config: dict, *extra: str) -> str:
    given = config.get("sessions") is not None or config.get("session") is not None
    terms = [f"sessions={config.get('sessions')}" if given else "the sessions of its episodes"]
    if config.get("session") is not None:
        terms.append(f"session={config['session']}")
    terms += [f"{k.split('.')[-1]}={_get(config, k, None)}" for k in extra]
    return ", ".join(terms)


def _check_grid(path: Path, df: pd.DataFrame, sessions, inner, count, terms: str) -> None:
    """``df`` holds exactly one record per (session, ``inner``) for the run's ``sessions`` and
    ``count`` values of ``inner`` (episodes 1..E, tracks 0..T-1, steps 0..N), or one per
    session where ``inner`` is None. ``sessions`` or ``count`` None: the config does not say
    (hand-made runs); the records must then be one full grid over what they hold."""
    keys = ["session"] if inner is None else ["session", inner]
    _whole(path, df, tuple(keys))
    dup = df.duplicated(keys, keep=False).to_numpy()
    if dup.any():
        i = int(np.argmax(dup))
        at = ", ".join(f"{k} {int(df[k].iloc[i])}" for k in keys)
        raise TableError(f"{path}: {at} appears more than once (line {i + 2}): damaged or mixed")
    first = 1 if inner == "episode" else 0
    known = sessions is not None and (inner is None or count is not None)
    if sessions is None:
        sessions = sorted(int(s) for s in df["session"].unique())
    if inner is None:
        count = 1
    elif count is None:  # the longest session sets the grid
        count = int(df[inner].max()) - first + 1 if len(df) else 0
    needed = len(sessions) * int(count)
    if known:
        source = f"the run's config ({terms})"
    else:
        source = (
            f"{len(sessions)} sessions of {count} {inner}s each (the config does not give how many)"
        )
    if len(df) != needed:
        raise TableError(f"{path}: {len(df)} records, {source} needs {needed}")
    stray = ~df["session"].isin(sessions).to_numpy()
    if inner is not None:
        stray |= ~df[inner].between(first, first + count - 1).to_numpy()
    if stray.any():
        i = int(np.argmax(stray))
        at = ", ".join(f"{k} {int(df[k].iloc[i])}" for k in keys)
        raise TableError(f"{path}: {at} (line {i + 2}) is not one of the records {source} has")


def _results_file(path: Path, name: str, missing: str) -> Path:
    file = path / name
    if not file.exists() and (path / f"{name}.gz").exists():
        file = path / f"{name}.gz"
    if not file.exists():
        raise TableError(f"{file}: missing ({missing})")
    return file


def load_run(path: Path) -> Run:
    config = load_config(path / "config.yaml")
    ep_path = path / "episodes.csv"
    if not ep_path.exists():
        ep_path = path / "episodes.csv.gz"
    if not ep_path.exists():
        raise TableError(f"{path}: no episodes.csv (the run did not finish?)")
    episodes = _read_csv(ep_path, REQUIRED["episodes"])
    _check_cells(ep_path, episodes, nullable=NULLABLE["episodes"])
    sessions = expected_sessions(config)
    terms = _config_terms(config)
    _check_grid(
        ep_path,
        episodes,
        sessions,
        "episode",
        config.get("episodes"),
        _config_terms(config, "episodes"),
    )
    if sessions is None:  # a hand-made config: the sessions its episodes hold
        sessions = sorted(int(s) for s in episodes["session"].unique())
    ctrl_path = _results_file(path, "control.csv", "the control metrics")
    control = _read_csv(ctrl_path, REQUIRED["control"])
    _check_cells(ctrl_path, control, nullable=NULLABLE["control"])
    _check_grid(ctrl_path, control, sessions, None, None, f"{terms}, one per session")
    tracks = None
    # the greedy returns per evaluation track (car racing): there when the config has tracks
    # (then a missing file is damage), or when a run holds the file anyway
    eval_tracks = _get(config, "env.eval_tracks", None)
    if eval_tracks is not None or any((path / n).exists() for n in ("tracks.csv", "tracks.csv.gz")):
        tracks_path = _results_file(path, "tracks.csv", "the greedy returns per evaluation track")
        tracks = _read_csv(tracks_path, REQUIRED["tracks"])
        _check_cells(tracks_path, tracks, nullable=NULLABLE["tracks"])
        _check_grid(
            tracks_path,
            tracks,
            sessions,
            "track",
            eval_tracks,
            _config_terms(config, "env.eval_tracks"),
        )
    return Run(path, config, episodes, control, tracks)


def read_trajectories(run: Run, name: str, columns: list[str]) -> pd.DataFrame:
    """``greedy.csv`` or ``first_episode.csv`` (or its .gz) of a run: one rollout of steps
    0..N per session the run holds, N its config's ``steps``; ``columns``: those of
    :data:`~ctrl_bench.run.records.GREEDY_COLUMNS` it must have besides session and k."""
    path = _results_file(run.path, name, f"the {name.split('.')[0].replace('_', ' ')} rollouts")
    df = _read_csv(path, [*TRAJECTORY_KEYS, *_of(GREEDY_COLUMNS, *columns)])
    _check_cells(path, df, keys=TRAJECTORY_KEYS)
    steps = run.config.get("steps")
    sessions = expected_sessions(run.config)
    if sessions is None:
        sessions = sorted(int(s) for s in run.episodes["session"].unique())
    _check_grid(
        path,
        df,
        sessions,
        "k",
        steps + 1 if steps is not None else None,
        _config_terms(run.config, "steps") + ", steps 0..N of each session",
    )
    return df


def _samples_only(path: Path) -> bool:
    """A run of per-sample records (the epidemic's samples.csv), not of episodes."""
    has = lambda name: (path / name).exists() or (path / f"{name}.gz").exists()  # noqa: E731
    return has("samples.csv") and not has("episodes.csv")


def find_runs(root: Path) -> list[Run]:
    """Every run under ``root`` with per-episode records (runs of samples: find_sample_runs)."""
    root = Path(root)
    if not root.is_dir():
        raise TableError(f"{root}: no such directory")
    dirs = sorted({p.parent for p in root.rglob("config.yaml") if ".hydra" not in p.parts})
    return [load_run(d) for d in dirs if not _samples_only(d)]


# top-level keys in which the runs pooled into one row may differ: they cannot change records
# (out, jobs, fresh, checkpoint_every) or they tell distinct sessions apart (seed, session,
# sessions; a session counted twice is refused by _check_pool). Every other key, nested ones
# included, must be equal.
POOL_FREE_KEYS = (*IGNORED_FOR_RESUME, "seed", "session", "sessions")


def config_difference(a: dict, b: dict) -> tuple[str, object, object] | None:
    """The first key (dotted, sorted) in which two run configs differ in a way that can change
    records, with both values (a missing key: ``"absent"``); None when they may be pooled. A
    key added to the config after some runs were made (rundir.key_defaults: new keys, and the
    scenario, tutor and algorithm targets an older config's names stood for) and missing from
    one config equals its default there."""
    found = differences(a, b, POOL_FREE_KEYS)
    if not found:
        return None
    key, va, vb = found[0]
    show = lambda v: "absent" if v is MISSING else _short(v)  # noqa: E731
    return key, show(va), show(vb)


def check_one_config(label: str, runs: list[Run]) -> None:
    """Runs pooled into one row (of a table or a figure) must be of one config."""
    for run in runs[1:]:
        diff = config_difference(runs[0].config, run.config)
        if diff is not None:
            key, va, vb = diff
            raise TableError(
                f"row {label}: runs {runs[0].path}/ and {run.path}/ differ in {key} ({va} vs "
                f"{vb}): pool only runs of one config (put the others under another --runs)"
            )


def greedy_errors(runs: list[Run]) -> pd.DataFrame:
    """||x_k - x*|| of every session's greedy rollout (``greedy.csv``): one column per
    (run path, session), indexed by step k."""
    cols = {}
    for r in runs:
        g = read_trajectories(r, "greedy.csv", ["error"])
        for session, traj in g.groupby("session"):
            cols[(str(r.path), session)] = traj.set_index("k")["error"]
    return pd.DataFrame(cols)


# --- Chapter 6: runs of the epidemic's Monte Carlo (samples.csv, daily.csv) -----------------

SAMPLE_METRICS = ["total_cases", "total_deaths", "max_hospitalized", "days_over_capacity",
                  "regions_over_capacity", "economic_cost_meur"]  # fmt: skip


@dataclass
class SampleRun:
    """A run of ``env=epidemic``: its config, one row per sample, the per-day sums."""

    path: Path
    config: dict
    samples: pd.DataFrame
    daily: pd.DataFrame | None


def find_sample_runs(root: Path) -> list[SampleRun]:
    """Every finished run under ``root`` that holds ``samples.csv`` (or its .gz)."""
    root = Path(root)
    if not root.is_dir():
        raise TableError(f"{root}: no such directory")
    runs = []
    for cfg in sorted(root.rglob("config.yaml")):
        path = cfg.parent
        file = path / "samples.csv"
        if not file.exists() and (path / "samples.csv.gz").exists():
            file = path / "samples.csv.gz"
        if not file.exists():
            continue
        samples = _read_csv(file, ["session", "sample", *SAMPLE_METRICS])
        _check_cells(file, samples)
        daily = None  # the per-day sums (figures); a packed run may keep only samples.csv
        for name in ("daily.csv", "daily.csv.gz"):
            if (path / name).exists():
                daily = _read_csv(path / name, ["session", "day", "region", "count"])
                break
        runs.append(SampleRun(path, load_config(cfg), samples, daily))
    return runs


def daily_stats(run: SampleRun, shares=("I", "Q", "ICU", "R", "D")) -> pd.DataFrame:
    """Mean and std over all of a run's samples of each share, per day and region, pooled
    from its sessions' sums (``daily.csv``): columns day, region, then ``<share>_mean`` and
    ``<share>_std`` (population std)."""
    if run.daily is None:
        raise TableError(f"{run.path}: no daily.csv (a packed run keeps only samples.csv)")
    cols = [f"{k}_{w}" for k in shares for w in ("sum", "sumsq")]
    missing = [c for c in cols if c not in run.daily.columns]
    if missing:
        raise TableError(f"{run.path}/daily.csv: no column {missing[0]}")
    g = run.daily.groupby(["day", "region"], sort=True)[["count", *cols]].sum().reset_index()
    out = g[["day", "region"]].copy()
    for k in shares:
        mean = g[f"{k}_sum"] / g["count"]
        out[f"{k}_mean"] = mean
        out[f"{k}_std"] = np.sqrt(np.maximum(g[f"{k}_sumsq"] / g["count"] - mean**2, 0.0))
    return out
