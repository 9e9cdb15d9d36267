"""S sessions x E episodes into a run folder: :func:`run` for one run, :func:`run_many` for the
rows of a table trained together on the fast deep engine.

A run folder is locked, checked against the config it holds, and its finished sessions loaded
before anything trains (:func:`_begin`); each session is saved as it finishes (the unit of
resume); the records files and ``run.json`` are written from every session once all are done
(:func:`_finish`).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from ctrl_bench import io, metrics
from ctrl_bench.checks import NumericalFault
from ctrl_bench.run import provenance, rundir, store, tblog
from ctrl_bench.run.engines import run_session
from ctrl_bench.run.pool import Progress, imap, signals_held, sigterm_as_interrupt, usable_cores
from ctrl_bench.run.provenance import LOCKSTEP_TRAINER, trainer
from ctrl_bench.run.rundir import SESSIONS_DIR, RunDirError
from ctrl_bench.run.specs import RunSpec, in_lockstep, session_seeds
from ctrl_bench.run.store import STORE


class Interrupted(Exception):
    """Ctrl-C or SIGTERM stopped the run; ``str()`` says what is saved (exit code 130)."""


@dataclass
class _Job:
    """One run folder between :func:`_begin` and :func:`_finish`."""

    spec: RunSpec
    run_dir: Path
    config: dict
    command: list
    wanted: list
    prints: dict
    raws: dict
    todo: dict
    started: object
    t0: float
    commit: str | None
    history: list


def run(
    spec: RunSpec,
    run_dir: str | Path,
    config: dict,
    command: list[str] | None = None,
    fresh: bool = False,
    quiet: bool = False,
) -> dict:
    """Run the sessions of ``spec`` into ``run_dir``; returns the run summary.

    Files: ``config.yaml`` (the resolved config), ``episodes.csv``, ``control.csv``,
    ``greedy.csv`` and ``run.json`` (provenance and per-session learning metrics), each written
    atomically, plus ``sessions/session_NNNN.npz`` as each session finishes. Rerunning over the
    same directory with the same config keeps the finished sessions and runs only the others,
    so an interrupted run ends with the records an uninterrupted one would have. The folder is
    held by this process for the whole run (:class:`ctrl_bench.run.rundir.RunLock`), and
    ``run.json`` records the invocation as it starts, so a killed run still says who trained
    its first sessions.

    :param fresh: discard what the directory holds and start again
    :param quiet: no progress bar (a line every five minutes instead)
    :raises RunDirError: the directory holds a run of another config (and not ``fresh``),
        another live process holds it, a file in it is not this run's, or it cannot be written
    :raises Interrupted: Ctrl-C or SIGTERM; finished sessions are saved
    """
    run_dir = Path(run_dir)
    command = command if command is not None else sys.argv
    with rundir.RunLock(run_dir, command), sigterm_as_interrupt():
        try:
            return _run_locked(spec, run_dir, config, command, fresh, quiet)
        except io.WriteError as e:
            provenance.set_status(run_dir, "failed")
            raise RunDirError(f"{e}; {store.saved_line(run_dir)}") from None
        except KeyboardInterrupt:
            provenance.set_status(run_dir, "interrupted")
            raise Interrupted(
                f"interrupted: {store.saved_line(run_dir)}; rerun the same command to resume"
            ) from None
        except Exception:
            provenance.set_status(run_dir, "failed")
            raise


def _run_locked(spec, run_dir, config, command, fresh, quiet) -> dict:
    job = _begin(spec, run_dir, config, command, fresh)
    progress = Progress(len(job.todo), job.spec.episodes, label=run_dir.name, quiet=quiet)
    rescued: list = []
    try:
        for raw in _sessions(job, progress, rescued):
            _keep(job, raw, progress)
    except BaseException:
        for raw in rescued:  # finished in a worker as the run was stopped: saved all the same
            _keep(job, raw, progress)
        raise
    finally:
        progress.close()
    return _finish(job)


def _sessions(job: _Job, progress: Progress, rescued: list) -> Iterator[dict]:
    """The raw results of the job's sessions left to train, as they finish: in ``jobs``
    processes, the fast deep engine's as ``jobs`` stacks."""
    spec, todo = job.spec, job.todo
    if not todo:
        return
    jobs = min(spec.jobs or usable_cores(), len(todo))
    if in_lockstep(spec):
        entries = [(str(job.run_dir), spec, i, seq, job.prints.get(i)) for i, seq in todo.items()]
        tagged: list = []
        try:
            for _tag, raw in _stacks(entries, jobs, progress, tagged):
                yield raw
        finally:
            rescued += [raw for _tag, raw in tagged]
        return
    if jobs <= 1:
        for i, s in todo.items():
            yield run_session(spec, i, s, progress.episodes, job.prints.get(i))
        return
    tasks = ((spec, i, s, job.prints.get(i)) for i, s in todo.items())
    yield from imap(_session_task, tasks, jobs, progress, rescued)


