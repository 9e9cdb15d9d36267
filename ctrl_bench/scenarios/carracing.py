"""Car racing from pixels (thesis Sections 3.3.3 and 5.4.4; deep agents only).

Gymnasium's ``CarRacing-v3`` with its 5 discrete actions (0 nothing, 1 and 2 steer, 3 gas,
4 brake; 1 turns right and 2 left, whatever the documentation says). The agent sees
``(3, 94, 94)`` uint8: the last three frames, each the 96 x 96 RGB frame turned to grey
(ITU-R 601 luma) and cropped by one pixel left and right and two at the bottom (below the
indicator bars, which stay in view). Episodes end after N steps, when the car leaves the
playfield (gymnasium's own "too far from the track" rule, -100), or once 95% of the track's
tiles are visited.

The tutor (5.4.4) reads the newest frame of that observation: road margins by the Roberts
operator, a look-ahead point ``l_p`` pixels in front of the car, two lines ``+/- dy`` pixels
around it, the road direction from where those lines cross the margin nearer the look-ahead
point, and the speed from the white indicator bar. Geometry (image coordinates of the crop,
x to the right, y down): the car sits still at the centre of its own view, pointing up.

The control metric is the mean return of the greedy policy over fixed evaluation tracks
(the same track seeds for every algorithm, Section 5.4.4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pandas as pd

from ctrl_bench.checks import ConfigError, get, integer, is_matrix, real
from ctrl_bench.scenarios import ReplayableReset
from ctrl_bench.scenarios.base import Scenario, TutorSpec

# CarRacing-v3's discrete actions. Its documentation calls 1 "steer left" and 2 "steer right",
# but action 1 turns the car clockwise (right) and 2 counter-clockwise (left): gymnasium issue
# #1369, checked in the tests. LEFT and RIGHT here are the actions that turn the car that way.
NOOP, RIGHT, LEFT, GAS, BRAKE = 0, 1, 2, 3, 4
N_ACTIONS = 5
FRAME = 96  # CarRacing-v3's state frame is 96 x 96 RGB
CROP_ROWS = slice(0, 94)  # drop the two bottom rows (black, below the bars)
CROP_COLS = slice(1, 95)  # drop one column each side
SIDE = 94
STACK = 3
LUMA = np.array([0.299, 0.587, 0.114])
# Where things are in the cropped frame (measured on CarRacing-v3 renders, see the tests):
CAR_X, CAR_Y = 46.5, 71.5  # the car's centre of mass (between pixel centres)
CAR_BOX = (slice(64, 80), slice(43, 51))  # the car's pixels: masked out of the edge map
PANEL_ROW = 84  # the indicator panel (black) starts at this row
SPEED_COL = 11  # the true-speed bar (white) occupies columns 11-13


def to_gray(frame: np.ndarray) -> np.ndarray:
    """One 96 x 96 x 3 RGB frame -> the agent's 94 x 94 uint8 grey frame."""
    crop = np.asarray(frame)[CROP_ROWS, CROP_COLS].astype(np.float32)
    return np.clip(crop @ LUMA.astype(np.float32) + 0.5, 0, 255).astype(np.uint8)


def speed_bar(gray: np.ndarray) -> float:
    """Height of the true-speed indicator bar in pixels (sub-pixel: the bar is anti-aliased)."""
    return float(np.asarray(gray)[PANEL_ROW:, SPEED_COL].sum()) / 255.0


def _crossings(row: np.ndarray) -> np.ndarray:
    """Centres of the runs of edge pixels along one image row."""
    idx = np.flatnonzero(row)
    if idx.size == 0:
        return idx.astype(float)
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks], idx[-1]]
    # roberts(image)[i, j] measures the differences between pixels j and j + 1: + 0.5
    return (starts + ends) / 2.0 + 0.5


