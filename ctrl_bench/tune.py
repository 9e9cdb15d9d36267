"""``ctrl-bench tune``: hyperparameter search with Optuna, its trials ordinary run folders.

A space file (``conf/tune/*.yaml``) maps config keys to distributions::

    omega: {type: float, low: 0.0, high: 0.5}
    algo.learning_rate: {type: float, low: 1.0e-5, high: 1.0e-2, log: true}
    algo.batch_size: {type: categorical, choices: [32, 64, 128]}
    algo.n_layers: {type: int, low: 1, high: 4, step: 1}

Each trial is the config ``ctrl-bench run`` composes from the command line's overrides plus the
trial's sampled ``key=value`` overrides. Its S sessions run one after another, each into its
own run folder ``<study folder>/trial_NNNN/session_KKKK`` (what ``ctrl-bench run OVERRIDES
session=K out=...`` writes: the session's seed is the one it has in the full run), so that
``ctrl-bench table study``, ``plot`` and ``report`` read a trial as they read any run whose
sessions were spread over workers. The objective is the number the study table shows for the
trial's row: the mean over its sessions of the metric (``J_avg`` by default), each session's
value read back from the run folder's own records. After each session the running mean is
reported to Optuna; the pruner (median or Hyperband) may stop the trial between sessions, so
pruning saves whole sessions (the runner offers no per-episode return hook to prune inside one).

The study lives in an Optuna RDB storage: SQLite by default (``<study folder>/<study>.db``,
the study folder ``runs/tune/<study>``), any SQLAlchemy URL otherwise. ``--study NAME``
resumes a study; several processes on one storage share it, each asking the storage for its
own trials; a trial's heartbeat lets any later process fail a trial whose process died and
queue it again (its retry resumes the same trial folder, its finished sessions kept).
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import json
import math
import re
import shlex
import signal
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
DEFAULT_ROOT = Path("runs") / "tune"  # the study folder: DEFAULT_ROOT / NAME without --out
SETTINGS_ATTR = "ctrl_bench_tune"  # the study's user attribute holding what its trials run
# the metrics of a run's sessions (ctrl_bench.tables.session_metrics) and which way is better
METRICS = {
    "J_avg": "maximize",
    "J_avg_t": "maximize",
    "E_t": "minimize",
    "J_greedy": "maximize",
    "k_s": "minimize",
    "e_s": "minimize",
}
TYPES = ("float", "int", "categorical")
FIELDS = {
    "float": ("type", "low", "high", "log", "step"),
    "int": ("type", "low", "high", "log", "step"),
    "categorical": ("type", "choices"),
}
PRUNERS = ("median", "hyperband", "none")
# overrides a trial sets itself, or that --sessions sets
RESERVED = ("out", "session", "fresh")


class TuneError(Exception):
    """Bad input: one line on stderr, exit code 2, before any trial starts."""


# --- the space file ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Param:
    """One key's distribution."""

    key: str
    type: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    step: float | None = None
    choices: tuple = field(default_factory=tuple)

    def as_dict(self) -> dict:
        if self.type == "categorical":
            return {"type": self.type, "choices": list(self.choices)}
        out = {"type": self.type, "low": self.low, "high": self.high, "log": self.log}
        if self.step is not None:
            out["step"] = self.step
        return out

    def suggest(self, trial):
        if self.type == "categorical":
            return trial.suggest_categorical(self.key, list(self.choices))
        if self.type == "int":
            return trial.suggest_int(
                self.key, self.low, self.high, step=self.step or 1, log=self.log
            )
        return trial.suggest_float(self.key, self.low, self.high, step=self.step, log=self.log)

    def extremes(self) -> list:
        """The values validation composes: both bounds, or every choice."""
        return list(self.choices) if self.type == "categorical" else [self.low, self.high]

    def text(self) -> str:
        if self.type == "categorical":
            return "one of " + ", ".join(_value_text(c) for c in self.choices)
        extra = (", log" if self.log else "") + (f", step {self.step}" if self.step else "")
        return f"{self.type} in [{self.low}, {self.high}]{extra}"


def _number(path, key: str, name: str, value, whole: bool):
    if isinstance(value, str):  # YAML reads 1e-5 (no dot) as a string
        with contextlib.suppress(ValueError):
            value = float(value)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise TuneError(f"{path}: {key}.{name} is {value!r}, not a number")
    if whole:
        if float(value) != int(value):
            raise TuneError(f"{path}: {key}.{name} is {value}: type int needs whole numbers")
        return int(value)
    return float(value)


