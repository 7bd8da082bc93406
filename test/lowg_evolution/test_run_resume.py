"""Interrupt lowg-evolve where it breaks and resume: every algorithm ends with the files of
a run never interrupted, bit for bit (issue 15: SIGKILL for ga, nes, de, cmaes; SIGINT in
generation 0)."""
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

REPO = Path(__file__).resolve().parents[2]
GENERATIONS = 10


@pytest.fixture(scope='module')
def tiny(tmp_path_factory):
    """The command line of a run of seconds: small population, short episodes, small tests."""
    config = tmp_path_factory.mktemp('config') / 'tiny.yaml'
    config.write_text('retest_episodes: 4\nfinal_episodes: 10\nearly_stop: false\n')
    return ['--config', str(config), '--task', 'moon', '--arch', 'snn', '--population', '12',
            '--episodes', '2', '--epoch', '3', '--steps', '40', '--seed', '5', '--threads',
            '2', '--no-progress']


def spawn(tiny: list, out: Path, algo: str, generations: int) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.Popen([sys.executable, '-m', 'lowg_evolution.evolve_cli', *tiny,
                             '--algo', algo, '--generations', str(generations),
                             '--out', str(out)], env=env, cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            # a shell's background job inherits SIGINT ignored, and
                            # Python then raises no KeyboardInterrupt: as in a terminal
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def wait_for(condition, what: str, timeout_s: float = 180.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.01)


def generations_done(out: Path) -> int:
    try:
        return len((out / 'history.csv').read_text().splitlines()) - 1
    except FileNotFoundError:
        return 0


def npz_arrays(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as archive:
        return {k: archive[k] for k in archive.files}


def assert_same_run(a: Path, b: Path) -> None:
    """best.npz and population_fitness.npz bit for bit, history.csv but its wall times,
    final.json equal."""
    for name in ('best.npz', 'population_fitness.npz'):
        x, y = npz_arrays(a / name), npz_arrays(b / name)
        assert x.keys() == y.keys(), name
        for key in x:
            assert x[key].dtype == y[key].dtype and x[key].tobytes() == y[key].tobytes(), \
                f'{name}:{key}'

    def without_wall_time(path):
        lines = [line.split(',') for line in path.read_text().splitlines()]
        column = lines[0].index('wall_s')
        return [line[:column] + line[column + 1:] for line in lines]
    assert without_wall_time(a / 'history.csv') == without_wall_time(b / 'history.csv')
    assert json.loads((a / 'final.json').read_text()) == \
        json.loads((b / 'final.json').read_text())


@pytest.fixture(scope='module')
def straight_runs(tmp_path_factory, tiny):
    """The uninterrupted run of each algorithm, made once."""
    root = tmp_path_factory.mktemp('straight')
    runs = {}

    def get(algo):
        if algo not in runs:
            assert main(tiny + ['--algo', algo, '--generations', str(GENERATIONS),
                                '--out', str(root / algo)]) == 0
            runs[algo] = root / algo
        return runs[algo]
    return get


@pytest.mark.parametrize('algo', ['ga', 'nes', 'de', 'cmaes'])
def test_sigkill_then_resume_gives_the_uninterrupted_run(tmp_path, tiny, straight_runs, algo):
    straight = straight_runs(algo)
    killed = tmp_path / 'killed'
    proc = spawn(tiny, killed, algo, GENERATIONS)
    try:
        wait_for(lambda: generations_done(killed) >= 2 or proc.poll() is not None,
                 'two generations')
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    done = generations_done(killed)
    assert 2 <= done < GENERATIONS, f'the run was not interrupted mid-way ({done} done)'
    assert not (killed / 'final.json').exists()
    assert main(tiny + ['--algo', algo, '--generations', str(GENERATIONS), '--out',
                        str(killed), '--resume']) == 0
    assert_same_run(straight, killed)


def test_sigint_in_generation_0_then_resume(tmp_path, tiny, straight_runs):
    out = tmp_path / 'run'
    proc = spawn(tiny, out, 'de', GENERATIONS)
    try:
        wait_for(lambda: (out / 'config.yaml').exists() or proc.poll() is not None,
                 'the run to start')
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err.decode()
    assert b'--resume' in err and b'Traceback' not in err
    assert generations_done(out) == 0, 'the SIGINT came after generation 0'
    assert main(tiny + ['--algo', 'de', '--generations', str(GENERATIONS), '--out', str(out),
                        '--resume']) == 0
    assert_same_run(straight_runs('de'), out)
