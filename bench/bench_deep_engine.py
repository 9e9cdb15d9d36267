"""Benchmark: network-updates a second of the two deep engines on the lunar lander, one core.

    python bench/bench_deep_engine.py [--repeats 3] [--episodes 4] [--steps 250]

The reference (``engine=gym``: stable-baselines3's DQN, CT-DQN's class) trains one session;
the fast engine (``engine=fast``: :mod:`ctrl_bench.run.engines.lockstep`) trains S sessions together
(S = 3, a run of Tables 5.7-5.8; S = 6, a core's share of a table's 12 sessions on two cores;
and S = 12, a table's four rows of three). The fast engine
flushes denormal floats to zero while it trains (Adam's second moments decay into them, where
the CPU is several times slower); the reference runs as its records were made, without, and
once more with the flush, to show what that alone buys it. Both are CT-DQN
at omega = 0.05 with Appendix A.1's lander settings (8-128-128-4, a minibatch of 64 at every
step), E episodes of at most N steps; one network-update is one env step with its gradient
step, so the rate is the sessions' env steps over the wall time, env and evaluation included.

The fast engine is read twice, from the same run. Whole run: every session's E episodes,
while the stack sheds the sessions that finish first (their episodes were shorter), so that
fewer and fewer share each update; the table gives the stack's mean occupancy (session-steps
per lockstep step); it pays for all S greedy evaluations. All live: the run up to the moment
its first session finishes, when every session has taken as many steps as that one (the
stack is full throughout, and one evaluation is inside the time): near the regime of a
full-scale table, whose lander sessions (E = 1000) keep the stack nearly full (the committed
run's 12, of 0.53-0.72 million steps each, would have kept 10.5 in one stack on average; its
two stacks of 6 kept 5.4 and 5.65).
Side by side in one process, alternating, medians over the repeats (after one short untimed
run of each engine, which loads what a first run loads); then the bound the fast
engine sits under: the GEMM FLOPs of one update at this machine's measured batched-GEMM rate.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch

CONF = Path(__file__).resolve().parent.parent / "conf"


def spec_for(engine: str, sessions: int, episodes: int, steps: int):
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from ctrl_bench.config import build_spec

    overrides = ["env=lunar", "algo=ctdqn", "omega=0.05", f"sessions={sessions}",
                 f"episodes={episodes}", f"steps={steps}", f"engine={engine}",
                 "seed=0"]  # fmt: skip
    with initialize_config_dir(version_base=None, config_dir=str(CONF)):
        cfg = OmegaConf.to_container(compose("config", overrides=overrides), resolve=True)
    return build_spec(cfg)


def rate(engine: str, sessions: int, episodes: int, steps: int, more: dict | None = None):
    """Network-updates a second: env steps of all sessions (one gradient step each) / wall.

    ``engine``: "gym", "gym-flushed" or "fast" (the whole run). For the fast engine, ``more``
    (a dict) gets, from the same run, "live": the rate up to the first session's end (all
    sessions in the stack), and "occupancy": the stack's mean number of sessions per
    lockstep step over the whole run."""
    from ctrl_bench.run import run_session, session_seeds
    from ctrl_bench.run.engines.lockstep import run_sessions
    from ctrl_bench.run.records import LENGTH
    from ctrl_bench.run.store import STORE

    spec = spec_for(engine.split("-")[0], sessions, episodes, steps)
    seeds = session_seeds(spec.seed, sessions)
    t0 = time.perf_counter()
    if engine.startswith("gym"):
        torch.set_flush_denormal(engine == "gym-flushed")
        raws = [run_session(spec, 0, seeds[0])]
        torch.set_flush_denormal(False)
        wall = time.perf_counter() - t0
        return float(raws[0]["out"][:, LENGTH].sum()) / wall
    steps_of, first_wall = [], None
    for raw in run_sessions(spec, list(enumerate(seeds)), store=STORE):
        steps_of.append(float(raw["out"][:, LENGTH].sum()))
        if first_wall is None:  # every session has stepped as often as this first one
            first_wall = time.perf_counter() - t0
    wall = time.perf_counter() - t0
    if more is not None:
        more["live"] = sessions * steps_of[0] / first_wall
        more["occupancy"] = sum(steps_of) / max(steps_of)
    return sum(steps_of) / wall


def flop_bound(sizes: list[int], batch: int, sessions: int, repeats: int = 200) -> tuple:
    """(FLOPs of one network-update, the measured batched-GEMM rate, updates/s at that rate)."""
    pairs = list(zip(sizes[:-1], sizes[1:], strict=True))
    fwd = sum(batch * i * o for i, o in pairs)  # multiply-adds of one forward pass
    d_in = sum(batch * i * o for i, o in pairs[1:])  # the backward's input gradients
    flops = 2 * (2 * fwd + fwd + d_in)  # online and target forwards, weight grads, input grads
    mats = [(torch.randn(sessions, batch, i), torch.randn(sessions, i, o)) for i, o in pairs]
    for x, w in mats:
        torch.bmm(x, w)
    t0 = time.perf_counter()
    for _ in range(repeats):
        for x, w in mats:
            torch.bmm(x, w)
    gemm = 2 * fwd * sessions * repeats / (time.perf_counter() - t0)
    return flops, gemm, gemm / flops


def update_rate(sizes: list[int], batch: int, sessions: int, repeats: int = 300) -> float:
    """Network-updates a second of the fast engine's stacked update alone (no env, no action
    choice, no buffer): :func:`ctrl_bench.run.engines.lockstep.td_update` on a fixed minibatch."""
    from ctrl_bench.run.engines import lockstep as L

    joint, online, target = L.paired(L.init_params(sizes, list(range(sessions))))
    adam = L.StackedAdam(online, 1e-4)
    g = torch.Generator().manual_seed(0)
    x = torch.randn(2 * sessions, batch, sizes[0], generator=g)  # obs, then next obs
    rows = torch.zeros(sessions, batch, 3)  # action, reward, done: views, as the engine's
    rows[..., 0] = torch.randint(0, sizes[-1], (sessions, batch), generator=g).float()
    rows[..., 1] = torch.randn(sessions, batch, generator=g)
    data = (x[:sessions], rows[..., 0:1], rows[..., 1:2], x[sessions:], rows[..., 2:3])
    torch.set_flush_denormal(True)  # as the engine's update runs
    try:
        for _ in range(20):
            L.td_update(online, target, adam, data, 0.99, joint=(joint, x))
        t0 = time.perf_counter()
        for _ in range(repeats):
            L.td_update(online, target, adam, data, 0.99, joint=(joint, x))
        return sessions * repeats / (time.perf_counter() - t0)
    finally:
        torch.set_flush_denormal(False)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--steps", type=int, default=250)
    args = ap.parse_args()
    torch.set_num_threads(1)
    # S = 3: a run of Tables 5.7-5.8; 6: a core's stack when a table's 12 sessions share two
    # cores (hydra/launcher=lockstep); 12: the table's 4 rows x 3 in one stack
    stacks = (3, 6, 12)
    kinds = [("gym", 1), ("gym-flushed", 1)] + [("fast", s) for s in stacks]
    rates: dict = {k: [] for k in kinds}
    for engine, s in (("gym", 1), ("fast", 3)):  # untimed: imports, numba's kernels, allocator
        rate(engine, s, 1, 50)
    occupancy: dict = {("fast", s): [] for s in stacks}
    for _ in range(args.repeats):
        for engine, s in kinds:
            more: dict = {}
            rates[(engine, s)].append(rate(engine, s, args.episodes, args.steps, more))
            if more:  # the fast engine's all-live reading, from the same run
                rates.setdefault(("fast-live", s), []).append(more["live"])
                occupancy[(engine, s)].append(more["occupancy"])
    order = kinds[:2] + [(e, s) for s in stacks for e in ("fast", "fast-live")]
    med = {k: statistics.median(rates[k]) for k in order}
    ref = med[("gym", 1)]
    print(f"lunar lander, CT-DQN omega 0.05, E = {args.episodes} x N <= {args.steps}, one "
          f"thread, medians of {args.repeats}")  # fmt: skip
    print(f"{'engine':<40}{'updates/s':>12}{'x reference':>13}")
    for (engine, s), v in med.items():
        names = {"gym": "gym (stable-baselines3), 1 session",
                 "gym-flushed": "gym, denormals flushed (as fast)",
                 "fast-live": f"fast, S = {s}, all live"}  # fmt: skip
        if engine == "fast":
            occ = statistics.median(occupancy[(engine, s)])
            names["fast"] = f"fast, S = {s}, whole run ({occ:.1f} live)"
        name = names[engine]
        print(f"{name:<40}{v:>12.0f}{v / ref:>13.2f}")
    sizes = [8, 128, 128, 4]
    flops, gemm, bound = flop_bound(sizes, 64, 12)
    print(f"bound: {flops / 1e6:.2f} MFLOP per update (GEMMs of 8-128-128-4, batch 64) at the "
          f"measured {gemm / 1e9:.0f} GFLOP/s batched GEMM = {bound:.0f} updates/s; the fast "
          f"engine at S = 12 reaches {med[('fast', 12)] / bound:.0%} of it (all live: "
          f"{med[('fast-live', 12)] / bound:.0%})")  # fmt: skip
    alone = statistics.median(update_rate(sizes, 64, 12) for _ in range(args.repeats))
    one = statistics.median(update_rate(sizes, 64, 1) for _ in range(args.repeats))
    per = (1e6 * 12 / alone - 1e6 / one) / 11  # us a session adds to a stacked update
    print(f"the stacked update alone (no env, action choice, buffer or evaluation), S = 12: "
          f"{alone:.0f} updates/s, {alone / bound:.0%} of the bound; a stacked update of S "
          f"sessions takes about {1e6 / one - per:.0f} + {per:.0f} S us (from S = 1 and "
          f"12)")  # fmt: skip


if __name__ == "__main__":
    main()
