"""RayEvaluator on a private loopback Ray instance: the local evaluator's bits on the Moon
and on Ant, every socket of the Ray processes on loopback, slicing, refusals (issue 14)."""
import os
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_evolution.ray_cluster import LOOPBACK_ENV, QUIET_ENV, RayClusterError, RaySession
from lowg_evolution.ray_evaluation import plan_slices, RayEvaluator
from lowg_evolution.ray_fingerprint import fingerprint_mismatch, project_fingerprint
from lowg_rover_sim.tasks import make_task
from lowg_snn_controller import make_policy

os.environ.update(QUIET_ENV)  # before Ray is imported anywhere in this process
os.environ.update(LOOPBACK_ENV)
pytest.importorskip('ray')
import psutil  # noqa: E402 - Ray's own copy, on the path once ray is imported
from ray_sockets import bound, outside_loopback  # noqa: E402 - after ray

STEPS = 60
FIELDS = ('returns', 'lengths', 'failures')


@pytest.fixture(scope='module')
def session():
    session = RaySession('local', cpus=2)
    try:
        yield session
    finally:
        session.close()


def policy_for(task):
    spec = make_task(task)
    return make_policy('snn', spec.obs_dim, spec.act_dim)


def assert_same_bits(got, expected):
    for name in FIELDS:
        a, b = getattr(got, name), getattr(expected, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert np.array_equal(a, b), name


@pytest.mark.parametrize('task', ['moon', 'ant'])
def test_ray_local_gives_the_local_evaluators_bits(session, task):
    policy = policy_for(task)
    genomes = policy.init_genomes(np.random.default_rng(5), 5)
    seeds = episode_seeds(1, 0, 2)
    local = BatchEvaluator(task, policy, threads=1, steps=STEPS)
    evaluator = RayEvaluator(task, policy, session, steps=STEPS)
    try:
        assert len(evaluator.worker_pids) == 2
        expected = local.evaluate(genomes, seeds)
        for slices_per_worker in (1, 2, 3):  # 2, 4 and 5 slices (one per individual)
            evaluator.slices_per_worker = slices_per_worker
            assert_same_bits(evaluator.evaluate(genomes, seeds), expected)
        # one individual on many episodes (the final test): slices of its episodes
        many = episode_seeds(1, 0, 7, purpose=2)
        assert_same_bits(evaluator.evaluate(genomes[2:3], many),
                         local.evaluate(genomes[2:3], many))
        assert evaluator.retried_slices == 0 and evaluator.bytes_shipped > genomes.nbytes
    finally:
        evaluator.close()
        local.close()


def test_an_error_of_the_remote_evaluator_reaches_the_caller_as_itself(session):
    evaluator = RayEvaluator('moon', policy_for('ant'), session, steps=STEPS, workers=1)
    try:
        genomes = policy_for('ant').init_genomes(np.random.default_rng(0), 2)
        with pytest.raises(ValueError, match="the controller is built for obs .* task 'moon'"):
            evaluator.evaluate(genomes, [1])
    finally:
        evaluator.close()


def test_a_local_ray_instance_listens_on_loopback_only(session):
    policy = policy_for('moon')
    evaluator = RayEvaluator('moon', policy, session, steps=STEPS, workers=1)
    try:
        evaluator.evaluate(policy.init_genomes(np.random.default_rng(0), 2), [3])
        me = psutil.Process()
        processes = [me] + me.children(recursive=True)
        names = {p.pid: p.name() for p in processes}
        sockets = [(names[p.pid], c.laddr.ip) for p in processes for c in bound(p)]
        assert {'gcs_server', 'raylet'} <= set(names.values())
        assert any(name == 'gcs_server' for name, _ in sockets)  # the check saw real sockets
        assert outside_loopback(sockets) == []
        assert all(n['NodeManagerAddress'] == '127.0.0.1' for n in session.ray.nodes())
    finally:
        evaluator.close()


def test_slices_cover_every_row_once_in_order():
    for individuals, episodes, count in ((100, 15, 4), (100, 15, 7), (3, 5, 8), (1, 100, 4),
                                         (1, 2, 9), (5, 1, 12)):
        plan = plan_slices(individuals, episodes, count)
        cells = [(p, e) for rows, cols in plan for p in range(individuals)[rows]
                 for e in range(episodes)[cols]]
        assert cells == [(p, e) for p in range(individuals) for e in range(episodes)]
        assert all(rows.stop > rows.start and cols.stop > cols.start for rows, cols in plan)


def test_a_worker_that_cannot_import_the_project_or_differs_is_named_in_one_line():
    here = project_fingerprint()
    assert fingerprint_mismatch(here, dict(here), 'node a') is None
    other = {**here, 'mujoco': '0.0.1'}
    message = fingerprint_mismatch(here, other, 'node a (10.0.0.2)')
    assert 'mujoco 0.0.1 there' in message and '10.0.0.2' in message and '\n' not in message
    missing = fingerprint_mismatch(here, {'error': "ModuleNotFoundError: No module named "
                                          "'lowg_evolution'"}, 'node b')
    assert 'cannot import the project' in missing and 'node b' in missing


def test_an_unreachable_cluster_is_a_one_line_error_not_a_hang():
    with socket.socket() as probe:  # a port nothing listens on
        probe.bind(('127.0.0.1', 0))
        port = probe.getsockname()[1]
    start = time.monotonic()
    with pytest.raises(RayClusterError, match=f'cannot reach the Ray cluster at 127.0.0.1:{port}'):
        RaySession(f'127.0.0.1:{port}')
    assert time.monotonic() - start < 15
    with pytest.raises(RayClusterError, match='expected local, auto or HOST:PORT'):
        RaySession('somewhere')


def test_lowg_evolve_and_evaluate_say_in_one_line_that_the_cluster_is_unreachable(
        tmp_path, capsys):
    from lowg_evolution.evaluate_cli import main as evaluate
    from lowg_evolution.evolve_cli import main as evolve

    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        port = probe.getsockname()[1]
    assert evolve(['--population', '12', '--generations', '1', '--no-progress', '--ray',
                   f'127.0.0.1:{port}', '--out', str(tmp_path / 'run')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f'cannot reach the Ray cluster at 127.0.0.1:{port}' in err[0]
    assert not (tmp_path / 'run').exists()  # refused before the run directory is made
    assert evolve(['--ray', 'nowhere', '--out', str(tmp_path / 'other')]) == 2
    assert 'expected local, auto or HOST:PORT' in capsys.readouterr().err
    policy = policy_for('moon')
    from lowg_snn_controller import save_genome

    save_genome(tmp_path / 'g.npz', policy.init_genomes(np.random.default_rng(0), 1)[0],
                policy.description(), 'moon', 0.0)
    assert evaluate(['--genome', str(tmp_path / 'g.npz'), '--episodes', '2',
                     '--ray', f'127.0.0.1:{port}']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'cannot reach the Ray cluster' in err[0]


def test_without_ray_nothing_imports_ray(tmp_path):
    code = ('import sys\n'
            'from lowg_evolution.evolve_cli import main\n'
            f'rc = main(["--task", "moon", "--population", "12", "--generations", "1", '
            f'"--episodes", "1", "--steps", "10", "--threads", "1", "--no-progress", '
            f'"--out", {str(tmp_path / "run")!r}])\n'
            'assert rc == 0, rc\n'
            'print("ray" in sys.modules)\n')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] == 'False'