def parse_space(raw, path="space") -> dict[str, Param]:
    """The space file's mapping, checked: key -> :class:`Param`.

    :raises TuneError: not a mapping, an unknown type or field, low > high, log with
        low <= 0, a step that is not positive (or with log), no choices
    """
    if not isinstance(raw, dict) or not raw:
        raise TuneError(
            f"{path}: a space file maps config keys to distributions "
            "(omega: {type: float, low: 0.0, high: 0.5}); got "
            f"{type(raw).__name__ if raw is not None else 'nothing'}"
        )
    space = {}
    for key, d in raw.items():
        key = str(key)
        if not re.fullmatch(r"[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*", key):
            raise TuneError(f"{path}: {key!r} is not a config key (a.b.c)")
        if not isinstance(d, dict):
            raise TuneError(f"{path}: {key} must map to {{type: ..., ...}}, not {d!r}")
        kind = d.get("type")
        if kind not in TYPES:
            raise TuneError(f"{path}: {key}: type {kind!r} is not one of {', '.join(TYPES)}")
        unknown = sorted(set(d) - set(FIELDS[kind]))
        if unknown:
            raise TuneError(
                f"{path}: {key}: {unknown[0]} is not a field of type {kind} "
                f"(fields: {', '.join(FIELDS[kind])})"
            )
        if kind == "categorical":
            choices = d.get("choices")
            if not isinstance(choices, list) or not choices:
                raise TuneError(f"{path}: {key}: choices must be a non-empty list")
            for c in choices:
                if c is not None and not isinstance(c, bool | int | float | str):
                    raise TuneError(f"{path}: {key}: choice {c!r} is not a single value")
            if len({json.dumps(c) for c in choices}) < len(choices):
                raise TuneError(f"{path}: {key}: choices repeat a value")
            space[key] = Param(key, kind, choices=tuple(choices))
            continue
        for name in ("low", "high"):
            if name not in d:
                raise TuneError(f"{path}: {key}: type {kind} needs low and high")
        whole = kind == "int"
        low = _number(path, key, "low", d["low"], whole)
        high = _number(path, key, "high", d["high"], whole)
        log = d.get("log", False)
        if not isinstance(log, bool):
            raise TuneError(f"{path}: {key}: log must be true or false, not {log!r}")
        if low > high:
            raise TuneError(f"{path}: {key}: low {low} > high {high}")
        if log and low <= 0:
            raise TuneError(f"{path}: {key}: log needs low > 0 (low is {low})")
        step = d.get("step")
        if step is not None:
            step = _number(path, key, "step", step, whole)
            if step <= 0:
                raise TuneError(f"{path}: {key}: step must be positive (step is {step})")
            if log and (kind == "float" or step != 1):
                raise TuneError(f"{path}: {key}: log and step do not go together")
        space[key] = Param(key, kind, low, high, log, step)
    return space


def load_space(path: Path) -> dict[str, Param]:
    import yaml

    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise TuneError(f"--space {path}: cannot read it ({getattr(e, 'strerror', e)})") from None
    except yaml.YAMLError as e:
        raise TuneError(f"--space {path}: not YAML ({' '.join(str(e).split())})") from None
    return parse_space(raw, f"--space {path}")


# --- overrides ---------------------------------------------------------------------------------

_HYDRA_WORDS = {"true", "false", "null", "nan", "inf", "-inf", "+inf"}


