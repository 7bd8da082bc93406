# Thesis 4.3 and Appendix A, Tables 2-4 (12-14) and Figs 32-34: the grid search that chose
# the hyperparameters, an MLP population evolved on Ant for 50 generations for every point
# of each algorithm's grid; the 12 best points of each algorithm are tabled and plotted.
# Run with:  lowg-study run config/studies/grid_search.yaml --preset quick --out DIR
#
# Grids (thesis Tables 2-4; the thesis' choices marked *):
#   GA:  sigma 0.01, 0.02, 0.05*, 0.1; elites 1*, 3, 5, 10; parent selection
#        fitness-proportional* ('fitness'), ledger ranking ('rank'), uniform ('uniform')
#        (Table 2: with uniform selection the ranking is moot, so three arms, not four)
#        -> 48 points.
#   NES: sigma 0.01, 0.02, 0.05*, 0.1; samples (the population) 30, 50, 100*, 250;
#        learning rate 0.005, 0.01*, 0.05, 0.1, 0.5 -> 80 points.
#   DE:  F 0.1*, 0.5, 1, 2; Cr 0.1, 0.4, 0.9*; couples 1, 2, 5*, 10, 25; base random,
#        best* -> 120 points.
#
# Presets:
#   thesis - 248 runs, population 100 (NES: the grid's samples), 15 episodes per new
#            individual (the thesis' protocol; 4.3 does not say otherwise), 50 generations
#            (no epoch re-test falls inside them), the best tested on 100 episodes.
#   quick  - a sub-grid around the thesis' choices (GA 18, NES 12, DE 24 points: each axis
#            keeps the chosen value and its neighbours), population 16 (NES samples 16),
#            2 episodes, 15 generations of 200-step episodes, final test on 20 episodes:
#            enough to rank the DE and NES points, not to reproduce Figs 32-34. Measured:
#            20.8 minutes with --jobs 2 on the 2-core machine (2026-12-16). At this scale
#            no GA offspring beat the best random individual, so the GA points tie
#            (docs/results/grid_search-quick).
#   smoke  - a minute or two, for tests: two GA points, one NES, one DE, 2 generations of
#            12 on 50-step episodes (an Ant run costs about 20 s to start: its envs).
study: grid_search
title: Grid search of the hyperparameters (thesis 4.3, Appendix A), MLP on Ant
description: >-
  The thesis chose GA sigma 0.05, 1 elite, fitness-proportional parents; NES sigma 0.05,
  100 samples, learning rate 0.01; DE F 0.1, Cr 0.9, 5 couples, the best individual as
  base. The top-12 tables show where those choices rank here.
tasks: [ant]
archs: [mlp]
algos: [ga, nes, de]
seeds: [0]
protocol:
  generations: 50
  population: 100
  episodes: 15
  epoch: 100
  retest_episodes: 30
  final_episodes: 100
  early_stop: false
  steps: null
grid:
  ga:
    sigma: [0.01, 0.02, 0.05, 0.1]
    elites: [1, 3, 5, 10]
    selection: [fitness, rank, uniform]
  nes:
    sigma: [0.01, 0.02, 0.05, 0.1]
    population: [30, 50, 100, 250]
    learning_rate: [0.005, 0.01, 0.05, 0.1, 0.5]
  de:
    F: [0.1, 0.5, 1, 2]
    Cr: [0.1, 0.4, 0.9]
    couples: [1, 2, 5, 10, 25]
    base: [random, best]
presets:
  thesis: {}
  quick:
    population: 16
    episodes: 2
    generations: 15
    epoch: 10
    retest_episodes: 4
    final_episodes: 20
    steps: 200
    grid:
      ga: {sigma: [0.02, 0.05, 0.1], elites: [1, 5], selection: [fitness, rank, uniform]}
      nes: {sigma: [0.02, 0.05, 0.1], learning_rate: [0.005, 0.01, 0.05, 0.1]}
      de: {F: [0.1, 0.5, 1], Cr: [0.4, 0.9], couples: [1, 5], base: [random, best]}
  smoke:
    population: 12
    episodes: 1
    generations: 2
    epoch: 2
    retest_episodes: 1
    final_episodes: 5
    steps: 50
    grid:
      ga: {sigma: [0.05, 0.1]}
      nes: {learning_rate: [0.01]}
      de: {F: [0.1]}
tables:
  - name: Appendix A
    kind: grid_top
    top: 12
    title: the 12 best grid points of each algorithm (Figs 32, 33, 34)
    note: >-
      Ranked by the final-test median of each point's best individual (the thesis ranked
      by "the best individuals"); the best training fitness is shown beside it.
comparisons: []
