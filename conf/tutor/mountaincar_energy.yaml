# Energy pumping on gymnasium's MountainCar-v0 (ctrl_bench/tutors/mountaincar.py): push along
# the velocity, so every push adds mechanical energy until the car clears the right hill.
_target_: ctrl_bench.tutors.mountaincar.EnergyPumpingTutor
name: mountaincar_energy
v_eps: 0.0                 # ours: dead band on the velocity (0: only the first step uses position)
