"""``lowg-evolve --ray local`` SIGKILLed in the middle of a run, then ``--resume`` on a fresh
Ray instance: the final best.npz equals an uninterrupted run's (issue 14 section 3)."""
import csv
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from lowg_evolution.evolve_cli import main
from lowg_evolution.ray_cluster import LOOPBACK_ENV, QUIET_ENV

os.environ.update(QUIET_ENV)
os.environ.update(LOOPBACK_ENV)
pytest.importorskip('ray')
import psutil  # noqa: E402 - Ray's own copy, on the path once ray is imported

RUN = ['--task', 'moon', '--arch', 'snn', '--algo', 'de', '--population', '12',
       '--generations', '12', '--episodes', '2', '--epoch', '4', '--steps', '60',
       '--seed', '4', '--threads', '2', '--no-early-stop', '--no-progress']
EVOLVE = [sys.executable, '-c', 'import sys; from lowg_evolution.evolve_cli import main; '
          'sys.exit(main())']


def rows(out: Path) -> int:
    try:
        with open(out / 'history.csv', encoding='utf-8') as stream:
            return len(list(csv.DictReader(stream)))
    except FileNotFoundError:
        return 0


def read_npz(path):
    with np.load(path, allow_pickle=False) as archive:
        return {k: archive[k] for k in archive.files}


def kill_tree(process: subprocess.Popen) -> list[str]:
    """SIGKILL the driver; return the names of its GCS and raylet processes still alive 10 s
    later. Every process it left (Ray's agents linger) is then killed by pid, so that
    nothing stays on the machine."""
    descendants = psutil.Process(process.pid).children(recursive=True)
    core = [p for p in descendants if p.name() in ('gcs_server', 'raylet')]
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    _, core_alive = psutil.wait_procs(core, timeout=10)
    names = []
    for leftover in descendants:
        try:
            if leftover in core_alive:
                names.append(leftover.name())
            leftover.kill()
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(descendants, timeout=10)
    return names


def test_the_driver_killed_then_resumed_on_a_fresh_ray_ends_with_the_same_best(tmp_path):
    assert main(RUN + ['--out', str(tmp_path / 'local')]) == 0
    out = tmp_path / 'ray'
    with open(tmp_path / 'first.log', 'w') as log:
        first = subprocess.Popen(EVOLVE + RUN + ['--ray', 'local', '--out', str(out)],
                                 stdout=log, stderr=subprocess.STDOUT)
        try:
            deadline = time.monotonic() + 240
            while rows(out) < 3 and first.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            assert first.poll() is None, (tmp_path / 'first.log').read_text()[-2000:]
        finally:
            leftovers = kill_tree(first)
    done_before = rows(out)
    assert 3 <= done_before < 12
    assert leftovers == []  # Ray's reaper ends the GCS and raylet of a driver that died
    resumed = subprocess.run(EVOLVE + ['--out', str(out), '--resume', '--ray', 'local',
                                       '--no-progress'],
                             capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert rows(out) == rows(tmp_path / 'local') == 12
    expected, got = read_npz(tmp_path / 'local' / 'best.npz'), read_npz(out / 'best.npz')
    assert sorted(got) == sorted(expected)
    for key in expected:
        assert np.array_equal(got[key], expected[key]), key
    assert (out / 'final.json').read_text() == (tmp_path / 'local' / 'final.json').read_text()
