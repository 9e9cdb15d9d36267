# omega falls from its value (omega=) to 0 over a fraction of training (ours: half, linear).
name: decay
fraction: 0.5          # of the session's training steps (episodes x steps)
schedule: linear       # linear | exponential (to 1% of omega at the end of the fraction)
