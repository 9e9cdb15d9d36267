"""The scenarios: pendulum, lunar lander, car racing, herding."""

from __future__ import annotations

from collections.abc import Callable


def actor(model, policy: Callable | None = None) -> Callable[[object], int]:
    """obs -> action for an evaluation rollout: ``policy`` when given (e.g. the tutor alone),
    else the model's greedy action (``deterministic=True``: the tutor never acts)."""
    if policy is not None:
        return lambda obs: int(policy(obs))
    return lambda obs: int(model.predict(obs, deterministic=True)[0])
