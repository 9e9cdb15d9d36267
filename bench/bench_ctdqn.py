"""Benchmark: the tutored-exploration overhead, training steps per second of CT-DQN against
stock stable-baselines3 DQN and of CT-SAC against stock SAC.

    python bench/bench_ctdqn.py [--repeats 5] [--steps 2000] [--sac-steps 1000] [--algo all]

DQN: the deep pendulum, Appendix A.1 (hidden 128 and 64, batch 64 at every step, lr 1e-3,
gamma 0.99, epsilon 0.02; a 1e5 replay buffer to keep memory small). SAC: the pendulum with its
continuous torque, rl-baselines3-zoo's Pendulum-v1 settings (lr 1e-3, else SB3's defaults:
[256, 256], batch 256, a gradient step every env step; warm-up 100 steps). One torch thread, the
same seed; the stock class, the tutored one with omega = 0 and with omega = 0.05 are built and
trained in turn within each repeat; medians of steps per second and the overhead against stock.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from stable_baselines3 import DQN, SAC

from ctrl_bench.agents.ctdqn import CTDQN
from ctrl_bench.agents.tutored import CTSAC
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


SAC_KW = dict(learning_rate=1e-3, learning_starts=100, buffer_size=100_000, device="cpu",
              seed=0, verbose=0)  # fmt: skip
KINDS = {
    "dqn": {
        "dqn": "stock SB3 DQN",
        "ctdqn0": "CT-DQN, omega = 0",
        "ctdqn5": "CT-DQN, omega = 0.05",
    },
    "sac": {
        "sac": "stock SB3 SAC",
        "ctsac0": "CT-SAC, omega = 0",
        "ctsac5": "CT-SAC, omega = 0.05",
    },
}


def _pendulum(name: str):
    """The deep pendulum's scenario as conf/env/NAME.yaml states it, reward (3.9)."""
    from ctrl_bench import compose

    return pend.Pendulum.from_config(compose([f"env={name}", "env.reward=gym"], validate=False))


def sps(kind: str, steps: int) -> float:
    omega = 0.0 if kind.endswith("0") else 0.05
    if kind.startswith(("dqn", "ctdqn")):
        env = _pendulum("pendulum").make_deep_env(400)
        if kind == "dqn":
            model = DQN("MlpPolicy", env, **KW)
        else:
            tutor = pend.PolePlacementTutor([5.83, 1.83])
            model = CTDQN("MlpPolicy", env, tutor=tutor, omega=omega, **KW)
    else:
        env = _pendulum("pendulum_continuous").make_deep_env(400)
        if kind == "sac":
            model = SAC("MlpPolicy", env, **SAC_KW)
        else:
            tutor = pend.SaturatedFeedbackTutor([5.83, 1.83])
            model = CTSAC("MlpPolicy", env, tutor=tutor, omega=omega, **SAC_KW)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=2000, help="DQN's training steps a run")
    ap.add_argument("--sac-steps", type=int, default=1000, help="SAC's training steps a run")
    ap.add_argument("--algo", choices=["dqn", "sac", "all"], default="all")
    args = ap.parse_args()
    torch.set_num_threads(1)
    for algo in ("dqn", "sac") if args.algo == "all" else (args.algo,):
        kinds = KINDS[algo]
        steps = args.steps if algo == "dqn" else args.sac_steps
        runs = {k: [] for k in kinds}
        sps(algo, 200)  # warm up torch
        for _ in range(args.repeats):
            for k in kinds:
                runs[k].append(sps(k, steps))
        med = {k: statistics.median(v) for k, v in runs.items()}
        where = "deep pendulum" if algo == "dqn" else "pendulum, continuous torque"
        print(f"training steps/s, {where}, one thread, median of {args.repeats} x {steps}:")
        for k, label in kinds.items():
            over = 100 * (1 - med[k] / med[algo])
            note = "" if k == algo else f"   overhead {over:+.1f}%"
            runs_text = ", ".join(f"{x:.0f}" for x in runs[k])
            print(f"  {label:22s} {med[k]:8.0f}{note}   (runs: {runs_text})")


if __name__ == "__main__":
    main()
