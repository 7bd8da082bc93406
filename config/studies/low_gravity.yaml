# Thesis 4.5, Tables 6-11 and Figs 17-29: the SNN, RNN and MLP controllers, each evolved
# with GA and DE on Mars, the Moon and Ceres; the best of each run finally tested on 100
# episodes. Run with:  lowg-study run config/studies/low_gravity.yaml --preset quick --out DIR
#
# Presets:
#   thesis - the full protocol of 4.5: population 100, 15 episodes per new individual, the
#            population re-tested on 30 every 100 generations, 500 generations, the best
#            tested on 100 episodes; every generation runs (no early stop), as the tables
#            report 500. About 5 epochs x 4.5 h per run in the thesis (Table 16).
#   quick  - what a 2-core machine affords in about 25 minutes (measured: see
#            docs/results/): 18 configurations x 2 seeds. Scaled: population 16 (DE's 5
#            couples need 11), 4 episodes per new individual, 20 generations with a
#            re-test on 8 episodes every 10 (two epochs). A generation of 16 x 4 rows
#            costs little more than one of 16 x 2 (a batch this small is bound by the
#            per-step overhead, not the physics), so the episodes were kept over more
#            generations. Kept: the final test on 100 episodes (Welch's t-test compares
#            those, as in the thesis), the episode length (1000 steps), the thesis'
#            hyperparameters, and two seeds so that the spread between runs and a test
#            across seeds can be reported. The thesis saw most of the gain in the first
#            50-100 generations and the ordering of the architectures already in the
#            initial populations (Figs 26, 31), so 20 generations test the ordering, not
#            the final fitness.
#   quick_thesis - quick under the `thesis` fitness regime (issue: does the ordering
#            appear on a landscape like the thesis'?).
#   smoke  - a minute or two, for tests: every configuration, 2 generations of 12
#            individuals on 50-step episodes.
study: low_gravity
title: >-
  Low-g worlds (thesis 4.5): SNN, RNN and MLP controllers x GA and DE on Mars, the Moon
  and Ceres.
description: >-
  The thesis' claim: the spiking controller beats the recurrent and the perceptron ones in
  every world and with both algorithms (Tables 6, 8, 10), and DE gives the more consistent
  SNN (Tables 7, 9, 11).
tasks: [mars, moon, ceres]
archs: [snn, rnn, mlp]
algos: [ga, de]
seeds: [0]
protocol:
  generations: 500
  population: 100
  episodes: 15
  epoch: 100
  retest_episodes: 30
  final_episodes: 100
  early_stop: false
  steps: null
hyper: {}          # the algorithms' defaults are the thesis' (4.3): GA sigma 0.05, 1 elite,
                   # fitness-proportional parents; DE F 0.1, Cr 0.9, 5 couples, best base
presets:
  thesis: {}
  quick:
    seeds: [0, 1]
    population: 16
    episodes: 4
    generations: 20
    epoch: 10
    retest_episodes: 8
  quick_thesis:      # quick under the thesis-calibrated fitness (config/worlds.yaml)
    seeds: [0, 1]
    population: 16
    episodes: 4
    generations: 20
    epoch: 10
    retest_episodes: 8
    fitness: thesis
  smoke:
    population: 12
    episodes: 1
    generations: 2
    epoch: 2
    retest_episodes: 1
    final_episodes: 5
    steps: 50
tables:
  - name: Table 6
    title: Mars, median of the best individual's final test
    where: {task: mars}
    rows: algo
    columns: arch
    statistic: median
    thesis: {ga: {mlp: -148.2, rnn: -72.8, snn: 573.5}, de: {mlp: -141.8, rnn: -119.7, snn: 574.5}}
    note: Figs 17 (box plots) and 18 (fitness over generations).
  - name: Table 7
    title: SNN on Mars, GA against DE
    where: {task: mars, arch: snn}
    rows: algo
    statistics: [mean, median, std]
    thesis: {ga: {mean: 557.4, median: 573.5, std: 86.3}, de: {mean: 567.5, median: 574.4, std: 37.2}}
    note: Fig 19.
  - name: Table 8
    title: The Moon, median of the best individual's final test
    where: {task: moon}
    rows: algo
    columns: arch
    statistic: median
    thesis: {ga: {mlp: -216.1, rnn: -95.8, snn: 499.3}, de: {mlp: -186.7, rnn: -183.9, snn: 578.8}}
    note: Figs 22 (box plots) and 23 (fitness over generations).
  - name: Table 9
    title: SNN on the Moon, GA against DE
    where: {task: moon, arch: snn}
    rows: algo
    statistics: [mean, median, std]
    thesis: {ga: {mean: 492.9, median: 499.3, std: 42.5}, de: {mean: 575.6, median: 578.8, std: 20.8}}
    note: Figs 24 (box plots) and 25 (fitness over generations).
  - name: Table 10
    title: Ceres, median of the best individual's final test
    where: {task: ceres}
    rows: algo
    columns: arch
    statistic: median
    thesis: {ga: {mlp: -182.9, rnn: -89.1, snn: 458.1}, de: {mlp: -295.7, rnn: -129.9, snn: 550.0}}
    note: Figs 27 (box plots) and 28 (fitness over generations).
  - name: Table 11
    title: SNN on Ceres, GA against DE
    where: {task: ceres, arch: snn}
    rows: algo
    statistics: [mean, median, std]
    thesis: {ga: {mean: 403.5, median: 457.8, std: 137.7}, de: {mean: 524.6, median: 543.2, std: 99.5}}
    note: Fig 29.
comparisons:
  - {label: Mars, where: {task: mars}, by: arch, order: [snn, rnn, mlp], per: algo, thesis: 'Table 6, SNN far ahead'}
  - {label: the Moon, where: {task: moon}, by: arch, order: [snn, rnn, mlp], per: algo, thesis: 'Table 8, SNN far ahead'}
  - {label: Ceres, where: {task: ceres}, by: arch, order: [snn, rnn, mlp], per: algo, thesis: 'Table 10, SNN far ahead'}
  - {label: Mars (SNN), where: {task: mars, arch: snn}, by: algo, order: [de, ga], expect: no_difference, thesis: 'Table 7, not statistically different, p > 0.05'}
  - {label: the Moon (SNN), where: {task: moon, arch: snn}, by: algo, order: [de, ga], thesis: 'Table 9, DE better in mean and deviation'}
  - {label: Ceres (SNN), where: {task: ceres, arch: snn}, by: algo, order: [de, ga], thesis: 'Table 11, p = 6.6e-06'}
