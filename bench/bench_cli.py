"""Benchmark: how long the command line takes to describe itself, beside Python's own start.

    python bench/bench_cli.py [--repeats 21] [--before REV]

Each command runs in a fresh process (``python -m ctrl_bench.cli ...``, what the
``ctrl-bench`` script runs), the commands alternating, ``--repeats`` times; the median wall
time of each is printed in milliseconds beside ``python -c pass`` (the interpreter's start,
which no change here can remove). The target: ``--version``, ``--help`` and an argument error
under 300 ms. ``table --help`` lists the studies (it imports their modules) and has no
target. With ``--before REV`` that commit is checked out into a temporary git worktree and
measured in the same loop (its tree first on ``PYTHONPATH``), so both see the same load.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET_MS = 300.0
# (label, arguments of ctrl-bench or None for `python -c pass`, expected exit code, target)
COMMANDS = (
    ("python -c pass", None, 0, False),
    ("ctrl-bench --version", ["--version"], 0, True),
    ("ctrl-bench --help", ["--help"], 0, True),
    ("ctrl-bench nosuch (argument error)", ["nosuch"], 2, True),
    ("ctrl-bench progress --block x (argument error)", ["progress", "--block", "x"], 2, True),
    ("ctrl-bench table --help", ["table", "--help"], 0, False),
)


def once(tree: Path, args: list[str] | None, expected: int) -> float:
    """Seconds of one fresh process, from a folder outside the tree."""
    cmd = [sys.executable, "-c", "pass"] if args is None else [
        sys.executable, "-m", "ctrl_bench.cli", *args]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}
    with tempfile.TemporaryDirectory() as cwd:
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
    if proc.returncode != expected:
        raise SystemExit(f"{tree}: {' '.join(cmd)} exited {proc.returncode}:\n{proc.stderr}")
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=21)
    ap.add_argument("--before", help="a commit measured beside this checkout")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this checkout": ROOT}
        if args.before:
            before = Path(tmp) / "before"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q",
                            str(before), args.before], check=True)  # fmt: skip
            trees = {f"before ({args.before})": before, **trees}
        try:
            walls = {(t, c[0]): [] for t in trees for c in COMMANDS}
            for _ in range(args.repeats):
                for name, tree in trees.items():
                    for label, cli_args, expected, _target in COMMANDS:
                        walls[(name, label)].append(once(tree, cli_args, expected))
        finally:
            if args.before:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                str(before)], check=False)  # fmt: skip
    print(f"{os.cpu_count()} cores; median wall ms of {args.repeats} fresh processes each")
    width = max(len(c[0]) for c in COMMANDS)
    print(f"{'':{width}}  " + "  ".join(f"{name:>22}" for name in trees))
    for label, _args, _expected, target in COMMANDS:
        cells = []
        for name in trees:
            ms = 1000 * statistics.median(walls[(name, label)])
            cells.append(f"{ms:22.0f}")
        last = 1000 * statistics.median(walls[(list(trees)[-1], label)])
        verdict = ""
        if target:
            ok = last < TARGET_MS
            verdict = f"  {'under' if ok else 'OVER'} {TARGET_MS:.0f} ms"
        print(f"{label:{width}}  " + "  ".join(cells) + verdict)


if __name__ == "__main__":
    main()
