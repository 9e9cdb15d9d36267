# LQR on gymnasium's CartPole-v1 linearised about the upright (ctrl_bench/tutors/cartpole.py);
# u = -K x, pushed right when u > 0. The gain is computed once, from these weights.
_target_: ctrl_bench.tutors.cartpole.LQRTutor
name: cartpole_lqr
Q: [1.0, 1.0, 10.0, 1.0]   # state weights (x, x_dot, theta, theta_dot): ours; the angle matters most
R: 0.1                     # input weight: ours (only the sign of u reaches the env)
