"""Car racing: the image-processing tutor on synthetic and real frames, the env wrapper, the
fast render, the CNN, and resuming a session from its checkpoint."""

import numpy as np
import pytest
import torch
from conftest import conf_env, conf_tutor
from gymnasium.envs.box2d.car_racing import CarRacing

from ctrl_bench.agents.cnn import ThesisCNN
from ctrl_bench.scenarios import carracing as cr
from ctrl_bench.scenarios.carracing_render import FastCarRacing

GRASS, ROAD, WHITE = (102, 204, 102), (102, 102, 102), (255, 255, 255)
TUTOR = conf_tutor("carracing")  # the road follower as conf/tutor/carracing.yaml states it
LAP = conf_env("carracing")["lap_fraction"]


def frame(xl, xr, speed=0.0):
    """A 96 x 96 RGB frame like CarRacing's: grass, the road between x = xl(y) and xr(y) (raw
    pixel coordinates), the black indicator panel, and a speed bar of ``speed`` x the top."""
    f = np.empty((96, 96, 3), np.uint8)
    f[:] = GRASS
    x = np.arange(96)
    for y in range(84):
        f[y, (x >= xl(y)) & (x <= xr(y))] = ROAD
    f[84:] = 0
    bar = speed * TUTOR.max_speed_bar  # rows of white, the top one partial
    full = int(bar)
    col = cr.SPEED_COL + 1  # raw column of the bar (the crop drops one column)
    f[94 - full : 94, col : col + 3] = WHITE
    if bar > full:
        f[93 - full, col : col + 3] = int(round((bar - full) * 255))
    return f


def straight(speed):
    return frame(lambda y: 38, lambda y: 58, speed)


def bend(direction, speed):
    """The road heading up and to the right (direction=+1) or left (-1) ahead of the car."""
    return frame(
        lambda y: 38 + direction * (72 - y) / 2, lambda y: 58 + direction * (72 - y) / 2, speed
    )


def test_speed_is_read_from_the_indicator_bar():
    for s in (0.0, 0.25, 0.4, 0.7):
        assert TUTOR.speed(TUTOR.frame(straight(s))) == pytest.approx(s, abs=0.01)


def test_straight_road_accelerates_when_slow_and_holds_when_fast():
    theta, on_road = TUTOR.angle(TUTOR.frame(straight(0.2)))
    assert on_road and theta == pytest.approx(0.0)
    assert TUTOR(straight(0.2)) == cr.GAS
    assert TUTOR(straight(0.6)) == cr.NOOP


@pytest.mark.parametrize(("direction", "action"), [(+1, cr.RIGHT), (-1, cr.LEFT)])
def test_bends_steer_towards_the_road(direction, action):
    theta, on_road = TUTOR.angle(TUTOR.frame(bend(direction, 0.6)))
    assert on_road
    # the margins run at atan(1/2) = 26.6 deg from the car's heading
    assert theta == pytest.approx(direction * 26.57, abs=1.0)
    assert TUTOR(bend(direction, 0.6)) == action


def test_a_slow_car_on_a_bend_steers_rather_than_accelerates():
    # |theta| = 26.6 deg > 15 deg: no acceleration even below 40% of the top speed
    assert TUTOR(bend(+1, 0.2)) == cr.RIGHT


def test_car_off_the_road_heads_back_to_it_and_brakes_when_fast():
    road_right = frame(lambda y: 60, lambda y: 80)  # all crossings right of the car
    theta, on_road = TUTOR.angle(TUTOR.frame(road_right))
    assert not on_road and theta > 50.0  # towards the nearest crossing, ahead and right
    assert TUTOR(frame(lambda y: 60, lambda y: 80, speed=0.15)) == cr.RIGHT
    assert TUTOR(frame(lambda y: 60, lambda y: 80, speed=0.5)) == cr.BRAKE
    assert TUTOR(frame(lambda y: 60, lambda y: 80, speed=0.0)) == cr.GAS  # at rest: move


def test_no_road_in_sight_keeps_moving():
    nothing = frame(lambda y: 200, lambda y: 100)  # no road at all
    assert TUTOR.angle(TUTOR.frame(nothing)) == (None, False)
    assert TUTOR(nothing) == cr.GAS


def test_tutor_reads_the_newest_frame_of_a_stacked_observation():
    obs = np.stack([cr.to_gray(straight(0.6)), cr.to_gray(straight(0.6)), cr.to_gray(bend(1, 0.6))])
    assert TUTOR(obs) == cr.RIGHT


