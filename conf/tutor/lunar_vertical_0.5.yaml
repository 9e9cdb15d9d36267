# The thesis's lander tutor (conf/tutor/lunar.yaml) with its vertical gains degraded to 0.5x: a
# lower rung of the tutor-quality ladder (results/beyond/tutor_quality/). Scaling all of K by c > 0
# would change nothing (the thruster mapping of 5.4.3 reads signs and a comparison only).
defaults:
  - lunar
  - _self_
name: lunar_vertical_0.5
K: [[470.0, 474.7, 0.0, 0.0], [0.0, 0.0, 235.0, 237.35]]   # (5.19) with the y row times 0.5
