"""``--physics warp --device cpu`` end to end: make evolve's genome on Warp against MuJoCo C
over its 100 final-test episodes, a resumed Warp evolution whose genome transfers to
MuJoCo C, ``lowg-evaluate`` and ``lowg-study run`` on Warp, the benchmark command, and
nothing of Warp without the flag. (That Warp's CPU device repeats a batch bit for bit is
``test/lowg_rover_sim/test_warp_physics.py``'s.)

``data/make_evolve_best.npz`` is ``make evolve``'s best genome, made from a clean clone of
commit ace3169 (its final test: median 1089.5399144109106, asserted below, so the file is
known to be that genome).
"""
import csv
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats
import yaml

from lowg_evolution.evaluate_cli import main as evaluate_main
from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_evolution.evolution import PURPOSE_FINAL
from lowg_evolution.evolve_cli import main as evolve_main
from lowg_evolution.study.cli import main as study_main
from lowg_rover_sim.tasks import make_task
from lowg_rover_sim.vec_env import BatchedMujocoVecEnv
from lowg_snn_controller import load_genome

MAKE_EVOLVE_GENOME = Path(__file__).resolve().parent / 'data' / 'make_evolve_best.npz'
MAKE_EVOLVE_MEDIAN = 1089.5399144109106
TOLERANCE = 0.02
"""The issue's agreement of mean and median (2 %)."""
FLOOR_FACTOR = 1.5
"""A statistic may differ by more than :data:`TOLERANCE` only within 1.5 times what a push
of the initial height by 0.1 um does to MuJoCo C itself over the same episodes (its chaos
floor: the gait is chaotic, so any float difference gives another sample of episodes).
Measured on 2026-12-24: the push moves C's median return by 2.7 % and its mean by 1.0 %;
Warp moves them by 2.4 % and 1.3 %."""
GAIT = ('distance_m', 'speed_mps', 'lateral_drift_m', 'energy_j', 'mean_action_sq',
        'airborne_fraction', 'max_tilt_rad')
SHORT = ['--task', 'moon', '--arch', 'snn', '--algo', 'de', '--population', '12',
         '--episodes', '2', '--epoch', '2', '--retest-episodes', '4', '--final-episodes', '8',
         '--steps', '100', '--seed', '2', '--no-progress', '--physics', 'warp',
         '--device', 'cpu']


class _PushedStart(BatchedMujocoVecEnv):
    """MuJoCo C with every episode's initial height raised by 0.1 um."""

    def _start_from(self, i, qpos, qvel):
        qpos = np.array(qpos, dtype=np.float64)
        qpos[2] += 1e-7
        super()._start_from(i, qpos, qvel)


def _pushed(task, n, **kwargs):
    return _PushedStart(make_task(task), n, **kwargs)


def _evaluate(genome, seeds, **kwargs):
    evaluator = BatchEvaluator('moon', genome.policy(), **kwargs)
    try:
        return evaluator.evaluate(genome.genome[None], seeds, gait=True)
    finally:
        evaluator.close()


def _relative(a: float, b: float) -> float:
    return abs(a - b) / abs(a)


def test_make_evolves_genome_on_warp_matches_mujoco_c_over_its_final_test():
    genome = load_genome(MAKE_EVOLVE_GENOME)
    seeds = episode_seeds(0, 0, 100, PURPOSE_FINAL)
    c = _evaluate(genome, seeds)
    assert np.median(c.returns) == MAKE_EVOLVE_MEDIAN  # it is make evolve's genome
    pushed = _evaluate(genome, seeds, env_factory=_pushed)
    warp = _evaluate(genome, seeds, physics='warp', device='cpu')
    assert not warp.failures.any() and not pushed.failures.any()

    def statistic(results, name, reduce):
        if name == 'return':
            return reduce(results.returns[0])
        return reduce(np.array([episode[name] for episode in results.gait[0]]))

    for name in ('return', *GAIT):
        reductions = (np.mean, np.median) if name == 'return' else (np.mean,)
        for reduce in reductions:
            reference = statistic(c, name, reduce)
            floor = _relative(reference, statistic(pushed, name, reduce))
            difference = _relative(reference, statistic(warp, name, reduce))
            assert difference <= max(TOLERANCE, FLOOR_FACTOR * floor), \
                (name, reduce.__name__, difference, floor)
        a, b = statistic(c, name, np.asarray), statistic(warp, name, np.asarray)
        assert stats.ttest_ind(a, b, equal_var=False).pvalue > 0.01, name
    verdicts = [[episode['verdict'] for episode in r.gait[0]] for r in (c, warp)]
    for verdict in ('walks', 'stands', 'falls'):
        assert abs(verdicts[0].count(verdict) - verdicts[1].count(verdict)) <= 5, verdict


@pytest.fixture(scope='module')
def warp_run(tmp_path_factory):
    """A Warp run of 1 generation, resumed to 2: it must finish as a run does."""
    out = tmp_path_factory.mktemp('warp') / 'run'
    assert evolve_main(SHORT + ['--generations', '1', '--out', str(out)]) == 0
    assert evolve_main(['--out', str(out), '--resume', '--generations', '2',
                        '--no-progress']) == 0
    return out


def _history(run: Path) -> list[dict]:
    with open(run / 'history.csv', encoding='utf-8') as stream:
        return list(csv.DictReader(stream))


