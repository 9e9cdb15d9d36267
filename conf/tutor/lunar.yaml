# State feedback on the reduced centre-of-mass model (5.17)-(5.19), mapped to a thruster (5.4.3).
_target_: ctrl_bench.scenarios.lunar.LunarTutor  # the factory; the keys below but name are its arguments
name: lunar_state_feedback
K: [[470.0, 474.7, 0.0, 0.0], [0.0, 0.0, 470.0, 474.7]]   # (5.19), chi = (x, v_x, y, v_y)
T: 0.02                # sampling time of the model (5.17)
m: 10.0                # mass of the model (5.18)
