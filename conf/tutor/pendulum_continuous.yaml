# The pendulum's tutor of 5.4.2 on the continuous torque: u = -K x saturated to |u| <= u_max.
_target_: ctrl_bench.scenarios.pendulum.SaturatedFeedbackTutor
name: saturated_feedback
K: [5.83, 1.83]        # the gain as printed in 5.4.2 (as conf/tutor/pendulum.yaml)
u_max: 2.0             # Pendulum-v1's torque limit
