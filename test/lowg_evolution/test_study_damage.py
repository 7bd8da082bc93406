"""What a study file says is what it does (issue 22, part 5): tables and comparisons are
checked with the rest of the file before any run starts; a damaged bookkeeping file names
itself and blocks only what it must; a full disk is one line. (The bag's task:
tools/test_bag_task.py.)"""
import csv
import errno
import json
import os
from pathlib import Path
import shutil

import pytest
from tiny_study import TINY
import yaml

from lowg_evolution.study.cli import main
from lowg_evolution.study.spec import load_study
from lowg_rover_sim.base.typed_config import ConfigError

REPO = Path(__file__).resolve().parents[2]
# two runs of one configuration: a damaged one and one that must stay untouched
PAIR = {**TINY, 'archs': ['snn'], 'seeds': [0, 1], 'tables': [TINY['tables'][1]],
        'comparisons': []}


def study_file(directory: Path, data: dict) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / 'study.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1 and 'Traceback' not in err, err
    return lines[0]


# -- tables and comparisons, checked before any run ------------------------------------------

TABLE = TINY['tables'][0]  # rows algo, columns arch
CLAIM = TINY['comparisons'][0]  # by arch, order [snn, mlp], per algo


@pytest.mark.parametrize('change, message', [
    ({'tables': [{**TABLE, 'rows': 'colour'}]}, "rows: unknown field 'colour'"),
    ({'tables': [{**TABLE, 'columns': ['arch', 'sigma']}]}, "columns: unknown field 'sigma'"),
    ({'tables': [{**TABLE, 'rows': 'arch'}]}, 'arch in both rows and columns'),
    ({'tables': [{**TABLE, 'where': {'task': 'venus'}}]},
     "where: task 'venus' matches no run of the study"),
    ({'tables': [{**TABLE, 'where': {'arch': ['snn', 'rnn']}}]},
     "where: arch 'rnn' matches no run of the study"),
    ({'tables': [{**TABLE, 'where': {'colour': 'red'}}]}, "where: unknown field 'colour'"),
    ({'tables': [{**TABLE, 'where': {'seed': 7}}]}, 'where: seed 7 matches no run'),
    ({'comparisons': [{**CLAIM, 'order': ['snn', 'lstm']}]}, "order: unknown arch 'lstm'"),
    ({'comparisons': [{**CLAIM, 'order': ['snn', 'rnn']}]},
     'order: no run of the study has arch rnn'),
    ({'comparisons': [{**CLAIM, 'order': ['snn', 'snn']}]}, 'order lists a value twice'),
    ({'comparisons': [{**CLAIM, 'per': 'colour'}]}, 'per must be a field other than by'),
    ({'comparisons': [{**CLAIM, 'where': {'algo': 'ga'}}]},
     "where: algo 'ga' matches no run of the study"),
    ({'hyper': {'de': {'couples': 1}, 'ga': {'sigma': 0.1}}},
     'hyper for ga, an algorithm the study does not run'),
    ({'grid': {'nes': {'sigma': [0.01, 0.1]}}},
     'grid for nes, an algorithm the study does not run'),
    ({'presets': {'thesis': {}, 'quick': {'hyper': {'ga': {'elites': 2}}}, 'smoke': {}}},
     "preset 'quick': hyper for ga, an algorithm the preset does not run"),
])
def test_tables_comparisons_and_hyper_are_checked_before_any_run(tmp_path, capsys, change,
                                                                  message):
    path = study_file(tmp_path, {**TINY, **change})
    with pytest.raises(ConfigError) as error:
        load_study(path)
    assert message in str(error.value) and '\n' not in str(error.value), str(error.value)
    assert main(['run', str(path), '--preset', 'smoke', '--out', str(tmp_path / 'out')]) == 2
    assert message in one_line(capsys)
    assert not (tmp_path / 'out').exists()