def test_real_frames_follow_the_first_straight_and_turn_into_the_first_bend():
    env = cr.make_env(200, LAP)
    obs, _ = env.reset(seed=1_000_000)
    thetas, actions = [], []
    for _ in range(130):
        theta, on_road = TUTOR.angle(TUTOR.frame(obs))
        thetas.append(theta)
        actions.append(TUTOR(obs))
        assert on_road
        obs, *_ = env.step(actions[-1])
    # track 1000000 starts with a straight (theta = 0 up to a one-pixel jitter of 7 deg) and
    # bends left after about 100 steps
    assert all(abs(t) < 8.0 for t in thetas[20:95])
    assert sum(t == 0.0 for t in thetas[20:95]) > 60
    assert cr.GAS in actions[20:95]
    assert actions[95:].count(cr.LEFT) >= 5  # into the bend, on the road throughout
    assert actions[95:].count(cr.LEFT) > 2 * actions[95:].count(cr.RIGHT)
    assert env.unwrapped.tile_visited_count >= 20


def test_fast_render_equals_stock_carracing_pixel_for_pixel():
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 5, 120)
    stock, fast = CarRacing(continuous=False), FastCarRacing(continuous=False)
    a, _ = stock.reset(seed=5)
    b, _ = fast.reset(seed=5)
    np.testing.assert_array_equal(a, b)
    for k in actions:
        a = stock.step(int(k))[0]
        b = fast.step(int(k))[0]
        np.testing.assert_array_equal(a, b)


def test_env_stacks_grey_frames_and_ends_at_95_percent_of_the_track():
    env = cr.make_env(50, LAP)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (3, 94, 94) and obs.dtype == np.uint8
    assert env.observation_space.contains(obs)
    nxt, *_ = env.step(cr.GAS)
    np.testing.assert_array_equal(nxt[:2], obs[1:])
    base = env.unwrapped
    base.tile_visited_count = int(np.ceil(0.95 * len(base.track)))
    _, _, terminated, truncated, info = env.step(cr.NOOP)
    assert terminated and not truncated and info["goal"] is False


def test_episodes_depend_on_their_track_alone():
    # a fresh Box2D world per reset: track 7 replays identically after other episodes
    env = cr.make_env(40, LAP)
    first = [env.reset(seed=7)[0]] + [env.step(cr.GAS)[0] for _ in range(30)]
    env.reset(seed=8)
    for _ in range(30):
        env.step(cr.LEFT)
    again = [env.reset(seed=7)[0]] + [env.step(cr.GAS)[0] for _ in range(30)]
    for x, y in zip(first, again, strict=True):
        np.testing.assert_array_equal(x, y)


def test_thesis_cnn_shapes():
    env = cr.make_env(10, LAP)
    net = ThesisCNN(env.observation_space, features_dim=216)
    conv = [m for m in net.cnn if isinstance(m, torch.nn.Conv2d)]
    assert [(c.out_channels, c.kernel_size, c.stride) for c in conv] == [
        (6, (7, 7), (3, 3)),
        (12, (4, 4), (1, 1)),
    ]
    assert net.linear[0].in_features == 12 * 27 * 27
    out = net(torch.zeros(2, 3, 94, 94))
    assert out.shape == (2, 216)


def _tiny_car_spec(**over):
    from ctrl_bench import build_spec, compose

    args = ["env=carracing", "algo=ctdqn", "omega=0.3", "sessions=1", "episodes=5", "steps=25",
            "env.eval_tracks=2", "env.eval_steps=20", "algo.snapshot_episode=3",
            "algo.batch_size=8", "checkpoint_every=2", "out=unused"]  # fmt: skip
    cfg = compose(args + list(over.get("extra", [])), validate=False)
    return build_spec(cfg)


class _Interrupt(Exception):
    pass


