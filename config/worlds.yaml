# Low-gravity worlds (thesis 4.5) and the fitness weights of the rover task.
# The energy and impact weights are given for Earth and scale with gravity / 9.81
# ("in lower gravity bodies, the cost of impact and energy used are decreased").
worlds:
  earth: {gravity_mps2: 9.81}
  mars: {gravity_mps2: 3.71}
  moon: {gravity_mps2: 1.62}
  ceres: {gravity_mps2: 0.28}
reward:
  forward_weight: 1.0            # per m/s of body forward (x) velocity
  energy_weight_earth: 0.5       # per sum(action^2) per step, at 9.81 m/s^2
  impact_weight_earth: 0.0005    # per newton of foot contact force above the threshold
  impact_threshold_n_earth: 400.0  # threshold, at 9.81 m/s^2 (scales with gravity too)
  survival_reward: 1.0           # per control step survived
variants:
  # Appendix B: a lower movement cost on Ceres, to push the rover to walk.
  ceres_low_movement_cost: {world: ceres, energy_weight_scale: 0.1}
