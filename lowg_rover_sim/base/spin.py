"""Spinning a node: rclpy's executor, plus a lean lane for the lockstep topics.

rclpy's ``SingleThreadedExecutor`` builds its wait set anew from every entity of its
nodes (a dozen services, timers, guard conditions) at each wake-up, about 0.1 ms of
Python. In lockstep a sim and a controller wake three times per control step, and that
was a third of their time. The lean lane waits on the node's per-step subscriptions
alone (``node.lockstep_subscriptions()``), takes their messages and runs their callbacks
itself, and gives the executor a turn (``spin_once(timeout_sec=0)``) at least every
``poll_s`` for everything else: services, parameters, timers. All of it runs in the
calling thread, so no two callbacks ever run at once, as with the executor alone. A node
that has no such subscriptions at the moment (the sim in real time, whose timer sets the
pace) is spun by the executor alone.

The lane uses rclpy's wait-set binding, the one the executor itself uses
(``rclpy_implementation.WaitSet``); rclpy is pinned to the version it was written for.
"""
import time


def spin(executor, node, *, poll_s: float = 0.01) -> None:
    """Spin ``node`` (added to ``executor``) until its context shuts down."""
    from rclpy.executors import ExternalShutdownException

    try:
        _spin(executor, node, poll_s)
    except ExternalShutdownException:  # the context shut down while the executor waited
        pass


def _spin(executor, node, poll_s: float) -> None:
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    context = executor.context
    timeout_ns = int(poll_s * 1e9)
    wait_set, waited_on = None, ()
    last_turn = time.monotonic()
    while context.ok():
        hot = tuple(node.lockstep_subscriptions())
        if not hot:
            executor.spin_once(timeout_sec=poll_s)
            continue
        if hot != waited_on:
            wait_set = _rclpy.WaitSet(len(hot), 0, 0, 0, 0, 0, context.handle)
            waited_on = hot
        wait_set.clear_entities()
        for subscription in hot:
            wait_set.add_subscription(subscription.handle)
        wait_set.wait(timeout_ns)
        if not context.ok():
            break
        ready = wait_set.get_ready_entities('subscription')
        for subscription in hot:
            if subscription.handle.pointer in ready:
                taken = subscription.handle.take_message(subscription.msg_type,
                                                         subscription.raw)
                if taken is not None:
                    subscription.callback(taken[0])
        now = time.monotonic()
        if now - last_turn >= poll_s:
            executor.spin_once(timeout_sec=0)
            last_turn = now
