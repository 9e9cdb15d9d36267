"""The tutor alone or uniformly random actions on a scenario's deep env (a scenario without a
tabular view): E episodes recorded as a learner's are, then one evaluation rollout."""

from __future__ import annotations

import numpy as np

from ctrl_bench.agents import tabular as tab
from ctrl_bench.run import protocol, records
from ctrl_bench.run.specs import RunSpec


def run_policy_session(spec: RunSpec, session: int, seed: np.random.SeedSequence, progress=None):
    """One session of a policy that learns nothing (``family: policy``) on the deep env."""
    sc = spec.scenario
    env_seed, eval_seed = protocol.split_seed(seed)
    rng = np.random.default_rng(seed)
    env = sc.make_deep_env(spec.steps)
    eval_steps = sc.evaluation_steps(spec.steps)
    eval_env = sc.make_deep_env(eval_steps)
    space = env.action_space
    if spec.agent.rule == tab.TUTOR:
        tutor = sc.make_tutor(spec.tutor)
        if space.shape:  # a Box: the tutor's vector clipped to it, as the tutored agents take it

            def act(obs):
                a = np.asarray(tutor(obs), dtype=space.dtype).reshape(space.shape)
                return np.clip(a, space.low, space.high)
        else:

            def act(obs):
                return int(tutor(obs))

        source = tab.SRC_TUTOR
    elif space.shape:  # uniform on the Box, from the session's generator

        def act(obs):
            return rng.uniform(space.low, space.high).astype(space.dtype)

        source = tab.SRC_RANDOM
    else:
        n = int(space.n)
        act, source = (lambda obs: tab.random_action(n, rng)), tab.SRC_RANDOM
    out = records.empty(spec.episodes)
    for e in range(spec.episodes):
        obs, _ = env.reset(seed=env_seed if e == 0 else None)
        ret, k, info = 0.0, 0, {}
        for k in range(1, spec.steps + 1):  # noqa: B007 - k: the episode's length
            obs, r, terminated, truncated, info = env.step(act(obs))
            ret += float(r)
            if terminated or truncated:
                break
        out[e, records.RETURN], out[e, records.LENGTH] = ret, k
        out[e, records.GOAL] = float(bool(info.get("goal", False)))
        out[e, records.SOURCES + source] = k
        records.check_finite(-1 if np.isfinite(ret) else 0, session, e, out)
        if progress is not None:
            progress(session, 1)
    control, traj = sc.evaluate(act, eval_env, eval_steps, eval_seed)
    return records.raw(session, out, traj, control)
