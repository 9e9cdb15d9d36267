# The declared calibration of the tabular pendulum (results/tabular/calibration/PROTOCOL.md):
#   ctrl-bench calibrate run --grid conf/calibration/pendulum_ql.yaml --out screening.csv
# Every point of the product of `learning` x `structural` runs QL on both rewards.
base:                        # the Hydra overrides of the QL rows, one list per reward
  prize: [experiment=table5_1, row=ql]   # Tables 5.1 and 5.3: reward (3.8)
  gym: [experiment=table5_2, row=ql]     # Tables 5.2 and 5.4: reward (3.9)
tie: {algo.epsilon_c: algo.epsilon}      # epsilon^c = epsilon^rl (only tutored rows read it)
learning:                    # free parameters, shared by both rewards
  algo.alpha: [0.1, 0.2, 0.5, 0.8]
  algo.gamma: [0.95, 0.99]
  algo.epsilon: [0.01, 0.02, 0.05]
structural:                  # the thesis's open structural choices; first value: today's default
  env.x0_random: [false, true]
  env.prize_norm: [state, angle]
  env.discretisation: [nearest, interval]
  env.goal_window: [100, 50, 200, 400]
targets:                     # the thesis's QL rows: [reward, metric, mean, std], its S = 10
  - [prize, E_t, 2726, 742]
  - [prize, J_avg, 1110, 39]
  - [prize, J_avg_t, 1332, 45]
  - [gym, E_t, 3207, 767]
  - [gym, J_avg, -1045, 18]
  - [gym, J_avg_t, -734, 25]
  - [prize, k_s, 112, 20]
  - [gym, k_s, 137, 78]
thesis_sessions: 10
missing_penalty: 4.0         # per (target, session) without a value: a 2-sigma miss
absent_penalty: 100.0        # a target no session has
title: Calibration of the QL rows (Tables 5.1-5.4)  # the table's heading
labels: {prize: "3.8", gym: "3.9"}   # each reward's columns: its equation's number
reproduced_loss: 15.51       # chi^2 with 8 degrees of freedom, 95%: "reproduced" needs L <= this and every |z| <= 2
