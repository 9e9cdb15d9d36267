# Uniformly random actions, no learning (a baseline).
name: random
alpha: 0.8
gamma: 0.99
epsilon: 0.0
epsilon_c: 0.0
