"""Checkpoints load without running code: planted pickle payloads, torn files and symlinks are
refused or skipped, and real states still round-trip bit for bit."""

import io
import lzma
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from ctrl_bench.run import checkpoints
from ctrl_bench.run.checkpoints import CheckpointError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CARRY = os.path.join(ROOT, "results", "carry_checkpoints.py")


class _Payload:
    """Unpickling this runs ``call(arg)``: here, code that creates a marker file."""

    def __init__(self, call, arg):
        self.call, self.arg = call, arg

    def __reduce__(self):
        return (self.call, (self.arg,))


def _payloads(marker):
    return [
        _Payload(exec, f"open({str(marker)!r}, 'w').close()"),
        _Payload(os.system, f"touch '{marker}'"),
    ]


def _planted(payload) -> dict:
    """A checkpoint-shaped state with a payload where the greedy snapshot's metrics go."""
    return {
        "training": {"buffer": {"rewards": np.zeros((4, 1), np.float32)}},
        "out": np.zeros((6, 8)),
        "e": 2,
        "snapshot": {"control": payload, "traj": np.zeros((3, 3))},
        "shape": (6, 8),
    }


def _torch_bytes(obj) -> bytes:
    raw = io.BytesIO()
    torch.save(obj, raw)
    return raw.getvalue()


def _one_line(err: CheckpointError, path) -> str:
    text = str(err)
    assert "\n" not in text and text.startswith(f"{path}: ")
    return text


@pytest.mark.parametrize("kind", [0, 1], ids=["exec", "os.system"])
def test_a_planted_payload_is_refused_and_never_runs(tmp_path, kind):
    marker = tmp_path / "pwned"
    payload = _payloads(marker)[kind]
    # the payload is real: an unsafe load runs it
    torch.load(io.BytesIO(_torch_bytes(_planted(payload))), weights_only=False)
    assert marker.exists()
    marker.unlink()

    run = tmp_path / "runs" / "run"
    sessions = run / "sessions"
    sessions.mkdir(parents=True)
    ckpt = sessions / "session_0000.ckpt"
    torch.save(_planted(payload), ckpt)
    with pytest.raises(CheckpointError) as err:
        checkpoints.load_state(ckpt)
    text = _one_line(err.value, ckpt)
    assert "not a ctrl-bench checkpoint that loads without running code" in text
    assert text.endswith("delete it to start that session over")
    with pytest.raises(CheckpointError, match="session_0000.ckpt: not a ctrl-bench"):
        checkpoints.pack_runs(tmp_path / "runs", tmp_path / "carried")

    data = lzma.compress(_torch_bytes(_planted(payload)))
    ckpt.unlink()
    packed = sessions / ("session_0000" + checkpoints.SUFFIX)
    packed.write_bytes(data)
    with pytest.raises(CheckpointError):
        checkpoints.unpack(data, packed)
    with pytest.raises(CheckpointError) as err:
        checkpoints.load_packed(packed)
    assert "without running code" in _one_line(err.value, packed)
    with pytest.raises(CheckpointError, match="session_0000.ckpt.xz: not a ctrl-bench"):
        checkpoints.unpack_runs(tmp_path / "runs", tmp_path / "back")
    assert not marker.exists()
    assert not (tmp_path / "back" / "run" / "sessions" / "session_0000.ckpt").exists()
    left = torch.serialization.get_safe_globals()  # ours were allowed for the load alone
    assert not [g for g in checkpoints.ALLOWED_NUMPY if g in left]


