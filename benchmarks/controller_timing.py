"""How steady the controller's loop is: a realtime sim and a realtime controller for a
minute idle and a minute under a CPU load (issue 23).

    python benchmarks/controller_timing.py [GENOME.npz] [--seconds 60] [--load N] [--json]

Starts ``lowg-sim --mode realtime`` and ``lowg-controller`` (``input_pairing realtime``,
armed at start, ``timing_window_s`` = ``--seconds``) in a private namespace on this
machine's loopback, lets the controller drive for ``--warmup`` seconds, then reads the
controller's own ``/diagnostics`` after ``--seconds`` of idle running and again after
``--seconds`` with ``--load`` busy processes (default: one per CPU) beside it. Each row is
the controller's figures over exactly that window: the control period's mean, median,
99th percentile and worst deviation from the nominal 20 ms, missed deadlines (steps more
than half a period late or skipped), the inputs' ages at the moment of the step
(median, p99, max), the time a step took (input to publish), and the steps that sent the
safe command because an input was stale. GENOME defaults to the all-zero SNN genome (the
rover stands, so no fall latches a tilt stop; the network is computed every step all the
same). The machine's load average is printed with each row: the figures mean little
without it.
"""
import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '43')

FIGURES = ('period_mean_ms', 'period_p50_ms', 'period_p99_ms', 'period_worst_deviation_ms',
           'missed_deadlines', 'joint_states_age_p50_ms', 'joint_states_age_p99_ms',
           'joint_states_age_max_ms', 'imu_age_p50_ms', 'imu_age_p99_ms', 'imu_age_max_ms',
           'step_compute_p50_ms', 'step_compute_p99_ms', 'step_compute_max_ms',
           'timing_window_periods')
COUNTERS = ('stale_steps', 'safe_steps', 'control_steps', 'tilt_stops')
BUSY = ('import signal, sys\nsignal.signal(signal.SIGTERM, lambda *a: sys.exit(0))\n'
        'while True: pass')


def zero_snn_genome(directory: Path) -> str:
    import numpy as np

    from lowg_snn_controller import make_policy, save_genome

    policy = make_policy('snn', 35, 13)
    return str(save_genome(directory / 'zero_snn.npz', np.zeros(policy.genome_size),
                           policy.description(), 'moon', 0.0))


def controller_argv(genome: str, namespace: str, window_s: float) -> list[str]:
    from lowg_evolution.graph_supervisor import controller_command

    return controller_command(genome, namespace, input_pairing='realtime') + [
        '--ros-args', '-p', f'timing_window_s:={float(window_s)!r}']


class Diagnostics:
    """The latest /diagnostics status of the controller in ``namespace``."""

    def __init__(self, namespace: str):
        from diagnostic_msgs.msg import DiagnosticArray
        import rclpy

        rclpy.init()
        self.rclpy = rclpy
        self.node = rclpy.create_node('controller_timing_probe')
        self.name = f'{namespace}/lowg_controller: control loop'
        self.latest = None
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on, 10)

    def _on(self, msg):
        for status in msg.status:
            if status.name == self.name:
                self.latest = (time.monotonic(), status.level, status.message,
                               {kv.key: kv.value for kv in status.values})

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)

    def fresh(self, after_s: float, timeout_s: float = 5.0):
        """The first status received after ``after_s`` (monotonic)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
            if self.latest is not None and self.latest[0] > after_s:
                return self.latest
        raise SystemExit('the controller sent no /diagnostics')

    def close(self):
        self.node.destroy_node()
        self.rclpy.shutdown()


def row(phase: str, status, before, load: int) -> dict:
    _, level, message, values = status
    out = {'phase': phase, 'busy_processes': load,
           'loadavg_1min': round(os.getloadavg()[0], 2), 'level': int.from_bytes(level, 'big')
           if isinstance(level, bytes) else int(level), 'message': message}
    out.update({key: values.get(key) for key in FIGURES})
    for key in COUNTERS:
        out[key] = int(values[key]) - (int(before[3][key]) if before else 0)
    return out


def run(genome: str, seconds: float, warmup_s: float, load: int) -> list[dict]:
    from lowg_evolution.graph_supervisor import Graph, private_namespaces, sim_command

    namespace = private_namespaces(1)[0]
    graph = Graph({'sim': sim_command('moon', 'realtime', seed=0, namespace=namespace),
                   'controller': controller_argv(genome, namespace, seconds)},
                  log_dir=Path(tempfile.mkdtemp(prefix='controller_timing_')))
    graph.start()
    probe = Diagnostics(namespace)
    busy = []
    rows = []
    try:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:  # until the controller drives
            probe.spin_for(0.5)
            if graph.exited():
                raise SystemExit(f'a node exited: {graph.describe()}')
            if probe.latest and probe.latest[2].startswith('active: controlling'):
                break
        else:
            raise SystemExit(f'the controller never drove: {probe.latest}')
        probe.spin_for(warmup_s)
        start = probe.fresh(time.monotonic())
        print(f'idle: {seconds:g} s ...', file=sys.stderr, flush=True)
        probe.spin_for(seconds)
        idle = probe.fresh(time.monotonic())
        rows.append(row('idle', idle, start, 0))
        if load:
            busy = [subprocess.Popen([sys.executable, '-c', BUSY]) for _ in range(load)]
            print(f'{load} busy processes: {seconds:g} s ...', file=sys.stderr, flush=True)
            probe.spin_for(seconds)
            loaded = probe.fresh(time.monotonic())
            rows.append(row('load', loaded, idle, load))
    finally:
        for process in busy:
            process.terminate()
        for process in busy:
            process.wait(10)
        probe.close()
        graph.stop()
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('genome', nargs='?', help='genome file (default: the zero SNN)')
    parser.add_argument('--seconds', type=float, default=60.0, help='each phase (s)')
    parser.add_argument('--warmup', type=float, default=5.0, help='before the idle phase (s)')
    parser.add_argument('--load', type=int, default=os.cpu_count() or 1,
                        help='busy processes in the load phase (0: no load phase)')
    parser.add_argument('--json', action='store_true', help='one JSON line per phase')
    args = parser.parse_args(argv)
    if not 1.0 <= args.seconds <= 3600.0:
        parser.error('--seconds: expected 1 to 3600')
    with tempfile.TemporaryDirectory() as directory:
        genome = args.genome or zero_snn_genome(Path(directory))
        rows = run(genome, args.seconds, args.warmup, max(0, args.load))
    for r in rows:
        if args.json:
            print(json.dumps(r))
            continue
        print(f"{r['phase']} ({r['busy_processes']} busy processes, load average "
              f"{r['loadavg_1min']}), {r['timing_window_periods']} periods: period mean "
              f"{r['period_mean_ms']} ms, p50 {r['period_p50_ms']}, p99 {r['period_p99_ms']}, "
              f"worst deviation {r['period_worst_deviation_ms']} ms; missed deadlines "
              f"{r['missed_deadlines']}; input age at the step: joint states p50/p99/max "
              f"{r['joint_states_age_p50_ms']}/{r['joint_states_age_p99_ms']}/"
              f"{r['joint_states_age_max_ms']} ms, IMU {r['imu_age_p50_ms']}/"
              f"{r['imu_age_p99_ms']}/{r['imu_age_max_ms']} ms; step compute p50/p99/max "
              f"{r['step_compute_p50_ms']}/{r['step_compute_p99_ms']}/"
              f"{r['step_compute_max_ms']} ms; stale steps {r['stale_steps']}, safe steps "
              f"{r['safe_steps']} of {r['control_steps'] + r['safe_steps']}; "
              f"diagnostics: {r['message']}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
