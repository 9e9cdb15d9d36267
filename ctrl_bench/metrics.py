"""Learning and control metrics of Definitions 3.2.1 and 3.2.2, as pure functions.

A missing metric (the goal is never held long enough, the system never settles) is ``None``.
"""

from __future__ import annotations

import numpy as np

STREAK = 11  # E_t needs the goal on every episode of {E_t - 10, ..., E_t}


def terminal_episode(goal) -> int | None:
    """E_t: the smallest 1-based episode e with the goal met on every episode e-10..e."""
    streak = 0
    for i, g in enumerate(np.asarray(goal, dtype=bool)):
        streak = streak + 1 if g else 0
        if streak >= STREAK:
            return i + 1
    return None


def average_return(returns) -> float:
    """J_avg of eq. (3.4)."""
    return float(np.mean(returns))


def average_return_after(returns, e_t: int | None) -> float | None:
    """J_avg,t: the mean return of episodes E_t..E (eq. 3.5 read as a mean; see README)."""
    if e_t is None:
        return None
    return float(np.mean(np.asarray(returns)[e_t - 1 :]))


def learning_metrics(returns, goal) -> dict:
    e_t = terminal_episode(goal)
    return {
        "E_t": e_t,
        "J_avg": average_return(returns),
        "J_avg_t": average_return_after(returns, e_t),
    }


def settling_step(errors, radius: float) -> int | None:
    """k_s: the first step from which ||x_k - x*|| stays below ``radius`` up to N."""
    outside = np.flatnonzero(np.asarray(errors) >= radius)
    if outside.size == 0:
        return 0
    k = int(outside[-1]) + 1
    return k if k < len(errors) else None


def steady_state_error(errors, k_s: int | None) -> float | None:
    """e_s of eq. (3.7): the mean of ||x_k - x*|| over k = k_s..N."""
    if k_s is None:
        return None
    return float(np.mean(np.asarray(errors)[k_s:]))


def control_metrics(errors, radius: float, greedy_return: float) -> dict:
    k_s = settling_step(errors, radius)
    return {"k_s": k_s, "e_s": steady_state_error(errors, k_s), "J_greedy": float(greedy_return)}