def _value_text(v) -> str:
    """A value as a Hydra override writes it (and reads it back as this value)."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    s = str(v)
    if re.fullmatch(r"[A-Za-z_][\w.\-/]*", s) and s.lower() not in _HYDRA_WORDS:
        return s
    return "'" + s.replace("\\", "\\\\").replace("'", "\\'") + "'"


def override(key: str, value) -> str:
    return f"{key}={_value_text(value)}"


def _override_key(o: str) -> str:
    return o.split("=", 1)[0].lstrip("+~")


def overrides_line(overrides: list[str]) -> str:
    """One line of ``key=value`` tokens for ``ctrl-bench run``, shell-quoted where needed."""
    return shlex.join(overrides)


def _compose(overrides: list[str]) -> dict:
    """``ctrl_bench.compose``, its refusals as :class:`TuneError`."""
    import ctrl_bench
    from ctrl_bench.checks import ConfigError

    try:
        return ctrl_bench.compose(list(overrides))
    except ConfigError as e:
        raise TuneError(str(e)) from None
    except Exception as e:  # ctrl_bench.cli.UsageError: does not compose or resolve
        if type(e).__name__ != "UsageError":
            raise
        raise TuneError(str(e)) from None


def _get(cfg: dict, key: str):
    node = cfg
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(key)
        node = node[part]
    return node


def _leaf_keys(cfg, prefix="") -> list[str]:
    out = []
    for k, v in cfg.items():
        key = f"{prefix}{k}"
        out += _leaf_keys(v, key + ".") if isinstance(v, dict) else [key]
    return out


def _same(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        try:
            return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0)
        except (TypeError, ValueError):
            return False
    return a == b and type(a) is type(b)


def check_overrides(overrides: list[str]) -> None:
    """The command line's overrides: none that a trial sets itself (a sweep, ``a=1,2``, is
    refused when they are composed)."""
    for o in overrides:
        if "=" not in o and not o.startswith("~"):
            raise TuneError(f"{o}: not an override (KEY=VALUE)")
        key = _override_key(o)
        if key in RESERVED:
            raise TuneError(f"{o}: tune sets {key} itself (its study folder: --out)")
        if key == "sessions":
            raise TuneError(f"{o}: give the sessions per trial as --sessions S")


def check_space(space: dict[str, Param], base: list[str], cfg: dict) -> None:
    """Every key of the space is a value of the composed config, and every bound and choice
    composes and validates as a ``ctrl-bench run`` override."""
    leaves = _leaf_keys(cfg)
    given = {_override_key(o) for o in base}
    for key in space:
        if key in given:
            raise TuneError(f"--space {key}: also set on the command line; set it in one place")
        try:
            current = _get(cfg, key)
        except KeyError:
            near = difflib.get_close_matches(key, leaves, n=3, cutoff=0.6)
            hint = f"; did you mean {' or '.join(near)}?" if near else ""
            raise TuneError(
                f"--space {key}: no such key in the composed config (no part of ctrl-bench "
                f"reads it){hint}"
            ) from None
        if isinstance(current, dict | list):
            what = "a config node" if isinstance(current, dict) else "a list"
            raise TuneError(f"--space {key}: {what}, not a single value to sample")
    # every bound and choice, composed: all lows (and first choices) at once, all highs (and
    # second choices), ...; the keys one by one only to name the one that does not compose
    n = max(len(p.extremes()) for p in space.values())
    for i in range(n):
        combo = {k: p.extremes()[i % len(p.extremes())] for k, p in space.items()}
        try:
            got = _compose([*base, *(override(k, v) for k, v in combo.items())])
        except TuneError:
            got = None
        for key, value in combo.items():
            if got is None:
                try:
                    one = _get(_compose([*base, override(key, value)]), key)
                except TuneError as e:
                    raise TuneError(f"--space {key}={_value_text(value)}: {e}") from None
            else:
                one = _get(got, key)
            if not _same(one, value):
                raise TuneError(
                    f"--space {key}: the override {override(key, value)} composes to {one!r}"
                )
        if got is None:  # each alone composes, together they do not
            text = " ".join(override(k, v) for k, v in combo.items())
            try:
                _compose([*base, *(override(k, v) for k, v in combo.items())])
            except TuneError as e:
                raise TuneError(f"--space {text}: {e}") from None


# --- storage -----------------------------------------------------------------------------------


def default_out(study: str) -> Path:
    return DEFAULT_ROOT / study


def sqlite_url(path: Path) -> str:
    return f"sqlite:///{Path(path).absolute()}"


def shown_url(url: str) -> str:
    """The URL without its password."""
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:
        return re.sub(r"://([^:/@]+):[^@]*@", r"://\1:***@", url)


# what a process that creates a new database's tables while another does may meet: it waits
# and tries again (then the tables are there)
_CREATION_RACE = ("already exists", "UNIQUE constraint failed", "database is locked")


def open_storage(url: str, heartbeat: int | None = 60, retries: int | None = 3):
    """Optuna's RDB storage at ``url`` with the trials' heartbeat (a trial whose process stops
    beating for twice ``heartbeat`` seconds is failed by the next process that asks for a
    trial, and queued again up to ``retries`` times).

    :raises TuneError: the URL does not parse, its driver is missing, or it cannot be opened
    """
    import optuna
    from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback

    kwargs = {}
    if url.startswith("sqlite"):  # processes sharing the file wait for its lock
        kwargs = {"connect_args": {"timeout": 60}}
    last = None
    for _attempt in range(5):  # processes creating one new SQLite file's tables race once
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                beat = {}
                if heartbeat:
                    retry = RetryHeartbeatStaleTrialCallback(max_retry=retries)
                    beat = {
                        "heartbeat_interval": int(heartbeat),
                        "grace_period": 2 * int(heartbeat),
                        "heartbeat_stale_trial_callback": retry,
                    }
                return RDBStorage(url, engine_kwargs=kwargs, **beat)
        except Exception as e:  # sqlalchemy's, a missing driver's, optuna's own
            last = e
            if not any(w in str(e) for w in _CREATION_RACE):
                break
            time.sleep(0.2 * (_attempt + 1))
    msg = " ".join(str(last).split())
    if len(msg) > 200:
        msg = msg[:200] + "..."
    raise TuneError(
        f"--storage {shown_url(url)}: cannot open it ({type(last).__name__}: {msg})"
    ) from None


def _study_exists(storage, name: str) -> bool:
    return any(s.study_name == name for s in storage.get_all_studies())


# --- one invocation's settings -----------------------------------------------------------------


@dataclass
class Settings:
    """What a study's trials run, stored with the study (``SETTINGS_ATTR``)."""

    overrides: list
    space: dict  # key -> Param.as_dict()
    metric: str
    sessions: int
    out: str

    def params(self) -> dict[str, Param]:
        return parse_space(self.space)

    def as_json(self) -> str:
        return json.dumps(
            {
                "overrides": self.overrides,
                "space": self.space,
                "metric": self.metric,
                "sessions": self.sessions,
                "out": self.out,
            },
            sort_keys=True,
        )

    @classmethod
    def from_json(cls, text: str) -> Settings:
        d = json.loads(text)
        return cls(d["overrides"], d["space"], d["metric"], int(d["sessions"]), d["out"])


def _stored(study) -> Settings | None:
    text = study.user_attrs.get(SETTINGS_ATTR)
    return Settings.from_json(text) if text else None


def _locate(ns) -> tuple[str, Path | None]:
    """The storage URL and the study folder the flags name (the folder None: the study's)."""
    out = Path(ns.out) if ns.out is not None else None
    if ns.storage:
        return ns.storage, out
    folder = out if out is not None else default_out(ns.study)
    return sqlite_url(folder / f"{ns.study}.db"), folder


def _load(ns, url: str):
    import optuna

    storage = open_storage(url, None)
    if not _study_exists(storage, ns.study):
        raise TuneError(f"no study {ns.study} in {shown_url(url)}")
    return optuna.load_study(study_name=ns.study, storage=storage)


# --- a trial -----------------------------------------------------------------------------------


class TrialFailed(Exception):
    """A trial that could not give the objective (a sampled value refused, no session with the
    metric): the trial is FAIL and the study goes on."""


def session_value(run_dir: Path, metric: str) -> float | None:
    """The metric of the one session in ``run_dir``, from its own records, as the study table
    reads it (None where the session has none: E_t of a session that never met the goal)."""
    import pandas as pd

    from ctrl_bench import results, tables

    df = tables.session_metrics(results.load_run(Path(run_dir)))
    if metric not in df or not len(df):
        return None
    v = df[metric].iloc[0]
    return None if v is None or pd.isna(v) else float(v)


