# The tutor policy g(x) alone, no learning (a baseline).
name: tutor
alpha: 0.8
gamma: 0.99
epsilon: 0.0
epsilon_c: 0.0
