# Controller architectures of lowg rover (thesis section 4.1) and their neuron models
# (thesis 2.3). Read by lowg_snn_controller.config with yaml.safe_load and validated against
# the typed defaults in lowg_snn_controller/config.py: an unknown key or a value of the wrong
# type is an error. Omitted keys take those defaults. Pairs are [low, high].
# Numbers marked (thesis) come from the thesis; the others are this package's choices.

common:
  obs_clip: 1000.0          # NaN observations -> 0, +-inf and larger values -> +-obs_clip
  weight_init_scale: 1.0    # initial weights ~ N(0, (scale / sqrt(fan_in))^2)
  bias_init_std: 0.1        # initial biases ~ N(0, std^2)
  # The networks' arithmetic: float32, or float64. The genome stays float64; the SNN step is
  # bound by memory traffic (its weights: 6 MB in float32 at 100 individuals, 12 MB in
  # float64), so float32 is about 1.5 times faster. Genome files keep the dtype they were
  # evolved with (files written before this setting existed: float64).
  dtype: float32

mlp:
  history: 4                # (thesis) input = the last 4 observations concatenated
  hidden_factor: 1          # hidden size = hidden_factor * history * obs_dim (thesis: proportional)
  hidden_layers: 3          # (thesis) three hidden layers, tanh everywhere

rnn:
  recurrent_factor: 2       # (thesis) recurrent layer twice the input size

snn:
  neuron_model: berland     # (thesis) Controller Model; also: izhikevich, lif
  context_factor: 2         # (thesis) context stratum L2 = 2 * obs_dim neurons
  spike_train_length: 10    # N steps of output spikes whose frequency is decoded
  gain_bounds: [-12.566370614359172, 12.566370614359172]  # action = sin(gain * frequency)
  gain_init: [-3.141592653589793, 3.141592653589793]

neurons:
  # Per-neuron evolved parameters: genes are clipped to `bounds` when a genome is unpacked,
  # new genomes draw them uniformly from `init`.
  berland:                  # m = m + I; spike if m >= t; t relaxes to c at rate b/2
    initial_threshold: 1.0  # t at episode start (m starts at 0)
    bounds: {a: [0.0, 1.0], b: [0.0, 1.0], c: [0.05, 4.0]}
    init: {a: [0.5, 1.0], b: [0.0, 0.5], c: [0.2, 2.0]}
  izhikevich:               # v' = k1 v^2 + k2 v + k3 - u + I; u' = a (b v - u)
    dt: 1.0                 # one control step, integrated in `substeps` Euler steps
    substeps: 2
    v_init: -65.0
    u_init: -13.0
    v_limit: 1000.0         # v is clipped to +-v_limit after each Euler step
    bounds:
      k1: [0.0, 0.1]
      k2: [0.0, 10.0]
      k3: [50.0, 200.0]
      a: [0.001, 0.2]
      b: [0.0, 0.5]
      c: [-80.0, -40.0]
      d: [0.0, 10.0]
      threshold: [10.0, 50.0]
    init:                   # near 0.04, 5, 140: wider spreads can lose the resting state
      k1: [0.0395, 0.04]    # ((k2 - b)^2 < 4 k1 k3) and the neuron then fires without input
      k2: [5.0, 5.05]
      k3: [139.0, 140.0]
      a: [0.01, 0.05]
      b: [0.2, 0.25]
      c: [-70.0, -50.0]
      d: [2.0, 8.0]
      threshold: [28.0, 32.0]
  lif:                      # v = leak * v + I; spike and v = 0 if v >= threshold
    bounds: {leak: [0.0, 1.0], threshold: [0.05, 4.0]}
    init: {leak: [0.5, 1.0], threshold: [0.2, 2.0]}
