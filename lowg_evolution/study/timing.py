"""The report's "Time" section and timing.csv: seconds per generation and per epoch.

Measured, not extrapolated: from each run's history.csv (wall time and env steps after
every generation, on the machine that ran it). An epoch's time is the generations plus the
epoch's re-test, the mean over the run's finished epochs; the final test is not included.
The study file's ``thesis_timing`` (algo -> arch -> seconds per epoch) puts the thesis'
Table 16 beside it.
"""
import csv
import io
import math

import numpy as np

from lowg_evolution.study import figures
from lowg_evolution.study.markdown import duration, Page

TIMING_COLUMNS = ('run', 'generations', 'wall_s', 's_per_generation', 'env_steps',
                  'env_steps_per_s', 'epoch', 's_per_epoch')


def timing_rows(runs: list) -> list[dict]:
    """Per run with a history, its row of timing.csv (and its spec, as ``_spec``)."""
    rows = []
    for run in runs:
        if not run.history:
            continue
        history = run.history
        wall = history[-1]['wall_s']
        epoch = run.spec.config['epoch']
        ends = [history[i]['wall_s'] for i in range(epoch - 1, len(history), epoch)]
        epochs = [b - a for a, b in zip([0.0] + ends, ends)]
        rows.append({'run': run.spec.name, 'generations': len(history), 'wall_s': wall,
                     's_per_generation': wall / len(history),
                     'env_steps': int(history[-1]['env_steps']),
                     'env_steps_per_s': history[-1]['env_steps'] / wall if wall else math.nan,
                     'epoch': epoch,
                     's_per_epoch': float(np.mean(epochs)) if epochs else math.nan,
                     '_spec': run.spec})
    return rows


def write_timing(page: Page, runs: list, thesis: dict | None) -> list[dict]:
    """The Time section (table and bar chart per configuration); returns :func:`timing_rows`."""
    rows = timing_rows(runs)
    page.md('## Time', '',
            "From each run's history.csv (wall time and env steps after every "
            'generation, measured on this machine, not extrapolated): seconds per '
            'generation, env steps per second and, where a run finished an epoch, the '
            "measured seconds per epoch (generations plus the epoch's re-test; mean "
            "over the run's epochs). The final test is not included.", '')
    thesis = thesis or {}
    configurations = {}
    for row in rows:
        configurations.setdefault(row['_spec'].configuration, []).append(row)
    table_rows = []
    for configuration, items in configurations.items():
        spec = items[0]['_spec']
        thesis_value = (thesis.get(spec.algo) or {}).get(spec.arch)
        epoch_s = float(np.nanmean([r['s_per_epoch'] for r in items])) \
            if any(r['s_per_epoch'] == r['s_per_epoch'] for r in items) else math.nan
        table_rows.append([
            configuration, str(len(items)),
            f'{np.mean([r["s_per_generation"] for r in items]):.2f}',
            f'{np.mean([r["env_steps_per_s"] for r in items]):.0f}',
            duration(epoch_s),
            '' if thesis_value is None else duration(thesis_value)])
    header = ['configuration', 'runs', 's / generation', 'env steps / s', 's / epoch']
    if thesis:
        header.append('thesis Table 16, s / epoch (8 threads, i7-8700)')
    else:
        table_rows = [r[:-1] for r in table_rows]
    page.table(header, table_rows)
    if configurations:
        figure = 'time_per_generation.png'
        figures.bars({k: float(np.mean([r['s_per_generation'] for r in v]))
                      for k, v in configurations.items()}, page.figure(figure),
                     'seconds per generation (this machine)', 's / generation')
        page.md(f'![time per generation]({figure})', '')
    return rows


def timing_csv(rows: list[dict]) -> str:
    """timing.csv from :func:`timing_rows`."""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=TIMING_COLUMNS, lineterminator='\n',
                            extrasaction='ignore')
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()
