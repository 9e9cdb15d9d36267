# Any gymnasium env with a Discrete action space (ctrl_bench/scenarios/gym.py), e.g.
#   ctrl-bench run env=gym env.id=CartPole-v1 algo=ctdqn tutor=cartpole_lqr omega=0.1
_target_: ctrl_bench.scenarios.gym.GymScenario  # the scenario class (ctrl_bench/scenarios/base.py)
name: gym
id: CartPole-v1        # any registered id; module:Name-v0 imports module (on PYTHONPATH) first
kwargs: {}             # keyword arguments of gymnasium.make (add some with +env.kwargs.KEY=VALUE)
steps: null            # N; null: the env's own step limit (CartPole-v1: 500)
goal_return: null      # the goal condition of an episode: a return of at least this; null: none
grid: null             # tabular agents on a Box observation: one [low, high, n] per dimension
error: null            # observation indices whose norm is the distance from the goal state (k_s, e_s)
settle_radius: null    # the band around the goal state that the settling step k_s waits for
dqn:                   # deep agents: stable-baselines3's DQN defaults where the thesis's A.1 has none
  net_arch: [64, 64]
  learning_rate: 0.0001
  gamma: 0.99
  epsilon: 0.05        # epsilon^rl, constant (as in A.1)
  buffer_size: 100000
  batch_size: 64
  snapshot_episode: ${episodes}  # control metrics of the final policy
