"""Sessions in parallel processes: one process-pool driver, its progress, and its signals.

Ctrl-C and SIGTERM belong to the parent: workers ignore SIGINT, die with their parent however
it dies, and are killed when the parent stops; what they had finished meanwhile is handed back
to be saved. Progress (episodes done) comes back through a queue and feeds one bar.
"""

from __future__ import annotations

import datetime as _dt
import multiprocessing as mp
import os
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

_PROGRESS_QUEUE = None  # in a worker process: where its progress goes


class QueueProgress:
    """Picklable progress callback: forwards (session, episodes) to the parent process through
    the queue the worker was started with (:func:`_init_worker`)."""

    def __call__(self, session, n):
        _PROGRESS_QUEUE.put((session, n))


def _init_worker(q, parent: int) -> None:
    """A worker: Ctrl-C is the parent's to handle (it stops the workers itself), and the worker
    dies with its parent however the parent dies (SIGKILL included). The parent started it
    with SIGINT and SIGTERM blocked, so neither could land during start-up."""
    global _PROGRESS_QUEUE
    _PROGRESS_QUEUE = q
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent(parent)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


def die_with_parent(parent: int) -> None:
    """Ask the kernel to kill this process when its parent ``parent`` dies (Linux)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before the line above: do not outlive it
        os._exit(1)


def usable_cores() -> int:
    """The cores this process may run on (a SLURM or cgroup limit counts)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class Progress:
    """Sessions and episodes done: a bar on a terminal; without the bar (stderr is a log file,
    or ``quiet``: parallel jobs), one plain line every ``log_every`` seconds, so a short run
    logs nothing and a long background run says how far it got.
    """

    def __init__(
        self, sessions: int, episodes: int, label: str, quiet: bool = False, log_every=300.0
    ):
        from tqdm import tqdm

        self.sessions, self.label, self.total = sessions, label, sessions * episodes
        self.done = self.n = 0
        bar = not quiet and sys.stderr.isatty()
        self.bar = tqdm(
            total=self.total, unit="ep", desc=label, disable=not bar, dynamic_ncols=True
        )
        self.log_every = None if bar else log_every
        self.t0 = self._last = time.monotonic()
        self._postfix()

    def _postfix(self):
        self.bar.set_postfix_str(f"sessions {self.done}/{self.sessions}")

    def episodes(self, session, n):
        self.bar.update(n)
        self.n += n
        now = time.monotonic()
        if self.log_every is not None and now - self._last >= self.log_every:
            self._last = now
            elapsed = _dt.timedelta(seconds=round(now - self.t0))
            print(
                f"{self.label}: {self.n}/{self.total} episodes, sessions {self.done}/"
                f"{self.sessions} done, {elapsed} elapsed",
                file=sys.stderr,
                flush=True,
            )

    def session_done(self):
        self.done += 1
        self._postfix()

    def close(self):
        self.bar.close()


class signals_held:
    """Hold Ctrl-C and SIGTERM back for a moment (they land right after): while a worker
    starts, so that it never sees one before it ignores it; while a session is saved."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __enter__(self):
        self.old = signal.pthread_sigmask(signal.SIG_BLOCK, self.SIGNALS)

    def __exit__(self, *exc):
        signal.pthread_sigmask(signal.SIG_SETMASK, self.old)


class sigterm_as_interrupt:
    """SIGTERM (what ``timeout``, SLURM and systemd send) stops the run as Ctrl-C does."""

    def __enter__(self):
        self.old = None
        if threading.current_thread() is threading.main_thread():
            self.old = signal.signal(signal.SIGTERM, _raise_interrupt)
        return self

    def __exit__(self, *exc):
        if self.old is not None:
            signal.signal(signal.SIGTERM, self.old)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def imap(
    fn: Callable, tasks: Iterable[tuple], jobs: int, progress: Progress, rescued: list | None
) -> Iterator:
    """``fn(*task, QueueProgress())`` for every task in ``jobs`` worker processes, yielding
    each result as its task finishes; tasks are submitted as workers free up (at most ``jobs``
    in flight), so the queue of work does not grow with the number of tasks.

    Every result that came back is yielded before a task's exception is raised. If anything
    stops the loop (Ctrl-C, SIGTERM, an exception), the workers are killed before the exception
    goes on, and the results that had come back meanwhile are put in ``rescued`` for the caller
    to save.
    """
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    pool = ProcessPoolExecutor(
        jobs, mp_context=ctx, initializer=_init_worker, initargs=(q, os.getpid())
    )
    todo = iter(tasks)
    pending: set = set()
    unsaved: set = set()  # finished, not yet handed on
    try:
        while True:
            while len(pending) < jobs and (task := next(todo, None)) is not None:
                with signals_held():  # a worker may start here
                    pending.add(pool.submit(fn, *task, QueueProgress()))
            if not pending:
                break
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            drain(q, progress)
            unsaved = {f for f in done if f.exception() is None}
            for f in list(unsaved):
                yield f.result()
                unsaved.discard(f)
            failed = [f for f in done if f.exception() is not None]
            if failed:
                raise failed[0].exception()
        drain(q, progress)
    except BaseException:  # noqa: B036 - Ctrl-C, SIGTERM, GeneratorExit: stop the workers
        _kill(pool)
        if rescued is not None:
            left = unsaved | {f for f in pending if f.done() and not f.cancelled()}
            rescued += [f.result() for f in left if f.exception() is None]
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        q.close()
        q.join_thread()


def _kill(pool: ProcessPoolExecutor) -> None:
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        if p.is_alive():
            p.kill()
    for p in procs:
        p.join(timeout=5)


def drain(q, progress: Progress):
    while True:
        try:
            session, n = q.get_nowait()
        except queue.Empty:
            return
        progress.episodes(session, n)
