"""The graph client: the evolution's side of the ROS graph (thin; no optimizer in here).

:class:`GraphClient` owns the evolution node (``lowg_evolution``, an rclpy node in a
context of its own with no signal handlers: Ctrl-C stays a KeyboardInterrupt of the
calling program) and, through standard interfaces only:

- swaps the controller's genome: ``/lowg_controller/set_parameters``
  (rcl_interfaces/SetParameters, ``genome_path``); a refusal raises ValueError with the
  controller's reason;
- sets the sim's ``episode_seed`` (``/lowg_sim/set_parameters``) and calls
  ``/lowg_sim/reset`` (std_srvs/Trigger, reply ``episode <id> seed <seed>``);
- waits for that episode's ``/lowg_sim/episode_result`` ``[return, length, failure,
  episode_seed, episode_id]``.

On loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) it defaults
``FASTDDS_BUILTIN_TRANSPORTS=SHM`` in this process, as the graph's nodes get it.

Every wait is bounded by ``timeout_s``: a silent controller (lockstep waits for a command
each step) or a missing node ends in GraphTimeoutError (a TimeoutError) naming what did not
answer; a node that exits or refuses ends in GraphError.

``namespace='/lowg_1'`` drives the graph whose nodes run in that namespace
(``/lowg_1/lowg_sim``, ...). Each client has an rclpy context of its own, so clients of
different graphs can each run in a thread of their own.
"""
import os
import time

import numpy as np

from lowg_rover_sim.base.cli import GraphError, GraphTimeoutError
from lowg_rover_sim.sim_parameters import NODE_NAME as SIM
from lowg_rover_sim.spec import EPISODE_RESULT_TOPIC
from lowg_snn_controller.controller_parameters import NODE_NAME as CONTROLLER


