"""ctrl-bench: Control-Tutored Reinforcement Learning experiments."""

__version__ = "0.1.0"
