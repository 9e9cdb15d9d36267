"""The scenarios: pendulum, lunar lander, car racing, herding (the thesis's), and any gymnasium
env (``gym``); the interface they share is :mod:`ctrl_bench.scenarios.base`."""

from __future__ import annotations


class ReplayableReset:
    """Mixin for a deep env wrapper (list it before ``gym.Wrapper``) whose episodes depend on
    nothing but the unwrapped env's ``np_random`` and its reset, so that a session checkpointed
    at an episode start can rebuild that episode (:func:`ctrl_bench.agents.ctdqn.training_state`
    reads ``rng_state``, :func:`~ctrl_bench.agents.ctdqn.restore_training_state` calls
    ``restore_rng`` and then resets).

    ``rng_state`` is the generator's state before the last unseeded reset: None before the
    first reset and after a seeded one (a checkpoint cannot replay those). The wrapper's reset
    must set all of its own per-episode state (step counter, return, stacked frames, ...) and
    call this one for the inner reset; it changes no draw, so records are as without it.
    """

    rng_state: dict | None = None

    def reset(self, *, seed=None, options=None):
        base = self.env.unwrapped
        self.rng_state = None if seed is not None else base.np_random.bit_generator.state
        return super().reset(seed=seed, options=options)

    def restore_rng(self, state: dict) -> None:
        """Set the generator to ``state`` (a checkpoint's ``rng_state``), for the next reset."""
        self.env.unwrapped.np_random.bit_generator.state = state
