"""Tables 5.1-5.4 from run directories: one row per algorithm and omega, Welch vs the baseline.

Everything is computed from the results files of each run (``config.yaml``, ``episodes.csv``
or ``episodes.csv.gz``, ``control.csv``), so a table can always be rebuilt without training.
"""

from __future__ import annotations

import gzip
import math
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from ctrl_bench import metrics, stats
from ctrl_bench.rundir import IGNORED_FOR_RESUME, NEW_KEY_DEFAULTS

ALPHA = 0.05  # significance level of the bold marks


class TableError(ValueError):
    """Missing, unreadable or inconsistent results; the message names the file, on one line."""

    def __init__(self, message: object = ""):
        # one line whatever it quotes (a YAML or pandas error spans several)
        super().__init__(" ".join(str(message).split()))


@dataclass(frozen=True)
class TableSpec:
    title: str
    kind: str  # a key of METRICS
    env: str
    reward: str | None  # the pendulum's reward variant; None where the env has one reward
    algos: tuple[str, ...]
    baseline: str = "ql"


TABLES = {
    "5.1": TableSpec(
        "Learning metrics, inverted pendulum, reward (3.8)",
        "learning",
        "pendulum",
        "prize",
        ("ql", "ctql", "pctql", "tutor", "random"),
    ),
    "5.2": TableSpec(
        "Learning metrics, inverted pendulum, reward (3.9)",
        "learning",
        "pendulum",
        "gym",
        ("ql", "pctql", "tutor", "random"),
    ),
    "5.3": TableSpec(
        "Control metrics, inverted pendulum, reward (3.8)",
        "control",
        "pendulum",
        "prize",
        ("ql", "ctql", "pctql", "tutor", "random"),
    ),
    "5.4": TableSpec(
        "Control metrics, inverted pendulum, reward (3.9)",
        "control",
        "pendulum",
        "gym",
        ("ql", "pctql", "tutor", "random"),
    ),
    "5.5": TableSpec(
        "Learning metrics, inverted pendulum, DQN and CT-DQN, reward (3.9)",
        "learning_deep",
        "pendulum",
        "gym",
        ("dqn", "ctdqn"),
        baseline="dqn",
    ),
    "5.6": TableSpec(
        "Control metrics, inverted pendulum, DQN and CT-DQN, reward (3.9)",
        "control_deep",
        "pendulum",
        "gym",
        ("dqn", "ctdqn"),
        baseline="dqn",
    ),
    "5.7": TableSpec(
        "Learning metrics, lunar lander, DQN and CT-DQN",
        "learning_deep",
        "lunar",
        None,
        ("dqn", "ctdqn"),
        baseline="dqn",
    ),
    "5.8": TableSpec(
        "Control metrics, lunar lander, DQN and CT-DQN",
        "control_deep",
        "lunar",
        None,
        ("dqn", "ctdqn"),
        baseline="dqn",
    ),
    "5.9": TableSpec(
        "Learning metrics, car racing, DQN and CT-DQN",
        "learning_car",
        "carracing",
        None,
        ("dqn", "ctdqn"),
        baseline="dqn",
    ),
    "5.10": TableSpec(
        "Control metrics, car racing, DQN and CT-DQN",
        "control_car",
        "carracing",
        None,
        ("dqn", "ctdqn"),
        baseline="dqn",
    ),
}

