import os

os.environ.setdefault("MPLBACKEND", "Agg")

import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def run_cli(*args, check=False):
    """Run ``ctrl-bench`` in a subprocess, as a user would."""
    proc = subprocess.run(
        [sys.executable, "-m", "ctrl_bench.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"ctrl-bench {' '.join(map(str, args))} failed:\n{proc.stderr}")
    return proc


@pytest.fixture
def cli():
    return run_cli
