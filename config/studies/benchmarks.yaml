# Thesis 4.4, Table 5 and Figs 11-16: a population of SNN controllers evolved with GA, NES
# and DE on Gymnasium's Swimmer, HalfCheetah and Ant (v5; the thesis used v2, which no
# longer installs), the best of each run finally tested on 100 episodes.
# Run with:  lowg-study run config/studies/benchmarks.yaml --preset quick --out DIR
#
# Presets:
#   thesis - 4.4: population 100 (NES: 100 antithetic samples, the centre tested on 30
#            episodes every generation), 15 episodes per new individual, the population
#            re-tested on 30 every 100 generations, 400 generations (4 epochs), no early
#            stop, the best tested on 100 episodes.
#   quick  - about 15 minutes on 2 cores: 9 runs, one seed. Ant costs about 6x the env
#            steps per second of HalfCheetah (its physics is the slow part), so it sets the
#            budget. Scaled: population (and NES samples) 16, 2 episodes per new
#            individual, 25 generations with a re-test on 4 every 10. Kept: the final test
#            on 100 episodes (the Welch tests compare those), 1000-step episodes, the
#            thesis' hyperparameters. One seed: a second would double the 15 minutes.
#   smoke  - a minute or two, for tests: 2 generations of 12 on 50-step episodes.
study: benchmarks
title: >-
  MuJoCo benchmarks (thesis 4.4): SNN controllers evolved with GA, NES and DE on Swimmer,
  HalfCheetah and Ant (Gymnasium v5).
description: >-
  The thesis' claim (Table 5, Welch p < 0.01 for every pair): DE best on Swimmer, GA best
  on HalfCheetah and Ant; NES last on Swimmer and HalfCheetah, second on Ant.
tasks: [swimmer, halfcheetah, ant]
archs: [snn]
algos: [ga, nes, de]
seeds: [0]
protocol:
  generations: 400
  population: 100
  episodes: 15
  epoch: 100
  retest_episodes: 30
  final_episodes: 100
  early_stop: false
  steps: null
hyper: {}          # the thesis' (4.3): GA sigma 0.05, 1 elite; NES sigma 0.05, lr 0.01;
                   # DE F 0.1, Cr 0.9, 5 couples, best individual as base
presets:
  thesis: {}
  quick:
    population: 16
    episodes: 2
    generations: 25
    epoch: 10
    retest_episodes: 4
  smoke:
    population: 12
    episodes: 1
    generations: 2
    epoch: 2
    retest_episodes: 1
    final_episodes: 5
    steps: 50
tables:
  - name: Table 5
    title: Benchmarks, median of the best SNN individual's final test
    rows: task
    columns: algo
    statistic: median
    thesis:
      swimmer: {ga: 51.8, nes: 30.6, de: 57.4}
      halfcheetah: {ga: 180.6, nes: -4.9, de: 47.4}
      ant: {ga: 1213.8, nes: 1160.5, de: 1094.4}
  - name: Figs 11-12
    title: Swimmer, the three methods
    where: {task: swimmer}
    rows: algo
    statistics: [mean, median, std]
    note: Fig 11 (best fitness over generations), Fig 12 (box plots of the final tests).
  - name: Figs 13-14
    title: HalfCheetah, the three methods
    where: {task: halfcheetah}
    rows: algo
    statistics: [mean, median, std]
    note: Fig 13 (best fitness over generations), Fig 14 (box plots of the final tests).
  - name: Figs 15-16
    title: Ant, the three methods
    where: {task: ant}
    rows: algo
    statistics: [mean, median, std]
    note: Fig 15 (best fitness over generations), Fig 16 (box plots of the final tests).
comparisons:
  - {label: Swimmer, where: {task: swimmer}, by: algo, order: [de, ga, nes], thesis: 'Table 5, every pair p < 0.01'}
  - {label: HalfCheetah, where: {task: halfcheetah}, by: algo, order: [ga, de, nes], thesis: 'Table 5, every pair p < 0.01'}
  - {label: Ant, where: {task: ant}, by: algo, order: [ga, nes, de], thesis: 'Table 5, every pair p < 0.01'}
