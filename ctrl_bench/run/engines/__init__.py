"""The engines that train one session: a scenario's own tabular loop, a policy on the deep env
(:mod:`.policy`), stable-baselines3 (:mod:`.sb3`) and the fast deep engine (:mod:`.lockstep`),
which trains several sessions at once."""

from __future__ import annotations

import numpy as np

from ctrl_bench.run.specs import RunSpec, in_lockstep


def run_session(
    spec: RunSpec,
    session: int,
    seed: np.random.SeedSequence,
    progress=None,
    fingerprint: str | None = None,
) -> dict:
    """Train one session and roll out its final policy; returns raw arrays.

    :param progress: called with (session, number of episodes just finished)
    :param fingerprint: what produced the session (:func:`ctrl_bench.run.rundir.fingerprint`),
        carried by its checkpoints
    :raises NumericalFault: when a return or a Q-value becomes NaN or infinite
    """
    family = spec.declared.family
    if family == "deep":
        if in_lockstep(spec):
            prints = {session: fingerprint} if fingerprint is not None else None
            return run_group(spec, [(session, seed)], progress, prints)[0]
        from ctrl_bench.run.engines.sb3 import run_deep_session

        return run_deep_session(spec, session, seed, progress, fingerprint)
    if family == "agent":
        return spec.scenario.run_agent(spec, session, seed, progress)
    if spec.scenario.tabular:
        return spec.scenario.run_tabular(spec, session, seed, progress)
    from ctrl_bench.run.engines.policy import run_policy_session

    return run_policy_session(spec, session, seed, progress)


def run_group(spec: RunSpec, items: list, progress=None, fingerprints=None) -> list[dict]:
    """Sessions ``items`` ((index, seed sequence), ...) trained together on the fast deep
    engine; their raw results in the order they finished."""
    from ctrl_bench.run.engines.lockstep import run_sessions
    from ctrl_bench.run.store import STORE

    return list(run_sessions(spec, items, progress, fingerprints, STORE))
