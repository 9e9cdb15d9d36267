"""The run folder as the runner keeps it: finished sessions (the unit of resume), deep
sessions' checkpoints and their resume log, where saved sessions stand, a session's tidy
records, and the check that a folder holds a run of this config.

The folder's lock, its file names and the sessions' fingerprints are
:mod:`ctrl_bench.run.rundir`'s; a checkpoint's safe loading and packing
:mod:`ctrl_bench.run.checkpoints`'s.
"""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from ctrl_bench import io
from ctrl_bench.run import checkpoints, provenance, records, rundir
from ctrl_bench.run.provenance import git_commit, machine, now
from ctrl_bench.run.rundir import IGNORED_FOR_RESUME, MISSING, SESSIONS_DIR, RunDirError
from ctrl_bench.run.specs import RunSpec

RESUMES_FILE = "resumes.jsonl"  # in sessions/: one line per session continued from a checkpoint


def warn(message: str) -> None:
    print(f"ctrl-bench: warning: {message}", file=sys.stderr, flush=True)


# --- finished sessions ---------------------------------------------------------------------


def session_path(run_dir: Path, session: int) -> Path:
    return Path(run_dir) / SESSIONS_DIR / f"session_{session:04d}.npz"


def checkpoint_path(folder, session: int) -> Path:
    """A session's checkpoint in the run's sessions/ folder ``folder``."""
    return Path(folder) / f"session_{session:04d}.ckpt"


def save_session(run_dir: Path, raw: dict, fingerprint: str | None = None) -> None:
    """Write a finished session's arrays, with the fingerprint of what produced it; its
    trained agent (``raw["agent"]``, taken out of ``raw``) first, in its own file
    (:func:`save_agent`), so that a session file on disk always has its agent beside it."""
    agent = raw.pop("agent", None)
    if agent is not None:
        save_agent(run_dir, raw["session"], agent, fingerprint)
    arrays = {k: v for k, v in raw.items() if k != "session"}
    if fingerprint is not None:
        arrays["fingerprint"] = np.array(fingerprint)

    def write(tmp: Path):
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)

    io.atomic_write(session_path(run_dir, raw["session"]), write)


def load_session(
    run_dir: Path, session: int, spec: RunSpec, fingerprint: str | None = None
) -> dict | None:
    """A finished session's raw arrays, or None when absent or damaged (redo it).

    A file carrying another fingerprint than ``fingerprint`` was made by another config or
    seed: refused. A file without one is taken, when its shape fits (the run folder's config
    having matched already), only where it may have been written before fingerprints
    (:func:`unfingerprinted_refusal`).

    :raises RunDirError: the file belongs to another config or seed, or it has no
        fingerprint where every session file should have one
    """
    path = session_path(run_dir, session)
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            raw = {k: z[k] for k in z.files if k != "fingerprint"}
            found = str(z["fingerprint"]) if "fingerprint" in z.files else None
    except Exception as e:  # noqa: BLE001 - torn, empty or not an npz: BadZipFile, EOFError, ...
        warn(f"{path} is damaged ({type(e).__name__}): session {session} is trained again")
        return None
    if found is not None and fingerprint is not None and found != fingerprint:
        raise RunDirError(foreign_session(path, found, fingerprint))
    if found is None and fingerprint is not None:
        refusal = unfingerprinted_refusal(path, Path(run_dir))
        if refusal is not None:
            raise RunDirError(refusal)
    if not spec.scenario.fits(raw, spec):
        warn(f"{path} does not fit this run's shape: session {session} is trained again")
        return None
    return {"session": session, **raw}


# --- saved agents ---------------------------------------------------------------------------

AGENT_META = "ctrl_bench.json"  # the member of an agent's zip that says what made it


def agent_path(run_dir: Path, session: int, kind: str) -> Path:
    """Session ``session``'s agent file: ``agent_NNNN.zip`` (a stable-baselines3 model,
    ``kind="model"``) or ``agent_NNNN.npz`` (a Q-table, ``kind="qtable"``)."""
    suffix = {"model": "zip", "qtable": "npz"}[kind]
    return Path(run_dir) / SESSIONS_DIR / f"agent_{session:04d}.{suffix}"


