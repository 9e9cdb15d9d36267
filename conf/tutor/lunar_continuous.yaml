# The lander's tutor (5.17)-(5.19) on the continuous throttles: v = -K chi, main = v_y / F,
# lateral = v_x / F, each clipped to [-1, 1] (the main engine fires above 0, a side one beyond
# +-0.5: gymnasium's rule). The thesis maps v to one thruster only; F is ours.
_target_: ctrl_bench.scenarios.lunar.ThrottleTutor
name: lunar_throttle
K: [[470.0, 474.7, 0.0, 0.0], [0.0, 0.0, 470.0, 474.7]]   # (5.19)
T: 0.02
m: 10.0
F: 1000.0              # ours: the model's force per unit throttle; of 30, 100, 300, 600, 1000, 3000 the one whose tutor alone returns most (100 episodes: -69; F = 100: -402)
