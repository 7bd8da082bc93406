# Which of the spiking controller's own settings matters? A factorial ablation on the Moon
# (SNN + DE, the thesis-calibrated fitness, where a rover that does nothing sinks and falls
# and one that stands must correct its legs to score):
#   - the spike-train length of the sine decoding (thesis 2.3.1; ours 10 steps: 11 output
#     levels and a 0.2 s lag), 5, 10 or 20;
#   - the preprocessor-to-input-stratum mapping: dense (ours) or one_to_one (thesis 4.1:
#     the input stratum is "in a 1-1 relation to the observed measure");
#   - the initial scale of the weights against the thresholds (common.weight_init_scale:
#     1, ours, or 3; the random SNN barely moves at 1).
# Each table pools the runs of one setting over the others (a main effect).
# Run with:  lowg-study run config/studies/snn_ablation.yaml --preset quick --out DIR --jobs 2
#
# Presets:
#   thesis - the full protocol of 4.5 for every cell (12 cells x 2 seeds x 500 generations).
#   quick  - low_gravity's quick scale (population 16, 4 episodes, 20 generations, re-test
#            on 8 every 10, final test on 100), 12 cells x 2 seeds = 24 runs, about 10 min
#            with --jobs 2 on 2 cores.
#   quick_default - quick under the default fitness (standing is free, the SNN walks: the
#            settings' effect on a gait rather than on a fall).
#   smoke  - one seed, 2 generations of 12 on 50-step episodes.
study: snn_ablation
title: >-
  The spiking controller's settings on the Moon (SNN + DE, thesis fitness): spike-train
  length x input mapping x initial weight scale.
description: >-
  The thesis fixes the stratified network's shape (4.1) but not these numbers; which of
  them decides how well (and whether) the evolved spiking rover moves?
tasks: [moon]
archs: [snn]
algos: [de]
seeds: [0, 1]
protocol:
  generations: 500
  population: 100
  episodes: 15
  epoch: 100
  retest_episodes: 30
  final_episodes: 100
  early_stop: false
  steps: null
  fitness: thesis
grid:
  de:
    controller.snn.spike_train_length: [5, 10, 20]
    controller.snn.input_mapping: [dense, one_to_one]
    controller.common.weight_init_scale: [1.0, 3.0]
presets:
  thesis: {}
  quick:
    population: 16
    episodes: 4
    generations: 20
    epoch: 10
    retest_episodes: 8
  quick_default:    # the quick preset under the default fitness, where the SNN walks
    population: 16
    episodes: 4
    generations: 20
    epoch: 10
    retest_episodes: 8
    fitness: default
  smoke:
    seeds: [0]
    population: 12
    episodes: 1
    generations: 2
    epoch: 2
    retest_episodes: 1
    final_episodes: 5
    steps: 50
tables:
  - name: Spike-train length
    title: final-test median by the decoding's spike-train length (pooled over the rest)
    rows: controller.snn.spike_train_length
    statistics: [mean, median, std]
  - name: Input mapping
    title: final-test median by the input stratum's mapping (pooled over the rest)
    rows: controller.snn.input_mapping
    statistics: [mean, median, std]
  - name: Initial weight scale
    title: final-test median by the initial weight scale (pooled over the rest)
    rows: controller.common.weight_init_scale
    statistics: [mean, median, std]
