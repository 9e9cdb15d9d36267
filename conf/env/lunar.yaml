# Lunar lander: gymnasium LunarLander-v3, 4 discrete actions (3.3.2, 5.4.3); deep agents only.
_target_: ctrl_bench.scenarios.lunar.Lunar  # the scenario class (ctrl_bench/scenarios/base.py)
name: lunar
goal_return: 200.0     # goal condition: episode return >= 200 (3.3.2)
steps: 1000            # N (5.4.3)
dqn:                   # Appendix A.1
  net_arch: [128, 128]
  learning_rate: 0.0001
  gamma: 0.99
  epsilon: 0.1
  buffer_size: 1000000
  batch_size: 64       # A.1: 64 samples at every step
  snapshot_episode: 500  # control metrics of the greedy policy after 500 episodes (5.4.3)
