"""The herding problem of thesis Sections 3.4 and 5.4.1: herders steer targets into a goal region.

This module holds the gymnasium environment ``ctrl_bench/Herding-v0`` (target dynamics
(3.10)-(3.16), kinematic herders (3.17), reward (3.18)-(3.21)), the Lyapunov tutor of
(5.11)-(5.15), the tabular view of 3.4 (grids of states and actions) and the scenario that
runs the tabular agents on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ctrl_bench import metrics
from ctrl_bench.checks import ConfigError, get, integer, is_matrix, real
from ctrl_bench.run import records
from ctrl_bench.scenarios.base import Scenario, TutorSpec, check_finite, raw, with_agent

ENV_ID = "ctrl_bench/Herding-v0"  # registered by ``import ctrl_bench``


def saturate(v: np.ndarray, v_max: float) -> np.ndarray:
    """Rows of ``v`` with their norm capped at ``v_max``, direction kept (3.16), (3.17)."""
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    scale = np.where(n > v_max, v_max / np.where(n > 0, n, 1.0), 1.0)
    return v * scale


def repulsion(x_t: np.ndarray, x_h: np.ndarray, mu: float, rho_t: float) -> np.ndarray:
    """f_1 of (3.13)-(3.14) for every target: mu (x_t - x_h) / ||x_t - x_h||^3 summed over the
    herders closer than rho_t (the interaction function U is 1 inside rho_t, 0 outside)."""
    d = x_t[:, None, :] - x_h[None, :, :]  # (N, M, 2)
    r = np.linalg.norm(d, axis=-1, keepdims=True)
    inside = (r < rho_t) & (r > 0)
    return np.sum(np.where(inside, mu * d / np.where(inside, r, 1.0) ** 3, 0.0), axis=1)


def sigmoid(z):
    """The sigmoid of (3.22), read as 1 / (1 + e^-z) (the thesis prints 1 / (1 - e^-z))."""
    return 1.0 / (1.0 + np.exp(-z))


class HerdingEnv(gym.Env):
    """M herders push N targets into the goal region ||x|| < rho_g around the origin.

    Targets are repelled by herders closer than ``rho_t`` (3.13)-(3.14) and wander with a
    random velocity of magnitude U(0, beta_max) and heading U(0, 2 pi), redrawn every
    ``redraw_every`` seconds (3.15); their speed is capped at ``v_t_max`` (3.16). Herders are
    kinematic, x_h' = u, with the speed capped at ``v_h_max`` (3.17). Time advances by ``dt``
    per step (forward Euler).

    ## Action space

    | | shape | range | meaning |
    |---|---|---|---|
    | `Box` | `(M, 2)` | `[-v_h_max, v_h_max]` | herder velocity commands u (m/s), norm capped |

    ## Observation space

    | | shape | range | meaning |
    |---|---|---|---|
    | `Box` | `(M + N, 2)` | `[-bound, bound]` | positions (m): the M herders, then the N targets |

    ## Rewards

    Per herder j chasing its nearest target (3.18)-(3.21), summed over the herders:
    R = k1 R1 + k2 R2 + k3 R3 with R1 = |x_t| - |x_t'| (the target closer to the goal),
    R2 = sigma(k_bar (|x_t'| - rho_g)) (|x_t - x_h| - |x_t' - x_h'|) (the herder closer to its
    target while the target is outside the goal), R3 = sigma(k (rho_g - |x_h'|)) (the herder
    inside the goal region), sigma(z) = 1 / (1 + e^-z).

    ## Starting state

    Targets at distance ``target_radius`` from the origin and herders at ``herder_radius``,
    each at an angle drawn from U(0, 2 pi) with the env's ``np_random`` (seed it through
    ``reset(seed=...)``).

    ## Episode end

    Terminated when every target is inside the goal region; truncated by the ``TimeLimit`` of
    ``gymnasium.make`` (``max_episode_steps``). ``info["time"]`` is the simulated time and
    ``info["targets_in_goal"]`` the number of targets inside.

    :param n_herders: M
    :param n_targets: N
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        n_herders: int = 1,
        n_targets: int = 1,
        dt: float = 0.05,
        mu: float = 1.0,
        rho_t: float = 3.0,
        beta_max: float = 1.0,
        redraw_every: float = 1.0,
        v_t_max: float = 9.0,
        v_h_max: float = 14.0,
        rho_g: float = 5.0,
        target_radius: float = 15.0,
        herder_radius: float = 20.0,
        k1: float = 1.0,
        k2: float = 1.0,
        k3: float = 1.0,
        k_bar: float = 1.0,
        k: float = 1.0,
    ):
        if n_herders < 1 or n_targets < 1:
            raise ValueError("herding needs at least one herder and one target")
        self.M, self.N = int(n_herders), int(n_targets)
        self.dt, self.mu, self.rho_t = float(dt), float(mu), float(rho_t)
        self.beta_max, self.redraw_every = float(beta_max), float(redraw_every)
        self.v_t_max, self.v_h_max, self.rho_g = float(v_t_max), float(v_h_max), float(rho_g)
        self.target_radius, self.herder_radius = float(target_radius), float(herder_radius)
        self.k1, self.k2, self.k3, self.k_bar, self.k = k1, k2, k3, k_bar, k
        self.action_space = spaces.Box(-self.v_h_max, self.v_h_max, (self.M, 2), np.float32)
        # Positions are unbounded in the model; 1 km is far beyond any start or reachable place.
        self.bound = 1000.0
        self.observation_space = spaces.Box(
            -self.bound, self.bound, (self.M + self.N, 2), np.float32
        )
        self._redraw_steps = max(1, round(self.redraw_every / self.dt))

    # --- dynamics -----------------------------------------------------------------------------

    def _draw_wander(self) -> np.ndarray:
        """f_2 of (3.15): a velocity beta e^{j theta}, beta ~ U(0, beta_max), theta ~ U(0, 2pi)."""
        beta = self.np_random.uniform(0.0, self.beta_max, self.N)
        theta = self.np_random.uniform(0.0, 2 * math.pi, self.N)
        return np.stack([beta * np.cos(theta), beta * np.sin(theta)], axis=1)

    def target_velocity(self, x_t, x_h, wander) -> np.ndarray:
        """x_t' = f_1 + f_2, with the speed capped at v_t_max (3.16)."""
        return saturate(repulsion(x_t, x_h, self.mu, self.rho_t) + wander, self.v_t_max)

    def _obs(self) -> np.ndarray:
        obs = np.concatenate([self.x_h, self.x_t])
        return np.clip(obs, -self.bound, self.bound).astype(np.float32)

    def chased(self, x_t, x_h) -> np.ndarray:
        """Index of the target each herder chases: its nearest."""
        d = np.linalg.norm(x_h[:, None, :] - x_t[None, :, :], axis=-1)
        return np.argmin(d, axis=1)

    def reward(self, x_t, x_h, x_t2, x_h2) -> float:
        """(3.18)-(3.21) summed over the herders, each with the target it chases."""
        total = 0.0
        for j, i in enumerate(self.chased(x_t, x_h)):
            r1 = np.linalg.norm(x_t[i]) - np.linalg.norm(x_t2[i])
            gap = np.linalg.norm(x_t[i] - x_h[j]) - np.linalg.norm(x_t2[i] - x_h2[j])
            r2 = sigmoid(self.k_bar * (np.linalg.norm(x_t2[i]) - self.rho_g)) * gap
            r3 = sigmoid(self.k * (self.rho_g - np.linalg.norm(x_h2[j])))
            total += self.k1 * r1 + self.k2 * r2 + self.k3 * r3
        return float(total)

    # --- gymnasium API --------------------------------------------------------------------------

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)

        def ring(radius, n):
            a = self.np_random.uniform(0.0, 2 * math.pi, n)
            return radius * np.stack([np.cos(a), np.sin(a)], axis=1)

        self.x_t = ring(self.target_radius, self.N)
        self.x_h = ring(self.herder_radius, self.M)
        self.wander = self._draw_wander()
        self.k_step = 0
        return self._obs(), self._info()

    def _info(self) -> dict:
        inside = int(np.sum(np.linalg.norm(self.x_t, axis=1) < self.rho_g))
        return {"time": self.k_step * self.dt, "targets_in_goal": inside}

    def step(self, action):
        u = saturate(np.asarray(action, dtype=np.float64).reshape(self.M, 2), self.v_h_max)
        x_t, x_h = self.x_t, self.x_h
        v_t = self.target_velocity(x_t, x_h, self.wander)
        self.x_t = x_t + self.dt * v_t  # (3.10), forward Euler
        self.x_h = x_h + self.dt * u  # (3.11), (3.17)
        self.k_step += 1
        if self.k_step % self._redraw_steps == 0:
            self.wander = self._draw_wander()
        r = self.reward(x_t, x_h, self.x_t, self.x_h)
        info = self._info()
        terminated = info["targets_in_goal"] == self.N
        return self._obs(), r, terminated, False, info