class GraphClient:
    """Episodes on a running sim + controller graph (see the module docstring)."""

    RESEND_S = 1.0
    """Seconds :meth:`wait_for_graph` waits for a reply before it asks again."""

    def __init__(self, *, timeout_s: float = 10.0, node_name: str = 'lowg_evolution',
                 describe=None, namespace: str = ''):
        from rcl_interfaces.srv import SetParameters
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import Float64MultiArray
        from std_srvs.srv import Trigger

        from lowg_rover_sim.base.cli import default_loopback

        default_loopback()
        if os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST':
            # as lowg_evolution.graph_supervisor.Graph does for the nodes: shared memory only
            os.environ.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'SHM')
        self.timeout_s = float(timeout_s)
        self._describe = describe or (lambda: '')
        self._context = rclpy.Context()
        rclpy.init(context=self._context, signal_handler_options=SignalHandlerOptions.NO)
        # the nodes' full names: /lowg_sim, or /<namespace>/lowg_sim for a graph started
        # in a namespace (GraphEvaluator(graphs=N) runs N graphs side by side)
        self.namespace = '/' + namespace.strip('/') if namespace.strip('/') else ''
        self.sim = f'{self.namespace}/{SIM}'
        self.controller = f'{self.namespace}/{CONTROLLER}'
        self.node = Node(node_name, context=self._context, namespace=self.namespace or None)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self.node)
        self._set_sim = self.node.create_client(SetParameters, f'{self.sim}/set_parameters')
        self._set_controller = self.node.create_client(SetParameters,
                                                       f'{self.controller}/set_parameters')
        self._reset = self.node.create_client(Trigger, f'{self.sim}/reset')
        self._Trigger = Trigger
        self._SetParameters = SetParameters
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._results = {}
        self.node.create_subscription(Float64MultiArray, f'{self.sim}/{EPISODE_RESULT_TOPIC}',
                                      self._on_result, qos)

    def _on_result(self, msg):
        data = list(msg.data)
        if len(data) == 5:
            self._results[int(data[4])] = data

    def _fail(self, what: str):
        state = self._describe()
        raise GraphTimeoutError(f'{what} within {self.timeout_s:g} s' +
                           (f'; graph:\n{state}' if state else ''))

    def wait_for_graph(self, timeout_s: float | None = None, alive=lambda: True) -> None:
        """Wait until the sim and controller services answer (their nodes are up).

        A parameter service is asked an empty request, sent again every
        ``RESEND_S`` without a reply: DDS can lose the reply to a request sent just after
        a service was discovered, before the service's reply writer has matched this
        client's reply reader (ros2/rmw_connextdds#132 describes the race). The empty
        request changes nothing; the episodes' own requests are not repeated."""
        deadline = time.monotonic() + (timeout_s or self.timeout_s)
        for client, name in ((self._set_sim, self.sim), (self._reset, self.sim),
                             (self._set_controller, self.controller)):
            while not client.service_is_ready():
                if time.monotonic() > deadline:
                    self._fail(f'node {name} did not come up')
                if not alive():
                    raise GraphError(f'a node of the graph exited:\n{self._describe()}')
                self._executor.spin_once(timeout_sec=0.05)
        for client, name in ((self._set_sim, self.sim), (self._set_controller, self.controller)):
            while True:
                future = client.call_async(self._SetParameters.Request())
                self._executor.spin_until_future_complete(
                    future, timeout_sec=max(0.0, min(self.RESEND_S, deadline - time.monotonic())))
                if future.done():
                    break
                client.remove_pending_request(future)
                if time.monotonic() > deadline:
                    self._fail(f'no answer from {name}/set_parameters')
                if not alive():
                    raise GraphError(f'a node of the graph exited:\n{self._describe()}')

    def _call(self, client, request, what: str):
        future = client.call_async(request)
        self._executor.spin_until_future_complete(future, timeout_sec=self.timeout_s)
        if not future.done():
            client.remove_pending_request(future)
            self._fail(f'no answer from {what}')
        return future.result()

    def _set_parameter(self, client, node: str, name: str, value):
        from rclpy.parameter import Parameter

        request = self._SetParameters.Request()
        request.parameters = [Parameter(name, value=value).to_parameter_msg()]
        response = self._call(client, request, f'{node}/set_parameters ({name})')
        result = response.results[0]
        if not result.successful:
            raise ValueError(f'{node} refused {name}={value!r}: {result.reason}')

    def set_sim_parameter(self, name: str, value) -> None:
        """Set one of the sim's changeable parameters (e.g. ``max_steps``)."""
        self._set_parameter(self._set_sim, self.sim, name, value)

    def swap_genome(self, path) -> None:
        """Hand the controller a genome file; ValueError with its reason if refused."""
        self._set_parameter(self._set_controller, self.controller, 'genome_path', str(path))

    def run_episode(self, seed: int) -> tuple[float, int, bool]:
        """Reset the sim with ``seed``, wait for the episode's (return, length, failure)."""
        self._set_parameter(self._set_sim, self.sim, 'episode_seed', int(seed))
        response = self._call(self._reset, self._Trigger.Request(), f'{self.sim}/reset')
        if not response.success:
            raise GraphError(f'{self.sim}/reset failed: {response.message}')
        episode = int(response.message.split()[1])
        deadline = time.monotonic() + self.timeout_s
        while episode not in self._results:
            left = deadline - time.monotonic()
            if left <= 0:
                self._fail(f'no result for episode {episode} (seed {seed}) from {self.sim}: the '
                           'controller sent no commands (lockstep waits for one per step)')
            self._executor.spin_once(timeout_sec=min(left, 0.5))
        data = self._results.pop(episode)
        for old in [k for k in self._results if k < episode]:
            del self._results[old]
        return float(data[0]), int(data[1]), bool(data[2])

    def run_episodes(self, seeds) -> np.ndarray:
        """(E, 3) [return, length, failure] for each seed."""
        return np.array([self.run_episode(int(s)) for s in np.ravel(seeds)], dtype=np.float64)

    def close(self) -> None:
        import rclpy

        if self._context is None:
            return
        self._executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self._context)
        self._context = None