@dataclass(frozen=True)
class CarTutor:
    """The image-processing tutor of Section 5.4.4, from one frame to one of the 5 actions.

    :param l_p: look-ahead distance of p_h in front of the car, pixels
    :param dy: half the distance between the two horizontal lines, pixels
    :param acc_speed: accelerate below this fraction of ``max_speed_bar`` ...
    :param acc_angle: ... when |theta| is below this angle, degrees
    :param brk_angle: brake when |theta| is above this angle, degrees ...
    :param brk_speed: ... and the speed is above this fraction of ``max_speed_bar``
    :param creep_speed: below this fraction of ``max_speed_bar`` accelerate whatever theta
        (steering does not turn a car at rest)
    :param max_speed_bar: the speed bar's height at the car's top speed, pixels
    :param edge_threshold: Roberts magnitude (grey in [0, 1]) that marks a road margin
    :param road_grey: the road's grey levels (grass is above 150), for the on-road test

    The values are stated once, in ``conf/tutor/carracing.yaml`` (``tutor=carracing``).
    """

    l_p: float
    dy: float
    acc_speed: float
    acc_angle: float
    brk_angle: float
    brk_speed: float
    creep_speed: float
    max_speed_bar: float
    edge_threshold: float
    road_grey: tuple[float, float]

    def frame(self, obs: np.ndarray) -> np.ndarray:
        """The grey 94 x 94 frame the tutor reads: the newest of a stacked observation, or an
        RGB frame converted as the env does."""
        obs = np.asarray(obs)
        if obs.ndim == 3 and obs.shape[-1] == 3 and obs.shape[0] == FRAME:
            return to_gray(obs)
        if obs.ndim == 3:
            return obs[-1]
        return obs

    def edges(self, gray: np.ndarray) -> np.ndarray:
        """Road margins: the Roberts operator on the view above the panel, car masked out."""
        from skimage.filters import roberts

        view = gray[:PANEL_ROW].astype(np.float64) / 255.0
        e = roberts(view) > self.edge_threshold
        e[CAR_BOX] = False
        return e

    def angle(self, gray: np.ndarray) -> tuple[float | None, bool]:
        """theta, the road's direction relative to the car's (degrees, > 0: the road heads
        right), and whether the car is on the road. theta is None when no margin is seen."""
        e = self.edges(gray)
        y_h = CAR_Y - self.l_p
        rows = (int(math.floor(y_h - self.dy)), int(math.floor(y_h + self.dy)))  # ahead, behind
        pts = [_crossings(e[r]) for r in rows]
        if all(p.size == 0 for p in pts):
            # neither line meets a margin (far off the road): head for the nearest margin
            # pixel in view, the off-road rule of Figure 5.11 (b) widened to the whole frame
            ys, xs = np.nonzero(e)
            if ys.size == 0:
                return None, False
            i = int(np.argmin((xs + 0.5 - CAR_X) ** 2 + (ys + 0.5 - CAR_Y) ** 2))
            vx, vy = xs[i] + 0.5 - CAR_X, ys[i] + 0.5 - CAR_Y
            return math.degrees(math.atan2(vx, -vy)), False
        left = [p[p < CAR_X] for p in pts]
        right = [p[p > CAR_X] for p in pts]
        seen = {"left": all(s.size for s in left), "right": all(s.size for s in right)}
        on_road = seen["left"] and seen["right"]  # the four points of Figure 5.11 (a)
        # the footnote's case (fewer than four points, yet on the road) is common at 94 x 94 on
        # sharp bends, where one margin leaves the lines: then the road colour under p_h
        # decides, and the margin still crossed by both lines gives the direction
        if not on_road and (seen["left"] or seen["right"]) and self.on_road(gray, y_h):
            on_road = True
        if on_road:
            # the inner margins: nearest crossing on each side; the side nearer p_h
            xl = [s.max() for s in left] if seen["left"] else None
            xr = [s.min() for s in right] if seen["right"] else None
            d_left = CAR_X - (xl[0] + xl[1]) / 2 if xl else math.inf
            d_right = (xr[0] + xr[1]) / 2 - CAR_X if xr else math.inf
            x = xl if d_left <= d_right else xr
            vx, vy = x[0] - x[1], rows[0] - rows[1]
        else:
            # off the road: towards the crossing nearest the car
            cand = [(abs(x - CAR_X) ** 2 + (r + 0.5 - CAR_Y) ** 2, x, r + 0.5)
                    for p, r in zip(pts, rows, strict=True) for x in p]  # fmt: skip
            _, x, y = min(cand)
            vx, vy = x - CAR_X, y - CAR_Y
        # angle from the car's heading (0, -1) to v_road, positive clockwise (to the right)
        return math.degrees(math.atan2(vx, -vy)), on_road

    def on_road(self, gray: np.ndarray, y: float) -> bool:
        """Whether the pixels around (CAR_X, y) have the road's grey (not the grass's)."""
        r, c = int(y), int(CAR_X)
        patch = gray[r - 1 : r + 2, c - 1 : c + 2]
        return bool(self.road_grey[0] <= np.median(patch) <= self.road_grey[1])

    def speed(self, gray: np.ndarray) -> float:
        """Speed as a fraction of the top speed, from the indicator bar."""
        return speed_bar(gray) / self.max_speed_bar

    def __call__(self, obs) -> int:
        gray = self.frame(obs)
        theta, _ = self.angle(gray)
        s = self.speed(gray)
        if theta is None:  # no margin in sight (e.g. the opening zoom): keep moving
            return GAS if s < self.acc_speed else NOOP
        if s < self.creep_speed:  # too slow for steering to turn the car
            return GAS
        if abs(theta) > self.brk_angle and s > self.brk_speed:
            return BRAKE
        if s < self.acc_speed and abs(theta) < self.acc_angle:
            return GAS
        if theta > 0:
            return RIGHT
        if theta < 0:
            return LEFT
        return NOOP


