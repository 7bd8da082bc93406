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
