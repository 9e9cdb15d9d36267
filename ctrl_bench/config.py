"""Validation of a composed config (a plain dict) and its translation into typed objects.

Every rule names the key, the value and what is allowed, so that the command line can print
one line and exit with code 2 before any work starts. The scenario is the class that
``env._target_`` names (:mod:`ctrl_bench.scenarios.base`): it validates its own keys, and this
module knows no scenario by name.
"""

from __future__ import annotations

import os

from ctrl_bench.agents.base import Algorithm, declaration
from ctrl_bench.agents.catalog import builtins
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
from ctrl_bench.run.rundir import out_problem
from ctrl_bench.run.specs import ENGINES, CustomAgent, DeepAgent, RunSpec, TabularAgent
from ctrl_bench.tutors import TutorSpec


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


def algorithm(cfg: dict) -> Algorithm:
    """The declaration ``algo._target_`` names (:class:`ctrl_bench.agents.base.Algorithm`)."""
    target = get(cfg, "algo._target_")
    if not isinstance(target, str) or not target:
        raise ConfigError("algo._target_", target, "the import path of an algorithm's declaration")
    found = declaration(target)
    name = get(cfg, "algo.name")
    if found.family == "agent":  # a user's agent: its rows are named by algo.name
        if not isinstance(name, str) or not name or name in {a.name for a in builtins()}:
            raise ConfigError("algo.name", name, "a name of your own agent's (not a built-in's)")
        return found
    if name != found.name:
        raise ConfigError("algo.name", name, f"{found.name}, the name {target} declares")
    return found


def _needs_tutor(cfg: dict, algo: Algorithm) -> bool:
    """A tutored algorithm, or a user's class trained with omega > 0."""
    return algo.tutored or (algo.model is None and algo.family == "deep" and cfg["omega"] > 0)


def _tutor(cfg: dict, sc, algo: Algorithm):
    """The tutor spec (None: no tutor), built once here so that a bad one fails before work."""
    spec = TutorSpec.from_config(cfg.get("tutor"))
    if spec is None:
        if _needs_tutor(cfg, algo):
            raise ConfigError(
                "tutor._target_",
                "null",
                f"algo={algo.name} needs a tutor: tutor=NAME (conf/tutor/) or "
                "tutor._target_=package.module.factory",
            )
        return None
    tutor = sc.make_tutor(spec)
    sc.check_tutor(tutor, cfg)
    if algo.family == "deep" or (algo.family == "policy" and not sc.tabular and sc.deep):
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


def runs_on(algo: Algorithm, sc) -> bool:
    """Whether a scenario runs an algorithm: a deep one on its deep env of the action space
    it needs, a policy on either view, a tabular one on its tabular view (mpQL where the
    scenario has the reward bounds of its design)."""
    continuous = bool(sc.continuous)  # the deep env's actions are a Box
    if algo.family == "deep":
        wanted = {"discrete": False, "box": True}.get(algo.actions, continuous)
        return sc.deep and wanted == continuous
    if algo.family == "policy":
        return sc.tabular or sc.deep
    if algo.family == "agent":
        return sc.tabular and sc.user_agents
    return sc.tabular and (not algo.mpql or sc.mpql)


def _agents(sc) -> str:
    names = sorted(a.name for a in builtins() if runs_on(a, sc))
    return ", ".join(names)


def validate(cfg: dict) -> None:
    """Raise :class:`ConfigError` for the first key whose value is not allowed."""
    _validated(cfg)


