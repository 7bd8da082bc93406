"""lowg-evolve: the protocol, its run directory, resume after SIGKILL, refusals."""
import csv
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from lowg_evolution.evolve_cli import main
from lowg_snn_controller import load_genome

REPO = Path(__file__).resolve().parents[2]
SMALL = ['--task', 'moon', '--arch', 'snn', '--population', '12', '--episodes', '2',
         '--epoch', '2', '--steps', '60', '--seed', '3', '--threads', '2', '--no-progress']


def run_cli(out, *extra):
    return main(SMALL + ['--out', str(out), *extra])


def test_a_run_leaves_its_directory(tmp_path, capsys):
    assert run_cli(tmp_path / 'run', '--algo', 'de', '--generations', '3') == 0
    run = tmp_path / 'run'
    for name in ('history.csv', 'best.npz', 'checkpoint.npz', 'config.yaml', 'fitness.png',
                 'final.json'):
        assert (run / name).is_file(), name
    rows = list(csv.DictReader(open(run / 'history.csv')))
    assert [int(r['generation']) for r in rows] == [0, 1, 2]
    assert {'best', 'mean', 'median', 'std', 'evaluations', 'env_steps', 'wall_s'} <= set(rows[0])
    assert rows[1]['retest_best'] != '' and rows[0]['retest_best'] == ''
    assert float(rows[0]['best']) >= float(rows[0]['mean'])
    final = json.loads((run / 'final.json').read_text())
    assert final['episodes'] == 100 and len(final['returns']) == 100
    assert final['median'] == pytest.approx(np.median(final['returns']))
    record = load_genome(run / 'best.npz')
    assert record.task == 'moon' and record.policy().arch == 'snn'
    assert 'final test on 100 episodes' in capsys.readouterr().out


@pytest.mark.parametrize('algo', ['ga', 'nes', 'cmaes'])
def test_every_algorithm_runs_the_protocol(tmp_path, algo):
    assert run_cli(tmp_path / algo, '--algo', algo, '--generations', '2') == 0
    assert load_genome(tmp_path / algo / 'best.npz').genome.size > 0


def test_existing_directory_is_not_overwritten_without_resume_or_force(tmp_path, capsys):
    assert run_cli(tmp_path / 'run', '--algo', 'ga', '--generations', '1') == 0
    capsys.readouterr()
    assert run_cli(tmp_path / 'run', '--algo', 'de', '--generations', '1') == 2
    err = capsys.readouterr().err
    assert 'different configuration' in err and '--force' in err and 'Traceback' not in err
    assert run_cli(tmp_path / 'run', '--algo', 'de', '--generations', '1', '--force') == 0


def test_bad_settings_are_refused_before_any_work(tmp_path, capsys):
    assert main(['--population', '4', '--algo', 'de', '--out', str(tmp_path / 'x')]) == 2
    assert 'population' in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()
    assert main(['--generations', '0', '--out', str(tmp_path / 'y')]) == 2


def test_ros_args_are_ignored(tmp_path):
    assert run_cli(tmp_path / 'r', '--algo', 'ga', '--generations', '1', '--ros-args', '-p',
                   'x:=1') == 0


def _spawn(out, generations):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.Popen([sys.executable, '-m', 'lowg_evolution.evolve_cli', *SMALL,
                             '--algo', 'de', '--generations', str(generations),
                             '--out', str(out)], env=env, cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def test_resume_after_sigkill_ends_with_the_same_best_genome(tmp_path):
    generations = 6
    assert run_cli(tmp_path / 'straight', '--algo', 'de', '--generations',
                   str(generations)) == 0
    killed = tmp_path / 'killed'
    proc = _spawn(killed, generations)
    deadline = time.time() + 120
    while time.time() < deadline:
        history = killed / 'history.csv'
        if history.exists() and len(history.read_text().splitlines()) >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len((killed / 'history.csv').read_text().splitlines()) - 1
    assert 2 <= done < generations, 'the run was not interrupted mid-way'
    assert main(SMALL + ['--algo', 'de', '--generations', str(generations), '--out',
                         str(killed), '--resume']) == 0
    a = load_genome(tmp_path / 'straight' / 'best.npz')
    b = load_genome(killed / 'best.npz')
    assert np.array_equal(a.genome, b.genome) and a.fitness == b.fitness
    rows_a = (tmp_path / 'straight' / 'history.csv').read_text().splitlines()
    rows_b = (killed / 'history.csv').read_text().splitlines()
    strip = [lambda r: r.split(',')[:7] + r.split(',')[8:]][0]   # wall_s differs
    assert [strip(r) for r in rows_a] == [strip(r) for r in rows_b]


def test_resume_refuses_a_different_configuration(tmp_path, capsys):
    assert run_cli(tmp_path / 'run', '--algo', 'ga', '--generations', '1') == 0
    capsys.readouterr()
    assert main(SMALL + ['--seed', '4', '--algo', 'ga', '--generations', '2', '--out',
                         str(tmp_path / 'run'), '--resume']) == 2
    assert 'differs in seed' in capsys.readouterr().err


def test_sigint_stops_cleanly_with_a_checkpoint(tmp_path):
    out = tmp_path / 'run'
    proc = _spawn(out, 200)
    deadline = time.time() + 120
    while time.time() < deadline and not (out / 'checkpoint.npz').exists():
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert b'--resume' in err and b'Traceback' not in err
    with np.load(out / 'checkpoint.npz', allow_pickle=False) as archive:
        assert int(archive['generation']) >= 1


def test_resume_needs_only_the_run_directory(tmp_path):
    assert run_cli(tmp_path / 'run', '--algo', 'ga', '--generations', '2') == 0
    assert main(['--out', str(tmp_path / 'run'), '--resume', '--generations', '3',
                 '--no-progress']) == 0
    rows = (tmp_path / 'run' / 'history.csv').read_text().splitlines()
    assert len(rows) == 1 + 3
