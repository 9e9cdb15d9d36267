"""Benchmark: training steps per second of CT-DQN against stock stable-baselines3 DQN.

    python bench/bench_ctdqn.py [--repeats 5] [--steps 2000]

The same settings for all (deep pendulum, Appendix A.1: hidden 128 and 64, batch 64 at every
step, lr 1e-3, gamma 0.99, epsilon 0.02; a 1e5 replay buffer to keep memory small), one torch
thread, the same seed; stock DQN, CT-DQN with omega = 0 and with omega = 0.05 are built and
trained in turn, several repeats; medians of steps per second and the overhead against DQN.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from stable_baselines3 import DQN

from ctrl_bench.agents.ctdqn import CTDQN
from ctrl_bench.scenarios import pendulum as pend

KW = dict(
    learning_rate=1e-3,
    buffer_size=100_000,
    learning_starts=0,
    batch_size=64,
    gamma=0.99,
    train_freq=1,
    gradient_steps=1,
    target_update_interval=2**62,
    exploration_initial_eps=0.02,
    exploration_final_eps=0.02,
    policy_kwargs={"net_arch": [128, 64]},
    device="cpu",
    seed=0,
    verbose=0,
)


def sps(kind: str, steps: int) -> float:
    sc = pend.Pendulum(reward="gym")
    env = sc.make_deep_env(400)
    if kind == "dqn":
        model = DQN("MlpPolicy", env, **KW)
    else:
        omega = 0.0 if kind == "ctdqn0" else 0.05
        tutor = pend.PolePlacementTutor([5.83, 1.83])
        model = CTDQN("MlpPolicy", env, tutor=tutor, omega=omega, **KW)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=2000)
    args = ap.parse_args()
    torch.set_num_threads(1)
    kinds = {
        "dqn": "stock SB3 DQN",
        "ctdqn0": "CT-DQN, omega = 0",
        "ctdqn5": "CT-DQN, omega = 0.05",
    }
    runs = {k: [] for k in kinds}
    sps("dqn", 200)  # warm up torch
    for _ in range(args.repeats):
        for k in kinds:
            runs[k].append(sps(k, args.steps))
    med = {k: statistics.median(v) for k, v in runs.items()}
    print(f"training steps/s, deep pendulum, one thread, median of {args.repeats} x {args.steps}:")
    for k, label in kinds.items():
        over = 100 * (1 - med[k] / med["dqn"])
        note = "" if k == "dqn" else f"   overhead {over:+.1f}%"
        print(
            f"  {label:22s} {med[k]:8.0f}{note}   (runs: {', '.join(f'{x:.0f}' for x in runs[k])})"
        )


if __name__ == "__main__":
    main()
