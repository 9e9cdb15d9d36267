env:
  name: carracing
  steps: 1000
  lap_fraction: 0.95
  eval_tracks: 30
  eval_seed: 1000000
  eval_steps: 1000
  checkpoint_every: 25
  dqn:
    policy: cnn
    net_arch:
    - 216
    learning_rate: 0.001
    gamma: 0.9999
    epsilon: 0.1
    buffer_size: 5000
    batch_size: 64
    snapshot_episode: 250
algo:
  name: ctdqn
  policy: cnn
  net_arch:
  - 216
  learning_rate: 0.001
  gamma: 0.9999
  epsilon: 0.1
  buffer_size: 5000
  batch_size: 64
  learning_starts: 0
  snapshot_episode: 250
tutor:
  name: road_follower
  K: null
  l_p: 10.0
  dy: 2.0
  acc_speed: 0.4
  acc_angle: 15.0
  brk_angle: 50.0
  brk_speed: 0.2
  creep_speed: 0.08
  max_speed_bar: 5.0
  edge_threshold: 0.1
  road_grey:
  - 80.0
  - 135.0
omega: 0.05
sessions: 2
episodes: 500
steps: 1000
seed: 0
engine: gym
jobs: null
session: 0
checkpoint_every: 5
fresh: false
out: /work/main/runs/deep/table5_9/row=ctdqn_0.05,session=0