def test_a_warp_evolution_transfers_to_mujoco_c(warp_run, capsys):
    config = yaml.safe_load((warp_run / 'config.yaml').read_text())
    assert config['physics'] == 'warp' and config['device'] == 'cpu'
    final = json.loads((warp_run / 'final.json').read_text())
    assert final['evolved_on'] == {'physics': 'warp', 'device': 'cpu', 'final_test_on': 'mujoco'}
    retest = float(_history(warp_run)[-1]['retest_best'])  # on Warp, its 4 re-test episodes
    assert _relative(retest, final['mean']) < 0.05  # the final test is MuJoCo C's
    # an ordinary genome file: lowg-evaluate without the flag is the final test, bit for bit
    capsys.readouterr()
    assert evaluate_main(['--genome', str(warp_run / 'best.npz'), '--final-test', '--seed', '2',
                          '--episodes', '8', '--steps', '100', '--json']) == 0
    (result,) = json.loads(capsys.readouterr().out.splitlines()[-1])['genomes'].values()
    assert result['returns'] == final['returns'] and result['physics'] == 'mujoco'
    # and on Warp, the same episodes within 5 %
    assert evaluate_main(['--genome', str(warp_run / 'best.npz'), '--final-test', '--seed', '2',
                          '--episodes', '8', '--steps', '100', '--json', '--physics', 'warp',
                          '--device', 'cpu']) == 0
    captured = capsys.readouterr()
    (on_warp,) = json.loads(captured.out.splitlines()[-1])['genomes'].values()
    assert on_warp['physics'] == 'warp' and on_warp['device'] == 'cpu'
    assert _relative(final['mean'], on_warp['mean']) < 0.05
    assert "Warp's CPU device: for tests" in captured.err


def test_a_resumed_warp_run_finishes_with_every_generation(warp_run):
    rows = _history(warp_run)
    assert [int(row['generation']) for row in rows] == [0, 1]
    assert rows[1]['retest_best'] != '' and int(rows[1]['evaluations']) > int(
        rows[0]['evaluations'])
    final = json.loads((warp_run / 'final.json').read_text())
    assert len(final['returns']) == 8 and final['failures'] == 0


def test_lowg_study_runs_a_study_on_warp(tmp_path, capsys):
    study = {'study': 'tiny_warp', 'title': 'a study on Warp', 'tasks': ['moon'],
             'archs': ['mlp'], 'algos': ['de'], 'seeds': [0],
             'protocol': {'generations': 1, 'population': 6, 'episodes': 1, 'epoch': 1,
                          'retest_episodes': 1, 'final_episodes': 2, 'early_stop': False,
                          'steps': 20},
             'hyper': {'de': {'couples': 1}}, 'presets': {'thesis': {}, 'quick': {}, 'smoke': {}},
             'tables': [],
             'comparisons': []}
    path = tmp_path / 'tiny_warp.yaml'
    path.write_text(yaml.safe_dump(study))
    out = tmp_path / 'study'
    assert study_main(['run', str(path), '--preset', 'smoke', '--out', str(out), '--jobs', '1',
                       '--no-progress', '--physics', 'warp', '--device', 'cpu']) == 0
    (run,) = (out / 'runs').iterdir()
    assert yaml.safe_load((run / 'config.yaml').read_text())['physics'] == 'warp'
    assert json.loads((run / 'final.json').read_text())['evolved_on']['physics'] == 'warp'
    # the same command again: the run is done on Warp, nothing runs again
    capsys.readouterr()
    assert study_main(['run', str(path), '--preset', 'smoke', '--out', str(out),
                       '--no-progress', '--physics', 'warp', '--device', 'cpu']) == 0
    assert '1 done, 0 to run' in capsys.readouterr().out


def test_without_the_flag_nothing_of_warp_is_imported(tmp_path):
    argv = ['--task', 'moon', '--population', '12', '--generations', '1', '--episodes', '1',
            '--final-episodes', '2', '--steps', '20', '--no-progress',
            '--out', str(tmp_path / 'run')]
    code = (f'import sys; from lowg_evolution.evolve_cli import main; code = main({argv!r}); '
            "assert not {'warp', 'mujoco_warp'} & set(sys.modules), 'warp imported'; "
            'sys.exit(code)')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert 'physics' not in yaml.safe_load((tmp_path / 'run' / 'config.yaml').read_text())


def test_warp_refusals_are_one_line(tmp_path, capsys):
    for argv, expected in (
            (['--physics', 'warp', '--ray', 'local'], '--ray evaluates on MuJoCo C'),
            (['--device', 'cuda'], 'null unless physics is warp'),
            (['--physics', 'warp', '--device', 'cuda:3'], 'CUDA device'),
            (['--physics', 'warp', '--task', 'ant'], 'warp steps the rover worlds')):
        assert evolve_main(['--out', str(tmp_path / 'r'), '--no-progress', *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert expected in err[-1] and 'Traceback' not in '\n'.join(err)


def test_the_benchmark_command_prints_both_rates_and_their_ratio(capsys):
    from lowg_evolution.tools.gpu_bench import main as bench_main

    assert bench_main(['--device', 'cpu', '--population', '3', '--episodes', '2', '--steps',
                       '20', '--mujoco', '--threads', '1']) == 0
    out = capsys.readouterr().out.splitlines()
    row = json.loads(out[-1])
    assert row['device'] == 'cpu' and not row['thesis_shape']
    assert row['warp_generation']['env_steps'] == 3 * 2 * 20
    assert row['warp_physics_only']['env_steps'] == 3 * 2 * 20
    ratio = row['warp_generation']['env_steps_per_s'] / row['warp_physics_only'][
        'env_steps_per_s']
    assert row['generation_to_physics_only'] == pytest.approx(ratio)
    assert row['warp_to_mujoco'] > 0 and 'an epoch of this shape' in '\n'.join(out)
