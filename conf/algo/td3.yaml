# TD3 (stable-baselines3), the CTTD3 class with omega = 0 (ctrl_bench/agents/tutored.py); Box
# actions only. Hyperparameters: the env's env.td3 block (rl-baselines3-zoo's tuned set where
# one exists), else stable-baselines3's defaults, the values after the commas below.
_target_: ctrl_bench.agents.catalog.TD3  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
name: td3
engine: gym            # no fast engine for TD3: stable-baselines3 trains it
policy: mlp
net_arch: ${oc.select:env.td3.net_arch,[400, 300]}
learning_rate: ${oc.select:env.td3.learning_rate,0.001}
gamma: ${oc.select:env.td3.gamma,0.99}
buffer_size: ${oc.select:env.td3.buffer_size,1000000}
batch_size: ${oc.select:env.td3.batch_size,256}
learning_starts: ${oc.select:env.td3.learning_starts,100}  # SB3's warm-up of uniform random actions
snapshot_episode: ${oc.select:env.td3.snapshot_episode,${episodes}}  # greedy control metrics after this episode
action_noise: ${oc.select:env.td3.action_noise,0.1}  # std of the Gaussian exploration noise, as a fraction of the action range's half-width; ours where the env has none (SB3: none; zoo and the TD3 paper: 0.1)
kwargs:                # the TD3 class's other arguments (add any with +algo.kwargs.NAME=VALUE)
  tau: ${oc.select:env.td3.tau,0.005}
  train_freq: ${oc.select:env.td3.train_freq,1}
  gradient_steps: ${oc.select:env.td3.gradient_steps,1}
  policy_delay: ${oc.select:env.td3.policy_delay,2}
  target_policy_noise: ${oc.select:env.td3.target_policy_noise,0.2}
  target_noise_clip: ${oc.select:env.td3.target_noise_clip,0.5}
