"""Faults on a two-node Ray cluster on loopback: a worker process SIGKILLed and a node
removed in the middle of a generation; each run still ends with the best.npz of an
uninterrupted local run, bit for bit (issue 14 section 3)."""
import os
import signal

import numpy as np
import pytest

from lowg_evolution.evaluation import BatchEvaluator
from lowg_evolution.evolution import Evolution
from lowg_evolution.ray_cluster import LOOPBACK_ENV, QUIET_ENV, RaySession
from lowg_evolution.ray_evaluation import RayEvaluator
from lowg_evolution.run_config import RunConfig

os.environ.update(QUIET_ENV)  # before Ray is imported anywhere in this process
os.environ.update(LOOPBACK_ENV)
pytest.importorskip('ray')
from ray.cluster_utils import Cluster  # noqa: E402

CONFIG = RunConfig(task='moon', arch='snn', algo='de', generations=3, population=12,
                   episodes=2, epoch=2, retest_episodes=2, final_episodes=4,
                   early_stop=False, seed=3, threads=1, steps=60)
NODE = dict(num_cpus=1, node_ip_address='127.0.0.1', object_store_memory=80 * 1024 * 1024)


@pytest.fixture(scope='module')
def cluster():
    cluster = Cluster(initialize_head=True,
                      head_node_args=dict(NODE, include_dashboard=False))
    try:
        cluster.add_node(**NODE)
        cluster.wait_for_nodes()
        session = RaySession(cluster.address)
        try:
            yield cluster, session
        finally:
            session.close()
    finally:
        cluster.shutdown()


@pytest.fixture(scope='module')
def uninterrupted(tmp_path_factory):
    """best.npz of the same run evaluated locally, in one process."""
    out = tmp_path_factory.mktemp('local')
    Evolution(CONFIG, out, evaluator_factory=lambda task, policy, cfg: BatchEvaluator(
        task, policy, threads=1, steps=cfg.steps)).run(progress=False)
    return read_npz(out / 'best.npz')


def read_npz(path):
    with np.load(path, allow_pickle=False) as archive:
        return {k: archive[k] for k in archive.files}


def assert_same_npz(got, expected):
    assert sorted(got) == sorted(expected)
    for key in expected:
        assert np.array_equal(got[key], expected[key]), key


def run_on_ray(session, out, on_submit):
    made = []

    def factory(task, policy, cfg):
        made.append(RayEvaluator(task, policy, session, steps=cfg.steps, on_submit=on_submit))
        return made[0]

    Evolution(CONFIG, out, evaluator_factory=factory).run(progress=False)
    return made[0]


def test_a_worker_killed_mid_generation_changes_no_bit(cluster, uninterrupted, tmp_path):
    _, session = cluster
    killed = []

    def kill_one(evaluator, index, pid, node):
        # generation 1, a slice just handed out while others are done or running
        if not killed and evaluator.evaluations == 2 and index == 2:
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    evaluator = run_on_ray(session, tmp_path, kill_one)
    assert killed and evaluator.retried_slices >= 1
    assert killed[0] not in evaluator.worker_pids
    assert_same_npz(read_npz(tmp_path / 'best.npz'), uninterrupted)


def test_a_node_removed_mid_generation_changes_no_bit(cluster, uninterrupted, tmp_path):
    cluster, session = cluster
    extra = cluster.add_node(**NODE)
    cluster.wait_for_nodes()
    removed = []

    def remove_node(evaluator, index, pid, node):
        if not removed and evaluator.evaluations == 2 and node == extra.node_id:
            cluster.remove_node(extra, allow_graceful=False)
            removed.append(node)

    evaluator = run_on_ray(session, tmp_path, remove_node)
    assert removed and evaluator.retried_slices >= 1
    assert extra.node_id not in evaluator.worker_nodes
    assert_same_npz(read_npz(tmp_path / 'best.npz'), uninterrupted)
