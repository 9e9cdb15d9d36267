# No measures: every region open all year.
_target_: ctrl_bench.scenarios.epidemic.epidemic_open
name: open
