"""The fitness is a run parameter, and every return comes with what the rover did."""
import json

import numpy as np
import pytest
import yaml

from lowg_evolution.evaluate_cli import main as evaluate_main
from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_evolution.evolve_cli import main as evolve_main
from lowg_evolution.tools.calibrate import main as calibrate_main
from lowg_evolution.tools.calibrate import thesis_landscape
from lowg_rover_sim.task_definition import TaskDefinition
from lowg_snn_controller import load_genome, make_policy

TINY = ['--task', 'moon', '--arch', 'snn', '--algo', 'de', '--generations', '2',
        '--population', '12', '--episodes', '1', '--steps', '40', '--final-episodes', '3',
        '--threads', '1', '--no-progress']


@pytest.fixture(scope='module')
def overridden_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('fitness') / 'run'
    assert evolve_main(TINY + ['--out', str(out), '--fitness', 'thesis',
                               '--reward', 'survival_reward=0.5',
                               '--rover', 'leg_damping_nms_per_rad=4']) == 0
    return out


def test_the_run_records_its_fitness_in_config_final_and_genome(overridden_run):
    config = yaml.safe_load((overridden_run / 'config.yaml').read_text())
    assert config['fitness'] == 'thesis'
    assert config['reward'] == {'survival_reward': 0.5}
    assert config['rover'] == {'leg_damping_nms_per_rad': 4}
    final = json.loads((overridden_run / 'final.json').read_text())
    resolved = final['task_definition']['resolved_reward']
    assert resolved['survival_reward'] == 0.5 and resolved['energy_weight_earth'] == 1.0
    assert final['task_definition']['resolved_rover']['leg_damping_nms_per_rad'] == 4.0
    record = json.loads(str(load_genome(overridden_run / 'best.npz').extra['task_definition']))
    assert record == final['task_definition']
    summary = final['gait']['summary']
    assert sum(summary['verdicts'].values()) == 3 and len(final['gait']['episodes']) == 3


def test_evaluate_reproduces_the_final_test_under_the_recorded_fitness(overridden_run, capsys):
    final = json.loads((overridden_run / 'final.json').read_text())
    capsys.readouterr()
    assert evaluate_main(['--genome', str(overridden_run / 'best.npz'), '--final-test',
                          '--seed', '0', '--episodes', '3', '--steps', '40', '--threads', '1',
                          '--json']) == 0
    (result,) = json.loads(capsys.readouterr().out.strip().splitlines()[-1])['genomes'].values()
    assert result['returns'] == final['returns']
    assert result['definition']['fitness'] == 'thesis'
    assert result['gait']['episodes'] == final['gait']['episodes']


def test_evaluate_under_another_fitness_says_so(overridden_run, capsys):
    assert evaluate_main(['--genome', str(overridden_run / 'best.npz'), '--final-test',
                          '--episodes', '2', '--steps', '40', '--threads', '1',
                          '--fitness', 'default']) == 0
    assert 'is tested under moon' in capsys.readouterr().err


def test_recording_the_gait_does_not_change_a_bit():
    policy = make_policy('snn', 35, 13)
    genomes = policy.init_genomes(np.random.default_rng(1), 3)
    seeds = episode_seeds(0, 0, 2)
    evaluator = BatchEvaluator(TaskDefinition('moon', 'thesis'), policy, threads=1, steps=60)
    try:
        plain = evaluator.evaluate(genomes, seeds)
        with_gait = evaluator.evaluate(genomes, seeds, gait=True)
    finally:
        evaluator.close()
    assert np.array_equal(plain.returns, with_gait.returns)
    assert plain.gait is None and len(with_gait.gait) == 3 and len(with_gait.gait[0]) == 2


