env:
  _target_: ctrl_bench.scenarios.pendulum.Pendulum
  name: pendulum
  reward: gym
  prize: 5.0
  prize_radius: 0.05
  goal_radius: 0.6
  goal_window: 200
  x0:
  - 3.141592653589793
  - 0.0
  x_max: 8.593
  x0_random: false
  prize_norm: angle
  discretisation: nearest
  steps: 400
  dqn:
    net_arch:
    - 128
    - 64
    learning_rate: 0.001
    gamma: 0.99
    epsilon: 0.02
    buffer_size: 1000000
    batch_size: 64
    snapshot_episode: 50
algo:
  name: pctql
  alpha: 0.5
  gamma: 0.95
  epsilon: 0.01
  epsilon_c: 0.01
tutor:
  _target_: ctrl_bench.scenarios.pendulum.PolePlacementTutor
  name: pole_placement
  K:
  - 5.83
  - 1.83
omega: 0.001
sessions: 10
episodes: 10000
steps: 400
seed: 3
engine: fast
jobs: null
session: null
checkpoint_every: 0
fresh: false
out: /work/main/runs/calibration/table5_2/algo.alpha=0.5,algo.epsilon=0.01,algo.epsilon_c=0.01,algo.gamma=0.95,env.discretisation=nearest,env.goal_window=200,env.prize_norm=angle,env.x0_random=False,row=pctql_0.001
