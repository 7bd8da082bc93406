"""lowg_snn_controller."""