def _real_state(tmp_path) -> dict:
    """The checkpoint a tiny CT-DQN pendulum session writes after two episodes, read back the
    trusted way (it is our own file)."""
    from dataclasses import replace

    from ctrl_bench import compose
    from ctrl_bench.config import build_spec
    from ctrl_bench.run import session_seeds
    from ctrl_bench.run.engines.sb3 import run_deep_session

    args = ["env=pendulum", "algo=ctdqn", "omega=0.5", "sessions=1", "episodes=5", "steps=40",
            "algo.net_arch=[16]", "algo.buffer_size=500", "algo.batch_size=16",
            "algo.snapshot_episode=1", "checkpoint_every=2", "out=unused"]  # fmt: skip
    spec = build_spec(compose(args, validate=False))
    spec = replace(spec, checkpoint_dir=str(tmp_path / "made"))
    done = []

    class Stop(Exception):
        pass

    def stop_after_three(session, n):
        done.append(n)
        if sum(done) == 3:
            raise Stop

    with pytest.raises(Stop):
        run_deep_session(spec, 0, session_seeds(spec.seed, 1)[0], stop_after_three)
    return torch.load(tmp_path / "made" / "session_0000.ckpt", weights_only=False)


def _assert_same(a, b, where="state"):
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for k in a:
            _assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, list | tuple):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b), where
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype, where
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert type(a) is type(b) and a == b, where


def test_a_real_state_round_trips_through_the_safe_loader(tmp_path):
    state = _real_state(tmp_path)
    rng = state["training"]["rng"]
    assert isinstance(rng["numpy"], tuple) and rng["numpy"][1].dtype == np.uint32
    assert isinstance(rng["torch"], torch.Tensor) and isinstance(rng["python"], tuple)
    assert set(state["training"]["env_rng"]) >= {"bit_generator", "state"}
    assert isinstance(state["snapshot"]["traj"], np.ndarray) and state["e"] == 2

    _assert_same(checkpoints.load_state(tmp_path / "made" / "session_0000.ckpt"), state)
    path = checkpoints.save_state(tmp_path / "again" / "session_0000.ckpt", state)
    assert path == tmp_path / "again" / "session_0000.ckpt"
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary file left
    _assert_same(checkpoints.load_state(path), state)
    _assert_same(checkpoints.load_state_bytes(path.read_bytes(), path), state)
    packed = checkpoints.pack(state, "2024-01-02T03:04:05+00:00")
    back, saved = checkpoints.unpack_with_time(packed, "x.ckpt.xz")
    _assert_same(back, state)
    assert saved == "2024-01-02T03:04:05+00:00"


def test_files_written_under_numpy_1_names_still_load(tmp_path):
    state = {"training": {"buffer": {"obs": np.arange(6, dtype=np.float32).reshape(2, 3)}},
             "e": 1, "out": np.ones((2, 8)), "key": np.arange(4, dtype=np.uint32),
             "score": np.float64(2.5)}  # fmt: skip
    raw = io.BytesIO()
    torch.save(state, raw, _use_new_zipfile_serialization=False)  # plain pickle: names in clear
    old = raw.getvalue().replace(b"numpy._core.multiarray", b"numpy.core.multiarray")
    assert b"numpy.core.multiarray\n_reconstruct" in old and b"numpy._core" not in old
    (tmp_path / "old.ckpt").write_bytes(old)
    _assert_same(checkpoints.load_state(tmp_path / "old.ckpt"), state)


@pytest.mark.parametrize("keep", [0, 0.5, 0.9])
def test_a_torn_checkpoint_raises_a_checkpoint_error_naming_it(tmp_path, keep):
    data = _torch_bytes({"training": {"buffer": {"r": np.zeros(500)}}, "e": 2})
    ckpt = tmp_path / "session_0000.ckpt"
    ckpt.write_bytes(data[: int(keep * len(data))])
    with pytest.raises(CheckpointError) as err:
        checkpoints.load_state(ckpt)
    assert "torn or not a checkpoint" in _one_line(err.value, ckpt)
    packed = lzma.compress(data)
    with pytest.raises(CheckpointError) as err:
        checkpoints.unpack(packed[: int(keep * len(packed))], "p.ckpt.xz")
    assert "torn or not a packed checkpoint" in _one_line(err.value, "p.ckpt.xz")


