"""ctrl-bench: Control-Tutored Reinforcement Learning experiments."""

__version__ = "0.1.0"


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


_register_envs()
