# Does the thesis' ordering (SNN > RNN > MLP, Tables 6, 8, 10) hold, and under which
# fitness? Mars this time (thesis_question.yaml asks it on the Moon): the three
# architectures with DE (the thesis' more consistent
# algorithm for the SNN, Tables 7, 9, 11), five seeds each, under the project's `default`
# fitness (standing scores about 1000 for free) and the `thesis` regime calibrated to the
# thesis' own description of its landscape (config/worlds.yaml, docs/fitness.md).
# Run with:  lowg-study run config/studies/thesis_question_mars.yaml --preset quick --out DIR --jobs 2
#
# Presets:
#   thesis - the full protocol of 4.5 (population 100, 15 episodes, epochs of 100
#            generations re-tested on 30, 500 generations, final test on 100), five seeds.
#   quick  - what a 2-core machine affords in well under 2 hours (about 30 runs x 90 s
#            with --jobs 2: the Moon's, measured in docs/results/thesis_question-quick/timing.csv).
#            Scaled as low_gravity's quick preset (population 16, 4 episodes, 20
#            generations, re-test on 8 every 10); kept: the final test on 100 episodes,
#            1000-step episodes, the thesis' DE hyperparameters, and FIVE seeds, so that the
#            verdict is the across-seed test (one value per seed), not the 100-episode
#            test of two runs.
#   smoke  - every configuration, two seeds, 2 generations of 12 on 50-step episodes.
study: thesis_question_mars
title: >-
  The thesis' question on Mars: SNN, RNN and MLP with DE, five seeds, under the default
  and the thesis-calibrated fitness.
description: >-
  The thesis' claim: the spiking controller beats the recurrent and the perceptron ones
  (Table 6, Mars: SNN 574.5, RNN -119.7, MLP -141.8 with DE). Tested here under two
  fitness regimes, with five seeds per configuration; the gait metrics say what each
  evolved rover does.
tasks: [mars]
archs: [snn, rnn, mlp]
algos: [de]
seeds: [0, 1, 2, 3, 4]
protocol:
  generations: 500
  population: 100
  episodes: 15
  epoch: 100
  retest_episodes: 30
  final_episodes: 100
  early_stop: false
  steps: null
grid:
  de: {fitness: [default, thesis]}
presets:
  thesis: {}
  quick:
    population: 16
    episodes: 4
    generations: 20
    epoch: 10
    retest_episodes: 8
  smoke:
    seeds: [0, 1]
    population: 12
    episodes: 1
    generations: 2
    epoch: 2
    retest_episodes: 1
    final_episodes: 5
    steps: 50
tables:
  - name: Default fitness
    title: Mars under the default fitness, median of the best individual's final test
    where: {fitness: default}
    rows: algo
    columns: arch
    statistic: median
    thesis: {de: {mlp: -141.8, rnn: -119.7, snn: 574.5}}
    note: Table 6's values beside (the thesis' own fitness, whose constants it does not give).
  - name: Thesis fitness
    title: Mars under the thesis-calibrated fitness, median of the best individual's final test
    where: {fitness: thesis}
    rows: algo
    columns: arch
    statistic: median
    thesis: {de: {mlp: -141.8, rnn: -119.7, snn: 574.5}}
    note: Table 6's values beside.
comparisons:
  - {label: 'Mars, default fitness', where: {fitness: default}, by: arch, order: [snn, rnn, mlp], per: algo, thesis: 'Table 6, SNN far ahead'}
  - {label: 'Mars, thesis fitness', where: {fitness: thesis}, by: arch, order: [snn, rnn, mlp], per: algo, thesis: 'Table 6, SNN far ahead'}
