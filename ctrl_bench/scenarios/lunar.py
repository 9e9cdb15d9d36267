"""The lunar lander of thesis Sections 3.3.2 and 5.4.3 (deep agents only).

Gymnasium's ``LunarLander-v3`` with its 4 discrete actions (0 none, 1 left orientation engine,
2 main engine, 3 right orientation engine). The goal condition of an episode is a return of at
least 200; the settling time k_s of a greedy rollout is the step at which the lander lands
correctly (comes to rest on its legs); the tutor is a state feedback on the reduced model
(5.17)-(5.19) of the centre of mass, mapped to a thruster as Section 5.4.3 describes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from ctrl_bench.checks import ConfigError, get, is_matrix, real
from ctrl_bench.scenarios import ReplayableReset
from ctrl_bench.scenarios.base import GoalReturn, Scenario, TutorSpec

# LunarLander-v3's actions. Its "left orientation engine" (1) pushes the lander towards -x and
# its "right orientation engine" (3) towards +x (checked in the tests).
NOOP, PUSH_LEFT, MAIN, PUSH_RIGHT = 0, 1, 2, 3


class LunarTutor:
    """v = -K chi on the reduced model chi_{k+1} = A chi_k + B v_k, mapped to a thruster.

    chi = (x, v_x, y, v_y) is read from the observation (x, y, v_x, v_y, ...); chi = 0 is the
    centre of the pad. The gain is the thesis's (5.19); A and B (5.17)-(5.18) are kept for
    reference and for checking that K stabilises the model. Mapping (5.4.3): v_y > 0 and
    |v_y| >= |v_x|: the main engine; |v_x| > |v_y| and v_x > 0 (move right): the engine that
    pushes the lander right; |v_x| > |v_y| and v_x < 0: the one that pushes it left; else none.
    The thesis names the first "the thruster on the left"; in gymnasium the action that pushes
    right is 3, "fire right orientation engine", so we follow the stated intent (README).

    :param K: 2 x 4 gain
    :param T: sampling time of the model
    :param m: mass of the model
    """

    def __init__(self, K, T: float, m: float):
        self.K = np.asarray(K, dtype=np.float64)
        if self.K.shape != (2, 4):
            raise ValueError(f"lunar tutor gain K must be 2 x 4, got shape {self.K.shape}")
        self.T, self.m = float(T), float(m)
        self.A = np.array([[1, T, 0, 0], [0, 1, 0, 0], [0, 0, 1, T], [0, 0, 0, 1]], dtype=float)
        self.B = np.array([[0, 0], [T / m, 0], [0, 0], [0, T / m]], dtype=float)

    def control(self, obs) -> np.ndarray:
        """The unprojected force v = -K chi."""
        chi = np.array([obs[0], obs[2], obs[1], obs[3]], dtype=np.float64)
        return -self.K @ chi

    def __call__(self, obs) -> int:
        vx, vy = self.control(obs)
        if vy > 0 and abs(vy) >= abs(vx):
            return MAIN
        if abs(vx) > abs(vy):
            if vx > 0:
                return PUSH_RIGHT
            if vx < 0:
                return PUSH_LEFT
        return NOOP


class ThrottleTutor(LunarTutor):
    """The same v = -K chi on LunarLanderContinuous's two throttles: main = v_y / F and lateral
    = v_x / F, each clipped to [-1, 1]. Gymnasium fires the main engine for main > 0 (at 50% to
    100%) and a side engine for |lateral| > 0.5, lateral > 0 pushing the lander towards +x, so
    the sign logic of the discrete mapping (5.4.3) carries over; both engines may fire at once.

    :param K: 2 x 4 gain
    :param T: sampling time of the model
    :param m: mass of the model
    :param F: the model's force per unit throttle
    """

    def __init__(self, K, T: float = 0.02, m: float = 10.0, F: float = 1000.0):
        super().__init__(K, T, m)
        if not float(F) > 0.0:
            raise ValueError(f"F={F} must be positive")
        self.F = float(F)

    def __call__(self, obs) -> np.ndarray:
        vx, vy = self.control(obs)
        return np.clip(np.array([vy, vx]) / self.F, -1.0, 1.0).astype(np.float32)


class HeuristicTutor:
    """gymnasium's own lander controller (``lunar_lander.heuristic``, a hand-tuned PD law on the
    angle and the hover height) as a tutor: a stronger one than the thesis's, for the ladder of
    tutor quality (``results/beyond/``).

    :param continuous: give the two throttles of ``LunarLanderContinuous`` instead of an action
    """

    def __init__(self, continuous: bool = False):
        from types import SimpleNamespace

        # heuristic(env, s) reads only env.unwrapped.continuous
        self._env = SimpleNamespace(unwrapped=SimpleNamespace(continuous=bool(continuous)))
        self.continuous = bool(continuous)

    def __call__(self, obs):
        from gymnasium.envs.box2d.lunar_lander import heuristic

        a = heuristic(self._env, np.asarray(obs, dtype=np.float64))
        return np.asarray(a, dtype=np.float32) if self.continuous else int(a)


def landed(env) -> bool:
    """Whether the episode ended with the lander at rest on both legs, not crashed."""
    base = env.unwrapped
    return (
        not base.lander.awake
        and not base.game_over
        and all(leg.ground_contact for leg in base.legs)
    )


@dataclass(frozen=True)
class Lunar(Scenario):
    """The lunar lander: the deep agents' env, the goal condition, the greedy evaluation.

    :param goal_return: the goal condition of an episode: a return of at least this (3.3.2)
    :param continuous: LunarLanderContinuous's two throttles (a Box, for SAC and TD3) instead of
        the 4 discrete actions
    """

    goal_return: float
    continuous: bool = False  # the yaml of the continuous variant sets it

    @property
    def deep(self) -> bool:
        return True

    @classmethod
    def from_config(cls, cfg: dict) -> Lunar:
        real(cfg, "env.goal_return")
        continuous = cfg["env"].get("continuous", False)
        if not isinstance(continuous, bool):
            raise ConfigError("env.continuous", continuous, "true or false")
        tutor = TutorSpec.from_config(cfg.get("tutor"))
        if tutor is not None and (tutor.is_target(LunarTutor) or tutor.is_target(ThrottleTutor)):
            real(cfg, "tutor.T", 0.0, lo_open=True)
            real(cfg, "tutor.m", 0.0, lo_open=True)
            K = get(cfg, "tutor.K")
            if not is_matrix(K, 2, 4):
                raise ConfigError("tutor.K", K, "a 2 x 4 matrix of finite numbers [[...], [...]]")
        return cls(goal_return=float(cfg["env"]["goal_return"]), continuous=continuous)

    def make_deep_env(self, steps: int) -> LunarEnv:
        return LunarEnv(steps, self.goal_return, self.continuous)

    def make_video_env(self, steps: int) -> LunarEnv:
        return LunarEnv(steps, self.goal_return, self.continuous, render_mode="rgb_array")

    def evaluate(self, act, env, steps: int, seed: int):
        """One rollout of ``act``: k_s (the landing step), e_s and the trajectory (x, y, distance).

        e_s is the distance from the pad centre where the rollout ends: at the landing when
        the lander lands (the episode ends there), else after N steps or the crash.
        """
        obs, _ = env.reset(seed=seed)
        traj = np.full((steps + 1, 3), np.nan)
        traj[0, :2] = obs[0], obs[1]
        ret, k_s, k = 0.0, None, 0
        for k in range(1, steps + 1):
            a = act(obs)
            obs, r, terminated, truncated, info = env.step(a if self.continuous else int(a))
            ret += float(r)
            traj[k, :2] = obs[0], obs[1]
            if terminated or truncated:
                if info.get("landed"):
                    k_s = k
                break
        traj[:, 2] = np.hypot(traj[:, 0], traj[:, 1])
        e_s = float(math.hypot(obs[0], obs[1]))
        return {"k_s": k_s, "e_s": e_s, "J_greedy": ret}, traj


class LunarEnv(ReplayableReset, GoalReturn):
    """LunarLander-v3 as the agents see it, with the thesis's goal condition (3.3.2, 5.4.3).

    ## Action space

    | | meaning |
    |---|---|
    | `Discrete(4)` | 0 none, 1 left orientation engine (pushes -x), 2 main engine, 3 right (+x) |
    | `Box(-1, 1, (2,))` | ``continuous``: main throttle (fires above 0), lateral (beyond +-0.5) |

    ## Observation space

    gymnasium's own `Box((8,), float32)`: x, y, v_x, v_y, angle, angular velocity, left and
    right leg contact; (x, y) = (0, 0) is the centre of the pad.

    ## Rewards

    gymnasium's own (shaping for distance, speed and tilt, -0.3 per frame of the main engine,
    -0.03 of a side one, +10 per leg contact, -100 crash, +100 rest).

    ## Starting state

    gymnasium's: the lander at the top centre with a random push, over random ground; both
    drawn from the env's ``np_random`` alone, so a checkpoint at an episode start can replay
    the reset (``rng_state``).

    ## Episode end

    Terminated on landing at rest or on a crash, truncated after ``steps`` steps. At the last
    step ``info["goal"]`` (a return of at least ``goal_return``) and ``info["landed"]`` (at
    rest on both legs, not crashed).

    :param steps: N, the step limit
    :param goal_return: the goal condition's return
    :param continuous: gymnasium's ``Box(-1, 1, (2,))`` throttles (main, lateral) instead
    :param render_mode: gymnasium's (``rgb_array``: frames for a video)
    """

    def __init__(
        self, steps: int, goal_return: float, continuous: bool = False, render_mode=None
    ):
        env = gym.make("LunarLander-v3", max_episode_steps=steps, continuous=bool(continuous),
                       render_mode=render_mode)  # fmt: skip
        super().__init__(env, float(goal_return))

    def step(self, action):
        obs, r, terminated, truncated, info = super().step(action)  # info["goal"] at the end
        if terminated or truncated:
            info["landed"] = bool(terminated and landed(self.env))
        return obs, r, terminated, truncated, info


def rollout(env, policy, seed: int, velocity=None, steps: int = 1000):
    """Positions (x, y) and speeds |v| of one episode under ``policy`` (obs -> action).

    :param velocity: the lander's initial linear velocity (Box2D units), set after the reset;
        None keeps the env's random one. The ground comes from ``seed``.
    """
    obs, _ = env.reset(seed=seed)
    if velocity is not None:
        env.unwrapped.lander.linearVelocity = tuple(velocity)
        for leg in env.unwrapped.legs:
            leg.linearVelocity = tuple(velocity)
    xy, speed = [obs[:2].copy()], [float(np.hypot(obs[2], obs[3]))]
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(int(policy(obs)))
        xy.append(obs[:2].copy())
        speed.append(float(np.hypot(obs[2], obs[3])))
        if terminated or truncated:
            break
    return np.array(xy), np.array(speed)
