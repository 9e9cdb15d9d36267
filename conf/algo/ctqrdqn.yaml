# CT-QR-DQN: QR-DQN whose exploration takes the tutor's action with probability omega
# (top-level key), eq. (5.10); otherwise epsilon-greedy. As algo=qrdqn else.
defaults:
  - qrdqn
  - _self_
_target_: ctrl_bench.agents.catalog.CTQRDQN  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
name: ctqrdqn
