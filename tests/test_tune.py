"""``ctrl-bench tune`` (ctrl_bench/tune.py): an Optuna study on a real SQLite file whose trials
are ordinary run folders; resume, processes sharing one storage, a killed process's trial,
pruning between sessions, the best trial's overrides, and the refusals before any trial."""

import argparse
import json
import os
import shlex
import signal
import subprocess
import sys
import time

import pytest
from conftest import ROOT

optuna = pytest.importorskip("optuna")

from ctrl_bench import tune  # noqa: E402

BASE = ["env=pendulum", "algo=pctql", "episodes=5"]
SPACE = """\
omega: {type: float, low: 0.0, high: 0.5}
algo.alpha: {type: float, low: 0.1, high: 0.9}
algo.epsilon: {type: float, low: 1.0e-3, high: 0.2, log: true}
"""


def parser():
    ap = argparse.ArgumentParser(prog="ctrl-bench")
    tune.add_parser(ap.add_subparsers(dest="command", required=True))
    return ap


def run_tune(*args) -> int:
    return tune.main(parser().parse_args(["tune", *map(str, args)]))


def load(db, name):
    return optuna.load_study(study_name=name, storage=f"sqlite:///{db}")


def subprocess_tune(*args, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "ctrl_bench.tune", *map(str, args)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
        **kw,
    )


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A study of 2 trials x 2 sessions, then resumed with 1 more trial from its name alone."""
    root = tmp_path_factory.mktemp("tune")
    space = root / "space.yaml"
    space.write_text(SPACE)
    out = root / "s"
    rc = run_tune("--space", space, "--study", "s", "--out", out, "--trials", 2, "--sessions", 2,
                  "--pruner", "none", *BASE)  # fmt: skip
    assert rc == 0
    first = [t.number for t in load(out / "s.db", "s").trials]
    assert run_tune("--study", "s", "--out", out, "--trials", 1) == 0  # resumed: no --space
    return {"out": out, "db": out / "s.db", "space": space, "first": first}


def test_a_study_runs_its_trials_into_run_folders_and_resumes(study):
    from ctrl_bench import results, stats, tables

    s = load(study["db"], "s")
    assert study["first"] == [0, 1]
    assert [t.number for t in s.trials] == [0, 1, 2]
    assert all(t.state.name == "COMPLETE" for t in s.trials)
    for t in s.trials:
        folder = study["out"] / t.user_attrs["folder"]
        assert folder.name == f"trial_{t.number:04d}"
        runs = results.find_runs(folder)  # one ordinary run folder per session, session=K
        assert [r.config["session"] for r in runs] == [0, 1]
        assert {r.config["omega"] for r in runs} == {t.params["omega"]}
        values = [tables.session_metrics(r)["J_avg"].iloc[0] for r in runs]
        assert t.value == pytest.approx(stats.mean_std(values)[0])  # as the study table reads
        assert sorted(t.intermediate_values) == [1, 2]
    page = (study["out"] / "tune.html").read_text()
    assert "Optimisation history" in page and "trial_0002" in page


def test_a_trials_session_config_is_what_composing_its_overrides_gives(study):
    import yaml

    import ctrl_bench

    t = load(study["db"], "s").trials[0]
    run_dir = study["out"] / t.user_attrs["folder"] / "session_0001"
    held = yaml.safe_load((run_dir / "config.yaml").read_text())
    job = [*t.user_attrs["overrides"], "session=1", f"out={run_dir}"]
    assert held == ctrl_bench.compose(job)
    command = json.loads((run_dir / "run.json").read_text())["command"]
    assert command[:2] == ["ctrl-bench", "run"] and "session=1" in command


def test_best_prints_overrides_ctrl_bench_run_accepts_and_reproduces(study, capsys, tmp_path):
    import ctrl_bench
    from ctrl_bench import run as runner

    capsys.readouterr()
    assert run_tune("--best", "--study", "s", "--out", study["out"]) == 0
    line = capsys.readouterr().out.strip()
    assert "\n" not in line
    best = load(study["db"], "s").best_trial
    words = shlex.split(line)
    assert words[: len(BASE)] == BASE and "sessions=2" in words
    cfg = ctrl_bench.compose([*words, "jobs=1", f"out={tmp_path}"])  # validates
    assert cfg["omega"] == best.params["omega"]
    assert cfg["algo"]["alpha"] == best.params["algo.alpha"]
    summary = runner.run(ctrl_bench.build_spec(cfg), tmp_path, cfg, quiet=True)
    mean = sum(s["J_avg"] for s in summary["sessions"]) / len(summary["sessions"])
    assert mean == pytest.approx(best.value)  # the same sessions, trained again


def test_report_reads_the_study_folder(study):
    from ctrl_bench import report

    page = report.build(study["out"]).lower()
    assert "trial_0000/session_0000" in page and "trial_0002/session_0001" in page


def test_two_processes_on_one_storage_run_disjoint_trials(tmp_path):
    space = tmp_path / "space.yaml"
    space.write_text(SPACE)
    db = tmp_path / "p.db"
    args = ["--space", space, "--study", "p", "--storage", f"sqlite:///{db}", "--out", tmp_path,
            "--trials", 2, "--sessions", 1, *BASE]  # fmt: skip
    procs = [subprocess_tune(*args) for _ in range(2)]
    for p in procs:
        _out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    trials = load(db, "p").trials
    assert sorted(t.number for t in trials) == [0, 1, 2, 3]
    assert all(t.state.name == "COMPLETE" for t in trials)
    assert len({t.user_attrs["folder"] for t in trials}) == 4
    assert len({json.dumps(t.params, sort_keys=True) for t in trials}) == 4
    for t in trials:
        assert (tmp_path / t.user_attrs["folder"] / "session_0000" / "episodes.csv").is_file()


def test_a_killed_process_leaves_its_trial_failed_and_its_retry_resumes_it(tmp_path):
    space = tmp_path / "space.yaml"
    space.write_text(SPACE)
    out = tmp_path / "k"
    p = subprocess_tune("--space", space, "--study", "k", "--out", out, "--trials", 1,
                        "--sessions", 2, "--heartbeat", 1, "--pruner", "none", "env=pendulum",
                        "algo=pctql", "episodes=2000")  # fmt: skip
    first = out / "trial_0000" / "session_0000" / "run.json"
    deadline = time.monotonic() + 90
    while not (first.exists() and json.loads(first.read_text()).get("status") == "finished"):
        assert p.poll() is None, p.communicate()[1]
        assert time.monotonic() < deadline, "the first session did not finish"
        time.sleep(0.1)
    os.kill(p.pid, signal.SIGKILL)  # mid-trial: its second session is training
    p.communicate()
    trial = load(out / "k.db", "k").trials[0]
    assert trial.state.name == "RUNNING"  # nobody has noticed yet
    time.sleep(2.5)  # past the grace period (twice the heartbeat) of its last beat
    assert run_tune("--study", "k", "--out", out, "--trials", 1, "--heartbeat", 1) == 0
    trials = load(out / "k.db", "k").trials
    assert [t.state.name for t in trials] == ["FAIL", "COMPLETE"]
    retry = trials[1]
    assert retry.system_attrs["failed_trial"] == 0 and retry.params == trials[0].params
    assert retry.user_attrs["folder"] == "trial_0000"  # the same folder, resumed
    resumed = json.loads(first.read_text())["sessions_resumed"]
    assert resumed == [0]  # the session finished before the kill was kept, not trained again
    assert not (out / "trial_0001").exists()


def test_pruning_stops_a_trial_between_sessions(tmp_path):
    class Always(optuna.pruners.BasePruner):
        def prune(self, study, trial):
            return True

    settings = tune.Settings(
        overrides=[*BASE, "sessions=3"],
        space={"omega": {"type": "float", "low": 0.0, "high": 0.5}},
        metric="J_avg",
        sessions=3,
        out=str(tmp_path),
    )
    study = optuna.create_study(pruner=Always(), direction="maximize")
    study.optimize(lambda t: tune._run_trial(t, settings, settings.params()), n_trials=1)
    t = study.trials[0]
    assert t.state.name == "PRUNED" and t.user_attrs["pruned_after"] == 1
    assert list(t.intermediate_values) == [1]
    assert sorted(p.name for p in (tmp_path / "trial_0000").iterdir()) == ["session_0000"]


BAD_SPACES = {
    "unknown key": ("algo.alpah: {type: float, low: 0.1, high: 0.9}", "did you mean algo.alpha"),
    "low > high": ("omega: {type: float, low: 0.5, high: 0.1}", "low 0.5 > high 0.1"),
    "log, low <= 0": ("omega: {type: float, low: 0.0, high: 0.5, log: true}", "log needs low > 0"),
    "unknown type": ("omega: {type: gaussian, low: 0.0, high: 0.5}", "type 'gaussian'"),
    "empty choices": ("algo.alpha: {type: categorical, choices: []}", "non-empty list"),
    "out of range": ("omega: {type: float, low: 0.0, high: 2.0}", "omega=2.0"),
}


@pytest.mark.parametrize("case", BAD_SPACES, ids=str)
def test_a_bad_space_is_one_line_and_exit_2_before_any_trial(case, tmp_path, capsys):
    text, said = BAD_SPACES[case]
    space = tmp_path / "space.yaml"
    space.write_text(text + "\n")
    out = tmp_path / "s"
    assert run_tune("--space", space, "--study", "s", "--out", out, *BASE) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ctrl-bench: error: ") and said in err, err
    assert not out.exists()  # no database, no trial folder


@pytest.mark.parametrize(
    "flags, said",
    [
        (["--metric", "J_best"], "--metric J_best: not a run metric"),
        (["--storage", "sqlite:////no/such/folder/x.db"], "cannot open it"),
        (["--storage", "nosuchdb://host/x"], "cannot open it"),
        (["--trials", "0"], "--trials 0: must be 1 or more"),
    ],
    ids=["metric", "sqlite-folder", "url-scheme", "trials"],
)
def test_bad_flags_are_one_line_and_exit_2_before_any_trial(flags, said, tmp_path, capsys):
    space = tmp_path / "space.yaml"
    space.write_text(SPACE)
    out = tmp_path / "s"
    assert run_tune("--space", space, "--study", "s", "--out", out, *flags, *BASE) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ctrl-bench: error: ") and said in err, err
    assert not list(out.glob("trial_*"))


def test_the_example_space_files_compose():
    """conf/tune/: each space, with the command its comment prints, passes the checks a study
    makes before its first trial."""
    for name, algo in (("cartpole_ctdqn", "ctdqn"), ("cartpole_dqn", "dqn")):
        path = ROOT / "conf" / "tune" / f"{name}.yaml"
        lines = path.read_text().splitlines()
        command = next(ln for ln in lines if "ctrl-bench tune --space" in ln)
        words = shlex.split(command.lstrip("# "))
        base = [w for w in words if "=" in w and not w.startswith("-")]
        assert f"algo={algo}" in base and "env.id=CartPole-v1" in base
        tune._check_base(tune.load_space(path), *tune._base(None, base, 1))


def test_the_command_line_runs_tune(cli, tmp_path):
    """``ctrl-bench tune`` is wired into the command line: a bad space is one line, exit 2."""
    space = tmp_path / "bad.yaml"
    space.write_text("omega: {type: float, low: 0.5, high: 0.1}\n")
    proc = cli("tune", "--space", space, "--study", "s", "--out", tmp_path / "t", "env=pendulum")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "low" in proc.stderr
