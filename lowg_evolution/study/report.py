"""``lowg-study report DIR``: DIR/report.md, DIR/results.csv, DIR/timing.csv and figures.

Everything comes from the runs' own files: final.json (the best individual's final-test
returns, one per episode), history.csv (best fitness, env steps and wall time per
generation) and population_fitness.npz (every individual's fitness per generation; row 0
the initial population). The study file's ``tables`` give the thesis' tables in their shape
with the thesis' values beside ours, its ``comparisons`` the thesis' claims, tested with
Welch's t-test (:mod:`lowg_evolution.study.stats`).

With several seeds per configuration a table cell is the mean over seeds of each seed's
statistic, ``± the std across seeds``; the tests are run twice: on the pooled final-test
episodes (the thesis' test, n = seeds x episodes) and across seeds (one value per seed, the
mean of its final test), which also counts how much a configuration varies from run to run.

results.csv holds only what the runs compute (no wall times) and, in ``commit`` and
``dirty``, the source each run came from (its provenance.json): an interrupted and resumed
study writes the same file, byte for byte, as an uninterrupted one.

Provenance: the report's "Provenance" section counts the runs per (commit, dirty,
environment), and a WARNING line under the title says when the finished runs came from
more than one commit or environment, from a tree with uncommitted changes, or have no
provenance.json (made before it existed). ``runs.json`` holds per run its name, labels,
state, config.yaml, provenance.json, best fitness per generation and final-test returns:
what ``lowg-study verify`` (:mod:`lowg_evolution.study.verify`) regenerates and compares.
"""
import csv
from datetime import datetime, timezone
import io
import math
import os
from pathlib import Path
import platform
import re
import shlex
import subprocess

import numpy as np
import yaml

from lowg_evolution import optimizers
from lowg_evolution import provenance as provenance_info
from lowg_evolution.run_files import atomic_write_text, write_json
from lowg_evolution.study import behaviour, figures, records, stats
from lowg_evolution.study.runner import spec_from_manifest
from lowg_snn_controller.policy import ARCHITECTURES

RESULT_COLUMNS = ('run', 'task', 'arch', 'algo', 'seed', 'grid', 'state', 'generations',
                  'final_episodes', 'median', 'mean', 'std', 'failures', 'best_fitness',
                  *behaviour.GAIT_COLUMNS, 'error', 'commit', 'dirty')
# The columns of results.csv that are not computed by the run itself (verify skips them).
NOT_FROM_THE_RUN = ('error', 'commit', 'dirty')
RUNS_JSON = 'runs.json'
RUNS_JSON_VERSION = 1
TIMING_COLUMNS = ('run', 'generations', 'wall_s', 's_per_generation', 'env_steps',
                  'env_steps_per_s', 'epoch', 's_per_epoch')
