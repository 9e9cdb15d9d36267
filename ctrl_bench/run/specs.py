"""What a run is: typed settings of its agent, its tutor and the runner, and its seeds.

The config layer (:mod:`ctrl_bench.config`) builds these from a validated config; everything
downstream takes them as plain, picklable values (a session's process builds its own env,
tutor and model from them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctrl_bench.agents import tabular as tab
from ctrl_bench.design import Design
from ctrl_bench.tutors import TutorSpec

ENGINES = ("fast", "gym")


@dataclass(frozen=True)
class TabularAgent:
    """Parameters of the tabular Q-learning core and its switching rule.

    :param name: the algorithm's name (its declaration: :mod:`ctrl_bench.agents.catalog`)
    :param alpha: learning rate of (5.4)
    :param gamma: discount factor of (5.4)
    :param epsilon: epsilon^rl of the epsilon-greedy policy (5.3)
    :param epsilon_c: epsilon^c of the tutor policy (5.2)
    :param omega: pCTQL's probability of the tutor's action (5.10)
    :param d_bar: mpQL's goal region G = {x : ||x - x*|| < d_bar} (4.1)
    :param k_s: mpQL's settling time requirement (4.1)
    :param k_p: mpQL's presence time requirement (4.2)
    :param sigma: mpQL's threshold on the return (4.7) and on max_u Q (Algorithm 1)
    :param rule: the switching rule of :mod:`ctrl_bench.agents.tabular` (from the declaration)
    """

    name: str
    alpha: float
    gamma: float
    epsilon: float
    epsilon_c: float
    omega: float = 0.0
    d_bar: float = 0.0
    k_s: int = 0
    k_p: int = 0
    sigma: float = 0.0
    rule: int = tab.QL

    @property
    def beta(self) -> float:
        if self.rule == tab.PCTQL:
            return tab.pctql_beta(self.omega, self.epsilon_c)
        return 1.0

    def params(self) -> tab.AgentParams:
        return tab.AgentParams(
            rule=self.rule,
            alpha=self.alpha,
            gamma=self.gamma,
            epsilon=self.epsilon,
            epsilon_c=self.epsilon_c,
            beta=self.beta,
            sigma=self.sigma,
        )


@dataclass(frozen=True)
class DeepAgent:
    """A deep off-policy agent on stable-baselines3 (or sb3-contrib, or a user's class), tutored
    through :class:`ctrl_bench.agents.tutored.TutoredExploration`.

    :param name: the algorithm's name (its declaration: :mod:`ctrl_bench.agents.catalog`)
    :param omega: probability of the tutor's action at a training step (5.10)
    :param net_arch: hidden layer sizes of the networks (ReLU)
    :param learning_rate: Adam learning rate
    :param gamma: discount factor
    :param epsilon: epsilon^rl, constant (DQN's family)
    :param buffer_size: replay buffer size N_b
    :param batch_size: minibatch sampled at every step
    :param learning_starts: steps of random actions before learning (the thesis has none: 0)
    :param snapshot_episode: the greedy policy's control metrics are taken after this episode
    :param policy: mlp (dense layers ``net_arch``) or cnn (A.1's convolutional body, then a
        dense layer of ``net_arch[0]``)
    :param action_noise: TD3's Gaussian exploration noise, std on the [-1, 1]-scaled action
    :param kwargs: the algorithm's other constructor arguments, as (name, value) pairs
    :param model: the class trained, ``module:Class`` (its untutored stable-baselines3 class;
        the tutored one is made from it, :func:`ctrl_bench.agents.tutored.tutored_class`)
    :param q_learner: DQN's family, trained as A.1 trains DQN (a minibatch every step, a
        constant epsilon, the target copied at each episode end)
    :param tutor_use: how the tutor is used (:mod:`ctrl_bench.agents.tutor_use`)
    """

    name: str
    omega: float
    net_arch: tuple[int, ...]
    learning_rate: float
    gamma: float
    epsilon: float
    buffer_size: int
    batch_size: int
    learning_starts: int
    snapshot_episode: int
    policy: str = "mlp"
    action_noise: float = 0.0
    kwargs: tuple = ()
    model: str = "stable_baselines3:DQN"
    q_learner: bool = True
    tutor_use: tuple = ()  # the tutor_use node's (key, value) pairs; (): the thesis's coin


@dataclass(frozen=True)
class CustomAgent:
    """A user's tabular agent (:data:`ctrl_bench.agents.base.AGENT_PROTOCOL`).

    :param name: its ``algo.name``
    :param factory: what makes it, ``module.name``
    :param kwargs: the factory's keyword arguments (``algo.kwargs``), as (name, value) pairs
    """

    name: str
    factory: str
    kwargs: tuple = ()


@dataclass(frozen=True)
class RunSpec:
    """One run: a scenario (:class:`ctrl_bench.scenarios.base.Scenario`), an agent, a tutor
    and the runner's settings."""

    scenario: object
    agent: TabularAgent | DeepAgent | CustomAgent
    tutor: TutorSpec | None
    sessions: int
    episodes: int
    steps: int
    seed: int
    engine: str = "fast"
    jobs: int | None = None
    design: Design | None = None  # mpQL's reward design (Chapter 4)
    session: int | None = None  # run only this session of the S (a unit of work for a cluster)
    checkpoint_every: int = 0  # deep agents: save the session every this many episodes (0: off)
    checkpoint_dir: str | None = None  # set by the runner: the run's sessions/ folder
    algorithm: str = ""  # the declaration's import path (``algo._target_``)
    save_model: bool = False  # keep each session's trained agent (build_spec: the config's)
    log: str | None = None  # "tensorboard": TensorBoard logs (ctrl_bench.run.tblog)
    log_dir: str | None = None  # set by the runner: the run's tensorboard/ folder

    @property
    def declared(self):
        """The algorithm's declaration (:class:`ctrl_bench.agents.base.Algorithm`)."""
        from ctrl_bench.agents.base import declaration

        return declaration(self.algorithm)


def session_seeds(seed: int, sessions: int) -> list[np.random.SeedSequence]:
    """One independent seed sequence per session, spawned from the run's root seed."""
    return np.random.SeedSequence(seed).spawn(sessions)


def in_lockstep(spec: RunSpec) -> bool:
    """Whether the run's sessions train together on the fast deep engine
    (:mod:`ctrl_bench.run.engines.lockstep`): an algorithm declared for it, ``engine=fast``."""
    return spec.engine == "fast" and spec.declared.lockstep