def test_the_grid_fields_are_labels_and_their_values_are_checked(tmp_path):
    grid = {**TINY, 'grid': {'de': {'fitness': ['default', 'thesis']}},
            'tables': [{**TABLE, 'where': {'fitness': 'thesis'}, 'rows': ['fitness', 'algo']}],
            'comparisons': [{**CLAIM, 'where': {'fitness': 'default'}, 'per': 'fitness'}]}
    study = load_study(study_file(tmp_path / 'good', grid))
    assert study.label_fields == ['task', 'arch', 'algo', 'seed', 'fitness']
    walk = {**grid, 'tables': [{**TABLE, 'where': {'fitness': 'walk'}}]}  # a regime, unrun
    with pytest.raises(ConfigError, match="where: fitness 'walk' matches no run"):
        load_study(study_file(tmp_path / 'walk', walk))
    apart = {**grid, 'tables': [{**TABLE, 'where': {'fitness': 'thesis', 'arch': 'mlp',
                                                     'seed': 0}}]}
    load_study(study_file(tmp_path / 'apart', apart))  # each value and all together: runs
    # a preset may leave part of the study out; its empty tables are noted, not refused
    smaller = {**grid, 'presets': {'thesis': {}, 'quick': {}, 'smoke': {'archs': ['snn']}},
               'tables': [{**TABLE, 'name': 'MLP only', 'where': {'arch': 'mlp'}}],
               'comparisons': []}
    study = load_study(study_file(tmp_path / 'smaller', smaller))
    assert study.empty_in('thesis') == []
    assert study.empty_in('smoke') == ["table 'MLP only' (where arch=mlp)"]


def test_every_shipped_study_still_loads_with_its_tables_checked():
    for path in sorted((REPO / 'config' / 'studies').glob('*.yaml')):
        study = load_study(path)
        for preset in study.presets:
            assert study.empty_in(preset) == [], (path.name, preset)


# -- damaged bookkeeping files ---------------------------------------------------------------

@pytest.fixture(scope='module')
def finished_pair(tmp_path_factory):
    """The two-run study, run to its end and reported (the reference)."""
    root = tmp_path_factory.mktemp('pair')
    path = study_file(root, PAIR)
    out = root / 'out'
    assert main(['run', str(path), '--preset', 'smoke', '--out', str(out), '--jobs', '2',
                 '--no-progress']) == 0
    assert main(['report', str(out)]) == 0
    return path, out


@pytest.fixture
def pair(finished_pair, tmp_path):
    """A copy of the finished study to damage."""
    path, reference = finished_pair
    out = tmp_path / 'out'
    shutil.copytree(reference, out, ignore=shutil.ignore_patterns('.study.lock'))
    return path, out, reference


def results(out: Path) -> list[dict]:
    """results.csv without the provenance columns (a repair is a session of its own, at
    whatever state the tree is in while the suite runs)."""
    with open(out / 'results.csv', newline='') as stream:
        return [{k: v for k, v in row.items() if k not in ('commit', 'dirty')}
                for row in csv.DictReader(stream)]


def test_a_truncated_study_json_names_itself_and_run_writes_it_again(pair, capsys):
    path, out, reference = pair
    manifest = out / 'study.json'
    manifest.write_text(manifest.read_text()[:80])
    capsys.readouterr()
    for command in (['status', str(out)], ['report', str(out)]):
        assert main(command) == 2
        line = one_line(capsys)
        assert f'{manifest} is damaged (not JSON: ' in line, line
        assert 'lowg-study run STUDY.yaml --preset P' in line
    assert main(['run', str(path), '--preset', 'smoke', '--out', str(out),
                 '--no-progress']) == 0
    captured = capsys.readouterr()
    assert f'{manifest} is damaged' in captured.err and '2 done, 0 to run' in captured.out
    assert main(['status', str(out)]) == 0
    assert '2 runs: 2 done' in capsys.readouterr().out
    manifest.write_text(json.dumps({'study': 'tiny', 'preset': 'smoke', 'runs': [{}]}))
    assert main(['status', str(out)]) == 2
    assert 'is damaged (runs[0] is not a run entry)' in one_line(capsys)


