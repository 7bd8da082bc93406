# Does the rover walk when only walking pays? The thesis' question (SNN > RNN > MLP,
# Tables 6 and 8) under the `walk` fitness regime (config/worlds.yaml, docs/fitness.md):
# 100 per metre forward, no survival reward, the default energy weight, so a rover that
# stands scores about 0 and only distance scores above it (thesis 3.2's two-step idea,
# Appendix B). Mars and the Moon, the three architectures with DE, five seeds each; the
# companions of thesis_question.yaml (the Moon) and thesis_question_mars.yaml (Mars), which
# ask it under the `default` and `thesis` regimes.
# Run with:  lowg-study run config/studies/walk_question.yaml --preset quick --out DIR --jobs 2
#
# Presets:
#   thesis - the full protocol of 4.5 (population 100, 15 episodes, epochs of 100
#            generations re-tested on 30, 500 generations, final test on 100), five seeds.
#   quick  - the quick preset of thesis_question.yaml (population 16, 4 episodes, 20
#            generations, re-test on 8 every 10; the final test on 100 episodes of 1000
#            steps; five seeds, so that the verdict is the across-seed test): 30 runs of
#            about 90 s each, two at a time.
#   quick_awake - quick, with the Berland neurons' initial threshold at 0.1 instead of 1, so
#            that every random SNN acts from its first step (docs/fitness.md: at 1 the
#            random SNN's first output spike comes 35 to 65 steps in). The RNN and MLP do
#            not read this setting: their runs repeat quick's, for the comparisons.
#   smoke  - every configuration, two seeds, 2 generations of 12 on 50-step episodes.
study: walk_question
title: >-
  The thesis' question under a fitness for gaits: SNN, RNN and MLP with DE on Mars and the
  Moon, five seeds, where distance pays and survival alone does not.
description: >-
  The thesis' claim: the spiking controller beats the recurrent and the perceptron ones
  (Table 6, Mars: SNN 574.5, RNN -119.7, MLP -141.8; Table 8, the Moon: SNN 578.8, RNN
  -183.9, MLP -186.7, with DE). Tested here under the `walk` regime, where a rover that
  stands scores about 0 and only forward distance scores above it; the gait metrics say
  whether each evolved rover walks.
tasks: [mars, moon]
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
  fitness: walk
presets:
  thesis: {}
  quick:
    population: 16
    episodes: 4
    generations: 20
    epoch: 10
    retest_episodes: 8
  quick_awake:      # quick, with the SNN's neurons starting at threshold 0.1 (default 1):
    population: 16  # every random SNN then acts from step 0 (docs/fitness.md)
    episodes: 4
    generations: 20
    epoch: 10
    retest_episodes: 8
    controller: {neurons: {berland: {initial_threshold: 0.1}}}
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
  - name: Mars
    title: Mars under the walk fitness, median of the best individual's final test
    where: {task: mars}
    rows: algo
    columns: arch
    statistic: median
    thesis: {de: {mlp: -141.8, rnn: -119.7, snn: 574.5}}
    note: Table 6's values beside (the thesis' own fitness, whose constants it does not give).
  - name: The Moon
    title: The Moon under the walk fitness, median of the best individual's final test
    where: {task: moon}
    rows: algo
    columns: arch
    statistic: median
    thesis: {de: {mlp: -186.7, rnn: -183.9, snn: 578.8}}
    note: Table 8's values beside.
comparisons:
  - {label: 'Mars, walk fitness', where: {task: mars}, by: arch, order: [snn, rnn, mlp], per: algo, thesis: 'Table 6, SNN far ahead'}
  - {label: 'the Moon, walk fitness', where: {task: moon}, by: arch, order: [snn, rnn, mlp], per: algo, thesis: 'Table 8, SNN far ahead'}
