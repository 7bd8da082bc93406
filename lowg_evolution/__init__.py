"""lowg_evolution."""
