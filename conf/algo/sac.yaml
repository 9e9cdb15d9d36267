# SAC (stable-baselines3), the CTSAC class with omega = 0 (ctrl_bench/agents/tutored.py); Box
# actions only. Hyperparameters: the env's env.sac block (rl-baselines3-zoo's tuned set where
# one exists), else stable-baselines3's defaults, the values after the commas below.
_target_: ctrl_bench.agents.catalog.SAC  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
name: sac
engine: gym            # no fast engine for SAC: stable-baselines3 trains it
policy: mlp
net_arch: ${oc.select:env.sac.net_arch,[256, 256]}
learning_rate: ${oc.select:env.sac.learning_rate,0.0003}
gamma: ${oc.select:env.sac.gamma,0.99}
buffer_size: ${oc.select:env.sac.buffer_size,1000000}
batch_size: ${oc.select:env.sac.batch_size,256}
learning_starts: ${oc.select:env.sac.learning_starts,100}  # SB3's warm-up of uniform random actions
snapshot_episode: ${oc.select:env.sac.snapshot_episode,${episodes}}  # greedy control metrics after this episode
kwargs:                # the SAC class's other arguments (add any with +algo.kwargs.NAME=VALUE)
  tau: ${oc.select:env.sac.tau,0.005}
  train_freq: ${oc.select:env.sac.train_freq,1}
  gradient_steps: ${oc.select:env.sac.gradient_steps,1}
  ent_coef: ${oc.select:env.sac.ent_coef,auto}