@pytest.mark.parametrize('flags, message', [
    (['--fitness', 'lazy'], 'fitness: expected one of default, thesis, walk'),
    (['--reward', 'speed=1'], "--reward: unknown key 'reward.speed'"),
    (['--reward', 'survival_reward'], "--reward 'survival_reward': expected KEY=VALUE"),
    (['--task', 'ant', '--fitness', 'thesis'], "task 'ant' keeps Gymnasium's reward"),
])
def test_a_bad_fitness_flag_is_one_line(tmp_path, capsys, flags, message):
    args = [a for a in TINY if a not in ('--task', 'moon')] if '--task' in flags else TINY
    assert evolve_main(args + flags + ['--out', str(tmp_path / 'r')]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_the_calibration_command_measures_a_regime(capsys):
    assert calibrate_main(['--fitness', 'thesis', '--tasks', 'ceres', '--archs', 'rnn',
                           '--genomes', '3', '--episodes', '1', '--threads', '1',
                           '--json']) == 0
    figures = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    ceres = figures['tasks']['ceres']
    assert ceres['rnn']['genomes'] == 3 and ceres['rnn']['median'] < 0
    assert ceres['zero_command']['verdict'] == 'falls'  # the springs do not carry it
    assert ceres['zero_command']['median'] < 0          # and a fall costs
    assert ceres['zero_command']['steps'] < 1000        # before the episode's end
    # a random RNN acts from its first step
    assert ceres['rnn']['first_action'] == {'acted': 3, 'episodes': 3, 'median_step': 0.0}
    assert ceres['thesis_landscape'] == {'medians_negative': True, 'few_snn_positive': None,
                                         'zero_command_negative': True, 'snn_edge': None}


def test_the_landscape_says_whether_the_snn_is_ahead():
    def row(snn, rnn):
        return {'snn': {'median': snn[0], 'positive': snn[1], 'genomes': 24},
                'rnn': {'median': rnn[0], 'positive': rnn[1], 'genomes': 24},
                'zero_command': {'median': -20.0}}

    ahead = thesis_landscape(row((-80.0, 4), (-150.0, 2)), ['snn', 'rnn'])
    assert ahead == {'medians_negative': True, 'few_snn_positive': True,
                     'zero_command_negative': True, 'snn_edge': True}
    assert not thesis_landscape(row((-80.0, 1), (-150.0, 2)), ['snn', 'rnn'])['snn_edge']
    assert not thesis_landscape(row((-90.0, 3), (-86.0, 0)), ['snn', 'rnn'])['snn_edge']
    assert not thesis_landscape(row((-90.0, 7), (-86.0, 0)), ['snn', 'rnn'])[
        'few_snn_positive']  # 7 of 24 is more than a few


NO_SPRINGS = ['--rover', 'leg_stiffness_nm_per_rad=0', '--rover', 'leg_damping_nms_per_rad=5']
"""Legs that fold the rover within about 40 steps on the Moon (the first `thesis`)."""


def test_the_calibration_takes_controller_overrides(capsys):
    """On legs that fold fast, the random SNN of the default weight scale is silent (it
    sends no effort before the rover is down, and scores what a zero command scores); at
    three times the scale it acts from its first step, and scores otherwise."""
    def snn(*flags):
        assert calibrate_main(['--fitness', 'thesis', '--tasks', 'moon', '--archs', 'snn',
                               '--genomes', '3', '--episodes', '1', '--steps', '150',
                               '--threads', '1', '--json', *NO_SPRINGS, *flags]) == 0
        return json.loads(capsys.readouterr().out.strip().splitlines()[-1])

    silent = snn()['tasks']['moon']
    acting = snn('--controller', 'common.weight_init_scale=3')
    assert silent['snn']['median'] == silent['zero_command']['median']
    assert silent['snn']['positive'] == 0 and not silent['thesis_landscape']['few_snn_positive']
    assert silent['snn']['first_action'] == {'acted': 0, 'episodes': 3, 'median_step': None}
    assert acting['tasks']['moon']['snn']['first_action'] == {'acted': 3, 'episodes': 3,
                                                             'median_step': 0.0}
    assert acting['controller'] == {'common': {'weight_init_scale': 3}}
    assert acting['tasks']['moon']['snn']['median'] != silent['snn']['median']
    assert calibrate_main(['--archs', 'snn', '--controller', 'snn.colour=3']) == 2
    out, err = capsys.readouterr()
    assert not out and err.count('\n') == 1
    assert "--controller: unknown key 'snn.colour'" in err


def test_the_shipped_thesis_regime_meets_the_thesis_landscape_on_every_world(capsys):
    """The calibration of docs/fitness.md, as its command runs it: on Mars, the Moon and
    Ceres every random median is negative, a few random SNNs score positive and more than
    of any other architecture, and a zero command falls and scores below 0."""
    assert calibrate_main(['--fitness', 'thesis', '--genomes', '24', '--episodes', '2',
                           '--threads', '1', '--json']) == 0
    figures = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert list(figures['tasks']) == ['mars', 'moon', 'ceres']
    for task, row in figures['tasks'].items():
        assert all(row['thesis_landscape'].values()), (task, row['thesis_landscape'])
        assert row['zero_command']['verdict'] == 'falls', task
