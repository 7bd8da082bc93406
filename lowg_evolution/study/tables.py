"""The report's result sections: the thesis' tables, the grid's top, seeds, initial
populations.

A study file's ``tables`` give the thesis' tables in their shape with the thesis' values
beside ours (``kind: table``: rows x columns of one statistic, or rows x statistics), or a
grid search's best points per algorithm (``kind: grid_top``), each with its fitness
curves and box plots (:mod:`lowg_evolution.study.figures`). With several seeds per
configuration a cell is the mean over seeds of each seed's statistic, ``± the std across
seeds`` (:func:`lowg_evolution.study.markdown.cell`).
"""
import math

import numpy as np

from lowg_evolution.study import behaviour, figures, records
from lowg_evolution.study.markdown import (
    cell,
    display,
    number,
    one_paragraph,
    Page,
    slug,
    upper,
)
from lowg_evolution.study.results import by_configuration, configurations, grid_text, key

#: the order of a figure's grouping fields
GROUP_ORDER = ('task', 'arch', 'algo')


def write_tables(page: Page, runs: list, tables: list) -> None:
    """Every table of the study file, in its order."""
    for table in tables:
        if table.get('kind', 'table') == 'grid_top':
            grid_top(page, runs, table)
        else:
            one_table(page, runs, table)


def _most_seeds(runs: list) -> int:
    counts = {}
    for run in runs:
        counts[run.spec.configuration] = counts.get(run.spec.configuration, 0) + 1
    return max(counts.values()) if counts else 0


def _curves(runs: list) -> list:
    """(generations, best fitness) per run with a history."""
    return [(np.array([h['generation'] for h in r.history]),
             np.array([h['best'] for h in r.history])) for r in runs if r.history]


def one_table(page: Page, runs: list, table: dict) -> None:
    """A thesis table, its fitness curves and box plots, and its rovers' gait metrics."""
    runs = [r for r in runs if r.matches(table.get('where'))]
    name = str(table['name'])
    page.md(f'## {name}: {table.get("title", "")}', '')
    thesis = table.get('thesis') or {}
    rows_field, columns_field = table['rows'], table.get('columns')
    by_row = configurations(runs, rows_field)
    if columns_field:
        statistic = table.get('statistic', 'median')
        columns = list(configurations(runs, columns_field))
        header = ['', *[display(c) for c in columns]]
        rows = []
        for row_key, row_runs in by_row.items():
            cells = [display(row_key)]
            for column in columns:
                cell_runs = [r for r in row_runs if key(r.labels, columns_field) == column]
                cells.append(cell(cell_runs, statistic,
                                  (thesis.get(row_key) or {}).get(column)))
            rows.append(cells)
        page.md(f'Final-test {statistic} per configuration' + (
            ' (mean over seeds ± std across seeds)' if _most_seeds(runs) > 1 else '')
            + ", the thesis' value in brackets.", '')
        page.table(header, rows)
    else:
        statistics = table.get('statistics', ['mean', 'median', 'std'])
        header = ['', *[s.capitalize() for s in statistics], 'n']
        rows = []
        for row_key, row_runs in by_row.items():
            done = [r for r in row_runs if r.returns is not None]
            rows.append([display(row_key),
                         *[cell(row_runs, s, (thesis.get(row_key) or {}).get(s))
                           for s in statistics],
                         f'{len(done)} run(s) x {done[0].returns.size if done else 0}'])
        page.table(header, rows)
    if table.get('note'):
        page.md(one_paragraph(table['note']), '')
    name_slug = slug(name)
    group_fields = list(rows_field if isinstance(rows_field, list) else [rows_field])
    if columns_field:
        group_fields += columns_field if isinstance(columns_field, list) else [columns_field]
    group_fields.sort(key=lambda f: GROUP_ORDER.index(f) if f in GROUP_ORDER
                      else len(GROUP_ORDER))
    groups = configurations(runs, group_fields)
    series = {display(k): _curves(v) for k, v in groups.items()}
    curves = f'{name_slug}_curves.png'
    figures.curves(series, page.figure(curves), f'{name}: best fitness over generations')
    samples = {f'{display(k)}\n({len([r for r in v if r.returns is not None])} run(s))':
               np.concatenate([r.returns for r in v if r.returns is not None])
               for k, v in groups.items() if any(r.returns is not None for r in v)}
    box = f'{name_slug}_box.png'
    figures.boxes(samples, page.figure(box),
                  f'{name}: final test of the best individual (all episodes, all seeds)')
    page.md(f'![{name} fitness curves]({curves})', '', f'![{name} final tests]({box})', '')
    if any(behaviour.gait_summary(r) for r in runs):
        page.md(f"What the rovers of {name} did: the gait metrics of every seed's "
                'final-test episodes (medians; cost of transport where the rover '
                "advanced; verdicts by lowg_rover_sim.gait's thresholds).", '')
        page.table(behaviour.BEHAVIOUR_HEADER, behaviour.behaviour_rows(
            {display(k): v for k, v in groups.items()}))


