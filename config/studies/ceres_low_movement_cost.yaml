# Thesis Appendix B, Table 15 and Figs 35-38: Ceres with a much lower cost of movement
# (task ceres_low_movement_cost), to push the controllers out of the SNN's lazy survival
# gait; SNN, RNN and MLP x GA and DE, 100 generations, the best tested on 100 episodes.
# Run with:  lowg-study run config/studies/ceres_low_movement_cost.yaml --preset quick --out DIR
#
# Presets:
#   thesis - Appendix B: population 100, 15 episodes per new individual, the population
#            re-tested on 30 every 100 generations, 100 generations, the best on 100.
#   quick  - about 13 minutes on 2 cores: 6 configurations x 2 seeds. Scaled: population
#            16, 4 episodes per new individual, 30 generations with a re-test on 8 every
#            10 (a batch of 16 x 4 rows costs little more than 16 x 2: small batches are
#            bound by the per-step overhead). Kept: the final test on 100 episodes, 1000-
#            step episodes, the thesis' hyperparameters; two seeds for the spread between
#            runs (Table 15 shows variances that large: RNN std 660-860).
#   smoke  - a minute or two, for tests: 2 generations of 12 on 50-step episodes.
study: ceres_low_movement_cost
title: >-
  Ceres with a lower movement cost (thesis Appendix B): SNN, RNN and MLP x GA and DE.
description: >-
  The thesis' finding (Table 15, after 100 generations): with movement cheap the MLP
  comes first (MLP-GA 862 mean), the RNN varies most, and the SNN is the most consistent
  (lowest std), DE ahead of GA for the SNN. The thesis gives no p-values here; the claims
  below are Table 15's orderings of the means.
tasks: [ceres_low_movement_cost]
archs: [snn, rnn, mlp]
algos: [ga, de]
seeds: [0]
protocol:
  generations: 100
  population: 100
  episodes: 15
  epoch: 100
  retest_episodes: 30
  final_episodes: 100
  early_stop: false
  steps: null
hyper: {}
presets:
  thesis: {}
  quick:
    seeds: [0, 1]
    population: 16
    episodes: 4
    generations: 30
    epoch: 10
    retest_episodes: 8
  smoke:
    population: 12
    episodes: 1
    generations: 2
    epoch: 2
    retest_episodes: 1
    final_episodes: 5
    steps: 50
tables:
  - name: Table 15
    title: Ceres with a low movement cost, the best individual of every configuration
    rows: [arch, algo]
    statistics: [mean, median, std]
    thesis:
      mlp-ga: {mean: 862.1, median: 858.4, std: 470.6}
      mlp-de: {mean: 764.2, median: 792.0, std: 581.9}
      rnn-ga: {mean: 557.4, median: 609.7, std: 859.9}
      rnn-de: {mean: 393.0, median: 384.3, std: 662.2}
      snn-ga: {mean: 390.4, median: 449.6, std: 137.1}
      snn-de: {mean: 499.0, median: 534.0, std: 107.1}
    note: Fig 36 (best fitness over generations) and the box plots of every configuration.
  - name: Fig 37
    title: RNN and SNN, the final tests
    where: {arch: [rnn, snn]}
    rows: [arch, algo]
    statistics: [mean, median, std]
  - name: Fig 38
    title: SNN, GA against DE
    where: {arch: snn}
    rows: algo
    statistics: [mean, median, std]
comparisons:
  - {label: Ceres with a low movement cost, where: {algo: ga}, by: arch, order: [mlp, rnn, snn], per: algo, thesis: 'Table 15 means: 862.1 > 557.4 > 390.4'}
  - {label: Ceres with a low movement cost, where: {algo: de}, by: arch, order: [mlp, snn, rnn], per: algo, thesis: 'Table 15 means: 764.2 > 499.0 > 393.0'}
  - {label: Ceres with a low movement cost (SNN), where: {arch: snn}, by: algo, order: [de, ga], thesis: 'Table 15: 499.0 against 390.4 mean'}
