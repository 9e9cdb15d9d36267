# No tutor: for the untutored algorithms (ql, mpql, random, dqn) on any env.
_target_: null
