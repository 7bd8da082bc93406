"""The lean spin lane: per-step messages served, services still answered, shutdown ends it."""
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from lowg_rover_sim.base.spin import spin


class _Node(Node):
    """A node with one per-step subscription and one service, as the sim has."""

    def __init__(self, context, lockstep: bool):
        super().__init__('lowg_spin_test', context=context)
        self.lockstep = lockstep
        self.received, self.threads = [], set()
        self._sub = self.create_subscription(Float64MultiArray, 'spin_test', self._on, 100)
        self.create_service(Trigger, '~/ping', self._ping)

    def lockstep_subscriptions(self):
        return (self._sub,) if self.lockstep else ()

    def _on(self, msg):
        self.received.append(msg.data[0])
        self.threads.add(threading.get_ident())

    def _ping(self, request, response):
        self.threads.add(threading.get_ident())
        response.success, response.message = True, f'{len(self.received)} received'
        return response


def _run(lockstep: bool):
    context = rclpy.Context()
    rclpy.init(context=context)
    node = _Node(context, lockstep)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    errors = []

    def spin_and_record():
        try:
            spin(executor, node)
        except BaseException as error:  # noqa: B902 - the test reports it
            errors.append(error)

    spinner = threading.Thread(target=spin_and_record, daemon=True)
    spinner.start()
    peer = Node('lowg_spin_peer', context=context)
    peer_executor = SingleThreadedExecutor(context=context)
    peer_executor.add_node(peer)
    publisher = peer.create_publisher(Float64MultiArray, 'spin_test', 100)
    client = peer.create_client(Trigger, '/lowg_spin_test/ping')
    try:
        assert client.wait_for_service(timeout_sec=10.0)
        deadline = time.monotonic() + 10.0
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        for value in range(50):
            publisher.publish(Float64MultiArray(data=[float(value)]))
        future = client.call_async(Trigger.Request())
        peer_executor.spin_until_future_complete(future, timeout_sec=10.0)
        assert future.result() is not None and future.result().success
        while len(node.received) < 50 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert node.received == [float(v) for v in range(50)]  # every one, in order, once
        assert node.threads == {spinner.ident}  # callbacks never run in two threads
    finally:
        rclpy.shutdown(context=context)
        spinner.join(timeout=5.0)
        assert not spinner.is_alive(), 'spin() did not return after the shutdown'
        assert not errors, f'spin() raised {errors[0]!r} on the shutdown'
        peer.destroy_node()
        node.destroy_node()


def test_lean_lane_serves_the_per_step_topic_and_the_services_in_one_thread():
    _run(lockstep=True)


def test_without_per_step_subscriptions_the_executor_spins_alone():
    _run(lockstep=False)
