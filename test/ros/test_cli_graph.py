"""lowg-evolve --graph and lowg-evaluate --graph: the command lines through the ROS graph."""
import json

import numpy as np
import pytest
import yaml

from lowg_evolution.evaluate_cli import main as evaluate_main
from lowg_evolution.evolve_cli import main as evolve_main
from lowg_snn_controller import load_genome, make_policy, save_genome

pytestmark = pytest.mark.ros


def test_evolve_through_the_graph_matches_headless(tmp_path):
    config = tmp_path / 'tiny.yaml'
    config.write_text(yaml.safe_dump({
        'task': 'moon', 'arch': 'snn', 'algo': 'ga', 'generations': 2, 'population': 3,
        'episodes': 1, 'epoch': 2, 'retest_episodes': 1, 'final_episodes': 2, 'steps': 20,
        'early_stop': False, 'seed': 5, 'hyper': {}}))
    common = ['--config', str(config), '--no-progress', '--threads', '1']
    assert evolve_main(common + ['--out', str(tmp_path / 'headless')]) == 0
    assert evolve_main(common + ['--graph', '--out', str(tmp_path / 'graph')]) == 0
    a = load_genome(tmp_path / 'headless' / 'best.npz')
    b = load_genome(tmp_path / 'graph' / 'best.npz')
    assert np.array_equal(a.genome, b.genome)
    assert b.fitness == pytest.approx(a.fitness, rel=1e-9)
    final_a = json.loads((tmp_path / 'headless' / 'final.json').read_text())
    final_b = json.loads((tmp_path / 'graph' / 'final.json').read_text())
    np.testing.assert_allclose(final_b['returns'], final_a['returns'], rtol=1e-9)


def test_evaluate_through_the_graph_matches_headless(tmp_path, capsys):
    policy = make_policy('snn', 35, 13)
    path = save_genome(tmp_path / 'g.npz', policy.init_genomes(np.random.default_rng(2), 1)[0],
                       policy.description(), 'moon', 0.0)
    args = ['--genome', str(path), '--episodes', '2', '--steps', '30', '--seed', '4', '--json']
    assert evaluate_main(args) == 0
    headless = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert evaluate_main(args + ['--graph']) == 0
    graph = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    h, g = headless['genomes'][str(path)], graph['genomes'][str(path)]
    np.testing.assert_allclose(g['returns'], h['returns'], rtol=1e-9)
    assert g['episode_lengths'] == h['episode_lengths']