class LyapunovTutor:
    """The herding tutor of (5.11)-(5.15): each herder goes to the point x_h = k x_t, k > 1.

    Designed on the rough model x_t' = delta (x_t - x_h) U(x_t, x_h, rho_er) (5.11): with
    V = x_t^T x_t / 2, placing the herder at k x_t makes V' negative inside the expected
    influence radius rho_er. The command is the velocity that reaches that point in one step
    of ``dt``, capped at ``v_h_max``.

    :param k: gain of (5.14)-(5.15), > 1
    :param rho_er: the herders' estimate of the influence radius (5.11)
    """

    def __init__(self, k: float = 1.1, rho_er: float = 1.0, dt: float = 0.05, v_h_max=14.0):
        if not k > 1:
            raise ValueError(f"k={k}: (5.14) needs k > 1")
        self.k, self.rho_er, self.dt, self.v_h_max = float(k), float(rho_er), dt, v_h_max

    def target_point(self, x_t) -> np.ndarray:
        """x_h = k x_t of (5.15)."""
        return self.k * np.asarray(x_t, dtype=np.float64)

    def model_velocity(self, x_t, x_h) -> np.ndarray:
        """The rough model (5.11) of the target's velocity, delta = 1."""
        d = np.asarray(x_t, dtype=np.float64) - np.asarray(x_h, dtype=np.float64)
        return d if np.linalg.norm(d) < self.rho_er else np.zeros(2)

    def __call__(self, obs, n_herders: int = 1) -> np.ndarray:
        """Velocity commands (M, 2) from an observation (M + N, 2): herder j to k x_t of its
        nearest target."""
        obs = np.asarray(obs, dtype=np.float64)
        x_h, x_t = obs[:n_herders], obs[n_herders:]
        d = np.linalg.norm(x_h[:, None, :] - x_t[None, :, :], axis=-1)
        goal = self.target_point(x_t[np.argmin(d, axis=1)])
        return saturate((goal - x_h) / self.dt, self.v_h_max)


