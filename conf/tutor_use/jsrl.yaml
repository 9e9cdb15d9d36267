# Jump-start RL (Uchendu et al., 2023): the tutor acts for the first h steps of each episode,
# the agent after; h shrinks by horizon/stages when the mean return of the last `window`
# episodes reaches `threshold` (null: the env's goal return, the goal condition's).
name: jsrl
horizon: null          # h at the start; null: the whole episode (N steps)
stages: 10             # the curriculum's steps (the paper's "n" stages)
threshold: null        # null: env.goal_return (an env without one needs a number here)
window: 10             # episodes whose mean return is judged
