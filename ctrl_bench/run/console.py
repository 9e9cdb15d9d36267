"""What a run says on the console: its one-line errors and exit codes, and its summary line;
shared by the command line and the lockstep launcher (neither imports the other)."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

EXIT_USAGE = 2
EXIT_FAULT = 3  # a numerical fault stopped a session
EXIT_INTERRUPTED = 130  # Ctrl-C or SIGTERM: finished sessions are saved, a rerun resumes


def fail(message: str) -> None:
    print(f"ctrl-bench: error: {message}", file=sys.stderr)
    sys.exit(EXIT_USAGE)


@contextlib.contextmanager
def run_errors(where: str = ""):
    """A run's refusals (exit 2), interruption (130) and numerical fault (3), each one line;
    ``where`` prefixes the fault (the run folder, when the fault does not name it)."""
    from ctrl_bench.checks import NumericalFault
    from ctrl_bench.run import Interrupted, RunDirError

    try:
        yield
    except RunDirError as e:
        fail(str(e))
    except Interrupted as e:
        print(f"ctrl-bench: {e}", file=sys.stderr, flush=True)
        sys.exit(EXIT_INTERRUPTED)
    except NumericalFault as e:
        print(f"ctrl-bench: error: {where}{e}", file=sys.stderr)
        sys.exit(EXIT_FAULT)


def run_set_aside(jobs: list[dict], workers: int | None) -> None:
    """The jobs the lockstep launcher (``hydra_plugins.ctrl_bench_lockstep``) set aside,
    trained together; one summary line per job, the errors and exit codes of a single run."""
    from ctrl_bench.run import run_many

    with run_errors():  # run_many's faults name their run folder
        summaries = run_many(jobs, workers)
    for job, summary in zip(jobs, summaries, strict=True):
        print(summary_line(job["run_dir"], summary), flush=True)


def summary_line(run_dir: Path, summary: dict) -> str:
    import numpy as np

    s = summary["sessions"]
    if not s:  # a scenario of its own records (no episodes): where they are, and the time
        return f"{run_dir}: {', '.join(summary.get('files', []))}, {summary['wall_seconds']:.1f} s"
    e_t = [x["E_t"] for x in s if x["E_t"] is not None]
    j = np.mean([x["J_avg"] for x in s])
    et = f"{np.mean(e_t):.0f} ({len(e_t)}/{len(s)} sessions)" if e_t else "N.A."
    return f"{run_dir}: J_avg {j:.1f}, E_t {et}, {summary['wall_seconds']:.1f} s"
