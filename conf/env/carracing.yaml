# Car racing from pixels: gymnasium CarRacing-v3, 5 discrete actions (3.3.3, 5.4.4); deep agents
# only. Observation: the last 3 frames, each grey (luma) and cropped 96x96 -> 94x94 (A.1 gives
# 94x94x3 without saying how: our choice, README). Ends: N steps, off the playfield, 95% of tiles.
_target_: ctrl_bench.scenarios.carracing.CarRacingScenario  # the scenario class (ctrl_bench/scenarios/base.py)
name: carracing
engine: gym            # its CNN trains on stable-baselines3 (the fast deep engine batches MLPs only)
steps: 1000            # N (5.4.4)
lap_fraction: 0.95     # an episode ends once this fraction of the track's tiles is visited (3.3.3)
eval_tracks: 30        # control metric: the greedy policy on 30 fixed random tracks (5.4.4)
eval_seed: 1000000     # their seeds: eval_seed, eval_seed + 1, ...; the same for every algorithm
eval_steps: 1000       # step limit of an evaluation episode
checkpoint_every: 25   # save model, replay buffer, RNGs and records every 25 episodes (resume)
dqn:                   # Appendix A.1
  policy: cnn          # conv 6@7x7/3, conv 12@4x4/1, dense 216 (net_arch), linear head
  net_arch: [216]
  learning_rate: 0.001
  gamma: 0.9999
  epsilon: 0.1
  buffer_size: 5000
  batch_size: 64       # A.1: 64 samples at every step
  snapshot_episode: 250  # control metric of the greedy policy after 250 episodes (5.4.4)