# (column, header, decimals)
METRICS = {
    "learning": [("E_t", "E_t", 0), ("J_avg", "J_avg", 0), ("J_avg_t", "J_avg,t", 0)],
    "control": [
        ("k_s", "k_s", 0),
        ("e_s_over_xmax", "e_s/x_max (%)", 1),
        ("J_greedy", "J^pi_g", 0),
    ],
    "learning_deep": [("E_t", "E_t", 0), ("J_avg", "J_avg", 1), ("J_avg_t", "J_avg,t", 1)],
    "control_deep": [("k_s", "k_s", 0), ("e_s", "e_s", 2), ("J_greedy", "J^pi_g", 1)],
    # car racing has no goal condition (3.3.3): E_t, J_avg,t, k_s and e_s do not exist
    "learning_car": [("J_avg", "J_avg", 1)],
    # J^pi_g: each session's mean over the evaluation tracks, then across sessions; per track:
    # every (session, track) return pooled, the spread a reader of Table 5.10 sees
    "control_car": [("J_greedy", "J^pi_g", 1), ("J_greedy_tracks", "J^pi_g per track", 1)],
}
POOLED = ("J_greedy_tracks",)  # metrics whose cells hold several values per session
LABELS = {
    "ql": "QL",
    "ctql": "CTQL",
    "pctql": "pCTQL",
    "tutor": "Tutor alone",
    "random": "Random",
    "mpql": "mpQL",
    "dqn": "DQN",
    "ctdqn": "CT-DQN",
}
ORDER = {"ql": 0, "ctql": 1, "pctql": 2, "tutor": 3, "random": 4, "mpql": 5, "dqn": 6, "ctdqn": 7}
OMEGA_ALGOS = ("pctql", "ctdqn")  # rows that differ by omega


# --- loading -----------------------------------------------------------------------------------


@dataclass
class Run:
    path: Path
    config: dict
    episodes: pd.DataFrame
    control: pd.DataFrame
    tracks: pd.DataFrame | None = None  # car racing: the greedy returns per evaluation track


# cells that may be empty, meaning "does not exist" (the goal was never held, no goal condition);
# infinity is legitimate nowhere
NULLABLE = {
    "episodes": ("settling_time",),  # herding: empty where the target never reached G
    "control": ("k_s", "e_s", "J_greedy"),
    "tracks": (),
}
# greedy.csv, first_episode.csv: a rollout that ended early leaves the state cells after its
# last step empty (herding, the lander); its session and step k are always there
TRAJECTORY_KEYS = ("session", "k")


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


def _is_number(v) -> bool:
    if not isinstance(v, int | float) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an int beyond any float
        return False


def _get(config: dict, dotted: str, default=_MISSING):
    node = config
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return default
        node = node[part]
    return node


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
    if (omega is not None or config["algo"]["name"] in OMEGA_ALGOS) and not _is_number(omega):
        raise TableError(f"{cfg_path}: omega is {_short(omega)}, not a number")
    x_max = config["env"].get("x_max")
    if x_max is not None and not (_is_number(x_max) and x_max > 0):
        raise TableError(f"{cfg_path}: env.x_max is {_short(x_max)}, not a positive number")
    return config


def config_value(run: Run, dotted: str, whole: bool = False):
    """A number the tables or figures read from a run's config (its path named if unusable)."""
    v = _get(run.config, dotted)
    ok = _is_number(v) and (not whole or float(v).is_integer())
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
    episodes = _read_csv(ep_path, ["session", "episode", "return", "goal"])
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
    control = _read_csv(ctrl_path, ["session", "k_s", "e_s", "J_greedy"])
    _check_cells(ctrl_path, control, nullable=NULLABLE["control"])
    _check_grid(ctrl_path, control, sessions, None, None, f"{terms}, one per session")
    tracks = None
    tracks_path = path / "tracks.csv"
    if config["env"]["name"] == "carracing" or tracks_path.exists():
        tracks_path = _results_file(path, "tracks.csv", "the greedy returns per evaluation track")
        tracks = _read_csv(tracks_path, ["session", "track", "return"])
        _check_cells(tracks_path, tracks, nullable=NULLABLE["tracks"])
        _check_grid(
            tracks_path,
            tracks,
            sessions,
            "track",
            _get(config, "env.eval_tracks", None),
            _config_terms(config, "env.eval_tracks"),
        )
    return Run(path, config, episodes, control, tracks)


def read_trajectories(run: Run, name: str, columns: list[str]) -> pd.DataFrame:
    """``greedy.csv`` or ``first_episode.csv`` (or its .gz) of a run: one rollout of steps
    0..N per session the run holds, N its config's ``steps``."""
    path = _results_file(run.path, name, f"the {name.split('.')[0].replace('_', ' ')} rollouts")
    df = _read_csv(path, ["session", "k", *columns])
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


def find_runs(root: Path) -> list[Run]:
    root = Path(root)
    if not root.is_dir():
        raise TableError(f"{root}: no such directory")
    dirs = sorted({p.parent for p in root.rglob("config.yaml") if ".hydra" not in p.parts})
    return [load_run(d) for d in dirs]