COMPARABILITY = (
    "Absolute values cannot be compared with the thesis: the rover's fitness constants "
    '(speed reward, energy and impact costs, survival reward: the fitness regimes of '
    "config/worlds.yaml, each run's in its config.yaml and final.json) are ours, "
    "since the thesis does not give them, and the benchmarks are Gymnasium's v5 tasks, "
    'not the v2 ones the thesis used (they no longer install). Compare orderings and '
    'significance, not numbers.')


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
        texts = list(dict.fromkeys(_environment_text(s)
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


def _key(labels: dict, fields) -> str:
    fields = fields if isinstance(fields, list) else [fields]
    return '-'.join(str(labels.get(f)) for f in fields)


ACRONYMS = tuple(ARCHITECTURES) + optimizers.names()


def _upper(text: str) -> str:
    """Architectures and algorithms in capitals (SNN, DE), everything else as it is."""
    return text.upper() if text in ACRONYMS else text


def _display(key: str) -> str:
    return ' - '.join(_upper(part) for part in key.split('-'))


def _slug(text: str) -> str:
    return re.sub(r'[^a-z0-9]+', '_', text.lower()).strip('_')


def _number(value: float) -> str:
    return 'n/a' if value != value else f'{value:.1f}'


def _duration(seconds: float) -> str:
    if seconds != seconds:
        return 'n/a'
    return f'{seconds:.1f} s' + (f' ({seconds / 3600:.2f} h)' if seconds >= 360 else '')


def _cell(runs: list, statistic: str, thesis=None) -> str:
    """The mean over seeds of each seed's statistic (± std across seeds), thesis beside."""
    values = [stats.summary(r.returns)[statistic] for r in runs if r.returns is not None]
    if not values:
        text = 'n/a'
    elif len(values) == 1:
        text = _number(values[0])
    else:
        text = f'{_number(float(np.mean(values)))} ± {_number(float(np.std(values)))}'
    if thesis is not None:
        text += f' (thesis {thesis})'
    return text


def _environment_text(session: dict) -> str:
    env = provenance_info.environment(session)
    return f'Python {env["python"]}; ' + ', '.join(f'{k} {v}'
                                                   for k, v in env['packages'].items())


def _grid_text(spec) -> str:
    return ';'.join(f'{k}={v}' for k, v in spec.point)


def _git_commit() -> str:
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=root, capture_output=True,
                              text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                               cwd=root, capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return 'unknown (no git)'
    if not head:
        return 'unknown (not a git checkout)'
    return head + (' (with uncommitted changes in the tree)' if dirty.strip() else '')


class Report:
    """Builds the report of the study in ``out`` (see the module docstring)."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.manifest = records.read_manifest(self.out)
        self.definition = self.manifest.get('definition') or {}
        failures = records.read_failures(self.out)
        self.runs = [Run(self.out, spec_from_manifest(e), failures)
                     for e in self.manifest['runs']]
        self.lines: list[str] = []
        self.figures: list[str] = []
        self.leaders: list[tuple] = []

    # -- helpers -----------------------------------------------------------------------
    def _configurations(self, runs: list, fields) -> dict:
        groups = {}
        for run in runs:
            groups.setdefault(_key(run.labels, fields), []).append(run)
        return groups

    def _figure(self, name: str) -> Path:
        self.figures.append(name)
        return self.out / name

    def _md(self, *lines: str) -> None:
        self.lines.extend(lines)

    def _table(self, header: list[str], rows: list[list[str]]) -> None:
        self._md('| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header))
        for row in rows:
            self._md('| ' + ' | '.join(row) + ' |')
        self._md('')

    # -- sections ----------------------------------------------------------------------
    def header(self) -> None:
        m = self.manifest
        study_file = m.get('study_file', 'STUDY.yaml')
        out = shlex.quote(str(self.out))
        done = sum(r.done for r in self.runs)
        self._md(f'# Study `{m["study"]}`, preset `{m["preset"]}`', '')
        warning = self.provenance_warning()
        if warning:
            self._md(f'**WARNING: {warning}**', '')
        if self.definition.get('title'):
            self._md(str(self.definition['title']), '')
        self._md('Regenerate (runs that are done are kept; the report is rebuilt from them):',
                 '', '```', f'lowg-study run {shlex.quote(study_file)} --preset '
                 f'{m["preset"]} --out {out} && lowg-study report {out}', '```', '',
                 f'- runs: {len(self.runs)} ({done} done, '
                 f'{sum(r.state == "failed" for r in self.runs)} failed, '
                 + (f'{sum(r.state == "damaged" for r in self.runs)} damaged, '
                    if any(r.state == 'damaged' for r in self.runs) else '')
                 + f'{sum(r.state == "pending" for r in self.runs)} not finished)',
                 f'- commit: {_git_commit()}',
                 f'- machine: {platform.platform()}, {platform.machine()}, '
                 f'{os.cpu_count()} CPUs ({platform.processor() or "unknown processor"})',
                 f'- date: {datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")}', '')
        first = next((r for r in self.runs), None)
        if first is not None:
            c = first.spec.config
            self._md(f'Protocol: population {c["population"]}, {c["episodes"]} episode(s) per '
                     f'new individual, re-test of the population on {c["retest_episodes"]} '
                     f'episodes every {c["epoch"]} generations, {c["generations"]} generations'
                     f'{" (early stop)" if c["early_stop"] else ""}, final test of the best '
                     f'on {c["final_episodes"]} episodes; seeds '
                     f'{sorted({r.spec.seed for r in self.runs})}.', '')
        if self.definition.get('description'):
            self._md(' '.join(str(self.definition['description']).split()), '')
        self._md(f'**Comparability.** {COMPARABILITY}', '')

    def verdicts(self) -> None:
        claims = self.definition.get('comparisons') or []
        if not claims:
            return
        self._md("## The thesis' claims, tested", '',
                 f"Welch's t-test (scipy.stats.ttest_ind, equal_var=False, two-sided) on the "
                 f'best individual\'s final-test returns; a claim "A > B" holds when A\'s '
                 f'mean is higher with p < {stats.ALPHA}.', '')
        self.leaders = []
        for claim in claims:
            for line in self._claim(claim):
                self._md(line)
        self._md('')
        snn = [item for item in self.leaders if item[1] == 'SNN']
        if snn:
            self._md("**Is the spiking controller ahead of the others?** (the SNN's final test "
                     'against each other architecture, Welch p < 0.05) '
                     + '; '.join(f'{label}: {"yes" if ahead else "no"}'
                                 for label, _, ahead in snn) + '.', '')

    def _claim(self, claim: dict) -> list[str]:
        by, order = claim['by'], [str(v) for v in claim['order']]
        expect = claim.get('expect', 'order')
        base = [r for r in self.runs if r.matches(claim.get('where'))]
        groups = {'': base}
        if claim.get('per'):
            groups = {}
            for run in base:
                groups.setdefault(str(run.labels.get(claim['per'])), []).append(run)
        lines = []
        for group, runs in groups.items():
            label = claim.get('label', '')
            if group:
                label = f'{label} with {_upper(group)}'
            names = [_upper(v) for v in order]
            claim_text = (' ~ '.join(names) + ' (no significant difference)'
                          if expect == 'no_difference' else ' > '.join(names))
            per_value = [[r for r in runs if str(r.labels.get(by)) == v and r.returns is not None]
                         for v in order]
            if any(not v for v in per_value):
                missing = [n for n, v in zip(names, per_value) if not v]
                lines.append(f'- **{claim_text} on {label}**: not tested (no finished run of '
                             f'{", ".join(missing)})')
                continue
            pooled = [np.concatenate([r.returns for r in v]) for v in per_value]
            result = stats.verdict(names, pooled, expect)
            answer = 'yes' if result['holds'] else 'no'
            text = f'- **{claim_text} on {label}: {answer}** — ' + '; '.join(result['pairs'])
            if claim.get('thesis'):
                text += f' (thesis: {claim["thesis"]})'
            lines.append(text)
            if expect == 'order' and by == 'arch':
                self.leaders.append((label, names[0], result['leader']))
            if expect == 'order' and len(names) > 2:
                lines.append(f'  - {names[0]} ahead of every other: '
                             f'{"yes" if result["leader"] else "no"} ('
                             + '; '.join(result['leader_pairs']) + ')')
            seeds = [[float(r.returns.mean()) for r in v] for v in per_value]
            if all(len(s) >= 2 for s in seeds):
                across = stats.verdict(names, seeds, expect)
                lines.append(f'  - across seeds (one mean per seed, n = '
                             f'{", ".join(str(len(s)) for s in seeds)}): '
                             f'{"yes" if across["holds"] else "no"} — '
                             + '; '.join(across['pairs']))
        return lines

    def tables(self) -> None:
        for table in self.definition.get('tables') or []:
            if table.get('kind', 'table') == 'grid_top':
                self.grid_top(table)
            else:
                self.one_table(table)

    def one_table(self, table: dict) -> None:
        runs = [r for r in self.runs if r.matches(table.get('where'))]
        name = str(table['name'])
        self._md(f'## {name}: {table.get("title", "")}', '')
        thesis = table.get('thesis') or {}
        rows_field, columns_field = table['rows'], table.get('columns')
        by_row = self._configurations(runs, rows_field)
        if columns_field:
            statistic = table.get('statistic', 'median')
            columns = list(self._configurations(runs, columns_field))
            header = ['', *[_display(c) for c in columns]]
            rows = []
            for row_key, row_runs in by_row.items():
                cells = [_display(row_key)]
                for column in columns:
                    cell_runs = [r for r in row_runs
                                 if _key(r.labels, columns_field) == column]
                    cells.append(_cell(cell_runs, statistic,
                                       (thesis.get(row_key) or {}).get(column)))
                rows.append(cells)
            self._md(f'Final-test {statistic} per configuration' + (
                ' (mean over seeds ± std across seeds)' if self._seeds(runs) > 1 else '')
                + ", the thesis' value in brackets.", '')
            self._table(header, rows)
        else:
            statistics = table.get('statistics', ['mean', 'median', 'std'])
            header = ['', *[s.capitalize() for s in statistics], 'n']
            rows = []
            for row_key, row_runs in by_row.items():
                done = [r for r in row_runs if r.returns is not None]
                rows.append([_display(row_key),
                             *[_cell(row_runs, s, (thesis.get(row_key) or {}).get(s))
                               for s in statistics],
                             f'{len(done)} run(s) x {done[0].returns.size if done else 0}'])
            self._table(header, rows)
        if table.get('note'):
            self._md(' '.join(str(table['note']).split()), '')
        slug = _slug(name)
        group_fields = [f for f in (rows_field if isinstance(rows_field, list)
                                    else [rows_field])]
        if columns_field:
            group_fields += columns_field if isinstance(columns_field, list) \
                else [columns_field]
        order = ('task', 'arch', 'algo')
        group_fields.sort(key=lambda f: order.index(f) if f in order else len(order))
        configurations = self._configurations(runs, group_fields)
        series = {_display(k): [(np.array([h['generation'] for h in r.history]),
                                 np.array([h['best'] for h in r.history]))
                                for r in v if r.history]
                  for k, v in configurations.items()}
        curves = f'{slug}_curves.png'
        figures.curves(series, self._figure(curves), f'{name}: best fitness over generations')
        samples = {f'{_display(k)}\n({len([r for r in v if r.returns is not None])} run(s))':
                   np.concatenate([r.returns for r in v if r.returns is not None])
                   for k, v in configurations.items()
                   if any(r.returns is not None for r in v)}
        box = f'{slug}_box.png'
        figures.boxes(samples, self._figure(box),
                      f'{name}: final test of the best individual (all episodes, all seeds)')
        self._md(f'![{name} fitness curves]({curves})', '', f'![{name} final tests]({box})', '')
        if any(behaviour.gait_summary(r) for r in runs):
            self._md(f"What the rovers of {name} did: the gait metrics of every seed's "
                     'final-test episodes (medians; cost of transport where the rover '
                     "advanced; verdicts by lowg_rover_sim.gait's thresholds).", '')
            self._table(behaviour.BEHAVIOUR_HEADER, behaviour.behaviour_rows(
                {_display(k): v for k, v in configurations.items()}))

    def filmstrips(self) -> None:
        """Per configuration, the best run's first final-test episode in a few frames."""
        configurations = {}
        for run in self.runs:
            configurations.setdefault(run.spec.configuration, []).append(run)
        rows = []
        for name, runs in configurations.items():
            best = behaviour.best_run(runs)
            if best is None:
                continue
            film = f'filmstrip_{_slug(name)}.png'
            why = behaviour.filmstrip(best, self.out / film)
            first = (best.final.get('gait') or {}).get('episodes', [{}])[0]
            what = (f'{first.get("verdict", "?")}, {first.get("distance_m", 0.0):.2f} m in '
                    f'{first.get("steps", 0)} steps')
            if why is None:
                self.figures.append(film)
                rows.append([name, best.spec.name, what, f'![{name}]({film})'])
            else:
                rows.append([name, best.spec.name, what, f'not rendered ({why})'])
        if rows:
            self._md('## What the best rovers do', '',
                     'Per configuration, the run with the best final-test median, on its first '
                     'final-test episode: six frames from the first control step to the last '
                     '(python -m lowg_evolution.tools.filmstrip RUN_DIR OUT.png).', '')
            self._table(['configuration', 'best run', 'first final-test episode', 'gait'],
                        rows)

    def _seeds(self, runs: list) -> int:
        counts = {}
        for run in runs:
            counts[run.spec.configuration] = counts.get(run.spec.configuration, 0) + 1
        return max(counts.values()) if counts else 0

    def grid_top(self, table: dict) -> None:
        top = int(table.get('top', 12))
        name = str(table['name'])
        self._md(f'## {name}: {table.get("title", "")}', '')
        if table.get('note'):
            self._md(' '.join(str(table['note']).split()), '')
        for algo in sorted({r.spec.algo for r in self.runs if r.matches(table.get('where'))}):
            runs = [r for r in self.runs if r.matches(table.get('where'))
                    and r.spec.algo == algo]
            configurations = {}
            for run in runs:
                configurations.setdefault(_grid_text(run.spec) or run.spec.configuration,
                                          []).append(run)
            scored = []
            for point, point_runs in configurations.items():
                done = [r for r in point_runs if r.returns is not None]
                if not done:
                    continue
                median = float(np.mean([np.median(r.returns) for r in done]))
                best = float(np.mean([max((h['best'] for h in r.history), default=math.nan)
                                      for r in done]))
                scored.append((median, point, done, best))
            scored.sort(key=lambda item: -item[0])
            failed = [r for r in runs if r.state == 'failed']
            self._md(f'### {algo.upper()}: the top {min(top, len(scored))} of '
                     f'{len(configurations)} grid points (final-test median)', '')
            self._table(['rank', 'hyperparameters', 'final median', 'final mean', 'final std',
                         'best training fitness'],
                        [[str(i + 1), point.replace(';', ', '), _number(median),
                          _number(float(np.mean([r.returns.mean() for r in done]))),
                          _number(float(np.mean([r.returns.std() for r in done]))),
                          _number(best)]
                         for i, (median, point, done, best) in enumerate(scored[:top])])
            if failed:
                self._md(f'{len(failed)} grid point(s) failed: ' + '; '.join(
                    f'{_grid_text(r.spec)}: {r.error}' for r in failed[:5])
                    + (' ...' if len(failed) > 5 else ''), '')
            series = {point.replace(';', ' '): [(np.array([h['generation'] for h in r.history]),
                                                 np.array([h['best'] for h in r.history]))
                                                for r in done if r.history]
                      for _, point, done, _ in scored[:top]}
            figure = f'{_slug(name)}_{algo}_top{top}.png'
            figures.curves(series, self._figure(figure),
                           f'{name}, {algo.upper()}: best fitness of the top {top}')
            self._md(f'![{name} {algo} top {top}]({figure})', '')

    def seeds(self) -> None:
        """Per configuration with several seeds: each seed's final-test median and mean."""
        configurations = {}
        for run in self.runs:
            configurations.setdefault(run.spec.configuration, []).append(run)
        if max((len(v) for v in configurations.values()), default=0) < 2:
            return
        seeds = sorted({r.spec.seed for r in self.runs})
        self._md('## Seeds', '', "Each seed's final-test median (mean) per configuration, "
                 "and the spread across seeds (std of the seeds' medians): how much one run "
                 'of a configuration says about the configuration.', '')
        rows = []
        for configuration, runs in configurations.items():
            by_seed = {r.spec.seed: r for r in runs}
            cells = []
            for seed in seeds:
                run = by_seed.get(seed)
                if run is None or run.returns is None:
                    cells.append('n/a')
                else:
                    cells.append(f'{_number(float(np.median(run.returns)))} '
                                 f'({_number(float(run.returns.mean()))})')
            medians = [float(np.median(r.returns)) for r in runs if r.returns is not None]
            spread = _number(float(np.std(medians))) if len(medians) > 1 else 'n/a'
            rows.append([configuration, *cells, spread])
        self._table(['configuration', *[f'seed {s}' for s in seeds], 'spread of the medians'],
                    rows)

    def initial_populations(self) -> None:
        self._md('## Initial populations', '',
                 'The fitness of every individual of the random initial population '
                 "(population_fitness.npz, row 0), per task and architecture: the thesis' "
                 'Figs 26, 31 and 35 (a "small random search"). GA and DE runs of one seed '
                 'share their initial population; each (task, arch, seed, population) is '
                 'counted once.', '')
        for task in dict.fromkeys(r.spec.task for r in self.runs):
            samples, missing = {}, []
            seen = set()
            for run in self.runs:
                if run.spec.task != task:
                    continue
                key = (run.spec.arch, run.spec.seed, run.spec.config['population'])
                if key in seen:
                    continue
                data = records.population_fitness(run.directory)
                if data is None or data['fitness'].shape[0] == 0:
                    if run.history:
                        missing.append(run.spec.name)
                    continue
                seen.add(key)
                samples.setdefault(_upper(run.spec.arch), []).append(data['fitness'][0])
            if missing and not samples:
                self._md(f'- {task}: skipped, the runs lack population_fitness.npz '
                         f'({", ".join(missing[:4])}{" ..." if len(missing) > 4 else ""})')
                continue
            if not samples:
                self._md(f'- {task}: no run has started yet')
                continue
            pooled = {k: np.concatenate(v) for k, v in samples.items()}
            figure = f'initial_population_{_slug(task)}.png'
            figures.distributions(pooled, self._figure(figure),
                                  f'{task}: fitness of the initial populations')
            summary = '; '.join(f'{k} median {_number(float(np.nanmedian(v)))}, best '
                                f'{_number(float(np.nanmax(v)))}' for k, v in pooled.items())
            self._md(f'- {task}: {summary}' + (f' ({len(missing)} run(s) lack the file)'
                                               if missing else ''), '',
                     f'![{task} initial populations]({figure})', '')
        self._md('')

    def timing(self) -> list[dict]:
        """Time per generation and per epoch, env steps per second, from history.csv."""
        rows = []
        for run in self.runs:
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
        self._md('## Time', '',
                 "From each run's history.csv (wall time and env steps after every "
                 'generation, measured on this machine, not extrapolated): seconds per '
                 'generation, env steps per second and, where a run finished an epoch, the '
                 "measured seconds per epoch (generations plus the epoch's re-test; mean "
                 "over the run's epochs). The final test is not included.", '')
        thesis = self.definition.get('thesis_timing') or {}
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
                _duration(epoch_s),
                '' if thesis_value is None else _duration(thesis_value)])
        header = ['configuration', 'runs', 's / generation', 'env steps / s', 's / epoch']
        if thesis:
            header.append('thesis Table 16, s / epoch (8 threads, i7-8700)')
        else:
            table_rows = [r[:-1] for r in table_rows]
        self._table(header, table_rows)
        if configurations:
            figure = 'time_per_generation.png'
            figures.bars({k: float(np.mean([r['s_per_generation'] for r in v]))
                          for k, v in configurations.items()}, self._figure(figure),
                         'seconds per generation (this machine)', 's / generation')
            self._md(f'![time per generation]({figure})', '')
        return rows

    def provenance_problems(self) -> list[str]:
        """Why the finished runs do not come from one clean commit and environment."""
        done = [r for r in self.runs if r.done]
        known = [r for r in done if r.provenance is not None]
        problems = []
        missing = len(done) - len(known)
        if missing:
            problems.append(f'{missing} of {len(done)} finished run(s) have no provenance.json '
                            '(made before provenance was recorded: what produced them is '
                            'unknown)')
        dirty = sum(r.provenance['dirty'] is not False for r in known)
        if dirty:
            problems.append(f'{dirty} run(s) came from a tree with uncommitted changes '
                            '(or not from a git checkout)')
        commits = {c for r in known for c in str(r.provenance['commit']).split('+')}
        if len(commits) > 1:
            problems.append(f'the runs come from {len(commits)} commits')
        environments = {r.environment for r in known}
        if len(environments) > 1 or any(e.startswith('mixed') for e in environments):
            problems.append(f'the runs come from {len(environments)} environments '
                            '(Python and package versions)')
        return problems

    def provenance_warning(self) -> str:
        problems = self.provenance_problems()
        if not problems:
            return ''
        return ('these results may not regenerate from one commit: ' + '; '.join(problems)
                + '. A committed report must come from one clean commit (see Provenance).')

    def provenance_section(self) -> None:
        """The commits, dirty flags and environments of the runs, with run counts."""
        self._md('## Provenance', '', 'What produced each run (its provenance.json: commit, '
                 'uncommitted changes, Python and package versions, machine). `lowg-study '
                 'verify` regenerates runs from runs.json and compares them with '
                 'results.csv, bit for bit.', '')
        started = [r for r in self.runs if r.done or r.provenance is not None]
        environments = list(dict.fromkeys(r.environment for r in started if r.provenance))
        combinations = {}
        for run in started:
            if run.provenance is None:
                key = ('none (no provenance.json)', 'unknown', '')
            else:
                p = run.provenance
                dirty = {True: 'yes', False: 'no'}.get(p['dirty'], 'unknown')
                others = [t for t in p['problems'] if 'uncommitted' not in t]
                if others:  # resumed at another commit or environment, say
                    dirty += ' (' + ', '.join(others) + ')'
                key = (f'`{p["commit"]}`', dirty,
                       f'E{environments.index(run.environment) + 1}')
            combinations.setdefault(key, []).append(run)
        self._table(['commit', 'uncommitted changes', 'environment', 'runs'],
                    [[*key, str(len(runs))] for key, runs in combinations.items()])
        for i, text in enumerate(environments):
            self._md(f'- E{i + 1}: {text}')
        machines = {}
        for run in started:
            for session in (run.provenance or {}).get('sessions', []):
                m = session.get('machine') or {}
                name = f'{m.get("hostname")} ({m.get("processor")}, {m.get("cpus")} CPUs)'
                machines.setdefault(name, set()).add(run.spec.name)
        if machines:
            self._md('- machines: ' + '; '.join(f'{k}: {len(v)} run(s)'
                                               for k, v in machines.items()))
        self._md(f'- this report: {_git_commit()}', '')

    def runs_json(self) -> dict:
        """runs.json: per run what regenerates it and what it gave (see the module doc)."""
        tool = provenance_info.git_state()
        return {'version': RUNS_JSON_VERSION, 'study': self.manifest.get('study'),
                'preset': self.manifest.get('preset'),
                'report_commit': tool['commit'], 'report_dirty': tool['dirty'],
                'runs': [{'name': r.spec.name, 'labels': r.labels,
                          'point': [list(p) for p in r.spec.point], 'state': r.state,
                          'config': r.config_file if r.done else None,
                          'provenance': r.provenance,
                          'history_best': [h['best'] for h in r.history] if r.done else None,
                          'final_returns': r.returns.tolist() if r.returns is not None
                          else None}
                         for r in self.runs]}

    def failures(self) -> None:
        failed = [r for r in self.runs if r.state in ('failed', 'damaged')]
        pending = [r for r in self.runs if r.state == 'pending']
        if not failed and not pending:
            return
        self._md('## Runs not in the results', '')
        for run in failed:
            self._md(f'- {run.spec.name}: ' + ('' if run.state == 'damaged' else 'failed: ')
                     + run.error)
        for run in pending:
            self._md(f'- {run.spec.name}: not finished')
        self._md('')

    # -- files -------------------------------------------------------------------------
    def results_csv(self) -> str:
        out = io.StringIO()
        writer = csv.DictWriter(out, fieldnames=RESULT_COLUMNS, lineterminator='\n')
        writer.writeheader()
        for run in self.runs:
            writer.writerow(result_row(run))
        return out.getvalue()

    @staticmethod
    def final_best(run: Run) -> float:
        return final_best(run)

    def write(self) -> Path:
        self.header()
        self.verdicts()
        self.tables()
        self.filmstrips()
        self.seeds()
        self.initial_populations()
        timing = self.timing()
        self.failures()
        self.provenance_section()
        atomic_write_text(self.out / 'results.csv', self.results_csv())
        write_json(self.out / RUNS_JSON, self.runs_json())
        out = io.StringIO()
        writer = csv.DictWriter(out, fieldnames=TIMING_COLUMNS, lineterminator='\n',
                                extrasaction='ignore')
        writer.writeheader()
        writer.writerows(timing)
        atomic_write_text(self.out / 'timing.csv', out.getvalue())
        self._md('Files: results.csv (one row per run: the final test), timing.csv (time per '
                 'run), runs.json (what regenerates each run: `lowg-study verify`) and the '
                 'figures above, beside this report.', '')
        atomic_write_text(self.out / 'report.md', '\n'.join(self.lines).rstrip() + '\n')
        return self.out / 'report.md'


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
        'algo': run.spec.algo, 'seed': run.spec.seed, 'grid': _grid_text(run.spec),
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


def write_report(out: Path) -> Path:
    """Write DIR/report.md, results.csv, timing.csv and the figures; return report.md."""
    return Report(out).write()
