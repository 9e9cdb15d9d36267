# QR-DQN (sb3-contrib), the CTQRDQN class with omega = 0 (ctrl_bench/agents/tutored.py);
# Discrete actions. Trained as A.1 trains DQN (env.dqn: a minibatch every step, constant
# epsilon, the target copied at each episode end); its own key: the number of quantiles.
_target_: ctrl_bench.agents.catalog.QRDQN  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
name: qrdqn
engine: gym            # no fast engine for QR-DQN: sb3-contrib trains it
policy: ${oc.select:env.dqn.policy,mlp}  # mlp, or cnn on pixels (car racing)
net_arch: ${env.dqn.net_arch}
learning_rate: ${env.dqn.learning_rate}
gamma: ${env.dqn.gamma}
epsilon: ${env.dqn.epsilon}         # epsilon^rl, constant (A.1)
buffer_size: ${env.dqn.buffer_size}
batch_size: ${env.dqn.batch_size}
learning_starts: 0                  # no warm-up of random actions: the thesis has none
snapshot_episode: ${env.dqn.snapshot_episode}
kwargs:
  policy_kwargs: {n_quantiles: 200}  # sb3-contrib's default
