"""An energy-pumping tutor for gymnasium's ``MountainCar-v0``.

The engine is too weak to drive up the right hill directly; the car must swing back and forth to
build up energy. Gymnasium steps (gymnasium/envs/classic_control/mountain_car.py)

    v_{k+1} = v_k + (a - 1) force - gravity cos(3 p_k),   p_{k+1} = p_k + v_{k+1}

with force = 0.001, gravity = 0.0025, i.e. a particle in the potential gravity sin(3 p) / 3.
"""

from __future__ import annotations

import math

import numpy as np

# MountainCar-v0's constants.
FORCE = 0.001
GRAVITY = 0.0025
MIN_POSITION = -1.2
MAX_POSITION = 0.6
MAX_SPEED = 0.07
GOAL_POSITION = 0.5
# Bottom of the valley, where cos(3 p) = 0 and the slope changes sign.
VALLEY = -math.pi / 6

PUSH_LEFT, NO_PUSH, PUSH_RIGHT = 0, 1, 2


def energy(obs) -> float:
    """Mechanical energy per unit mass of the car, v^2 / 2 + gravity sin(3 p) / 3.

    Pushing changes it at the rate (a - 1) force v, so pushing along the velocity is the action
    that raises it fastest. The goal (p >= 0.5) needs at least ``energy((0.5, 0))``.

    :param obs: (position, velocity)
    :return: the energy
    """
    p, v = float(obs[0]), float(obs[1])
    return 0.5 * v * v + GRAVITY * math.sin(3.0 * p) / 3.0


class EnergyPumpingTutor:
    """Push in the direction of the velocity; near rest, push downhill.

    Pushing along v is the greedy energy-maximising action (see :func:`energy`), and it pumps
    the swing until the car clears the right hill. When |v| <= ``v_eps`` (at the start, when
    v = 0, and at the turning points) the velocity gives no direction, so the car pushes
    toward the bottom of the valley: left if the position is right of ``x_split``, else right,
    which lets gravity and the engine start the swing together.

    The rule is a heuristic on the env's own model, not an optimal controller: from gymnasium's
    random starts in [-0.6, -0.4] it reaches the goal in about 85 to 180 of the 200 allowed
    steps, the slowest starts being those near the valley bottom, where gravity helps least.
    A wide dead band wastes pushes against the motion; past ``v_eps`` of about 0.005 some
    starts no longer make it in time.

    :param v_eps: half-width (>= 0) of the dead band around zero velocity
    :param x_split: position that decides the push inside the dead band; the default is the
        valley bottom -pi/6
    """

    def __init__(self, v_eps: float = 0.0, x_split: float = VALLEY):
        v_eps, x_split = float(v_eps), float(x_split)
        if not (math.isfinite(v_eps) and 0.0 <= v_eps < MAX_SPEED):
            raise ValueError(f"v_eps must be in [0, {MAX_SPEED}) (the max speed), got {v_eps}")
        if not (math.isfinite(x_split) and MIN_POSITION <= x_split <= MAX_POSITION):
            raise ValueError(
                f"x_split must be a position in [{MIN_POSITION}, {MAX_POSITION}], got {x_split}"
            )
        self.v_eps = v_eps
        self.x_split = x_split

    def energy(self, obs) -> float:
        """The car's mechanical energy (:func:`energy`), e.g. for logging the pumping.

        :param obs: the observation as the env returns it
        :return: the energy
        """
        return energy(obs)

    def __call__(self, obs) -> int:
        """The action: 0 push left, 2 push right (the rule never coasts with 1).

        :param obs: the observation (position, velocity) as the env returns it
        :return: 0 or 2
        """
        p, v = np.asarray(obs, dtype=np.float64).reshape(2)
        if v > self.v_eps:
            return PUSH_RIGHT
        if v < -self.v_eps:
            return PUSH_LEFT
        return PUSH_LEFT if p > self.x_split else PUSH_RIGHT
