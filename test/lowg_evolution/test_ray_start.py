"""Where Ray's setup order matters (issue 14): ``lowg-evolve --ray auto`` against a cluster
that ``ray start --head`` left on this host, on loopback (the local evaluator's bits, every
socket on 127.0.0.1, and the driver finds the cluster by itself without the loopback
environment, which Ray reads at import and without which its driver dials the machine's
external address and hangs); and a session in a process that imported Ray first."""
import json
import os
from pathlib import Path
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest

from lowg_evolution.evolve_cli import main
from lowg_evolution.ray_cluster import LOOPBACK_ENV, QUIET_ENV

os.environ.update(QUIET_ENV)  # this process' own Ray (none here) would bind loopback
os.environ.update(LOOPBACK_ENV)
pytest.importorskip('ray')
import psutil  # noqa: E402 - Ray's own copy, on the path once ray is imported
from ray_sockets import outside_loopback  # noqa: E402 - after ray

RUN = ['--task', 'moon', '--arch', 'snn', '--algo', 'de', '--population', '12',
       '--generations', '2', '--episodes', '2', '--epoch', '2', '--steps', '60',
       '--seed', '3', '--threads', '2', '--no-progress']
RAY = Path(sys.executable).with_name('ray')


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def stop_tree(process: subprocess.Popen) -> None:
    """End ``ray start --block`` (SIGINT: it stops the processes it started, in about a
    second), then SIGKILL whatever of its tree is left."""
    try:
        tree = psutil.Process(process.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        tree = []
    process.send_signal(signal.SIGINT)
    try:
        process.wait(20)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(10)
    _, alive = psutil.wait_procs(tree, timeout=10)
    for member in alive:
        try:
            member.kill()
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(alive, timeout=10)


@pytest.fixture(scope='module')
def head():
    """A one-node cluster from ``ray start --head`` on 127.0.0.1, in a Ray temp dir of its
    own (short: Ray's socket paths must fit 107 bytes); yields (environment, process)."""
    if not RAY.exists():
        pytest.skip('no ray command beside this Python')
    temp = tempfile.mkdtemp(prefix='lowg_ray', dir='/tmp')
    env = {k: v for k, v in os.environ.items() if k not in ('RAY_ADDRESS', *LOOPBACK_ENV)}
    env.update(RAY_TMPDIR=temp, **QUIET_ENV)
    log = Path(temp) / 'ray_start.log'  # a file, not a pipe nobody reads while it blocks
    with open(log, 'wb') as stream:
        process = subprocess.Popen(
            [str(RAY), 'start', '--head', '--block', '--port', str(free_port()),
             '--node-ip-address', '127.0.0.1', '--include-dashboard', 'false', '--num-cpus',
             '2', '--disable-usage-stats'],
            env={**env, **LOOPBACK_ENV}, stdout=stream, stderr=subprocess.STDOUT)
    try:
        address_file = Path(temp) / 'ray' / 'ray_current_cluster'
        deadline = time.monotonic() + 120
        while not address_file.exists() and time.monotonic() < deadline:
            assert process.poll() is None, log.read_text(errors='replace')
            time.sleep(0.2)
        assert address_file.exists(), 'ray start wrote no ray_current_cluster in 120 s'
        yield env, process
    finally:
        stop_tree(process)
        shutil.rmtree(temp, ignore_errors=True)


def test_ray_auto_finds_the_started_cluster_and_gives_the_local_bits(head, tmp_path):
    env, process = head
    assert 'RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER' not in env and 'RAY_ADDRESS' not in env
    assert main(RUN + ['--out', str(tmp_path / 'local')]) == 0
    result = subprocess.run(
        [sys.executable, '-m', 'lowg_evolution.evolve_cli', *RUN, '--ray', 'auto',
         '--out', str(tmp_path / 'auto')], env=env, capture_output=True, text=True,
        timeout=240)
    assert result.returncode == 0, result.stderr
    assert '1 node(s)' in result.stderr
    for name in ('best.npz', 'population_fitness.npz'):
        with np.load(tmp_path / 'local' / name, allow_pickle=False) as expected, \
                np.load(tmp_path / 'auto' / name, allow_pickle=False) as got:
            assert expected.files == got.files
            for key in expected.files:
                assert expected[key].dtype == got[key].dtype, (name, key)
                assert expected[key].tobytes() == got[key].tobytes(), (name, key)


def _listening(member) -> list:
    """(name, ip) of every listening TCP and every UDP socket of ``member``; [] if it ended
    before it could be read. A process whose sockets cannot be read (AccessDenied) raises:
    what is not inspected is not passed as loopback."""
    try:
        name, connections = member.name(), member.net_connections('inet')
    except psutil.NoSuchProcess:
        return []
    return [(name, c.laddr.ip) for c in connections
            if c.status == psutil.CONN_LISTEN or c.type == socket.SOCK_DGRAM]


def test_the_started_cluster_listens_on_loopback_only(head):
    _, process = head
    tree = [psutil.Process(process.pid)] + psutil.Process(process.pid).children(recursive=True)
    sockets = [pair for member in tree for pair in _listening(member)]
    listening = {name for name, _ in sockets}
    # the cluster's servers were read (a check that saw nothing would pass anything)
    assert {'gcs_server', 'raylet'} <= listening, sorted(listening)
    assert outside_loopback(sockets) == []


def test_the_loopback_check_refuses_a_socket_on_another_address():
    sockets = [('gcs_server', '127.0.0.1'), ('raylet', '::1'), ('raylet', '0.0.0.0'),
               ('worker', '192.168.1.5'), ('worker', 'fe80::1%eth0')]
    assert outside_loopback(sockets) == [('raylet', '0.0.0.0'), ('worker', '192.168.1.5'),
                                         ('worker', 'fe80::1%eth0')]


def test_a_stale_or_missing_cluster_is_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != 'RAY_ADDRESS'}
    env['RAY_TMPDIR'] = str(tmp_path)
    command = [sys.executable, '-m', 'lowg_evolution.evolve_cli', *RUN, '--ray', 'auto',
               '--out', str(tmp_path / 'run')]
    missing = subprocess.run(command, env=env, capture_output=True, text=True, timeout=60)
    assert missing.returncode == 2
    assert 'no Ray cluster on this host' in missing.stderr and 'ray start --head' in \
        missing.stderr and 'Traceback' not in missing.stderr
    (tmp_path / 'ray').mkdir()
    (tmp_path / 'ray' / 'ray_current_cluster').write_text(f'127.0.0.1:{free_port()}\n')
    stale = subprocess.run(command, env=env, capture_output=True, text=True, timeout=60)
    assert stale.returncode == 2 and 'cannot reach the Ray cluster at 127.0.0.1' in \
        stale.stderr and 'ray_current_cluster' in stale.stderr
    assert not (tmp_path / 'run').exists()  # refused before the run directory is made


