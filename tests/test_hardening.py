"""Faults a hostile user can cause: sweeps, concurrent writers, foreign session files, bad
input, signals, damaged folders. Each fault gets one line and a clear exit code, and nothing
that was finished is lost."""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import ROOT, alive, descendants

from ctrl_bench import __version__, io
from ctrl_bench import cli as cli_mod
from ctrl_bench.run import orchestrate, pool, provenance, rundir, session_seeds

TINY = ["algo=ql", "sessions=2", "episodes=20", "jobs=1", "seed=0"]
SLOW = ["algo=pctql", "engine=gym", "episodes=150", "steps=200", "seed=7"]  # seconds a session


def _one_line(proc_or_err) -> str:
    err = proc_or_err if isinstance(proc_or_err, str) else proc_or_err.stderr
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def _wait_for(path: Path, proc, timeout=120.0):
    t0 = time.monotonic()
    while not path.exists():
        assert proc.poll() is None, "the run ended before it could be interrupted"
        assert time.monotonic() - t0 < timeout, f"{path} never appeared"
        time.sleep(0.05)


def _popen(args, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "ctrl_bench.cli", *map(str, args)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


@pytest.fixture
def cli(in_process_cli):
    """``ctrl-bench`` in this process (conftest's in_process_cli)."""
    return in_process_cli


# --- 1. sweeps over keys that change records ---------------------------------------------------


def test_a_sweep_over_seed_gives_each_job_its_own_folder(cli, tmp_path):
    cli("run", "-m", "seed=0,1", *TINY[:-1], f"out={tmp_path}", check=True)
    dirs = sorted(p.name for p in tmp_path.iterdir() if p.is_dir())
    assert dirs == ["algo=ql,seed=0", "algo=ql,seed=1"]
    import yaml

    for seed in (0, 1):
        cfg = yaml.safe_load((tmp_path / f"algo=ql,seed={seed}" / "config.yaml").read_text())
        assert cfg["seed"] == seed
    a, b = (tmp_path / d / "episodes.csv" for d in dirs)
    assert a.read_bytes() != b.read_bytes()


def test_an_unswept_seed_names_no_folder_and_a_key_that_cannot_change_records_is_refused(
    cli, tmp_path
):
    cli("run", "-m", "algo=ql,ctql", "sessions=1", "episodes=5", "seed=3", f"out={tmp_path}/a",
        check=True)  # fmt: skip
    assert sorted(p.name for p in (tmp_path / "a").iterdir() if p.is_dir()) == [
        "algo=ctql",
        "algo=ql",
    ]
    proc = cli("run", "-m", "jobs=1,2", "algo=ql", "sessions=1", "episodes=5", f"out={tmp_path}/b")
    assert proc.returncode == 2 and "jobs is swept" in _one_line(proc)


# --- 2. one live process per run folder --------------------------------------------------------


def test_a_second_process_is_refused_naming_the_holder_and_fresh_deletes_nothing(cli, tmp_path):
    out = tmp_path / "run"
    cli("run", *TINY, f"out={out}", check=True)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != ".lock"}
    with rundir.RunLock(out, ["ctrl-bench", "run", "held-by-test"]):
        proc = cli("run", *TINY[:-1], "seed=1", "fresh=true", f"out={out}")
        assert proc.returncode == 2
        line = _one_line(proc)
        assert "in use by another ctrl-bench process" in line and f"pid {os.getpid()}" in line
    after = {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != ".lock"}
    assert after == before  # fresh=true removed nothing from the held folder


def test_the_lock_of_a_killed_holder_is_taken_over(cli, tmp_path):
    out = tmp_path / "run"
    hold = (
        "import sys, time\nfrom pathlib import Path\nfrom ctrl_bench.run import rundir\n"
        "with rundir.RunLock(Path(sys.argv[1]), ['holder']):\n"
        "    print('held', flush=True)\n    time.sleep(600)\n"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", hold, str(out)], cwd=ROOT, stdout=subprocess.PIPE, text=True
    )
    assert holder.stdout.readline().strip() == "held"
    proc = cli("run", *TINY, f"out={out}")
    assert proc.returncode == 2 and f"pid {holder.pid}" in _one_line(proc)  # held: refused
    holder.kill()
    holder.wait()
    assert "holder" in (out / rundir.LOCK_FILE).read_text()  # the dead holder's line is left
    cli("run", *TINY, f"out={out}", check=True)  # ... but its lock went with it
    assert (out / "episodes.csv").exists()