def save_agent(run_dir: Path, session: int, agent: dict, fingerprint: str | None) -> Path:
    """Write a session's trained agent, atomically, with the session's fingerprint.

    ``agent``: ``{"kind": "model", "zip": bytes, "class": "module:Class"}`` (the model's own
    ``save``; the fingerprint goes into the zip as one more member, which
    stable-baselines3's ``load`` does not read) or ``{"kind": "qtable", "Q": array}``.
    """
    import zipfile

    kind = agent["kind"]
    path = agent_path(run_dir, session, kind)
    meta = {"session": session, "fingerprint": fingerprint,
            **{k: v for k, v in agent.items() if k in ("kind", "class")}}  # fmt: skip

    def write(tmp: Path):
        if kind == "model":
            tmp.write_bytes(agent["zip"])
            with zipfile.ZipFile(tmp, "a") as z:
                z.writestr(AGENT_META, json.dumps(meta))
        else:
            with open(tmp, "wb") as f:
                np.savez_compressed(f, Q=np.asarray(agent["Q"]), meta=np.array(json.dumps(meta)))

    io.atomic_write(path, write)
    return path


def find_agent(run_dir: Path, session: int) -> tuple[Path, dict] | None:
    """Session ``session``'s agent file and what it says of itself (kind, class, session,
    fingerprint), or None when the run kept none.

    :raises RunDirError: the file is there but cannot be read
    """
    import zipfile

    for kind in ("model", "qtable"):
        path = agent_path(run_dir, session, kind)
        if not path.exists():
            continue
        try:
            if kind == "model":
                with zipfile.ZipFile(path) as z:
                    meta = json.loads(z.read(AGENT_META))
            else:
                with np.load(path, allow_pickle=False) as z:
                    meta = json.loads(str(z["meta"]))
        except Exception as e:  # noqa: BLE001 - torn, foreign or not a zip
            raise RunDirError(
                f"{path}: not an agent file ctrl-bench wrote ({type(e).__name__})"
            ) from None
        return path, meta
    return None


def session_fingerprint(run_dir: Path, session: int) -> str | None:
    """The fingerprint a finished session's file carries (None: no file, or none in it)."""
    path = session_path(run_dir, session)
    try:
        with np.load(path, allow_pickle=False) as z:
            return str(z["fingerprint"]) if "fingerprint" in z.files else None
    except Exception:  # noqa: BLE001 - absent or damaged: nothing to compare with
        return None


def unfingerprinted_refusal(path: Path, run_dir: Path) -> str | None:
    """Why a session file or checkpoint without a fingerprint is not taken; None when it is.

    Every version since fingerprints writes one in every session file, and records each
    invocation in run.json with a ``status`` (the versions before wrote neither). So a file
    without one is taken only if it is older than the first invocation run.json records with
    a status, or, where run.json records none (a folder of an older version, or none at all:
    the committed car-racing sessions), if no session file of the folder carries one.
    """
    import datetime as _dt

    record = provenance.read_record(Path(run_dir) / "run.json")
    entries = [record, *(record.get("history") or [])] if isinstance(record, dict) else []
    starts = []
    for e in entries:
        if isinstance(e, dict) and "status" in e:
            try:
                starts.append(_dt.datetime.fromisoformat(str(e.get("started"))).timestamp())
            except ValueError:
                starts.append(-np.inf)  # a status without a start: no file can be older
    if starts:
        first = min(starts)
        try:
            # run.json keeps whole seconds: a file of the same second as the start is older
            if path.stat().st_mtime < first + 1.0:
                return None
        except OSError:
            return None  # gone meanwhile: nothing is taken from it
        since = (
            _dt.datetime.fromtimestamp(first, _dt.timezone.utc).isoformat(timespec="seconds")
            if np.isfinite(first)
            else "its start"
        )
        why = f"written after this folder was first run by a version that writes one ({since})"
    elif not _fingerprinted(Path(run_dir) / SESSIONS_DIR):
        return None
    else:
        why = "and other session files of this folder have one"
    return (
        f"{path} has no fingerprint, {why}: it is not this run's; move it away, or add fresh=true"
    )


def _fingerprinted(folder: Path) -> bool:
    """Whether any finished session file in ``folder`` carries a fingerprint."""
    try:
        stamp = folder.stat().st_mtime_ns
    except OSError:
        return False
    return _fingerprinted_at(str(folder), stamp)


@functools.lru_cache(maxsize=64)
def _fingerprinted_at(folder: str, stamp: int) -> bool:
    """:func:`_fingerprinted`, once per state of the folder (``stamp``: its mtime), so that
    a folder of many files without fingerprints is read once, not once per file."""
    for path in sorted(Path(folder).glob("session_*.npz")):
        try:
            with np.load(path, allow_pickle=False) as z:
                if "fingerprint" in z.files:
                    return True
        except Exception:  # noqa: BLE001, S112 - damaged: load_session says so when it reads it
            continue
    return False