IMPORTED_FIRST = """
import json
import socket

import ray  # before lowg_evolution sets its loopback setting, as a notebook might
import numpy as np
import psutil
from lowg_evolution.ray_cluster import RaySession
from lowg_evolution.ray_evaluation import RayEvaluator
from lowg_rover_sim.tasks import make_task
from lowg_snn_controller import make_policy

spec = make_task('moon')
policy = make_policy('snn', spec.obs_dim, spec.act_dim)
evaluator = RayEvaluator('moon', policy, RaySession('local', cpus=2), own_session=True,
                         steps=20, workers=1)
evaluator.evaluate(policy.init_genomes(np.random.default_rng(0), 2), [3])
me = psutil.Process()
listening = set()
for process in [me] + me.children(recursive=True):
    try:
        listening |= {(process.name(), c.laddr.ip) for c in process.net_connections('inet')
                      if c.status == psutil.CONN_LISTEN or c.type == socket.SOCK_DGRAM}
    except (psutil.NoSuchProcess, psutil.AccessDenied):
        pass
print(json.dumps(sorted(listening)))
evaluator.close()
"""


def test_a_process_that_imported_ray_first_still_listens_on_loopback_only():
    env = {k: v for k, v in os.environ.items() if k not in ('RAY_ADDRESS', *LOOPBACK_ENV)}
    result = subprocess.run([sys.executable, '-c', IMPORTED_FIRST], env=env,
                            capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stderr
    listening = json.loads(result.stdout.strip().splitlines()[-1])
    assert any(name == 'gcs_server' for name, _ in listening)
    assert outside_loopback(listening) == []
