"""Evaluation through the ROS graph (sim and controller in separate processes): the same
returns as headless, genome swap checks, bad commands and bad parameters at the sim."""
import array
import math
import re
import time

import numpy as np
import pytest
from ros_helpers import Probe, snn_policy, TASK, wait_until

from lowg_evolution.evaluation import BatchEvaluator
from lowg_evolution.graph_evaluator import GraphEvaluator
from lowg_snn_controller import make_policy, save_genome

pytestmark = pytest.mark.ros
STEPS = 100
SEEDS = [11, 12]


@pytest.fixture(scope='module')
def policy():
    return snn_policy()


@pytest.fixture(scope='module')
def genomes(policy):
    return policy.init_genomes(np.random.default_rng(0), 2)


@pytest.fixture(scope='module')
def graph(policy):
    evaluator = GraphEvaluator(TASK, policy, steps=STEPS, timeout_s=20.0)
    yield evaluator
    codes = evaluator.close()
    assert codes == {'sim': 0, 'controller': 0}, codes


def test_graph_returns_equal_headless(graph, policy, genomes):
    headless = BatchEvaluator(TASK, policy, threads=1, steps=STEPS).evaluate(genomes, SEEDS)
    through_ros = graph.evaluate(genomes, SEEDS)
    relative = np.abs(through_ros.returns - headless.returns) / np.abs(headless.returns)
    print(f'max relative difference of the returns: {relative.max():.3g}')
    assert relative.max() <= 1e-9
    np.testing.assert_array_equal(through_ros.lengths, headless.lengths)
    np.testing.assert_array_equal(through_ros.failures, headless.failures)
    assert through_ros.returns.shape == (2, 2)
    # the second genome's episodes differ from the first's: the swap took effect
    assert not np.allclose(through_ros.returns[0], through_ros.returns[1])


def test_genome_swap_refused_with_reason(graph, tmp_path):
    wrong = make_policy('mlp', 35, 13)
    path = save_genome(tmp_path / 'mlp.npz', np.zeros(wrong.genome_size),
                       wrong.description(), TASK, 0.0)
    with pytest.raises(ValueError, match=r'genes, the running snn controller takes'):
        graph.client.swap_genome(path)
    broken = tmp_path / 'broken.npz'
    broken.write_bytes(b'not a genome')
    with pytest.raises(ValueError, match='not an npz'):
        graph.client.swap_genome(broken)


def test_genomes_of_the_wrong_size_rejected(graph):
    with pytest.raises(ValueError, match='expected'):
        graph.evaluate(np.zeros((1, 5)), SEEDS)


@pytest.mark.parametrize(('name', 'value', 'reason'), [
    ('episode_seed', -1, r'Parameter episode_seed out of range\. Min: 0, .*value: -1$'),
    ('real_time_factor', 0.0, r'Parameter real_time_factor out of range .*value: 0\.0$'),
    ('mode', 'realtime', r'Trying to set a read-only parameter: mode\.$'),
    ('max_steps', 'ten', r"Wrong parameter type, expected 'Type\.INTEGER' got 'Type\.STRING'$"),
], ids=['int-range', 'float-range', 'read-only', 'type'])
def test_sim_parameters_validated(graph, name, value, reason):
    """Each bad value is refused for its own reason (a range refusal does not pass for a
    read-only or a type refusal), naming the sim node and the parameter."""
    with pytest.raises(ValueError) as refused:
        graph.client._set_parameter(graph.client._set_sim, graph.client.sim, name, value)
    prefix = f'{graph.client.sim} refused {name}={value!r}: '
    message = str(refused.value)
    assert message.startswith(prefix), message
    assert re.match(reason, message[len(prefix):]), message


def _most_dropped(sim_log) -> int:
    """The largest '(N dropped so far)' the sim has logged (0 before any)."""
    counts = re.findall(r'\((\d+) dropped so far\)', sim_log.read_text())
    return max(map(int, counts), default=0)


def test_bad_commands_dropped_counted_and_sim_keeps_running(graph, genomes):
    from std_msgs.msg import Float64MultiArray

    before = graph.evaluate(genomes[:1], SEEDS[:1])
    probe = Probe()
    try:
        topic = f'{graph.client.namespace}/effort_controller/commands'  # the graph's own
        pub = probe.node.create_publisher(Float64MultiArray, topic, 10)
        wait_until(lambda: pub.get_subscription_count() > 0, 10, probe.spin, 'the sim')
        bad = [[1.0] * 12, [], [math.nan] + [0.0] * 12, [math.inf] * 13, [0.0] * 500]
        for data in bad:
            msg = Float64MultiArray()
            msg.data = array.array('d', data)
            pub.publish(msg)
        published = len(bad)
        sim_log = graph._dir / 'logs' / 'sim.log'
        deadline = time.monotonic() + 30.0
        # past the 1 s warning throttle, until a warning counts more than the bad batch (on a
        # loaded machine the batch may be handled late, and the next warning throttled)
        while _most_dropped(sim_log) <= len(bad):
            assert time.monotonic() < deadline, sim_log.read_text()
            probe.spin_for(1.2)
            msg = Float64MultiArray()
            msg.data = array.array('d', [math.nan] * 13)
            pub.publish(msg)
            published += 1
        probe.spin_for(0.2)
    finally:
        probe.close()
    after = graph.evaluate(genomes[:1], SEEDS[:1])
    np.testing.assert_array_equal(after.returns, before.returns)
    log = sim_log.read_text()
    assert f'dropped a command on {topic}: 12 values, expected 13' in log
    assert len(bad) < _most_dropped(sim_log) <= published, log
    assert 'Traceback' not in log


@pytest.mark.parametrize(('kwargs', 'message'), [
    ({'graphs': 0}, 'graphs must be an integer'),
    ({'graphs': 1.5}, 'graphs must be an integer'),
    ({'graphs': 2, 'attach': True}, 'graphs must be 1'),
])
def test_graph_count_validated(policy, kwargs, message):
    with pytest.raises(ValueError, match=message):
        GraphEvaluator(TASK, policy, **kwargs)


def test_namespace_must_be_absolute():
    from lowg_evolution.graph_supervisor import sim_command

    assert sim_command(TASK, namespace='/lowg_3')[-3:] == ['--ros-args', '-r', '__ns:=/lowg_3']
    with pytest.raises(ValueError, match='absolute'):
        sim_command(TASK, namespace='lowg_3')