def _session_task(spec, index, seed, fingerprint, progress) -> dict:
    return run_session(spec, index, seed, progress, fingerprint)


def _stacks(entries: list, workers: int, progress: Progress, rescued: list | None = None):
    """(tag, raw) of the fast deep engine's ``entries`` (tag, spec, index, seed, fingerprint;
    the tag is the session's run folder), in ``workers`` stacks: in this process when one,
    else one worker process each. A worker saves each session in its run folder as it
    finishes and hands its results back when its stack is done; a NaN fault of one session is
    raised once the sessions of every stack that finished are yielded. If the loop is
    stopped, the results that had come back meanwhile go to ``rescued``.
    """
    from ctrl_bench.run.engines.lockstep import run_stack

    n = min(workers, len(entries))
    if n == 0:
        return
    if n <= 1:
        yield from run_stack(entries, progress.episodes, STORE)
        return
    back: list = []
    fault = None
    try:
        for results, f_fault in imap(_stack_task, [(entries[g::n],) for g in range(n)], n,
                                     progress, back):  # fmt: skip
            fault = fault or f_fault
            yield from results
    finally:
        if rescued is not None:
            rescued += [raw for results, _ in back for raw in results]
    if fault is not None:
        tag, message = fault
        err = NumericalFault(message)
        err.tag = tag
        raise err


def _stack_task(entries: list, progress) -> tuple[list, tuple | None]:
    """A worker's stack: its (tag, raw) results, each session saved in its run folder as it
    finishes, and the (tag, message) of a NaN fault (exceptions lose their attributes on the
    way back)."""
    from ctrl_bench.run.engines.lockstep import run_stack

    prints = {(e[0], e[2]): e[4] for e in entries}
    out = []
    try:
        for tag, raw in run_stack(entries, progress, STORE):
            if tag is not None:
                store.save_session(Path(tag), raw, prints[(tag, raw["session"])])
            out.append((tag, raw))
    except NumericalFault as e:
        return out, (getattr(e, "tag", None), str(e))
    return out, None


def _keep(job: _Job, raw: dict, progress: Progress) -> None:
    """Save a finished session in its run folder (and drop its checkpoint)."""
    with signals_held():  # a stop lands after the save, not half-way through it
        if job.spec.log_dir is not None:
            tblog.write_session(job.spec.log_dir, raw)
        store.save_session(job.run_dir, raw, job.prints[raw["session"]])
        path = store.session_path(job.run_dir, raw["session"])
        path.with_suffix(".ckpt").unlink(missing_ok=True)
    job.raws[raw["session"]] = raw
    progress.session_done()


