# gymnasium's own lander controller (lunar_lander.heuristic) as a tutor: a stronger one than the
# thesis's (5.17)-(5.19); a rung of the tutor-quality ladder (results/beyond/tutor_quality/).
_target_: ctrl_bench.scenarios.lunar.HeuristicTutor
name: lunar_heuristic
continuous: ${oc.select:env.continuous,false}  # the throttles on env=lunar_continuous
