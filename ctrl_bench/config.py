"""Validation of a composed config (a plain dict) and its translation into typed objects.

Every rule names the key, the value and what is allowed, so that the command line can print
one line and exit with code 2 before any work starts. The scenario is the class that
``env._target_`` names (:mod:`ctrl_bench.scenarios.base`): it validates its own keys, and this
module knows no scenario by name.
"""

from __future__ import annotations

import os

from ctrl_bench.agents import tabular as tab
from ctrl_bench.checks import (  # noqa: F401 - ConfigError re-exported: the config's vocabulary
    ConfigError,
    choice,
    get,
    import_object,
    integer,
    is_int,
    real,
)
from ctrl_bench.design import Design, DesignError, minimal_performance_design
from ctrl_bench.runner import (
    CONTINUOUS_DEEP,
    DISCRETE_DEEP,
    ENGINES,
    FAST_ALGOS,
    DeepAgent,
    RunSpec,
    TabularAgent,
)
from ctrl_bench.tutors import TutorSpec

DEEP_ALGOS = DISCRETE_DEEP | CONTINUOUS_DEEP
TUTORED = {"ctql", "pctql", "tutor", "ctdqn", "ctqrdqn", "ctsac", "cttd3"}  # need a tutor
POLICIES = {"tutor", "random"}  # no learning: they run on a tabular or a deep view
ALGOS = set(tab.RULES) | DEEP_ALGOS


def scenario(cfg: dict):
    """The scenario ``env._target_`` names, from its own validation of ``cfg``."""
    target = get(cfg, "env._target_")
    name = get(cfg, "env.name")
    if not isinstance(name, str) or not name:
        raise ConfigError("env.name", name, "the scenario's name, a string")
    try:
        cls = import_object(target)
    except Exception as e:  # noqa: BLE001 - a user's module may fail any way on import
        raise ConfigError("env._target_", target, f"cannot import it ({e})") from None
    what = "a Scenario class (ctrl_bench.scenarios.base.Scenario) with its own from_config"
    if not (isinstance(cls, type) and callable(getattr(cls, "from_config", None))):
        raise ConfigError("env._target_", target, what)
    try:
        return cls.from_config(cfg)
    except NotImplementedError:
        raise ConfigError("env._target_", target, what) from None


def _tutor(cfg: dict, sc):
    """The tutor spec (None: no tutor), built once here so that a bad one fails before work."""
    algo = cfg["algo"]["name"]
    spec = TutorSpec.from_config(cfg.get("tutor"))
    if spec is None:
        if algo in TUTORED:
            raise ConfigError(
                "tutor._target_",
                "null",
                f"algo={algo} needs a tutor: tutor=NAME (conf/tutor/) or "
                "tutor._target_=package.module.factory",
            )
        return None
    check = getattr(sc, "check_tutor", None)
    tutor = sc.make_tutor(spec)
    if check is not None:
        check(tutor, cfg)
    if algo in DEEP_ALGOS or (algo == "tutor" and not sc.tabular and sc.deep):
        _check_tutor_action(sc, tutor, cfg)
    return spec


def _check_tutor_action(sc, tutor, cfg: dict) -> None:
    """The tutor's action on a reset observation of the deep env must be one of its action
    space: an int of a Discrete one, a vector of floats of a Box one's size (clipped to it
    later), so that a tutor of the other view (an index on torques, a torque on indices) is
    refused before any work."""
    import numpy as np

    env = sc.make_deep_env(min(int(cfg["steps"]), 5))
    try:
        obs, _ = env.reset(seed=0)
        action = tutor(obs)
        space = env.action_space
    finally:
        env.close()
    a = np.asarray(action)
    if hasattr(space, "n"):
        ok = a.shape in ((), (1,)) and np.issubdtype(a.dtype, np.integer)
        ok = ok and 0 <= int(a.reshape(-1)[0]) < int(space.n)
        want = f"an int in [0, {int(space.n)}) (the env's {space})"
    else:
        ok = np.issubdtype(a.dtype, np.floating) and a.size == int(np.prod(space.shape))
        ok = ok and bool(np.isfinite(a).all())
        want = f"a vector of {int(np.prod(space.shape))} floats (the env's {space})"
    if not ok:
        raise ConfigError(
            "tutor._target_", cfg["tutor"]["_target_"],
            f"its action on a reset observation is {action!r}, not {want}: a tutor of this "
            f"env's action space (conf/tutor/{cfg['env']['name']}.yaml)",
        )  # fmt: skip


def _agents(sc) -> str:
    deep = CONTINUOUS_DEEP if getattr(sc, "continuous", False) else DISCRETE_DEEP
    names = (sorted(set(tab.RULES) - {"mpql"}) if sc.tabular else []) + (
        sorted(deep) if sc.deep else []
    )
    names += [] if sc.tabular else sorted(POLICIES)
    names += ["mpql"] if sc.mpql and sc.tabular else []
    return ", ".join(names)


def validate(cfg: dict) -> None:
    """Raise :class:`ConfigError` for the first key whose value is not allowed."""
    _validated(cfg)


