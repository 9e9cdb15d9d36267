# CT-DQN (5.3): DQN whose exploration takes the tutor's action with probability omega (top-level
# key), eq. (5.10). Hyperparameters follow the env's Appendix A.1 block (env.dqn).
_target_: ctrl_bench.agents.catalog.CTDQN  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
name: ctdqn
policy: ${oc.select:env.dqn.policy,mlp}  # mlp, or cnn on pixels (car racing)
net_arch: ${env.dqn.net_arch}
learning_rate: ${env.dqn.learning_rate}
gamma: ${env.dqn.gamma}
epsilon: ${env.dqn.epsilon}         # epsilon^rl, constant (A.1)
buffer_size: ${env.dqn.buffer_size}
batch_size: ${env.dqn.batch_size}
learning_starts: 0                  # no warm-up of random actions: the thesis has none
snapshot_episode: ${env.dqn.snapshot_episode}
