# ctrl-bench: the primary config. Every key here can be set on the command line:
#   ctrl-bench run env=pendulum algo=ctql omega=0.01 sessions=4 episodes=500 out=runs/demo
defaults:
  - env: pendulum
  - algo: ql
  - tutor: ${env}          # each env has its own tutor; override with tutor=NAME
  - tutor_use: null        # how the tutor is used: null = the thesis's coin (ctrl); decay, jsrl, budget, prefill (conf/tutor_use/)
  - _self_
  - optional experiment: null
  - optional row: null     # one row of a thesis table (algo + omega), see conf/row/
  - override hydra/launcher: local   # multiruns: joblib, one job per core (conf/hydra/launcher/)
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

omega: 0.01        # pCTQL: probability of the tutor's action g(x), eq. (5.10); unused by the other algos
sessions: 2        # S: independent sessions, each with its own seed and a fresh Q-table
episodes: 200      # E: episodes per session
steps: ${env.steps}  # N: steps per episode (the env's default)
seed: 0            # root seed; session seeds are spawned from it
engine: ${oc.select:algo.engine,${oc.select:env.engine,fast}}  # fast: compiled numba loop (tabular), sessions in lockstep (DQN / CT-DQN) | gym: gymnasium's env in a Python loop (tabular), stable-baselines3 (deep); an algo (sac, td3, qrdqn: gym) or an env may name its own default
jobs: null         # session processes in parallel; null = one per core (1 under a parallel launcher)
session: null      # run only this session index of the S (same seed as in the full run); null = all
checkpoint_every: ${oc.select:env.checkpoint_every,0}  # deep agents: save the session every this many episodes, resume from it (0: off)
fresh: false       # true: discard what the run directory holds; false: resume it (same config only)
save_model: true   # keep each session's trained agent in sessions/ (agent_NNNN.zip: stable-baselines3's; .npz: a Q-table); ctrl-bench eval reads them
log: null          # tensorboard: TensorBoard logs in tensorboard/ (per episode, and stable-baselines3's logger on engine=gym); pip install 'ctrl-bench[tb]'
out: runs/${now:%Y-%m-%d_%H-%M-%S}   # run directory (the sweep root under -m)

hydra:
  run:
    dir: ${out}
  sweep:
    dir: ${out}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        # keys left out of folder names: a swept one among experiment ... engine names the
        # folders all the same (ctrl-bench adds it back); out ... checkpoint_every cannot change
        # records, so a sweep over them is refused and a rerun with another value resumes
        exclude_keys: [out, experiment, sessions, episodes, steps, seed, engine, jobs, fresh,
          checkpoint_every, save_model, log]
  output_subdir: null  # no .hydra/: config.yaml and run.json, written under the lock, are the record
