# The thesis protocol for the low-g worlds (4.4, 4.5): population 100, each new
# individual's fitness the mean of 15 episodes, the whole population re-tested on 30
# every 100 generations (an epoch), 500 generations, the best finally tested on 100.
# A run preset: overrides of RunConfig (lowg_evolution/run_config.py, where each setting is
# documented). Its values equal RunConfig's defaults, which are the thesis protocol; they
# are stated here so that the preset names the protocol it stands for.
task: moon
arch: snn
algo: de
generations: 500
population: 100
episodes: 15
epoch: 100
retest_episodes: 30
final_episodes: 100
early_stop: true
seed: 0
hyper: {}        # the algorithm's defaults: thesis 4.3 (DE F 0.1, Cr 0.9, 5 couples, base best)