def test_a_state_without_the_checkpoint_keys_is_refused(tmp_path):
    ckpt = tmp_path / "session_0000.ckpt"
    torch.save({"weights": torch.zeros(2)}, ckpt)
    with pytest.raises(CheckpointError, match=r"session_0000.ckpt: not a ctrl-bench checkpoint"):
        checkpoints.load_state(ckpt)
    with pytest.raises(FileNotFoundError):
        checkpoints.load_state(tmp_path / "absent.ckpt")


def _fake_state(e):
    rng = np.random.default_rng(e)
    obs = rng.integers(0, 256, (4, 1, 3, 6, 6), dtype=np.uint8)
    buffer = {"observations": obs, "next_observations": obs.copy(), "rewards": np.zeros((4, 1))}
    return {"training": {"buffer": buffer}, "out": np.zeros((10, 3)), "e": e}


def test_carrying_skips_symlinks_and_never_writes_through_one(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    torch.save(_fake_state(3), outside / "secret.ckpt")
    np.savez(outside / "secret.npz", out=np.ones(3))
    (outside / "secret.yaml").write_text("secret: 1\n")
    run = tmp_path / "runs" / "run"
    sessions = run / "sessions"
    sessions.mkdir(parents=True)
    (run / "config.yaml").write_text("a: 1\n")
    torch.save(_fake_state(2), sessions / "session_0000.ckpt")
    (sessions / "session_0001.ckpt").symlink_to(outside / "secret.ckpt")
    (sessions / "session_0002.npz").symlink_to(outside / "secret.npz")
    carried = tmp_path / "carried" / "run"
    (carried / "sessions").mkdir(parents=True)
    (carried / "config.yaml").symlink_to(outside / "secret.yaml")  # replaced, not written into

    (written,) = checkpoints.pack_runs(tmp_path / "runs", tmp_path / "carried")
    assert written == carried / "sessions" / "session_0000.ckpt.xz"
    names = sorted(p.name for p in (carried / "sessions").iterdir())
    assert names == ["session_0000.ckpt.xz"]  # neither symlinked session was copied
    assert not (carried / "config.yaml").is_symlink()
    assert (carried / "config.yaml").read_text() == "a: 1\n"
    assert (outside / "secret.yaml").read_text() == "secret: 1\n"

    (carried / "sessions" / "session_0003.ckpt.xz").symlink_to(outside / "secret.ckpt")
    (carried / "sessions" / "session_0004.npz").symlink_to(outside / "secret.npz")
    back = tmp_path / "back"
    (ckpt,) = checkpoints.unpack_runs(tmp_path / "carried", back)
    assert ckpt == back / "run" / "sessions" / "session_0000.ckpt"
    assert sorted(p.name for p in ckpt.parent.iterdir()) == ["session_0000.ckpt"]
    assert checkpoints.load_state(ckpt)["e"] == 2


def _carry(*args):
    return subprocess.run(
        [sys.executable, CARRY, *map(str, args)], capture_output=True, text=True, cwd=ROOT
    )


def test_carry_script_stops_with_one_line_on_a_planted_payload(tmp_path):
    marker = tmp_path / "pwned"
    sessions = tmp_path / "runs" / "run" / "sessions"
    sessions.mkdir(parents=True)
    ckpt = sessions / "session_0000.ckpt"
    torch.save(_planted(_payloads(marker)[0]), ckpt)
    proc = _carry("pack", tmp_path / "runs", tmp_path / "carried")
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.splitlines()
    assert line.startswith(f"carry_checkpoints: error: {ckpt}: not a ctrl-bench checkpoint")
    assert not marker.exists()

    ckpt.unlink()
    packed = sessions / "session_0000.ckpt.xz"
    packed.write_bytes(lzma.compress(_torch_bytes(_planted(_payloads(marker)[1]))))
    proc = _carry("unpack", tmp_path / "runs", tmp_path / "back")
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.splitlines()
    assert line.startswith(f"carry_checkpoints: error: {packed}: not a ctrl-bench checkpoint")
    assert not marker.exists()
