"""The built-in algorithms' declarations (:class:`ctrl_bench.agents.base.Algorithm`), each named
by the ``_target_`` of its ``conf/algo/*.yaml``.

A new algorithm is one declaration (here or in the user's own module) and its yaml; nothing
else in the project names it.
"""

from __future__ import annotations

import functools

from ctrl_bench.agents import tabular as tab
from ctrl_bench.agents.base import Algorithm, ConfigError, declaration

# --- tabular (Chapters 4-5): one Q-learning core, a switching rule each ---------------------

QL = Algorithm("ql", "QL", 0, "tabular", rule=tab.QL)
CTQL = Algorithm("ctql", "CTQL", 1, "tabular", tutored=True, rule=tab.CTQL)
PCTQL = Algorithm("pctql", "pCTQL", 2, "tabular", tutored=True, omega_rows=True, rule=tab.PCTQL)
MPQL = Algorithm("mpql", "mpQL", 3, "tabular", rule=tab.MPQL, mpql=True)

# --- policies that learn nothing: on a scenario's tabular view, else on its deep env --------

TUTOR = Algorithm("tutor", "Tutor alone", 6, "policy", tutored=True, rule=tab.TUTOR)
RANDOM = Algorithm("random", "Random", 7, "policy", rule=tab.RANDOM)

# --- deep off-policy agents on stable-baselines3 / sb3-contrib, tutored by the mixin --------

_DQN_TRAINER = "ctrl_bench.agents.ctdqn.CTDQN (stable-baselines3 DQN)"
_QRDQN_TRAINER = "ctrl_bench.agents.tutored.CTQRDQN (sb3-contrib QRDQN)"
_SAC_TRAINER = "ctrl_bench.agents.tutored.CTSAC (stable-baselines3 SAC)"
_TD3_TRAINER = "ctrl_bench.agents.tutored.CTTD3 (stable-baselines3 TD3)"

DQN = Algorithm("dqn", "DQN", 4, "deep", actions="discrete", model="ctrl_bench.agents.ctdqn:CTDQN",
                q_learner=True, lockstep=True, trainer=_DQN_TRAINER)  # fmt: skip
CTDQN = Algorithm("ctdqn", "CT-DQN", 5, "deep", actions="discrete", tutored=True,
                  omega_rows=True, model="ctrl_bench.agents.ctdqn:CTDQN", q_learner=True,
                  lockstep=True, trainer=_DQN_TRAINER)  # fmt: skip
QRDQN = Algorithm("qrdqn", "QR-DQN", 5.1, "deep", actions="discrete", engines=("gym",),
                  model="ctrl_bench.agents.tutored:CTQRDQN", q_learner=True,
                  trainer=_QRDQN_TRAINER)  # fmt: skip
CTQRDQN = Algorithm("ctqrdqn", "CT-QR-DQN", 5.2, "deep", actions="discrete", tutored=True,
                    omega_rows=True, engines=("gym",), model="ctrl_bench.agents.tutored:CTQRDQN",
                    q_learner=True, trainer=_QRDQN_TRAINER)  # fmt: skip
SAC = Algorithm("sac", "SAC", 5.3, "deep", actions="box", engines=("gym",),
                model="ctrl_bench.agents.tutored:CTSAC", trainer=_SAC_TRAINER)  # fmt: skip
CTSAC = Algorithm("ctsac", "CT-SAC", 5.4, "deep", actions="box", tutored=True, omega_rows=True,
                  engines=("gym",), model="ctrl_bench.agents.tutored:CTSAC",
                  trainer=_SAC_TRAINER)  # fmt: skip
TD3 = Algorithm("td3", "TD3", 5.5, "deep", actions="box", engines=("gym",),
                model="ctrl_bench.agents.tutored:CTTD3", trainer=_TD3_TRAINER)  # fmt: skip
CTTD3 = Algorithm("cttd3", "CT-TD3", 5.6, "deep", actions="box", tutored=True, omega_rows=True,
                  engines=("gym",), model="ctrl_bench.agents.tutored:CTTD3",
                  trainer=_TD3_TRAINER)  # fmt: skip

# any off-policy class of stable-baselines3, sb3-contrib or the user's own, named by
# ``algo.class`` (``sb3_contrib:TQC``): tutored when omega > 0, SB3's defaults otherwise
SB3 = Algorithm("sb3", "SB3", 5.7, "deep", omega_rows=True, engines=("gym",), model=None)


# --- finding a config's declaration -----------------------------------------------------------


def builtins() -> list[Algorithm]:
    """The built-in declarations, in table order."""
    return sorted(_targets().values(), key=lambda a: a.order)


@functools.lru_cache(maxsize=1)
def _targets() -> dict[str, Algorithm]:
    return {f"{__name__}.{k}": v for k, v in globals().items() if isinstance(v, Algorithm)}


def builtin_target(name) -> str | None:
    """The import path of the built-in declaration of ``algo.name`` (configs written before
    algorithms declared themselves name no ``algo._target_``: their name stood for it)."""
    return next((t for t, a in _targets().items() if a.name == name), None)


def target_of(config: dict) -> str | None:
    """The declaration's import path of a config's algorithm: its ``algo._target_``, or the
    built-in one of its ``algo.name``."""
    algo = config.get("algo") if isinstance(config, dict) else None
    if not isinstance(algo, dict):
        return None
    if algo.get("_target_"):
        return str(algo["_target_"])
    return builtin_target(algo.get("name"))


def of_config(config: dict) -> Algorithm | None:
    """The declaration of a config's algorithm, or None where it names none that imports."""
    target = target_of(config)
    if target is None:
        return None
    try:
        return declaration(target)
    except ConfigError:
        return None
