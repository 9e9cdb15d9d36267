"""Who ran a run and on what: the commit, the package versions, the machine, the trainer, and
the history of the invocations over one run folder (``run.json``)."""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import subprocess
from pathlib import Path

from ctrl_bench import io
from ctrl_bench.run.specs import RunSpec, in_lockstep

LOCKSTEP_TRAINER = "ctrl_bench.agents.lockstep (fast deep engine, sessions in lockstep)"
HISTORY_KEYS = (
    "status",
    "stopped",
    "command",
    "trainer",
    "git_commit",
    "started",
    "finished",
    "wall_seconds",
    "sessions_resumed",
)


def trainer(spec: RunSpec) -> str:
    """What trained the sessions, for run.json: the engine's module or class. The names are
    identifiers that older run folders carry, so a resume can check them: kept as they were."""
    if in_lockstep(spec):
        return LOCKSTEP_TRAINER
    declared = spec.declared
    if declared.family == "deep":
        return declared.trainer or f"{spec.agent.model} (stable-baselines3 engine)"
    return f"{spec.engine} engine"


def now() -> _dt.datetime:
    return _dt.datetime.now(_dt.timezone.utc)


DAMAGED = ".damaged-"  # a record that does not parse is kept as NAME.damaged-STAMP


def read_record(path: Path) -> dict | None:
    """A JSON record (run.json) as a dict; None when absent, unreadable or damaged. Reads
    only: :func:`load_record` sets a damaged one aside."""
    try:
        rec = json.loads(Path(path).read_bytes().decode("utf-8"))
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) else None


def load_record(path: Path) -> dict | None:
    """A JSON record (run.json, a calibration's record) to be rewritten: None when absent.

    One that does not parse as a JSON object with a list of ``history`` is not overwritten
    with its history lost unseen: it is moved aside to ``NAME.damaged-STAMP`` beside it, with
    one warning line, and None is returned (the new record starts a new history). Call it
    holding the lock of what it records.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as e:
        _warn(f"{path} cannot be read ({e.strerror or type(e).__name__}): it is replaced")
        return None
    try:
        rec = json.loads(data.decode("utf-8"))
        why = None if isinstance(rec, dict) else f"a JSON {type(rec).__name__}, not an object"
        if why is None and not isinstance(rec.get("history", []), list):
            why = "its history is not a list"
    except ValueError as e:
        why = " ".join(str(e).split())[:80] or type(e).__name__
    if why is None:
        return rec
    stamp = now().strftime("%Y%m%dT%H%M%SZ")
    aside = path.with_name(f"{path.name}{DAMAGED}{stamp}")
    n = 1
    while aside.exists():
        n += 1
        aside = path.with_name(f"{path.name}{DAMAGED}{stamp}-{n}")
    try:
        os.replace(path, aside)
    except OSError as e:
        _warn(f"{path} does not parse ({why}) and cannot be kept aside "
              f"({e.strerror or type(e).__name__}): it is replaced")  # fmt: skip
        return None
    _warn(
        f"{path} does not parse ({why}): kept as {aside}; the invocations it recorded are "
        "not in the new record's history"
    )
    return None


def _warn(message: str) -> None:
    import sys

    print(f"ctrl-bench: warning: {message}", file=sys.stderr, flush=True)


def earlier_runs(path: Path) -> list[dict]:
    """The provenance of the earlier invocations over this run directory (its run.json).

    Call it holding the folder's lock: an invocation recorded as still running is then one
    that was killed (its status becomes ``killed``). A run.json that does not parse is kept
    aside with a warning (:func:`load_record`).
    """
    old = load_record(path)
    if old is None:
        return []
    last = {k: old.get(k) for k in HISTORY_KEYS if k in old or k != "status"}
    if last.get("status") == "running":
        last["status"] = "killed"
    return [*old.get("history", []), last]


def set_status(run_dir: Path, status: str) -> None:
    """Mark this invocation's record in run.json (best effort: the run is stopping)."""
    path = run_dir / "run.json"
    try:
        rec = json.loads(path.read_text())
        if rec.get("status") == "running" and rec.get("pid") == os.getpid():
            rec["status"] = status
            rec["stopped"] = now().isoformat(timespec="seconds")
            io.write_json(path, rec)
    except (OSError, ValueError, AttributeError, io.WriteError):
        pass


def git_commit() -> str | None:
    """The commit of the checkout this package runs from, '-dirty' for local changes to it.

    Changes under results/ (regenerated data) do not count as local changes of the code.
    """
    root = Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!results"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return sha + ("-dirty" if dirty else "")


def package_versions() -> dict:
    from importlib import metadata

    names = [
        "ctrl-bench",
        "numpy",
        "numba",
        "gymnasium",
        "scipy",
        "pandas",
        "hydra-core",
        "torch",
        "stable-baselines3",
        "sb3-contrib",
    ]
    out = {"python": platform.python_version()}
    for n in names:
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            out[n] = None
    return out


def machine() -> dict:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"platform": platform.platform(), "cpu": cpu, "cpu_count": os.cpu_count()}
