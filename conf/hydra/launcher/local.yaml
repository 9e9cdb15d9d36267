# Local parallel multiruns (the default launcher): hydra-joblib-launcher, one job per core.
# Each job then runs its sessions one after another in its own process (jobs=null -> 1).
defaults:
  - joblib
  - _self_
n_jobs: -1           # all cores
