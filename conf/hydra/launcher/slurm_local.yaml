# submitit's local executor: the SLURM path (one subprocess per job) tried on one machine.
#   ctrl-bench run -m hydra/launcher=slurm_local algo=ql,ctql
defaults:
  - submitit_local
  - _self_
timeout_min: 60
cpus_per_task: 1
