"""A discrete-time LQR tutor for gymnasium's ``CartPole-v1``.

The plant model is the linearisation of gymnasium's own equations of motion
(gymnasium/envs/classic_control/cartpole.py) about the upright equilibrium, so the tutor is
designed on a rough model of the plant: it ignores the nonlinearity (sin, cos, theta_dot^2) and
the fact that the env only applies a force of +-force_mag.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

# CartPole-v1's constants; ``length`` is half the pole's length, as in gymnasium.
GRAVITY = 9.8
MASSCART = 1.0
MASSPOLE = 0.1
LENGTH = 0.5
TAU = 0.02

PUSH_LEFT, PUSH_RIGHT = 0, 1


def _positive(name: str, value) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value}")
    return value


def linearised_model(
    gravity: float = GRAVITY,
    masscart: float = MASSCART,
    masspole: float = MASSPOLE,
    length: float = LENGTH,
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time model x_dot = A x + B F of the cart-pole about the upright equilibrium.

    The state is the observation (x, x_dot, theta, theta_dot) and the input the force F (N) on
    the cart. With sin(theta) ~ theta, cos(theta) ~ 1 and theta_dot^2 ~ 0, gymnasium's
    ``temp``, ``thetaacc`` and ``xacc`` become linear in (theta, F).

    :param gravity: gravitational acceleration (m/s^2)
    :param masscart: mass of the cart (kg)
    :param masspole: mass of the pole (kg)
    :param length: HALF the pole's length (m), as gymnasium's ``length``
    :return: A (4 x 4) and B (4 x 1)
    """
    total_mass = masscart + masspole
    polemass_length = masspole * length
    # Denominator of thetaacc at cos(theta) = 1.
    denom = length * (4.0 / 3.0 - masspole / total_mass)
    # thetaacc = (g theta - F / total_mass) / denom
    dthetaacc_dtheta = gravity / denom
    dthetaacc_dF = -1.0 / (total_mass * denom)
    # xacc = F / total_mass - polemass_length thetaacc / total_mass
    dxacc_dtheta = -polemass_length * dthetaacc_dtheta / total_mass
    dxacc_dF = 1.0 / total_mass - polemass_length * dthetaacc_dF / total_mass
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, dxacc_dtheta, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, dthetaacc_dtheta, 0.0],
        ]
    )
    B = np.array([[0.0], [dxacc_dF], [0.0], [dthetaacc_dF]])
    return A, B


class LQRTutor:
    """Bang-bang discrete-time LQR for ``CartPole-v1``.

    The gain K (1 x 4) minimises sum_k x_k' Q x_k + R u_k^2 on the discrete linear model
    x_{k+1} = A x_k + B u_k, with u the force (N) on the cart; it is computed once, here. The
    model is the linearisation of gymnasium's equations of motion about the upright
    (:func:`linearised_model`), so the tutor is designed on a rough model of the plant.

    Discretisation: forward Euler with step ``tau`` (A = I + tau A_c, B = tau B_c), not a
    zero-order hold. Gymnasium integrates with explicit Euler (``kinematics_integrator="euler"``),
    so I + tau A_c, tau B_c is exactly the Jacobian of the env's one-step map at the upright; a
    zero-order hold would be exact for the continuous linear model, which is not what the env
    steps. (The two differ by O(tau^2) and give nearly the same K.)

    The env only applies +-force_mag, so the action is the sign of u = -K x: push right
    (1) if u > 0, else left (0). With bang-bang actuation only K's direction matters, so Q and R
    shape the tutor through their ratios.

    Attributes, named as in control theory (python-control's ``K, S, E = lqr(A, B, Q, R)``):
    ``A`` and ``B`` the discrete model, ``Q`` (4 x 4, diagonal) and ``R`` (1 x 1) the weights,
    ``K`` the gain, ``S`` the solution of the discrete algebraic Riccati equation, ``E`` the
    closed-loop eigenvalues of A - B K.

    :param Q: the 4 state weights (x, x_dot, theta, theta_dot), finite and >= 0; the diagonal
        of Q. The default weighs the angle most, since a fall past 12 degrees ends the episode
        while the cart has +-2.4 m of track.
    :param R: weight (> 0) on the squared force
    :param gravity: the model's gravitational acceleration (m/s^2)
    :param masscart: the model's cart mass (kg)
    :param masspole: the model's pole mass (kg)
    :param length: the model's HALF pole length (m)
    :param tau: the model's time step (s)
    """

    def __init__(
        self,
        Q=(1.0, 1.0, 10.0, 1.0),
        R=0.1,
        gravity: float = GRAVITY,
        masscart: float = MASSCART,
        masspole: float = MASSPOLE,
        length: float = LENGTH,
        tau: float = TAU,
    ):
        try:
            q = np.asarray(Q, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"Q must be a list of 4 numbers, got {Q!r}") from None
        if q.shape != (4,):
            raise ValueError(f"Q must be a list of 4 weights, got shape {q.shape}")
        if not (np.all(np.isfinite(q)) and np.all(q >= 0)):
            raise ValueError(f"Q weights must be finite and >= 0, got {q.tolist()}")
        try:
            r = np.asarray(R, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"R must be a number, got {R!r}") from None
        if r.size != 1:
            raise ValueError(f"R must be a scalar (one input), got shape {r.shape}")
        r = _positive("R", r.item())
        self.tau = _positive("tau", tau)
        model = {
            name: _positive(name, value)
            for name, value in dict(
                gravity=gravity, masscart=masscart, masspole=masspole, length=length
            ).items()
        }

        A_c, B_c = linearised_model(**model)
        self.A = np.eye(4) + self.tau * A_c
        self.B = self.tau * B_c
        self.Q = np.diag(q)
        self.R = np.array([[r]])
        try:
            self.S = scipy.linalg.solve_discrete_are(self.A, self.B, self.Q, self.R)
        except (np.linalg.LinAlgError, ValueError) as err:
            raise ValueError(f"Q gives no LQR solution on this model ({err})") from None
        self.K = np.linalg.solve(self.R + self.B.T @ self.S @ self.B, self.B.T @ self.S @ self.A)
        self.E = np.linalg.eigvals(self.A - self.B @ self.K)
        # A zero weight on a marginal mode (the cart position with Euler's double eigenvalue at
        # 1) leaves it undamped: the Riccati solution exists but does not stabilise.
        rho = float(np.max(np.abs(self.E)))
        if not rho < 1.0:
            raise ValueError(
                f"Q does not give a stabilising gain (spectral radius of A - B K is {rho:.4f});"
                " weigh every state, Q[0] (cart position) included, > 0"
            )

    def control(self, obs) -> float:
        """The unsaturated LQR force u = -K x (N) for an observation (x, x_dot, theta, theta_dot).

        :param obs: the observation as the env returns it
        :return: u
        """
        x = np.asarray(obs, dtype=np.float64).reshape(4)
        return float(-(self.K @ x)[0])

    def __call__(self, obs) -> int:
        """The action: 1 (push right) if u > 0, else 0 (push left).

        :param obs: the observation as the env returns it
        :return: 0 or 1
        """
        return PUSH_RIGHT if self.control(obs) > 0.0 else PUSH_LEFT
