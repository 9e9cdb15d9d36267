"""Validation of a composed config (a plain dict) and its translation into typed objects.

Every rule names the key, the value and what is allowed, so that the command line can print
one line and exit with code 2 before any work starts.
"""

from __future__ import annotations

import math
import numbers
import os

from ctrl_bench.agents import tabular as tab
from ctrl_bench.design import Design, DesignError, minimal_performance_design
from ctrl_bench.runner import ENGINES, DeepAgent, RunSpec, TabularAgent
from ctrl_bench.scenarios.carracing import CarRacingScenario
from ctrl_bench.scenarios.herding import Herding, HerdingGrid
from ctrl_bench.scenarios.lunar import Lunar
from ctrl_bench.scenarios.pendulum import REWARDS, Pendulum


class ConfigError(ValueError):
    """A config value that is not allowed; ``str()`` is a one-line message."""

    def __init__(self, key: str, value, allowed: str):
        self.key, self.value, self.allowed = key, value, allowed
        super().__init__(f"{key}={_show(value)} is not allowed: {allowed}")


def _show(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value) if not isinstance(value, (int, float)) else str(value)


def _get(cfg: dict, key: str):
    node = cfg
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ConfigError(key, None, "the key is missing")
        node = node[part]
    return node


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _is_real(v) -> bool:
    """A finite number: NaN and infinities are never a valid setting."""
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)


