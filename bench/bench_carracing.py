"""Benchmark: car racing from pixels, environment and training steps per second.

    python bench/bench_carracing.py [--repeats 5] [--steps 300] [--train-steps 200]

1. Environment steps/s of stock gymnasium CarRacing-v3 (discrete, no window) against ctrl-bench's
   FastCarRacing (the same pixels, a vectorised state render), the same track and the same
   random actions, alternated within each repeat; medians and their ratio.
2. The agent's env (FastCarRacing + grey 94x94 frames, stacked) alone, and the tutor's cost
   per call.
3. Training steps/s of CT-DQN (omega = 0.05) with the CNN of Appendix A.1 (batch 64 at every
   step, buffer 5000), one torch thread, fused Adam (ours) against SB3's default Adam.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch
from gymnasium.envs.box2d.car_racing import CarRacing

from ctrl_bench import build_spec, compose
from ctrl_bench.agents.cnn import ThesisCNN
from ctrl_bench.agents.ctdqn import CTDQN
from ctrl_bench.scenarios import carracing as cr
from ctrl_bench.scenarios.carracing_render import FastCarRacing

SPEC = build_spec(compose(["env=carracing", "algo=ctdqn"]))  # the scenario and tutor of conf/


def make_env(steps: int) -> cr.CarRacingEnv:
    return SPEC.scenario.make_deep_env(steps)


def make_tutor() -> cr.CarTutor:
    return SPEC.scenario.make_tutor(SPEC.tutor)


def env_sps(make, steps: int, actions: np.ndarray) -> float:
    env = make()
    env.reset(seed=1)
    t0 = time.perf_counter()
    for k in actions[:steps]:
        _, _, terminated, truncated, _ = env.step(int(k))
        if terminated or truncated:
            env.reset(seed=1)
    return steps / (time.perf_counter() - t0)


def train_sps(steps: int, fused: bool) -> float:
    env = make_env(1000)
    policy_kwargs = {
        "features_extractor_class": ThesisCNN,
        "features_extractor_kwargs": {"features_dim": 216},
        "net_arch": [],
    }
    if fused:
        policy_kwargs["optimizer_kwargs"] = {"fused": True}
    model = CTDQN(
        "CnnPolicy",
        env,
        tutor=make_tutor(),
        omega=0.05,
        learning_rate=1e-3,
        buffer_size=5000,
        learning_starts=0,
        batch_size=64,
        gamma=0.9999,
        train_freq=1,
        target_update_interval=2**62,
        exploration_initial_eps=0.1,
        exploration_final_eps=0.1,
        policy_kwargs=policy_kwargs,
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=20)  # warm up
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--train-steps", type=int, default=200)
    args = ap.parse_args()
    torch.set_num_threads(1)
    actions = np.random.default_rng(0).integers(0, 5, args.steps)
    makers = {
        "stock CarRacing-v3": lambda: CarRacing(continuous=False),
        "FastCarRacing": lambda: FastCarRacing(continuous=False),
        "agent env (grey, stacked)": lambda: make_env(10_000),
    }
    runs = {k: [] for k in makers}
    for _ in range(args.repeats):
        for k, make in makers.items():
            runs[k].append(env_sps(make, args.steps, actions))
    med = {k: statistics.median(v) for k, v in runs.items()}
    print(f"env steps/s, median of {args.repeats} x {args.steps} steps, random actions:")
    for k in makers:
        ratio = med[k] / med["stock CarRacing-v3"]
        print(f"  {k:28s} {med[k]:7.0f}   x{ratio:.2f} of stock")

    env = make_env(1000)
    obs, _ = env.reset(seed=1)
    frames = [obs]
    for _ in range(100):
        obs, *_ = env.step(cr.GAS)
        frames.append(obs)
    tutor = make_tutor()
    t0 = time.perf_counter()
    for _ in range(3):
        for f in frames:
            tutor(f)
    print(f"tutor: {1e3 * (time.perf_counter() - t0) / (3 * len(frames)):.2f} ms per call")

    train = {True: [], False: []}
    for _ in range(max(1, args.repeats // 2)):
        for fused in (True, False):
            train[fused].append(train_sps(args.train_steps, fused))
    f, d = statistics.median(train[True]), statistics.median(train[False])
    what = "CNN, batch 64 every step, one thread"
    print(f"CT-DQN training steps/s ({what}), {args.train_steps} steps:")
    print(f"  fused Adam (ours)  {f:6.1f}")
    print(f"  default Adam       {d:6.1f}   fused / default = x{f / d:.2f}")


if __name__ == "__main__":
    main()
