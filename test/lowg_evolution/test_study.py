"""lowg-study: the shipped studies validate, run + report, SIGKILL and restart, failures.

The runs here come from a tiny test-only study (seconds per run, mostly process start);
the shipped smoke presets are validated, not run (each takes a minute or two).
"""
import csv
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from tiny_study import TINY
import yaml

from lowg_evolution.study import records, stats
from lowg_evolution.study.cli import main
from lowg_evolution.study.spec import load_study
from lowg_rover_sim.base.typed_config import ConfigError

REPO = Path(__file__).resolve().parents[2]
STUDIES = sorted((REPO / 'config' / 'studies').glob('*.yaml'))
ENV = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': '25'}


def study_file(directory: Path, data: dict, name: str = 'tiny.yaml') -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def lowg_study(*args, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'lowg_evolution.study.cli', *map(str, args)],
                          capture_output=True, text=True, env=ENV, timeout=240, **kwargs)


@pytest.fixture(scope='module')
def finished(tmp_path_factory):
    """The tiny study run to its end without interruption, two runs at a time, reported."""
    root = tmp_path_factory.mktemp('study')
    path = study_file(root, TINY)
    out = root / 'out'
    run = lowg_study('run', path, '--preset', 'smoke', '--out', out, '--jobs', '2')
    assert run.returncode == 0, run.stderr
    report = lowg_study('report', out)
    assert report.returncode == 0, report.stderr
    return path, out, run


@pytest.mark.parametrize('path', STUDIES, ids=[p.stem for p in STUDIES])
def test_every_shipped_study_and_preset_validates(path):
    study = load_study(path)
    assert {'thesis', 'quick', 'smoke'} <= set(study.presets)
    for preset in study.presets:
        assert study.runs(preset), preset
    thesis = study.runs('thesis')
    for run in thesis:  # the thesis' protocol (4.4, 4.5), every generation run
        c = run.config
        assert (c['episodes'], c['retest_episodes'], c['final_episodes']) == (15, 30, 100)
        assert c['early_stop'] is False and c['steps'] is None
        if run.algo != 'nes' or path.stem != 'grid_search':
            assert c['population'] == 100
    generations = {'benchmarks': 400, 'low_gravity': 500, 'ceres_low_movement_cost': 100,
                   'grid_search': 50, 'epoch_timing': 100, 'thesis_question': 500,
                   'thesis_question_mars': 500, 'walk_question': 500,
                   'snn_ablation': 500}[path.stem]
    assert {r.config['generations'] for r in thesis} == {generations}


def test_the_thesis_grid_and_products():
    grid = load_study(REPO / 'config/studies/grid_search.yaml').runs('thesis')
    per_algo = {a: sum(r.algo == a for r in grid) for a in ('ga', 'nes', 'de')}
    assert per_algo == {'ga': 4 * 4 * 3, 'nes': 4 * 4 * 5, 'de': 4 * 3 * 5 * 2}  # Tables 2-4
    assert {r.config['population'] for r in grid if r.algo == 'nes'} == {30, 50, 100, 250}
    low_g = load_study(REPO / 'config/studies/low_gravity.yaml').runs('thesis')
    assert len(low_g) == 3 * 3 * 2
    assert 'moon-snn-de-s0' in {r.name for r in low_g}
    timing = load_study(REPO / 'config/studies/epoch_timing.yaml').runs('thesis')
    assert all(r.config['generations'] == r.config['epoch'] == 100 for r in timing)


def test_the_time_estimate_counts_what_each_algorithm_evaluates(tmp_path):
    """The env steps a run may take (the time estimate's unit): GA evaluates all but its
    elites anew, DE every trial; both re-test the population at each epoch's end. NES and
    CMA-ES evaluate their samples and re-test their centre every generation."""
    data = {**TINY, 'archs': ['snn'], 'algos': ['ga', 'de', 'nes', 'cmaes'], 'seeds': [0],
            'hyper': {'ga': {'elites': 2}, 'de': {'couples': 1}}, 'comparisons': []}
    runs = {r.algo: r for r in load_study(study_file(tmp_path, data)).runs('smoke')}
    # 4 generations of 6, 1 episode each, epochs of 2, 1 re-test episode, 8 final, 60 steps
    epochs = 2 * 6 * 1
    assert {a: r.budget_steps() // 60 for a, r in runs.items()} == {
        'ga': 4 * (6 - 2) + epochs + 8, 'de': 4 * 6 + epochs + 8,
        'nes': 4 * (6 + 1) + 8, 'cmaes': 4 * (6 + 1) + 8}
    assert runs['ga'].budget_steps(generations=2, final=False) == (2 * 4 + 6) * 60