def run_many(jobs: list[dict], workers: int | None = None, quiet: bool = False) -> list[dict]:
    """Several runs at once, their fast-engine deep sessions stacked together (the rows of a
    table, under ``hydra/launcher=lockstep``); returns each run's summary.

    ``jobs``: dicts of :func:`run`'s arguments (spec, run_dir, config, command, fresh). Every
    folder is locked and checked before any training; the sessions left in all of them are
    grouped by :func:`ctrl_bench.run.engines.lockstep.stack_key`, each group dealt round-robin
    into ``workers`` stacks (one process each), and a run whose sessions are all done gets the
    files :func:`run` writes. When a session's numbers turn NaN, the others go on; the runs
    they complete are written, the faulted one is marked failed and the fault, naming its run
    folder, is raised. Jobs the fast deep engine does not train run one after another
    afterwards, each as :func:`run` runs it.
    """
    from ctrl_bench.run.engines.lockstep import stack_key

    workers = min(workers or usable_cores(), usable_cores())
    stacked = [j for j in jobs if in_lockstep(j["spec"])]
    alone = [j for j in jobs if not in_lockstep(j["spec"])]
    summaries: dict = {}
    with contextlib.ExitStack() as held:
        for j in stacked:
            held.enter_context(rundir.RunLock(Path(j["run_dir"]), j["command"]))
        held.enter_context(sigterm_as_interrupt())
        begun: dict = {}  # run folder (the sessions' tag) -> its _Job
        finished: set = set()  # run folders whose files are written

        def mark(status: str) -> None:
            for tag, job in begun.items():
                if tag not in finished:
                    provenance.set_status(job.run_dir, status)

        try:
            for j in stacked:
                job = _begin(j["spec"], Path(j["run_dir"]), j["config"], j["command"], j["fresh"])
                begun[str(job.run_dir)] = job
            total = sum(len(job.todo) for job in begun.values())
            episodes = max((job.spec.episodes for job in begun.values()), default=0)
            progress = Progress(total, episodes, label="lockstep", quiet=quiet)
            groups: dict = {}
            for tag, job in begun.items():
                for i, seq in job.todo.items():
                    entry = (tag, job.spec, i, seq, job.prints[i])
                    groups.setdefault(stack_key(job.spec), []).append(entry)
            fault = None
            rescued: list = []
            try:
                for entries in groups.values():
                    try:
                        for tag, raw in _stacks(entries, workers, progress, rescued):
                            _keep(begun[tag], raw, progress)
                    except NumericalFault as e:  # the other sessions of its stacks are kept
                        fault = fault or e
            except BaseException:
                for tag, raw in rescued:
                    _keep(begun[tag], raw, progress)
                raise
            finally:
                progress.close()
            for j in stacked:
                tag = str(Path(j["run_dir"]))
                job = begun[tag]
                if len(job.raws) == len(job.wanted):
                    summaries[id(j)] = _finish(job)
                    finished.add(tag)
                else:
                    provenance.set_status(job.run_dir, "failed")
            if fault is not None:
                where = getattr(fault, "tag", None)
                raise NumericalFault(f"{where}: {fault}" if where else str(fault))
        except io.WriteError as e:
            mark("failed")
            raise RunDirError(str(e)) from None
        except KeyboardInterrupt:
            mark("interrupted")
            raise Interrupted(
                "interrupted: finished sessions are saved; rerun the same command to resume"
            ) from None
        except NumericalFault:
            raise  # the runs it left unfinished are marked failed above
        except Exception:
            mark("failed")
            raise
    for j in alone:
        summaries[id(j)] = run(j["spec"], j["run_dir"], j["config"], j["command"], j["fresh"],
                               quiet)  # fmt: skip
    return [summaries[id(j)] for j in jobs]