def _validated(cfg: dict):
    algo = algorithm(cfg)
    env = cfg["env"].get("name", "?")
    sc = scenario(cfg)
    if not runs_on(algo, sc):
        hint = "" if sc.tabular else sc.tabular_hint
        raise ConfigError("algo", algo.name, f"env={env} runs {_agents(sc)}{hint}")
    real(cfg, "omega", 0.0, 1.0)
    integer(cfg, "sessions", 1)
    integer(cfg, "episodes", 1)
    integer(cfg, "steps", 1)
    integer(cfg, "seed", 0)
    choice(cfg, "engine", set(ENGINES))
    integer(cfg, "jobs", 1, optional=True)
    integer(cfg, "session", 0, cfg["sessions"] - 1, optional=True)
    integer(cfg, "checkpoint_every", 0)
    _check_memory(cfg, sc)
    if not isinstance(get(cfg, "fresh"), bool):
        raise ConfigError("fresh", cfg["fresh"], "true or false")
    if not isinstance(cfg.get("save_model", False), bool):
        raise ConfigError("save_model", cfg["save_model"], "true or false")
    log = cfg.get("log")
    if log not in ("tensorboard", None):
        raise ConfigError("log", log, "tensorboard, or null for none")
    if log == "tensorboard":
        from ctrl_bench.run.tblog import missing

        if (why := missing()) is not None:
            raise ConfigError("log", log, why)
    out = get(cfg, "out")
    if not isinstance(out, str) or not out:
        raise ConfigError("out", out, "a directory path")
    if (why := out_problem(out)) is not None:  # found before Hydra or the runner creates it
        raise ConfigError("out", out, why)
    if algo.family == "deep":
        _validate_deep(cfg, algo)
    elif algo.family == "agent":
        if not isinstance(cfg["algo"].get("kwargs") or {}, dict):
            raise ConfigError("algo.kwargs", cfg["algo"]["kwargs"], "a mapping of the factory's "
                              "keyword arguments")  # fmt: skip
    else:
        _validate_tabular(cfg, sc, algo)
    if cfg["engine"] not in algo.engines:
        raise ConfigError(
            "engine", cfg["engine"], f"algo={algo.name} runs on engine {' or '.join(algo.engines)}"
        )
    sc.check_agent(cfg)
    _check_tutor_use(cfg, algo)
    return sc, _tutor(cfg, sc, algo), algo


def _check_tutor_use(cfg: dict, algo: Algorithm) -> None:
    """A ``tutor_use`` other than the thesis's coin: a tutored deep agent only, its keys
    checked (:func:`ctrl_bench.agents.tutor_use.check`)."""
    from ctrl_bench.agents import tutor_use

    node = cfg.get("tutor_use")
    if node is None or (isinstance(node, dict) and node.get("name") == "ctrl"):
        return
    tutor_use.check(cfg)
    if node["name"] == "residual" and algo.q_learner:
        raise ConfigError(
            "tutor_use", "residual", f"Box actions: an actor-critic (algo=ctsac, cttd3, sb3); "
            f"algo={algo.name} picks among discrete actions",
        )  # fmt: skip
    if algo.family != "deep" or not (algo.tutored or algo.model is None):
        raise ConfigError(
            "tutor_use", node.get("name") if isinstance(node, dict) else node,
            f"a way of using the tutor of a tutored deep agent (algo=ctdqn, ctqrdqn, ctsac, "
            f"cttd3, sb3); algo={algo.name} uses none",
        )  # fmt: skip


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


def _workers(cfg: dict) -> int:
    """The sessions a run of ``cfg`` trains at once: ``jobs`` (one per core without it),
    clamped to the cores and to its sessions."""
    from ctrl_bench.run.pool import usable_cores

    cores = usable_cores()
    sessions = 1 if cfg.get("session") is not None else cfg["sessions"]
    jobs = cfg.get("jobs") or cores
    return max(1, min(jobs, cores, sessions))


def _check_memory(cfg: dict, sc=None) -> None:
    """Refuse a run whose records alone, or what its scenario says it needs at its peak
    (``sc.memory_need(cfg, workers)``: bytes and the key that sets them), would not fit in
    half of this machine's memory."""
    have = memory_bytes()
    if have is None:
        return
    own = getattr(sc, "memory_need", None)
    if callable(own):
        workers = _workers(cfg)
        need, key = own(cfg, workers)
        if need > have / 2:
            raise ConfigError(
                key,
                get(cfg, key),
                f"the run would need about {_size(need)} of memory, more than half of this "
                f"machine's {_size(have)} ({key}={get(cfg, key)}, sessions={cfg['sessions']}, "
                f"{workers} at once)",
            )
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


