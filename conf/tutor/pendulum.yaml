# Pole-placement tutor on the linearised pendulum, v = -K x projected to the nearest action (5.16).
_target_: ctrl_bench.scenarios.pendulum.PolePlacementTutor  # the factory; the keys below but name are its arguments
name: pole_placement
K: [5.83, 1.83]        # the gain as printed in 5.4.2 (the printed A matrix is garbled; the gain is used as given)
