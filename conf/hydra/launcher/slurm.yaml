# SLURM through hydra-submitit-launcher: one array task per job (per session with -m session=...).
#   ctrl-bench run -m hydra/launcher=slurm hydra.launcher.partition=cpu experiment=table5_1 ...
defaults:
  - submitit_slurm
  - _self_
timeout_min: 60        # per job; a full-scale tabular session takes seconds, a deep one hours
cpus_per_task: 1       # a job runs its sessions one after another (jobs=1 under a launcher)
mem_gb: 4
array_parallelism: 256