def _int(cfg, key, lo=None, hi=None, optional=False):
    v = _get(cfg, key)
    if v is None and optional:
        return
    if not _is_int(v) or (lo is not None and v < lo) or (hi is not None and v > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ConfigError(key, v, f"an integer {rng}" + (" or null" if optional else ""))


def _real(cfg, key, lo, hi, lo_open=False, hi_open=False):
    v = _get(cfg, key)
    ok = _is_real(v)
    if ok:
        ok = (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        brackets = ("(" if lo_open else "[", ")" if hi_open else "]")
        what = "a finite number" if lo == -math.inf and hi == math.inf else "a number in "
        if what.endswith("in "):
            what += f"{brackets[0]}{lo}, {hi}{brackets[1]}"
        raise ConfigError(key, v, what)


def _choice(cfg, key, allowed):
    v = _get(cfg, key)
    if v not in allowed:
        raise ConfigError(key, v, "one of " + ", ".join(sorted(allowed)))


ENVS = {"pendulum", "lunar", "herding", "carracing"}
HERDING_ALGOS = {"ql", "ctql", "pctql", "tutor", "random"}
DEEP_ALGOS = {"dqn", "ctdqn"}


def validate(cfg: dict) -> None:
    """Raise :class:`ConfigError` for the first key whose value is not allowed."""
    _choice(cfg, "env.name", ENVS)
    _choice(cfg, "algo.name", set(tab.RULES) | DEEP_ALGOS)
    env, algo = cfg["env"]["name"], cfg["algo"]["name"]
    deep = algo in DEEP_ALGOS
    if env in ("lunar", "carracing") and not deep:
        raise ConfigError("algo", algo, f"env={env} runs deep agents only: dqn or ctdqn")
    if env == "herding" and algo not in HERDING_ALGOS:
        raise ConfigError("algo", algo, "env=herding runs " + ", ".join(sorted(HERDING_ALGOS)))
    _real(cfg, "omega", 0.0, 1.0)
    _int(cfg, "sessions", 1)
    _int(cfg, "episodes", 1)
    _int(cfg, "steps", 1)
    _int(cfg, "seed", 0)
    _choice(cfg, "engine", set(ENGINES))
    _int(cfg, "jobs", 1, optional=True)
    _int(cfg, "session", 0, cfg["sessions"] - 1, optional=True)
    _int(cfg, "checkpoint_every", 0)
    _check_memory(cfg)
    if not isinstance(_get(cfg, "fresh"), bool):
        raise ConfigError("fresh", cfg["fresh"], "true or false")
    out = _get(cfg, "out")
    if not isinstance(out, str) or not out:
        raise ConfigError("out", out, "a directory path")
    if deep:
        _validate_deep(cfg)
    else:
        _validate_tabular(cfg)
    if env == "pendulum":
        _validate_pendulum(cfg)
    elif env == "herding":
        _validate_herding(cfg)
    elif env == "carracing":
        _validate_carracing(cfg)
        return
    else:
        _real(cfg, "env.goal_return", -float("inf"), float("inf"))
        _real(cfg, "tutor.T", 0.0, float("inf"), lo_open=True)
        _real(cfg, "tutor.m", 0.0, float("inf"), lo_open=True)
    K = _get(cfg, "tutor.K")
    rows, cols = {"lunar": (2, 4), "herding": (1, 1)}.get(env, (1, 2))
    if not _is_matrix(K, rows, cols):
        shape = (
            "a 2 x 4 matrix of finite numbers [[...], [...]]"
            if env == "lunar"
            else "a list of 2 finite numbers"
        )
        raise ConfigError("tutor.K", K, shape)


# what one episode and one greedy step cost in memory, all copies counted (the worker's array,
# the parent's copy, the tidy frame, the CSV writer's buffers); measured: 3000 pendulum sessions
# of E = 200, N = 400 grew the parent by about 190 MB, 1.3x less than these give
EPISODE_BYTES = 200
STEP_BYTES = 100


def memory_bytes() -> int | None:
    """This machine's physical memory, or None where the OS does not say."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def _size(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB", "PB"):
        if n < 1024 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PB"


def _check_memory(cfg: dict) -> None:
    """Refuse a run whose records alone would not fit in half of this machine's memory."""
    have = memory_bytes()
    if have is None:
        return
    sessions = 1 if cfg.get("session") is not None else cfg["sessions"]
    per_episode = cfg["episodes"] * EPISODE_BYTES
    per_rollout = (cfg["steps"] + 1) * STEP_BYTES
    need = sessions * (per_episode + per_rollout)
    if need > have / 2:
        key = max(("sessions", "episodes", "steps"), key=lambda k: cfg[k])  # the likely slip
        raise ConfigError(
            key,
            cfg[key],
            f"the run's records would need about {_size(need)} of memory, more than half of "
            f"this machine's {_size(have)} (sessions={cfg['sessions']}, "
            f"episodes={cfg['episodes']}, steps={cfg['steps']})",
        )


def _is_matrix(K, rows: int, cols: int) -> bool:
    if rows == 1:
        return isinstance(K, (list, tuple)) and len(K) == cols and all(map(_is_real, K))
    return (
        isinstance(K, (list, tuple)) and len(K) == rows and all(_is_matrix(r, 1, cols) for r in K)
    )


def _validate_tabular(cfg: dict) -> None:
    _real(cfg, "algo.alpha", 0.0, 1.0, lo_open=True)
    _real(cfg, "algo.gamma", 0.0, 1.0, lo_open=True)
    _real(cfg, "algo.epsilon", 0.0, 1.0)
    _real(cfg, "algo.epsilon_c", 0.0, 1.0, hi_open=True)
    if cfg["algo"]["name"] == "pctql" and cfg["omega"] > 1.0 - cfg["algo"]["epsilon_c"]:
        eps_c = cfg["algo"]["epsilon_c"]
        raise ConfigError(
            "omega", cfg["omega"], f"pCTQL needs omega <= 1 - algo.epsilon_c = {1 - eps_c:g}"
        )
    if cfg["algo"]["name"] == "mpql":
        _real(cfg, "algo.d_bar", 0.0, 8.0, lo_open=True)
        _int(cfg, "algo.k_s", 1)
        _int(cfg, "algo.k_p", 1)
        _real(cfg, "algo.sigma", -float("inf"), float("inf"))
        if cfg["env"]["reward"] != "gym":
            raise ConfigError("env.reward", cfg["env"]["reward"], "algo=mpql needs gym, eq. (3.9)")
        try:
            _mpql_design(cfg)
        except DesignError as e:
            raise ConfigError("algo.sigma", cfg["algo"]["sigma"], str(e)) from None


def _validate_deep(cfg: dict) -> None:
    arch = _get(cfg, "algo.net_arch")
    if not (isinstance(arch, (list, tuple)) and arch and all(_is_int(n) and n > 0 for n in arch)):
        raise ConfigError("algo.net_arch", arch, "a list of positive layer sizes")
    _real(cfg, "algo.learning_rate", 0.0, 1.0, lo_open=True)
    _real(cfg, "algo.gamma", 0.0, 1.0, lo_open=True)
    _real(cfg, "algo.epsilon", 0.0, 1.0)
    _int(cfg, "algo.buffer_size", 1)
    _int(cfg, "algo.batch_size", 1)
    _int(cfg, "algo.learning_starts", 0)
    _int(cfg, "algo.snapshot_episode", 1)
    _choice(cfg, "algo.policy", {"mlp", "cnn"})
    if cfg["engine"] != "fast":
        raise ConfigError(
            "engine", cfg["engine"], "deep agents run on gymnasium: leave engine=fast"
        )


CAR_TUTOR_KEYS = ("l_p", "dy", "acc_speed", "acc_angle", "brk_angle", "brk_speed", "creep_speed",
                  "max_speed_bar", "edge_threshold")  # fmt: skip


def _validate_carracing(cfg: dict) -> None:
    _real(cfg, "env.lap_fraction", 0.0, 1.0, lo_open=True)
    _int(cfg, "env.eval_tracks", 1)
    _int(cfg, "env.eval_seed", 0)
    _int(cfg, "env.eval_steps", 1)
    if cfg["algo"]["policy"] != "cnn":
        raise ConfigError("algo.policy", cfg["algo"]["policy"], "cnn: the agent sees pixels")
    for k in CAR_TUTOR_KEYS:
        _real(cfg, f"tutor.{k}", 0.0, float("inf"))
    grey = _get(cfg, "tutor.road_grey")
    if not (_is_matrix(grey, 1, 2) and 0 <= grey[0] <= grey[1] <= 255):
        raise ConfigError("tutor.road_grey", grey, "[low, high] grey levels within [0, 255]")


HERDING_POSITIVE = ("dt", "mu", "rho_t", "redraw_every", "v_t_max", "v_h_max", "rho_g")
HERDING_NONNEG = ("beta_max", "target_radius", "herder_radius", "k1", "k2", "k3", "k_bar", "k")
HERDING_GRID = ("n_dist", "n_angle", "n_speed", "n_action_speeds", "n_headings")


def _validate_herding(cfg: dict) -> None:
    for key in HERDING_POSITIVE:
        _real(cfg, f"env.{key}", 0.0, float("inf"), lo_open=True)
    for key in HERDING_NONNEG:
        _real(cfg, f"env.{key}", 0.0, float("inf"))
    _real(cfg, "env.grid.rho_hat", 0.0, float("inf"), lo_open=True)
    for key in HERDING_GRID:
        _int(cfg, f"env.grid.{key}", 1)
    _real(cfg, "tutor.rho_er", 0.0, float("inf"), lo_open=True)
    if not (_is_real(cfg["tutor"]["K"][0]) and cfg["tutor"]["K"][0] > 1):
        raise ConfigError("tutor.K", cfg["tutor"]["K"], "[k] with k > 1 (5.14)")


def _validate_pendulum(cfg: dict) -> None:
    _choice(cfg, "env.reward", set(REWARDS))
    _real(cfg, "env.prize", 0.0, float("inf"))
    _real(cfg, "env.prize_radius", 0.0, float("inf"), lo_open=True)
    _real(cfg, "env.goal_radius", 0.0, float("inf"), lo_open=True)
    _int(cfg, "env.goal_window", 0)  # a window longer than N covers the whole episode
    _real(cfg, "env.x_max", 0.0, float("inf"), lo_open=True)
    x0 = _get(cfg, "env.x0")
    if not (isinstance(x0, (list, tuple)) and len(x0) == 2 and all(map(_is_real, x0))):
        raise ConfigError("env.x0", x0, "a list of 2 finite numbers [theta, theta_dot]")


PENDULUM_KEYS = ("reward", "prize", "prize_radius", "goal_radius", "goal_window", "x0", "x_max")


def _scenario(cfg: dict) -> Pendulum | Lunar | Herding | CarRacingScenario:
    if cfg["env"]["name"] == "carracing":
        e, t = cfg["env"], cfg["tutor"]
        tutor = {k: float(t[k]) for k in CAR_TUTOR_KEYS}
        tutor["road_grey"] = tuple(float(v) for v in t["road_grey"])
        return CarRacingScenario(
            eval_tracks=int(e["eval_tracks"]),
            eval_seed=int(e["eval_seed"]),
            eval_steps=int(e["eval_steps"]),
            lap_fraction=float(e["lap_fraction"]),
            tutor=tutor,
        )
    if cfg["env"]["name"] == "lunar":
        return Lunar(goal_return=float(cfg["env"]["goal_return"]))
    if cfg["env"]["name"] == "herding":
        e = cfg["env"]
        env = {k: float(e[k]) for k in HERDING_POSITIVE + HERDING_NONNEG}
        g = e["grid"]
        grid = HerdingGrid(
            rho_hat=float(g["rho_hat"]),
            v_t_max=env["v_t_max"],
            v_h_max=env["v_h_max"],
            **{k: int(g[k]) for k in HERDING_GRID},
        )
        return Herding(env=env, grid=grid)
    env = {k: cfg["env"][k] for k in PENDULUM_KEYS}
    env["x0"] = tuple(float(v) for v in env["x0"])
    return Pendulum(**env)


def _mpql_design(cfg: dict) -> Design:
    """Proposition 4.2.2's design for the configured goal region, horizon and threshold."""
    algo = cfg["algo"]
    return minimal_performance_design(
        **_scenario(cfg).reward_bounds(float(algo["d_bar"])),
        gamma=float(algo["gamma"]),
        k_s=int(algo["k_s"]),
        k_p=int(algo["k_p"]),
        sigma=float(algo["sigma"]),
    )


def build_spec(cfg: dict) -> RunSpec:
    """Typed run objects from a validated config dict."""
    validate(cfg)
    algo = cfg["algo"]
    if algo["name"] in DEEP_ALGOS:
        return _deep_spec(cfg)
    mpql = algo["name"] == "mpql"
    return RunSpec(
        scenario=_scenario(cfg),
        agent=TabularAgent(
            name=algo["name"],
            alpha=float(algo["alpha"]),
            gamma=float(algo["gamma"]),
            epsilon=float(algo["epsilon"]),
            epsilon_c=float(algo["epsilon_c"]),
            omega=float(cfg["omega"]),
            d_bar=float(algo["d_bar"]) if mpql else 0.0,
            k_s=int(algo["k_s"]) if mpql else 0,
            k_p=int(algo["k_p"]) if mpql else 0,
            sigma=float(algo["sigma"]) if mpql else 0.0,
        ),
        design=_mpql_design(cfg) if mpql else None,
        K=tuple(float(k) for k in cfg["tutor"]["K"]),
        tutor_kwargs=_herding_tutor(cfg),
        **_runner_settings(cfg),
    )


def _herding_tutor(cfg: dict) -> dict:
    if cfg["env"]["name"] != "herding":
        return {}
    e = cfg["env"]
    return {"rho_er": float(cfg["tutor"]["rho_er"]), "dt": float(e["dt"]),
            "v_h_max": float(e["v_h_max"])}  # fmt: skip


RUNNER_KEYS = ("sessions", "episodes", "steps", "seed", "engine", "jobs", "session")


def _runner_settings(cfg: dict) -> dict:
    return {k: cfg[k] for k in RUNNER_KEYS}


def _deep_spec(cfg: dict) -> RunSpec:
    algo, tutor = cfg["algo"], cfg["tutor"]
    K = tutor["K"]
    if K is None:  # car racing: an image-processing tutor, no gain
        K = ()
    elif isinstance(K[0], list):
        K = tuple(tuple(float(v) for v in row) for row in K)
    else:
        K = tuple(K)
    extra = {k: float(tutor[k]) for k in ("T", "m") if k in tutor}
    return RunSpec(
        scenario=_scenario(cfg),
        agent=DeepAgent(
            name=algo["name"],
            omega=float(cfg["omega"]) if algo["name"] == "ctdqn" else 0.0,
            net_arch=tuple(int(n) for n in algo["net_arch"]),
            learning_rate=float(algo["learning_rate"]),
            gamma=float(algo["gamma"]),
            epsilon=float(algo["epsilon"]),
            buffer_size=int(algo["buffer_size"]),
            batch_size=int(algo["batch_size"]),
            learning_starts=int(algo["learning_starts"]),
            snapshot_episode=int(algo["snapshot_episode"]),
            policy=str(algo["policy"]),
        ),
        K=K,
        tutor_kwargs=extra,
        checkpoint_every=int(cfg["checkpoint_every"]),
        **_runner_settings(cfg),
    )