def foreign_session(path: Path, found: str, expected: str) -> str:
    return (
        f"{path} was made by another config or seed than this run's (its fingerprint "
        f"{found[:12]} is not {expected[:12]}): move it away, or add fresh=true"
    )


def saved_line(run_dir: Path) -> str:
    """What an interrupted run leaves: its saved and checkpointed sessions, in words."""
    folder = run_dir / SESSIONS_DIR
    n = len(list(folder.glob("session_*.npz"))) if folder.is_dir() else 0
    ckpt = len(list(folder.glob("session_*.ckpt"))) if folder.is_dir() else 0
    text = f"{n} session{'s' if n != 1 else ''} saved in {run_dir}"
    return text + (f" ({ckpt} more part-way, checkpointed)" if ckpt else "")


# --- checkpoints of deep sessions and their resume log -------------------------------------


class Store:
    """A deep session's checkpoints and resume log, as the engines reach them:
    ``load(path, spec, fingerprint)``, ``save(path, state)``, ``resumed(folder, session,
    episode)``."""

    @staticmethod
    def load(path: Path, spec: RunSpec, fingerprint: str | None = None) -> dict | None:
        """A session checkpoint of this spec's shape, or None (absent, or of another shape:
        the session starts over, with a warning).

        It is read without running code (:func:`ctrl_bench.run.checkpoints.load_state`).

        :raises RunDirError: the file does not load that way (torn, foreign, or carrying
            code), or it carries the fingerprint of another config or seed
        """
        if not path.exists():
            return None
        try:
            state = checkpoints.load_state(path)
        except checkpoints.CheckpointError as e:
            raise RunDirError(str(e)) from None  # a plain error: it crosses the process pool
        found = state.get("fingerprint")
        if found is not None and fingerprint is not None and found != fingerprint:
            raise RunDirError(foreign_session(path, found, fingerprint))
        if found is None and fingerprint is not None:
            refusal = unfingerprinted_refusal(path, Path(path).parent.parent)
            if refusal is not None:
                raise RunDirError(refusal)
        if tuple(state.get("shape", ())) != (spec.episodes, records.N_OUT):
            warn(f"{path} does not fit this run's shape: the session starts over")
            return None
        return state

    @staticmethod
    def save(path: Path, state: dict) -> None:
        checkpoints.save_state(path, state)

    @staticmethod
    def resumed(folder: Path, session: int, episode: int) -> None:
        """Note that ``session`` continued from its checkpoint after ``episode``."""
        line = {
            "session": session,
            "from_episode": episode,
            "at": now().isoformat(timespec="seconds"),
            "git_commit": git_commit(),
            "cpu": machine()["cpu"],  # a checkpoint carried to another kind of CPU may round apart
        }
        try:
            with open(Path(folder) / RESUMES_FILE, "a") as f:
                f.write(json.dumps(line) + "\n")
        except OSError as e:
            raise io.WriteError(f"cannot write {folder / RESUMES_FILE}: {e.strerror}") from None


STORE = Store()


def read_resumes(folder: Path) -> list[dict]:
    """The resume log's lines (a line torn by a stop mid-write is skipped)."""
    try:
        text = (Path(folder) / RESUMES_FILE).read_text()
    except OSError:
        return []
    lines = []
    for ln in text.splitlines():
        try:
            lines.append(json.loads(ln))
        except ValueError:
            continue
    return lines


