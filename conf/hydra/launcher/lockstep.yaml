# A sweep's jobs in this process, the fast deep engine's sessions of all of them (the rows of a
# table) trained in shared stacks, one process per stack (hydra_plugins/ctrl_bench_lockstep).
#   ctrl-bench run experiment=table5_7 hydra/launcher=lockstep out=runs/table5_7_fast
_target_: hydra_plugins.ctrl_bench_lockstep.LockstepLauncher
workers: null        # stacks, one process each; null: one per usable core
