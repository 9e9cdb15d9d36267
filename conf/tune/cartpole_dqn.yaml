# DQN on gymnasium's CartPole-v1 (the baseline of cartpole_ctdqn.yaml, no tutor in the loop):
# the learning rate and epsilon^rl over the same ranges (docs/tuning.md), the env's settings
# those of conf/experiment/beyond_cartpole.yaml:
#   ctrl-bench tune --space conf/tune/cartpole_dqn.yaml --study cartpole_dqn --sessions 3 --trials 40 env=gym env.id=CartPole-v1 tutor=cartpole_lqr algo=dqn env.steps=500 env.goal_return=475.0 'env.error=[2]' env.settle_radius=0.05 episodes=150
#   ctrl-bench tune --best --study cartpole_dqn
algo.learning_rate: {type: float, low: 1.0e-5, high: 1.0e-2, log: true}
algo.epsilon: {type: float, low: 0.005, high: 0.2, log: true}
