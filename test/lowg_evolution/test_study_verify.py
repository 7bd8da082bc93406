"""Provenance in study reports and ``lowg-study verify`` (issue 22, part 1).

A report lists the commits, dirty flags and environments of its runs, warns when they
disagree or a run has none, and writes runs.json; ``verify`` regenerates a run from it and
compares it with results.csv, bit for bit. The study is the tiny test study, cut to two
runs of a few seconds.
"""
import csv
import json
from pathlib import Path
import shutil
import subprocess

import pytest
from test_study import lowg_study, study_file
from tiny_study import TINY
import yaml

from lowg_evolution.study.cli import main
from lowg_evolution.study.verify import select

REPO = Path(__file__).resolve().parents[2]
SMALL = {**TINY, 'seeds': [0],
         'protocol': {**TINY['protocol'], 'generations': 3, 'steps': 30, 'final_episodes': 4}}
RUNS = ('moon-snn-de-s0', 'moon-mlp-de-s0')


def head() -> str:
    return subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=REPO, capture_output=True,
                          text=True, check=True).stdout.strip()


@pytest.fixture(scope='module')
def study(tmp_path_factory):
    """The two runs, run and reported."""
    root = tmp_path_factory.mktemp('verify')
    out = root / 'out'
    run = lowg_study('run', study_file(root, SMALL), '--preset', 'smoke', '--out', out,
                     '--jobs', '2', '--no-progress')
    assert run.returncode == 0, run.stderr
    assert main(['report', str(out)]) == 0
    return out


def published(study: Path, directory: Path) -> Path:
    """A copy of the report's files, as docs/results/ holds them (no run directories)."""
    directory.mkdir()
    for name in ('results.csv', 'runs.json', 'report.md'):
        shutil.copy(study / name, directory / name)
    return directory


def test_the_report_records_provenance_and_writes_runs_json(study):
    rows = list(csv.DictReader(open(study / 'results.csv')))
    assert [r['run'] for r in rows] == list(RUNS)
    assert {r['commit'] for r in rows} == {head()}
    assert len({r['dirty'] for r in rows}) == 1 and rows[0]['dirty'] in ('true', 'false')
    runs = json.loads((study / 'runs.json').read_text())
    assert [r['name'] for r in runs['runs']] == list(RUNS)
    for entry in runs['runs']:
        directory = study / 'runs' / entry['name']
        assert entry['config'] == yaml.safe_load((directory / 'config.yaml').read_text())
        assert entry['provenance'] == json.loads((directory / 'provenance.json').read_text())
        assert entry['labels']['arch'] in ('snn', 'mlp') and entry['state'] == 'done'
        assert len(entry['history_best']) == 3 and len(entry['final_returns']) == 4
    report = (study / 'report.md').read_text()
    assert '## Provenance' in report and f'`{head()}`' in report and '- E1: Python ' in report


def test_a_run_without_provenance_or_from_a_dirty_tree_is_flagged(study, tmp_path):
    copy = tmp_path / 'study'
    shutil.copytree(study, copy)
    (copy / 'runs' / RUNS[0] / 'provenance.json').unlink()
    path = copy / 'runs' / RUNS[1] / 'provenance.json'
    record = json.loads(path.read_text())
    record['dirty'] = True
    record['sessions'][0]['dirty'] = True
    path.write_text(json.dumps(record))
    assert main(['report', str(copy)]) == 0
    lines = (copy / 'report.md').read_text().splitlines()
    warning = lines[2]
    assert warning.startswith('**WARNING: ')
    assert '1 of 2 finished run(s) have no provenance.json' in warning
    assert '1 run(s) came from a tree with uncommitted changes' in warning
    assert '| none (no provenance.json) | unknown |  | 1 |' in lines
    rows = {r['run']: r for r in csv.DictReader(open(copy / 'results.csv'))}
    assert (rows[RUNS[0]]['commit'], rows[RUNS[0]]['dirty']) == ('', '')
    assert rows[RUNS[1]]['dirty'] == 'true'


def test_verify_regenerates_a_run_bit_for_bit_and_names_a_tampered_column(study, tmp_path,
                                                                          capsys):
    report = published(study, tmp_path / 'report')
    assert main(['verify', str(report), '--run', RUNS[1], '--threads', '1']) == 0
    out = capsys.readouterr().out
    assert f'{RUNS[1]}: OK' in out and 'verified 1 run(s): 1 OK, 0 differ' in out
    text = (report / 'results.csv').read_text()
    rows = list(csv.DictReader(text.splitlines()))
    committed = rows[1]['median']
    tampered = repr(float(committed) + 1e-9)
    (report / 'results.csv').write_text(text.replace(committed, tampered))
    assert main(['verify', str(report), '--run', RUNS[1], '--threads', '1']) == 1
    out = capsys.readouterr().out
    assert f'{RUNS[1]}: DIFFERS' in out
    assert f'median: committed {tampered}, regenerated {committed}' in out


def test_verify_user_errors_are_one_line(study, tmp_path, capsys):
    report = published(study, tmp_path / 'report')
    assert main(['verify', str(report), '--run', 'nope']) == 2
    assert "no run 'nope' in the report" in capsys.readouterr().err
    (report / 'runs.json').unlink()
    assert main(['verify', str(report), '--all']) == 2
    err = capsys.readouterr().err
    assert 'predates provenance' in err and len(err.strip().splitlines()) == 1
    assert 'Traceback' not in err


def test_sample_draws_finished_runs_by_seed():
    entries = [{'name': f'r{i}', 'state': 'done' if i != 2 else 'failed', 'config': {}}
               for i in range(6)]
    entries = [{**e, 'config': {'task': 'moon'}} for e in entries]
    rows = {e['name']: {} for e in entries}
    picked = select(entries, rows, sample=3, seed=4)
    assert len(picked) == 3 and all(e['state'] == 'done' for e in picked)
    assert picked == select(entries, rows, sample=3, seed=4)
    assert len(select(entries, rows, every=True)) == 5
    assert len(select(entries, rows, sample=10)) == 5
