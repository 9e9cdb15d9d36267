env:
  _target_: ctrl_bench.scenarios.epidemic.Epidemic
  name: epidemic
  days: 365
  steps: 365
  params: identified
  samples: 10000
  spread: 0.2
  cost_terms: 1
algo:
  _target_: ctrl_bench.agents.catalog.TUTOR
  name: tutor
  alpha: 0.8
  gamma: 0.99
  epsilon: 0.0
  epsilon_c: 0.0
tutor:
  _target_: ctrl_bench.scenarios.epidemic.epidemic_national
  name: national
  c_max: 0.2
  c_min: 0.1
  min_days: 7
  flux_factor: 0.3
omega: 0.01
sessions: 2
episodes: 1
steps: 365
seed: 108
engine: fast
jobs: null
session: null
checkpoint_every: 0
fresh: false
out: /work/main/runs/claims/epidemic/identified_cmin0.1/intermittent/env.params=identified,tutor.c_min=0.1,tutor=epidemic_national
