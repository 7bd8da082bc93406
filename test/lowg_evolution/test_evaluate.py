"""lowg-evaluate: statistics, several genomes compared, bad genome files refused."""
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from lowg_evolution.evaluate_cli import main
from lowg_snn_controller import make_policy, save_genome

REPO = Path(__file__).resolve().parents[2]


def genome_file(path, seed):
    policy = make_policy('snn', 35, 13)
    genome = policy.init_genomes(np.random.default_rng(seed), 1)[0]
    save_genome(path, genome, policy.description(), 'moon', 0.0)
    return path


def test_json_reports_statistics_and_per_episode_returns(tmp_path, capsys):
    path = genome_file(tmp_path / 'a.npz', 0)
    args = ['--genome', str(path), '--episodes', '4', '--seed', '1', '--steps', '50', '--json']
    assert main(args) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    r = result['genomes'][str(path)]
    assert len(r['returns']) == 4 and len(r['episode_lengths']) == 4
    assert r['median'] == np.median(r['returns']) and r['task'] == 'moon'
    assert all(1 <= n <= 50 for n in r['episode_lengths'])
    assert main(args) == 0
    again = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert again == result   # deterministic for a seed


def test_several_genomes_are_compared_with_welch_and_a_box_plot(tmp_path, capsys):
    a, b = genome_file(tmp_path / 'a.npz', 0), genome_file(tmp_path / 'b.npz', 1)
    box = tmp_path / 'box.png'
    assert main(['--genome', str(a), str(b), '--episodes', '5', '--steps', '40', '--json',
                 '--boxplot', str(box)]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    (pair, p), = result['welch_p'].items()
    assert 0.0 <= p <= 1.0 and str(a) in pair and str(b) in pair
    assert box.stat().st_size > 1000


def test_a_bad_genome_file_is_one_line_and_a_non_zero_exit(tmp_path):
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(b'not a zip file at all')
    for path in (bad, tmp_path / 'missing.npz'):
        proc = subprocess.run([sys.executable, '-m', 'lowg_evolution.evaluate_cli', '--genome',
                               str(path), '--episodes', '2'], cwd=REPO, capture_output=True,
                              text=True, env={'PYTHONPATH': str(REPO), 'PATH': '/usr/bin'})
        assert proc.returncode != 0
        assert 'Traceback' not in proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and str(path.name) in lines[0], proc.stderr


def test_a_genome_for_another_task_is_refused(tmp_path, capsys):
    path = genome_file(tmp_path / 'a.npz', 0)
    assert main(['--genome', str(path), '--task', 'ant', '--episodes', '1']) == 2
    assert 'task' in capsys.readouterr().err


@pytest.mark.parametrize('extra', [['--graphs', '2'], ['--graph', '--graphs', '0']])
def test_graph_count_needs_graph_and_a_positive_count(tmp_path, capsys, extra):
    path = genome_file(tmp_path / 'g.npz', 0)
    assert main(['--genome', str(path), '--episodes', '1'] + extra) == 2
    assert '--graphs' in capsys.readouterr().err


def genome_for(path, task, seed=0):
    """A genome file of the rover's size (35 observations, 13 actions) for ``task``."""
    policy = make_policy('snn', 35, 13)
    genome = policy.init_genomes(np.random.default_rng(seed), 1)[0]
    save_genome(path, genome, policy.description(), task, 0.0)
    return path


def one_line(err: str) -> str:
    assert 'Traceback' not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize('extra, word', [
    (['--steps', '-5'], '--steps'), (['--steps', '0'], '--steps'),
    (['--threads', '0'], '--threads'), (['--seed', '-1'], '--seed'),
    (['--episodes', '0'], '--episodes'), (['--label', 'x', '--label', 'y'], '--label'),
])
def test_bad_arguments_are_refused_before_any_work(tmp_path, capsys, extra, word):
    path = genome_file(tmp_path / 'a.npz', 0)
    assert main(['--genome', str(path), '--episodes', '2', '--json'] + extra) == 2
    out, err = capsys.readouterr()
    assert word in one_line(err) and out == ''


def test_a_bad_boxplot_path_is_refused_before_the_evaluation(tmp_path, capsys):
    path = genome_file(tmp_path / 'a.npz', 0)
    for box in (tmp_path / 'no' / 'such' / 'dir.png', tmp_path):
        assert main(['--genome', str(path), '--episodes', '2', '--boxplot', str(box)]) == 2
        out, err = capsys.readouterr()
        assert '--boxplot' in one_line(err) and out == ''  # no table: nothing was run


def test_the_json_is_written_when_the_box_plot_fails(tmp_path, capsys, monkeypatch):
    import errno

    from lowg_evolution.study import figures

    def full_disk(*args, **kwargs):  # fault injection: the disk fills while plotting
        raise OSError(errno.ENOSPC, 'No space left on device')

    monkeypatch.setattr(figures, 'plot_boxes', full_disk)
    a, b = genome_file(tmp_path / 'a.npz', 0), genome_file(tmp_path / 'b.npz', 1)
    assert main(['--genome', str(a), str(b), '--episodes', '2', '--steps', '20', '--json',
                 '--boxplot', str(tmp_path / 'box.png')]) == 1
    out, err = capsys.readouterr()
    result = json.loads(out.strip().splitlines()[-1])
    assert len(result['genomes'][str(a)]['returns']) == 2
    assert 'No space left on device' in one_line(err)


def test_a_genome_of_the_same_size_for_another_task_is_refused(tmp_path, capsys):
    moon = genome_for(tmp_path / 'moon.npz', 'moon')
    assert main(['--genome', str(moon), '--task', 'mars', '--episodes', '1']) == 2
    line = one_line(capsys.readouterr().err)
    assert 'evolved on moon' in line and 'mars' in line and '--transfer' in line
    assert main(['--genome', str(moon), '--task', 'mars', '--transfer', '--episodes', '2',
                 '--steps', '20', '--json']) == 0
    out, err = capsys.readouterr()
    record = json.loads(out.strip().splitlines()[-1])['genomes'][str(moon)]
    assert record['task'] == 'mars' and record['evolved_on'] == 'moon'
    assert 'evolved on moon' in err


def test_genomes_of_different_tasks_are_not_run_on_the_first_ones_task(tmp_path, capsys):
    moon = genome_for(tmp_path / 'moon.npz', 'moon')
    mars = genome_for(tmp_path / 'mars.npz', 'mars')
    assert main(['--genome', str(moon), str(mars), '--episodes', '1']) == 2
    line = one_line(capsys.readouterr().err)
    assert 'moon' in line and 'mars' in line and '--task' in line


def test_welch_p_value_is_scipys_on_the_same_returns(tmp_path, capsys):
    from scipy import stats

    a, b = genome_file(tmp_path / 'a.npz', 0), genome_file(tmp_path / 'b.npz', 1)
    assert main(['--genome', str(a), str(b), '--episodes', '6', '--steps', '40',
                 '--json']) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    ra, rb = (result['genomes'][str(p)]['returns'] for p in (a, b))
    expected = stats.ttest_ind(ra, rb, equal_var=False).pvalue
    assert np.isfinite(expected)
    assert result['welch_p'][f'{a} vs {b}'] == pytest.approx(expected, rel=1e-12)


def test_one_box_per_genome_labelled_by_its_run_directory(tmp_path, capsys, monkeypatch):
    from lowg_evolution.study import figures

    paths = []
    for name, seed in (('ga_seed0', 0), ('de_seed0', 1), ('de_seed1', 2)):
        (tmp_path / 'runs' / name).mkdir(parents=True)
        paths.append(genome_file(tmp_path / 'runs' / name / 'best.npz', seed))
    boxes = {}
    real = figures.plot_boxes
    monkeypatch.setattr(figures, 'plot_boxes',
                        lambda returns, path, title: (boxes.update(returns),
                                                      real(returns, path, title)))
    box = tmp_path / 'box.png'
    args = ['--genome', *map(str, paths), '--episodes', '3', '--steps', '20', '--boxplot',
            str(box)]
    assert main(args) == 0
    assert list(boxes) == ['ga_seed0', 'de_seed0', 'de_seed1'] and box.stat().st_size > 1000
    assert all(len(v) == 3 for v in boxes.values())
    boxes.clear()
    assert main(args + ['--label', 'GA', '--label', 'DE 0', '--label', 'DE 1']) == 0
    assert list(boxes) == ['GA', 'DE 0', 'DE 1']
    capsys.readouterr()
