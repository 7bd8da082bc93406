"""The process supervisor of the ROS graph: the nodes as supervised subprocesses.

A tool on top of the layers (it starts the sim and the controller nodes, it imports
neither). ``python -m lowg_evolution.graph_supervisor --task moon --genome best.npz
[--mode realtime]`` starts
the sim and the controller node, each its own process (``sys.executable -m ...``, the
environment inherited: ``ROS_DOMAIN_ID``, and ``ROS_AUTOMATIC_DISCOVERY_RANGE`` defaulted
to ``LOCALHOST``, and then ``FASTDDS_BUILTIN_TRANSPORTS`` to ``SHM``). SIGINT/SIGTERM
stop them all (SIGINT first, then SIGTERM, then SIGKILL); when one exits on its own the
others are stopped and its exit status is
returned. The evolution node is ``lowg-evolve --graph``, which builds its own graph with
:class:`Graph` through ``lowg_evolution.graph_evaluator.GraphEvaluator``. ROS 2 users
have the same graph in ``launch/rover_graph.launch.py``.
"""
import argparse
import os
from pathlib import Path
import secrets
import shutil
import signal
import subprocess
import sys
import threading
import time

from lowg_rover_sim.base.node_runner import SUPERVISOR_PDEATHSIG_ENV, SUPERVISOR_PID_ENV
from lowg_rover_sim.base.process_signals import install, STOP_SIGNALS
from lowg_rover_sim.sim_parameters import SIM_PARAMETERS
from lowg_snn_controller.controller_parameters import CONTROLLER_PARAMETERS


def private_namespaces(graphs: int, token: str | None = None) -> list[str]:
    """Namespaces for ``graphs`` sim + controller pairs that no other supervisor uses:
    ``/lowg_<token>_<g>``, ``token`` 8 random hex digits by default. A supervisor that
    runs its nodes in them talks only to the nodes it started, even with stale nodes of
    an earlier run, or another run's, on the same ROS domain."""
    token = secrets.token_hex(4) if token is None else token
    return [f'/lowg_{token}_{g}' for g in range(graphs)]


def _in_namespace(argv: list[str], namespace: str | None) -> list[str]:
    """``argv`` with the node pushed into ``namespace`` (e.g. ``/lowg_1``; None: root)."""
    if not namespace:
        return argv
    if not namespace.startswith('/'):
        raise ValueError(f'namespace {namespace!r}: expected an absolute name such as /lowg_1')
    return argv + ['--ros-args', '-r', f'__ns:={namespace}']


def sim_command(task: str, mode: str = 'lockstep', *, seed: int | None = None,
                max_steps: int | None = None, reset_noise_scale: float | None = None,
                real_time_factor: float | None = None, autostart: bool = True,
                namespace: str | None = None) -> list[str]:
    """The command line that starts the sim node in a new Python process (in
    ``namespace``: its topics and services then live under it); each value is given with
    its parameter's option (:data:`lowg_rover_sim.sim_parameters.SIM_PARAMETERS`;
    ``seed`` is ``episode_seed``; None: the node's default)."""
    argv = [sys.executable, '-m', 'lowg_rover_sim.sim_node'] + SIM_PARAMETERS.command_line({
        'task': task, 'mode': mode, 'episode_seed': seed, 'max_steps': max_steps,
        'reset_noise_scale': reset_noise_scale, 'real_time_factor': real_time_factor,
        'autostart': autostart})
    return _in_namespace(argv, namespace)


