"""Each running node declares exactly its schema's parameters (issue 20): names, types,
defaults (or the values its command line gave), read-only, ranges, descriptions and valid
values, as its ``list_parameters``, ``describe_parameters`` and ``get_parameters``
services answer them to another process."""
import subprocess
import sys
import time

import pytest
from ros_helpers import Probe, snn_policy, wait_until, write_genome

from lowg_rover_sim.sim_parameters import SIM_PARAMETERS
from lowg_snn_controller.controller_parameters import CONTROLLER_PARAMETERS

pytestmark = pytest.mark.ros

#: parameters every rclpy node declares by itself
ROS_OWN = {'use_sim_time', 'start_type_description_service'}


def _call(probe, service_type, name, request, timeout_s=30.0, resend_s=2.0):
    """The answer of ``name``. These requests only read, so one is sent again every
    ``resend_s`` without an answer: DDS can lose the reply to a request sent just after
    the service was discovered (its reply writer has not yet matched the client's reply
    reader; ros2/rmw_connextdds#132 describes it), and it did here once, on a loaded
    2-core machine (2026-12-24)."""
    client = probe.node.create_client(service_type, name)
    try:
        wait_until(lambda: client.service_is_ready(), timeout_s, probe.spin, name)
        deadline = time.monotonic() + timeout_s
        while True:
            future = client.call_async(request)
            try:
                wait_until(future.done, min(resend_s, deadline - time.monotonic()),
                           probe.spin, f'{name} to answer')
                return future.result()
            except AssertionError:
                client.remove_pending_request(future)
                if time.monotonic() >= deadline:
                    raise
    finally:
        probe.node.destroy_client(client)


def _declared(probe, node):
    """{name: (descriptor, value)} of every parameter the node ``/<node>`` declares."""
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters
    from rclpy.parameter import parameter_value_to_python

    names = list(_call(probe, ListParameters, f'/{node}/list_parameters',
                       ListParameters.Request()).result.names)
    descriptors = _call(probe, DescribeParameters, f'/{node}/describe_parameters',
                        DescribeParameters.Request(names=names)).descriptors
    values = _call(probe, GetParameters, f'/{node}/get_parameters',
                   GetParameters.Request(names=names)).values
    return {n: (d, parameter_value_to_python(v)) for n, d, v in zip(names, descriptors, values)}


def _check(schema, declared, given):
    from lowg_rover_sim.base.ros_parameters import descriptor

    assert set(declared) - ROS_OWN == set(schema.names()), sorted(declared)
    for parameter in schema:
        got, value = declared[parameter.name]
        want = descriptor(parameter)
        expected = given.get(parameter.name, parameter.default)
        assert (type(value), value) == (type(expected), expected), parameter.name
        assert got.type == want.type, parameter.name
        assert got.read_only == parameter.read_only, parameter.name
        assert got.description == parameter.description, parameter.name
        assert got.additional_constraints == want.additional_constraints, parameter.name
        ranges = ([(r.from_value, r.to_value, r.step) for r in got.integer_range],
                  [(r.from_value, r.to_value, r.step) for r in got.floating_point_range])
        if parameter.range is None:
            assert ranges == ([], []), parameter.name
        elif parameter.type is int:
            assert ranges == ([(*parameter.range, 1)], []), parameter.name
        else:
            assert ranges == ([], [(*parameter.range, 0.0)]), parameter.name


@pytest.fixture()
def probe():
    probe = Probe()
    yield probe
    probe.close()


def _start(argv, tmp_path, name):
    log = open(tmp_path / f'{name}.log', 'w')
    return subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT), log


def _stop(process, log):
    process.terminate()
    try:
        process.wait(timeout=20)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
    log.close()


def test_the_sim_node_declares_its_schema(tmp_path, probe):
    process, log = _start([sys.executable, '-m', 'lowg_rover_sim.sim_node', '--task', 'mars',
                           '--seed', '3', '--no-autostart', '--ros-args', '-p',
                           'command_timeout_s:=2.5'], tmp_path, 'sim')
    try:
        declared = _declared(probe, SIM_PARAMETERS.node)
    finally:
        _stop(process, log)
    _check(SIM_PARAMETERS, declared, {'task': 'mars', 'episode_seed': 3, 'autostart': False,
                                      'command_timeout_s': 2.5})


def test_the_controller_node_declares_its_schema(tmp_path, probe):
    genome = str(write_genome(tmp_path / 'g.npz', snn_policy()))
    process, log = _start([sys.executable, '-m', 'lowg_snn_controller.controller_node',
                           '--genome', genome, '--ros-args', '-p', 'max_tilt_rad:=0.5'],
                          tmp_path, 'controller')
    try:
        declared = _declared(probe, CONTROLLER_PARAMETERS.node)
    finally:
        _stop(process, log)
    _check(CONTROLLER_PARAMETERS, declared, {'genome_path': genome, 'max_tilt_rad': 0.5})
