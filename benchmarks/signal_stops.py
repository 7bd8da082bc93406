"""Stress run of the nodes' clean stop (issue 22, part 6): many stops, idle and under load.

    ROS_DOMAIN_ID=66 python benchmarks/signal_stops.py --stops 200 [--json OUT.json]

Each trial starts the project's own sim and controller nodes (``lowg-sim``,
``lowg-controller``: ``run_node`` processes, through :class:`~lowg_evolution.
graph_supervisor.Graph`, logs in a temporary directory), waits until both log 'ready',
waits a random 0-1 s more (so the stop may find a node still starting its spin), then sends
one pattern of signals to both nodes and waits for them to end. Trials cycle over three
graphs and five patterns (15 combinations, so every pattern meets every graph):

- graphs: ``idle`` (a lockstep sim with no episode, ``--no-autostart``, and an armed
  controller: nothing flows), ``lockstep`` (sim and controller stepping each other as fast
  as they can: both cores busy) and ``realtime`` (the sim on its wall clock at 50 Hz, the
  controller on its own loop);
- patterns: ``SIGINT``; ``SIGTERM``; ``SIGTERM+SIGINT`` (SIGINT 1-50 ms after, random);
  ``SIGINT+SIGTERM`` (likewise); ``SIGINTx3`` (three SIGINTs 1 ms apart).

A stop is one node's: its exit status, its time from the first signal to its end, and
its log: 'Traceback', 'Exception ignored' (noise), the teardown watchdog's note
('teardown did not finish': a hang that the watchdog ended) or faulthandler's stacks ('most
recent call first': a hang that held the GIL). A node that has not ended
``HANG_S`` after the first signal is a hang (it is then killed). Clean: exit 0, no noise,
no watchdog. The figures go to stdout (and ``--json``); exit status 0 when every stop was
clean. ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is LOCALHOST; set ``ROS_DOMAIN_ID`` to a domain
of the run's own.
"""
import argparse
import json
import os
from pathlib import Path
import platform
import random
import signal
import subprocess
import sys
import tempfile
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '66')
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from lowg_evolution.graph_supervisor import controller_command, Graph, sim_command  # noqa: E402
from lowg_rover_sim.base.node_runner import TEARDOWN_BACKSTOP_S, TEARDOWN_GRACE_S  # noqa: E402

GRAPHS = ('idle', 'lockstep', 'realtime')
PATTERNS = ('SIGINT', 'SIGTERM', 'SIGTERM+SIGINT', 'SIGINT+SIGTERM', 'SIGINTx3')
HANG_S = TEARDOWN_GRACE_S + TEARDOWN_BACKSTOP_S + 10.0
NOISE = ('Traceback', 'Exception ignored')
WATCHDOG = 'teardown did not finish'
BACKSTOP = 'most recent call first'


def genome_file(directory: Path) -> Path:
    from lowg_snn_controller import make_policy, save_genome

    policy = make_policy('snn', 35, 13)
    genome = policy.init_genomes(np.random.default_rng(0), 1)[0]
    return save_genome(directory / 'snn.npz', genome, policy.description(), 'moon', 0.0)


def commands(kind: str, genome: Path) -> dict:
    if kind == 'idle':
        return {'sim': sim_command('moon', 'lockstep', autostart=False),
                'controller': controller_command(genome, input_pairing='exact')}
    pairing = 'realtime' if kind == 'realtime' else 'exact'
    return {'sim': sim_command('moon', kind),
            'controller': controller_command(genome, input_pairing=pairing)}


def signals_of(pattern: str, rng: random.Random) -> list[tuple[float, int]]:
    """(delay before it in s, signal) for ``pattern``."""
    gap = rng.uniform(0.001, 0.050)
    return {'SIGINT': [(0.0, signal.SIGINT)],
            'SIGTERM': [(0.0, signal.SIGTERM)],
            'SIGTERM+SIGINT': [(0.0, signal.SIGTERM), (gap, signal.SIGINT)],
            'SIGINT+SIGTERM': [(0.0, signal.SIGINT), (gap, signal.SIGTERM)],
            'SIGINTx3': [(0.0, signal.SIGINT), (0.001, signal.SIGINT),
                         (0.001, signal.SIGINT)]}[pattern]