def _begin(spec, run_dir, config, command, fresh) -> _Job:
    """A locked run folder made ready: its config checked, its finished sessions loaded, its
    ``run.json`` saying who runs it now; the sessions left to train in ``todo``."""
    import yaml

    store.prepare_run_dir(run_dir, config, fresh)
    rundir.check_sessions_dir(run_dir)
    _check_trainer(run_dir, spec)
    cores = usable_cores()
    if spec.jobs is not None and spec.jobs > cores:
        store.warn(
            f"jobs={spec.jobs} is more than the {cores} cores this process may use: using {cores}"
        )
        spec = replace(spec, jobs=cores)
    seeds = session_seeds(spec.seed, spec.sessions)
    wanted = [spec.session] if spec.session is not None else list(range(spec.sessions))
    prints = {i: rundir.fingerprint(config, i, seeds[i]) for i in wanted}
    # every refusal (a foreign session file) comes before this invocation writes anything
    raws = {
        i: r for i in wanted if (r := store.load_session(run_dir, i, spec, prints[i])) is not None
    }
    todo = {i: seeds[i] for i in wanted if i not in raws}

    io.write_text(run_dir / "config.yaml", yaml.safe_dump(config, sort_keys=False))
    started = provenance.now()
    t0 = time.perf_counter()
    commit = provenance.git_commit()  # the code as it was when this run started
    history = provenance.earlier_runs(run_dir / "run.json")  # before this invocation's own
    invocation = {
        "status": "running",
        "command": command,
        "trainer": trainer(spec),
        "git_commit": commit,
        "started": started.isoformat(timespec="seconds"),
        "pid": os.getpid(),
    }
    io.write_json(run_dir / "run.json", {**invocation, "history": history})

    if spec.checkpoint_every:
        spec = replace(spec, checkpoint_dir=str(run_dir / SESSIONS_DIR))
    if spec.log == "tensorboard":
        spec = replace(spec, log_dir=str(run_dir / tblog.TB_DIR))
    return _Job(spec, run_dir, config, command, wanted, prints, raws, todo, started, t0, commit,
                history)  # fmt: skip


def _finish(job: _Job) -> dict:
    """The run folder's records and ``run.json``, from every session of the run."""
    spec, run_dir = job.spec, job.run_dir
    ordered = [store.session_records(spec, job.raws[i]) for i in job.wanted]
    per_session = []
    if spec.scenario.episodic:
        per_session = [
            {
                "session": r["session"],
                **metrics.learning_metrics(r["episodes"]["return"], r["episodes"]["goal"]),
            }
            for r in ordered
        ]
    summary = {
        "status": "finished",
        "command": job.command,
        "git_commit": job.commit,
        "versions": provenance.package_versions(),
        "machine": provenance.machine(),
        "started": job.started.isoformat(timespec="seconds"),
        "finished": provenance.now().isoformat(timespec="seconds"),
        "wall_seconds": round(time.perf_counter() - job.t0, 3),
        "cpu_count": os.cpu_count(),
        "engine": spec.engine,
        "trainer": trainer(spec),
        "sessions_resumed": sorted(set(job.wanted) - set(job.todo)),
        "spec": asdict(spec),
        "sessions": per_session,
    }
    if spec.design is not None:
        summary["design"] = spec.design.as_dict()
    resumes = store.read_resumes(run_dir / SESSIONS_DIR)
    if resumes:  # sessions continued from a checkpoint, when and by which code
        summary["checkpoint_resumes"] = resumes
    if job.history:  # a resumed run keeps who trained its sessions before, and when
        summary["history"] = job.history
    summary["files"] = store.write_records(run_dir, spec, ordered)
    io.write_json(run_dir / "run.json", summary)
    return summary


def _check_trainer(run_dir: Path, spec: RunSpec) -> None:
    """Refuse to go on with a deep run's saved sessions on another engine than trained them.

    A run.json without ``trainer`` predates the fast deep engine: its deep sessions were
    trained by stable-baselines3, whatever its ``engine`` says (``fast`` then meant that)."""
    import json

    if spec.declared.family != "deep":
        return
    sessions = run_dir / SESSIONS_DIR
    if not sessions.is_dir() or not any(
        p.suffix in (".npz", ".ckpt") or p.name.endswith(".ckpt.xz") for p in sessions.iterdir()
    ):
        return
    try:
        rec = json.loads((run_dir / "run.json").read_text())
    except (OSError, ValueError):
        return
    sb3 = spec.declared.trainer or trainer(spec)
    found = rec.get("trainer") or next(
        (h.get("trainer") for h in rec.get("history", []) if h.get("trainer")), sb3
    )
    now = trainer(spec)
    if found != now:
        other = "fast" if found == LOCKSTEP_TRAINER else "gym"
        raise RunDirError(
            f"{run_dir}: its saved sessions were trained by {found}, this run trains with "
            f"{now}: rerun it with engine={other} (setting engine: {other} in its config.yaml "
            "if it says otherwise), or choose another out= or fresh=true"
        )