def _validated(cfg: dict):
    choice(cfg, "algo.name", ALGOS)
    env, algo = cfg["env"].get("name", "?"), cfg["algo"]["name"]
    sc = scenario(cfg)
    deep = algo in DEEP_ALGOS
    continuous = bool(getattr(sc, "continuous", False))  # the deep env's actions are a Box
    fits = (
        (deep and sc.deep and (algo in CONTINUOUS_DEEP) == continuous)
        or (algo in POLICIES and (sc.tabular or sc.deep))
        or (not deep and algo not in POLICIES and sc.tabular and (algo != "mpql" or sc.mpql))
    )
    if not fits:
        hint = "" if sc.tabular else getattr(sc, "tabular_hint", "")
        raise ConfigError("algo", algo, f"env={env} runs {_agents(sc)}{hint}")
    real(cfg, "omega", 0.0, 1.0)
    integer(cfg, "sessions", 1)
    integer(cfg, "episodes", 1)
    integer(cfg, "steps", 1)
    integer(cfg, "seed", 0)
    choice(cfg, "engine", set(ENGINES))
    integer(cfg, "jobs", 1, optional=True)
    integer(cfg, "session", 0, cfg["sessions"] - 1, optional=True)
    integer(cfg, "checkpoint_every", 0)
    _check_memory(cfg)
    if not isinstance(get(cfg, "fresh"), bool):
        raise ConfigError("fresh", cfg["fresh"], "true or false")
    out = get(cfg, "out")
    if not isinstance(out, str) or not out:
        raise ConfigError("out", out, "a directory path")
    if deep:
        _validate_deep(cfg)
    else:
        _validate_tabular(cfg, sc)
    sc.check_agent(cfg)
    return sc, _tutor(cfg, sc)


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


def _validate_tabular(cfg: dict, sc) -> None:
    real(cfg, "algo.alpha", 0.0, 1.0, lo_open=True)
    real(cfg, "algo.gamma", 0.0, 1.0, lo_open=True)
    real(cfg, "algo.epsilon", 0.0, 1.0)
    real(cfg, "algo.epsilon_c", 0.0, 1.0, hi_open=True)
    if cfg["algo"]["name"] == "pctql" and cfg["omega"] > 1.0 - cfg["algo"]["epsilon_c"]:
        eps_c = cfg["algo"]["epsilon_c"]
        raise ConfigError(
            "omega", cfg["omega"], f"pCTQL needs omega <= 1 - algo.epsilon_c = {1 - eps_c:g}"
        )
    if cfg["algo"]["name"] == "mpql":
        real(cfg, "algo.d_bar", 0.0, 8.0, lo_open=True)
        integer(cfg, "algo.k_s", 1)
        integer(cfg, "algo.k_p", 1)
        real(cfg, "algo.sigma")
        try:
            _mpql_design(cfg, sc)
        except DesignError as e:
            raise ConfigError("algo.sigma", cfg["algo"]["sigma"], str(e)) from None


def _validate_deep(cfg: dict) -> None:
    algo = cfg["algo"]["name"]
    arch = get(cfg, "algo.net_arch")
    if not (isinstance(arch, (list, tuple)) and arch and all(is_int(n) and n > 0 for n in arch)):
        raise ConfigError("algo.net_arch", arch, "a list of positive layer sizes")
    real(cfg, "algo.learning_rate", 0.0, 1.0, lo_open=True)
    real(cfg, "algo.gamma", 0.0, 1.0, lo_open=True)
    if algo in DISCRETE_DEEP:
        real(cfg, "algo.epsilon", 0.0, 1.0)
    if algo in ("td3", "cttd3"):
        real(cfg, "algo.action_noise", 0.0)
    kwargs = cfg["algo"].get("kwargs", {})
    if not isinstance(kwargs, dict):
        raise ConfigError("algo.kwargs", kwargs, "a mapping of the algorithm's other arguments")
    if kwargs and cfg["engine"] == "fast" and algo in FAST_ALGOS:
        raise ConfigError(
            "algo.kwargs",
            kwargs,
            "{} on the fast deep engine (it trains as A.1 says); the "
            "other arguments of stable-baselines3's DQN need engine=gym",
        )
    if kwargs:
        _check_kwargs(algo, kwargs)
    integer(cfg, "algo.buffer_size", 1)
    integer(cfg, "algo.batch_size", 1)
    integer(cfg, "algo.learning_starts", 0)
    integer(cfg, "algo.snapshot_episode", 1)
    choice(cfg, "algo.policy", {"mlp", "cnn"} if algo in DISCRETE_DEEP else {"mlp"})
    if cfg["engine"] == "fast" and algo not in FAST_ALGOS:
        raise ConfigError(
            "engine",
            "fast",
            f"the fast deep engine trains dqn and ctdqn; algo={algo} trains on "
            "stable-baselines3: engine=gym",
        )
    if cfg["engine"] == "fast" and cfg["algo"]["policy"] != "mlp":
        raise ConfigError(
            "engine",
            cfg["engine"],
            "the fast deep engine batches MLP Q-networks; a CNN policy (car racing) trains on "
            "stable-baselines3: engine=gym",
        )


