# DQN (stable-baselines3), the CT-DQN class with omega = 0. Hyperparameters follow the env's
# Appendix A.1 block (env.dqn); each can be overridden here (algo.learning_rate=...).
_target_: ctrl_bench.agents.catalog.DQN  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
name: dqn
policy: ${oc.select:env.dqn.policy,mlp}  # mlp, or cnn on pixels (car racing)
net_arch: ${env.dqn.net_arch}
learning_rate: ${env.dqn.learning_rate}
gamma: ${env.dqn.gamma}
epsilon: ${env.dqn.epsilon}         # epsilon^rl, constant (A.1)
buffer_size: ${env.dqn.buffer_size}
batch_size: ${env.dqn.batch_size}
learning_starts: 0                  # no warm-up of random actions: the thesis has none
snapshot_episode: ${env.dqn.snapshot_episode}
