# Thesis Appendix C, Table 16: the time of one epoch (100 generations of population 100,
# 15 episodes per new individual, then the whole population re-tested on 30) for each
# architecture with GA and DE, measured here from the runs' own records (history.csv's wall
# time at the end of the epoch), not extrapolated. The world is the Moon (the thesis timed
# its low-g runs without naming one). The final test is run but not counted in the epoch.
# Run with:  lowg-study run config/studies/epoch_timing.yaml --preset quick --out DIR
#
# Presets:
#   thesis - one full epoch per configuration: 6 runs of 100 generations of 100 x 15
#            episodes (about 40 min each for SNN + DE on 2 threads, benchmarks/README.md).
#   quick  - one scaled epoch: 10 generations of 16 individuals x 2 episodes and the
#            re-test on 4; the time per generation and per env step compare the
#            architectures and algorithms the way Table 16 does, at a scale that runs in
#            2.5 minutes here (measured 2026-12-16). The final test is shortened to 10
#            episodes (not timed).
#   smoke  - a minute, for tests: an epoch of 2 generations of 12 on 50-step episodes.
study: epoch_timing
title: One epoch per architecture and algorithm (thesis Appendix C, Table 16)
description: >-
  Table 16 (8 threads of an i7-8700): MLP 6.06 h (GA) and 11.91 h (DE), RNN 1.2 h and
  1.32 h, SNN 4.47 h and 4.51 h per epoch.
tasks: [moon]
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
    population: 16
    episodes: 2
    generations: 10
    epoch: 10
    retest_episodes: 4
    final_episodes: 10
  smoke:
    population: 12
    episodes: 1
    generations: 2
    epoch: 2
    retest_episodes: 1
    final_episodes: 2
    steps: 50
thesis_timing:     # Table 16, seconds per epoch
  ga: {mlp: 21833, rnn: 4314, snn: 16080}
  de: {mlp: 42859, rnn: 4749, snn: 16237}
tables: []
comparisons: []
