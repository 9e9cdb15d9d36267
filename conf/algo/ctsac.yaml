# CT-SAC: SAC whose exploration takes the tutor's action (clipped to the action space) with
# probability omega (top-level key), eq. (5.10); otherwise SAC's own sampling. As algo=sac else.
defaults:
  - sac
  - _self_
_target_: ctrl_bench.agents.catalog.CTSAC  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
name: ctsac
