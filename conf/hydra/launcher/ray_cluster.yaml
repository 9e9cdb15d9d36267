# Ray through hydra-ray-launcher (pip install -e '.[ray]'): one remote task per job.
# address null starts a local Ray instance; "auto" joins the cluster this machine belongs to.
#   ctrl-bench run -m hydra/launcher=ray_cluster hydra.launcher.ray.init.address=auto ...
defaults:
  - ray
  - _self_
ray:
  init:
    address: null
  remote:
    num_cpus: 1        # a job runs its sessions one after another (jobs=1 under a launcher)