def make_tutor(K=None, **params) -> CarTutor:
    """The road follower from its config keys (``K`` is there, null: no gain to give)."""
    if K is not None:
        raise ValueError(f"K={K}: the road follower is not a state feedback; leave tutor.K null")
    if "road_grey" in params:
        params["road_grey"] = tuple(float(v) for v in params["road_grey"])
    return CarTutor(**{k: (float(v) if k != "road_grey" else v) for k, v in params.items()})


CAR_TUTOR_KEYS = ("l_p", "dy", "acc_speed", "acc_angle", "brk_angle", "brk_speed", "creep_speed",
                  "max_speed_bar", "edge_threshold")  # fmt: skip


class CarRacingEnv(ReplayableReset, gym.Wrapper):
    """CarRacing-v3 (discrete) as the agents see it (Sections 3.3.3, 5.4.4, A.1).

    ## Action space

    | | meaning |
    |---|---|
    | `Discrete(5)` | 0 nothing, 1 turn right, 2 turn left, 3 gas, 4 brake (gymnasium #1369) |

    ## Observation space

    `Box(0, 255, (3, 94, 94), uint8)`: the last three frames, oldest first, each the 96 x 96
    RGB frame in grey (ITU-R 601 luma), cropped by one column each side and two rows at the
    bottom. A reset fills all three with its first frame.

    ## Rewards

    gymnasium's own: -0.1 per frame, +1000/n per new track tile of n, -100 off the playfield.

    ## Starting state

    gymnasium's: a new random track from the env's ``np_random`` (a checkpoint at an episode
    start replays it, ``rng_state``); the car at the start line, at rest.

    ## Episode end

    Terminated off the playfield (gymnasium's rule) or once ``lap_fraction`` of the tiles are
    visited; truncated after ``steps`` steps. ``info["goal"]`` is always false: the thesis
    gives this scenario no goal condition.

    :param steps: N, the step limit
    :param lap_fraction: the share of the track's tiles that ends an episode
    """

    def __init__(self, steps: int, lap_fraction: float):
        from ctrl_bench.scenarios.carracing_render import FastCarRacing

        base = FastCarRacing(continuous=False)
        super().__init__(gym.wrappers.TimeLimit(base, max_episode_steps=steps))
        self.lap_fraction = float(lap_fraction)
        self.observation_space = gym.spaces.Box(0, 255, (STACK, SIDE, SIDE), np.uint8)
        self._stack = np.zeros((STACK, SIDE, SIDE), np.uint8)

    def reset(self, *, seed=None, options=None):
        frame, info = super().reset(seed=seed, options=options)  # notes the track's rng
        self._stack[:] = to_gray(frame)
        return self._stack.copy(), info

    def step(self, action):
        frame, r, terminated, truncated, info = self.env.step(int(action))
        self._stack[:-1] = self._stack[1:]
        self._stack[-1] = to_gray(frame)
        base = self.env.unwrapped
        if not terminated and base.tile_visited_count >= self.lap_fraction * len(base.track):
            terminated = True  # 95% of the track visited (3.3.3)
        if terminated or truncated:
            info["goal"] = False  # no goal condition in this scenario (3.3.3)
        return self._stack.copy(), r, terminated, truncated, info


