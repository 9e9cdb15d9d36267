"""The inverted pendulum of thesis Sections 3.3.1 and 5.4.2, for the tabular agents.

Everything the thesis says about this testbed lives here: gymnasium's ``Pendulum-v1`` dynamics,
the non-uniform state and action grids of 3.3.1, the rewards (3.8) and (3.9), the goal condition,
the fixed initial condition, the pole-placement tutor with its projection (5.16), and the greedy
rollout the control metrics of Def. 3.2.2 are computed on.

Two engines run a session:

- ``gym``: a Python loop around gymnasium's own ``Pendulum-v1`` (the reference);
- ``fast``: one numba-compiled loop with the same dynamics, written as gymnasium writes them.

Both call the same compiled pieces: the switching rules and Q-update of
:mod:`ctrl_bench.agents.tabular`, and :func:`transition` below (discretisation, reward, update,
goal check). The tabular state is the physical state ``x = [theta, theta_dot]`` with theta
wrapped to [-pi, pi) and 0 upright, read from ``env.unwrapped.state`` (the float32 observation
would lose precision).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import gymnasium as gym
import numpy as np
from numba import njit

from ctrl_bench import design, metrics
from ctrl_bench.agents import tabular as tab
from ctrl_bench.agents.catalog import of_config
from ctrl_bench.checks import ConfigError, choice, get, integer, is_matrix, is_real, real
from ctrl_bench.run.records import GOAL, LENGTH, N_OUT, RETURN, SOURCES
from ctrl_bench.scenarios import ReplayableReset
from ctrl_bench.scenarios.base import Scenario, TutorSpec, check_finite, raw, with_agent

# Pendulum-v1's constants (gymnasium/envs/classic_control/pendulum.py); the thesis uses its
# defaults: a rod of l = 1 m, m = 1 kg, I = m l^2 / 3, sampling time 0.05 s.
G = 10.0
M = 1.0
L = 1.0
DT = 0.05
MAX_SPEED = 8.0
MAX_TORQUE = 2.0

REWARDS = {"prize": 0, "gym": 1}  # eq. (3.8), eq. (3.9)
PRIZE_NORMS = {"state": 0, "angle": 1}  # the prize (5.6) while ||x|| < theta, or |theta_k| < theta
DISCRETISATIONS = {"nearest": 0, "interval": 1}  # a state's grid point: the nearest one, or the
# left end of the interval [g_i, g_i+1) that holds it


# --- grids of Section 3.3.1 -------------------------------------------------------------------


def _half_open(a: float, b: float, n: int) -> np.ndarray:
    """n equally spaced values on (a, b]."""
    return np.linspace(a, b, n + 1)[1:]


def _mirror(negative_half: np.ndarray) -> np.ndarray:
    """Mirror a grid on [lo, 0] onto [0, -lo]; 0 is shared, so it appears once."""
    assert negative_half[-1] == 0.0
    return np.concatenate([negative_half, -negative_half[-2::-1]])


def theta_grid() -> np.ndarray:
    """39 angles: 8 on [-pi, -pi/9], 7 on (-pi/9, -pi/36], 5 on (-pi/36, 0], mirrored."""
    pi = math.pi
    neg = np.concatenate(
        [np.linspace(-pi, -pi / 9, 8), _half_open(-pi / 9, -pi / 36, 7), _half_open(-pi / 36, 0, 5)]
    )
    return _mirror(neg)


def theta_dot_grid() -> np.ndarray:
    """37 angular velocities: 10 on [-8, -1], 9 on (-1, 0], mirrored."""
    return _mirror(np.concatenate([np.linspace(-8, -1, 10), _half_open(-1, 0, 9)]))


def action_grid() -> np.ndarray:
    """25 torques: 9 on [-2, -0.2], 4 on (-0.2, 0], mirrored."""
    return _mirror(np.concatenate([np.linspace(-2, -0.2, 9), _half_open(-0.2, 0, 4)]))


def midpoints(grid: np.ndarray) -> np.ndarray:
    """Cell boundaries for nearest-value discretisation on a sorted grid."""
    return 0.5 * (grid[1:] + grid[:-1])


def cuts(grid: np.ndarray, discretisation: str) -> np.ndarray:
    """Cell boundaries on a sorted grid for :func:`state_index`'s search: the midpoints
    (``nearest``), or (``interval``: the cell of g_i is [g_i, g_i+1), values below g_0 fall in
    it) the float just below each grid point after the first, so that counting the boundaries
    strictly below x counts the grid points at or below it."""
    if discretisation == "nearest":
        return midpoints(grid)
    return np.nextafter(grid[1:], -np.inf)


# --- compiled pieces shared by both engines ---------------------------------------------------


class Params(NamedTuple):
    """Everything the compiled loops need, as plain numbers and arrays."""

    theta_mid: np.ndarray  # cell boundaries of the theta grid (:func:`cuts`)
    theta_dot_mid: np.ndarray
    n_theta_dot: int
    actions: np.ndarray
    K: np.ndarray  # tutor gain, v = -K x
    reward: int  # REWARDS value
    prize: float  # rho_bar of (5.6)
    prize_radius: float  # theta of (5.6)
    goal_radius: float  # ||x_k|| < goal_radius for the goal condition
    goal_window: int  # N_hat
    theta0: float
    theta_dot0: float
    d_bar: float  # radius of mpQL's goal region G; 0 disables the correction (4.5)
    c_in: float  # correction inside G (4.5)
    c_exit: float  # correction on leaving G (4.5)
    x0_random: bool = False  # training episodes start where Pendulum-v1's reset puts them
    prize_angle: bool = False  # the prize (5.6) while |theta| < theta, not ||x|| < theta


@njit(cache=True)
def angle_normalize(th):
    return ((th + np.pi) % (2 * np.pi)) - np.pi


@njit(cache=True)
def pendulum_step(th, thdot, u):
    """One step of Pendulum-v1, operation for operation as gymnasium writes it."""
    u = min(max(u, -MAX_TORQUE), MAX_TORQUE)
    newthdot = thdot + (3 * G / (2 * L) * np.sin(th) + 3.0 / (M * L**2) * u) * DT
    newthdot = min(max(newthdot, -MAX_SPEED), MAX_SPEED)
    newth = th + newthdot * DT
    return newth, newthdot


@njit(cache=True)
def state_index(x1, x2, p):
    """Index of x = [x1, x2]'s cell in the flattened state grid, between the boundaries of
    :func:`cuts`: its nearest grid point, or the left end of the interval that holds it."""
    i = np.searchsorted(p.theta_mid, x1)
    j = np.searchsorted(p.theta_dot_mid, x2)
    return i * p.n_theta_dot + j


@njit(cache=True)
def reward(kind, x1_prev, x2_prev, x1, x2, u, prize, prize_radius, prize_angle=False):
    """r(x_k, x_{k-1}, u_{k-1}): eq. (3.8) when kind == 0, eq. (3.9) when kind == 1; the
    prize (5.6) of (3.8) is paid while ||x_k|| < prize_radius (|theta_k| with prize_angle)."""
    if kind == 0:
        d_prev = x1_prev * x1_prev + 0.1 * x2_prev * x2_prev
        d = x1 * x1 + 0.1 * x2 * x2
        near = abs(x1) if prize_angle else math.sqrt(x1 * x1 + x2 * x2)
        rho = prize if near < prize_radius else 0.0  # eq. (5.6)
        return d_prev - d + rho
    return -(x1 * x1) - 0.1 * x2 * x2 - 0.001 * u * u


@njit(cache=True)
def tutor_index(x1, x2, K, actions):
    """g(x) of eq. (5.16): the action nearest to v = -K x (first one on a tie)."""
    v = -(K[0] * x1 + K[1] * x2)
    best = 0
    best_d = abs(v - actions[0])
    for a in range(1, actions.shape[0]):
        d = abs(v - actions[a])
        if d < best_d:
            best = a
            best_d = d
    return best


@njit(cache=True, inline="always")
def transition(Q, s, a, x1, x2, nx1, nx2, u, learn, agent, p):
    """Reward, next discrete state and Q-update of one step; the engines' common middle."""
    r = reward(p.reward, x1, x2, nx1, nx2, u, p.prize, p.prize_radius, p.prize_angle)
    if p.d_bar > 0.0:  # mpQL's reward r^b + c of (4.3), G = {x : ||x - x*|| < d_bar}
        r += design.correction(
            math.hypot(x1, x2) < p.d_bar, math.hypot(nx1, nx2) < p.d_bar, p.c_in, p.c_exit
        )
    s_next = state_index(nx1, nx2, p)
    v = tab.q_update(Q, s, a, r, s_next, agent.alpha, agent.gamma) if learn else 0.0
    return r, s_next, v