def trial_folder(trial) -> str:
    """The trial's folder under the study folder: its own, or the one of the trial it retries
    (queued again after its process died or was interrupted), so that the retry resumes it."""
    return trial.user_attrs.get("folder") or f"trial_{trial.number:04d}"


def _run_trial(trial, settings: Settings, space: dict[str, Param]) -> float:
    import optuna

    import ctrl_bench
    from ctrl_bench import run as runner
    from ctrl_bench import stats
    from ctrl_bench.checks import ConfigError, NumericalFault

    folder = trial_folder(trial)
    trial.set_user_attr("folder", folder)
    params = {key: p.suggest(trial) for key, p in space.items()}
    overrides = [*settings.overrides, *(override(k, v) for k, v in params.items())]
    trial.set_user_attr("overrides", overrides)
    root = Path(settings.out) / folder
    try:
        composed = _compose(overrides)
    except TuneError as e:
        trial.set_user_attr("failed", str(e))
        raise TrialFailed(str(e)) from None
    values: list = []
    for k in range(settings.sessions):
        run_dir = root / f"session_{k:04d}"
        job = [*overrides, f"session={k}", override("out", str(run_dir))]
        # what composing ``job`` gives (neither key is read by another): one compose a trial
        cfg = {**composed, "session": k, "out": str(run_dir)}
        try:
            spec = ctrl_bench.build_spec(cfg)
        except ConfigError as e:
            trial.set_user_attr("failed", str(e))
            raise TrialFailed(str(e)) from None
        try:
            _Stop.armed = True
            _Stop.check()
            runner.run(spec, run_dir, cfg, command=["ctrl-bench", "run", *job], quiet=True)
        except NumericalFault as e:
            trial.set_user_attr("failed", f"{run_dir}: {e}")
            raise TrialFailed(f"{run_dir}: {e}") from None
        finally:
            _Stop.armed = False
        values.append(session_value(run_dir, settings.metric))
        trial.set_user_attr("session_values", values)
        mean = stats.mean_std(values)[0]
        if mean is not None:
            trial.report(mean, step=k + 1)  # step: the sessions done
        if k + 1 < settings.sessions and trial.should_prune():
            trial.set_user_attr("pruned_after", k + 1)
            raise optuna.TrialPruned(f"pruned after {k + 1} of {settings.sessions} sessions")
        _Stop.check()
    mean = stats.mean_std(values)[0]
    if mean is None:
        reason = f"no session has {settings.metric}"
        trial.set_user_attr("failed", reason)
        raise TrialFailed(reason)
    return mean


def make_sampler(seed: int | None):
    """Optuna's TPE sampler whose random draws are seeded by (seed, trial number): a study is
    reproducible from its seed, and processes sharing a study never draw the same start-up
    values (one seed for every process would give each the same draws)."""
    import optuna

    class TrialSeededTPE(optuna.samplers.BaseSampler):
        def __init__(self, seed):
            self._seed = seed
            self._by_trial: dict = {}

        def _tpe(self, trial):
            s = self._by_trial.get(trial.number)
            if s is None:
                seed = None if self._seed is None else (self._seed * 1_000_003 + trial.number)
                s = optuna.samplers.TPESampler(seed=None if seed is None else seed % 2**32)
                self._by_trial[trial.number] = s
            return s

        def infer_relative_search_space(self, study, trial):
            return self._tpe(trial).infer_relative_search_space(study, trial)

        def sample_relative(self, study, trial, search_space):
            return self._tpe(trial).sample_relative(study, trial, search_space)

        def sample_independent(self, study, trial, param_name, param_distribution):
            return self._tpe(trial).sample_independent(study, trial, param_name, param_distribution)

        def before_trial(self, study, trial):
            self._tpe(trial).before_trial(study, trial)

        def after_trial(self, study, trial, state, values):
            s = self._by_trial.pop(trial.number, None)
            if s is not None:
                s.after_trial(study, trial, state, values)

    return TrialSeededTPE(seed)


def make_pruner(name: str, sessions: int):
    import optuna

    if name == "none" or sessions < 2:
        return optuna.pruners.NopPruner()
    if name == "hyperband":
        return optuna.pruners.HyperbandPruner(min_resource=1, max_resource=sessions)
    return optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=0)


def _trial_line(study, t, metric: str) -> str:
    params = " ".join(override(k, v) for k, v in t.params.items())
    folder = t.user_attrs.get("folder", "")
    state = t.state.name.lower()
    if t.state.name == "COMPLETE":
        what = f"{metric} {t.value:.4g}"
    elif t.state.name == "PRUNED":
        what = f"pruned after {t.user_attrs.get('pruned_after', '?')} sessions"
    else:
        what = f"{state}: {t.user_attrs.get('failed', 'see the log')}"
    return f"trial {t.number} ({folder}): {what}; {params}"


def work(task: dict) -> int:
    """One worker: open the storage, run ``task['trials']`` trials of the study; returns an
    exit code (0; 130 when interrupted, the interrupted trial queued again; 2 when a trial's
    folder cannot be used)."""
    import optuna

    with warnings.catch_warnings():  # the heartbeat and its retries are "experimental"
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return _work(task)


