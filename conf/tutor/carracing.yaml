# Image-processing tutor (5.4.4) on the newest grey frame: Roberts-operator road margins.
_target_: ctrl_bench.scenarios.carracing.make_tutor  # the factory; the keys below but name are its arguments
name: road_follower
K: null                # no gain: the tutor is not a state feedback
l_p: 10.0              # look-ahead point p_h, pixels in front of the car's centre (5.4.4)
dy: 2.0                # the two lines at y_h +/- dy, pixels (5.4.4)
acc_speed: 0.4         # accelerate below 40% of the top speed ... (5.4.4)
acc_angle: 15.0        # ... when |theta| < 15 deg (5.4.4)
brk_angle: 50.0        # brake when |theta| > 50 deg (5.4.4) ...
brk_speed: 0.2         # ... and faster than 20% of the top speed (ours: braking at rest is moot)
creep_speed: 0.08      # ours: below 8% of the top speed accelerate (steering cannot turn a car at rest)
max_speed_bar: 5.0     # ours: "the maximum speed" = a speed-bar height of 5 px (about speed 100)
edge_threshold: 0.1    # ours: Roberts magnitude (grey in [0, 1]) marking a margin; grass-grass < 0.07
road_grey: [80.0, 135.0]  # ours: grey levels of the road under p_h, for the on-road test
