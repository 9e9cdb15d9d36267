# CT-DQN on gymnasium's CartPole-v1 with the LQR tutor (conf/tutor/cartpole_lqr.yaml): the
# tutor's probability omega, the learning rate and epsilon^rl (docs/tuning.md). The env's
# settings are those of the beyond-the-thesis study (conf/experiment/beyond_cartpole.yaml):
#   ctrl-bench tune --space conf/tune/cartpole_ctdqn.yaml --study cartpole_ctdqn --sessions 3 --trials 40 env=gym env.id=CartPole-v1 tutor=cartpole_lqr algo=ctdqn env.steps=500 env.goal_return=475.0 'env.error=[2]' env.settle_radius=0.05 episodes=150
#   ctrl-bench tune --best --study cartpole_ctdqn
# Each key maps to a distribution: float or int (low, high; log: true samples log-uniformly;
# step: a grid), or categorical (choices).
omega: {type: float, low: 0.005, high: 0.5, log: true}
algo.learning_rate: {type: float, low: 1.0e-5, high: 1.0e-2, log: true}
algo.epsilon: {type: float, low: 0.005, high: 0.2, log: true}