@njit(cache=True)
def _in_window(k, steps, goal_window):
    """Whether state x_k falls in the goal window [N - N_hat, N]."""
    return k >= steps - goal_window


OUT_COLUMNS = N_OUT  # ctrl_bench.run.records.OUT: return, length, goal, a step count per source


@njit(cache=True)
def run_episodes_fast(Q, n_episodes, steps, agent, p, rng, out, traj):
    """The fast engine: n_episodes episodes of ``steps`` steps, dynamics and learning fused.

    ``out`` is an (n_episodes, OUT_COLUMNS) array receiving return, length, goal and the step
    count of each action source; ``traj`` an (steps + 1, 2) array receiving x_k of the last
    episode (or empty). Returns the index of the first episode whose return or a Q-value
    became NaN or infinite (the loop stops there), or -1.
    """
    r_ = agent.rule
    learn = r_ == tab.QL or r_ == tab.CTQL or r_ == tab.PCTQL or r_ == tab.MPQL
    for e in range(n_episodes):
        th = p.theta0
        thd = p.theta_dot0
        if p.x0_random:  # Pendulum-v1's reset: theta ~ U[-pi, pi], theta_dot ~ U[-1, 1]
            th = rng.uniform(-np.pi, np.pi)
            thd = rng.uniform(-1.0, 1.0)
        x1 = angle_normalize(th)
        x2 = thd
        s = state_index(x1, x2, p)
        goal = not (_in_window(0, steps, p.goal_window) and math.hypot(x1, x2) >= p.goal_radius)
        if traj.shape[0] > 0:
            traj[0, 0] = x1
            traj[0, 1] = x2
        ret = 0.0
        finite = True
        n_tutor = n_random = n_greedy = n_tutor_random = 0
        for k in range(steps):
            a, src = _select(Q[s], x1, x2, agent, p, rng)
            u = p.actions[a]
            th, thd = pendulum_step(th, thd, u)
            nx1 = angle_normalize(th)
            nx2 = thd
            r, s, v = transition(Q, s, a, x1, x2, nx1, nx2, u, learn, agent, p)
            ret += r
            finite &= np.isfinite(v)
            n_greedy += src == tab.SRC_GREEDY
            n_random += src == tab.SRC_RANDOM
            n_tutor += src == tab.SRC_TUTOR
            n_tutor_random += src == tab.SRC_TUTOR_RANDOM
            if _in_window(k + 1, steps, p.goal_window) and math.hypot(nx1, nx2) >= p.goal_radius:
                goal = False
            if traj.shape[0] > 0:
                traj[k + 1, 0] = nx1
                traj[k + 1, 1] = nx2
            x1 = nx1
            x2 = nx2
        out[e, RETURN] = ret
        out[e, LENGTH] = steps
        out[e, GOAL] = goal
        out[e, SOURCES + tab.SRC_GREEDY] = n_greedy
        out[e, SOURCES + tab.SRC_RANDOM] = n_random
        out[e, SOURCES + tab.SRC_TUTOR] = n_tutor
        out[e, SOURCES + tab.SRC_TUTOR_RANDOM] = n_tutor_random
        out[e, SOURCES + tab.SRC_EXPLOIT] = steps - n_greedy - n_random - n_tutor - n_tutor_random
        if not (finite and np.isfinite(ret)):
            return e
    return -1


