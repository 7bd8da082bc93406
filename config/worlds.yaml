# Low-gravity worlds (thesis 4.5) and overrides of the rover task's fitness weights.
# The weights (RewardConfig in lowg_rover_sim/config.py, which holds their defaults) are
# given for Earth; the energy and impact weights scale with gravity / 9.81 ("in lower
# gravity bodies, the cost of impact and energy used are decreased").
# The thesis rounds Mars to 3.7 and gives the Moon as 1.68; these are the measured values.
worlds:
  earth: {gravity_mps2: 9.81}
  mars: {gravity_mps2: 3.71}
  moon: {gravity_mps2: 1.62}
  ceres: {gravity_mps2: 0.28}
# reward: {energy_weight_earth: 0.5}   # overrides of RewardConfig, shared by every world
variants:
  # Appendix B: a lower movement cost on Ceres, to push the rover to walk.
  ceres_low_movement_cost: {world: ceres, energy_weight_scale: 0.1}
