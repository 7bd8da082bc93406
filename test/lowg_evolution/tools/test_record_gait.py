"""lowg-record reports the gait metrics of the episode it bags; they agree with /odom."""
import json

import numpy as np

from lowg_evolution.tools.record import main as record_main
from lowg_rover_sim.bag import read_gait_bag
from lowg_snn_controller import make_policy, save_genome


def test_the_metrics_distance_is_the_odom_displacement_of_the_bag(tmp_path, capsys):
    policy = make_policy('mlp', 35, 13)
    genome = policy.init_genomes(np.random.default_rng(4), 1)[0]
    path = save_genome(tmp_path / 'g.npz', genome, policy.description(), 'moon', 0.0)
    metrics = tmp_path / 'gait.json'
    assert record_main(['--genome', str(path), '--steps', '120', '--seed', '3',
                        '--out', str(tmp_path / 'bag'), '--metrics', str(metrics)]) == 0
    assert 'gait: ' in capsys.readouterr().out
    gait = json.loads(metrics.read_text())
    bag = read_gait_bag(tmp_path / 'bag')
    assert len(bag.body_position) == gait['steps']
    start_x = 0.0  # every rover episode starts at the odom origin (noise on the legs only)
    assert gait['distance_m'] == bag.body_position[-1][0] - start_x
    assert gait['lateral_drift_m'] == bag.body_position[-1][1]
    assert gait['definition'] == {'task': 'moon', 'fitness': 'default', 'reward': {},
                                  'rover': {}}