# --- 3. a session file knows what produced it --------------------------------------------------


def test_a_session_file_of_another_seed_is_refused_naming_it(cli, tmp_path):
    cli("run", *TINY, f"out={tmp_path}/a", check=True)
    cli("run", *TINY[:-1], "seed=1", f"out={tmp_path}/b", check=True)
    foreign = tmp_path / "a" / "sessions" / "session_0001.npz"
    shutil.copy(tmp_path / "b" / "sessions" / "session_0001.npz", foreign)
    proc = cli("run", *TINY, f"out={tmp_path}/a")
    assert proc.returncode == 2
    line = _one_line(proc)
    assert str(foreign) in line and "another config or seed" in line


@pytest.mark.parametrize("damage", ["truncated", "empty"])
def test_a_damaged_session_file_is_redone_with_one_warning(cli, tmp_path, damage):
    cli("run", *TINY, f"out={tmp_path}/whole", check=True)
    cli("run", *TINY, f"out={tmp_path}/hurt", check=True)
    path = tmp_path / "hurt" / "sessions" / "session_0000.npz"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2] if damage == "truncated" else b"")
    proc = cli("run", *TINY, f"out={tmp_path}/hurt")
    assert proc.returncode == 0, proc.stderr
    line = _one_line(proc)
    assert line.startswith("ctrl-bench: warning:") and str(path) in line
    for f in ("episodes.csv", "control.csv", "greedy.csv"):
        assert (tmp_path / "hurt" / f).read_bytes() == (tmp_path / "whole" / f).read_bytes()


def test_fingerprints_ignore_keys_that_cannot_change_records():
    seed = np.random.SeedSequence(0).spawn(2)[1]
    cfg = {"seed": 0, "algo": {"name": "ql"}, "out": "a", "jobs": 1, "fresh": False}
    same = {**cfg, "out": "b", "jobs": 2, "fresh": True, "checkpoint_every": 5, "session": 1}
    assert rundir.fingerprint(cfg, 1, seed) == rundir.fingerprint(same, 1, seed)
    assert rundir.fingerprint(cfg, 1, seed) != rundir.fingerprint({**cfg, "seed": 1}, 1, seed)
    assert rundir.fingerprint(cfg, 1, seed) != rundir.fingerprint(cfg, 0, seed)
    # numbers are compared as numbers; a nested key that cannot change records is left out
    alpha = {**cfg, "algo": {"name": "ql", "alpha": 1}, "env": {"name": "lunar"}}
    same = {**alpha, "algo": {"name": "ql", "alpha": 1.0},
            "env": {"name": "lunar", "checkpoint_every": 5}}  # fmt: skip
    assert rundir.fingerprint(alpha, 1, seed) == rundir.fingerprint(same, 1, seed)
    other = {**cfg, "algo": {"name": "ql", "alpha": 0.5}}
    assert rundir.fingerprint(alpha, 1, seed) != rundir.fingerprint(other, 1, seed)


def test_a_refused_rerun_leaves_the_finished_run_json_as_it_was(cli, tmp_path):
    cli("run", *TINY, f"out={tmp_path}/a", check=True)
    cli("run", *TINY[:-1], "seed=1", f"out={tmp_path}/b", check=True)
    shutil.copy(tmp_path / "b/sessions/session_0001.npz", tmp_path / "a/sessions/session_0001.npz")
    before = (tmp_path / "a" / "run.json").read_bytes()
    assert cli("run", *TINY, f"out={tmp_path}/a").returncode == 2
    assert (tmp_path / "a" / "run.json").read_bytes() == before


def test_packing_takes_finished_runs_only_and_keeps_the_packed_copy(cli, tmp_path):
    runs, packed = tmp_path / "runs", tmp_path / "packed"
    cli("run", *TINY, f"out={runs}/ql", check=True)
    pack = [sys.executable, str(ROOT / "results" / "pack_runs.py"), str(runs), str(packed)]
    subprocess.run(pack, check=True, capture_output=True)
    good = (packed / "ql" / "episodes.csv.gz").read_bytes()
    for name in ("episodes.csv", "control.csv", "greedy.csv"):  # a rerun that was stopped:
        (runs / "ql" / name).unlink()
    run = json.loads((runs / "ql" / "run.json").read_text())
    (runs / "ql" / "run.json").write_text(json.dumps({**run, "status": "interrupted"}))
    proc = subprocess.run(pack, check=True, capture_output=True, text=True)
    assert "not finished (interrupted)" in proc.stderr
    assert (packed / "ql" / "episodes.csv.gz").read_bytes() == good


