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


def earlier_runs(path: Path) -> list[dict]:
    """The provenance of the earlier invocations over this run directory (its run.json).

    Call it holding the folder's lock: an invocation recorded as still running is then one
    that was killed (its status becomes ``killed``).
    """
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return []
    if not isinstance(old, dict):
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