def test_a_damaged_failures_json_is_a_warning_only(pair, capsys):
    _, out, reference = pair
    (out / 'failures.json').write_text('{"tiny": ')
    capsys.readouterr()
    assert main(['status', str(out)]) == 0
    captured = capsys.readouterr()
    assert f'{out / "failures.json"} is damaged' in captured.err
    assert '2 runs: 2 done' in captured.out
    assert main(['report', str(out)]) == 0
    assert results(out) == results(reference)


@pytest.mark.parametrize('damage', ['history row', 'history text', 'final.json',
                                    'final returns'])
def test_a_damaged_run_is_shown_damaged_alone_and_repaired(pair, capsys, damage):
    path, out, reference = pair
    victim = out / 'runs' / 'moon-snn-de-s1'
    history = victim / 'history.csv'
    if damage == 'history row':
        lines = history.read_text().splitlines()
        lines[2] = lines[2].replace(',', ',x', 1)
        history.write_text('\n'.join(lines) + '\n')
        name = 'history.csv'
    elif damage == 'history text':
        history.write_bytes(history.read_bytes()[:-7] + b'\xff\xfe,,\n')
        name = 'history.csv'
    elif damage == 'final.json':
        final = victim / 'final.json'
        final.write_text(final.read_text()[:50])
        name = 'final.json'
    else:
        final = victim / 'final.json'
        data = json.loads(final.read_text())
        data['returns'] = 'none'
        final.write_text(json.dumps(data))
        name = 'final.json'
    capsys.readouterr()
    assert main(['status', str(out)]) == 0
    status = capsys.readouterr().out
    assert 'moon-snn-de-s0  done' in status
    assert 'moon-snn-de-s1  damaged' in status and f'damaged {name}' in status, status
    assert '1 damaged' in status and 'pending' not in status.split('\n')[1]
    assert main(['report', str(out)]) == 0
    capsys.readouterr()
    rows = {row['run']: row for row in results(out)}
    assert rows['moon-snn-de-s0']['state'] == 'done'
    assert rows['moon-snn-de-s1']['state'] == 'damaged'
    assert rows['moon-snn-de-s1']['error'].startswith(f'damaged {name}')
    report = (out / 'report.md').read_text()
    assert f'- moon-snn-de-s1: damaged {name}' in report and '1 damaged' in report
    before = (out / 'runs' / 'moon-snn-de-s0' / 'final.json').stat().st_mtime_ns
    assert main(['run', str(path), '--preset', 'smoke', '--out', str(out),
                 '--no-progress']) == 0
    captured = capsys.readouterr()
    assert '1 done, 1 to run' in captured.out
    assert 'moon-snn-de-s1: repairing from its checkpoint: damaged ' + name in captured.err
    assert (out / 'runs' / 'moon-snn-de-s0' / 'final.json').stat().st_mtime_ns == before
    assert main(['report', str(out)]) == 0
    assert results(out) == results(reference)  # repaired to the same bits


# -- a full disk -----------------------------------------------------------------------------

def full_disk(monkeypatch, after: int = 0):
    real = os.fsync
    calls = []

    def fsync_on_a_full_disk(fd):  # fault injection: the disk is full after `after` writes
        calls.append(fd)
        if len(calls) > after:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)

    monkeypatch.setattr(os, 'fsync', fsync_on_a_full_disk)


def test_a_full_disk_at_the_start_of_run_is_one_line(tmp_path, capsys, monkeypatch):
    path = study_file(tmp_path, PAIR)
    full_disk(monkeypatch)
    assert main(['run', str(path), '--preset', 'smoke', '--out', str(tmp_path / 'out'),
                 '--no-progress']) == 1
    line = one_line(capsys)
    assert line.startswith('lowg-study: error: ') and 'No space left on device' in line
    assert 'study.json' in line


def test_a_full_disk_during_report_is_one_line(pair, capsys, monkeypatch):
    _, out, reference = pair
    full_disk(monkeypatch)
    capsys.readouterr()
    assert main(['report', str(out)]) == 1
    line = one_line(capsys)
    assert 'No space left on device' in line and 'cannot write' in line
    assert not [p.name for p in out.iterdir() if p.name.endswith('.tmp')]
    monkeypatch.undo()
    assert main(['report', str(out)]) == 0
    assert results(out) == results(reference)
