"""``lowg-study run --ray``: whole runs as Ray tasks, the same results.csv as without Ray
(issue 14 section 1), Ctrl-C checkpoints the runs under way, and an unreachable cluster is
refused in one line.

The study is tiny_study.py's test-only study (seconds per run). Each ``lowg-study``
runs in its own process, so the Ray instance it starts ends with it.
"""
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
from tiny_study import TINY
import yaml

from lowg_evolution.ray_cluster import LOOPBACK_ENV, QUIET_ENV

pytest.importorskip('ray')

ENV = {**os.environ, **QUIET_ENV, **LOOPBACK_ENV,
       'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': '29'}


def lowg_study(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'lowg_evolution.study.cli', *map(str, args)],
                          capture_output=True, text=True, env=ENV, timeout=240)


@pytest.fixture(scope='module')
def tiny(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp('study_ray') / 'tiny.yaml'  # one seed: two runs at a time
    path.write_text(yaml.safe_dump({**TINY, 'seeds': [0]}, sort_keys=False))
    return path


def test_ray_local_gives_the_results_of_a_run_without_ray(tiny):
    local, on_ray = tiny.parent / 'A', tiny.parent / 'B'
    for out, extra in ((local, []), (on_ray, ['--ray', 'local'])):
        run = lowg_study('run', tiny, '--preset', 'smoke', '--out', out, '--jobs', '2',
                         '--threads', '2', *extra)
        assert run.returncode == 0, run.stderr
        report = lowg_study('report', out)
        assert report.returncode == 0, report.stderr
    assert 'ray: 1 node(s), 2 CPUs' in run.stdout
    results = (on_ray / 'results.csv').read_bytes()
    assert results.count(b'\n') == 3 and results.count(b',done,') == 2
    assert results == (local / 'results.csv').read_bytes()
    again = lowg_study('run', tiny, '--preset', 'smoke', '--out', on_ray, '--ray', 'local')
    assert again.returncode == 0 and '2 runs, 2 done, 0 to run' in again.stdout, again.stderr
    assert 'ray:' not in again.stdout  # nothing to run: no Ray started


def test_an_unreachable_cluster_is_one_line_and_ray_is_not_imported_without_ray(tiny):
    run = lowg_study('run', tiny, '--preset', 'smoke', '--out', tiny.parent / 'C',
                     '--ray', '127.0.0.1:9')
    assert run.returncode == 2
    assert run.stderr.count('\n') == 1 and 'cannot reach the Ray cluster at 127.0.0.1:9' \
        in run.stderr, run.stderr
    assert not (tiny.parent / 'C').exists()  # refused before anything is written
    bad = lowg_study('run', tiny, '--preset', 'smoke', '--out', tiny.parent / 'D',
                     '--ray', 'nowhere')
    assert bad.returncode == 2 and 'expected local, auto or HOST:PORT' in bad.stderr
    assert not (tiny.parent / 'D').exists()  # refused before anything is written
    imports = subprocess.run([sys.executable, '-c', 'import sys; import lowg_evolution.study.cli;'
                              " print('ray' in sys.modules)"], capture_output=True, text=True,
                             env=ENV, timeout=60)
    assert imports.stdout.strip() == 'False', imports.stderr


def test_ctrl_c_checkpoints_the_run_under_way(tmp_path):
    long = {**TINY, 'archs': ['snn'], 'seeds': [0], 'comparisons': [],
            'protocol': {**TINY['protocol'], 'generations': 400}}
    path = tmp_path / 'long.yaml'
    path.write_text(yaml.safe_dump(long, sort_keys=False))
    run_dir = tmp_path / 'out' / 'runs' / 'moon-snn-de-s0'
    driver = subprocess.Popen([sys.executable, '-m', 'lowg_evolution.study.cli', 'run', path,
                               '--preset', 'smoke', '--out', tmp_path / 'out', '--ray',
                               'local', '--no-progress'], env=ENV, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (run_dir / 'checkpoint.npz').is_file() and time.monotonic() < deadline:
        time.sleep(0.2)
    driver.send_signal(signal.SIGINT)
    start = time.monotonic()
    _, err = driver.communicate(timeout=60)
    assert driver.returncode == 130 and 'interrupted; continue with the same command' in err
    assert time.monotonic() - start < 20  # the worker stopped on SIGINT, not killed at 30 s
    log = (tmp_path / 'out' / 'logs' / 'moon-snn-de-s0.log').read_text()
    assert 'stopped; the last finished generation is checkpointed' in log
    assert not (run_dir / 'final.json').is_file()
