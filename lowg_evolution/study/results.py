"""A study's runs as the report reads them (:class:`Run`), and their rows of results.csv.

A :class:`Run` is one run of the manifest with what its directory holds: final.json (the
best individual's final-test returns), history.csv, provenance.json and its state (done,
failed, damaged, pending). results.csv holds only what the runs compute (no wall times)
and, in ``commit`` and ``dirty``, the source each run came from (its provenance.json): an
interrupted and resumed study writes the same file, byte for byte, as an uninterrupted one.
"""
import csv
import io
import math
from pathlib import Path

import numpy as np
import yaml

from lowg_evolution import provenance as provenance_info
from lowg_evolution.study import behaviour, records, stats

RESULT_COLUMNS = ('run', 'task', 'arch', 'algo', 'seed', 'grid', 'state', 'generations',
                  'final_episodes', 'median', 'mean', 'std', 'failures', 'best_fitness',
                  *behaviour.GAIT_COLUMNS, 'error', 'commit', 'dirty')
# The columns of results.csv that are not computed by the run itself (verify skips them).
NOT_FROM_THE_RUN = ('error', 'commit', 'dirty')


class Run:
    """One run of the study with what its directory holds."""

    def __init__(self, out: Path, spec, failures: dict):
        self.spec = spec
        self.directory = records.run_dir(out, spec.name)
        self.final = records.final_result(self.directory)
        self.done = records.is_done(self.directory, spec.config)
        self.history = records.history_or_empty(self.directory)
        self.error = failures.get(spec.name, '')
        damaged = records.damage(self.directory)  # that run's problem alone
        if damaged and not self.done:
            self.error = f'damaged {"; ".join(damaged)} (lowg-study run repairs it)'
        self.state = 'done' if self.done else ('damaged' if damaged else
                                               'failed' if self.error else 'pending')
        self.returns = np.asarray(self.final['returns'], dtype=np.float64) \
            if self.done and self.final and 'returns' in self.final else None
        self.provenance = records.provenance(self.directory)

    @property
    def config_file(self) -> dict | None:
        """The run's config.yaml as it is (threads included), None when unreadable."""
        try:
            with open(self.directory / 'config.yaml', encoding='utf-8') as stream:
                data = yaml.safe_load(stream)
        except (OSError, UnicodeDecodeError, yaml.YAMLError):
            return None
        return data if isinstance(data, dict) else None

    @property
    def environment(self) -> str:
        """The Python and package versions of the run's sessions, one line ('mixed: ...'
        when its sessions differ, '' without provenance)."""
        if self.provenance is None:
            return ''
        texts = list(dict.fromkeys(environment_text(s)
                                   for s in self.provenance['sessions']))
        return texts[0] if len(texts) == 1 else 'mixed: ' + ' | '.join(texts)

    @property
    def labels(self) -> dict:
        return self.spec.labels

    def matches(self, where: dict) -> bool:
        labels = self.labels
        for key, value in (where or {}).items():
            allowed = value if isinstance(value, list) else [value]
            if labels.get(key) not in allowed:
                return False
        return True


def load_runs(out: Path, manifest: dict) -> list[Run]:
    """Every run of the study in ``out`` (its manifest ``manifest``), in the manifest's
    order."""
    failures = records.read_failures(out)
    return [Run(out, records.spec_from_manifest(e), failures) for e in manifest['runs']]


def key(labels: dict, fields) -> str:
    """The values of ``fields`` (a field or a list of them) in ``labels``, joined by '-'."""
    fields = fields if isinstance(fields, list) else [fields]
    return '-'.join(str(labels.get(f)) for f in fields)


def configurations(runs: list, fields) -> dict:
    """``runs`` grouped by their :func:`key` of ``fields``, in the runs' order."""
    groups = {}
    for run in runs:
        groups.setdefault(key(run.labels, fields), []).append(run)
    return groups


def by_configuration(runs: list) -> dict:
    """``runs`` grouped by configuration (the run's name without its seed)."""
    groups = {}
    for run in runs:
        groups.setdefault(run.spec.configuration, []).append(run)
    return groups


def environment_text(session: dict) -> str:
    env = provenance_info.environment(session)
    return f'Python {env["python"]}; ' + ', '.join(f'{k} {v}'
                                                   for k, v in env['packages'].items())


def grid_text(spec) -> str:
    """The run's grid point as results.csv writes it: ``F=0.1;couples=2``."""
    return ';'.join(f'{k}={v}' for k, v in spec.point)


def final_best(run: Run) -> float:
    """The best fitness of the run's history (NaN without one)."""
    return max((h['best'] for h in run.history), default=math.nan)


def result_row(run: Run) -> dict:
    """The run's row of results.csv (strings and ints; floats as their exact repr)."""
    s = stats.summary(run.returns if run.returns is not None else [])
    best = final_best(run) if run.done else math.nan
    p = run.provenance
    return {
        'run': run.spec.name, 'task': run.spec.task, 'arch': run.spec.arch,
        'algo': run.spec.algo, 'seed': run.spec.seed, 'grid': grid_text(run.spec),
        'state': run.state, 'generations': len(run.history) if run.done else '',
        'final_episodes': s['n'] if run.done else '',
        'median': repr(s['median']) if run.done else '',
        'mean': repr(s['mean']) if run.done else '',
        'std': repr(s['std']) if run.done else '',
        'failures': run.final.get('failures', '') if run.done else '',
        'best_fitness': repr(best) if run.done else '',
        **behaviour.gait_row(run),
        'error': run.error,
        'commit': p['commit'] if p else '',
        'dirty': {True: 'true', False: 'false'}.get(p['dirty'], '') if p else ''}


def results_csv(runs: list[Run]) -> str:
    """results.csv: one :func:`result_row` per run."""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=RESULT_COLUMNS, lineterminator='\n')
    writer.writeheader()
    for run in runs:
        writer.writerow(result_row(run))
    return out.getvalue()