def session_progress(root: Path, block: int = 25) -> list[dict]:
    """Where every saved session under ``root`` stands: finished (its ``.npz``) or part-way (its
    checkpoint, or a packed one of :mod:`ctrl_bench.run.checkpoints`), with the episodes done
    and the mean return over each ``block`` of them.

    For long resumable runs (car racing): it reads the files the runner writes and trains
    nothing, so it can watch a study while the study goes on.
    """
    import datetime as _dt

    rows = []
    for path in sorted(Path(root).rglob(f"{SESSIONS_DIR}/session_*")):
        packed = path.name.endswith(checkpoints.SUFFIX)
        if path.suffix not in (".npz", ".ckpt") and not packed:
            continue
        name = rundir.SESSION_NAME.match(path.name)
        if name is None or not path.is_file():
            raise RunDirError(rundir.foreign_file(path))
        row = {
            "run": str(path.parent.parent.relative_to(root)),
            "session": int(name.group(1)),
            "state": {".npz": "finished", ".ckpt": "checkpoint"}.get(path.suffix, "packed"),
            "saved": _dt.datetime.fromtimestamp(path.stat().st_mtime, _dt.timezone.utc),
        }
        try:
            if path.suffix == ".npz":
                with np.load(path) as z:
                    out = z["out"]
                done = len(out)
            elif packed:  # a carried checkpoint: its own time, not the file's (a clone's)
                state, saved = checkpoints.load_packed(path)
                out, done = state["out"], int(state["e"])
                if saved is not None:
                    row["saved"] = _dt.datetime.fromisoformat(saved)
            else:
                state = checkpoints.load_state(path, require=("out", "e"))
                out, done = state["out"], int(state["e"])
        except checkpoints.CheckpointError as e:
            if e.unsafe:  # a file that would run code: refused, never read on
                raise RunDirError(str(e)) from None
            rows.append({**row, "error": f"unreadable ({e.cause})"})
            continue
        except Exception as e:  # noqa: BLE001 - a torn file: say so and go on
            rows.append({**row, "error": f"unreadable ({type(e).__name__})"})
            continue
        returns = np.asarray(out)[:done, records.RETURN]
        row.update(
            episodes=done,
            of=len(out),
            block_means=[float(returns[i : i + block].mean()) for i in range(0, done, block)],
        )
        rows.append(row)
    return rows


def session_records(spec: RunSpec, raw: dict) -> dict:
    """The tidy records of one session: its episodes, control metrics and the scenario's
    per-run files (greedy.csv, tracks.csv, ...)."""
    session = raw["session"]
    sc = spec.scenario
    if not sc.episodic:  # a scenario of its own records (the epidemic's Monte Carlo)
        return {"session": session, "files": sc.records(session, raw)}
    extra = sc.extra_episode_columns if raw["out"].shape[1] > records.N_OUT else ()
    episodes = records.episodes_frame(session, raw["out"], extra)
    control = {
        k: (None if np.isnan(v) else (int(v) if k == "k_s" else float(v)))
        for k, v in zip(records.CONTROL_COLUMNS[1:], raw["control"], strict=True)
    }
    return {
        "session": session,
        "episodes": episodes,
        "control": control,
        "files": sc.records(session, raw),
    }


def write_records(run_dir: Path, spec: RunSpec, ordered: list[dict]) -> list[str]:
    """The run's records files from every session's :func:`session_records`; their names."""
    if spec.scenario.episodic:
        episodes = pd.concat([r["episodes"] for r in ordered], ignore_index=True)
        control = pd.DataFrame([{"session": r["session"], **r["control"]} for r in ordered])
        extra = [c for c in episodes.columns if c not in records.EPISODE_COLUMNS]
        io.write_csv(run_dir / "episodes.csv", episodes[records.EPISODE_COLUMNS + extra])
        io.write_csv(run_dir / "control.csv", control[records.CONTROL_COLUMNS])
    for name in ordered[0]["files"]:  # the scenario's: greedy.csv, tracks.csv, ...
        frames = [r["files"][name] for r in ordered]
        io.write_csv(run_dir / name, pd.concat(frames, ignore_index=True))
    return [*(("episodes.csv", "control.csv") if spec.scenario.episodic else ()),
            *ordered[0]["files"]]  # fmt: skip


# --- the folder's config --------------------------------------------------------------------


def prepare_run_dir(run_dir: Path, config: dict, fresh: bool = False) -> None:
    """Refuse a directory that holds a run of another config; ``fresh`` clears it instead."""
    import yaml

    cfg_path = run_dir / "config.yaml"
    if fresh:
        rundir.clear(run_dir)
    elif cfg_path.exists():
        try:
            old = yaml.safe_load(cfg_path.read_text(encoding="utf-8")) or {}
        except (yaml.YAMLError, UnicodeDecodeError, OSError) as e:
            raise RunDirError(
                f"{cfg_path}: not a ctrl-bench run config ({type(e).__name__}): choose another "
                "out= or add fresh=true to start afresh there"
            ) from None
        if not isinstance(old, dict):
            old = {"<config.yaml>": old}
        show = lambda v: "<missing>" if v is MISSING else v  # noqa: E731
        diffs = [f"{k}: {show(a)} -> {show(b)}" for k, a, b in
                 rundir.differences(old, config, IGNORED_FOR_RESUME)]  # fmt: skip
        if diffs:
            shown = "; ".join(diffs[:3]) + ("; ..." if len(diffs) > 3 else "")
            raise RunDirError(
                f"{run_dir} holds a run with another config ({shown}): choose another out= "
                "or add fresh=true to start afresh there"
            )