# --- the tabular view of Section 3.4 (one herder chasing one target) ------------------------


@dataclass(frozen=True)
class HerdingGrid:
    """Discrete states and actions of 3.4, in the frame of the chased target.

    The frame's first axis points from the goal (the origin) to the target, so the view does
    not depend on where around the goal the target is. A state is (distance from the herder to
    the target, angle of the herder around the target, speed of the target); the agent acts
    only while the herder is within ``rho_hat`` of its target (the learning region of 3.4),
    elsewhere it closes in at full speed. An action is a herder velocity: a speed and a heading
    in the same frame.

    :param rho_hat: radius of the learning region around the target (m)
    :param n_dist: distance bins over [0, rho_hat) (step rho_hat / 10 in 3.4)
    :param n_angle: angle bins over [0, 2 pi) (step 2 pi / 10 in 3.4)
    :param n_speed: target-speed bins over [0, v_t_max]
    :param n_action_speeds: herder speeds v_h_max / n ... v_h_max (step v_h_max / 10 in 3.4)
    :param n_headings: herder headings (step 2 pi / 20 in 3.4)
    :param v_h_max: the herder's top speed, the largest action speed

    The values are stated once, in ``conf/env/herding.yaml`` (``env.grid`` and the speed caps).
    """

    rho_hat: float
    n_dist: int
    n_angle: int
    n_speed: int
    v_t_max: float
    n_action_speeds: int
    n_headings: int
    v_h_max: float

    @property
    def n_states(self) -> int:
        return self.n_dist * self.n_angle * self.n_speed

    @property
    def n_actions(self) -> int:
        return self.n_action_speeds * self.n_headings

    @staticmethod
    def frame(x_t) -> tuple[np.ndarray, np.ndarray]:
        n = np.linalg.norm(x_t)
        e = np.asarray(x_t, dtype=np.float64) / n if n > 0 else np.array([1.0, 0.0])
        return e, np.array([-e[1], e[0]])

    def state(self, x_t, x_h, v_t) -> int:
        """The state index, or -1 outside the learning region."""
        d = np.asarray(x_h, dtype=np.float64) - np.asarray(x_t, dtype=np.float64)
        r = float(np.hypot(*d))
        if r >= self.rho_hat:
            return -1
        e, p = self.frame(x_t)
        ang = math.atan2(float(d @ p), float(d @ e)) % (2 * math.pi)
        i_d = min(int(r / self.rho_hat * self.n_dist), self.n_dist - 1)
        i_a = min(int(ang / (2 * math.pi) * self.n_angle), self.n_angle - 1)
        speed = float(np.hypot(*v_t))
        i_v = min(int(speed / self.v_t_max * self.n_speed), self.n_speed - 1)
        return (i_d * self.n_angle + i_a) * self.n_speed + i_v

    def velocity(self, action: int, x_t) -> np.ndarray:
        """The herder velocity (world frame) of an action index."""
        i_s, i_h = divmod(int(action), self.n_headings)
        speed = (i_s + 1) * self.v_h_max / self.n_action_speeds
        psi = i_h * 2 * math.pi / self.n_headings
        e, p = self.frame(x_t)
        return speed * (math.cos(psi) * e + math.sin(psi) * p)

    def nearest_action(self, u, x_t) -> int:
        """The action closest to a velocity command u (world frame), e.g. the tutor's."""
        u = np.asarray(u, dtype=np.float64).reshape(2)
        e, p = self.frame(x_t)
        step = self.v_h_max / self.n_action_speeds
        i_s = min(max(round(float(np.hypot(*u)) / step) - 1, 0), self.n_action_speeds - 1)
        psi = math.atan2(float(u @ p), float(u @ e)) % (2 * math.pi)
        i_h = round(psi / (2 * math.pi) * self.n_headings) % self.n_headings
        return i_s * self.n_headings + i_h