@njit(cache=True, inline="always")
def _select(q_row, x1, x2, agent, p, rng):
    """The agent's choice, with the tutor's g(x) computed only when it is asked for."""
    a, src = tab.select(
        agent.rule, q_row, agent.epsilon, agent.epsilon_c, agent.beta, agent.sigma, rng
    )
    if a == tab.ASK_TUTOR:
        a = tutor_index(x1, x2, p.K, p.actions)
    return a, src


def run_episodes_gym(env, Q, n_episodes, steps, agent, p, rng, out, traj):
    """The gym engine: the same episodes through gymnasium's ``Pendulum-v1``.

    Same arguments as :func:`run_episodes_fast`, plus a ``Pendulum-v1`` env seeded once per
    session; the per-step algorithm is the same compiled code.
    """
    learn = agent.rule in tab.LEARNING_RULES
    base = env.unwrapped
    for e in range(n_episodes):
        env.reset()
        th0, thd0 = p.theta0, p.theta_dot0  # fixed x_0
        if p.x0_random:  # Pendulum-v1's reset distribution, drawn as the fast engine draws it
            th0, thd0 = rng.uniform(-np.pi, np.pi), rng.uniform(-1.0, 1.0)
        base.state = np.array([th0, thd0], dtype=np.float64)
        th, thd = base.state
        x1, x2 = float(angle_normalize(th)), float(thd)
        s = state_index(x1, x2, p)
        goal = not (_in_window(0, steps, p.goal_window) and math.hypot(x1, x2) >= p.goal_radius)
        if traj.shape[0] > 0:
            traj[0] = x1, x2
        ret, finite = 0.0, True
        out[e, SOURCES:] = 0.0
        for k in range(steps):
            a, src = _select(Q[s], x1, x2, agent, p, rng)
            u = float(p.actions[a])
            env.step(np.array([u], dtype=np.float64))
            th, thd = base.state
            nx1, nx2 = float(angle_normalize(th)), float(thd)
            r, s, v = transition(Q, s, a, x1, x2, nx1, nx2, u, learn, agent, p)
            ret += r
            finite = finite and math.isfinite(v)
            out[e, SOURCES + src] += 1.0
            if _in_window(k + 1, steps, p.goal_window) and math.hypot(nx1, nx2) >= p.goal_radius:
                goal = False
            if traj.shape[0] > 0:
                traj[k + 1] = nx1, nx2
            x1, x2 = nx1, nx2
        out[e, RETURN], out[e, LENGTH], out[e, GOAL] = ret, steps, goal
        if not (finite and math.isfinite(ret)):
            return e
    return -1


