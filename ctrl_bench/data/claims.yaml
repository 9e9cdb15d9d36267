# The claims ledger's definitions (results/claims/RULES.md, sections 1-4 and 6), as data, for
# ctrl-bench table claims (ctrl_bench/studies/claims_studies.py). Written from RULES.md by
# hand; nothing reads RULES.md at run time. The claims are in our words, never the thesis's.
#
# datasets: where each study's runs are, per read, relative to --runs (the results folder):
#   thesis:   the committed runs read at the thesis's S (RULES.md section 6); null: none
#   settling: the new runs (results/claims/runs/<study>) with what section 5 admits (seed, S,
#             E, N, engine; episodes may be given per row); not_run: the study is not run
#   power:    the committed folders whose sessions give the power model's stds (RULES.md 4.1;
#             default: the thesis folder)
#   thesis_S: the sessions the thesis ran (its figure captions and tables)
# rows: a row is the runs whose config has every dotted key of its match (omega compared as a
#   number); the runs of a row under a folder are pooled.
# claims: each claim's sub-claims and tests; a test's kind is one of RULES.md 2.2's codes:
#   D (difference of means, Welch's interval decides), L (log-rank on E_t censored at E),
#   E (equivalence within +-margin), NI (non-inferiority above -margin), R (ratio of means in
#   a band, bootstrap interval), P (share against 1/2, Clopper-Pearson), U (no session breaks
#   the conditions), O (one-sample t interval against a bound), MC (D on Monte Carlo samples).
#   side: the sign of a - b (D, L: "<" is "a sooner", MC) or the side of 1/2 (P) or of the
#   bound (O) the thesis asserts. thesis: the printed table cells giving the thesis's
#   difference and stds (power); thesis_diff: a fixed difference where none is printed.

rules_commit: 74f4ce9    # RULES.md's first commit (section 5)
rules_date: "2026-12-21T21:09:02+00:00"

datasets:
  table5_1:
    title: Tables 5.1/5.3, reward (3.8)
    thesis: tabular/runs/table5_1
    thesis_S: "10"
    settling: {folder: claims/runs/table5_1, S: 60, seed: 101, episodes: 10000, steps: 400, engine: fast}
  table5_2:
    title: Tables 5.2/5.4, reward (3.9)
    thesis: tabular/runs/table5_2
    thesis_S: "10"
    settling: {folder: claims/runs/table5_2, S: 60, seed: 102, episodes: 10000, steps: 400, engine: fast}
  mpql:
    title: mpQL, Figures 4.1-4.2
    thesis: mpql/run
    thesis_S: 10 (captions; the text also says 5)
    settling: {folder: claims/runs/mpql, S: 36, seed: 103, episodes: 1000, steps: 1500, engine: fast}
  tutors_pendulum:
    title: the pendulum's tutor alone and random, E = 100
    thesis: null
    thesis_S: not stated
    settling: {folder: claims/runs/tutors_pendulum, S: 36, seed: 107, episodes: 100, steps: 400, engine: fast}
  table5_5:
    title: Tables 5.5/5.6, deep pendulum, fast engine
    thesis: deep/fast/runs/table5_5
    thesis_S: "3"
    settling: {folder: claims/runs/table5_5, S: 250, seed: 104, episodes: 100, steps: 400, engine: fast}
    power: [deep/fast/runs/table5_5, deep/runs/table5_5, deep/engine_check]
  table5_7:
    title: Tables 5.7/5.8, lander, fast engine
    thesis: deep/fast/runs/table5_7
    thesis_S: "3"
    settling: {folder: claims/runs/table5_7, S: 55, seed: 105, episodes: 1000, steps: 1000, engine: fast}
    power: [deep/fast/runs/table5_7, deep/runs/table5_7]
  table5_7_gym:
    title: Tables 5.7/5.8, lander, reference engine (the cross-check)
    thesis: deep/runs/table5_7
    thesis_S: "3"
    settling: {folder: claims/runs/table5_7_gym, S: 10, seed: 105, episodes: 1000, steps: 1000, engine: gym}
    power: [deep/fast/runs/table5_7, deep/runs/table5_7]
  tutor_quality:
    title: the tutor ladder, CT-DQN (ω = 0.05) on the lander
    thesis: beyond/tutor_quality/runs/ctdqn
    thesis_S: none (the thesis ran no ladder)
    settling: {folder: claims/runs/tutor_quality, S: 10, seed: 105, episodes: 1000, steps: 1000, engine: fast}
  tutors_lander:
    title: the four lander tutors alone, 100 episodes
    thesis: beyond/tutor_quality/runs/alone
    thesis_S: not stated
    settling: {folder: claims/runs/tutors_lander, S: 1, seed: 105, episodes: 100, steps: 1000, engine: fast}
  herding:
    title: herding, the tutor alone, QL (E = 5000), CTQL (E = 200)
    thesis: herding/runs
    thesis_S: not stated
    settling:
      folder: claims/runs/herding
      S: 20
      seed: 106
      episodes: {herd_tutor: 5, herd_ql: 5000, herd_ctql: 200}
      steps: 2000
      engine: fast
  epidemic:
    title: Table 6.2, identified parameters, C_min = 0.05
    thesis: epidemic/runs/identified_cmin0.05
    thesis_S: Monte Carlo (mean ± std)
    settling: {folder: claims/runs/epidemic/identified_cmin0.05, seed: 108, samples: 10000}
  car:
    title: Tables 5.9/5.10, car racing
    thesis: deep/runs/table5_9
    thesis_S: "2"
    settling:
      not_run: "not run: S = 2 stays (RULES.md 4.2, a session is 12 CPU-hours)"
      command: "ctrl-bench run -m experiment=table5_9 sessions=43 seed=109 session=$(seq -s, 0 42) row=dqn,ctdqn_0.05 out=runs/claims/table5_9"
      where: "86 jobs of about 12 CPU-hours: about 13 hours on a machine with 86 free cores; on a GPU machine the same command still trains on the CPU (the reference engine pins torch to it, ctrl_bench/run/engines/sb3.py), so a GPU buys nothing until that is made configurable"