# the constructor arguments that the runner sets from the typed keys (algo.net_arch, ...) or
# that A.1's training of DQN's family fixes; algo.kwargs may name any other
SET_BY_RUNNER = {"self", "policy", "env", "tutor", "omega", "learning_rate", "buffer_size",
                 "learning_starts", "batch_size", "gamma", "seed", "device", "verbose",
                 "action_noise", "_init_setup_model"}  # fmt: skip
SET_FOR_Q_LEARNERS = {"train_freq", "gradient_steps", "target_update_interval", "tau",
                      "exploration_initial_eps", "exploration_final_eps",
                      "exploration_fraction"}  # fmt: skip  # A.1: per-episode copy, constant eps
# arguments that would break what a run records or where it writes: state-dependent noise (its
# warm-up acts by the policy, a resume redraws its matrix), another buffer class (the
# checkpoints), a tensorboard folder outside the run directory
REFUSED = {"use_sde", "use_sde_at_warmup", "sde_sample_freq", "replay_buffer_class",
           "replay_buffer_kwargs", "tensorboard_log", "stats_window_size"}  # fmt: skip


def _check_kwargs(algo: str, kwargs: dict) -> None:
    """Refuse an ``algo.kwargs`` entry the algorithm's class has no argument for, one that the
    runner sets itself or that would break the records, and a value of the wrong kind."""
    import inspect

    from ctrl_bench.agents import tutored

    cls = tutored.ALGORITHMS[algo.removeprefix("ct")]
    params = inspect.signature(cls.__init__).parameters
    allowed = set(params) - SET_BY_RUNNER - REFUSED
    if algo in DISCRETE_DEEP:
        allowed -= SET_FOR_Q_LEARNERS
    for key, value in kwargs.items():
        if key not in allowed:
            raise ConfigError(
                f"algo.kwargs.{key}", value, f"an argument of {cls.__name__} that ctrl-bench "
                f"does not set itself: {', '.join(sorted(allowed))}"
            )  # fmt: skip
        default = params[key].default
        if key == "train_freq":
            ok = (is_int(value) and value >= 1) or (
                isinstance(value, (list, tuple)) and len(value) == 2 and is_int(value[0])
                and value[0] >= 1 and value[1] in ("step", "episode")
            )  # fmt: skip
            what = "a number of steps, or [n, step] / [n, episode]"
        elif key == "policy_kwargs":
            ok = isinstance(value, dict) and "net_arch" not in value
            what = "a mapping of the policy's arguments but net_arch (that is algo.net_arch)"
        elif isinstance(default, bool):
            ok, what = isinstance(value, bool), "true or false"
        elif isinstance(default, (int, float)):
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            what = f"a number, as its default {default}"
        else:
            continue  # ent_coef ("auto", "auto_0.1" or a number), target_entropy, ...: SB3's
        if not ok:
            raise ConfigError(f"algo.kwargs.{key}", value, what)


def _mpql_design(cfg: dict, sc) -> Design:
    """Proposition 4.2.2's design for the configured goal region, horizon and threshold."""
    algo = cfg["algo"]
    return minimal_performance_design(
        **sc.reward_bounds(float(algo["d_bar"])),
        gamma=float(algo["gamma"]),
        k_s=int(algo["k_s"]),
        k_p=int(algo["k_p"]),
        sigma=float(algo["sigma"]),
    )


RUNNER_KEYS = ("sessions", "episodes", "steps", "seed", "engine", "jobs", "session")


def build_spec(cfg: dict) -> RunSpec:
    """Typed run objects from a config dict (validated here)."""
    sc, tutor = _validated(cfg)
    algo = cfg["algo"]
    settings = {k: cfg[k] for k in RUNNER_KEYS}
    if algo["name"] in DEEP_ALGOS:
        agent = DeepAgent(
            name=algo["name"],
            omega=float(cfg["omega"]) if algo["name"] in TUTORED else 0.0,
            net_arch=tuple(int(n) for n in algo["net_arch"]),
            learning_rate=float(algo["learning_rate"]),
            gamma=float(algo["gamma"]),
            epsilon=float(algo.get("epsilon", 0.0)),
            buffer_size=int(algo["buffer_size"]),
            batch_size=int(algo["batch_size"]),
            learning_starts=int(algo["learning_starts"]),
            snapshot_episode=int(algo["snapshot_episode"]),
            policy=str(algo["policy"]),
            action_noise=float(algo.get("action_noise", 0.0)),
            kwargs=tuple(sorted((algo.get("kwargs") or {}).items())),
        )
        return RunSpec(
            scenario=sc,
            agent=agent,
            tutor=tutor,
            checkpoint_every=int(cfg["checkpoint_every"]),
            **settings,
        )
    mpql = algo["name"] == "mpql"
    agent = TabularAgent(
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
    )
    design = _mpql_design(cfg, sc) if mpql else None
    return RunSpec(scenario=sc, agent=agent, tutor=tutor, design=design, **settings)