def row_key(config: dict) -> tuple[str, float | None]:
    algo = config["algo"]["name"]
    return algo, (float(config["omega"]) if algo in OMEGA_ALGOS else None)


def row_label(key: tuple[str, float | None]) -> str:
    algo, omega = key
    return LABELS.get(algo, algo) + (f" (ω = {omega:g})" if omega is not None else "")


# top-level keys in which the runs pooled into one row may differ: they cannot change records
# (out, jobs, fresh, checkpoint_every) or they tell distinct sessions apart (seed, session,
# sessions; a session counted twice is refused by _check_pool). Every other key, nested ones
# included, must be equal.
POOL_FREE_KEYS = (*IGNORED_FOR_RESUME, "seed", "session", "sessions")


def _flat(config: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in config.items():
        if isinstance(value, dict) and value:
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return type(a) is type(b) and a == b or _is_number(a) and _is_number(b) and a == b


def config_difference(a: dict, b: dict) -> tuple[str, object, object] | None:
    """The first key (dotted, sorted) in which two run configs differ in a way that can change
    records, with both values (a missing key: ``"absent"``); None when they may be pooled. A
    key added to the config after some runs were made (rundir.NEW_KEY_DEFAULTS) and missing
    from one config equals its default there."""
    fa, fb = _flat(a), _flat(b)
    for key in sorted(set(fa) | set(fb)):
        if key in POOL_FREE_KEYS:
            continue
        va, vb = fa.get(key, _MISSING), fb.get(key, _MISSING)
        default = NEW_KEY_DEFAULTS.get(key, _MISSING)
        ca = default if va is _MISSING else va
        cb = default if vb is _MISSING else vb
        if ca is _MISSING or cb is _MISSING or not _same(ca, cb):
            show = lambda v: "absent" if v is _MISSING else _short(v)  # noqa: E731
            return key, show(va), show(vb)
    return None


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


def session_metrics(run: Run) -> pd.DataFrame:
    """Learning and control metrics of every session of one run."""
    x_max = float(run.config["env"].get("x_max", 1.0))
    rows = []
    ctrl = run.control.set_index("session")
    for session, ep in run.episodes.sort_values(["session", "episode"]).groupby("session"):
        row = {"session": int(session), **metrics.learning_metrics(ep["return"], ep["goal"])}
        if session in ctrl.index:
            c = ctrl.loc[session]
            e_s = c["e_s"]
            row.update(
                k_s=c["k_s"],
                e_s=e_s,
                e_s_over_xmax=100.0 * e_s / x_max if pd.notna(e_s) else None,
                J_greedy=c["J_greedy"],
            )
        if run.tracks is not None:
            row["J_greedy_tracks"] = run.tracks.loc[run.tracks["session"] == session, "return"]
            row["J_greedy_tracks"] = row["J_greedy_tracks"].to_numpy(dtype=float)
        rows.append(row)
    return pd.DataFrame(rows)


def collect(spec: TableSpec, runs: list[Run]) -> dict:
    """Per-row session metrics of the runs that belong to a table, keyed by row."""
    groups: dict = {}
    for run in runs:
        env = run.config["env"]
        if env.get("name") != spec.env or (spec.reward and env.get("reward") != spec.reward):
            continue
        key = row_key(run.config)
        if key[0] not in spec.algos:
            continue
        groups.setdefault(key, []).append(run)
    out = {}
    for k, rs in sorted(groups.items(), key=lambda kv: (ORDER.get(kv[0][0], 9), kv[0][1] or 0)):
        check_one_config(row_label(k), rs)
        frames = []
        for run in rs:
            df = session_metrics(run)
            df["run"] = str(run.path)
            df["seed"] = run.config.get("seed")
            df["episodes"] = run.config.get("episodes")
            df["steps"] = run.config.get("steps")
            frames.append(df)
        df = pd.concat(frames, ignore_index=True)
        _check_pool(row_label(k), df)
        out[k] = df
    return out


def _check_pool(label: str, df: pd.DataFrame) -> None:
    """Sessions pooled into one row must be distinct and of one scale."""
    dup = df[df.duplicated(["seed", "session"], keep=False)]
    if len(dup):
        first = dup.iloc[0]
        runs = sorted(dup[dup["session"] == first["session"]]["run"])
        raise TableError(
            f"row {label}: session {first['session']} (seed {first['seed']}) appears twice, in "
            f"{runs[0]} and {runs[1]}"
        )
    if df[["episodes", "steps"]].drop_duplicates().shape[0] > 1:
        runs = df.drop_duplicates(["episodes", "steps"])["run"].tolist()
        raise TableError(f"row {label}: runs of different E or N pooled: {runs[0]} and {runs[1]}")


# --- the table ---------------------------------------------------------------------------------


def paper_values() -> pd.DataFrame:
    """The thesis's printed values of Tables 5.1-5.4 (our transcription)."""
    with resources.files("ctrl_bench").joinpath("data/thesis_tables.csv").open() as f:
        return pd.read_csv(f, dtype={"table": str})


def build(table: str, root: Path) -> pd.DataFrame:
    """A tidy table: one line per (row, metric) with mean, std, n, p-value and thesis values."""
    spec = TABLES[table]
    groups = collect(spec, find_runs(root))
    if not groups:
        raise TableError(
            f"{root}: no runs for Table {table} (env={spec.env}, env.reward={spec.reward}, "
            f"algo in {', '.join(spec.algos)})"
        )
    base = groups.get((spec.baseline, None))
    paper = paper_values()
    paper = paper[paper["table"] == table]
    lines = []
    for key, df in groups.items():
        algo, omega = key
        for col, _header, _dec in METRICS[spec.kind]:
            values = _values(df, col)
            mean, std, n = stats.mean_std(values)
            p = None
            if base is not None and key != (spec.baseline, None) and col in base:
                p = stats.welch_p(values, _values(base, col))
            pap = paper[(paper["algorithm"] == LABELS.get(algo, algo)) & (paper["metric"] == col)]
            if omega is None:
                pap = pap[pap["omega"].isna()]
            else:
                pap = pap[np.isclose(pap["omega"].fillna(-1), omega)]
            lines.append(
                {
                    "row": row_label(key),
                    "algorithm": algo,
                    "omega": omega,
                    "metric": col,
                    "n": n,
                    "sessions": len(df),
                    "mean": mean,
                    "std": std,
                    "p_value": p,
                    "significant": p is not None and p < ALPHA,
                    "thesis_printed": bool(len(pap)),
                    "thesis_mean": pap["mean"].iloc[0] if len(pap) else None,
                    "thesis_std": pap["std"].iloc[0] if len(pap) else None,
                    "thesis_bold": bool(pap["bold"].iloc[0]) if len(pap) else False,
                }
            )
    return pd.DataFrame(lines)


def _values(df: pd.DataFrame, col: str):
    """A metric's values in a row: one per session, or all of them for a pooled metric."""
    if col in POOLED:
        return np.concatenate(list(df[col])) if col in df and len(df) else np.array([])
    return df.get(col, [])


def _cell(mean, std, n, sessions, dec, bold, fmt) -> str:
    if mean is None or (isinstance(mean, float) and np.isnan(mean)):
        return "N.A."
    text = f"{mean:.{dec}f}" if std is None or pd.isna(std) else f"{mean:.{dec}f} ± {std:.{dec}f}"
    if n < sessions:
        text += f" ({n}/{sessions})"
    if fmt == "tex":
        text = text.replace("±", r"$\pm$")
        return rf"\textbf{{{text}}}" if bold else text
    return f"**{text}**" if bold else text


def render(table: str, root: Path, fmt: str = "md", paper: bool = False) -> str:
    if table == "mpql":
        return render_mpql(Path(root), fmt)
    if table == "herding":
        return render_herding(Path(root), fmt)
    spec = TABLES[table]
    tidy = build(table, Path(root))
    if fmt == "csv":
        return tidy.to_csv(index=False, float_format="%.6g")
    uneven = tidy["sessions"].nunique() > 1  # rows with different S: show each row's S
    header = ["Algorithm", "S"] if uneven else ["Algorithm"]
    for _col, head, _dec in METRICS[spec.kind]:
        header.append(head)
        if paper:
            header.append(f"{head} (thesis)")
    rows = []
    for label, g in tidy.groupby("row", sort=False):
        cells = [label, str(int(g["sessions"].iloc[0]))] if uneven else [label]
        for col, _head, dec in METRICS[spec.kind]:
            r = g[g["metric"] == col].iloc[0]
            cells.append(
                _cell(r["mean"], r["std"], r["n"], r["sessions"], dec, r["significant"], fmt)
            )
            if paper:
                if pd.notna(r["thesis_mean"]):
                    cells.append(
                        _cell(r["thesis_mean"], r["thesis_std"], 1, 1, dec, r["thesis_bold"], fmt)
                    )
                else:  # printed as N.A., or not in the thesis
                    cells.append("N.A." if r["thesis_printed"] else "")
        rows.append(cells)
    lo, hi = int(tidy["sessions"].min()), int(tidy["sessions"].max())
    n_sessions = f"{lo}-{hi}, per row in column S" if uneven else str(hi)
    caption = (
        f"Table {table}: {spec.title}. Mean ± std across sessions (S = {n_sessions}); bold: "
        f"Welch's t-test against {LABELS[spec.baseline]} gives p < {ALPHA}; (n/S): sessions "
        "where the metric exists."
    )
    if any(col in POOLED for col, _h, _d in METRICS[spec.kind]):
        caption += (
            " Per track: the greedy returns on every evaluation track of every session pooled, "
            "Welch's test on those."
        )
    if fmt == "tex":
        cols = "l" + "c" * (len(header) - 1)
        body = "\n".join(" & ".join(r) + r" \\" for r in rows)
        head = " & ".join(header) + r" \\"
        return (
            f"% {caption}\n\\begin{{tabular}}{{{cols}}}\n\\hline\n{head}\n\\hline\n{body}\n"
            "\\hline\n\\end{tabular}\n"
        )
    out = [f"| {' | '.join(header)} |", "|" + "|".join(["---"] * len(header)) + "|"]
    out += [f"| {' | '.join(r)} |" for r in rows]
    return "\n".join(out) + f"\n\n{caption}\n"


# --- Section 4.3.1: the two claims of minimal-performance Q-learning --------------------------


def mpql_sessions(root: Path) -> pd.DataFrame:
    """Per mpQL session: when exploration stopped, and when the greedy rollout entered G."""
    from ctrl_bench.plots import _greedy_errors

    runs = [r for r in find_runs(Path(root)) if r.config["algo"]["name"] == "mpql"]
    if not runs:
        raise TableError(f"{root}: no mpql runs")
    check_one_config(LABELS["mpql"], runs)  # their sessions are pooled into one table
    rows = []
    for run in runs:
        if "explore_share" not in run.episodes:
            raise TableError(f"{run.path}: episodes have no explore_share column")
        d_bar = float(config_value(run, "algo.d_bar"))
        k_s = int(config_value(run, "algo.k_s", whole=True))
        errors = _greedy_errors([run])
        for session, ep in run.episodes.sort_values("episode").groupby("session"):
            share = ep["explore_share"].to_numpy()
            exploring = np.flatnonzero(share > 0)
            err = errors[(str(run.path), session)].to_numpy()
            inside = err < d_bar
            k_enter = int(np.argmax(inside)) if inside.any() else None
            k_stay = metrics.settling_step(err, d_bar)
            rows.append(
                {
                    "run": str(run.path),
                    "session": int(session),
                    "last_exploring_episode": int(ep["episode"].iloc[exploring[-1]])
                    if exploring.size
                    else 0,
                    "explore_share_last": float(share[-1]),
                    "k_enter": k_enter,
                    "k_stay": k_stay,
                    "e_s_after": metrics.steady_state_error(err, k_stay),
                    "d_bar": d_bar,
                    "k_s": k_s,
                    "claim1": bool(share[-1] == 0.0),
                    "claim2": k_stay is not None and k_stay <= k_s,
                }
            )
    return pd.DataFrame(rows)


def render_mpql(root: Path, fmt: str = "md") -> str:
    df = mpql_sessions(root)
    if fmt == "csv":
        return df.to_csv(index=False, float_format="%.6g")
    na = lambda v: "N.A." if v is None or pd.isna(v) else f"{v:.0f}"  # noqa: E731
    lines = [
        "| session | last exploring episode | exploratory share, last episode | "
        "greedy: first k in G | greedy: in G from k | e_s from there |",
        "|---|---|---|---|---|---|",
    ]
    for _, r in df.iterrows():
        e_s = "N.A." if pd.isna(r["e_s_after"]) else f"{r['e_s_after']:.3f}"
        lines.append(
            f"| {r['session']} | {r['last_exploring_episode']} "
            f"| {100 * r['explore_share_last']:.1f}% | {na(r['k_enter'])} | {na(r['k_stay'])} "
            f"| {e_s} |"
        )
    n = len(df)
    c1, c2 = int(df["claim1"].sum()), int(df["claim2"].sum())
    d_bar, k_s = df["d_bar"].iloc[0], df["k_s"].iloc[0]
    lines += [
        "",
        f"Claim 1 (exploration falls to zero in every session): {c1}/{n} sessions explore on "
        "no step of their last episode"
        + (
            f"; exploration stopped by episode {df['last_exploring_episode'].max()}." if c1 else "."
        ),
        f"Claim 2 (every trained greedy controller is within d_bar = {d_bar:g} of the goal "
        f"before k_s = {k_s}, and stays): {c2}/{n} sessions"
        + (f"; the latest enters for good at k = {df['k_stay'].max():.0f}." if c2 == n else "."),
    ]
    return "\n".join(lines) + "\n"


# --- Section 5.4.1: the four claims of the herding study ---------------------------------------


def _herding_runs(root: Path, algo: str) -> list[Run]:
    runs = [
        r
        for r in find_runs(Path(root))
        if r.config["env"].get("name") == "herding" and r.config["algo"]["name"] == algo
    ]
    for r in runs:  # the claims name each run's E
        config_value(r, "episodes", whole=True)
    return runs


def _reached(run: Run) -> tuple[int, int, list[float]]:
    """Sessions whose greedy rollout brought the target into G and kept it, and their times."""
    dt = float(config_value(run, "env.dt"))
    k_s = run.control["k_s"]
    times = [float(k) * dt for k in k_s if pd.notna(k)]
    return len(times), len(k_s), times


def render_herding(root: Path, fmt: str = "md") -> str:
    """The thesis's four herding claims against our runs (one run per algo under ``root``)."""
    rows = []

    def fmt_times(ts):
        return ", ".join(f"{t:.1f}" for t in ts) if ts else "-"

    for algo, claim in (
        ("tutor", "the tutor alone fails to bring the target into the goal region"),
        ("ql", "QL's greedy policy still fails after training"),
    ):
        runs = _herding_runs(root, algo)
        if not runs:
            rows.append((claim, "no run", ""))
            continue
        run = min(runs, key=lambda r: r.config["episodes"])
        n, s, ts = _reached(run)
        rows.append(
            (
                claim,
                f"{n}/{s} sessions reach the goal (E = {run.config['episodes']})",
                f"settling time (s): {fmt_times(ts)}",
            )
        )
    runs = _herding_runs(root, "ctql")
    if runs:
        run = min(runs, key=lambda r: r.config["episodes"])
        ep = run.episodes[run.episodes["episode"] == 1]
        first = ep["settling_time"].dropna().tolist() if "settling_time" in ep else []
        rows.append(
            (
                "CTQL succeeds from its first episode",
                f"{int(ep['goal'].sum())}/{len(ep)} sessions reach the goal in episode 1",
                f"settling time (s): {fmt_times(first)}",
            )
        )
        n, s, ts = _reached(run)
        rows.append(
            (
                f"after {run.config['episodes']} episodes CTQL needs < 10 s (thesis: vs "
                "about 68 s in its first episode)",
                f"{n}/{s} greedy rollouts reach the goal; "
                f"{sum(t < 10 for t in ts)}/{s} in under 10 s",
                f"settling time (s): {fmt_times(ts)}",
            )
        )
    else:
        rows.append(("CTQL", "no run", ""))
    if fmt == "csv":
        return pd.DataFrame(rows, columns=["claim", "ours", "detail"]).to_csv(index=False)
    out = ["| thesis's claim | what we measured | detail |", "|---|---|---|"]
    out += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(out) + "\n"