def _validate_tabular(cfg: dict, sc, algo: Algorithm) -> None:
    real(cfg, "algo.alpha", 0.0, 1.0, lo_open=True)
    real(cfg, "algo.gamma", 0.0, 1.0, lo_open=True)
    real(cfg, "algo.epsilon", 0.0, 1.0)
    real(cfg, "algo.epsilon_c", 0.0, 1.0, hi_open=True)
    if algo.omega_rows and cfg["omega"] > 1.0 - cfg["algo"]["epsilon_c"]:  # (5.10)
        eps_c = cfg["algo"]["epsilon_c"]
        raise ConfigError(
            "omega",
            cfg["omega"],
            f"{algo.label} needs omega <= 1 - algo.epsilon_c = {1 - eps_c:g}",
        )
    if algo.mpql:
        real(cfg, "algo.d_bar", 0.0, 8.0, lo_open=True)
        integer(cfg, "algo.k_s", 1)
        integer(cfg, "algo.k_p", 1)
        real(cfg, "algo.sigma")
        try:
            _mpql_design(cfg, sc)
        except DesignError as e:
            raise ConfigError("algo.sigma", cfg["algo"]["sigma"], str(e)) from None


def _validate_deep(cfg: dict, algo: Algorithm) -> None:
    kwargs = cfg["algo"].get("kwargs") or {}
    if not isinstance(kwargs, dict):
        raise ConfigError("algo.kwargs", kwargs, "a mapping of the algorithm's other arguments")
    if algo.model is None:  # a user's class: its own defaults, its arguments in algo.kwargs
        cls = _user_class(cfg)
        integer(cfg, "algo.snapshot_episode", 1)
        policy = get(cfg, "algo.policy")
        if policy not in USER_POLICIES:
            raise ConfigError("algo.policy", policy, f"one of {', '.join(USER_POLICIES)}")
        _check_kwargs(cls, kwargs, typed=False)
        return
    arch = get(cfg, "algo.net_arch")
    if not (isinstance(arch, (list, tuple)) and arch and all(is_int(n) and n > 0 for n in arch)):
        raise ConfigError("algo.net_arch", arch, "a list of positive layer sizes")
    real(cfg, "algo.learning_rate", 0.0, 1.0, lo_open=True)
    real(cfg, "algo.gamma", 0.0, 1.0, lo_open=True)
    if algo.q_learner:
        real(cfg, "algo.epsilon", 0.0, 1.0)
    if "action_noise" in cfg["algo"]:
        real(cfg, "algo.action_noise", 0.0)
    if kwargs and cfg["engine"] == "fast" and algo.lockstep:
        raise ConfigError(
            "algo.kwargs",
            kwargs,
            "{} on the fast deep engine (it trains as A.1 says); the "
            "other arguments of stable-baselines3's DQN need engine=gym",
        )
    if kwargs:
        from ctrl_bench.agents.tutored import untutored

        _check_kwargs(untutored(import_object(algo.model)), kwargs, q_learner=algo.q_learner)
    integer(cfg, "algo.buffer_size", 1)
    integer(cfg, "algo.batch_size", 1)
    integer(cfg, "algo.learning_starts", 0)
    integer(cfg, "algo.snapshot_episode", 1)
    choice(cfg, "algo.policy", {"mlp", "cnn"} if algo.q_learner else {"mlp"})
    if cfg["engine"] == "fast" and not algo.lockstep:
        trained = ", ".join(sorted(a.name for a in builtins() if a.lockstep))
        raise ConfigError(
            "engine",
            "fast",
            f"the fast deep engine trains {trained}; algo={algo.name} trains on "
            "stable-baselines3: engine=gym",
        )
    if cfg["engine"] == "fast" and cfg["algo"]["policy"] != "mlp":
        raise ConfigError(
            "engine",
            cfg["engine"],
            "the fast deep engine batches MLP Q-networks; a CNN policy (car racing) trains on "
            "stable-baselines3: engine=gym",
        )


USER_POLICIES = ("MlpPolicy", "CnnPolicy", "MultiInputPolicy")  # stable-baselines3's aliases


def _user_class(cfg: dict):
    """The off-policy class ``algo.class`` names (``module:Class``)."""
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    target = get(cfg, "algo.class")
    what = "an off-policy stable-baselines3 class, MODULE:CLASS (e.g. sb3_contrib:TQC)"
    try:
        cls = import_object(target)
    except Exception as e:  # noqa: BLE001 - a user's module may fail any way on import
        raise ConfigError("algo.class", target, f"{what}; cannot import it ({e})") from None
    if not (isinstance(cls, type) and issubclass(cls, OffPolicyAlgorithm)):
        raise ConfigError("algo.class", target, what)
    return cls


