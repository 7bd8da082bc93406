# `make evolve`: a short headless SNN + DE evolution on the Moon (a few minutes on
# 2 cores). Same protocol as the thesis, scaled down. A run preset: overrides of RunConfig
# (lowg_evolution/run_config.py, where each setting is documented); flags override it.
task: moon
arch: snn
algo: de
generations: 30
population: 40
episodes: 4
epoch: 10
retest_episodes: 8
final_episodes: 100
early_stop: false
seed: 0
hyper: {F: 0.5}    # a larger DE step than the thesis' 0.1 suits a 30-generation budget
