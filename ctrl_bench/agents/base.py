"""What an algorithm declares about itself, once: the config, the runner and the tables read it
here and name no algorithm.

A config names an algorithm by ``algo._target_``, the import path of its declaration (an
:class:`Algorithm`), as ``env._target_`` names a scenario; the built-in ones are in
:mod:`ctrl_bench.agents.catalog`. The declaration says:

- its family: ``tabular`` (a scenario's tabular session loop, a switching rule of
  :mod:`ctrl_bench.agents.tabular`), ``policy`` (no learning: the tutor alone, random actions;
  on a scenario's tabular view or its deep env), ``deep`` (an off-policy stable-baselines3
  class, tutored through :class:`ctrl_bench.agents.tutored.TutoredExploration`) or ``agent``
  (a user's own tabular agent: ``algo._target_`` names its factory, :data:`AGENT_PROTOCOL`);
- the action space it needs (``discrete``, ``box`` or ``any``), whether it needs a tutor,
  whether its rows differ by omega, the engines it runs on;
- its label and its place in tables;
- how it is built: :meth:`Algorithm.agent` turns the validated config into the typed settings
  the runner takes (:mod:`ctrl_bench.run.specs`), and a deep agent's model is its ``model``
  class made tutored (:func:`ctrl_bench.run.engines.sb3.build_model`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

from ctrl_bench.checks import ConfigError, import_object

FAMILIES = ("tabular", "policy", "deep", "agent")
ACTIONS = ("discrete", "box", "any")


@dataclass(frozen=True)
class Algorithm:
    """An algorithm's declaration.

    :param name: its ``algo.name``
    :param label: its rows' label in tables (omega is added where rows differ by it)
    :param order: its rows' place in tables: learners first, then the policies that learn
        nothing
    :param family: tabular, policy or deep (module docstring)
    :param actions: the deep env's action space it needs: discrete, box or any
    :param tutored: it needs a tutor (``tutor=NAME``)
    :param omega_rows: its runs with another omega are other rows of a table
    :param engines: the engines it runs on (``engine=``)
    :param rule: a tabular or policy algorithm's switching rule (:mod:`ctrl_bench.agents.tabular`)
    :param model: a deep algorithm's untutored class, ``module:Class``; None: ``algo.class``
        names it (a user's class, :data:`ctrl_bench.agents.catalog.SB3`)
    :param q_learner: a deep algorithm of DQN's family (epsilon-greedy over a Q-function,
        trained as A.1 trains DQN)
    :param lockstep: the fast deep engine trains it (``engine=fast``)
    :param mpql: it needs the reward bounds (4.4) of mpQL's design (Chapter 4)
    :param trainer: what run.json names as its trainer on the stable-baselines3 engine
    :param factory: a user's tabular agent's factory, ``module.name`` (family ``agent``)
    """

    name: str
    label: str
    order: float
    family: str
    actions: str = "any"
    tutored: bool = False
    omega_rows: bool = False
    engines: tuple[str, ...] = ("fast", "gym")
    rule: int | None = None
    model: str | None = None
    q_learner: bool = False
    lockstep: bool = False
    mpql: bool = False
    trainer: str | None = None
    factory: str | None = None

    def __post_init__(self):
        if self.family not in FAMILIES:
            raise ValueError(f"{self.name}: family {self.family!r} is not one of {FAMILIES}")
        if self.actions not in ACTIONS:
            raise ValueError(f"{self.name}: actions {self.actions!r} is not one of {ACTIONS}")

    def label_of(self, config: dict) -> str:
        """The label of a run of this algorithm (a user's class: its class name)."""
        if self.family == "agent" and isinstance(config.get("algo"), dict):
            return str(config["algo"].get("name", self.label))
        if self.model is None and isinstance(config.get("algo"), dict):
            cls = str(config["algo"].get("class", "")).replace(":", ".").rsplit(".", 1)[-1]
            tutored = float(config.get("omega", 0) or 0) > 0
            return f"CT-{cls}" if tutored and cls else (cls or self.label)
        return self.label


@functools.cache
def declaration(target: str) -> Algorithm:
    """The declaration at import path ``target`` (``package.module.NAME``).

    :raises ConfigError: it does not import, or it is not an :class:`Algorithm`
    """
    try:
        found = import_object(target)
    except Exception as e:  # noqa: BLE001 - a user's module may fail any way on import
        raise ConfigError("algo._target_", target, f"cannot import it ({e})") from None
    if isinstance(found, Algorithm):
        return found
    if callable(found):  # a user's tabular agent: its factory
        name = getattr(found, "__name__", target.rpartition(".")[2])
        return Algorithm(name, name, 4.5, "agent", factory=target)
    raise ConfigError(
        "algo._target_",
        target,
        "an algorithm's declaration (ctrl_bench.agents.base.Algorithm) or a tabular agent's "
        "factory (docs/extending.md)",
    )


AGENT_PROTOCOL = """\
A user's tabular agent, made in each session's process as
``factory(n_states, n_actions, rng, **algo.kwargs)`` (``rng``: the session's numpy Generator):

- ``act(state, greedy, tutor) -> int``: the action in state ``state`` (an int); ``greedy``:
  the evaluation rollout (no exploration); ``tutor``: a callable giving the tutor's action on
  the current observation, or None when the run has no tutor;
- ``learn(state, action, reward, next_state, terminated)``: after each training step;
- optional: ``last_source`` ("greedy", "random" or "tutor", who chose the last action, for
  the records) and ``end_episode()`` (at each training episode's end).
"""