# the constructor arguments that the runner sets from the typed keys (algo.net_arch, ...) or
# that A.1's training of DQN's family fixes; algo.kwargs may name any other
SET_ALWAYS = {"self", "policy", "env", "tutor", "omega", "seed", "device", "verbose",
              "_init_setup_model"}  # fmt: skip
SET_BY_RUNNER = SET_ALWAYS | {"learning_rate", "buffer_size", "learning_starts", "batch_size",
                              "gamma", "action_noise"}  # fmt: skip
SET_FOR_Q_LEARNERS = {"train_freq", "gradient_steps", "target_update_interval", "tau",
                      "exploration_initial_eps", "exploration_final_eps",
                      "exploration_fraction"}  # fmt: skip  # A.1: per-episode copy, constant eps
# arguments that would break what a run records or where it writes: state-dependent noise (its
# warm-up acts by the policy, a resume redraws its matrix), another buffer class (the
# checkpoints), a tensorboard folder outside the run directory
REFUSED = {"use_sde", "use_sde_at_warmup", "sde_sample_freq", "replay_buffer_class",
           "replay_buffer_kwargs", "tensorboard_log", "stats_window_size"}  # fmt: skip


def _check_kwargs(cls, kwargs: dict, q_learner: bool = False, typed: bool = True) -> None:
    """Refuse an ``algo.kwargs`` entry the algorithm's class has no argument for, one that the
    runner sets itself or that would break the records, and a value of the wrong kind.

    :param typed: the typed keys (algo.learning_rate, ...) set those arguments (False: a
        user's class, whose arguments are all in algo.kwargs)
    """
    import inspect

    params = inspect.signature(cls.__init__).parameters
    allowed = set(params) - (SET_BY_RUNNER if typed else SET_ALWAYS) - REFUSED
    if q_learner:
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
            ok = isinstance(value, dict) and ("net_arch" not in value or not typed)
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
    sc, tutor, declared = _validated(cfg)
    algo = cfg["algo"]
    settings = {k: cfg[k] for k in RUNNER_KEYS}
    settings["algorithm"] = algo["_target_"]
    settings["save_model"] = bool(cfg.get("save_model", False))  # older configs kept none
    settings["log"] = cfg.get("log")
    if declared.family == "agent":
        kwargs = tuple(sorted((algo.get("kwargs") or {}).items()))
        agent = CustomAgent(name=algo["name"], factory=declared.factory, kwargs=kwargs)
        return RunSpec(scenario=sc, agent=agent, tutor=tutor, **settings)
    if declared.family == "deep":
        user = declared.model is None  # a user's class: its own defaults
        typed = lambda key, kind: None if user else kind(algo[key])  # noqa: E731
        agent = DeepAgent(
            name=algo["name"],
            omega=float(cfg["omega"]) if declared.tutored or user else 0.0,
            net_arch=() if user else tuple(int(n) for n in algo["net_arch"]),
            learning_rate=typed("learning_rate", float),
            gamma=typed("gamma", float),
            epsilon=float(algo.get("epsilon", 0.0)),
            buffer_size=typed("buffer_size", int),
            batch_size=typed("batch_size", int),
            learning_starts=typed("learning_starts", int),
            snapshot_episode=int(algo["snapshot_episode"]),
            policy=str(algo["policy"]),
            action_noise=float(algo.get("action_noise", 0.0)),
            kwargs=tuple(sorted((algo.get("kwargs") or {}).items())),
            model=algo["class"] if user else declared.model,
            q_learner=declared.q_learner,
            tutor_use=tuple(sorted((cfg.get("tutor_use") or {}).items())),
        )
        return RunSpec(
            scenario=sc,
            agent=agent,
            tutor=tutor,
            checkpoint_every=int(cfg["checkpoint_every"]),
            **settings,
        )
    mpql = declared.mpql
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
        rule=declared.rule,
    )
    design = _mpql_design(cfg, sc) if mpql else None
    return RunSpec(scenario=sc, agent=agent, tutor=tutor, design=design, **settings)
