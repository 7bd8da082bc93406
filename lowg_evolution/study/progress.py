"""How far a study is and how long it has left: ``lowg-study status`` and the time
estimate that ``lowg-study run`` prints.

A run's time left is its remaining budget of env steps (:meth:`~lowg_evolution.study.spec.
RunSpec.budget_steps`: episodes x step cap, an upper bound) at the rate of its (task,
arch): measured from the runs' own history.csv where one has run (:func:`recorded_rates`),
else timed on a short probe of the batch its runs evaluate (:func:`probe_rates`), plus a
worker's start (``RUN_OVERHEAD_S``). Random controllers end episodes early, so evolved
ones run slower: the estimate is a lower bound.
"""
from pathlib import Path
import time

from lowg_evolution.study import records
from lowg_evolution.study.spec import RunSpec

PROBE_STEPS = 100      # episode length of the throughput probe
RUN_OVERHEAD_S = 4.0   # a worker's start (interpreter, imports, envs), measured on 2 cores


def format_seconds(seconds: float) -> str:
    if seconds != seconds:  # NaN
        return 'unknown'
    seconds = max(0.0, float(seconds))
    if seconds < 90:
        return f'{seconds:.0f} s'
    if seconds < 5400:
        return f'{seconds / 60:.1f} min'
    return f'{seconds / 3600:.1f} h'


def recorded_rates(out: Path, specs: list[RunSpec]) -> dict:
    """Budget steps per second by (task, arch), from the runs' own history.csv records."""
    totals = {}
    for spec in specs:
        rows = records.history_or_empty(records.run_dir(out, spec.name))
        if not rows or not rows[-1]['wall_s'] > 0:
            continue
        done = len(rows)
        steps = spec.budget_steps(generations=done, final=False)
        key = (spec.task, spec.arch)
        s, w = totals.get(key, (0, 0.0))
        totals[key] = (s + steps, w + rows[-1]['wall_s'])
    return {key: s / w for key, (s, w) in totals.items() if w > 0}


def probe_rates(shapes: dict, threads: int | None) -> dict:
    """Budget steps per second by (task, arch), timed on one batch of the shape its runs
    evaluate (``shapes``: (task, arch) -> (individuals, episodes)) for ``PROBE_STEPS``
    steps, warm (after one untimed evaluation). The shape matters: a step of the batch
    costs about the same for 2 episodes as for 8 (the controllers' weights are read once
    per individual). Random controllers end episodes early, so evolved ones run slower."""
    import numpy as np

    from lowg_evolution.evaluation import BatchEvaluator
    from lowg_rover_sim.tasks import make_task
    from lowg_snn_controller import make_policy

    rates = {}
    for (task_name, arch), (individuals, episodes) in shapes.items():
        task = make_task(task_name)
        policy = make_policy(arch, task.obs_dim, task.act_dim, {})
        genomes = policy.init_genomes(np.random.default_rng(0), individuals)
        evaluator = BatchEvaluator(task_name, policy, threads=threads, steps=PROBE_STEPS)
        try:
            evaluator.evaluate(genomes, np.arange(episodes) + 1)
            start = time.perf_counter()
            evaluator.evaluate(genomes, np.arange(episodes) + 1 + episodes)
            wall = time.perf_counter() - start
        finally:
            evaluator.close()
        rates[task_name, arch] = individuals * episodes * PROBE_STEPS / max(wall, 1e-6)
    return rates


def remaining_seconds(out: Path, spec: RunSpec, rates: dict) -> float:
    """Seconds left for ``spec`` at its (task, arch) rate (any rate's mean when unknown)."""
    if records.is_done(records.run_dir(out, spec.name), spec.config):
        return 0.0
    rate = rates.get((spec.task, spec.arch))
    if rate is None:
        if not rates:
            return float('nan')
        rate = sum(rates.values()) / len(rates)
    done = len(records.history_or_empty(records.run_dir(out, spec.name)))
    left = spec.budget_steps() - spec.budget_steps(generations=done, final=False)
    return left / rate


def estimate(out: Path, specs: list[RunSpec], pending: list[RunSpec], jobs: int,
             per_job: int) -> tuple[float, str]:
    """Seconds until ``pending`` (of the study's ``specs``) are done, ``jobs`` at a time,
    and where the rates came from (the records so far, a probe, or both)."""
    rates = recorded_rates(out, specs)
    shapes = {}  # unrecorded (task, arch) -> the generation batch of its first pending run
    for spec in pending:
        if (spec.task, spec.arch) not in rates:
            shapes.setdefault((spec.task, spec.arch),
                              (spec.new_per_generation(), spec.config['episodes']))
    missing = sorted(shapes)
    source = 'the records of the runs so far'
    if missing:
        rates.update(probe_rates(shapes, per_job))
        source = (f'a {PROBE_STEPS}-step probe of {len(missing)} task/arch pair(s)'
                  + (' and the records so far' if len(missing) < len(rates) else ''))
    seconds = sum(remaining_seconds(out, s, rates) + RUN_OVERHEAD_S
                  for s in pending) / jobs
    return seconds, source


def study_status(out: Path) -> list[dict]:
    """Per run: name, state (done / running / damaged / failed / pending), generations,
    seconds left; a damaged run's error says which of its files is damaged."""
    out = Path(out)
    manifest = records.read_manifest(out)
    specs = [records.spec_from_manifest(e) for e in manifest['runs']]
    failures = records.read_failures(out)
    rates = recorded_rates(out, specs)
    rows = []
    for spec in specs:
        directory = records.run_dir(out, spec.name)
        done_generations = len(records.history_or_empty(directory))
        damaged = records.damage(directory)
        if records.is_done(directory, spec.config):
            state = 'done'
        elif records.is_running(directory):
            state = 'running'
        elif damaged:
            state = 'damaged'
        elif spec.name in failures:
            state = 'failed'
        else:
            state = 'pending'
        rows.append({'name': spec.name, 'state': state, 'generations': done_generations,
                     'of': spec.config['generations'],
                     'seconds_left': remaining_seconds(out, spec, rates)
                     + (RUN_OVERHEAD_S if state in ('pending', 'damaged') else 0.0),
                     'error': failures.get(spec.name, '') if state == 'failed' else
                     'damaged ' + '; '.join(damaged) + ' (lowg-study run repairs it)'
                     if state == 'damaged' else ''})
    return rows