# --- the tutor ---------------------------------------------------------------------------------


class PolePlacementTutor:
    """The pendulum's control tutor of Section 5.4.2: v = -K x, projected onto the action grid.

    K comes from pole placement on the linearised model around the upright position; the thesis
    prints the resulting gain, K = [5.83, 1.83], and we use it as given (its printed A matrix
    looks garbled). Like stable-baselines3's ``predict``, calling it maps an observation to an
    action index into ``actions``: the tabular state ``x = [theta, theta_dot]``, or the deep
    agents' observation ``[cos theta, sin theta, theta_dot]`` (theta recovered by atan2).

    :param K: state-feedback gain (2 values)
    :param actions: the discrete torques U the output is projected onto, eq. (5.16); by default
        the 25 torques of Section 3.3.1
    """

    def __init__(self, K, actions=None):
        self.K = np.asarray(K, dtype=np.float64)
        if self.K.shape != (2,):
            raise ValueError(f"pendulum tutor gain K must have 2 entries, got {list(K)}")
        self.actions = np.asarray(action_grid() if actions is None else actions, np.float64)

    @staticmethod
    def state(obs) -> tuple[float, float]:
        """x = (theta, theta_dot) from either view of the pendulum."""
        if len(obs) == 3:
            return math.atan2(float(obs[1]), float(obs[0])), float(obs[2])
        return float(obs[0]), float(obs[1])

    def control(self, obs) -> float:
        """The unprojected feedback v = -K x."""
        return float(-(self.K @ np.asarray(self.state(obs), dtype=np.float64)))

    def __call__(self, obs) -> int:
        x1, x2 = self.state(obs)
        return int(tutor_index(x1, x2, self.K, self.actions))