def test_run_then_report(finished):
    path, out, run = finished
    assert '4 runs' in run.stdout and '2 at a time with 1 physics thread(s)' in run.stdout
    assert 'estimated time' in run.stdout
    assert all((out / 'runs' / n / 'final.json').is_file()
               for n in ('moon-snn-de-s0', 'moon-snn-de-s1', 'moon-mlp-de-s0', 'moon-mlp-de-s1'))
    rows = list(csv.DictReader(open(out / 'results.csv')))
    assert [r['run'] for r in rows] == ['moon-snn-de-s0', 'moon-snn-de-s1',
                                       'moon-mlp-de-s0', 'moon-mlp-de-s1']
    assert {r['state'] for r in rows} == {'done'} and {r['final_episodes'] for r in rows} == {'8'}
    final = records.final_result(out / 'runs' / 'moon-snn-de-s0')
    assert float(rows[0]['median']) == float(np.median(final['returns']))
    report = (out / 'report.md').read_text()
    for section in ('lowg-study run', 'lowg-study report', '- commit: ', '- machine: ',
                    '- date: ', "## The thesis' claims, tested", '## Table 8: the Moon',
                    '## Table 9: SNN', '## Initial populations', '## Time',
                    '(thesis 578.8)', '(thesis 20.8)', 'Comparability', 'across seeds',
                    '**SNN > MLP on the Moon with DE: ', '## Seeds', 'spread of the medians',
                    'Is the spiking controller ahead of the others?'):
        assert section in report, section
    assert ' ± ' in report  # two seeds: the spread across seeds beside the mean
    figures = [line.split('](')[1].rstrip(')') for line in report.splitlines()
               if line.startswith('![')]
    assert len(figures) >= 6
    for name in figures:
        assert (out / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n', name
    timing = list(csv.DictReader(open(out / 'timing.csv')))
    assert len(timing) == 4 and all(float(r['env_steps_per_s']) > 0 for r in timing)


def test_the_report_says_what_the_rovers_did(finished):
    _, out, _ = finished
    report = (out / 'report.md').read_text()
    assert 'What the rovers of Table 8 did' in report
    assert '| configuration | runs | speed (m/s) | body lengths/s |' in report
    assert '## What the best rovers do' in report
    rows = list(csv.DictReader(open(out / 'results.csv')))
    final = records.final_result(out / 'runs' / 'moon-snn-de-s0')
    summary = final['gait']['summary']
    assert rows[0]['fitness'] == 'default'
    assert float(rows[0]['speed_mps']) == summary['speed_mps']['median']
    assert sum(int(rows[0][v]) for v in ('walks', 'stands', 'falls', 'backwards')) == 8
    films = [line for line in report.splitlines()
             if line.startswith('| moon-snn-de | moon-snn-de-s')]
    assert len(films) == 1 and ('](filmstrip_moon_snn_de.png)' in films[0]
                                or 'not rendered' in films[0])


def test_status_and_a_finished_study_is_not_rerun(finished):
    path, out, _ = finished
    status = lowg_study('status', out)
    assert status.returncode == 0
    assert status.stdout.count(' done ') == 4 and '4 runs: 4 done' in status.stdout
    before = (out / 'runs' / 'moon-snn-de-s0' / 'final.json').stat().st_mtime_ns
    again = lowg_study('run', path, '--preset', 'smoke', '--out', out, '--no-progress')
    assert again.returncode == 0 and '4 done, 0 to run' in again.stdout
    assert (out / 'runs' / 'moon-snn-de-s0' / 'final.json').stat().st_mtime_ns == before


def test_sigkill_then_the_same_command_gives_the_same_results(finished, tmp_path):
    """Killed in its second run, then started again one run at a time: the same results,
    byte for byte, as the uninterrupted study (run two at a time, on other threads)."""
    path, reference, _ = finished
    out = tmp_path / 'out'
    command = [sys.executable, '-m', 'lowg_evolution.study.cli', 'run', str(path),
               '--preset', 'smoke', '--out', str(out), '--no-progress']
    victim = out / 'runs' / 'moon-snn-de-s1'  # the second run: killed in its middle
    process = subprocess.Popen(command, env=ENV, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not (victim / 'checkpoint.npz').is_file() and time.time() < deadline:
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert (victim / 'checkpoint.npz').is_file() and not (victim / 'final.json').is_file()
    deadline = time.time() + 10  # the worker dies with the study: nothing holds the run
    while records.is_running(victim) and time.time() < deadline:
        time.sleep(0.05)
    assert not records.is_running(victim)
    status = lowg_study('status', out)
    assert 'moon-snn-de-s0  done' in status.stdout and 'pending' in status.stdout
    again = subprocess.run(command, env=ENV, capture_output=True, text=True, timeout=240)
    assert again.returncode == 0, again.stderr
    assert '1 done, 3 to run' in again.stdout and 'moon-snn-de-s1: resuming' in again.stderr
    assert lowg_study('report', out).returncode == 0
    assert (out / 'results.csv').read_text() == (reference / 'results.csv').read_text()


def test_a_failing_run_is_reported_and_the_others_finish(tmp_path):
    data = {**TINY, 'archs': ['snn'], 'algos': ['ga', 'de'], 'seeds': [0],
            'hyper': {'de': {'couples': 5}},  # DE needs 11 individuals, the study gives 6
            'comparisons': []}
    path = study_file(tmp_path, data)
    out = tmp_path / 'out'
    run = lowg_study('run', path, '--preset', 'smoke', '--out', out, '--no-progress')
    assert run.returncode == 1
    assert 'moon-snn-de-s0: FAILED' in run.stderr and 'population must be >= 11' in run.stderr
    assert (out / 'runs' / 'moon-snn-ga-s0' / 'final.json').is_file()
    assert 'population must be >= 11' in records.read_failures(out)['moon-snn-de-s0']
    assert lowg_study('report', out).returncode == 0
    rows = {r['run']: r for r in csv.DictReader(open(out / 'results.csv'))}
    assert rows['moon-snn-ga-s0']['state'] == 'done'
    assert rows['moon-snn-de-s0']['state'] == 'failed'
    assert 'population must be >= 11' in rows['moon-snn-de-s0']['error']
    assert 'moon-snn-de-s0: failed: ' in (out / 'report.md').read_text()
    status = lowg_study('status', out)
    assert 'moon-snn-de-s0  failed' in status.stdout


@pytest.mark.parametrize('change, message', [
    ({'tasks': ['venus']}, "unknown task 'venus' in tasks"),
    ({'presets': {'thesis': {}, 'quick': {}}}, 'missing preset(s) smoke'),
    ({'protocol': {**TINY['protocol'], 'population': 0}}, 'population'),
    ({'protocol': {**TINY['protocol'], 'generation': 3}}, 'unknown field(s) generation'),
    ({'presets': {'thesis': {}, 'quick': {'episodes': -1}, 'smoke': {}}}, "preset 'quick'"),
    ({'presets': {'thesis': {}, 'quick': {}, 'smoke': {'sigma': 1}}}, 'unknown setting(s) sigma'),
    ({'hyper': {'de': {'scale': 0.5}}}, "unknown hyperparameter(s) for 'de': scale"),
    ({'seeds': [0, 0]}, 'lists a value twice'),
    ({'colour': 'red'}, "unknown key 'colour'"),
])
def test_bad_studies_are_refused_in_one_line(tmp_path, capsys, change, message):
    path = study_file(tmp_path, {**TINY, **change})
    with pytest.raises(ConfigError) as error:
        load_study(path)
    assert message in str(error.value) and '\n' not in str(error.value)
    assert main(['run', str(path), '--preset', 'smoke', '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and 'Traceback' not in err
    assert not (tmp_path / 'out').exists()


def test_an_unknown_preset_or_a_missing_file_is_refused(tmp_path, capsys):
    path = study_file(tmp_path, TINY)
    assert main(['run', str(path), '--preset', 'huge', '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert "unknown preset 'huge'" in err and len(err.strip().splitlines()) == 1
    assert main(['run', str(tmp_path / 'nope.yaml'), '--preset', 'smoke', '--out',
                 str(tmp_path / 'out')]) == 2
    assert 'does not exist' in capsys.readouterr().err
    assert main(['status', str(tmp_path / 'empty')]) == 2
    assert 'holds no study' in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()


def test_welch_verdicts():
    rng = np.random.default_rng(0)
    high, low = rng.normal(500, 20, 100), rng.normal(-100, 200, 100)
    assert stats.verdict(['SNN', 'MLP'], [high, low])['holds']
    reversed_ = stats.verdict(['MLP', 'SNN'], [low, high])
    assert not reversed_['holds'] and 'reversed' in reversed_['pairs'][0]
    same = rng.normal(500, 20, 100)
    assert not stats.verdict(['DE', 'GA'], [high, same])['holds']
    assert stats.verdict(['DE', 'GA'], [high, same], 'no_difference')['holds']
    three = stats.verdict(['A', 'B', 'C'], [high, low, low - 1000])
    assert three['holds'] and three['leader'] and len(three['pairs']) == 2
    p = stats.welch(high, low)
    from scipy.stats import ttest_ind

    assert p == ttest_ind(high, low, equal_var=False).pvalue


def test_a_directory_of_another_study_or_in_use_is_refused(tmp_path, capsys):
    import fcntl
    import json

    path = study_file(tmp_path, TINY)
    other = tmp_path / 'other'
    other.mkdir()
    (other / 'study.json').write_text(json.dumps({'study': 'low_gravity', 'preset': 'quick',
                                                  'runs': []}))
    assert main(['run', str(path), '--preset', 'smoke', '--out', str(other)]) == 2
    assert "holds study 'low_gravity' preset 'quick'" in capsys.readouterr().err
    busy = tmp_path / 'busy'
    busy.mkdir()
    with open(busy / '.study.lock', 'w') as lock:  # as a running lowg-study holds it
        fcntl.flock(lock, fcntl.LOCK_EX)
        assert main(['run', str(path), '--preset', 'smoke', '--out', str(busy)]) == 2
    assert 'another lowg-study run is working in' in capsys.readouterr().err
    assert not (busy / 'runs').exists()
