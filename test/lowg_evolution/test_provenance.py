"""Provenance (issue 22, part 1): what produced a run, recorded in its directory.

``collect()`` names the commit and the uncommitted changes of the source tree, the package
versions and the machine; every lowg-evolve run writes provenance.json after config.yaml,
and a resume appends its session.
"""
import json
from pathlib import Path
import subprocess

import numpy
import pytest

from lowg_evolution import provenance
from lowg_evolution.evolve_cli import main as evolve

REPO = Path(__file__).resolve().parents[2]


def git(root: Path, *args: str) -> str:
    return subprocess.run(['git', '-c', 'user.name=t', '-c', 'user.email=t@t', *args],
                          cwd=root, capture_output=True, text=True, check=True).stdout


def test_collect_names_this_checkout():
    info = provenance.collect()
    json.dumps(info)  # JSON-able
    assert info['commit'] == git(REPO, 'rev-parse', 'HEAD').strip()
    assert info['dirty'] == bool(git(REPO, 'status', '--porcelain').strip())
    assert (info['dirty_digest'] is None) == (not info['dirty'])
    assert info['packages']['numpy'] == numpy.__version__
    assert set(provenance.PACKAGES) <= set(info['packages'])
    assert info['packages']['lowg_rover_sim'] != 'not installed'
    assert info['machine']['cpus'] and info['machine']['hostname']
    assert info['time'].endswith('Z') and info['python']


def test_dirty_digest_follows_tracked_and_untracked_changes(tmp_path):
    git(tmp_path, 'init', '-q')
    (tmp_path / '.gitignore').write_text('ignored.txt\n')
    (tmp_path / 'a.py').write_text('x = 1\n')
    git(tmp_path, 'add', '.')
    git(tmp_path, 'commit', '-qm', 'one')
    clean = provenance.git_state(tmp_path)
    assert clean['commit'] == git(tmp_path, 'rev-parse', 'HEAD').strip()
    assert clean['dirty'] is False and clean['dirty_digest'] is None
    (tmp_path / 'ignored.txt').write_text('not part of the source')
    assert provenance.git_state(tmp_path)['dirty'] is False
    (tmp_path / 'a.py').write_text('x = 2\n')
    edited = provenance.git_state(tmp_path)
    assert edited['dirty'] is True and len(edited['dirty_digest']) == 64
    (tmp_path / 'new.py').write_text('y = 1\n')
    untracked = provenance.git_state(tmp_path)
    assert untracked['dirty_digest'] != edited['dirty_digest']
    (tmp_path / 'new.py').write_text('y = 2\n')  # an untracked file's content counts too
    assert provenance.git_state(tmp_path)['dirty_digest'] != untracked['dirty_digest']


def test_no_git_checkout_or_no_git_is_unknown(tmp_path, monkeypatch):
    assert provenance.git_state(tmp_path)['commit'] == 'unknown'

    def missing(*args, **kwargs):
        raise FileNotFoundError('git')

    monkeypatch.setattr(provenance.subprocess, 'run', missing)
    info = provenance.collect()
    assert info['commit'] == 'unknown' and info['dirty'] is None
    record = provenance.record([info])
    assert record['consistent'] is False and record['dirty'] is None


def test_record_flags_sessions_that_disagree():
    base = {'commit': 'a' * 40, 'dirty': False, 'python': '3.11.2',
            'packages': {'numpy': '2.0'}}
    assert provenance.record([base, dict(base)])['consistent'] is True
    other = provenance.record([base, {**base, 'commit': 'b' * 40}])
    assert other['consistent'] is False and other['commit'] == 'a' * 40 + '+' + 'b' * 40
    dirty = provenance.record([base, {**base, 'dirty': True}])
    assert dirty['dirty'] is True and dirty['consistent'] is False
    env = provenance.record([base, {**base, 'packages': {'numpy': '2.1'}}])
    assert env['consistent'] is False and 'environments' in env['problems'][0]
    assert provenance.record([base], unrecorded=True)['consistent'] is False


@pytest.fixture
def tiny(tmp_path):
    config = tmp_path / 'tiny.yaml'
    config.write_text('retest_episodes: 1\nfinal_episodes: 2\nearly_stop: false\n'
                      'hyper: {couples: 1}\n')
    return ['--config', str(config), '--task', 'moon', '--arch', 'mlp', '--algo', 'de',
            '--population', '6', '--episodes', '1', '--epoch', '2', '--steps', '20',
            '--seed', '3', '--threads', '1', '--no-progress']


def test_a_run_records_provenance_and_a_resume_appends_a_session(tiny, tmp_path):
    out = tmp_path / 'run'
    assert evolve([*tiny, '--generations', '1', '--out', str(out)]) == 0
    first = json.loads((out / 'provenance.json').read_text())
    head = git(REPO, 'rev-parse', 'HEAD').strip()
    assert first['commit'] == head and len(first['sessions']) == 1
    assert first['sessions'][0]['commit'] == head
    assert first['dirty'] == bool(git(REPO, 'status', '--porcelain').strip())
    assert first['consistent'] == (not first['dirty'])
    assert evolve(['--out', str(out), '--resume', '--generations', '2', '--no-progress']) == 0
    second = json.loads((out / 'provenance.json').read_text())
    assert len(second['sessions']) == 2 and second['sessions'][0] == first['sessions'][0]
    assert second['commit'] == head
    # a run resumed from before provenance existed says its first sessions are unknown
    (out / 'provenance.json').unlink()
    assert evolve(['--out', str(out), '--resume', '--generations', '3', '--no-progress']) == 0
    third = json.loads((out / 'provenance.json').read_text())
    assert len(third['sessions']) == 1 and third['consistent'] is False
    assert any('unrecorded' in p for p in third['problems'])
    # --force starts over: one session again
    assert evolve([*tiny, '--generations', '1', '--out', str(out), '--force']) == 0
    assert len(json.loads((out / 'provenance.json').read_text())['sessions']) == 1
