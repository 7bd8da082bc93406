# Low-gravity worlds (thesis 4.5) and overrides of the rover task's fitness weights.
# The weights (RewardConfig in lowg_rover_sim/config.py, which holds their defaults) are
# given for Earth; the energy and impact weights scale with gravity / 9.81 ("in lower
# gravity bodies, the cost of impact and energy used are decreased").
# The thesis rounds Mars to 3.7 and gives the Moon as 1.68; these are the measured values.
# A new world of the rover is one more line here: every task list, --task choice and
# refusal reads the names from this file (lowg_rover_sim.config.world_names).
worlds:
  mars: {gravity_mps2: 3.71}
  moon: {gravity_mps2: 1.62}
  ceres: {gravity_mps2: 0.28}
  earth: {gravity_mps2: 9.81}
# reward: {energy_weight_earth: 0.5}   # overrides of RewardConfig, shared by every world
variants:
  # Appendix B: a lower movement cost on Ceres, to push the rover to walk.
  ceres_low_movement_cost: {world: ceres, energy_weight_scale: 0.1}
# Fitness regimes (thesis 4.5, 3.2, Appendix B): named landscapes a run is evolved on,
# selected with `fitness: NAME` in a run config or a study, or `lowg-evolve --fitness NAME`.
# Each holds overrides of the reward weights (RewardConfig) and of the rover's physics
# (SimConfig, config/rover.yaml) over the defaults above, and may hold overrides for one
# world (worlds: {NAME: {reward: ..., rover: ...}}; a variant takes its world's). A run
# records the regime and every resolved number in config.yaml, final.json and best.npz. Measure a regime with
#   python -m lowg_evolution.tools.calibrate --fitness NAME
# (the random initial populations' fitness per architecture and world, and a zero command).
fitness:
  default:
    description: >-
      The project's weights: a survival reward of 1 per step and legs with passive
      stiffness (150 N m/rad) that hold the stance for free, so a zero command scores
      about 1000 and standing still is a strong local optimum.
  thesis:
    description: >-
      Calibrated to the landscape the thesis describes (4.5.2, Figs 26 and 31; it gives
      no constants), with constants per world as the thesis' worlds have their own fitness
      functions (4.5): the legs' springs carry less than the rover's weight and their
      damping slows the fold, so a rover that does nothing sinks and falls late in its
      episode, and a controller that makes small corrections can stand; holding up pays
      a survival reward, a fall costs 150 and ends the episode, effort costs energy.
      Random initial populations of every architecture then have negative median fitness
      on Mars, the Moon and Ceres, the spiking networks' the least negative and a few of
      them positive (4 %, 13 % and 23 % of 96), more than of any other architecture, and a
      zero command falls and scores -9 to -37. Measured: docs/fitness.md.
    reward: {energy_weight_earth: 1.0, survival_reward: 0.2, fall_cost: 150.0}
    rover: {leg_stiffness_nm_per_rad: 0.0, leg_damping_nms_per_rad: 40.0}
    worlds:
      mars:
        rover: {leg_stiffness_nm_per_rad: 32.0}
      moon:
        rover: {leg_stiffness_nm_per_rad: 13.0}
      ceres:
        reward: {energy_weight_earth: 10.0, survival_reward: 0.45}
        rover: {leg_stiffness_nm_per_rad: 1.0, leg_damping_nms_per_rad: 10.0}
  walk:
    description: >-
      A fitness for gaits (thesis 3.2's two-step idea, Appendix B): distance pays (100
      per metre forward), survival alone does not (no survival reward), motion costs the
      default energy weight.
    reward: {forward_weight: 2.0, survival_reward: 0.0}