def lyapunov_tutor(K, rho_er: float = 1.0, dt: float = 0.05, v_h_max: float = 14.0):
    """The Lyapunov tutor from its config keys: ``K`` holds its gain k of (5.14); the herding
    scenario passes its env's ``dt`` and ``v_h_max``."""
    k = float(K[0]) if isinstance(K, (list, tuple)) else float(K)
    return LyapunovTutor(k=k, rho_er=float(rho_er), dt=float(dt), v_h_max=float(v_h_max))


HERDING_POSITIVE = ("dt", "mu", "rho_t", "redraw_every", "v_t_max", "v_h_max", "rho_g")
HERDING_NONNEG = ("beta_max", "target_radius", "herder_radius", "k1", "k2", "k3", "k_bar", "k")
HERDING_GRID = ("n_dist", "n_angle", "n_speed", "n_action_speeds", "n_headings")


@dataclass(frozen=True)
class Herding(Scenario):
    """The herding scenario for the tabular agents: env settings, grid, tutor and the loop.

    :param env: keyword arguments of :class:`HerdingEnv`
    :param grid: the tabular view
    """

    env: dict
    grid: HerdingGrid

    extra_episode_columns = ("settling_time",)  # the time the target needed to reach G

    @property
    def tabular(self) -> bool:
        return True

    @classmethod
    def from_config(cls, cfg: dict) -> Herding:
        for key in HERDING_POSITIVE:
            real(cfg, f"env.{key}", 0.0, lo_open=True)
        for key in HERDING_NONNEG:
            real(cfg, f"env.{key}", 0.0)
        real(cfg, "env.grid.rho_hat", 0.0, lo_open=True)
        for key in HERDING_GRID:
            integer(cfg, f"env.grid.{key}", 1)
        tutor = TutorSpec.from_config(cfg.get("tutor"))
        if tutor is not None and tutor.is_target(lyapunov_tutor):
            real(cfg, "tutor.rho_er", 0.0, lo_open=True)
            K = get(cfg, "tutor.K")
            if not (is_matrix(K, 1, 1) and K[0] > 1):
                raise ConfigError("tutor.K", K, "[k] with k > 1 (5.14)")
        e = cfg["env"]
        env = {k: float(e[k]) for k in HERDING_POSITIVE + HERDING_NONNEG}
        g = e["grid"]
        grid = HerdingGrid(
            rho_hat=float(g["rho_hat"]),
            v_t_max=env["v_t_max"],
            v_h_max=env["v_h_max"],
            **{k: int(g[k]) for k in HERDING_GRID},
        )
        return cls(env=env, grid=grid)

    def make_env(self, steps: int):
        return gym.wrappers.TimeLimit(HerdingEnv(**self.env), max_episode_steps=steps)

    def run_tabular(self, spec, session, seed, progress=None) -> dict:
        """Tabular agents on the herding env (Sections 3.4, 5.4.1), through gymnasium."""
        agent_seed, env_seed = seed.spawn(2)
        rng = np.random.default_rng(agent_seed)
        env = self.make_env(spec.steps)
        env.reset(seed=int(env_seed.generate_state(1)[0]))
        tutor = self.make_tutor(spec.tutor) if spec.tutor else None
        grid = self.grid
        Q = np.zeros((grid.n_states + 1, grid.n_actions))  # + the all-zero row, Q0 = 0
        agent = spec.agent.params()
        out = records.empty(spec.episodes, extra=1)
        first = np.zeros((spec.steps + 1, 3))  # the first training episode (Figure 5.4)
        for start in range(0, spec.episodes, 5):
            n = min(5, spec.episodes - start)
            if start == 0:
                bad = run_episodes(env, Q, 1, agent, grid, tutor, rng, out[:1], first)
                if bad < 0 and n > 1:
                    bad = run_episodes(env, Q, n - 1, agent, grid, tutor, rng, out[1:n])
                    bad = bad + 1 if bad >= 0 else bad
            else:
                bad = run_episodes(env, Q, n, agent, grid, tutor, rng, out[start : start + n])
            check_finite(bad, session, start, out)
            if progress is not None:
                progress(session, n)
        traj = np.zeros((spec.steps + 1, 3))
        ev = np.zeros((1, out.shape[1]))
        run_episodes(env, Q, 1, agent.evaluation(), grid, tutor, rng, ev, traj)
        dist = traj[~np.isnan(traj[:, 2]), 2]  # the target's distance from the goal
        control = metrics.control_metrics(dist, self.env.get("rho_g", 5.0), float(ev[0, 0]))
        return with_agent(raw(session, out, traj, control, first), spec, Q)