def _work(task: dict) -> int:
    import optuna
    from optuna.storages import RetryHeartbeatStaleTrialCallback

    from ctrl_bench.checks import NumericalFault  # noqa: F401 - loaded before any trial
    from ctrl_bench.run import Interrupted, RunDirError

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    if task.get("parent") is not None:  # a worker process: ends with its parent
        from ctrl_bench.run.pool import die_with_parent

        die_with_parent(task["parent"])
    settings = Settings.from_json(task["settings"])
    space = settings.params()
    storage = open_storage(task["storage"], task["heartbeat"], task["retries"])
    study = optuna.load_study(
        study_name=task["study"],
        storage=storage,
        sampler=make_sampler(task["seed"]),
        pruner=make_pruner(task["pruner"], settings.sessions),
    )
    current: list = []

    def objective(trial):
        current[:] = [trial]
        return _run_trial(trial, settings, space)

    def said(study, frozen):
        print(_trial_line(study, frozen, settings.metric), flush=True)
        if _Stop.requested:  # a stop that came while Optuna wrote: after this trial
            study.stop()

    _Stop.requested = _Stop.armed = False
    old = {sig: signal.signal(sig, _on_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        study.optimize(objective, n_trials=task["trials"], catch=(TrialFailed,), callbacks=[said])
    except RunDirError as e:  # a trial's folder holds another run, or cannot be written
        print(f"ctrl-bench: error: {e}", file=sys.stderr, flush=True)
        return EXIT_USAGE
    except (KeyboardInterrupt, Interrupted):
        frozen = storage.get_trial(current[0]._trial_id) if current else None
        if frozen is not None and frozen.state.name == "FAIL":  # its copy: a later run's first
            RetryHeartbeatStaleTrialCallback(max_retry=None)(study, frozen)
            print(
                f"ctrl-bench: interrupted: trial {frozen.number} ({trial_folder(frozen)}) is "
                "queued again, its finished sessions saved; rerun to resume it",
                file=sys.stderr,
                flush=True,
            )
        return EXIT_INTERRUPTED
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    if _Stop.requested:
        print("ctrl-bench: interrupted after a finished trial", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    return 0


class _Stop:
    """Ctrl-C and SIGTERM in a worker: while a session trains (``armed``) they interrupt it at
    once, as ``ctrl-bench run``; while Optuna writes to the storage they wait for the next safe
    point (``requested``), so that no write is cut half-way."""

    requested = False
    armed = False

    @classmethod
    def check(cls) -> None:
        if cls.requested:
            raise KeyboardInterrupt


def _on_stop(signum, frame):
    _Stop.requested = True
    if _Stop.armed:
        raise KeyboardInterrupt


def _sigterm(signum, frame):
    raise KeyboardInterrupt


def _work_process(task: dict) -> None:
    sys.exit(work(task))


# --- the command -------------------------------------------------------------------------------


def _positive(flag: str, v) -> None:
    if v is not None and v < 1:
        raise TuneError(f"{flag} {v}: must be 1 or more")


def prepare(ns) -> tuple[str, Settings, object, bool]:
    """Everything a tune invocation checks before its first trial: the storage URL, the
    settings, the storage (opened), whether the study exists."""
    import optuna

    for flag, v in (("--trials", ns.trials), ("--jobs", ns.jobs), ("--sessions", ns.sessions),
                    ("--heartbeat", ns.heartbeat)):  # fmt: skip
        _positive(flag, v)
    if ns.retries is not None and ns.retries < 0:
        raise TuneError(f"--retries {ns.retries}: must be 0 or more")
    if ns.metric is not None and ns.metric not in METRICS:
        raise TuneError(f"--metric {ns.metric}: not a run metric; one of {', '.join(METRICS)}")
    check_overrides(ns.overrides)
    space = load_space(ns.space) if ns.space is not None else None
    url, folder = _locate(ns)
    default_db = ns.storage is None
    db_file = folder / f"{ns.study}.db" if default_db else None
    if space is None and default_db and not db_file.exists():
        raise TuneError(f"no study {ns.study} at {db_file}: --space SPACE.yaml starts one")
    base_probe = None
    if space is not None:  # the space checked before the storage is touched
        base_probe = _base(ns, ns.overrides, ns.sessions)
        _check_base(space, base_probe[0], base_probe[1])
    if default_db:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise TuneError(f"--out {folder}: cannot create it ({e.strerror})") from None
    storage = open_storage(url, ns.heartbeat, ns.retries)
    exists = _study_exists(storage, ns.study)
    stored = _stored(optuna.load_study(study_name=ns.study, storage=storage)) if exists else None
    if stored is None and space is None:
        raise TuneError(f"no study {ns.study} in {shown_url(url)}: --space SPACE.yaml starts one")
    if stored is not None:
        settings = _resume(ns, stored, space)
    else:
        base, _cfg = base_probe
        out = (folder if folder is not None else default_out(ns.study)).absolute()
        settings = Settings(
            overrides=base,
            space={k: p.as_dict() for k, p in space.items()},
            metric=ns.metric or "J_avg",
            sessions=int(_cfg["sessions"]),
            out=str(out),
        )
    direction = ns.direction or METRICS[settings.metric]
    if exists:
        study = optuna.load_study(study_name=ns.study, storage=storage)
        if study.direction.name.lower() != direction:
            raise TuneError(
                f"--direction {direction}: study {ns.study} is to "
                f"{study.direction.name.lower()} {settings.metric}"
            )
    return url, settings, storage, exists


def _base(ns, overrides: list[str], sessions: int | None) -> tuple[list[str], dict]:
    base = list(overrides)
    if sessions is not None:
        base.append(f"sessions={sessions}")
    cfg = _compose(base)
    if sessions is None:
        base.append(f"sessions={cfg['sessions']}")
    return base, cfg


def _check_base(space: dict[str, Param], base: list[str], cfg: dict) -> None:
    import ctrl_bench
    from ctrl_bench.checks import ConfigError

    try:
        spec = ctrl_bench.build_spec(cfg)
    except ConfigError as e:
        raise TuneError(str(e)) from None
    if not spec.scenario.episodic:
        raise TuneError(
            f"env={cfg['env'].get('name')}: its runs keep no per-episode records for a "
            "metric; tune runs episodic envs"
        )
    check_space(space, base, cfg)


def _resume(ns, stored: Settings, space) -> Settings:
    """A study that exists runs what it was started with: flags that say otherwise are refused
    (left out, the study's own are taken)."""
    name = ns.study
    if space is not None:
        given = {k: p.as_dict() for k, p in space.items()}
        if given != stored.space:
            raise TuneError(
                f"--space {ns.space}: study {name} samples another space "
                f"({json.dumps(stored.space, sort_keys=True)}): name another --study"
            )
    if ns.metric is not None and ns.metric != stored.metric:
        raise TuneError(f"--metric {ns.metric}: study {name} is of {stored.metric}")
    if ns.sessions is not None and ns.sessions != stored.sessions:
        raise TuneError(f"--sessions {ns.sessions}: study {name} runs {stored.sessions}")
    if ns.overrides:
        given = [*ns.overrides, f"sessions={stored.sessions}"]
        if sorted(set(given)) != sorted(set(stored.overrides)):
            raise TuneError(
                f"study {name} runs {overrides_line(stored.overrides)}, not "
                f"{overrides_line(given)}: name another --study"
            )
    if ns.out is not None and Path(ns.out).absolute() != Path(stored.out):
        raise TuneError(f"--out {ns.out}: study {name} keeps its trials in {stored.out}")
    return stored


def optimize(ns) -> int:
    import multiprocessing as mp
    import os

    import optuna

    url, settings, storage, exists = prepare(ns)
    direction = ns.direction or METRICS[settings.metric]
    if not exists:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            study = optuna.create_study(
                study_name=ns.study, storage=storage, direction=direction, load_if_exists=True
            )
        if _stored(study) is None:
            study.set_user_attr(SETTINGS_ATTR, settings.as_json())
        elif _stored(study).as_json() != settings.as_json():  # another process started it
            raise TuneError(f"study {ns.study} was started meanwhile with other settings")
    Path(settings.out).mkdir(parents=True, exist_ok=True)
    trials = ns.trials if ns.trials is not None else 20
    jobs = min(ns.jobs or 1, trials)
    print(
        f"tune: study {ns.study} in {shown_url(url)}, {trials} trials of "
        f"{overrides_line(settings.overrides)} in {settings.out}",
        file=sys.stderr,
        flush=True,
    )
    task = {
        "study": ns.study,
        "storage": url,
        "settings": settings.as_json(),
        "seed": ns.seed,
        "pruner": ns.pruner,
        "heartbeat": ns.heartbeat,
        "retries": ns.retries,
        "parent": None,
    }
    shares = [trials // jobs + (i < trials % jobs) for i in range(jobs)]
    if jobs == 1:
        code = work({**task, "trials": trials})
    else:
        ctx = mp.get_context("spawn")
        procs = [
            ctx.Process(target=_work_process, args=({**task, "trials": n, "parent": os.getpid()},))
            for n in shares
        ]
        old = signal.signal(signal.SIGTERM, _sigterm)
        try:
            for p in procs:
                p.start()
            for p in procs:
                p.join()
        except KeyboardInterrupt:
            for p in procs:
                if p.is_alive() and p.pid is not None:
                    os.kill(p.pid, signal.SIGTERM)
            for p in procs:
                p.join()
        finally:
            signal.signal(signal.SIGTERM, old)
        codes = [EXIT_INTERRUPTED if p.exitcode is None else p.exitcode for p in procs]
        code = next((c for c in codes if c), 0)  # a worker's refusal (2) or interruption
    study = optuna.load_study(study_name=ns.study, storage=open_storage(url, None))
    with contextlib.suppress(Exception):
        print(f"tune: {write_report(study, url)}", file=sys.stderr)
    line = best_line(study)
    if line is not None:
        b = study.best_trial
        print(f"best: trial {b.number}, {settings.metric} {b.value:.4g}: {line}", flush=True)
    return code


def best_line(study) -> str | None:
    """The best trial's overrides, as ``ctrl-bench run`` takes them (None: no trial done)."""
    try:
        best = study.best_trial
    except ValueError:
        return None
    stored = _stored(study)
    overrides = best.user_attrs.get("overrides")
    if overrides is None:
        base = stored.overrides if stored else []
        overrides = [*base, *(override(k, v) for k, v in best.params.items())]
    return overrides_line(overrides)


def _existing(ns):
    """The study the flags name, which must exist."""
    url, folder = _locate(ns)
    db = folder / f"{ns.study}.db" if ns.storage is None else None
    if db is not None and not db.exists():
        raise TuneError(f"no study {ns.study} at {db}")
    return url, _load(ns, url)


def cmd_best(ns) -> int:
    _url, study = _existing(ns)
    line = best_line(study)
    if line is None:
        raise TuneError(f"study {ns.study}: no trial is complete yet")
    print(line)
    return 0


def cmd_report(ns) -> int:
    url, study = _existing(ns)
    print(write_report(study, url))
    return 0


# --- the study's page --------------------------------------------------------------------------


def _png(fig) -> str:
    import base64
    import io as _io

    buf = _io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    return f'<img alt="" src="data:image/png;base64,{data}">'


def _figures(study, metric: str) -> list[tuple[str, str]]:
    """(caption, <img>) of the optimisation history, the running means per session, and the
    parameter importances."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import optuna
    from matplotlib.ticker import MaxNLocator

    done = [t for t in study.trials if t.state.name == "COMPLETE"]
    pruned = [t for t in study.trials if t.state.name == "PRUNED" and t.intermediate_values]
    out = []
    if done or pruned:
        fig, ax = plt.subplots(figsize=(7, 3.6))
        ax.plot([t.number for t in done], [t.value for t in done], "o", label="complete")
        if pruned:
            last = [t.intermediate_values[max(t.intermediate_values)] for t in pruned]
            ax.plot([t.number for t in pruned], last, "x", color="grey", label="pruned (last)")
        if done:
            best, xs, ys = None, [], []
            better = max if study.direction.name == "MAXIMIZE" else min
            for t in sorted(done, key=lambda t: t.number):
                best = t.value if best is None else better(best, t.value)
                xs.append(t.number)
                ys.append(best)
            ax.step(xs, ys, where="post", color="C3", label="best so far")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("trial")
        ax.set_ylabel(metric)
        ax.legend(loc="best", fontsize="small")
        out.append((f"Optimisation history: {metric} of each trial", _png(fig)))
    steps = [t for t in study.trials if t.intermediate_values]
    if any(len(t.intermediate_values) > 1 for t in steps):
        fig, ax = plt.subplots(figsize=(7, 3.6))
        for t in steps:
            k = sorted(t.intermediate_values)
            style = "-" if t.state.name == "COMPLETE" else ":"
            ax.plot(k, [t.intermediate_values[i] for i in k], style, marker=".", alpha=0.7)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("sessions done")
        ax.set_ylabel(f"mean {metric}")
        out.append(
            (f"Intermediate values: the running mean of {metric} over each trial's sessions "
             "(dotted: pruned or failed)", _png(fig))
        )  # fmt: skip
    evaluator = getattr(optuna.importance, "PedAnovaImportanceEvaluator", None)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            imp = optuna.importance.get_param_importances(
                study, evaluator=evaluator() if evaluator is not None else None
            )
    except (ValueError, RuntimeError, ImportError):
        imp = {}
    if imp:
        fig, ax = plt.subplots(figsize=(7, 0.5 + 0.45 * len(imp)))
        names = list(imp)[::-1]
        ax.barh(names, [imp[n] for n in names])
        ax.set_xlabel("importance (PED-ANOVA)" if evaluator is not None else "importance")
        out.append(("Parameter importances", _png(fig)))
    return out


def report_html(study, url: str) -> str:
    import html

    esc = lambda v: html.escape(str(v), quote=True)  # noqa: E731
    stored = _stored(study)
    metric = stored.metric if stored else "value"
    states: dict = {}
    for t in study.trials:
        states[t.state.name.lower()] = states.get(t.state.name.lower(), 0) + 1
    counts = ", ".join(f"{n} {s}" for s, n in sorted(states.items())) or "no trials"
    body = [
        f"<h1>ctrl-bench tune: {esc(study.study_name)}</h1>",
        f"<p>Storage <code>{esc(shown_url(url))}</code>; to {study.direction.name.lower()} "
        f"{esc(metric)} (the mean over each trial's sessions); trials: {esc(counts)}. "
        f"Live view: <code>optuna-dashboard {esc(shown_url(url))}</code>.</p>",
    ]
    if stored:
        body.append(
            f"<p>Each trial: <code>ctrl-bench run {esc(overrides_line(stored.overrides))} "
            f"KEY=VALUE ...</code>, its {stored.sessions} session(s) one after another, session "
            f"K (<code>session=K</code>) into <code>{esc(stored.out)}/trial_NNNN/session_KKKK"
            "</code>.</p>"
        )
        rows = "".join(
            f"<tr><td><code>{esc(k)}</code></td><td>{esc(Param(k, **_param_args(d)).text())}"
            "</td></tr>"
            for k, d in stored.space.items()
        )
        body.append(f"<table><tr><th>key</th><th>distribution</th></tr>{rows}</table>")
    line = best_line(study)
    if line is not None:
        b = study.best_trial
        body.append(
            f"<h2>Best: trial {b.number}, {esc(metric)} = {b.value:.6g}</h2>"
            f"<pre>ctrl-bench run {esc(line)} out=runs/best</pre>"
        )
    for caption, img in _figures(study, metric):
        body.append(f"<figure>{img}<figcaption>{esc(caption)}</figcaption></figure>")
    keys = list(stored.space) if stored else sorted({k for t in study.trials for k in t.params})
    head = "".join(f"<th>{esc(k)}</th>" for k in keys)
    rows = []
    for t in study.trials:
        value = f"{t.value:.6g}" if t.value is not None else ""
        note = t.user_attrs.get("failed", "")
        if t.state.name == "PRUNED":
            note = f"after {t.user_attrs.get('pruned_after', '?')} sessions"
        retried = t.system_attrs.get("failed_trial")
        if retried is not None:
            note = (note + f"; retries trial {retried}").lstrip("; ")
        cells = "".join(f"<td>{esc(_value_text(t.params[k]) if k in t.params else '')}</td>"
                        for k in keys)  # fmt: skip
        rows.append(
            f"<tr><td>{t.number}</td><td>{t.state.name.lower()}</td><td>{value}</td>{cells}"
            f"<td><code>{esc(t.user_attrs.get('folder', ''))}</code></td><td>{esc(note)}</td>"
            "</tr>"
        )
    body.append(
        f"<h2>Trials</h2><table><tr><th>trial</th><th>state</th><th>{esc(metric)}</th>{head}"
        f"<th>folder</th><th>note</th></tr>{''.join(rows)}</table>"
    )
    style = (
        "body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;"
        "padding:.2em .5em;text-align:left}img{max-width:100%}figcaption{font-size:90%}"
    )
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>ctrl-bench tune: {esc(study.study_name)}</title>\n<style>{style}</style>\n"
        "</head>\n<body>\n" + "\n".join(body) + "\n</body>\n</html>\n"
    )


def _param_args(d: dict) -> dict:
    d = dict(d)
    if "choices" in d:
        d["choices"] = tuple(d["choices"])
    return d


def write_report(study, url: str) -> Path:
    """``tune.html`` in the study folder: the best trial's overrides, the optimisation
    history, the running means, the parameter importances and every trial."""
    from ctrl_bench import io

    stored = _stored(study)
    folder = Path(stored.out) if stored else default_out(study.study_name)
    path = folder / "tune.html"
    io.write_text(path, report_html(study, url))
    return path


# --- the command line --------------------------------------------------------------------------

HELP = """\
Hyperparameter search with Optuna (pip install 'ctrl-bench[tune]'): sample the keys of
--space, run each trial's sessions as ctrl-bench run does (one run folder per session under
<out>/trial_NNNN/), and keep the study in a database (SQLite <out>/<study>.db by default; any
SQLAlchemy URL with --storage) that --study NAME resumes and several processes share.

  ctrl-bench tune --space conf/tune/cartpole_ctdqn.yaml --study cp --trials 40 \\
      env=gym env.id=CartPole-v1 tutor=cartpole_lqr algo=ctdqn episodes=150
  ctrl-bench tune --best --study cp          the best trial's overrides, for ctrl-bench run
  optuna-dashboard sqlite:///runs/tune/cp/cp.db

Options go before the overrides. See docs/tuning.md."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``tune`` subcommand and its flags to ``subparsers``; returns its parser."""
    p = subparsers.add_parser(
        "tune",
        help="hyperparameter search with Optuna: each trial a run folder, the study in a database",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    arguments(p)
    return p


def arguments(p: argparse.ArgumentParser) -> None:
    """The ``tune`` subcommand's description and flags, on its parser ``p``."""
    p.description = HELP
    p.add_argument("--space", type=Path, help="space file: config keys -> distributions")
    p.add_argument("--study", required=True, help="the study's name (an existing one resumes)")
    p.add_argument(
        "--storage",
        help="SQLAlchemy URL of the study's database (default: sqlite:///<out>/<study>.db)",
    )
    p.add_argument("--out", type=Path, help="the study folder (default: runs/tune/<study>)")
    p.add_argument("--trials", type=int, help="trials this invocation adds (20)")
    p.add_argument("--jobs", type=int, help="worker processes running trials at once (1)")
    p.add_argument("--metric", help=f"the objective: {', '.join(METRICS)} (J_avg)")
    p.add_argument(
        "--direction",
        choices=["maximize", "minimize"],
        help="default: maximize J_avg, J_avg_t, J_greedy; minimize E_t, k_s, e_s",
    )
    p.add_argument("--sessions", type=int, help="S per trial (default: the config's sessions)")
    p.add_argument("--seed", type=int, default=0, help="the TPE sampler's seed (0)")
    p.add_argument(
        "--pruner",
        choices=PRUNERS,
        default="median",
        help="stop a trial between sessions on its running mean (median, the default)",
    )
    p.add_argument(
        "--heartbeat",
        type=int,
        default=60,
        help="seconds between a running trial's heartbeats; one silent for twice this is "
        "failed and queued again (60)",
    )
    p.add_argument("--retries", type=int, default=3, help="times a dead trial is queued (3)")
    p.add_argument(
        "--best", action="store_true", help="print the best trial's overrides for ctrl-bench run"
    )
    p.add_argument("--report", action="store_true", help="write <out>/tune.html and print its path")
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE", help="Hydra overrides of the run")


def main(ns: argparse.Namespace) -> int:
    """Run ``ctrl-bench tune`` with the parsed flags; bad input is one line on stderr and exit
    code 2, before any trial starts."""
    try:
        try:
            import optuna
        except ImportError:
            raise TuneError(
                "ctrl-bench tune needs Optuna: pip install 'ctrl-bench[tune]' (or optuna)"
            ) from None
        optuna.logging.set_verbosity(optuna.logging.ERROR)  # each trial's line is ours
        if ns.best or ns.report:
            if ns.best and ns.report:
                raise TuneError("--best and --report: one at a time")
            flag = "--best" if ns.best else "--report"
            if ns.space is not None or ns.overrides:
                raise TuneError(f"{flag} reads the study: no --space or overrides")
            return cmd_best(ns) if ns.best else cmd_report(ns)
        return optimize(ns)
    except TuneError as e:
        print(f"ctrl-bench: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("ctrl-bench: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ctrl-bench")
    add_parser(ap.add_subparsers(dest="command", required=True))
    return ap


if __name__ == "__main__":
    sys.exit(main(_parser().parse_args(["tune", *sys.argv[1:]])))
