# Action advice on a budget (Torrey and Taylor, 2013): at most `budget` tutor actions a
# session, spent at the first steps (early) or where the agent's Q-values spread by less than
# `spread` (uncertain).
name: budget
budget: 1000           # B, tutor actions per session
mode: early            # early | uncertain
spread: 1.0            # uncertain: max Q - min Q below this (in the return's units)
