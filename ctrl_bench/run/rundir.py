"""One run folder, one live process: its lock, the files a run writes, session fingerprints.

A run folder is trained by one process at a time. The holder keeps an OS lock
(``fcntl.flock``) on ``.lock`` in the folder, with its PID and command written inside for the
message a second process prints. The OS drops the lock when the holder dies however it dies
(SIGKILL included), so a lock file left behind by a dead process is stale by construction and
the next process takes it. The file itself stays: deleting it would let two processes lock two
different files of one name.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import re
import socket
from pathlib import Path

LOCK_FILE = ".lock"
SESSIONS_DIR = "sessions"
# every file a run writes in its folder (fresh=true removes them all, with sessions/)
RUN_FILES = (
    "config.yaml",
    "episodes.csv",
    "control.csv",
    "greedy.csv",
    "tracks.csv",
    "first_episode.csv",
    "samples.csv",
    "daily.csv",
    "run.json",
)
# what sessions/ may hold: finished sessions, checkpoints (plain or packed), the resume log
SESSION_NAME = re.compile(r"session_(\d{4,})\.(npz|ckpt|ckpt\.xz)$")
# a session's trained agent (save_model=true): a stable-baselines3 zip, or a Q-table's npz
AGENT_NAME = re.compile(r"agent_(\d{4,})\.(zip|npz)$")
SESSION_FILES = ("resumes.jsonl",)
# leftovers of an atomic write a killed process never finished (io.atomic_write's temp files)
_TEMP = re.compile(r"^\..+\.tmp$")

# keys (dotted) that cannot change a run's records: they name no folder, resume the same one,
# are left out of a session's fingerprint, and may differ between runs pooled into one row
IGNORED_FOR_RESUME = ("out", "jobs", "fresh", "checkpoint_every", "env.checkpoint_every",
                      "save_model", "log")  # fmt: skip
# keys added after runs were made, with the value that reproduces those runs: a run directory
# whose config lacks one resumes when the new config holds that value
NEW_KEY_DEFAULTS = {"algo.policy": "mlp"}
# keys a scenario gained later, by env.name: the values its older configs ran with
SCENARIO_KEY_DEFAULTS = {
    "pendulum": {"env.x0_random": False, "env.prize_norm": "state",
                 "env.discretisation": "nearest"},
    "carracing": {"env.engine": "gym"},
}  # fmt: skip
# configs written before the Scenario interface name no _target_: their env.name said which
# scenario and which tutor ran, and these are the targets that reproduce them (strings only:
# nothing is imported here)
LEGACY_TARGETS = {
    "pendulum": ("ctrl_bench.scenarios.pendulum.Pendulum",
                 "ctrl_bench.scenarios.pendulum.PolePlacementTutor"),
    "lunar": ("ctrl_bench.scenarios.lunar.Lunar", "ctrl_bench.scenarios.lunar.LunarTutor"),
    "herding": ("ctrl_bench.scenarios.herding.Herding",
                "ctrl_bench.scenarios.herding.lyapunov_tutor"),
    "carracing": ("ctrl_bench.scenarios.carracing.CarRacingScenario",
                  "ctrl_bench.scenarios.carracing.make_tutor"),
}  # fmt: skip


# a scenario's tutor arguments that configs now pass by interpolation (``${env.dt}``), by
# env.name: older configs left them out and the scenario passed the env's own values
ENV_ARGUMENTS = {"herding": ("dt", "v_h_max")}


def key_defaults(config: dict) -> dict:
    """The dotted keys a config of an older layout may lack, with the values that reproduce
    it: :data:`NEW_KEY_DEFAULTS`, the targets its ``env.name`` stood for, and the declaration
    its ``algo.name`` stood for."""
    from ctrl_bench.agents.catalog import builtin_target

    env = config.get("env") if isinstance(config, dict) else None
    name = env.get("name") if isinstance(env, dict) else None
    out = dict(NEW_KEY_DEFAULTS)
    algo = config.get("algo") if isinstance(config, dict) else None
    if isinstance(algo, dict) and "_target_" not in algo and builtin_target(algo.get("name")):
        out["algo._target_"] = builtin_target(algo["name"])
    if isinstance(name, str):
        out.update(SCENARIO_KEY_DEFAULTS.get(name, {}))
    if isinstance(name, str) and name in ENV_ARGUMENTS and isinstance(config.get("tutor"), dict):
        out.update({f"tutor.{k}": env.get(k) for k in ENV_ARGUMENTS[name] if k in env})
    if isinstance(name, str) and name in LEGACY_TARGETS and "_target_" not in env:
        scenario, tutor = LEGACY_TARGETS[name]
        out["env._target_"] = scenario
        if isinstance(config.get("tutor"), dict):
            out["tutor._target_"] = tutor
    return out


class RunDirError(ValueError):
    """The run directory cannot be used as asked (another config, another live process, a
    file that is not this run's): refused, one line, exit code 2."""


class FileLock:
    """Hold the lock file ``path`` for this process (``with FileLock(...): ...``): an OS lock
    (``fcntl.flock``), with the holder's PID, host and command written inside.

    :param name: the thing held, as a second process is told (``RUN``, ``FILE.csv``)
    :param what: the argument that named it, for a failure to write (``out=RUN``)
    :param refusal: what a second process is told to do, after the holder is named
    :raises RunDirError: another live process holds it (the message names the holder), or
        the lock file cannot be created or written
    """

    def __init__(self, path: Path, command, name: str, what: str, refusal: str):
        self.path, self.command, self.name = Path(path), command, name
        self.what, self.refusal = what, refusal
        self.fd: int | None = None

    def __enter__(self):
        import fcntl

        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise RunDirError(
                f"{self.what}: cannot create or write the folder ({_reason(e)})"
            ) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 4096, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise RunDirError(
                f"{self.name} is in use by another ctrl-bench process ({holder}): {self.refusal}"
            ) from None
        now = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        cmd = " ".join(self.command) if self.command else "ctrl-bench"
        try:
            os.ftruncate(fd, 0)
            os.pwrite(
                fd, f"pid {os.getpid()} on {socket.gethostname()} since {now}: {cmd}\n".encode(), 0
            )
        except OSError as e:
            os.close(fd)
            raise RunDirError(f"{self.what}: cannot write its lock file ({_reason(e)})") from None
        self.fd = fd
        return self

    def __exit__(self, *exc) -> None:
        if self.fd is not None:
            os.ftruncate(self.fd, 0)
            os.close(self.fd)  # closing drops the lock
            self.fd = None


class RunLock(FileLock):
    """Hold ``run_dir`` for this process: ``with RunLock(run_dir): ...``.

    A folder that exists and is not a run folder (:func:`check_run_folder`) is refused before
    anything is written in it.

    :raises RunDirError: another live process holds the folder (the message names it), the
        folder holds files no run writes, or it cannot be created or written
    """

    def __init__(self, run_dir: Path, command: list[str] | None = None):
        self.run_dir = Path(run_dir)
        super().__init__(
            self.run_dir / LOCK_FILE,
            command,
            str(self.run_dir),
            f"out={self.run_dir}",
            "one process trains a run folder at a time; wait for it or stop it, or choose "
            "another out=",
        )

    def __enter__(self) -> RunLock:
        check_run_folder(self.run_dir)
        return super().__enter__()


# what a run folder may hold besides RUN_FILES: its lock, sessions/, log=tensorboard's logs, the
# sweep record Hydra writes where a sweep's one job is its root, a .hydra/ where hydra is
# asked for one, the wall times results/reproduce_*.sh append, and (matched below) the copies
# of a damaged run.json (provenance.DAMAGED) and the temp files of atomic writes
RUN_FOLDER_EXTRAS = (LOCK_FILE, SESSIONS_DIR, "tensorboard", "multirun.yaml", ".hydra",
                     "wall.txt")  # fmt: skip
_DAMAGED = re.compile(r"^run\.json\.damaged-[\w.+-]+$")


def check_run_folder(run_dir: Path) -> None:
    """Refuse a folder that exists, holds no ``config.yaml`` and holds files a run never
    writes (``out=/``, a home folder, a sweep's root): it is not a run folder, and a run
    would mix its files with what is there.

    :raises RunDirError: naming a few of the foreign entries
    """
    run_dir = Path(run_dir)
    try:
        if not run_dir.is_dir() or (run_dir / "config.yaml").exists():
            return
        names = sorted(p.name for p in run_dir.iterdir())
    except OSError:
        return  # RunLock says why it cannot use it
    known = {*RUN_FILES, *RUN_FOLDER_EXTRAS}
    foreign = [n for n in names if n not in known and not _TEMP.match(n) and not _DAMAGED.match(n)]
    if foreign:
        more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
        shown = ", ".join(foreign[:3]) + more
        raise RunDirError(
            f"out={run_dir} is not allowed: it is not a run folder (no config.yaml) and holds "
            f"{shown}; a run needs a new or empty folder, or one a run made"
        )


def out_problem(out: str) -> str | None:
    """Why the path ``out`` cannot be a folder to create and write in, found without creating
    anything: a symbolic-link loop, a link to nothing, a name longer than the file system
    takes; None when none of these."""
    import errno

    path = Path(out).absolute()
    try:
        path.stat()
        return None
    except FileNotFoundError:
        pass
    except OSError as e:
        if e.errno == errno.ELOOP:
            return "a symbolic-link loop (Too many levels of symbolic links)"
        if e.errno == errno.ENAMETOOLONG:
            return _too_long(path)
        return None  # the caller's probe says what else is wrong
    if path.is_symlink():
        return f"a symbolic link to nothing ({os.readlink(path)} does not exist)"
    return _too_long(path, found_only=True)


def _too_long(path: Path, found_only: bool = False) -> str | None:
    """The first name in ``path`` longer than its file system takes, in words."""
    base = path
    while not os.path.isdir(base) and base != base.parent:  # no OSError, whatever the name
        base = base.parent
    try:
        name_max = os.pathconf(base, "PC_NAME_MAX")
        path_max = os.pathconf(base, "PC_PATH_MAX")
    except (OSError, ValueError):
        name_max, path_max = 255, 4096
    for part in path.parts:
        if len(os.fsencode(part)) > name_max:
            return (
                f"a name in it is too long for the file system ({len(part)} characters, at "
                f"most {name_max}: {part[:20]}...)"
            )
    if len(os.fsencode(str(path))) >= path_max:
        return f"the path is too long for the file system (at most {path_max - 1} bytes)"
    return None if found_only else "a name in it is too long for the file system"


def _reason(e: OSError) -> str:
    return e.strerror or type(e).__name__


def clear(run_dir: Path) -> None:
    """Remove every file a run writes in ``run_dir`` (``fresh=true``); call under the lock."""
    import shutil

    shutil.rmtree(run_dir / SESSIONS_DIR, ignore_errors=True)
    shutil.rmtree(run_dir / "tensorboard", ignore_errors=True)  # log=tensorboard's
    for name in RUN_FILES:
        (run_dir / name).unlink(missing_ok=True)


def check_sessions_dir(run_dir: Path) -> None:
    """Refuse a ``sessions/`` holding files the runner did not write; remove the temporary
    files of an atomic write that a killed process left behind. Call under the lock."""
    folder = run_dir / SESSIONS_DIR
    if not folder.is_dir():
        return
    for path in sorted(folder.iterdir()):
        if _TEMP.match(path.name) and path.is_file():
            path.unlink(missing_ok=True)
        elif not (path.is_file() and (SESSION_NAME.match(path.name)
                                      or AGENT_NAME.match(path.name)
                                      or path.name in SESSION_FILES)):  # fmt: skip
            raise RunDirError(foreign_file(path))
        elif path.suffix == ".ckpt" and path.with_suffix(".npz").exists():
            path.unlink()  # the session finished; a stop came between its save and this unlink


def foreign_file(path: Path) -> str:
    """The one line for a file under sessions/ that ctrl-bench did not write."""
    return (
        f"{path}: not a file ctrl-bench writes in sessions/ (session_NNNN.npz, "
        "session_NNNN.ckpt, session_NNNN.ckpt.xz, agent_NNNN.zip, agent_NNNN.npz, "
        "resumes.jsonl): move it out of the run folder"
    )


def with_new_key_defaults(config: dict) -> dict:
    """``config`` with the keys of :func:`key_defaults` it lacks set to their defaults."""
    out = json.loads(json.dumps(config, default=str))
    for full, value in key_defaults(config).items():
        node = out
        *parents, leaf = full.split(".")
        for p in parents:
            node = node.get(p) if isinstance(node, dict) else None
        if isinstance(node, dict) and leaf not in node:
            node[leaf] = value
    return out


def without(config: dict, keys) -> dict:
    """``config`` less the dotted ``keys`` (a copy)."""
    out = {}
    for k, v in config.items():
        if k in keys:
            continue
        inner = [key[len(k) + 1 :] for key in keys if key.startswith(f"{k}.")]
        out[k] = without(v, inner) if isinstance(v, dict) and inner else v
    return out


def _canonical(v):
    """Numbers as floats (1 and 1.0 are one setting), recursively."""
    if isinstance(v, dict):
        return {k: _canonical(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_canonical(x) for x in v]
    if isinstance(v, int | float) and not isinstance(v, bool):
        return float(v)
    return v


def fingerprint(config: dict, session: int, seed) -> str:
    """What produced one session: the resolved config less the keys that cannot change
    records (and ``session``, which only picks which sessions a process runs), the session's
    index and its seed sequence. A hex digest."""
    cfg = with_new_key_defaults(without(config, (*IGNORED_FOR_RESUME, "session")))
    name = cfg.get("env", {}).get("name") if isinstance(cfg.get("env"), dict) else None
    legacy = LEGACY_TARGETS.get(name) if isinstance(name, str) else None
    if legacy is not None:  # a thesis scenario and its own tutor: as before they were named
        named = {"env._target_": legacy[0], "tutor._target_": legacy[1]}
        cfg = without(cfg, [k for k, v in named.items() if dotted(cfg, k) == v])
    cfg = _without_builtin_algo_target(cfg)
    if isinstance(name, str) and name in ENV_ARGUMENTS:  # the env's own values, as before
        passed = [f"tutor.{k}" for k in ENV_ARGUMENTS[name]]
        cfg = without(cfg, [k for k in passed if dotted(cfg, k) == dotted(cfg, "env." + k[6:])])
    what = {
        "config": _canonical(cfg),
        "session": int(session),
        "seed": [str(seed.entropy), [int(k) for k in seed.spawn_key]],
    }
    blob = json.dumps(what, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:32]


def _without_builtin_algo_target(cfg: dict) -> dict:
    """A built-in algorithm's ``algo._target_`` is what its name stood for before algorithms
    declared themselves: left out of the fingerprint, so that older runs resume."""
    from ctrl_bench.agents.catalog import builtin_target

    target = dotted(cfg, "algo._target_")
    if target is not None and builtin_target(dotted(cfg, "algo.name")) == target:
        return without(cfg, ["algo._target_"])
    return cfg


def dotted(config: dict, key: str, default=None):
    """The value at dotted ``key`` of a nested config, or ``default`` where it is missing."""
    node = config
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return default
        node = node[part]
    return node


MISSING = object()  # a key one config lacks (:func:`differences`)


def flat(config: dict, prefix: str = "") -> dict:
    """A nested config as one level of dotted keys (an empty dict stays a value)."""
    out = {}
    for key, value in config.items():
        if isinstance(value, dict) and value:
            out.update(flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def is_number(v) -> bool:
    """A finite number (not a bool)."""
    if not isinstance(v, int | float) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an int beyond any float
        return False


def same(a, b) -> bool:
    """One setting: equal values of one type, or equal numbers (1 and 1.0); NaN equals NaN."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b or is_number(a) and is_number(b) and a == b


def strictly_same(a, b) -> bool:
    """One value of one type (1 and 1.0 differ)."""
    return type(a) is type(b) and a == b


def differences(
    a: dict, b: dict, skip=(), defaults: bool = True, equal=same
) -> list[tuple[str, object, object]]:
    """The dotted keys (sorted) in which two configs differ, with both values (:data:`MISSING`
    where one lacks the key), less the keys ``skip``.

    :param defaults: a key added after some runs were made (:func:`key_defaults`) and missing
        from one config equals its default there (False: it differs)
    :param equal: when two values are one setting (:func:`same`, or :func:`strictly_same`)
    """
    fa, fb = flat(a), flat(b)
    defaults = {**key_defaults(a), **key_defaults(b)} if defaults else {}
    out = []
    for key in sorted(set(fa) | set(fb)):
        if key in skip:
            continue
        va, vb = fa.get(key, MISSING), fb.get(key, MISSING)
        default = defaults.get(key, MISSING)
        ca = default if va is MISSING else va
        cb = default if vb is MISSING else vb
        if ca is MISSING or cb is MISSING or not equal(ca, cb):
            out.append((key, va, vb))
    return out
