# The bang-bang feedback (6.11) on each region's ICU ratio 0.1 H_i / T_i^H.
_target_: ctrl_bench.scenarios.epidemic.epidemic_regional
name: regional
c_max: 0.20            # lock down at this ICU ratio (6.3)
c_min: 0.05            # reopen below it: the thesis's text (the authors' simulator uses 0.10)
min_days: 7            # a decision is kept more than 7 days before it may be reversed (the authors' simulator)
flux_factor: 0.3       # fluxes of a locked-down region multiplied by 0.3 (the authors' simulator; the text says "to 70%")