def linearised_model(dt: float = DT) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of Pendulum-v1's step linearised about the upright, x = (theta, theta_dot):
    theta_dot' = theta_dot + dt (3 g / (2 l) theta + 3 / (m l^2) u), theta' = theta + dt theta_dot'
    (gymnasium integrates the velocity first)."""
    a, b = 3.0 * G / (2.0 * L), 3.0 / (M * L * L)
    A = np.array([[1.0 + a * dt * dt, dt], [a * dt, 1.0]])
    B = np.array([[b * dt * dt], [b * dt]])
    return A, B


class SaturatedFeedbackTutor:
    """The pendulum's tutor on gymnasium's continuous torque: u = -K x saturated to |u| <= u_max
    (Section 5.4.2's gain without the projection onto the 25 torques of 3.3.1).

    :param K: state-feedback gain (2 values)
    :param u_max: the torque limit
    """

    def __init__(self, K, u_max: float = MAX_TORQUE):
        self.K = np.asarray(K, dtype=np.float64)
        if self.K.shape != (2,):
            raise ValueError(f"pendulum tutor gain K must have 2 entries, got {list(K)}")
        if not float(u_max) > 0.0:
            raise ValueError(f"u_max={u_max} must be positive")
        self.u_max = float(u_max)
        self.A, self.B = linearised_model()

    def __call__(self, obs) -> np.ndarray:
        x = np.asarray(PolePlacementTutor.state(obs), dtype=np.float64)
        u = float(np.clip(-(self.K @ x), -self.u_max, self.u_max))
        return np.array([u], dtype=np.float32)


# --- the scenario -------------------------------------------------------------------------------

PENDULUM_KEYS = ("reward", "prize", "prize_radius", "goal_radius", "goal_window", "x0", "x_max",
                 "x0_random", "prize_norm", "discretisation")  # fmt: skip


@dataclass(frozen=True)
class Pendulum(Scenario):
    """The inverted pendulum: grids, reward variant, goal, initial state, metrics.

    Tabular agents run on the grids of 3.3.1 (engine ``fast`` or ``gym``), deep agents on
    :class:`PendulumDeepEnv`; both from the fixed initial state ``x0``.

    :param reward: "prize" for eq. (3.8) or "gym" for eq. (3.9)
    :param prize: rho_bar of the prize function (5.6)
    :param prize_radius: theta of (5.6): the prize is paid while ||x|| < prize_radius
    :param goal_radius: the goal neighbourhood: ||x_k|| < goal_radius
    :param goal_window: N_hat, the goal holds when ||x_k|| < goal_radius on [N - N_hat, N]
    :param x0: the fixed initial condition [theta, theta_dot] of every episode
    :param x_max: the normaliser of e_s in Tables 5.3 and 5.4
    :param x0_random: tabular agents' training episodes start where Pendulum-v1's reset would
        put them (theta ~ U[-pi, pi], theta_dot ~ U[-1, 1], drawn from the session's generator
        by both engines) instead of x0 (the greedy rollout still starts at x0)
    :param prize_norm: "state" (the prize while ||x|| < prize_radius) or "angle" (|theta|)
    :param discretisation: "nearest" (a state's nearest grid point) or "interval"
    :param continuous: the deep env takes gymnasium's own continuous torque (a Box, for SAC and
        TD3) instead of an index into the 25 torques; no tabular view then
    """

    # no defaults here: conf/env/pendulum.yaml states each one (ctrl_bench.compose builds it)
    reward: str
    prize: float
    prize_radius: float
    goal_radius: float
    goal_window: int
    x0: tuple[float, float]
    x_max: float
    x0_random: bool
    prize_norm: str
    discretisation: str
    continuous: bool = False  # the yaml of the continuous variant sets it

    mpql = True

    def __post_init__(self):
        if self.reward not in REWARDS:
            raise ValueError(f"reward={self.reward!r}: allowed {sorted(REWARDS)}")
        if self.prize_norm not in PRIZE_NORMS:
            raise ValueError(f"prize_norm={self.prize_norm!r}: allowed {sorted(PRIZE_NORMS)}")
        if self.discretisation not in DISCRETISATIONS:
            raise ValueError(
                f"discretisation={self.discretisation!r}: allowed {sorted(DISCRETISATIONS)}"
            )

    @property
    def tabular(self) -> bool:
        return not self.continuous

    @property
    def deep(self) -> bool:
        return True

    tabular_hint = " (tabular agents: env=pendulum, the discrete torques)"

    @classmethod
    def from_config(cls, cfg: dict) -> Pendulum:
        choice(cfg, "env.reward", set(REWARDS))
        real(cfg, "env.prize", 0.0)
        real(cfg, "env.prize_radius", 0.0, lo_open=True)
        real(cfg, "env.goal_radius", 0.0, lo_open=True)
        integer(cfg, "env.goal_window", 0)  # a window longer than N covers the whole episode
        real(cfg, "env.x_max", 0.0, lo_open=True)
        choice(cfg, "env.prize_norm", set(PRIZE_NORMS))
        choice(cfg, "env.discretisation", set(DISCRETISATIONS))
        if not isinstance(get(cfg, "env.x0_random"), bool):
            raise ConfigError("env.x0_random", cfg["env"]["x0_random"], "true or false")
        x0 = get(cfg, "env.x0")
        if not (isinstance(x0, (list, tuple)) and len(x0) == 2 and all(map(is_real, x0))):
            raise ConfigError("env.x0", x0, "a list of 2 finite numbers [theta, theta_dot]")
        tutor = TutorSpec.from_config(cfg.get("tutor"))
        if tutor is not None and tutor.is_target(PolePlacementTutor):
            K = get(cfg, "tutor.K")
            if not is_matrix(K, 1, 2):
                raise ConfigError("tutor.K", K, "a list of 2 finite numbers")
        declared = of_config(cfg)
        if declared is not None and declared.mpql and cfg["env"]["reward"] != "gym":
            algo = cfg["algo"]["name"]
            raise ConfigError(
                "env.reward", cfg["env"]["reward"], f"algo={algo} needs gym, eq. (3.9)"
            )
        continuous = cfg["env"].get("continuous", False)
        if not isinstance(continuous, bool):
            raise ConfigError("env.continuous", continuous, "true or false")
        env = {k: cfg["env"][k] for k in PENDULUM_KEYS}
        env["x0"] = tuple(float(v) for v in env["x0"])
        return cls(**env, continuous=continuous)

    def check_agent(self, cfg: dict) -> None:
        """A random start is the tabular engines' (the deep env's episodes and its greedy
        rollout share one reset)."""
        declared = of_config(cfg)
        if self.x0_random and declared is not None and declared.family == "deep":
            raise ConfigError(
                "env.x0_random", True, "false for deep agents (a tabular agents' variant)"
            )

    def check_tutor(self, tutor, cfg: dict) -> None:
        """The tabular engines compile the tutor's rule: it must be a gain K of 2 entries."""
        K = getattr(tutor, "K", None)
        declared = of_config(cfg)
        compiled = declared is not None and declared.family in ("tabular", "policy")
        if compiled and declared.tutored and self.tabular and np.shape(K) != (2,):
            raise ConfigError(
                "tutor._target_",
                cfg["tutor"]["_target_"],
                "the pendulum's tabular engines compile the tutor v = -K x: give a tutor with "
                "a gain K of 2 entries (ctrl_bench.scenarios.pendulum.PolePlacementTutor)",
            )

    @property
    def actions(self) -> np.ndarray:
        return action_grid()

    @property
    def n_states(self) -> int:
        return theta_grid().size * theta_dot_grid().size

    def reward_bounds(self, d_bar: float) -> dict:
        """U_out, U_in, L_in of (4.4) for reward (3.9) and G = {x : ||x - x*|| < d_bar}.

        Outside G the largest reward puts all of ||x|| >= d_bar on theta_dot: U_out =
        -0.1 d_bar^2 (for d_bar <= 8); inside G it is 0 at x* with u = 0. For L_in we take, as
        Section 4.3.1 does, the reward's global minimum -(pi^2 + 0.1 * 8^2 + 0.001 * 2^2), a
        lower bound of the infimum inside G.
        """
        if self.reward != "gym":
            raise design.DesignError(
                f"env.reward={self.reward}: mpQL's bounds (4.4) are derived for reward (3.9), "
                "env.reward=gym"
            )
        if not 0.0 < d_bar <= MAX_SPEED:
            raise design.DesignError(f"d_bar={d_bar}: must lie in (0, {MAX_SPEED}]")
        return {
            "U_out": -0.1 * d_bar**2,
            "U_in": 0.0,
            "L_in": -(math.pi**2 + 0.1 * MAX_SPEED**2 + 0.001 * MAX_TORQUE**2),
        }

    def params(self, tutor: PolePlacementTutor, mpql=None, d_bar: float = 0.0) -> Params:
        """The compiled loops' view; ``mpql`` (a :class:`~ctrl_bench.design.Design`) adds the
        correction (4.5) on G = {x : ||x|| < d_bar}."""
        return Params(
            theta_mid=cuts(theta_grid(), self.discretisation),
            theta_dot_mid=cuts(theta_dot_grid(), self.discretisation),
            n_theta_dot=theta_dot_grid().size,
            actions=action_grid(),
            K=np.asarray(tutor.K, dtype=np.float64),
            reward=REWARDS[self.reward],
            prize=float(self.prize),
            prize_radius=float(self.prize_radius),
            goal_radius=float(self.goal_radius),
            goal_window=int(self.goal_window),
            theta0=float(self.x0[0]),
            theta_dot0=float(self.x0[1]),
            d_bar=float(d_bar) if mpql is not None else 0.0,
            c_in=mpql.c_in if mpql is not None else 0.0,
            c_exit=mpql.c_exit if mpql is not None else 0.0,
            x0_random=bool(self.x0_random),
            prize_angle=self.prize_norm == "angle",
        )

    @staticmethod
    def make_env(steps: int):
        """gymnasium's own Pendulum-v1, for the ``gym`` engine."""
        return gym.make("Pendulum-v1", max_episode_steps=steps)

    def run_tabular(self, spec, session, seed, progress=None) -> dict:
        """One session of a tabular agent on the grids of 3.3.1 (engine ``fast`` or ``gym``)."""
        agent_seed, env_seed = seed.spawn(2)
        rng = np.random.default_rng(agent_seed)
        # no tutor (ql, mpql, random never ask one): a zero gain the loops never read
        tutor = self.make_tutor(spec.tutor) if spec.tutor else PolePlacementTutor([0.0, 0.0])
        p = self.params(tutor, spec.design, spec.agent.d_bar)
        Q = np.zeros((self.n_states, p.actions.size))  # Q0 = 0, as CTQL requires (5.1)
        agent = spec.agent.params()
        out = np.zeros((spec.episodes, N_OUT))

        if spec.engine == "fast":
            episodes_fn, chunk = run_episodes_fast, 200
        else:
            env = self.make_env(spec.steps)
            env.reset(seed=int(env_seed.generate_state(1)[0]))

            def episodes_fn(*args):
                return run_episodes_gym(env, *args)

            chunk = 5

        no_traj = np.zeros((0, 2))
        for start in range(0, spec.episodes, chunk):
            n = min(chunk, spec.episodes - start)
            bad = episodes_fn(Q, n, spec.steps, agent, p, rng, out[start : start + n], no_traj)
            check_finite(bad, session, start, out)
            if progress is not None:
                progress(session, n)

        # Control metrics (Def. 3.2.2) on one rollout of the final policy, no learning: greedy
        # (3.6) for the learners, the tutor or random actions for the two baselines.
        control, traj = self._rollout(Q, spec, agent, p, rng, episodes_fn)
        return with_agent(raw(session, out, traj, control), spec, Q)

    def _rollout(self, Q, spec, agent, p, rng, episodes_fn) -> tuple[dict, np.ndarray]:
        """The greedy rollout after training: control metrics and (theta, theta_dot, error)."""
        traj = np.zeros((spec.steps + 1, 2))
        ev = np.zeros((1, N_OUT))
        p0 = p._replace(x0_random=False)  # the greedy rollout starts at x0 in every variant
        episodes_fn(Q, 1, spec.steps, agent.evaluation(), p0, rng, ev, traj)
        errors = np.hypot(traj[:, 0], traj[:, 1])  # ||x_k - x*||, x* = 0
        control = metrics.control_metrics(errors, self.goal_radius, float(ev[0, RETURN]))
        return control, np.column_stack([traj, errors])

    def evaluate_table(self, spec, Q: np.ndarray) -> tuple[dict, np.ndarray] | None:
        """The run's greedy rollout of a saved Q-table (the fast engine's loop): from x0 and
        greedy, it draws nothing, so it is the run's own (``engine=gym``'s too: the same
        dynamics)."""
        tutor = self.make_tutor(spec.tutor) if spec.tutor else PolePlacementTutor([0.0, 0.0])
        p = self.params(tutor, spec.design, spec.agent.d_bar)
        rng = np.random.default_rng(0)  # not drawn from: the rollout is greedy
        return self._rollout(np.array(Q, dtype=float), spec, spec.agent.params(), p, rng,
                             run_episodes_fast)  # fmt: skip

    def make_deep_env(self, steps: int) -> PendulumDeepEnv:
        return PendulumDeepEnv(self, steps)

    def evaluate(self, act, env, steps: int, seed: int):
        """One rollout (greedy (3.6) for a model) from x_0: control metrics and the trajectory
        (x1, x2, error) = (theta, theta_dot, ||x||)."""
        obs, _ = env.reset(seed=seed)
        traj = np.full((steps + 1, 3), np.nan)
        traj[0, :2] = env.x
        ret = 0.0
        for k in range(steps):
            obs, r, terminated, truncated, _ = env.step(act(obs))
            ret += r
            traj[k + 1, :2] = env.x
            if terminated or truncated:
                break
        traj[:, 2] = np.hypot(traj[:, 0], traj[:, 1])
        return metrics.control_metrics(traj[:, 2], self.goal_radius, ret), traj


