"""The hardware path walks: a realtime sim and a realtime controller (issue 16 item 4).

    python benchmarks/realtime_walk.py GENOME.npz

Prints the forward distance of the headless episodes of GENOME on the Moon (1000 control
steps of 0.02 s, seeds 0-4), then starts ``lowg-sim --mode realtime`` and
``lowg-controller --genome GENOME`` (``input_pairing realtime``: its own 50 Hz loop on the
latest joint state and IMU sample, the IMU stamped 3 ms apart) on a private domain,
resets the episode once the controller drives, and prints the forward distance on
``/odom`` over 20 s of wall time. On a loaded machine the sim falls behind real time
(the sim seconds printed) and the controller zeroes the efforts while its inputs are
stale, so compare distances per sim second.
"""
import os
import sys
import time

import numpy as np

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '41')


def headless_distances(genome: str, seeds=range(5)) -> list[float]:
    from lowg_rover_sim import make_vec
    from lowg_rover_sim.telemetry import telemetry_from_env
    from lowg_snn_controller import load_genome

    record = load_genome(genome)
    policy = record.policy()
    params = policy.unpack(record.genome[None])
    distances = []
    for seed in seeds:
        env = make_vec('moon', 1, seed=seed, autoreset=False)
        obs, _ = env.reset(seed=[seed])
        state = policy.initial_state(1, 1)
        x0 = telemetry_from_env(env).body_position[0]
        for _ in range(1000):
            action, state = policy.step(params, state, obs[:, None])
            obs, _, terminated, truncated, _ = env.step(action[:, 0])
            if terminated[0] or truncated[0]:
                break
        distances.append(float(telemetry_from_env(env).body_position[0] - x0))
        env.close()
    return distances


def realtime_distance(genome: str, wall_s: float = 20.0) -> tuple[float, float, float, int]:
    """(wall s, sim s, forward m, odom messages) of one realtime episode (up to 20 s)."""
    from nav_msgs.msg import Odometry
    import rclpy
    from std_msgs.msg import Float64MultiArray
    from std_srvs.srv import Trigger

    from lowg_evolution.graph_supervisor import controller_command, Graph, sim_command

    graph = Graph({'sim': sim_command('moon', 'realtime', seed=0),
                   'controller': controller_command(genome, input_pairing='realtime')})
    graph.start()
    rclpy.init()
    node = rclpy.create_node('walk_probe')
    odom, commands = [], []
    node.create_subscription(Odometry, 'odom', lambda m: odom.append(
        (time.monotonic(), m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
         m.pose.pose.position.x)), 10)
    node.create_subscription(Float64MultiArray, 'effort_controller/commands',
                             lambda m: commands.append(1), 10)
    try:
        deadline = time.monotonic() + 120
        while len(commands) < 50 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        reset = node.create_client(Trigger, 'lowg_sim/reset')
        if not reset.wait_for_service(timeout_sec=30):
            raise SystemExit('the sim offers no lowg_sim/reset service')
        future = reset.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, future, timeout_sec=30)
        odom.clear()
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            if len(odom) > 1 and odom[-1][0] - odom[0][0] >= wall_s:
                break
    finally:
        node.destroy_node()
        rclpy.shutdown()
        graph.stop()
    first = odom[:next((i + 1 for i in range(len(odom) - 1)
                        if odom[i + 1][1] < odom[i][1]), len(odom))]  # until the reset
    (t0, s0, x0), (t1, s1, x1) = first[0], first[-1]
    return t1 - t0, s1 - s0, x1 - x0, len(first)


def main() -> int:
    genome = sys.argv[1]
    distances = headless_distances(genome)
    print('headless forward distance over 1000 steps (20 s of sim time), seeds 0-4:',
          np.round(distances, 2).tolist())
    wall, sim, forward, messages = realtime_distance(genome)
    print(f'realtime graph: {wall:.1f} s wall, {sim:.1f} s sim, forward {forward:.2f} m '
          f'({messages} odom messages)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
