"""The Quickstart's main job and the extension pages' commands, run as printed at tiny budgets
(the budget keys replaced), in subprocesses as a user runs them."""

import re
import shlex
import subprocess
import sys

import pandas as pd
import pytest
from conftest import ROOT

BUDGET = ("sessions", "episodes", "steps", "out", "jobs")
CLI = [sys.executable, "-m", "ctrl_bench.cli"]


def _tiny(words: list[str], out) -> list[str]:
    kept = [w for w in words if w.split("=", 1)[0] not in BUDGET]
    return [*kept, "sessions=1", "episodes=3", "steps=100", "jobs=1", f"out={out}"]  # past warm-up


def test_the_quickstarts_main_job_runs_at_a_tiny_budget(tmp_path):
    """``make demo``'s own commands (read from the Makefile), one session of 3 episodes."""
    recipe = ROOT.joinpath("Makefile").read_text().split("\ndemo:", 1)[1].split("\n\n", 1)[0]
    commands = [ln.strip() for ln in recipe.splitlines()[1:] if ln.strip()]
    assert len(commands) == 2 and all(c.startswith("$(BIN)/ctrl-bench ") for c in commands)
    run, table = (shlex.split(c)[1:] for c in commands)
    out = tmp_path / "demo"
    run = [w if not w.startswith("out=") else f"out={out}" for w in run]
    proc = subprocess.run([*CLI, *run, "sessions=1", "episodes=3"], capture_output=True,
                          text=True, cwd=ROOT)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    table = [str(out) if w == "runs/demo" else w for w in table]
    proc = subprocess.run([*CLI, *table], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    for row in ("QL", "CTQL", "pCTQL"):
        assert f"| {row}" in proc.stdout


def _commands(section: str, end: str) -> list[list[str]]:
    """The ``ctrl-bench run`` commands of a docs section's bash blocks, continuations joined."""
    page = ROOT.joinpath("docs", "extending.md").read_text()
    text = page.split(section, 1)[1].split(end, 1)[0]
    blocks = re.findall(r"```bash\n(.*?)```", text, re.S)
    lines = [ln for b in blocks for ln in b.replace("\\\n", " ").splitlines()]
    return [shlex.split(ln)[2:] for ln in lines if ln.strip().startswith("ctrl-bench run")]


ALGORITHM_COMMANDS = _commands("## Your own algorithm", "### Your own tabular agent")


@pytest.mark.parametrize("words", ALGORITHM_COMMANDS, ids=lambda w: w[1])
def test_the_your_own_algorithm_commands_run(words, tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([*CLI, "run", *_tiny(words, out)], capture_output=True, text=True,
                          cwd=ROOT)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    episodes = pd.read_csv(out / "episodes.csv")
    omega = float(next(w for w in words if w.startswith("omega=")).split("=")[1])
    assert len(episodes) == 3 and (episodes["tutor_share"] > 0).any() == (omega > 0)


def test_the_docs_list_both_algorithm_commands():
    assert len(ALGORITHM_COMMANDS) == 2
