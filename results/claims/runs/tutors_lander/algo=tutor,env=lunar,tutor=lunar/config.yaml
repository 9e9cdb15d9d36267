env:
  _target_: ctrl_bench.scenarios.lunar.Lunar
  name: lunar
  goal_return: 200.0
  steps: 1000
  dqn:
    net_arch:
    - 128
    - 128
    learning_rate: 0.0001
    gamma: 0.99
    epsilon: 0.1
    buffer_size: 1000000
    batch_size: 64
    snapshot_episode: 500
algo:
  _target_: ctrl_bench.agents.catalog.TUTOR
  name: tutor
  alpha: 0.8
  gamma: 0.99
  epsilon: 0.0
  epsilon_c: 0.0
tutor:
  _target_: ctrl_bench.scenarios.lunar.LunarTutor
  name: lunar_state_feedback
  K:
  - - 470.0
    - 474.7
    - 0.0
    - 0.0
  - - 0.0
    - 0.0
    - 470.0
    - 474.7
  T: 0.02
  m: 10.0
omega: 0.01
sessions: 1
episodes: 100
steps: 1000
seed: 105
engine: fast
jobs: null
session: null
checkpoint_every: 0
fresh: false
out: /work/main/runs/claims/tutors_lander/algo=tutor,env=lunar,tutor=lunar
