# The deep pendulum (conf/env/pendulum.yaml) with gymnasium's own continuous torque,
# Box([-2], [2]), for SAC and TD3 (algo=sac / ctsac / td3 / cttd3): the thesis's reward, x_0,
# goal and control metrics; its tutor u = -K x saturated to the torque limit (conf/tutor/).
defaults:
  - pendulum
  - _self_
name: pendulum_continuous
continuous: true       # Box actions: the torque itself, not an index into the 25 of 3.3.1
engine: gym            # stable-baselines3's SAC / TD3
sac:                   # rl-baselines3-zoo hyperparams/sac.yml, Pendulum-v1: lr 1e-3, else SB3's defaults
  learning_rate: 0.001
  snapshot_episode: ${episodes}   # control metrics of the final policy
td3:                   # rl-baselines3-zoo hyperparams/td3.yml, Pendulum
  net_arch: [400, 300]
  learning_rate: 0.001
  gamma: 0.98
  buffer_size: 200000
  learning_starts: 10000
  action_noise: 0.1    # zoo: noise_type normal, noise_std 0.1
  snapshot_episode: ${episodes}
  tau: 0.005
  train_freq: [1, episode]  # zoo: train at each episode's end, a gradient step per env step
  gradient_steps: -1
  policy_delay: 2
