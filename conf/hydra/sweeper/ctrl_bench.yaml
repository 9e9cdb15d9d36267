# Hydra's basic sweeper, its jobs' overrides (and so their folders' names) as typed:
# env.id=highway_env:highway-fast-v0, where the basic sweeper writes highway_env\:highway-fast-v0
# (hydra_plugins/ctrl_bench_sweeper). ctrl-bench run chooses it for every sweep; another
# sweeper is chosen as usual (hydra/sweeper=NAME).
_target_: hydra_plugins.ctrl_bench_sweeper.CtrlBenchSweeper
max_batch_size: null
params: null