rows:
  ql: {label: QL, match: {algo.name: ql}}
  ctql: {label: CTQL, match: {algo.name: ctql}}
  pctql_0.001: {label: pCTQL (ω = 0.001), match: {algo.name: pctql, omega: 0.001}}
  pctql_0.005: {label: pCTQL (ω = 0.005), match: {algo.name: pctql, omega: 0.005}}
  pctql_0.01: {label: pCTQL (ω = 0.01), match: {algo.name: pctql, omega: 0.01}}
  pctql_0.05: {label: pCTQL (ω = 0.05), match: {algo.name: pctql, omega: 0.05}}
  pctql_0.1: {label: pCTQL (ω = 0.1), match: {algo.name: pctql, omega: 0.1}}
  dqn: {label: DQN, match: {algo.name: dqn}}
  ctdqn_0.01: {label: CT-DQN (ω = 0.01), match: {algo.name: ctdqn, omega: 0.01}}
  ctdqn_0.05: {label: CT-DQN (ω = 0.05), match: {algo.name: ctdqn, omega: 0.05}}
  ctdqn_0.1: {label: CT-DQN (ω = 0.1), match: {algo.name: ctdqn, omega: 0.1}}
  mpql: {label: mpQL, match: {algo.name: mpql}}
  pend_tutor: {label: the pendulum's tutor alone, match: {algo.name: tutor}}
  lander_tutor: {label: "the lander's tutor (5.17)-(5.19) alone", match: {tutor.name: lunar_state_feedback}}
  lander_heuristic: {label: gymnasium's heuristic alone, match: {tutor.name: lunar_heuristic}}
  lander_vy_0.5: {label: K_y × 0.5 alone, match: {tutor.name: lunar_vertical_0.5}}
  lander_vy_0.25: {label: K_y × 0.25 alone, match: {tutor.name: lunar_vertical_0.25}}
  ladder_heuristic: {label: "CT-DQN, heuristic tutor", match: {algo.name: ctdqn, tutor.name: lunar_heuristic}}
  ladder_vy_0.5: {label: "CT-DQN, K_y × 0.5 tutor", match: {algo.name: ctdqn, tutor.name: lunar_vertical_0.5}}
  ladder_vy_0.25: {label: "CT-DQN, K_y × 0.25 tutor", match: {algo.name: ctdqn, tutor.name: lunar_vertical_0.25}}
  herd_tutor: {label: the herding tutor alone, match: {algo.name: tutor}}
  herd_ql: {label: QL (E = 5000), match: {algo.name: ql}}
  herd_ctql: {label: CTQL (E = 200), match: {algo.name: ctql}}
  regional: {label: regional, match: {tutor.name: regional}}
  national: {label: national, match: {tutor.name: national}}
  lockdown: {label: lockdown, match: {tutor.name: lockdown}}

# C25: the CT-DQN rows of the tutors, ranked by their tutor's mean return alone (C11b's runs)
ladder:
  - {alone: [tutors_lander, lander_tutor], tutored: [table5_7, ctdqn_0.05]}
  - {alone: [tutors_lander, lander_heuristic], tutored: [tutor_quality, ladder_heuristic]}
  - {alone: [tutors_lander, lander_vy_0.5], tutored: [tutor_quality, ladder_vy_0.5]}
  - {alone: [tutors_lander, lander_vy_0.25], tutored: [tutor_quality, ladder_vy_0.25]}

# RULES.md section 6: the reference engine's verdicts beside the fast engine's, for these tests
crosscheck: {data: table5_7_gym, tests: [C14b, C15, C16, C17b, C19a, C19c, C19f]}

claims:
  - id: C01
    source: Fig. 4.1, §4.3.1
    claim: mpQL switches its own exploration off by the end of training, in every session
    thesis: its Figure 4.1 shows the share of exploratory steps falling to zero before training ends
    subs:
      - id: C01
        tests:
          - {kind: U, data: mpql, a: mpql, what: "exploratory share of episode E = 0", all: [[explore_last, "==", 0]]}
  - id: C02
    source: Fig. 4.2, §4.3.1
    claim: every controller mpQL trains meets its requirement (in ‖x - x*‖ < 0.6 from before step 500 to N)
    thesis: its Figure 4.2 shows every trained greedy trajectory entering the ball around the goal in time and staying there
    subs:
      - id: C02
        tests:
          - {kind: U, data: mpql, a: mpql, what: "k_stay < 500 and e_s after it < 0.6", all: [[k_stay, "<", 500], [e_s_stay, "<", 0.6]]}
  - id: C03
    source: Table 5.1, §5.4.2
    claim: with reward (3.8) tutoring brings the goal streak sooner
    thesis: "its text calls CTQL and pCTQL (ω = 0.05) faster than QL (E_t 2028 and 1907 against 2726), though the table marks no E_t cell significant"
    subs:
      - id: C03a
        tests:
          - {kind: L, data: table5_1, a: ctql, b: ql, metric: E_t, side: "<", thesis: {table: "5.1", a: [CTQL], b: [QL], metric: E_t}}
      - id: C03b
        tests:
          - {kind: L, data: table5_1, a: pctql_0.05, b: ql, metric: E_t, side: "<", thesis: {table: "5.1", a: [pCTQL, 0.05], b: [QL], metric: E_t}}
  - id: C04
    source: Table 5.1, Fig. 5.6, §5.4.2
    claim: with reward (3.8) the tutored learners collect more return during training
    thesis: "CTQL and pCTQL (ω = 0.01) print a higher J_avg than QL (1195 and 1164 against 1110; only the latter marked significant), and their curves of Figure 5.6 rise above QL's"
    subs:
      - id: C04a
        tests:
          - {kind: D, data: table5_1, a: ctql, b: ql, metric: J_avg, side: ">", thesis: {table: "5.1", a: [CTQL], b: [QL], metric: J_avg}}
      - id: C04b
        tests:
          - {kind: D, data: table5_1, a: pctql_0.01, b: ql, metric: J_avg, side: ">", thesis: {table: "5.1", a: [pCTQL, 0.01], b: [QL], metric: J_avg}}
  - id: C05
    source: Table 5.1, §5.4.2
    claim: pCTQL's fixed tutor probability costs return as ω grows (reward 3.8)
    thesis: "J_avg and J_avg,t fall from ω = 0.001 (1157, 1358) to ω = 0.1 (992, 1152), the larger ω's cells marked significant"
    subs:
      - id: C05a
        tests:
          - {kind: D, data: table5_1, a: pctql_0.1, b: pctql_0.001, metric: J_avg, side: "<", thesis: {table: "5.1", a: [pCTQL, 0.1], b: [pCTQL, 0.001], metric: J_avg}}
      - id: C05b
        tests:
          - {kind: D, data: table5_1, a: pctql_0.1, b: pctql_0.001, metric: J_avg_t, side: "<", thesis: {table: "5.1", a: [pCTQL, 0.1], b: [pCTQL, 0.001], metric: J_avg_t}}
  - id: C06
    source: Fig. 5.7, §5.4.2
    claim: CTQL stops calling its tutor as learning proceeds (reward 3.8)
    thesis: its Figure 5.7 shows CTQL's share of tutor steps falling to zero during training
    subs:
      - id: C06
        tests:
          - {kind: U, data: table5_1, a: ctql, what: "mean tutor share of the last E/10 episodes < 0.001", all: [[tutor_late, "<", 0.001]]}
  - id: C07
    source: Table 5.2, §5.4.2
    claim: with reward (3.9) pCTQL (ω = 0.01) reaches the goal streak about as fast as QL
    thesis: "with this reward the tutor does not speed the goal streak up: E_t 3684 against QL's 3207, not marked significant"
    subs:
      - id: C07
        tests:
          - {kind: E, data: table5_2, a: pctql_0.01, b: ql, metric: E_t_c, times: E_t, margin: 394}
  - id: C08
    source: Table 5.2, §5.4.2, Conclusions
    claim: with reward (3.9) pCTQL collects more return than QL
    thesis: "every ω prints a J_avg above QL's (-1035 to -1009 against -1045) and ω = 0.01 a higher J_avg,t (-692 against -734); no cell is marked significant"
    subs:
      - id: C08a
        tests:
          - {kind: D, data: table5_2, a: pctql_0.01, b: ql, metric: J_avg, side: ">", thesis: {table: "5.2", a: [pCTQL, 0.01], b: [QL], metric: J_avg}}
      - id: C08b
        tests:
          - {kind: D, data: table5_2, a: pctql_0.01, b: ql, metric: J_avg_t, side: ">", thesis: {table: "5.2", a: [pCTQL, 0.01], b: [QL], metric: J_avg_t}}
      - id: C08c
        tests:
          - {kind: D, data: table5_2, a: pctql_0.001, b: ql, metric: J_avg, side: ">", thesis: {table: "5.2", a: [pCTQL, 0.001], b: [QL], metric: J_avg}}
      - id: C08d
        tests:
          - {kind: D, data: table5_2, a: pctql_0.005, b: ql, metric: J_avg, side: ">", thesis: {table: "5.2", a: [pCTQL, 0.005], b: [QL], metric: J_avg}}
      - id: C08e
        tests:
          - {kind: D, data: table5_2, a: pctql_0.05, b: ql, metric: J_avg, side: ">", thesis: {table: "5.2", a: [pCTQL, 0.05], b: [QL], metric: J_avg}}
      - id: C08f
        tests:
          - {kind: D, data: table5_2, a: pctql_0.1, b: ql, metric: J_avg, side: ">", thesis: {table: "5.2", a: [pCTQL, 0.1], b: [QL], metric: J_avg}}
  - id: C09
    source: Tables 5.3-5.4, §5.4.2
    claim: tutoring leaves the learnt controller's settling time unchanged
    thesis: Tables 5.3 and 5.4 mark no k_s difference between the rows significant
    subs:
      - {id: C09a, tests: [{kind: E, data: table5_1, a: ctql, b: ql, metric: k_s_c, times: k_s, margin: 51.3}]}
      - {id: C09b, tests: [{kind: E, data: table5_1, a: pctql_0.001, b: ql, metric: k_s_c, times: k_s, margin: 51.3}]}
      - {id: C09c, tests: [{kind: E, data: table5_1, a: pctql_0.005, b: ql, metric: k_s_c, times: k_s, margin: 51.3}]}
      - {id: C09d, tests: [{kind: E, data: table5_1, a: pctql_0.01, b: ql, metric: k_s_c, times: k_s, margin: 51.3}]}
      - {id: C09e, tests: [{kind: E, data: table5_1, a: pctql_0.05, b: ql, metric: k_s_c, times: k_s, margin: 51.3}]}
      - {id: C09f, tests: [{kind: E, data: table5_1, a: pctql_0.1, b: ql, metric: k_s_c, times: k_s, margin: 51.3}]}
      - {id: C09g, tests: [{kind: E, data: table5_2, a: pctql_0.001, b: ql, metric: k_s_c, times: k_s, margin: 25.1}]}
      - {id: C09h, tests: [{kind: E, data: table5_2, a: pctql_0.005, b: ql, metric: k_s_c, times: k_s, margin: 25.1}]}
      - {id: C09i, tests: [{kind: E, data: table5_2, a: pctql_0.01, b: ql, metric: k_s_c, times: k_s, margin: 25.1}]}
      - {id: C09j, tests: [{kind: E, data: table5_2, a: pctql_0.05, b: ql, metric: k_s_c, times: k_s, margin: 25.1}]}
      - {id: C09k, tests: [{kind: E, data: table5_2, a: pctql_0.1, b: ql, metric: k_s_c, times: k_s, margin: 25.1}]}
  - id: C10
    source: Tables 5.3-5.4, §5.4.2, Conclusions
    claim: one tutored row ends with the smallest steady-state error (CTQL with reward 3.8, pCTQL (ω = 0.01) with 3.9)
    thesis: "CTQL prints the lowest e_s/x_max of Table 5.3 (1.5% against 1.9-3.8%) and pCTQL (ω = 0.01) that of Table 5.4 (0.8% against 0.9-1.5%)"
    subs:
      - id: C10a
        tests:
          - {kind: D, data: table5_1, a: ctql, b: ql, metric: e_s_over_xmax, side: "<", power_sd: thesis, thesis: {table: "5.3", a: [CTQL], b: [QL], metric: e_s_over_xmax}}
          - {kind: D, data: table5_1, a: ctql, b: pctql_0.001, metric: e_s_over_xmax, side: "<", power_sd: thesis, thesis: {table: "5.3", a: [CTQL], b: [pCTQL, 0.001], metric: e_s_over_xmax}}
          - {kind: D, data: table5_1, a: ctql, b: pctql_0.005, metric: e_s_over_xmax, side: "<", power_sd: thesis, thesis: {table: "5.3", a: [CTQL], b: [pCTQL, 0.005], metric: e_s_over_xmax}}
          - {kind: D, data: table5_1, a: ctql, b: pctql_0.01, metric: e_s_over_xmax, side: "<", power_sd: thesis, thesis: {table: "5.3", a: [CTQL], b: [pCTQL, 0.01], metric: e_s_over_xmax}}
          - {kind: D, data: table5_1, a: ctql, b: pctql_0.05, metric: e_s_over_xmax, side: "<", power_sd: thesis, thesis: {table: "5.3", a: [CTQL], b: [pCTQL, 0.05], metric: e_s_over_xmax}}
          - {kind: D, data: table5_1, a: ctql, b: pctql_0.1, metric: e_s_over_xmax, side: "<", power_sd: thesis, thesis: {table: "5.3", a: [CTQL], b: [pCTQL, 0.1], metric: e_s_over_xmax}}
      - id: C10b
        tests:
          - {kind: D, data: table5_2, a: pctql_0.01, b: ql, metric: e_s_over_xmax, side: "<", power_sd: thesis, thesis: {table: "5.4", a: [pCTQL, 0.01], b: [QL], metric: e_s_over_xmax}}
          - {kind: D, data: table5_2, a: pctql_0.01, b: pctql_0.001, metric: e_s_over_xmax, side: "<", power_sd: thesis, thesis: {table: "5.4", a: [pCTQL, 0.01], b: [pCTQL, 0.001], metric: e_s_over_xmax}}
          - {kind: D, data: table5_2, a: pctql_0.01, b: pctql_0.005, metric: e_s_over_xmax, side: "<", power_sd: thesis, thesis: {table: "5.4", a: [pCTQL, 0.01], b: [pCTQL, 0.005], metric: e_s_over_xmax}}
          - {kind: D, data: table5_2, a: pctql_0.01, b: pctql_0.05, metric: e_s_over_xmax, side: "<", power_sd: thesis, thesis: {table: "5.4", a: [pCTQL, 0.01], b: [pCTQL, 0.05], metric: e_s_over_xmax}}
          - {kind: D, data: table5_2, a: pctql_0.01, b: pctql_0.1, metric: e_s_over_xmax, side: "<", power_sd: thesis, thesis: {table: "5.4", a: [pCTQL, 0.01], b: [pCTQL, 0.1], metric: e_s_over_xmax}}
  - id: C11
    source: §5.4.2 (tutor design), §5.4.3, Fig. 5.9
    claim: the tutors cannot do the task alone
    thesis: "the pendulum's tutor is designed to stabilise, not to swing up, and Figure 5.9 shows the lander's tutor alone failing to land"
    subs:
      - id: C11a
        tests:
          - {kind: U, data: tutors_pendulum, a: pend_tutor, what: "E_t and k_s never exist", all: [[E_t, absent], [k_s, absent]]}
      - id: C11b
        tests:
          - {kind: P, data: tutors_lander, a: lander_tutor, metric: episode_return, op: ">=", value: 200, unit: episodes, side: "<", what: "episodes with return ≥ 200"}
  - id: C12
    source: Table 5.5, Fig. 5.8, §5.4.2
    claim: on the deep pendulum CT-DQN learns as fast as DQN and is no worse
    thesis: "Table 5.5 prints E_t 38-40 against DQN's 38 and J_avg -906 to -857 against -838, none marked significant"
    subs:
      - {id: C12a, tests: [{kind: E, data: table5_5, a: ctdqn_0.01, b: dqn, metric: E_t_c, times: E_t, margin: 6.3}]}
      - {id: C12b, tests: [{kind: E, data: table5_5, a: ctdqn_0.05, b: dqn, metric: E_t_c, times: E_t, margin: 6.3}]}
      - {id: C12c, tests: [{kind: E, data: table5_5, a: ctdqn_0.1, b: dqn, metric: E_t_c, times: E_t, margin: 6.3}]}
      - {id: C12d, tests: [{kind: NI, data: table5_5, a: ctdqn_0.01, b: dqn, metric: J_avg, margin: 70.8}]}
      - {id: C12e, tests: [{kind: NI, data: table5_5, a: ctdqn_0.05, b: dqn, metric: J_avg, margin: 70.8}]}
      - {id: C12f, tests: [{kind: NI, data: table5_5, a: ctdqn_0.1, b: dqn, metric: J_avg, margin: 70.8}]}
  - id: C13
    source: Table 5.6, §5.4.2
    claim: on the deep pendulum the greedy policies after 50 episodes perform alike
    thesis: Table 5.6 marks no difference of k_s, e_s or J^πg from DQN significant
    subs:
      - {id: C13a, tests: [{kind: E, data: table5_5, a: ctdqn_0.01, b: dqn, metric: k_s_c, times: k_s, margin: 16.8}]}
      - {id: C13b, tests: [{kind: E, data: table5_5, a: ctdqn_0.05, b: dqn, metric: k_s_c, times: k_s, margin: 16.8}]}
      - {id: C13c, tests: [{kind: E, data: table5_5, a: ctdqn_0.1, b: dqn, metric: k_s_c, times: k_s, margin: 16.8}]}
      - {id: C13d, tests: [{kind: E, data: table5_5, a: ctdqn_0.01, b: dqn, metric: e_s, margin: 0.0231}]}
      - {id: C13e, tests: [{kind: E, data: table5_5, a: ctdqn_0.05, b: dqn, metric: e_s, margin: 0.0231}]}
      - {id: C13f, tests: [{kind: E, data: table5_5, a: ctdqn_0.1, b: dqn, metric: e_s, margin: 0.0231}]}
      - {id: C13g, tests: [{kind: E, data: table5_5, a: ctdqn_0.01, b: dqn, metric: J_greedy, margin: 48.3}]}
      - {id: C13h, tests: [{kind: E, data: table5_5, a: ctdqn_0.05, b: dqn, metric: J_greedy, margin: 48.3}]}
      - {id: C13i, tests: [{kind: E, data: table5_5, a: ctdqn_0.1, b: dqn, metric: J_greedy, margin: 48.3}]}
  - id: C14
    source: Table 5.7, Fig. 5.10, §5.4.3
    claim: on the lander tutoring brings the goal streak sooner
    thesis: "CT-DQN holds the goal streak sooner than DQN (E_t 456 with ω = 0.01, marked significant, and 324 with ω = 0.05, against 665)"
    subs:
      - id: C14a
        tests:
          - {kind: L, data: table5_7, a: ctdqn_0.01, b: dqn, metric: E_t, side: "<", thesis: {table: "5.7", a: [CT-DQN, 0.01], b: [DQN], metric: E_t}}
      - id: C14b
        tests:
          - {kind: L, data: table5_7, a: ctdqn_0.05, b: dqn, metric: E_t, side: "<", thesis: {table: "5.7", a: [CT-DQN, 0.05], b: [DQN], metric: E_t}}
  - id: C15
    source: Table 5.7, §5.4.3
    claim: CT-DQN (ω = 0.05) needs roughly half DQN's episodes to reach the goal streak
    thesis: "its E_t is about half DQN's (324 against 665)"
    subs:
      - id: C15
        tests:
          - {kind: R, data: table5_7, a: ctdqn_0.05, b: dqn, metric: E_t_c, band: [0.4, 0.6], thesis_ratio: 0.4872}
  - id: C16
    source: Table 5.7, §5.4.3
    claim: CT-DQN (ω = 0.05) earns over twice DQN's average training return
    thesis: "J_avg 155.7 against DQN's 60.1"
    subs:
      - id: C16
        tests:
          - {kind: R, data: table5_7, a: ctdqn_0.05, b: dqn, metric: J_avg, band: [2, null], thesis_ratio: 2.5907}
  - id: C17
    source: Table 5.7, §5.4.3
    claim: once at the goal streak CT-DQN and DQN earn alike
    thesis: "J_avg,t 232.5 and 230.0 against DQN's 231.6, none marked significant"
    subs:
      - {id: C17a, tests: [{kind: E, data: table5_7, a: ctdqn_0.01, b: dqn, metric: J_avg_t, margin: 21.8}]}
      - {id: C17b, tests: [{kind: E, data: table5_7, a: ctdqn_0.05, b: dqn, metric: J_avg_t, margin: 21.8}]}
  - id: C18
    source: Table 5.7, §5.4.3
    claim: CT-DQN with ω = 0.1 does not reach the goal streak within E = 1000 episodes
    thesis: its E_t and J_avg,t are printed N.A.
    subs:
      - id: C18
        tests:
          - {kind: P, data: table5_7, a: ctdqn_0.1, metric: has_E_t, side: "<", what: "sessions with E_t"}
  - id: C19
    source: Table 5.8, §5.4.3
    claim: after 500 episodes DQN's greedy policy cannot land yet while CT-DQN's can, and scores higher
    thesis: "DQN's k_s is N.A. while CT-DQN's are 311-529, and J^πg 157-190 against -82.5"
    subs:
      - {id: C19a, tests: [{kind: P, data: table5_7, a: dqn, metric: settles, side: "<", what: "snapshots that land (k_s exists)"}]}
      - {id: C19b, tests: [{kind: P, data: table5_7, a: ctdqn_0.01, metric: settles, side: ">", what: "snapshots that land (k_s exists)"}]}
      - {id: C19c, tests: [{kind: P, data: table5_7, a: ctdqn_0.05, metric: settles, side: ">", what: "snapshots that land (k_s exists)"}]}
      - {id: C19d, tests: [{kind: P, data: table5_7, a: ctdqn_0.1, metric: settles, side: ">", what: "snapshots that land (k_s exists)"}]}
      - {id: C19e, tests: [{kind: D, data: table5_7, a: ctdqn_0.01, b: dqn, metric: J_greedy, side: ">", thesis: {table: "5.8", a: [CT-DQN, 0.01], b: [DQN], metric: J_greedy}}]}
      - {id: C19f, tests: [{kind: D, data: table5_7, a: ctdqn_0.05, b: dqn, metric: J_greedy, side: ">", thesis: {table: "5.8", a: [CT-DQN, 0.05], b: [DQN], metric: J_greedy}}]}
      - {id: C19g, tests: [{kind: D, data: table5_7, a: ctdqn_0.1, b: dqn, metric: J_greedy, side: ">", thesis: {table: "5.8", a: [CT-DQN, 0.1], b: [DQN], metric: J_greedy}}]}
  - id: C20
    source: §5.4.3 (on Figs. 5.8, 5.10)
    claim: a tutor called too often lowers the return learning settles at
    thesis: its text reads the ω = 0.1 curves of Figures 5.8 and 5.10 as settling below those of smaller ω; it prints no late return
    subs:
      - {id: C20a, tests: [{kind: D, data: table5_7, a: ctdqn_0.1, b: ctdqn_0.05, metric: J_late, side: "<", thesis_diff: -55.7}]}
      - {id: C20b, tests: [{kind: D, data: table5_5, a: ctdqn_0.1, b: ctdqn_0.05, metric: J_late, side: "<", thesis_diff: -104.0}]}
  - id: C21
    source: Tables 5.9-5.10, Fig. 5.12, §5.4.4
    claim: on car racing CT-DQN learns faster and ends with a better greedy policy
    thesis: "CT-DQN (ω = 0.05) prints J_avg 451.7 against DQN's 363.7 and J^πg 728 against 549 (marked significant, over the tracks)"
    subs:
      - {id: C21a, tests: [{kind: D, data: car, a: ctdqn_0.05, b: dqn, metric: J_avg, side: ">", thesis: {table: "5.9", a: [CT-DQN, 0.05], b: [DQN], metric: J_avg}}]}
      - {id: C21b, tests: [{kind: D, data: car, a: ctdqn_0.05, b: dqn, metric: J_greedy, side: ">", per_track: true, thesis: {table: "5.10", a: [CT-DQN, 0.05], b: [DQN], metric: J_greedy}}]}
  - id: C22
    source: Figs. 5.2-5.3, §5.4.1
    claim: in herding neither the tutor alone nor QL after 5000 episodes gets the target into the goal
    thesis: its Figures 5.2 and 5.3 show the target left outside the goal region by the tutor alone and by QL's greedy policy
    subs:
      - {id: C22a, tests: [{kind: P, data: herding, a: herd_tutor, metric: settles, side: "<", what: "greedy rollouts that settle the target"}]}
      - {id: C22b, tests: [{kind: P, data: herding, a: herd_ql, metric: settles, side: "<", what: "greedy rollouts that settle the target"}]}
  - id: C23
    source: Fig. 5.4, §5.4.1
    claim: CTQL already succeeds in its first episode
    thesis: its Figure 5.4 shows the target brought into the goal region in CTQL's first episode
    subs:
      - {id: C23, tests: [{kind: P, data: herding, a: herd_ctql, metric: first_goal, side: ">", what: "sessions whose episode 1 settles the target"}]}
  - id: C24
    source: Fig. 5.5, §5.4.1
    claim: after 200 episodes CTQL settles the target in under 10 s, several times faster than in its first episode
    thesis: "its Figure 5.5 shows under 10 s after 200 episodes, against about 68 s in the first episode"
    subs:
      - {id: C24a, tests: [{kind: O, data: herding, a: herd_ctql, metric: settle_s, bound: 10, side: "<"}]}
      - {id: C24b, tests: [{kind: R, data: herding, a: herd_ctql, b: herd_ctql, metric: settle_s, metric_b: first_settle_s, paired: true, band: [null, 0.18]}]}
  - id: C25
    source: §5.4.4 (footnote), Conclusions
    claim: the better the tutor does alone, the more CT-DQN gains from it (lander, ω = 0.05)
    thesis: a conjecture of its footnote and conclusions, not measured there
    subs:
      - {id: C25a, tests: [{kind: D, data: tutor_quality, ranked: true, metric: J_avg, side: ">", thesis_diff: 47.8}]}
      - {id: C25b, tests: [{kind: D, data: tutor_quality, ranked: true, metric: J_greedy, side: ">", thesis_diff: 136.15}]}
  - id: C26
    source: Table 6.2, §6.3, §6.4
    claim: regional feedback beats intermittent national measures
    thesis: "regional prints fewer deaths (154,878 against 176,210), a lower cost (470,735 against 532,802 M€) and a lower ICU peak (2927 against 4794)"
    subs:
      - {id: C26a, tests: [{kind: MC, data: epidemic, a: regional, b: national, metric: total_deaths, side: "<"}]}
      - {id: C26b, tests: [{kind: MC, data: epidemic, a: regional, b: national, metric: economic_cost_meur, side: "<"}]}
      - {id: C26c, tests: [{kind: MC, data: epidemic, a: regional, b: national, metric: max_hospitalized, side: "<"}]}
  - id: C27
    source: Table 6.2, Fig. 6.3, §6.3
    claim: regional feedback keeps every region within its own ICU capacity, national measures do not
    thesis: "regional prints 0 regions over capacity, national a number its table leaves blank, and both 0 days over the national capacity; Figure 6.3 shows regions over capacity under national measures"
    subs:
      - {id: C27a, tests: [{kind: U, data: epidemic, a: regional, what: "regions over capacity = 0", all: [[regions_over_capacity, "==", 0]]}]}
      - {id: C27b, tests: [{kind: MC, data: epidemic, a: regional, b: national, metric: regions_over_capacity, side: "<"}]}
      - {id: C27c, tests: [{kind: U, data: epidemic, a: regional, also: [national], what: "days over national capacity = 0 (both)", all: [[days_over_capacity, "==", 0]]}]}
  - id: C28
    source: Table 6.2, Fig. 6.4, §6.3
    claim: against the national lockdown, regional feedback is cheaper, the lockdown having fewer cases and deaths
    thesis: "the lockdown prints 345,552 cases and 43,705 deaths against regional's 2,165,229 and 154,878, at 610,480 M€ against 470,735"
    subs:
      - {id: C28a, tests: [{kind: MC, data: epidemic, a: regional, b: lockdown, metric: economic_cost_meur, side: "<"}]}
      - {id: C28b, tests: [{kind: MC, data: epidemic, a: lockdown, b: regional, metric: total_cases, side: "<"}]}
      - {id: C28c, tests: [{kind: MC, data: epidemic, a: lockdown, b: regional, metric: total_deaths, side: "<"}]}
