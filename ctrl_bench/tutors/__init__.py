"""Tutors not tied to one thesis scenario.

A tutor is a plain callable, ``tutor(obs) -> int``: it takes the observation exactly as the
gymnasium environment returns it and gives an action of that environment's ``Discrete`` action
space. The ones here are textbook controllers for gymnasium's classic-control tasks (an LQR for
``CartPole-v1``, an energy-pumping rule for ``MountainCar-v0``); each is meant to be named in a
Hydra config as ``tutor._target_`` with its keyword arguments next to it. This package imports
nothing heavy, so that listing or configuring tutors costs nothing; import the submodules.

:class:`TutorSpec` is how a config names any tutor: ``tutor._target_`` and its arguments.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

from ctrl_bench.checks import ConfigError, import_object

TUTOR_LABEL_KEYS = ("_target_", "name")  # tutor keys that are not the factory's arguments


@dataclass(frozen=True)
class TutorSpec:
    """A tutor as the config names it: ``target`` (``package.module.factory``) and the keyword
    arguments it is called with. Built in each session's process (:meth:`build`), so the
    tutor itself need not be picklable.

    :param target: the importable callable that returns the tutor
    :param kwargs: its keyword arguments (plain values: numbers, strings, lists, mappings)
    """

    target: str
    kwargs: dict = field(default_factory=dict)

    @classmethod
    def from_config(cls, tutor: dict | None) -> TutorSpec | None:
        """The spec of a ``tutor`` config node; None when it names no ``_target_``."""
        if not isinstance(tutor, dict) or tutor.get("_target_") is None:
            return None
        target = tutor["_target_"]
        if not isinstance(target, str) or not target.strip():
            raise ConfigError(
                "tutor._target_", target, "an importable name: package.module.factory"
            )
        args = {k: v for k, v in tutor.items() if k not in TUTOR_LABEL_KEYS}
        return cls(target, args)

    def build(self, **context):
        """Call the factory with the config's arguments and ``context`` (what the scenario
        adds, e.g. the herding env's time step).

        :raises ConfigError: the factory cannot be imported or refuses its arguments
        """
        try:
            factory = import_object(self.target)
        except Exception as e:  # noqa: BLE001 - a user's module may fail any way on import
            raise ConfigError("tutor._target_", self.target, f"cannot import it ({e})") from None
        if not callable(factory):
            raise ConfigError("tutor._target_", self.target, "not a callable")
        kwargs = copy.deepcopy(self.kwargs)  # a factory may keep or change what it is given
        try:
            tutor = factory(**kwargs, **context)
        except Exception as e:  # noqa: BLE001 - a user's factory: whatever it raises, one line
            message = " ".join(str(e).split())
            raise ConfigError("tutor._target_", self.target, f"building the tutor failed: "
                              f"{type(e).__name__}: {message}") from None  # fmt: skip
        if not callable(tutor):
            raise ConfigError(
                "tutor._target_", self.target, "it must return a callable obs -> action"
            )
        return tutor

    def is_target(self, obj) -> bool:
        """Whether this spec names ``obj`` (a class or function)."""
        name = f"{obj.__module__}.{obj.__qualname__}"
        return self.target.replace(":", ".") == name
