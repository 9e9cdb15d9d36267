# Ray through hydra-ray-launcher (pip install -e '.[ray]'): one remote task per job.
# address null starts a local Ray instance; "auto" joins the cluster this machine belongs to
# (`ray start --head` on it, or a node of it):
#   ctrl-bench run -m hydra/launcher=ray_cluster hydra.launcher.ray.init.address=auto ...
defaults:
  - ray
  - _self_
ray:
  init:
    address: null
    # null: Ray's own default. hydra-ray-launcher 1.2.2 sets 75 MB where the key is absent,
    # and Ray refuses any value when it joins an existing cluster (address=auto)
    object_store_memory: null
  remote:
    num_cpus: 1        # a job runs its sessions one after another (jobs=1 under a launcher)