# --- 4. a checkpoint never runs code -----------------------------------------------------------


class _Payload:
    """Unpickling this runs ``os.system(arg)``: a command that creates a marker file."""

    def __init__(self, arg):
        self.arg = arg

    def __reduce__(self):
        return (os.system, (self.arg,))


def test_the_runner_and_progress_refuse_a_checkpoint_carrying_code(cli, tmp_path):
    import torch

    deep = ["env=pendulum", "algo=ctdqn", "sessions=1", "episodes=4", "steps=30", "jobs=1",
            "algo.net_arch=[8]", "algo.buffer_size=500", "algo.batch_size=8",
            "checkpoint_every=2"]  # fmt: skip
    out = tmp_path / "run"
    cli("run", *deep, f"out={out}", check=True)
    (out / "sessions" / "session_0000.npz").unlink()  # the session is part-way again ...
    marker = tmp_path / "marker"
    ckpt = out / "sessions" / "session_0000.ckpt"  # ... with a planted checkpoint
    torch.save({"training": {}, "e": 2, "shape": (4, 8), "x": _Payload(f"touch '{marker}'")}, ckpt)
    proc = cli("run", *deep, f"out={out}")
    assert proc.returncode == 2
    assert str(ckpt) in _one_line(proc) and "without running code" in proc.stderr
    proc = cli("progress", "--runs", out)
    assert proc.returncode == 2 and str(ckpt) in _one_line(proc)
    assert not marker.exists()


@pytest.mark.parametrize("engine", ["gym", "fast"])
def test_a_checkpoint_of_another_seed_is_refused_naming_it(cli, tmp_path, monkeypatch, engine):
    from ctrl_bench.agents import ctdqn

    deep = ["env=pendulum", "algo=ctdqn", "sessions=1", "episodes=4", "steps=30", "jobs=1",
            "algo.net_arch=[8]", "algo.buffer_size=500", "algo.batch_size=8",
            "checkpoint_every=2", f"engine={engine}"]  # fmt: skip

    class Stop(Exception):
        pass

    class StopAfterThree(ctdqn.EpisodeRecorder):  # the reference engine's episode end
        def _on_step(self):
            going = super()._on_step()
            if self.e == 3:
                raise Stop
            return going

    seen = []
    real = pool.Progress.episodes

    def stop_after_three(self, session, n):  # the fast engine's episode end
        real(self, session, n)
        seen.append(n)
        if sum(seen) == 3:
            raise Stop

    with monkeypatch.context() as m:  # seed 1 stops after its episode-2 checkpoint
        m.setattr(ctdqn, "EpisodeRecorder", StopAfterThree)
        m.setattr(pool.Progress, "episodes", stop_after_three)
        m.setenv("HYDRA_FULL_ERROR", "1")
        with pytest.raises(Stop):
            cli_mod.main(["run", *deep, "seed=1", f"out={tmp_path}/b"])
    foreign = tmp_path / "b" / "sessions" / "session_0000.ckpt"
    assert foreign.exists()
    cli("run", *deep, "seed=0", f"out={tmp_path}/a", check=True)
    (tmp_path / "a" / "sessions" / "session_0000.npz").unlink()
    planted = tmp_path / "a" / "sessions" / "session_0000.ckpt"
    shutil.copy(foreign, planted)
    proc = cli("run", *deep, "seed=0", f"out={tmp_path}/a")
    assert proc.returncode == 2
    line = _one_line(proc)
    assert str(planted) in line and "another config or seed" in line


def test_a_checkpoint_that_cannot_be_written_is_a_write_error(tmp_path):
    """torch reports a failed write as RuntimeError; the checkpoint writer names the file."""
    code = (
        "import resource, signal, sys, torch\n"
        "from ctrl_bench import io\nfrom ctrl_bench.run import checkpoints\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (10_000, 10_000))\n"
        "try:\n"
        "    checkpoints.save_state(sys.argv[1], {'x': torch.zeros(100_000)})\n"
        "except io.WriteError as e:\n"
        "    print(e)\n"
    )
    target = tmp_path / "session_0000.ckpt"
    proc = subprocess.run(
        [sys.executable, "-c", code, str(target)], cwd=ROOT, capture_output=True, text=True
    )
    assert proc.stdout.startswith(f"cannot write {target}"), proc.stdout + proc.stderr
    assert not target.exists()


