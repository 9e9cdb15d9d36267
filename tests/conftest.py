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


def pendulum_scenario(**env):
    """The pendulum scenario as its yaml states it, with ``env`` keys changed
    (``continuous=True``: conf/env/pendulum_continuous.yaml)."""
    from ctrl_bench import compose
    from ctrl_bench.scenarios.pendulum import Pendulum

    name = "pendulum_continuous" if env.pop("continuous", False) else "pendulum"
    shown = {k: str(v).lower() if isinstance(v, bool) else v for k, v in env.items()}
    overrides = [f"env={name}", *(f"env.{k}={v}" for k, v in shown.items())]
    return Pendulum.from_config(compose(overrides, validate=False))


def imports_of(path: Path) -> set[str]:
    """Every module a file imports, at its top or inside a function (and each imported name
    as ``module.name``)."""
    import ast

    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names |= {f"{node.module}.{a.name}" for a in node.names}
    return names


def conf_tutor(name: str, **changes):
    """The tutor ``conf/tutor/NAME.yaml`` builds (its keys changed by ``changes``): the values
    are the yaml's, stated nowhere else."""
    from ctrl_bench import compose
    from ctrl_bench.tutors import TutorSpec

    cfg = compose([f"tutor={name}", *(f"tutor.{k}={v}" for k, v in changes.items())], False)
    return TutorSpec.from_config(cfg["tutor"]).build()


def conf_env(name: str) -> dict:
    """The ``env`` node of ``conf/env/NAME.yaml``, resolved."""
    from ctrl_bench import compose

    return compose([f"env={name}"], validate=False)["env"]


def scenario(name: str, **env):
    """The scenario ``conf/env/NAME.yaml`` builds, with ``env`` keys changed."""
    from ctrl_bench import compose
    from ctrl_bench.config import scenario as build

    shown = {k: str(v).lower() if isinstance(v, bool) else v for k, v in env.items()}
    return build(compose([f"env={name}", *(f"env.{k}={v}" for k, v in shown.items())], False))


class Finished:
    """What a command run in this process left: its exit code, stdout and stderr."""

    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


@pytest.fixture
def in_process_cli(capsys):
    """``ctrl-bench`` in this process (no interpreter start-up per call): ``call(*args,
    check=False)`` returns a :class:`Finished`, as :func:`run_cli`'s process does."""
    from ctrl_bench import cli as cli_mod

    def call(*args, check=False):
        capsys.readouterr()
        try:
            code = cli_mod.main([str(a) for a in args]) or 0
        except SystemExit as e:
            code = e.code
        out, err = capsys.readouterr()
        if check and code != 0:
            raise AssertionError(f"ctrl-bench {' '.join(map(str, args))} failed:\n{err}")
        return Finished(code, out, err)

    return call


def descendants(pid: int) -> list[int]:
    """Every descendant process of ``pid`` (from /proc)."""
    kids: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        kids.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = [], [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie has ended; only its exit status waits)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"
