"""ctrl-bench: Control-Tutored Reinforcement Learning experiments.

The tutored algorithms are importable from here and used like stable-baselines3's classes,
with a ``tutor`` (a callable from one observation to an action) and ``omega``::

    from ctrl_bench import CTSAC
    model = CTSAC("MlpPolicy", env, tutor=my_controller, omega=0.1, seed=0)
    model.learn(20_000)

(imported on first use: ``import ctrl_bench`` alone loads no torch). A run's config from the
overrides the command line takes, and its typed objects::

    cfg = ctrl_bench.compose(["env=lunar", "algo=ctdqn", "omega=0.05"])
    spec = ctrl_bench.build_spec(cfg)
"""

import sys

__version__ = "0.1.0"

_ALGORITHMS = {  # name -> module of the tutored off-policy classes
    "CTDQN": "ctrl_bench.agents.ctdqn",
    "CTQRDQN": "ctrl_bench.agents.tutored",
    "CTSAC": "ctrl_bench.agents.tutored",
    "CTTD3": "ctrl_bench.agents.tutored",
    "TutoredExploration": "ctrl_bench.agents.tutored",
    "EpisodeRecorder": "ctrl_bench.agents.ctdqn",
    "compose": "ctrl_bench.cli",  # a run's config from Hydra overrides, validated
    "build_spec": "ctrl_bench.config",  # its typed run objects
}
__all__ = sorted(_ALGORITHMS)


def __getattr__(name: str):
    if name in _ALGORITHMS:
        import importlib

        return getattr(importlib.import_module(_ALGORITHMS[name]), name)
    raise AttributeError(f"module 'ctrl_bench' has no attribute {name!r}")


def _register_envs() -> None:
    """Make ``gymnasium.make("ctrl_bench/Herding-v0")`` and ``"ctrl_bench/ItalyEpidemic-v0"``
    work once ctrl_bench is imported."""
    from gymnasium.envs.registration import register, registry

    if "ctrl_bench/ItalyEpidemic-v0" not in registry:
        register(
            id="ctrl_bench/ItalyEpidemic-v0",
            entry_point="ctrl_bench.scenarios.epidemic:ItalyEpidemicEnv",
        )
    if "ctrl_bench/Herding-v0" not in registry:
        register(
            id="ctrl_bench/Herding-v0",
            entry_point="ctrl_bench.scenarios.herding:HerdingEnv",
            max_episode_steps=2000,  # 100 s at dt = 0.05 s
        )


class _AfterGymnasium:
    """An import hook that registers the envs right after gymnasium is first imported, so
    that ``import ctrl_bench`` does not import gymnasium (and numpy) itself: the command line's
    help and version start in a fraction of a second. Removed once it has fired."""

    @classmethod
    def find_spec(cls, name, path=None, target=None):
        if name != "gymnasium":
            return None
        import importlib.util

        sys.meta_path.remove(cls)
        spec = importlib.util.find_spec(name)  # the finders after this one
        loader = getattr(spec, "loader", None)
        if loader is not None and hasattr(loader, "exec_module"):
            execute = loader.exec_module

            def exec_module(module):
                execute(module)
                _register_envs()

            loader.exec_module = exec_module
        return spec


if "gymnasium" in sys.modules:
    _register_envs()
else:
    sys.meta_path.insert(0, _AfterGymnasium)