# --- 7. one line, exit 2, for every fault of the command line or the folder --------------------


def test_out_naming_a_file_is_refused(cli, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    proc = cli("run", *TINY, f"out={f}")
    assert proc.returncode == 2 and "is a file" in _one_line(proc)


def test_an_unwritable_out_is_refused(cli, tmp_path):
    proc = cli("run", *TINY, "out=/proc/ctrl-bench-cannot-write-here")
    assert proc.returncode == 2 and "cannot create or write" in _one_line(proc)
    if os.geteuid() != 0:  # root writes through permission bits
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        proc = cli("run", *TINY, f"out={ro}/run")
        assert proc.returncode == 2 and "cannot create or write" in _one_line(proc)


def test_a_failing_disk_mid_run_keeps_the_finished_sessions(tmp_path):
    """A real write failure: the OS refuses files over 20 kB (RLIMIT_FSIZE, as a full disk
    refuses any byte). Each session file fits; the final episodes.csv of 4 sessions does not."""
    import resource

    def small_files():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails instead of killing us
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    args = ["run", "algo=ql", "sessions=4", "episodes=200", "steps=20", "jobs=1"]
    proc = subprocess.run(
        [sys.executable, "-m", "ctrl_bench.cli", *args, f"out={tmp_path}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        preexec_fn=small_files,
    )
    assert proc.returncode == 2
    line = _one_line(proc)
    assert "cannot write" in line and "episodes.csv" in line and "4 sessions saved" in line
    assert len(list((tmp_path / "sessions").glob("session_*.npz"))) == 4
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "failed"


def test_the_disk_error_of_a_real_write_names_the_file(tmp_path):
    target = tmp_path / "folder"
    target.mkdir()
    with pytest.raises(io.WriteError, match=str(target)):
        io.write_text(target, "x")  # a folder in the way of a file


def test_records_that_cannot_fit_in_memory_are_refused(cli, tmp_path):
    proc = cli("run", *TINY[:2], f"episodes={10**12}", f"out={tmp_path}")
    assert proc.returncode == 2
    line = _one_line(proc)
    assert "episodes=1000000000000 is not allowed" in line and "memory" in line
    assert not (tmp_path / "config.yaml").exists()


def test_table_and_plot_outputs_that_cannot_be_written(cli, tmp_path):
    runs = tmp_path / "runs"
    cli("run", *TINY, f"out={runs}/ql", check=True)
    proc = cli("table", "5.1", "--runs", runs, "-o", tmp_path)
    assert proc.returncode == 2 and "is a folder" in _one_line(proc)
    proc = cli("table", "5.1", "--runs", runs, "-o", "/proc/ctrl-bench/t.md")
    assert proc.returncode == 2 and "cannot write" in _one_line(proc)
    proc = cli("plot", "5.6", "--runs", runs, "-o", tmp_path / "x.txt")
    assert proc.returncode == 2
    line = _one_line(proc)
    assert ".txt is not an image format" in line and "png" in line and "pdf" in line


def test_an_unset_environment_variable_is_one_line(cli, tmp_path):
    env_var = "${oc.env:CTRL_BENCH_SURELY_UNSET}"
    for key in ("algo.alpha", "seed"):
        proc = cli("run", *TINY, f"{key}={env_var}", f"out={tmp_path}/a")
        assert proc.returncode == 2
        line = _one_line(proc)  # names the key and the variable; blames no env/algo pairing
        assert f"{key}: " in line and "CTRL_BENCH_SURELY_UNSET" in line
        assert "with env=" not in line
    proc = cli("run", *TINY, f"out={env_var}")
    assert proc.returncode == 2 and "CTRL_BENCH_SURELY_UNSET" in _one_line(proc)


def test_a_badly_named_file_under_sessions_is_one_line(cli, tmp_path):
    cli("run", *TINY, f"out={tmp_path}", check=True)
    bad = tmp_path / "sessions" / "session_abc.npz"
    bad.write_bytes(b"")
    proc = cli("progress", "--runs", tmp_path)
    assert proc.returncode == 2 and str(bad) in _one_line(proc)
    proc = cli("run", *TINY, f"out={tmp_path}")
    assert proc.returncode == 2 and str(bad) in _one_line(proc)


@pytest.mark.parametrize("content", [b"env: 5\n", b"\xff\xfe env: \x80\x81\n"])
def test_a_damaged_config_yaml_in_the_run_folder_is_one_line(cli, tmp_path, content):
    cli("run", *TINY, f"out={tmp_path}", check=True)
    (tmp_path / "config.yaml").write_bytes(content)
    proc = cli("run", *TINY, f"out={tmp_path}")
    assert proc.returncode == 2
    line = _one_line(proc)
    assert "config" in line and "fresh=true" in line


# --- 8. signals --------------------------------------------------------------------------------


def test_sigterm_stops_every_worker_and_the_rerun_resumes(cli, tmp_path):
    args = ["run", *SLOW, "sessions=3", "jobs=2"]
    out = tmp_path / "stopped"
    proc = _popen([*args, f"out={out}"])
    _wait_for(out / "sessions" / "session_0000.npz", proc)
    kids = descendants(proc.pid)
    assert kids, "a parallel run has worker processes"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    line = _one_line(err)
    # sessions 0 and 1 run side by side: under load both may finish before the signal lands
    assert re.search(r"interrupted: [12] sessions? saved", line), line
    assert "rerun the same command" in line
    time.sleep(0.5)
    assert not [k for k in kids if alive(k)], "worker processes outlived the run"
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
    cli(*args, f"out={out}", check=True)
    cli(*args, f"out={tmp_path}/whole", check=True)
    for f in ("episodes.csv", "control.csv", "greedy.csv"):
        assert (out / f).read_bytes() == (tmp_path / "whole" / f).read_bytes()
    resumed = json.loads((out / "run.json").read_text())["sessions_resumed"]
    assert 0 in resumed


def _sigint_as_on_a_terminal():
    """In the child before it starts: Ctrl-C's default action, as a terminal's foreground job
    has it (a suite started as a background job hands its children SIGINT ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_on_the_terminal_prints_one_line_and_exits_130(tmp_path):
    out = tmp_path / "run"
    proc = _popen(["run", *SLOW, "sessions=2", "jobs=2", f"out={out}"], start_new_session=True,
                  preexec_fn=_sigint_as_on_a_terminal)  # fmt: skip
    _wait_for(out / "run.json", proc)
    time.sleep(0.5)  # the workers are starting: Ctrl-C must not reach them
    kids = descendants(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C reaches the whole group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "interrupted:" in _one_line(err)
    time.sleep(0.5)
    assert not [k for k in kids if alive(k)]


def test_a_killed_parent_takes_its_workers_with_it(tmp_path):
    out = tmp_path / "run"
    # long sessions (it is killed long before they end): SLOW's alone can finish within 2 s
    longer = [a if not a.startswith("episodes=") else "episodes=2000" for a in SLOW]
    proc = _popen(["run", *longer, "sessions=2", "jobs=2", f"out={out}"])
    _wait_for(out / "run.json", proc)
    t0 = time.monotonic()
    kids = descendants(proc.pid)
    while not kids and time.monotonic() - t0 < 30:  # the workers start
        time.sleep(0.1)
        kids = descendants(proc.pid)
    time.sleep(1.0)
    kids = descendants(proc.pid)
    assert kids and proc.poll() is None
    proc.kill()
    proc.communicate(timeout=30)
    t0 = time.monotonic()
    while [k for k in kids if alive(k)] and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    assert not [k for k in kids if alive(k)], "workers outlived a SIGKILLed parent"


# --- 9. unbounded and unchecked input ----------------------------------------------------------


@pytest.mark.parametrize(
    "override,key",
    [("+foo=1", "foo"), ("+env.rewad=gym", "env.rewad"), ("++algo.alhpa=0.5", "algo.alhpa")],
)
def test_an_appended_key_that_nothing_reads_is_refused(cli, tmp_path, override, key):
    proc = cli("run", *TINY, override, f"out={tmp_path}")
    assert proc.returncode == 2
    line = _one_line(proc)
    assert f"{key}: no such key" in line
    assert not (tmp_path / "config.yaml").exists()


def test_an_unknown_key_gets_no_advice_to_append_it(cli, tmp_path):
    proc = cli("run", *TINY, "algo.alhpa=0.5", f"out={tmp_path}")
    assert proc.returncode == 2
    line = _one_line(proc)
    assert "+algo" not in line and "did you mean algo.alpha" in line


def test_appending_a_key_that_a_config_reads_when_present_is_allowed(cli, tmp_path):
    cli("run", *TINY, "++algo.alpha=0.5", f"out={tmp_path}", check=True)


@pytest.mark.parametrize(
    "override", ["tutor.K=[nan,0]", "env.x0=[nan,0]", "tutor.K=[inf,0]", "env.prize=nan"]
)
def test_every_real_key_must_be_finite(cli, tmp_path, override):
    proc = cli("run", *TINY, override, f"out={tmp_path}")
    assert proc.returncode == 2
    assert override.split("=")[0] + "=" in _one_line(proc)


def test_jobs_beyond_the_cores_are_clamped_with_one_warning(cli, tmp_path):
    jobs = f"jobs={(os.cpu_count() or 1) + 5}"
    proc = cli("run", "algo=ql", "sessions=2", "episodes=5", jobs, f"out={tmp_path}", check=True)
    warnings = [ln for ln in proc.stderr.splitlines() if "warning" in ln]
    assert len(warnings) == 1 and "cores" in warnings[0]


def test_sessions_are_submitted_as_workers_free_up(monkeypatch):
    """The parent keeps at most ``jobs`` sessions in flight, however large S is."""
    from concurrent.futures import ProcessPoolExecutor

    from ctrl_bench import config

    in_flight, peak = [0], [0]

    class Counting(ProcessPoolExecutor):
        def submit(self, *a, **kw):
            in_flight[0] += 1
            peak[0] = max(peak[0], in_flight[0])
            fut = super().submit(*a, **kw)
            fut.add_done_callback(lambda _f: in_flight.__setitem__(0, in_flight[0] - 1))
            return fut

    monkeypatch.setattr(pool, "ProcessPoolExecutor", Counting)
    cfg = cli_mod.compose(["algo=ql", "sessions=12", "episodes=2", "steps=20", "jobs=2", "out=x"])
    spec = config.build_spec(cfg)
    todo = dict(enumerate(session_seeds(0, 12)))
    progress = pool.Progress(12, 2, "t", quiet=True)
    job = SimpleNamespace(spec=spec, todo=todo, prints={}, run_dir="unused")
    done = sorted(r["session"] for r in orchestrate._sessions(job, progress, []))
    assert done == list(range(12))
    assert peak[0] <= 2


# --- 10. fresh=true removes every file a run writes --------------------------------------------


def test_fresh_removes_every_file_a_run_writes(cli, tmp_path):
    cli("run", *TINY, f"out={tmp_path}", check=True)
    for name in ("tracks.csv", "first_episode.csv"):  # what car racing and herding write
        (tmp_path / name).write_text("session\n0\n")
    cli("run", *TINY, "fresh=true", f"out={tmp_path}", check=True)
    assert not (tmp_path / "tracks.csv").exists()
    assert not (tmp_path / "first_episode.csv").exists()


# --- 11. each invocation is recorded when it starts --------------------------------------------


def test_a_killed_invocation_stays_in_the_history(cli, tmp_path):
    args = ["run", *SLOW, "sessions=3", "jobs=1"]
    out = tmp_path / "run"
    proc = _popen([*args, f"out={out}"], start_new_session=True)
    _wait_for(out / "sessions" / "session_0000.npz", proc)
    started = json.loads((out / "run.json").read_text())
    assert started["status"] == "running" and started["git_commit"] == provenance.git_commit()
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate()
    cli(*args, f"out={out}", check=True)
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "finished"
    killed = run["history"][-1]
    assert killed["status"] == "killed" and killed["command"] == started["command"]
    assert killed["started"] == started["started"]


# --- 12. the tool describes itself -------------------------------------------------------------


def test_version_and_help(cli):
    proc = cli("--version", check=True)
    assert proc.stdout.strip() == f"ctrl-bench {__version__}"
    proc = cli("--help", check=True)
    assert "Control-Tutored Reinforcement Learning" in proc.stdout
    assert "the only module that knows Hydra" not in proc.stdout
    assert "ctrl-bench run" in proc.stdout and "Exit codes" in proc.stdout