def grid_top(page: Page, runs: list, table: dict) -> None:
    """Per algorithm, the ``top`` grid points by final-test median, and their curves."""
    top = int(table.get('top', 12))
    name = str(table['name'])
    page.md(f'## {name}: {table.get("title", "")}', '')
    if table.get('note'):
        page.md(one_paragraph(table['note']), '')
    matching = [r for r in runs if r.matches(table.get('where'))]
    for algo in sorted({r.spec.algo for r in matching}):
        algo_runs = [r for r in matching if r.spec.algo == algo]
        points = {}
        for run in algo_runs:
            points.setdefault(grid_text(run.spec) or run.spec.configuration, []).append(run)
        scored = []
        for point, point_runs in points.items():
            done = [r for r in point_runs if r.returns is not None]
            if not done:
                continue
            median = float(np.mean([np.median(r.returns) for r in done]))
            best = float(np.mean([max((h['best'] for h in r.history), default=math.nan)
                                  for r in done]))
            scored.append((median, point, done, best))
        scored.sort(key=lambda item: -item[0])
        failed = [r for r in algo_runs if r.state == 'failed']
        page.md(f'### {algo.upper()}: the top {min(top, len(scored))} of '
                f'{len(points)} grid points (final-test median)', '')
        page.table(['rank', 'hyperparameters', 'final median', 'final mean', 'final std',
                    'best training fitness'],
                   [[str(i + 1), point.replace(';', ', '), number(median),
                     number(float(np.mean([r.returns.mean() for r in done]))),
                     number(float(np.mean([r.returns.std() for r in done]))),
                     number(best)]
                    for i, (median, point, done, best) in enumerate(scored[:top])])
        if failed:
            page.md(f'{len(failed)} grid point(s) failed: ' + '; '.join(
                f'{grid_text(r.spec)}: {r.error}' for r in failed[:5])
                + (' ...' if len(failed) > 5 else ''), '')
        series = {point.replace(';', ' '): _curves(done) for _, point, done, _ in scored[:top]}
        figure = f'{slug(name)}_{algo}_top{top}.png'
        figures.curves(series, page.figure(figure),
                       f'{name}, {algo.upper()}: best fitness of the top {top}')
        page.md(f'![{name} {algo} top {top}]({figure})', '')


def write_seeds(page: Page, runs: list) -> None:
    """Per configuration with several seeds: each seed's final-test median and mean."""
    groups = by_configuration(runs)
    if max((len(v) for v in groups.values()), default=0) < 2:
        return
    seeds = sorted({r.spec.seed for r in runs})
    page.md('## Seeds', '', "Each seed's final-test median (mean) per configuration, "
            "and the spread across seeds (std of the seeds' medians): how much one run "
            'of a configuration says about the configuration.', '')
    rows = []
    for configuration, group in groups.items():
        by_seed = {r.spec.seed: r for r in group}
        cells = []
        for seed in seeds:
            run = by_seed.get(seed)
            if run is None or run.returns is None:
                cells.append('n/a')
            else:
                cells.append(f'{number(float(np.median(run.returns)))} '
                             f'({number(float(run.returns.mean()))})')
        medians = [float(np.median(r.returns)) for r in group if r.returns is not None]
        spread = number(float(np.std(medians))) if len(medians) > 1 else 'n/a'
        rows.append([configuration, *cells, spread])
    page.table(['configuration', *[f'seed {s}' for s in seeds], 'spread of the medians'], rows)


def write_initial_populations(page: Page, runs: list) -> None:
    """Per task, the fitness of the random initial populations (population_fitness.npz)."""
    page.md('## Initial populations', '',
            'The fitness of every individual of the random initial population '
            "(population_fitness.npz, row 0), per task and architecture: the thesis' "
            'Figs 26, 31 and 35 (a "small random search"). GA and DE runs of one seed '
            'share their initial population; each (task, arch, seed, population) is '
            'counted once.', '')
    for task in dict.fromkeys(r.spec.task for r in runs):
        samples, missing = {}, []
        seen = set()
        for run in runs:
            if run.spec.task != task:
                continue
            seen_key = (run.spec.arch, run.spec.seed, run.spec.config['population'])
            if seen_key in seen:
                continue
            data = records.population_fitness(run.directory)
            if data is None or data['fitness'].shape[0] == 0:
                if run.history:
                    missing.append(run.spec.name)
                continue
            seen.add(seen_key)
            samples.setdefault(upper(run.spec.arch), []).append(data['fitness'][0])
        if missing and not samples:
            page.md(f'- {task}: skipped, the runs lack population_fitness.npz '
                    f'({", ".join(missing[:4])}{" ..." if len(missing) > 4 else ""})')
            continue
        if not samples:
            page.md(f'- {task}: no run has started yet')
            continue
        pooled = {k: np.concatenate(v) for k, v in samples.items()}
        figure = f'initial_population_{slug(task)}.png'
        figures.distributions(pooled, page.figure(figure),
                              f'{task}: fitness of the initial populations')
        summary = '; '.join(f'{k} median {number(float(np.nanmedian(v)))}, best '
                            f'{number(float(np.nanmax(v)))}' for k, v in pooled.items())
        page.md(f'- {task}: {summary}' + (f' ({len(missing)} run(s) lack the file)'
                                          if missing else ''), '',
                f'![{task} initial populations]({figure})', '')
    page.md('')
