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
# (SimConfig, config/rover.yaml) over the defaults above. A run records the regime and
# every resolved number in config.yaml, final.json and best.npz. Measure a regime with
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
      no constants): the legs have no passive stiffness, so standing takes active
      control of the motors and costs energy (ten times the default energy weight); a
      fall costs 100 and ends the episode; a survival reward of 0.2 per step pays for
      holding up. Random initial populations of every architecture then have negative
      median fitness on Mars, the Moon and Ceres, the spiking networks' the least
      negative, and a zero command falls and scores about -75 to -96. Measured:
      docs/fitness.md.
    reward: {energy_weight_earth: 5.0, survival_reward: 0.2, fall_cost: 100.0}
    rover: {leg_stiffness_nm_per_rad: 0.0}
  walk:
    description: >-
      A fitness for gaits (thesis 3.2's two-step idea, Appendix B): distance pays (100
      per metre forward), survival alone does not (no survival reward), motion costs the
      default energy weight.
    reward: {forward_weight: 2.0, survival_reward: 0.0}
