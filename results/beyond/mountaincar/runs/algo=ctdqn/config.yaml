env:
  _target_: ctrl_bench.scenarios.gym.GymScenario
  name: gym
  id: MountainCar-v0
  kwargs: {}
  steps: 200
  goal_return: -110.0
  grid: null
  error: null
  settle_radius: null
  dqn:
    net_arch:
    - 256
    - 256
    learning_rate: 0.004
    gamma: 0.98
    epsilon: 0.07
    buffer_size: 10000
    batch_size: 128
    snapshot_episode: 300
algo:
  name: ctdqn
  policy: mlp
  net_arch:
  - 256
  - 256
  learning_rate: 0.004
  gamma: 0.98
  epsilon: 0.07
  buffer_size: 10000
  batch_size: 128
  learning_starts: 0
  snapshot_episode: 300
tutor:
  _target_: ctrl_bench.tutors.mountaincar.EnergyPumpingTutor
  name: mountaincar_energy
  v_eps: 0.0
omega: 0.1
sessions: 5
episodes: 300
steps: 200
seed: 0
engine: gym
jobs: null
session: null
checkpoint_every: 0
fresh: false
out: /work/main/runs/beyond/mountaincar/algo=ctdqn
