# National lockdown (Figure 6.4): every region locked down all year, fluxes at their pre-lockdown level.
_target_: ctrl_bench.scenarios.epidemic.epidemic_lockdown
name: lockdown