def test_an_interrupted_and_resumed_session_equals_an_uninterrupted_one(tmp_path):
    from dataclasses import replace

    from ctrl_bench.run import session_seeds
    from ctrl_bench.run.engines.sb3 import run_deep_session
    from ctrl_bench.run.provenance import machine
    from ctrl_bench.run.store import read_resumes as _read_resumes

    spec = _tiny_car_spec()
    seed = session_seeds(spec.seed, 1)[0]
    whole = run_deep_session(replace(spec, checkpoint_dir=str(tmp_path / "a")), 0, seed)

    cut = replace(spec, checkpoint_dir=str(tmp_path / "b"))
    done = []

    def stop_after_four(session, n):  # the checkpoint after episode 4 is not taken yet
        done.append(n)
        if sum(done) == 4:
            raise _Interrupt

    with pytest.raises(_Interrupt):
        run_deep_session(cut, 0, seed, stop_after_four)
    assert (tmp_path / "b" / "session_0000.ckpt").exists()  # saved after episode 2
    resumed_from = []
    again = run_deep_session(cut, 0, seed, lambda s, n: resumed_from.append(n))
    assert resumed_from[0] == 2  # continued from the episode-2 checkpoint, not from scratch
    (note,) = _read_resumes(tmp_path / "b")  # the resume is on record for run.json
    assert (note["session"], note["from_episode"]) == (0, 2)
    assert note["cpu"] == machine()["cpu"]  # where it went on: kernels may round per CPU
    np.testing.assert_array_equal(again["out"], whole["out"])
    np.testing.assert_array_equal(again["traj"], whole["traj"])
    np.testing.assert_array_equal(again["control"], whole["control"])
    assert whole["out"][:, 3:].sum() == 5 * 25  # every step counted once


def test_car_run_writes_per_track_returns(cli, tmp_path):
    import pandas as pd

    out = tmp_path / "car"
    cli("run", "env=carracing", "algo=dqn", "sessions=1", "episodes=2", "steps=15",
        "env.eval_tracks=2", "env.eval_steps=10", "algo.batch_size=8", f"out={out}",
        check=True)  # fmt: skip
    tracks = pd.read_csv(out / "tracks.csv")
    assert list(tracks["seed"]) == [1_000_000, 1_000_001]
    control = pd.read_csv(out / "control.csv")
    assert control["J_greedy"].iloc[0] == pytest.approx(tracks["return"].mean())
    assert not (out / "sessions" / "session_0000.ckpt").exists()  # removed once finished


def test_car_racing_refuses_tabular_agents(cli, tmp_path):
    proc = cli("run", "env=carracing", "algo=ql", f"out={tmp_path}")
    assert proc.returncode == 2
    allowed = "env=carracing runs ctdqn, ctqrdqn, dqn, qrdqn, random, sb3, tutor"
    assert f"algo=ql is not allowed: {allowed}" in proc.stderr


@pytest.mark.parametrize(("action", "sign"), [(cr.LEFT, +1), (cr.RIGHT, -1)])
def test_left_and_right_turn_the_car_that_way(action, sign):
    # Box2D angles grow counter-clockwise (to the left seen from above, as on screen)
    env = FastCarRacing(continuous=False)
    env.reset(seed=1)
    for _ in range(60):
        env.step(cr.GAS)
    before = env.car.hull.angle
    for _ in range(20):
        env.step(action)
    assert sign * (env.car.hull.angle - before) > 0.5


