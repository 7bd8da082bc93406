"""One run per directory (issue 22 part 2): lowg-evolve holds an OS lock on its --out
while it works; a second one there (fresh, --force, --resume) is refused with one line
naming the holder's PID; a resume asking for fewer generations than done is refused."""
import fcntl
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from lowg_evolution.evolution import read_checkpoint
from lowg_evolution.evolve_cli import main
from lowg_evolution.run_lock import LOCK_NAME
from lowg_evolution.study.worker import LOCK_NAME as STUDY_LOCK_NAME

SMALL = ['--task', 'moon', '--arch', 'snn', '--algo', 'de', '--population', '12',
         '--episodes', '1', '--epoch', '2', '--steps', '20', '--threads', '1', '--no-early-stop',
         '--no-progress']
FOREVER = '1000000'  # generations: the run works until the test stops it


def evolve(out, *extra):
    return main(SMALL + ['--out', str(out), *extra])


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert 'Traceback' not in err
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1, err
    return lines[0]


def _files(out: Path) -> dict:
    return {p.name: p.read_bytes() for p in out.iterdir()}


def _command() -> list[str]:
    script = Path(sys.executable).parent / 'lowg-evolve'
    return [str(script)] if script.is_file() else [sys.executable, '-m',
                                                    'lowg_evolution.evolve_cli']


def _start(out: Path, *extra) -> subprocess.Popen:
    return subprocess.Popen([*_command(), *SMALL, '--out', str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _generation(out: Path) -> int:
    try:
        return int(read_checkpoint(out / 'checkpoint.npz')['generation'])
    except (ValueError, OSError):
        return -1


def _refusal(process: subprocess.Popen, holder: int, timeout_s: float = 120.0) -> str:
    _, err = process.communicate(timeout=timeout_s)
    lines = [line for line in err.strip().splitlines() if line]
    assert process.returncode == 2 and len(lines) == 1, err
    assert 'in use by another lowg-evolve' in lines[0] and f'PID {holder}' in lines[0], err
    return lines[0]


def test_two_processes_on_one_directory_one_runs_the_others_are_refused(tmp_path):
    out = tmp_path / 'run'  # not there yet: both starts create it
    seeds = {}
    processes = []
    try:
        for seed in ('1', '2'):
            process = _start(out, '--seed', seed, '--generations', FOREVER)
            seeds[process.pid] = int(seed)
            processes.append(process)
        deadline = time.monotonic() + 120.0
        while all(p.poll() is None for p in processes):
            assert time.monotonic() < deadline, 'both runs work in one directory'
            time.sleep(0.05)
        loser = next(p for p in processes if p.poll() is not None)
        winner = next(p for p in processes if p is not loser)
        _refusal(loser, winner.pid)
        while _generation(out) < 1:  # the winner works: generations checkpointed
            assert winner.poll() is None, winner.communicate()
            assert time.monotonic() < deadline, 'the winner wrote no generation'
            time.sleep(0.05)
        assert (out / LOCK_NAME).read_text().strip() == str(winner.pid)
        before = (out / 'config.yaml').read_bytes()
        others = [_start(out, '--seed', '3', '--generations', '2', '--force'),
                  _start(out, '--resume')]
        for other in others:
            _refusal(other, winner.pid)
        assert winner.poll() is None
        assert (out / 'config.yaml').read_bytes() == before
        winner.send_signal(signal.SIGINT)
        _, err = winner.communicate(timeout=60)
        assert winner.returncode == 130, err
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
                process.wait()
    seed = seeds[winner.pid]
    assert f'seed: {seed}\n' in (out / 'config.yaml').read_text()
    assert f'"seed": {seed},' in str(read_checkpoint(out / 'checkpoint.npz')['config'])
    assert not (out / LOCK_NAME).exists()  # removed on the way out


@pytest.fixture()
def held(tmp_path):
    """A run directory whose lock this test holds (as another process would), its file
    naming PID 4242."""
    out = tmp_path / 'run'
    out.mkdir()
    with open(out / LOCK_NAME, 'w') as stream:
        fcntl.flock(stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
        stream.write('4242\n')
        stream.flush()
        yield out


@pytest.mark.parametrize('extra', [[], ['--force'], ['--resume']])
def test_a_held_directory_is_refused_untouched(held, extra, capsys):
    (held / 'config.yaml').write_text('mine: 1\n')
    (held / 'best.npz').write_bytes(b'a genome')
    before = _files(held)
    assert evolve(held, '--generations', '1', *extra) == 2
    line = one_line_error(capsys)
    assert 'in use by another lowg-evolve (PID 4242)' in line
    assert _files(held) == before


def test_a_refused_run_leaves_no_directory_behind(tmp_path, capsys):
    parent = tmp_path / 'a'
    assert evolve(parent / 'b' / 'c', '--resume') == 2
    assert 'nothing to resume' in one_line_error(capsys)
    assert not parent.exists()


def test_a_lock_file_left_by_a_killed_run_blocks_nothing(tmp_path):
    out = tmp_path / 'run'
    out.mkdir()
    (out / LOCK_NAME).write_text('999999\n')  # its process is gone, and its flock with it
    assert evolve(out, '--generations', '1', '--seed', '1') == 0
    assert sorted(_files(out)) == sorted(['best.npz', 'checkpoint.npz', 'config.yaml',
                                          'final.json', 'fitness.png', 'history.csv',
                                          'population_fitness.npz']
                                         + [n for n in os.listdir(out)
                                            if n == 'provenance.json'])


def test_the_study_workers_lock_does_not_block_its_own_run(tmp_path):
    """The worker holds .study.lock and runs lowg-evolve in its own process: different
    files, independent locks, no deadlock."""
    out = tmp_path / 'run'
    out.mkdir()
    with open(out / STUDY_LOCK_NAME, 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        assert evolve(out, '--generations', '1', '--seed', '1') == 0
    assert not (out / LOCK_NAME).exists()


def test_resume_with_fewer_generations_than_done_is_refused(tmp_path, capsys):
    out = tmp_path / 'run'
    assert evolve(out, '--generations', '3', '--seed', '2') == 0
    before = _files(out)
    capsys.readouterr()
    assert main(['--out', str(out), '--resume', '--generations', '2', '--no-progress']) == 2
    line = one_line_error(capsys)
    assert '--generations 2 is below the 3 generations already done' in line
    assert _files(out) == before  # config.yaml still says 3
    assert main(['--out', str(out), '--resume', '--generations', '4', '--no-progress']) == 0
    assert int(read_checkpoint(out / 'checkpoint.npz')['generation']) == 4
