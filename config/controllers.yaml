# Overrides of the controller architectures (thesis 4.1) and their neuron models (thesis
# 2.3). Every setting, its default and what it means (which numbers come from the thesis,
# which are this package's choices) is in lowg_snn_controller/config.py (ControllerConfig);
# this file holds only what differs. Same nested layout: common, mlp, rnn, snn,
# neurons.<berland|izhikevich|lif>; pairs are [low, high]. An unknown key, a duplicate key
# or a value of the wrong type is an error.
#
# Examples (uncomment to use):
# common:
#   dtype: float64          # the networks' arithmetic (default float32; genomes stay float64)
# snn:
#   neuron_model: izhikevich
#   spike_train_length: 20
# neurons:
#   berland:
#     init: {a: [0.6, 1.0]}   # only a's range changes; b and c keep their defaults