def _assert_same(a, b, where="state"):
    """Equality of checkpoint states: dicts, sequences, arrays and tensors, bit for bit."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for k in a:
            _assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, list | tuple):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert a.dtype == b.dtype and torch.equal(a, b), where
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype, where
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b, where


def test_a_packed_checkpoint_carried_to_a_fresh_folder_resumes_exactly(tmp_path):
    import os
    from dataclasses import replace

    from ctrl_bench.run import checkpoints, session_progress, session_seeds
    from ctrl_bench.run.engines.sb3 import run_deep_session

    spec = _tiny_car_spec()
    seed = session_seeds(spec.seed, 1)[0]
    whole = run_deep_session(replace(spec, checkpoint_dir=str(tmp_path / "a")), 0, seed)

    first = tmp_path / "first" / "run"  # the machine that trained episodes 1-2
    (first / "config.yaml").parent.mkdir(parents=True)
    (first / "config.yaml").write_text("env: carracing\n")
    done = []

    def stop_after_three(session, n):
        done.append(n)
        if sum(done) == 3:
            raise _Interrupt

    with pytest.raises(_Interrupt):
        run_deep_session(replace(spec, checkpoint_dir=str(first / "sessions")), 0, seed,
                         stop_after_three)  # fmt: skip
    ckpt = first / "sessions" / "session_0000.ckpt"
    (packed,) = checkpoints.pack_runs(tmp_path / "first", tmp_path / "carried")
    assert packed == tmp_path / "carried" / "run" / "sessions" / "session_0000.ckpt.xz"
    assert packed.stat().st_size < ckpt.stat().st_size / 3  # frames kept once, compressed
    _assert_same(checkpoints.unpack(packed.read_bytes()), torch.load(ckpt, weights_only=False))
    os.utime(packed, (0, 0))  # as a fresh clone would date it: progress reads the saved time
    (row,) = session_progress(tmp_path / "carried", block=1)
    assert (row["run"], row["state"], row["episodes"], row["of"]) == ("run", "packed", 2, 5)
    assert row["saved"].timestamp() == pytest.approx(ckpt.stat().st_mtime, abs=1)

    second = tmp_path / "second"  # a fresh machine: nothing but the carried copy
    (back,) = checkpoints.unpack_runs(tmp_path / "carried", second)
    assert (second / "run" / "config.yaml").read_text() == "env: carracing\n"
    assert checkpoints.unpack_runs(tmp_path / "carried", second) == []  # already as far on
    resumed_from = []
    again = run_deep_session(replace(spec, checkpoint_dir=str(back.parent)), 0, seed,
                             lambda s, n: resumed_from.append(n))  # fmt: skip
    assert resumed_from[0] == 2
    np.testing.assert_array_equal(again["out"], whole["out"])
    np.testing.assert_array_equal(again["traj"], whole["traj"])
    np.testing.assert_array_equal(again["control"], whole["control"])


def test_pack_dedupes_frames_and_leaves_other_arrays_alone():
    from ctrl_bench.run import checkpoints

    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (7, 4, 5), dtype=np.uint8)
    obs = np.stack([frames[i : i + 3] for i in range(4)])[:, None]  # (4, 1, 3, 4, 5) stacks
    nxt = np.stack([frames[i + 1 : i + 4] for i in range(4)])[:, None]
    buffer = {"observations": obs, "next_observations": nxt, "rewards": rng.random((4, 1))}
    flat = checkpoints._dedupe(buffer)
    assert len(flat[checkpoints._FRAMES]) == 7  # frames 0..6 each once, of 24 slots
    _assert_same(checkpoints._redupe(flat), buffer)
    state = {"training": {"buffer": buffer, "rng": (1, 2)}, "e": 3}
    _assert_same(checkpoints.unpack(checkpoints.pack(state)), state)


def _fake_state(e, frames=4):
    rng = np.random.default_rng(e)
    obs = rng.integers(0, 256, (frames, 1, 3, 6, 6), dtype=np.uint8)
    buffer = {"observations": obs, "next_observations": obs.copy(), "rewards": np.zeros((4, 1))}
    return {"training": {"buffer": buffer}, "out": np.zeros((10, 3)), "e": e}


def test_carrying_keeps_finished_sessions_and_never_overwrites_newer_local_work(tmp_path):
    import io
    import lzma
    import os

    from ctrl_bench.run import checkpoints

    src, carried, back = tmp_path / "runs", tmp_path / "carried", tmp_path / "back"
    run = src / "t" / "row=a"
    (run / "sessions").mkdir(parents=True)
    (run / "config.yaml").write_text("a: 1\n")
    torch.save(_fake_state(2), run / "sessions" / "session_0000.ckpt")
    os.utime(run / "sessions" / "session_0000.ckpt", (1e9, 1e9))
    np.savez(run / "sessions" / "session_0001.npz", out=np.ones(3))  # finished before
    (written,) = checkpoints.pack_runs(src, carried)
    raw = torch.load(io.BytesIO(lzma.decompress(written.read_bytes())), weights_only=False)
    assert checkpoints._FRAMES in raw["training"]["buffer"]  # frames were deduplicated
    assert (carried / "t" / "row=a" / "sessions" / "session_0001.npz").exists()

    (ckpt,) = checkpoints.unpack_runs(carried, back)
    assert ckpt.stat().st_mtime == 1e9  # keeps the time it was saved, not the unpacking's
    assert (back / "t" / "row=a" / "config.yaml").read_text() == "a: 1\n"
    assert (back / "t" / "row=a" / "sessions" / "session_0001.npz").exists()
    torch.save(_fake_state(5), ckpt)  # the next sitting went further locally
    assert checkpoints.unpack_runs(carried, back) == []
    assert torch.load(ckpt, weights_only=False)["e"] == 5

    # session 0 finishes: its result travels, its packed checkpoint goes
    (run / "sessions" / "session_0000.ckpt").unlink()
    np.savez(run / "sessions" / "session_0000.npz", out=np.ones(3))
    assert checkpoints.pack_runs(src, carried) == []
    left = sorted(p.name for p in (carried / "t" / "row=a" / "sessions").iterdir())
    assert left == ["session_0000.npz", "session_0001.npz"]
    fresh = tmp_path / "fresh"
    assert checkpoints.unpack_runs(carried, fresh) == []
    assert (fresh / "t" / "row=a" / "sessions" / "session_0000.npz").exists()
