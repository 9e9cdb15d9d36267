"""The command line as installed and started (#48 items 17-21): what ``--version`` imports,
Hydra's shell completion of ``run``, sweep folder names and the console of a sweep, a table's
arguments and its scale note, Ray on a cluster that is already running, the configs inside
the wheel and found there."""

import ast
import contextlib
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import pytest
from conftest import ROOT, run_cli

HEAVY = ("torch", "hydra", "gymnasium", "stable_baselines3", "matplotlib", "numba")
TINY = ("env=pendulum", "sessions=1", "episodes=5")


def _imported(*argv: str) -> list[str]:
    """The heavy modules a fresh process has imported after ``import ctrl_bench.cli`` and
    ``main(argv)`` (which exits: version, help, an argument error)."""
    code = (
        "import sys, ctrl_bench.cli as c\n"
        "try:\n    c.main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r}))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=ROOT
    )
    return ast.literal_eval(proc.stdout.strip().splitlines()[-1])


# --- 17. the command line starts in a fraction of a second -------------------------------------


@pytest.mark.parametrize(
    "argv", [["--version"], ["--help"], [], ["nosuch"], ["progress", "--block", "x"]]
)
def test_version_help_and_argument_errors_import_nothing_heavy(argv):
    assert _imported(*argv) == []


def test_a_command_s_help_lists_the_studies_without_torch(cli):
    proc = cli("table", "--help", check=True)
    assert "5.1" in proc.stdout and "study" in proc.stdout and "calibration" in proc.stdout
    assert "5.6" in cli("plot", "--help", check=True).stdout
    assert "5.1" in cli("report", "--help", check=True).stdout
    assert "torch" not in _imported("table", "--help")


def test_the_envs_register_once_gymnasium_is_imported_in_either_order():
    for code in (
        "import ctrl_bench, sys; assert 'gymnasium' not in sys.modules; import gymnasium as g",
        "import gymnasium as g, ctrl_bench",
        "import ctrl_bench; import gymnasium.envs.registration as r; import gymnasium as g",
    ):
        check = f"{code}; g.spec('ctrl_bench/Herding-v0'); g.spec('ctrl_bench/ItalyEpidemic-v0')"
        subprocess.run([sys.executable, "-c", check], check=True, cwd=ROOT)


def test_the_subcommands_are_one_table(cli):
    from ctrl_bench import cli as module

    listed = cli("--help", check=True).stdout
    assert "{" + ",".join(module.SUBCOMMANDS) + "}" in listed


# --- 18. Hydra's shell completion of run's overrides -------------------------------------------