def controller_command(genome: str | os.PathLike, namespace: str | None = None, *,
                       input_pairing: str = 'exact', autostart: bool = True) -> list[str]:
    """The command line that starts the controller node with ``genome`` (in
    ``namespace``, where it talks to the sim of that namespace). ``input_pairing``:
    ``exact`` (one command per sim step, by stamp: what lockstep evaluation needs for the
    headless bits) or ``realtime`` (the controller's own control loop, as on a rover).
    ``autostart``: the managed node configures and activates itself at start (a
    simulated graph; false: it waits to be armed, as on a rover). The option and the
    parameter names are :data:`lowg_snn_controller.controller_parameters.
    CONTROLLER_PARAMETERS`'."""
    schema = CONTROLLER_PARAMETERS
    return _in_namespace(
        [sys.executable, '-m', 'lowg_snn_controller.controller_node',
         *schema.command_line({'genome_path': str(genome)}), '--ros-args',
         *schema.ros_arguments({'input_pairing': input_pairing, 'autostart': autostart})],
        namespace)


def clean_shared_memory() -> bool:
    """Remove the Fast DDS shared-memory segments and ports of processes that are gone
    (``fastdds shm clean``; segments of live processes are kept). A node killed with
    SIGKILL leaves its segments in ``/dev/shm``, and later participants on this machine
    may then wait on them. True if the cleaner ran."""
    tool = shutil.which('fastdds') or str(Path(sys.prefix) / 'bin' / 'fastdds')
    if not Path(tool).is_file():
        return False
    try:
        subprocess.run([tool, 'shm', 'clean'], stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, timeout=30,
                       check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return True


class Graph:
    """Named node processes, started together and stopped together.

    ``log_dir``: each process's stdout and stderr go to ``<log_dir>/<name>.log``
    (None: inherited). ``env``: their environment (default: this one, with
    ``ROS_AUTOMATIC_DISCOVERY_RANGE`` defaulted to ``LOCALHOST``).

    The nodes end with this process, however it ends (SIGKILL included): each is told
    this process's pid (``LOWG_SUPERVISOR_PID``), and :func:`lowg_rover_sim.base.node_runner.
    run_node` stops the node once its supervisor is gone (on Linux through the kernel's
    parent-death signal, asked for when :meth:`start` runs in the main thread).
    """

    def __init__(self, commands: dict[str, list[str]], *, log_dir=None, env=None):
        self.commands = dict(commands)
        self.log_dir = None if log_dir is None else Path(log_dir)
        self.env = dict(os.environ if env is None else env)
        self.env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        if self.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST':
            # Loopback only: Fast DDS's shared-memory transport alone doubles the lockstep
            # rate; it still matches every local participant on the default transports.
            self.env.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'SHM')
        root = str(Path(__file__).resolve().parents[1])  # importable from a checkout too
        paths = [p for p in self.env.get('PYTHONPATH', '').split(os.pathsep) if p]
        self.env['PYTHONPATH'] = os.pathsep.join([root] + [p for p in paths if p != root])
        self.processes: dict[str, subprocess.Popen] = {}
        self._logs = {}

    def start(self) -> 'Graph':
        self.env[SUPERVISOR_PID_ENV] = str(os.getpid())
        # the kernel's parent-death signal follows the thread that started the child
        main_thread = threading.current_thread() is threading.main_thread()
        self.env[SUPERVISOR_PDEATHSIG_ENV] = '1' if main_thread else '0'
        for name, argv in self.commands.items():
            out = None
            if self.log_dir is not None:
                self.log_dir.mkdir(parents=True, exist_ok=True)
                out = open(self.log_dir / f'{name}.log', 'wb')  # noqa: SIM115 - closed in stop
                self._logs[name] = out
            self.processes[name] = subprocess.Popen(
                argv, env=self.env, stdout=out, stderr=subprocess.STDOUT if out else None,
                stdin=subprocess.DEVNULL)
        return self

    def exited(self) -> dict[str, int]:
        """The processes that have ended: name -> exit status."""
        return {name: p.returncode for name, p in self.processes.items()
                if p.poll() is not None}

    def log_tail(self, name: str, lines: int = 15) -> str:
        if self.log_dir is None:
            return ''
        path = self.log_dir / f'{name}.log'
        if not path.is_file():
            return ''
        return '\n'.join(path.read_text(errors='replace').splitlines()[-lines:])

    def wait_ready(self, timeout_s: float = 60.0, marker: str = 'ready') -> bool:
        """Wait until every process has logged ``marker`` (the nodes log '... ready' once
        they spin). Service discovery alone can be fooled by the stale entries of nodes
        that died a moment ago. False if a process exits or the time runs out."""
        if self.log_dir is None:
            return True
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.exited():
                return False
            if all(marker in self.log_tail(name, 50) for name in self.processes):
                return True
            time.sleep(0.05)
        return False

    def describe(self) -> str:
        """One line per process: running or its exit status, with its log's last lines."""
        parts = []
        for name, process in self.processes.items():
            state = 'running' if process.poll() is None else f'exited {process.returncode}'
            tail = self.log_tail(name, 5)
            parts.append(f'{name} ({state})' + (f':\n{tail}' if tail else ''))
        return '\n'.join(parts)

    def stop(self, timeout_s: float = 10.0) -> dict[str, int]:
        """Stop every process (SIGINT, then SIGTERM, then SIGKILL); name -> exit status."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [p for p in self.processes.values() if p.poll() is None]
            if not alive:
                break
            for process in alive:
                if sig == signal.SIGINT and process.pid and _is_stopped(process.pid):
                    os.kill(process.pid, signal.SIGCONT)
                process.send_signal(sig)
            deadline = time.monotonic() + timeout_s
            for process in alive:
                try:
                    process.wait(max(0.01, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for out in self._logs.values():
            out.close()
        self._logs.clear()
        codes = {name: p.returncode for name, p in self.processes.items()}
        # a node killed, or one whose stuck teardown ended it (exit 0), leaves its Fast DDS
        # segments behind; the cleaner keeps those of live processes
        clean_shared_memory()
        return codes

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


def _is_stopped(pid: int) -> bool:
    try:
        return Path(f'/proc/{pid}/stat').read_text().split()[2] == 'T'
    except (OSError, IndexError):
        return False


def main(argv=None) -> int:
    from lowg_rover_sim.base.cli import cli_errors
    from lowg_rover_sim.sim_loop import REALTIME

    @cli_errors
    def _main():
        parser = argparse.ArgumentParser(
            prog='python -m lowg_evolution.graph_supervisor',
            description='Start the sim and controller nodes as supervised processes (the '
            'ROS graph without launch).')
        task, mode, seed, factor = (SIM_PARAMETERS[name] for name in (
            'task', 'mode', 'episode_seed', 'real_time_factor'))
        parser.add_argument(task.option, dest='task', default=task.default,
                            choices=task.choices)
        parser.add_argument(CONTROLLER_PARAMETERS['genome_path'].option, dest='genome',
                            required=True, help='genome file (.npz)')
        parser.add_argument(mode.option, dest='mode', default=REALTIME, choices=mode.choices)
        parser.add_argument(seed.option, dest='seed', type=int, default=None)
        parser.add_argument(factor.option, dest='real_time_factor', type=float,
                            default=None)
        args = parser.parse_args(argv)
        if not Path(args.genome).is_file():
            raise FileNotFoundError(f'{args.genome}: no such genome file')
        pairing = REALTIME if args.mode == REALTIME else 'exact'
        graph = Graph({'sim': sim_command(args.task, args.mode, seed=args.seed,
                                          real_time_factor=args.real_time_factor),
                       'controller': controller_command(args.genome,
                                                        input_pairing=pairing)})
        stopping = []

        def on_signal(signum, frame):
            stopping.append(signum)

        install(on_signal, STOP_SIGNALS)  # for good: a late signal is a stop too
        graph.start()
        try:
            while not stopping and not graph.exited():
                time.sleep(0.1)
        finally:
            ended = graph.exited()
            graph.stop()
        if stopping:
            return 0
        name, code = next(iter(ended.items()))
        print(f'graph_supervisor: {name} exited with status {code}; stopped the others',
              file=sys.stderr)
        return code

    return _main()


if __name__ == '__main__':
    sys.exit(main())
