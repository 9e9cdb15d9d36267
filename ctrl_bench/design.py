"""Reward design with guarantees (thesis Chapter 4): Proposition 4.2.2 and Corollary 4.2.3.

The base reward r^b is bounded: U_out is its supremum outside the goal region G, U_in and L_in
its supremum and infimum inside (4.4). The correction term c of (4.5) adds c_in at every step
spent in G and c_exit on leaving it. With sigma >= U_out / (1 - gamma) (4.7), c_in at most the
bound (4.8) and c_exit at most the bound (4.9), any trajectory with discounted return above sigma
enters G by k_s and stays at least k_p steps (4.10); Corollary 4.2.3 says that with
c_in <= sigma (1 - gamma) - U_in no trajectory can have a return above sigma at all.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from numba import njit


class DesignError(ValueError):
    """A reward design that the chapter's results show cannot give the guarantee."""


@dataclass(frozen=True)
class Design:
    """A minimal-performance reward design; ``as_dict`` is what ``run.json`` records."""

    U_out: float
    U_in: float
    L_in: float
    gamma: float
    k_s: int
    k_p: int
    sigma: float
    c_in: float
    c_exit: float

    def as_dict(self) -> dict:
        return asdict(self)


def c_in_bound(U_out, U_in, gamma, k_s, sigma) -> float:
    """Right-hand side of (4.8): the largest c_in that keeps case 2 of the proof below sigma."""
    g = gamma**k_s
    return -U_in - U_out * (1 - g) / g + sigma * (1 - gamma) / g


def c_exit_bound(U_in, c_in, gamma, k_p, sigma) -> float:
    """Right-hand side of (4.9) as printed in 4.3.1.

    The proof's case 3 sums to (1 - gamma^(k_p - 1) + gamma^k_p) / (1 - gamma); the printed
    factor has gamma^(k_p + 1) in place of gamma^(k_p - 1), which is larger, so with
    U_in + c_in > 0 the printed bound is the stricter one and implies the proof's.
    """
    factor = (1 - gamma ** (k_p + 1) + gamma**k_p) / (1 - gamma)
    return -((U_in + c_in) * factor + sigma) / gamma ** (k_p - 1)


def minimal_performance_design(
    U_out: float,
    U_in: float,
    L_in: float,
    gamma: float,
    k_s: int,
    k_p: int,
    sigma: float,
    c_in: float | None = None,
    c_exit: float | None = None,
) -> Design:
    """c_in and c_exit for Proposition 4.2.2; the formulas of 4.3.1 unless given.

    By default both take their bounds (4.8) and (4.9) with equality, as Section 4.3.1 does.
    Raises :class:`DesignError` when a hypothesis fails: (4.7), (4.6), c_in > 0, c_exit < 0,
    c_in or c_exit above its bound, or c_in in the range where Corollary 4.2.3 shows that no
    trajectory can return more than sigma.

    :param U_out: sup of r^b outside G (4.4a)
    :param U_in: sup of r^b inside G (4.4b)
    :param L_in: inf of r^b inside G (4.4c)
    :param gamma: discount factor, in (0, 1)
    :param k_s: settling time: G is reached by step k_s
    :param k_p: presence time: G is not left before step k_p
    :param sigma: threshold on the return
    """
    if not 0.0 < gamma < 1.0:
        raise DesignError(f"gamma={gamma}: must lie in (0, 1) (Section 4.2)")
    for name, k in (("k_s", k_s), ("k_p", k_p)):
        if int(k) != k or k < 1:
            raise DesignError(f"{name}={k}: must be a positive integer")
    if L_in > U_in:
        raise DesignError(f"L_in={L_in} > U_in={U_in}: an infimum above the supremum")
    if sigma < U_out / (1 - gamma):
        raise DesignError(
            f"sigma={sigma} violates (4.7): it must be >= U_out / (1 - gamma) = "
            f"{U_out / (1 - gamma):g}, or trajectories that never reach G could exceed it"
        )
    bound_in = c_in_bound(U_out, U_in, gamma, k_s, sigma)
    c_in = bound_in if c_in is None else float(c_in)
    useless = sigma * (1 - gamma) - U_in
    if c_in <= useless:
        raise DesignError(
            f"c_in={c_in:g} <= sigma (1 - gamma) - U_in = {useless:g}: by Corollary 4.2.3 no "
            "trajectory can return more than sigma, so the agent would never stop exploring"
        )
    if c_in > bound_in:
        raise DesignError(f"c_in={c_in:g} exceeds the bound (4.8) = {bound_in:g}")
    if c_in < U_out - L_in:
        raise DesignError(
            f"c_in={c_in:g} violates (4.6): it must be >= U_out - L_in = {U_out - L_in:g}; "
            "raise sigma or k_s"
        )
    if c_in <= 0:
        raise DesignError(f"c_in={c_in:g}: (4.5) needs c_in > 0")
    bound_exit = c_exit_bound(U_in, c_in, gamma, k_p, sigma)
    c_exit = bound_exit if c_exit is None else float(c_exit)
    if c_exit > bound_exit:
        raise DesignError(f"c_exit={c_exit:g} exceeds the bound (4.9) = {bound_exit:g}")
    if c_exit >= 0:
        raise DesignError(f"c_exit={c_exit:g}: (4.5) needs c_exit < 0")
    return Design(
        U_out=float(U_out),
        U_in=float(U_in),
        L_in=float(L_in),
        gamma=float(gamma),
        k_s=int(k_s),
        k_p=int(k_p),
        sigma=float(sigma),
        c_in=float(c_in),
        c_exit=float(c_exit),
    )


@njit(cache=True)
def correction(was_in, is_in, c_in, c_exit):
    """c(x_k, x_{k-1}) of eq. (4.5), from whether x_{k-1} and x_k lie in G."""
    if is_in:
        return c_in
    if was_in:
        return c_exit
    return 0.0