def trial(kind: str, pattern: str, genome: Path, logs: Path, rng: random.Random) -> list:
    graph = Graph(commands(kind, genome), log_dir=logs).start()
    stops = []
    try:
        if not graph.wait_ready(60.0):
            return [{'graph': kind, 'pattern': pattern, 'node': name, 'code': None,
                     'start_failed': True, 'log': graph.log_tail(name, 20)}
                    for name in graph.processes]
        time.sleep(rng.uniform(0.0, 1.0))
        plan = signals_of(pattern, rng)
        first = time.monotonic()
        for delay, signum in plan:
            if delay:
                time.sleep(delay)
            for process in graph.processes.values():
                if process.poll() is None:
                    process.send_signal(signum)
        ended = {}
        while len(ended) < len(graph.processes) and time.monotonic() - first < HANG_S:
            for name, process in graph.processes.items():
                if name not in ended and process.poll() is not None:
                    ended[name] = time.monotonic() - first
            time.sleep(0.005)
        for name, process in graph.processes.items():
            hung = name not in ended
            if hung:
                process.kill()
                process.wait()
            log = graph.log_tail(name, 400)
            stops.append({'graph': kind, 'pattern': pattern, 'node': name,
                          'gap_ms': round(1000 * plan[-1][0], 1) if len(plan) > 1 else 0.0,
                          'code': None if hung else process.returncode, 'hung': hung,
                          'stop_s': None if hung else round(ended[name], 4),
                          'noise': any(n in log for n in NOISE),
                          'watchdog': WATCHDOG in log, 'backstop': BACKSTOP in log,
                          'log': log if hung or process.returncode or
                          any(n in log for n in NOISE) else ''})
    finally:
        graph.stop()
    return stops


def clean(stop: dict) -> bool:
    return (stop.get('code') == 0 and not stop.get('hung') and not stop.get('noise')
            and not stop.get('watchdog') and not stop.get('backstop'))


def summary(stops: list) -> dict:
    times = np.array([s['stop_s'] for s in stops if s.get('stop_s') is not None])
    codes = {}
    for s in stops:
        codes[str(s.get('code'))] = codes.get(str(s.get('code')), 0) + 1
    return {'stops': len(stops), 'clean': sum(map(clean, stops)), 'exit_codes': codes,
            'hangs': sum(bool(s.get('hung')) for s in stops),
            'noise': sum(bool(s.get('noise')) for s in stops),
            'watchdog': sum(bool(s.get('watchdog')) for s in stops),
            'backstop': sum(bool(s.get('backstop')) for s in stops),
            'start_failed': sum(bool(s.get('start_failed')) for s in stops),
            'stop_s_p50': float(np.median(times)) if times.size else None,
            'stop_s_p99': float(np.percentile(times, 99)) if times.size else None,
            'stop_s_max': float(times.max()) if times.size else None}


def _cpu() -> str:
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown processor'


def _commit() -> str:
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=root,
                              capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                               cwd=root, capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return 'unknown'
    return head + (' (dirty)' if dirty.strip() else '')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--stops', type=int, default=200,
                        help='node stops at least (two per trial; default 200)')
    parser.add_argument('--seed', type=int, default=0, help='of the delays (default 0)')
    parser.add_argument('--json', type=Path, help='write every stop and the summary here')
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    combos = [(g, p) for p in PATTERNS for g in GRAPHS]
    trials = -(-args.stops // 2)
    stops = []
    start, commit = time.time(), _commit()  # the code measured: the commit at the start
    load = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory(prefix='lowg-signal-stops-') as work:
        work = Path(work)
        genome = genome_file(work)
        for i in range(trials):
            kind, pattern = combos[i % len(combos)]
            result = trial(kind, pattern, genome, work / f'logs{i}', rng)
            stops.extend(result)
            load.append(os.getloadavg()[0])
            bad = [s for s in result if not clean(s)]
            print(f'[{i + 1}/{trials}] {kind:8s} {pattern:15s} '
                  + ' '.join(f'{s["node"]}={s.get("code")}'
                             + (f' {s["stop_s"]:.2f}s' if s.get('stop_s') is not None
                                else '') for s in result)
                  + ('  NOT CLEAN' if bad else ''), flush=True)
            for s in bad:
                print('    ' + s.get('log', '').replace('\n', '\n    ')[-3000:], flush=True)
    report = {'date_utc': time.strftime('%Y-%m-%d %H:%M', time.gmtime(start)),
              'wall_s': round(time.time() - start, 1), 'commit': commit,
              'machine': f'{platform.machine()}, {os.cpu_count()} CPUs, {_cpu()}',
              'load_average_1min': {'min': min(load), 'max': max(load)},
              'ros_domain_id': os.environ.get('ROS_DOMAIN_ID'),
              'all': summary(stops),
              'by_graph': {g: summary([s for s in stops if s['graph'] == g]) for g in GRAPHS},
              'by_pattern': {p: summary([s for s in stops if s['pattern'] == p])
                             for p in PATTERNS}}
    print(json.dumps({k: v for k, v in report.items()}, indent=1))
    if args.json:
        args.json.write_text(json.dumps({**report, 'stops': stops}, indent=1))
    return 0 if report['all']['clean'] == len(stops) else 1


if __name__ == '__main__':
    sys.exit(main())