def make_env(steps: int, lap_fraction: float) -> CarRacingEnv:
    """CarRacing-v3 (discrete) as the agent sees it: stacked grey frames, the thesis's ends."""
    return CarRacingEnv(steps, lap_fraction)


@dataclass(frozen=True)
class CarRacingScenario(Scenario):
    """The car racing scenario: env factory, greedy evaluation on fixed tracks.

    :param eval_tracks: number of evaluation tracks (30 in 5.4.4)
    :param eval_seed: the first evaluation track's seed; tracks are eval_seed, eval_seed + 1, ...
    :param eval_steps: step limit of an evaluation episode
    :param lap_fraction: an episode ends once this fraction of the tiles is visited

    The values are stated once, in ``conf/env/carracing.yaml``.
    """

    eval_tracks: int
    eval_seed: int
    eval_steps: int
    lap_fraction: float

    @property
    def deep(self) -> bool:
        return True

    @classmethod
    def from_config(cls, cfg: dict) -> CarRacingScenario:
        real(cfg, "env.lap_fraction", 0.0, 1.0, lo_open=True)
        integer(cfg, "env.eval_tracks", 1)
        integer(cfg, "env.eval_seed", 0)
        integer(cfg, "env.eval_steps", 1)
        tutor = TutorSpec.from_config(cfg.get("tutor"))
        if tutor is not None and tutor.is_target(make_tutor):
            for k in CAR_TUTOR_KEYS:
                real(cfg, f"tutor.{k}", 0.0)
            grey = get(cfg, "tutor.road_grey")
            if not (is_matrix(grey, 1, 2) and 0 <= grey[0] <= grey[1] <= 255):
                raise ConfigError(
                    "tutor.road_grey", grey, "[low, high] grey levels within [0, 255]"
                )
        e = cfg["env"]
        return cls(
            eval_tracks=int(e["eval_tracks"]),
            eval_seed=int(e["eval_seed"]),
            eval_steps=int(e["eval_steps"]),
            lap_fraction=float(e["lap_fraction"]),
        )

    def check_agent(self, cfg: dict) -> None:
        algo = cfg["algo"]
        if "policy" in algo and algo["policy"] != "cnn":
            raise ConfigError("algo.policy", algo["policy"], "cnn: the agent sees pixels")

    def make_deep_env(self, steps: int) -> CarRacingEnv:
        return CarRacingEnv(steps, self.lap_fraction)

    def evaluation_steps(self, steps: int) -> int:
        return self.eval_steps

    def track_seeds(self) -> list[int]:
        return [self.eval_seed + i for i in range(self.eval_tracks)]

    def traj_shape(self, steps: int) -> tuple[int, int]:
        return (self.eval_tracks, 3)

    def evaluate(self, act, env, steps: int, seed: int):
        """Returns of ``act`` on the fixed evaluation tracks (``seed`` is unused: the tracks are
        the same for every run). The control metrics and a (tracks, 3) array of (track seed,
        return, steps)."""
        rows = []
        for track in self.track_seeds():
            ret, n = evaluate_track(env, act, track, self.eval_steps)
            rows.append((track, ret, n))
        traj = np.array(rows, dtype=float)
        return {"k_s": None, "e_s": None, "J_greedy": float(traj[:, 1].mean())}, traj

    def records(self, session: int, result: dict) -> dict:
        """``tracks.csv``: the return and length on each evaluation track."""
        traj = result["traj"]
        tracks = pd.DataFrame(
            {
                "session": session,
                "track": np.arange(traj.shape[0]),
                "seed": traj[:, 0].astype(np.int64),
                "return": traj[:, 1],
                "length": traj[:, 2].astype(np.int64),
            }
        )
        return {"tracks.csv": tracks}


def evaluate_track(env, act, track: int, steps: int) -> tuple[float, int]:
    """Return and length of one episode of ``act`` (obs -> action) on track ``track``."""
    obs, _ = env.reset(seed=track)
    ret, n = 0.0, 0
    while n < steps:
        obs, r, terminated, truncated, _ = env.step(act(obs))
        ret += float(r)
        n += 1
        if terminated or truncated:
            break
    return ret, n
