# The bang-bang feedback (6.11) on the national ICU ratio: all regions switch together.
_target_: ctrl_bench.scenarios.epidemic.epidemic_national
name: national
c_max: 0.20            # lock down at this ICU ratio (6.3)
c_min: 0.05            # reopen below it: the thesis's text (the authors' simulator uses 0.10)
min_days: 7            # a decision is kept more than 7 days before it may be reversed (the authors' simulator)
flux_factor: 0.3       # fluxes of a locked-down region multiplied by 0.3 (the authors' simulator; the text says "to 70%")
