# Overrides of the rover's physics and episode settings (thesis 1.1, 4.5): the keys of
# SimConfig in lowg_rover_sim/config.py, which holds every default and what it means
# (MuJoCo timestep 0.01 s, frame_skip 2, 1000-step episodes, reset noise 0.05, effort
# limits 60 N m per leg motor and 10 N m for the wheel, leg stiffness 150 N m/rad and
# damping 5 N m s/rad). An unknown key or a value of the wrong type is an error.
#
# A plain mapping, not a ROS parameter file: these settings build the MuJoCo model that the
# headless evaluator, the sim node and the controller's rover spec share. The sim node's
# own parameters are the ones it declares (ros2 param list /lowg_sim).
#
# Example (uncomment to use):
# friction: 0.8
# reset_noise_scale: 0.0    # fully deterministic starts
