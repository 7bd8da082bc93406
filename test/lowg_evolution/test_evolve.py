"""lowg-evolve: the protocol of every algorithm, its run directory, SIGINT, refusals.

Resume after SIGKILL (every algorithm) and SIGINT in generation 0: test_run_resume.py;
the run directory's refusals and repairs: test_run_dir.py."""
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

from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_evolution.evolution import PURPOSE_FINAL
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
                 'final.json', 'population_fitness.npz'):
        assert (run / name).is_file(), name
    rows = list(csv.DictReader(open(run / 'history.csv')))
    assert [int(r['generation']) for r in rows] == [0, 1, 2]
    assert {'best', 'mean', 'median', 'std', 'evaluations', 'env_steps', 'wall_s'} <= set(rows[0])
    assert rows[1]['retest_best'] != '' and rows[0]['retest_best'] == ''
    final = json.loads((run / 'final.json').read_text())
    assert final['episodes'] == 100 and len(final['returns']) == 100
    assert final['median'] == pytest.approx(np.median(final['returns']))
    record = load_genome(run / 'best.npz')
    assert record.task == 'moon' and record.policy().arch == 'snn'
    assert 'final test on 100 episodes' in capsys.readouterr().out


@pytest.mark.parametrize('interval_s, plotted_after', [
    (0.0, [1, 2, 3]),  # generation 0, the epoch's end (2), the last generation
    (3600.0, [3]),     # a run shorter than the interval: once, at its end
])
def test_fitness_png_is_redrawn_at_most_every_interval(tmp_path, monkeypatch, interval_s,
                                                        plotted_after):
    import lowg_evolution.evolution as evolution
    import lowg_evolution.run_dir as run_dir

    plotted, plot = [], run_dir.RunDirectory.plot
    monkeypatch.setattr(evolution, 'PLOT_INTERVAL_S', interval_s)
    monkeypatch.setattr(run_dir.RunDirectory, 'plot',
                        lambda self, rows: plotted.append(len(rows)) or plot(self, rows))
    assert run_cli(tmp_path / 'run', '--algo', 'de', '--generations', '3',
                   '--final-episodes', '2') == 0
    assert plotted == plotted_after
    assert (tmp_path / 'run' / 'fitness.png').is_file()


# Evaluations after each of 3 generations (population 12, epoch 2): GA evaluates its 11
# mutants (the elite's fitness is known), DE its 12 trials, NES/CMA-ES their 12 samples and
# the new centre (on the re-test episodes; NES's first centre is the best of the initial
# population, whose fitness is known); generation 1 ends an epoch, which re-tests the
# whole population (GA, DE: 12; NES, CMA-ES: the centre) (thesis 4.4).
EVALUATIONS = {'ga': [12, 35, 46], 'de': [12, 36, 48], 'nes': [12, 25, 38],
               'cmaes': [13, 26, 39]}


@pytest.mark.parametrize('algo', ['ga', 'de', 'nes', 'cmaes'])
def test_every_algorithm_runs_the_protocol(tmp_path, algo):
    run = tmp_path / algo
    assert run_cli(run, '--algo', algo, '--generations', '3') == 0
    rows = list(csv.DictReader(open(run / 'history.csv')))
    assert [int(r['evaluations']) for r in rows] == EVALUATIONS[algo]
    steps = [int(r['env_steps']) for r in rows]
    assert 0 < steps[0] < steps[1] < steps[2] <= 60 * (2 * 12 * 3 + 30 * 12 * 3)
    assert rows[1]['retest_best'] != '' and np.isfinite(float(rows[1]['retest_best']))
    with np.load(run / 'population_fitness.npz', allow_pickle=False) as saved:
        told = saved['fitness']
    assert told.shape == (3, 12) and np.isfinite(told).all()
    record = load_genome(run / 'best.npz')
    assert record.task == 'moon' and record.policy().arch == 'snn'
    if algo in ('ga', 'de'):  # the best of the population after selection
        assert record.fitness == float(rows[-1]['best'])
    else:  # the best of the centre and the last samples
        assert record.fitness >= told[-1].max()
    # the final test ran best.npz's genome on the final test's episodes
    final = json.loads((run / 'final.json').read_text())
    evaluator = BatchEvaluator('moon', record.policy(), threads=2, steps=60)
    again = evaluator.evaluate(record.genome[None], episode_seeds(3, 0, 100, PURPOSE_FINAL))
    evaluator.close()
    assert final['returns'] == again.returns[0].tolist()
    assert final['episode_lengths'] == again.lengths[0].tolist()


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
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            # a shell's background job inherits SIGINT ignored, and
                            # Python then raises no KeyboardInterrupt: as in a terminal
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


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
    history = out / 'history.csv'
    while time.time() < deadline and not (
            history.exists() and len(history.read_text().splitlines()) >= 2):
        time.sleep(0.05)  # until a generation is done: the header alone is generation 0
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()
    assert b'--resume' in err and b'Traceback' not in err
    with np.load(out / 'checkpoint.npz', allow_pickle=False) as archive:
        done = int(archive['generation'])
    assert 1 <= done < 200
    assert len((out / 'history.csv').read_text().splitlines()) == 1 + done


def test_ctrl_c_while_a_generation_is_saved_waits_for_its_checkpoint(tmp_path, monkeypatch):
    import lowg_evolution.run_dir as run_dir_module

    write_history = run_dir_module.write_history

    def write_then_interrupt(path, rows):  # Ctrl-C between history.csv and checkpoint.npz
        write_history(path, rows)
        signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(run_dir_module, 'write_history', write_then_interrupt)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        assert run_cli(tmp_path / 'run', '--algo', 'de', '--generations', '5') == 130
    finally:
        signal.signal(signal.SIGINT, previous)
    with np.load(tmp_path / 'run' / 'checkpoint.npz', allow_pickle=False) as archive:
        assert int(archive['generation']) == 1
    assert len((tmp_path / 'run' / 'history.csv').read_text().splitlines()) == 2


def test_resume_needs_only_the_run_directory(tmp_path):
    assert run_cli(tmp_path / 'run', '--algo', 'ga', '--generations', '2') == 0
    assert main(['--out', str(tmp_path / 'run'), '--resume', '--generations', '3',
                 '--no-progress']) == 0
    rows = (tmp_path / 'run' / 'history.csv').read_text().splitlines()
    assert len(rows) == 1 + 3
