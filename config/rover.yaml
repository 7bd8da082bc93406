# The rover's MuJoCo model and its low-gravity task (thesis 1.1, 4.5).
# ROS 2 parameter-file format: the sim node reads the same file.
lowg_sim:
  ros__parameters:
    # Physics: MuJoCo timestep and physics steps per control step (control dt = their product).
    timestep_s: 0.01
    frame_skip: 2
    episode_steps: 1000
    # Initial state: qpos/qvel noise, uniform in [-scale, scale]; 0 is fully deterministic.
    reset_noise_scale: 0.05
    spawn_height_m: 0.85
    # Ground contact.
    friction: 1.0
    # Actuators: effort limits (N m) at |action| = 1.
    leg_effort_nm: 60.0
    wheel_effort_nm: 10.0
    # Passive compliance of the leg joints (series-elastic drives): a zero command holds
    # the rest pose; torque pulls it toward springref 0.
    leg_stiffness_nm_per_rad: 150.0
    leg_damping_nms_per_rad: 5.0