def run_episodes(env, Q, n_episodes, agent, grid: HerdingGrid, tutor, rng, out, traj=None):
    """Episodes of one herder and one target through the shared switching rules and Q-update.

    ``Q`` has one row more than the grid's states: an all-zero row that stands for "outside
    the learning region" and for the end of the episode, so the bootstrap there is 0. ``out``
    rows get return, length, goal, the step count of each action source, and the settling
    time (s; NaN when the target never reached the goal region). ``traj`` (steps + 1, 3), when
    given, gets |x_h|, |x_t| and |x_t| (the target's distance from the goal) of the last
    episode. Returns -1, or the first episode whose return or a Q-value is not finite.
    """
    from ctrl_bench.agents import tabular as tab

    base = env.unwrapped
    zero_row = Q.shape[0] - 1
    learn = agent.rule in tab.LEARNING_RULES
    for e in range(n_episodes):
        obs, _ = env.reset()
        ret, finite, settle, k = 0.0, True, np.nan, 0
        counts = np.zeros(tab.N_SOURCES)
        x_t, x_h = base.x_t[0].copy(), base.x_h[0].copy()
        s = grid.state(x_t, x_h, base.target_velocity(base.x_t, base.x_h, base.wander)[0])
        if traj is not None:
            traj[:] = np.nan
            traj[0] = np.hypot(*x_h), np.hypot(*x_t), np.hypot(*x_t)
        done = False
        while not done:
            if s < 0:  # outside the learning region: close in on the target at full speed
                d = x_t - x_h
                u = saturate(d[None, :] / base.dt, base.v_h_max)[0]
                a, src = -1, tab.SRC_EXPLOIT
            else:
                a, src = tab.select(
                    agent.rule, Q[s], agent.epsilon, agent.epsilon_c, agent.beta, agent.sigma, rng
                )
                if a == tab.ASK_TUTOR:
                    a = grid.nearest_action(tutor(obs)[0], x_t)
                u = grid.velocity(a, x_t)
            obs, r, terminated, truncated, info = env.step(u[None, :].astype(np.float32))
            k += 1
            done = terminated or truncated
            x_t, x_h = base.x_t[0].copy(), base.x_h[0].copy()
            v_t = base.target_velocity(base.x_t, base.x_h, base.wander)[0]
            s2 = zero_row if terminated else grid.state(x_t, x_h, v_t)
            s2 = zero_row if s2 < 0 else s2
            if learn and s >= 0:
                v = tab.q_update(Q, s, a, r, s2, agent.alpha, agent.gamma)
                finite = finite and math.isfinite(v)
            ret += r
            counts[src] += 1
            if terminated:
                settle = info["time"]
            if traj is not None:
                traj[k] = np.hypot(*x_h), np.hypot(*x_t), np.hypot(*x_t)
            s = -1 if s2 == zero_row else s2
        out[e, records.RETURN], out[e, records.LENGTH] = ret, k
        out[e, records.GOAL] = float(terminated)
        out[e, records.SOURCES : records.N_OUT] = counts
        out[e, records.N_OUT] = settle  # extra_episode_columns: settling_time
        if not (finite and math.isfinite(ret)):
            return e
    return -1
