# The lunar lander (conf/env/lunar.yaml) with gymnasium's continuous throttles
# (LunarLanderContinuous: main, lateral in [-1, 1]) for SAC and TD3: the thesis's goal and
# control metrics; its tutor (5.17)-(5.19) mapped to the two throttles (conf/tutor/).
defaults:
  - lunar
  - _self_
name: lunar_continuous
continuous: true       # Box actions: LunarLander-v3 with continuous=True
engine: gym            # stable-baselines3's SAC / TD3
sac:                   # rl-baselines3-zoo hyperparams/sac.yml, LunarLanderContinuous (its lr is linear from 7.3e-4: kept constant here)
  net_arch: [400, 300]
  learning_rate: 0.00073
  gamma: 0.99
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  snapshot_episode: ${episodes}
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
td3:                   # rl-baselines3-zoo hyperparams/td3.yml, LunarLanderContinuous
  net_arch: [400, 300]
  learning_rate: 0.001
  gamma: 0.98
  buffer_size: 200000
  learning_starts: 10000
  action_noise: 0.1
  snapshot_episode: ${episodes}
  tau: 0.005
  train_freq: [1, episode]  # zoo: train at each episode's end, a gradient step per env step
  gradient_steps: -1
  policy_delay: 2
