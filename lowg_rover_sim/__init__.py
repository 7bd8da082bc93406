"""lowg_rover_sim."""