def _query(line: str) -> list[str]:
    proc = subprocess.run(
        [sys.executable, "-m", "ctrl_bench.cli", "-sc", "query=bash"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "COMP_LINE": line, "COMP_POINT": str(len(line))},
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.split()


def test_run_prints_hydra_s_bash_completion_script(cli):
    proc = cli("run", "-sc", "install=bash", check=True)
    assert "hydra_bash_completion()" in proc.stdout
    # registered for the program, not for "ctrl-bench run" (two commands)
    assert proc.stdout.rstrip().endswith("-F hydra_bash_completion ctrl-bench")
    assert 'eval "$(ctrl-bench run -sc install=bash)"' in cli("run", "--hydra-help").stdout


def test_completion_queries_give_the_groups_options_keys_and_commands():
    assert {"env=pendulum", "env=lunar"} <= set(_query("ctrl-bench run env="))
    assert "omega=" in _query("ctrl-bench run env=pendulum om")
    assert {"algo=", "algo."} <= set(_query("ctrl-bench run -m al"))
    assert _query("ctrl-bench r") == ["run", "report"]
    assert _query("ctrl-bench table ") == []  # the shell's own completion: file names


def test_the_installed_script_completes_in_bash():
    exe = Path(sys.executable).parent / "ctrl-bench"
    if not exe.exists() or shutil.which("bash") is None:
        pytest.skip("no ctrl-bench script beside this Python, or no bash")
    script = (
        'eval "$(ctrl-bench run -sc install=bash)"; COMP_LINE="ctrl-bench run env=pe"; '
        'COMP_POINT=${#COMP_LINE}; COMP_CWORD=2; hydra_bash_completion; echo "${COMPREPLY[@]}"'
    )
    env = {**os.environ, "PATH": f"{exe.parent}{os.pathsep}{os.environ['PATH']}"}
    proc = subprocess.run(["bash", "-c", script], capture_output=True, text=True, env=env)
    assert proc.stdout.split() == ["env=pendulum", "env=pendulum_continuous"], proc.stderr


# --- 19. folder names, a sweep's console, the table's arguments and its scale ------------------


def test_the_sweeper_keeps_a_value_as_typed():
    from hydra_plugins.ctrl_bench_sweeper import as_typed

    assert as_typed(r"env.id=highway_env\:highway-fast-v0") == "env.id=highway_env:highway-fast-v0"
    assert as_typed(r"env.kwargs.name=a\ b") == "env.kwargs.name=a b"
    assert as_typed(r"env.kwargs.x=a\,b") == r"env.kwargs.x=a\,b"  # a,b would be a sweep
    assert as_typed("algo=ql") == "algo=ql"
    assert as_typed('env.id="Ünï-v0"') == 'env.id="Ünï-v0"'


def _sweeper(root: Path):
    from omegaconf import OmegaConf

    from hydra_plugins.ctrl_bench_sweeper import CtrlBenchSweeper

    sweeper = CtrlBenchSweeper(max_batch_size=None)
    named = {"kv_sep": "=", "item_sep": ",", "exclude_keys": ["out"]}
    sweeper.config = OmegaConf.create(
        {"hydra": {"sweep": {"dir": str(root)}, "job": {"config": {"override_dirname": named}}}}
    )
    return sweeper


def test_a_sweep_begun_under_hydra_s_names_resumes_its_folders(tmp_path):
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(["algo=ql,ctql", "env.id=a:b"])
    assert _sweeper(tmp_path).split_arguments(parsed, None) == [
        [["algo=ql", "env.id=a:b"], ["algo=ctql", "env.id=a:b"]]
    ]
    (tmp_path / r"algo=ql,env.id=a\:b").mkdir()  # begun by an earlier ctrl-bench
    assert _sweeper(tmp_path).split_arguments(parsed, None) == [
        [["algo=ql", r"env.id=a\:b"], ["algo=ctql", "env.id=a:b"]]
    ]


def test_a_sweep_s_folders_carry_no_backslash_and_each_job_says_it_starts(cli, tmp_path):
    proc = cli(
        "run",
        "-m",
        "hydra/launcher=basic",  # in this process: a gymnasium env at its cost once
        "env=gym",
        "env.id=gymnasium.envs.classic_control:CartPole-v1",
        "tutor=cartpole_lqr",
        "algo=tutor",
        "sessions=1",
        "episodes=1",
        f"out={tmp_path}",
        check=True,
    )
    [folder] = [p.name for p in tmp_path.iterdir() if p.is_dir()]
    typed = "env.id=gymnasium.envs.classic_control:CartPole-v1"  # Hydra's: control\:CartPole
    assert folder == f"algo=tutor,{typed},env=gym,tutor=cartpole_lqr"
    start, summary = proc.stdout.splitlines()
    assert start == f"{tmp_path / folder}: starts, 1 session x 1 episode x 500 steps"
    assert summary.startswith(f"{tmp_path / folder}: J_avg")


def test_under_a_pipe_each_job_s_start_comes_before_any_end(tmp_path):
    cmd = [sys.executable, "-m", "ctrl_bench.cli", "run", "-m", "algo=ql,ctql", *TINY,
           f"out={tmp_path}"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    first = proc.stdout.readline()
    rest = proc.stdout.read().splitlines()
    assert proc.wait() == 0
    assert "starts, 1 session x 5 episodes x" in first
    lines = [first.rstrip("\n"), *rest]
    assert sum("starts," in line for line in lines) == 2 and len(lines) == 4
    for algo in ("ql", "ctql"):
        mine = [i for i, line in enumerate(lines) if f"algo={algo}," in line]
        assert "starts," in lines[mine[0]] and "J_avg" in lines[mine[1]]


@pytest.fixture(scope="module")
def reduced(tmp_path_factory):
    """Table 5.1's QL and CTQL rows at S = 2, E = 20 (the demo's kind: another scale)."""
    out = tmp_path_factory.mktemp("reduced")
    run_cli("run", "-m", "row=ql,ctql", "env=pendulum", "env.reward=prize", "sessions=2",
            "episodes=20", f"out={out}", check=True)  # fmt: skip
    return out


def test_table_without_a_study_is_the_generic_study(cli, reduced):
    proc = cli("table", "--runs", reduced, "--stats", "welch", check=True)
    assert proc.stdout == cli("table", "study", "--runs", reduced, "--stats", "welch").stdout


def test_a_thesis_table_of_another_scale_says_so(cli, reduced):
    note = (
        "These runs are at S = 2, E = 20; the thesis's values beside them at S = 10, "
        "E = 10,000: another scale, compare with care."
    )
    assert note in cli("table", "5.1", "--runs", reduced, "--paper", check=True).stdout
    assert "another scale" not in cli("table", "5.1", "--runs", reduced, check=True).stdout
    # the committed tables are at the thesis's scale: no note
    assert "another scale" not in (ROOT / "results" / "tabular" / "table5_1.md").read_text()


@pytest.mark.parametrize(
    "command", [["table"], ["table", "study"], ["plot", "5.6"], ["report"], ["progress"], ["eval"]]
)
def test_runs_naming_a_file_says_it_is_a_file(cli, command):
    proc = cli(*command, "--runs", ROOT / "README.md")
    assert proc.returncode == 2
    assert proc.stderr.strip() == (
        f"ctrl-bench: error: --runs {ROOT / 'README.md'}: is a file, not a folder; name the "
        "folder the runs are in"
    )


def test_an_override_hydra_cannot_read_is_one_line_with_its_quoting(cli, tmp_path):
    proc = cli("run", "env=gym", "env.id=Ünï-v0", f"out={tmp_path / 'r'}")
    assert proc.returncode == 2
    assert proc.stderr.strip() == (
        "ctrl-bench: error: env.id=Ünï-v0: Hydra's override grammar cannot read 'Ü' unquoted; "
        """quote the value (in the shell too): 'env.id="Ünï-v0"'"""
    )
    proc = cli("run", "algo=[ql", f"out={tmp_path / 'r'}")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert proc.stderr.startswith("ctrl-bench: error: algo=[ql: ")


# --- 20. Ray: a cluster already running --------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def ray_cluster():
    """A one-CPU Ray head started here (`ray start --head --block`, its own ports and temp
    folder), its address; stopped by ending that process and its group (their ids only)."""
    pytest.importorskip("hydra_plugins.hydra_ray_launcher", reason="pip install -e '.[ray]'")
    ray = shutil.which("ray", path=str(Path(sys.executable).parent)) or shutil.which("ray")
    if ray is None:
        pytest.skip("no ray command")
    port, client, agent = _free_port(), _free_port(), _free_port()
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths have a limit
    cmd = [ray, "start", "--head", "--block", "--num-cpus", "1", "--port", str(port),
           f"--ray-client-server-port={client}", f"--dashboard-agent-listen-port={agent}",
           "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp}"]  # fmt: skip
    head = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    address = f"127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 90
        while True:  # up once a driver can join it
            up = subprocess.run(
                [
                    sys.executable,
                    "-c",
                    f"import ray; ray.init(address={address!r}); ray.shutdown()",
                ],
                capture_output=True,
            )
            if up.returncode == 0:
                break
            if head.poll() is not None or time.monotonic() > deadline:
                pytest.skip(f"a Ray head cannot start here: {up.stderr.decode()[-300:]}")
            time.sleep(2)
        yield address
    finally:
        head.terminate()  # --block: Ray stops the processes it started
        try:
            head.wait(60)
        except subprocess.TimeoutExpired:
            head.kill()
        with contextlib.suppress(ProcessLookupError):
            os.killpg(head.pid, 9)  # what is left of the group this fixture started
        shutil.rmtree(temp, ignore_errors=True)


def test_a_sweep_joins_a_ray_cluster_already_running(cli, ray_cluster, tmp_path, monkeypatch):
    monkeypatch.setenv("RAY_ADDRESS", ray_cluster)  # address=auto finds this cluster, no other
    proc = cli(
        "run",
        "-m",
        "hydra/launcher=ray_cluster",
        "hydra.launcher.ray.init.address=auto",
        "algo=ql,ctql",
        *TINY,
        f"out={tmp_path}",
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    for algo in ("ql", "ctql"):
        run = json.loads((tmp_path / f"algo={algo},env=pendulum" / "run.json").read_text())
        assert run["status"] == "finished"


# --- 21. the configs inside the package --------------------------------------------------------


def test_the_config_lookup_falls_back_to_the_package(monkeypatch, tmp_path):
    from ctrl_bench import paths

    assert paths.conf_dir() == ROOT / "conf"  # a checkout: its own conf/
    packaged = tmp_path / "ctrl_bench" / "conf"
    packaged.mkdir(parents=True)
    (packaged / "config.yaml").write_text("a: 1\n")
    monkeypatch.setattr(paths, "SOURCE_CONF", tmp_path / "conf")  # no conf/ beside it
    monkeypatch.setattr(paths, "PACKAGED_CONF", packaged)
    assert paths.conf_dir() == packaged
    assert paths.project_root() == packaged.parent
    (packaged / "config.yaml").unlink()
    with pytest.raises(paths.ConfNotFound) as e:
        paths.conf_dir()
    assert str(tmp_path / "conf") in str(e.value) and str(packaged) in str(e.value)


def test_without_configs_a_command_is_one_line(monkeypatch, tmp_path, capsys):
    from ctrl_bench import cli, paths

    monkeypatch.setattr(paths, "SOURCE_CONF", tmp_path / "a")
    monkeypatch.setattr(paths, "PACKAGED_CONF", tmp_path / "b")
    for argv in (["run", "algo=ql", f"out={tmp_path / 'r'}"], ["run", "-sc", "install=bash"]):
        with pytest.raises(SystemExit) as e:
            cli.main(argv)
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "no config folder: looked for config.yaml in" in err
        assert str(tmp_path / "a") in err and str(tmp_path / "b") in err


def test_no_module_computes_its_own_config_folder():
    for path in (ROOT / "ctrl_bench").rglob("*.py"):
        if path.name != "paths.py":
            assert '/ "conf"' not in path.read_text(), path


def test_the_listed_packages_are_every_package():
    tomllib = pytest.importorskip("tomllib")
    from setuptools import find_namespace_packages

    listed = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = find_namespace_packages(where=str(ROOT), include=["ctrl_bench*", "hydra_plugins*"])
    found = {p for p in found if "__pycache__" not in p}
    assert set(listed["packages"]) == found | {"ctrl_bench.conf"}
    assert listed["package-dir"] == {"ctrl_bench.conf": "conf"}


def test_the_wheel_ships_the_configs(tmp_path):
    src = tmp_path / "src"  # a copy: no build/ in the checkout, nothing stale in the wheel
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src)
    skip = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("ctrl_bench", "hydra_plugins", "conf"):
        shutil.copytree(ROOT / name, src / name, ignore=skip)
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
           str(src), "-w", str(tmp_path / "dist")]  # fmt: skip
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    except subprocess.TimeoutExpired:
        pytest.skip("building the wheel takes over 3 minutes here")
    if proc.returncode != 0:
        pytest.skip(f"cannot build a wheel here: {proc.stderr[-300:]}")
    [wheel] = (tmp_path / "dist").glob("ctrl_bench-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    confs = {
        f"ctrl_bench/conf/{p.relative_to(ROOT / 'conf')}" for p in (ROOT / "conf").rglob("*.yaml")
    }
    assert confs and confs <= names, sorted(confs - names)
    modules = {
        str(p.relative_to(ROOT))
        for top in ("ctrl_bench", "hydra_plugins")
        for p in (ROOT / top).rglob("*.py")
    }
    assert modules <= names, sorted(modules - names)
    data = {str(p.relative_to(ROOT)) for p in (ROOT / "ctrl_bench" / "data").rglob("*.*")}
    assert data <= names, sorted(data - names)
    assert "hydra_plugins/__init__.py" not in names  # a namespace Hydra's other plugins share
