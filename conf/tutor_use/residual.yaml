# Residual policy learning (Silver et al., 2018; Johannink et al., 2019), Box actions (SAC, TD3):
# the action is the tutor's plus the agent's correction, bounded, clipped to the space.
name: residual
scale: 0.5             # the correction's bound: this fraction of the action space's half-range
