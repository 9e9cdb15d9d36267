# The network model of Italy (thesis Chapter 6, 6.7-6.10, A.2): a Monte Carlo of years under a
# control, algo=tutor with tutor=epidemic_regional | epidemic_national | epidemic_lockdown |
# epidemic_open; the samples are split among the S sessions (run in parallel, resumable).
_target_: ctrl_bench.scenarios.epidemic.Epidemic  # the scenario class (ctrl_bench/scenarios/base.py)
name: epidemic
days: 365              # one year from 3 May 2020, one step a day (6.3)
steps: ${.days}        # N = days
params: identified     # ours: the authors' identified set; thesis = Table 6.1 as printed (its ICUs overflow, README)
samples: 10000         # Monte Carlo samples (A.2)
spread: 0.2            # alpha, psi, kappa_H, kappa_Q, eta_Q, eta_H, I0 within +-20% of nominal (A.2); 0: nominal only
cost_terms: 1          # ours: the daily lockdown cost only (2 adds the authors' second term; README)
