# CT-TD3: TD3 whose exploration takes the tutor's action (clipped to the action space, no noise
# on it) with probability omega (top-level key), eq. (5.10); otherwise TD3's noisy action.
defaults:
  - td3
  - _self_
_target_: ctrl_bench.agents.catalog.CTTD3  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
name: cttd3