# --- the deep-agent view: continuous observation, discrete torques ---------------------------


class PendulumDeepEnv(ReplayableReset, gym.Wrapper):
    """Pendulum-v1 as the deep agents see it (Section 5.4.2).

    ## Action space

    | | shape | meaning |
    |---|---|---|
    | `Discrete(25)` | | index into the 25 torques of Section 3.3.1, [-2, 2] N m |
    | `Box(-2, 2)` | (1,) | the torque itself (``continuous``: gymnasium's own space) |

    ## Observation space

    gymnasium's own: `Box([-1, -1, -8], [1, 1, 8], (3,), float32)`,
    `[cos theta, sin theta, theta_dot]`, theta = 0 upright.

    ## Rewards

    The scenario's reward computed on the physical state x_k = (theta wrapped to [-pi, pi),
    theta_dot), as for the tabular agents: (3.8) with the prize (5.6), or (3.9).

    ## Starting state

    The scenario's fixed x_0 (hanging down at rest by default) replaces gymnasium's random one.

    ## Episode end

    Truncated after ``steps`` steps (never terminated). ``info["goal"]`` at the last step: the
    goal condition, ||x_k|| < goal_radius on every step of the window [N - N_hat, N].
    ``x`` is the current physical state (for the evaluation's trajectory).

    :param scenario: the pendulum's settings
    :param steps: N, the episode length
    """

    def __init__(self, scenario: Pendulum, steps: int):
        super().__init__(gym.make("Pendulum-v1", max_episode_steps=steps))
        self.scenario, self.steps = scenario, int(steps)
        if scenario.continuous:  # gymnasium's own Box([-2], [2]) torque
            self.action_space = self.env.action_space
        else:
            self.action_space = gym.spaces.Discrete(action_grid().size)
        self._actions = action_grid()
        self._p = scenario.params(PolePlacementTutor([0.0, 0.0], self._actions))

    def _x(self):
        th, thd = self.env.unwrapped.state
        return float(angle_normalize(th)), float(thd)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed, options=options)  # its random start is replaced by x_0
        base = self.env.unwrapped
        base.state = np.array(self.scenario.x0, dtype=np.float64)  # fixed x_0
        self._k = 0
        self.x = self._x()
        sc = self.scenario
        self._goal = not (
            _in_window(0, self.steps, sc.goal_window) and math.hypot(*self.x) >= sc.goal_radius
        )
        return base._get_obs(), {}

    def step(self, action):
        if self.scenario.continuous:
            u = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -MAX_TORQUE,
                              MAX_TORQUE))  # fmt: skip
        else:
            u = float(self._actions[int(action)])
        obs, _, terminated, truncated, info = self.env.step(np.array([u], dtype=np.float64))
        x_prev, self.x = self.x, self._x()
        p, sc = self._p, self.scenario
        r = reward(p.reward, *x_prev, *self.x, u, p.prize, p.prize_radius, p.prize_angle)
        self._k += 1
        outside = math.hypot(*self.x) >= sc.goal_radius
        if _in_window(self._k, self.steps, sc.goal_window) and outside:
            self._goal = False
        if terminated or truncated:
            info["goal"] = self._goal
        return obs, float(r), terminated, truncated, info
