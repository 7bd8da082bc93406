"""A study file (``config/studies/*.yaml``): the runs of one thesis experiment, and its presets.

A study is the product ``tasks x archs x algos x seeds`` (x, per algorithm, a grid of
hyperparameters or protocol fields), each run an ordinary ``lowg-evolve`` run whose
settings are the study's ``protocol`` (fields of :class:`~lowg_evolution.run_config.
RunConfig`), the algorithm's ``hyper`` and the grid point. A named preset (``thesis``,
``quick``, ``smoke``) overrides protocol fields and run axes::

    study: low_gravity
    tasks: [mars, moon, ceres]
    archs: [snn, rnn, mlp]
    algos: [ga, de]
    seeds: [0]
    protocol: {population: 100, episodes: 15, epoch: 100, ...}
    hyper: {de: {F: 0.1}}                 # per algorithm (default: the thesis' values)
    grid: {ga: {sigma: [0.01, 0.05]}}     # per algorithm: hyper names or protocol fields
    presets:
      thesis: {}
      quick: {generations: 60, seeds: [0, 1]}
    tables: [...]        # what the report shows (lowg_evolution.study.report)
    comparisons: [...]   # the thesis' claims, tested with Welch's t-test

Everything is checked by :func:`load_study` / :meth:`Study.runs` before any run starts;
a mistake raises :class:`StudyError` with one line. That includes what the report will
show: a table's ``rows``, ``columns`` and ``where`` and a comparison's ``where`` and ``per``
name only fields a run has (task, arch, algo, seed and the grid's fields), each ``where``
value is held by some run of some preset, a comparison's ``order`` lists values of its
``by`` that the study runs, and ``hyper`` / ``grid`` name only algorithms the study (a
preset's own: that preset) runs. A table that matches no run of one preset (a smoke preset
leaving a task out) is legitimate: ``lowg-study run`` notes it (:meth:`Study.empty_in`).
Hyperparameter names and values are checked here; what depends on the network size
(e.g. DE needing ``2 * couples + 1`` individuals) is checked by the run itself, which then
fails alone.
"""
import copy
from dataclasses import dataclass, fields
import itertools
from pathlib import Path
import re

from lowg_evolution.optimizers import _REGISTRY as OPTIMIZER_REGISTRY
from lowg_evolution.optimizers.base import build_hyper
from lowg_evolution.run_config import ALGOS, ARCHS, RunConfig
from lowg_rover_sim.cli import UserError
from lowg_rover_sim.config import ConfigError, DEFAULT_EPISODE_STEPS, read_yaml
from lowg_rover_sim.tasks import TASKS

AXES = ('tasks', 'archs', 'algos', 'seeds')
RUN_FIELDS = ('task', 'arch', 'algo', 'seed', 'threads', 'hyper', 'controller')
PROTOCOL_FIELDS = tuple(f.name for f in fields(RunConfig) if f.name not in RUN_FIELDS)
PRESET_KEYS = PROTOCOL_FIELDS + AXES + ('grid', 'hyper', 'controller')
STUDY_KEYS = ('study', 'title', 'description', 'protocol', 'presets', 'hyper', 'grid',
              'controller', 'tables', 'comparisons', 'timing', 'thesis_timing') + AXES
REQUIRED_PRESETS = ('thesis', 'quick', 'smoke')
STATISTICS = ('median', 'mean', 'std')


CONTROLLER_PREFIX = 'controller.'
"""A grid field ``controller.<section>.<field>`` varies one controller setting (e.g.
``controller.snn.spike_train_length``), as ``controller`` overrides do."""


class StudyError(UserError):
    """A study file or preset that cannot be run; the message is one line."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a study: its directory name, labels and lowg-evolve settings."""

    name: str
    task: str
    arch: str
    algo: str
    seed: int
    point: tuple  # the grid point: ((field, value), ...) in the grid's order
    config: dict  # RunConfig fields without threads

    @property
    def labels(self) -> dict:
        """task, arch, algo, seed and the grid point's fields, for tables and filters."""
        return {'task': self.task, 'arch': self.arch, 'algo': self.algo, 'seed': self.seed,
                **dict(self.point)}

    @property
    def configuration(self) -> str:
        """The run's name without its seed: runs of one configuration share it."""
        return self.name.rsplit('-s', 1)[0]

    def new_per_generation(self) -> int:
        """Individuals evaluated anew each generation: GA all but its elites, the others
        their whole population (NES, CMA-ES: their samples)."""
        c = self.config
        if self.algo == 'ga':
            return max(1, c['population'] - int(c['hyper'].get('elites', 1)))
        return c['population']

    def budget_steps(self, generations: int | None = None, final: bool = True) -> int:
        """Upper bound of the env steps (episodes x step cap) of the run's first
        ``generations`` (default: all) and, with ``final``, its final test: the unit of the
        time estimate. GA evaluates all but its elites anew; DE every trial; NES its
        samples and its centre on ``retest_episodes``; GA and DE re-test the population
        every epoch."""
        c = self.config
        generations = c['generations'] if generations is None else generations
        population = c['population']
        per_generation = self.new_per_generation() * c['episodes']
        if self.algo in ('nes', 'cmaes'):
            per_generation += c['retest_episodes']
        retests = (generations // c['epoch']) * population * c['retest_episodes'] \
            if self.algo in ('ga', 'de') else 0
        episodes = generations * per_generation + retests + (c['final_episodes'] if final else 0)
        return int(episodes * (c['steps'] or DEFAULT_EPISODE_STEPS))


def _one_line(text) -> str:
    return ' '.join(str(text).split())


def _check_list(where: str, key: str, values, allowed=None, kind=str) -> list:
    if not isinstance(values, list) or not values:
        raise StudyError(f'{where}: {key} must be a non-empty list, got {values!r}')
    for value in values:
        if kind is int and (not isinstance(value, int) or isinstance(value, bool) or value < 0):
            raise StudyError(f'{where}: {key} must hold integers >= 0, got {value!r}')
        if allowed is not None and value not in allowed:
            raise StudyError(f'{where}: unknown {key[:-1]} {value!r} in {key}; expected one '
                             f'of {", ".join(map(str, allowed))}')
    if len(set(map(repr, values))) != len(values):
        raise StudyError(f'{where}: {key} lists a value twice: {values!r}')
    return list(values)


def _slug(value) -> str:
    return re.sub(r'[^A-Za-z0-9.+]+', '_', str(value)).strip('_') or 'x'


class Study:
    """A validated study file; :meth:`runs` expands one preset into its runs."""

    def __init__(self, data: dict, path: Path):
        self.path = Path(path)
        where = str(path)
        self.where = where
        if not isinstance(data, dict):
            raise StudyError(f'{where}: expected a mapping with study, tasks, archs, algos, '
                             'seeds, protocol and presets')
        unknown = sorted(set(data) - set(STUDY_KEYS))
        if unknown:
            raise StudyError(f'{where}: unknown key(s) {", ".join(unknown)}; expected some of '
                             f'{", ".join(STUDY_KEYS)}')
        for key in ('study', 'protocol', 'presets') + AXES:
            if key not in data:
                raise StudyError(f'{where}: missing {key!r}')
        self.data = data
        self.name = str(data['study'])
        presets = data['presets']
        if not isinstance(presets, dict):
            raise StudyError(f'{where}: presets must be a mapping of name -> overrides')
        missing = [p for p in REQUIRED_PRESETS if p not in presets]
        if missing:
            raise StudyError(f'{where}: missing preset(s) {", ".join(missing)} (every study '
                             f'has {", ".join(REQUIRED_PRESETS)})')
        self.presets = {name: (value or {}) for name, value in presets.items()}
        self.tables = data.get('tables') or []
        self.comparisons = data.get('comparisons') or []
        for key in ('tables', 'comparisons'):
            if not isinstance(data.get(key) or [], list):
                raise StudyError(f'{where}: {key} must be a list')
        for index, table in enumerate(self.tables):
            _check_table(f'{where}: tables[{index}]', table)
        for index, claim in enumerate(self.comparisons):
            _check_comparison(f'{where}: comparisons[{index}]', claim)
        # every preset must expand, before any run starts
        self.preset_runs = {preset: self.runs(preset) for preset in self.presets}
        self._check_algorithms_run()
        self._check_outputs()

    def settings(self, preset: str) -> dict:
        """The study's axes, protocol, hyper and grid with ``preset``'s overrides applied."""
        if preset not in self.presets:
            raise StudyError(f'{self.where}: unknown preset {preset!r}; this study has '
                             f'{", ".join(self.presets)}')
        overrides = self.presets[preset]
        where = f'{self.where}: preset {preset!r}'
        if not isinstance(overrides, dict):
            raise StudyError(f'{where}: expected a mapping of overrides')
        unknown = sorted(set(overrides) - set(PRESET_KEYS))
        if unknown:
            raise StudyError(f'{where}: unknown setting(s) {", ".join(unknown)}; expected '
                             f'some of {", ".join(PRESET_KEYS)}')
        protocol = dict(self.data['protocol'] or {})
        bad = sorted(set(protocol) - set(PROTOCOL_FIELDS))
        if bad:
            raise StudyError(f'{self.where}: protocol: unknown field(s) {", ".join(bad)}; '
                             f'expected some of {", ".join(PROTOCOL_FIELDS)}')
        protocol.update({k: v for k, v in overrides.items() if k in PROTOCOL_FIELDS})
        axes = {key: overrides.get(key, self.data[key]) for key in AXES}
        hyper = overrides.get('hyper', self.data.get('hyper')) or {}
        grid = overrides.get('grid', self.data.get('grid')) or {}
        controller = overrides.get('controller', self.data.get('controller')) or {}
        return {'where': where, 'protocol': protocol, 'hyper': hyper, 'grid': grid,
                'controller': controller, **axes}

    def runs(self, preset: str) -> list[RunSpec]:
        """Every run of ``preset``, validated (one-line :class:`StudyError` otherwise)."""
        s = self.settings(preset)
        where = s['where']
        tasks = _check_list(where, 'tasks', s['tasks'], TASKS)
        archs = _check_list(where, 'archs', s['archs'], ARCHS)
        algos = _check_list(where, 'algos', s['algos'], ALGOS)
        seeds = _check_list(where, 'seeds', s['seeds'], kind=int)
        for key in ('hyper', 'grid'):
            if not isinstance(s[key], dict) or set(s[key]) - set(ALGOS):
                raise StudyError(f'{where}: {key} must map algorithm names '
                                 f'({", ".join(ALGOS)}) to settings, got {s[key]!r}')
        runs = []
        for task, arch, algo in itertools.product(tasks, archs, algos):
            grid = s['grid'].get(algo) or {}
            if not isinstance(grid, dict):
                raise StudyError(f'{where}: grid.{algo} must map fields to lists of values')
            keys = list(grid)
            for key in keys:
                _check_list(f'{where}: grid.{algo}', key, grid[key])
                if key in ('task', 'arch', 'algo', 'seed', 'threads'):
                    raise StudyError(f'{where}: grid.{algo}: {key} is a run axis, not a grid '
                                     'field')
            for values in itertools.product(*(grid[k] for k in keys)):
                point = tuple(zip(keys, values))
                for seed in seeds:
                    runs.append(self._run(where, s, task, arch, algo, seed, point))
        names = [r.name for r in runs]
        if len(set(names)) != len(names):
            raise StudyError(f'{where}: two runs share a name; check the grid values')
        return runs

    # -- what the report shows: checked against the runs the study makes -------------------
    @property
    def label_fields(self) -> list[str]:
        """What a table's rows, columns and ``where`` and a comparison's ``per`` may name:
        the run axes and every grid field of the study (its own grid and its presets')."""
        fields = ['task', 'arch', 'algo', 'seed']
        for runs in self.preset_runs.values():
            for run in runs:
                fields.extend(k for k, _ in run.point if k not in fields)
        return fields

    def _check_algorithms_run(self) -> None:
        """No hyperparameters or grid for an algorithm that the study (or, for a preset's
        own, that preset) does not run: they would be silently unused."""
        every = {run.algo for runs in self.preset_runs.values() for run in runs}
        for key in ('hyper', 'grid'):
            unused = sorted(set(self.data.get(key) or {}) - every)
            if unused:
                raise StudyError(f'{self.where}: {key} for {", ".join(unused)}, an algorithm '
                                 f'the study does not run (algos: {", ".join(sorted(every))})')
        for preset, overrides in self.presets.items():
            run = {r.algo for r in self.preset_runs[preset]}
            for key in ('hyper', 'grid'):
                unused = sorted(set(overrides.get(key) or {}) - run)
                if unused:
                    raise StudyError(f'{self.where}: preset {preset!r}: {key} for '
                                     f'{", ".join(unused)}, an algorithm the preset does not '
                                     f'run (algos: {", ".join(sorted(run))})')

    def _check_outputs(self) -> None:
        """Every table and comparison names fields the runs have and values some run of
        some preset has (a smoke preset may leave a table empty: see :meth:`empty_in`)."""
        fields = self.label_fields
        runs = [r for preset_runs in self.preset_runs.values() for r in preset_runs]
        for index, table in enumerate(self.tables):
            where = f'{self.where}: tables[{index}] ({table["name"]})'
            for key in ('rows', 'columns'):
                if key in table:
                    _check_fields(where, key, table[key], fields)
            rows = table.get('rows')
            both = set(_as_list(rows) if rows is not None else []) \
                & set(_as_list(table.get('columns') or []))
            if both:
                raise StudyError(f'{where}: {", ".join(sorted(map(str, both)))} in both rows '
                                 'and columns')
            _check_where(where, table.get('where'), fields, runs)
        for index, claim in enumerate(self.comparisons):
            where = f'{self.where}: comparisons[{index}]' + (
                f' ({claim["label"]})' if claim.get('label') else '')
            _check_where(where, claim.get('where'), fields, runs)
            per = claim.get('per')
            if per is not None and (per not in fields or per == claim['by']):
                raise StudyError(f'{where}: per must be a field other than by ({claim["by"]}), '
                                 f'one of {", ".join(fields)}; got {per!r}')
            by, order = claim['by'], claim['order']
            known = {'task': TASKS, 'arch': ARCHS, 'algo': ALGOS}[by]
            for value in order:
                if value not in known:
                    raise StudyError(f'{where}: order: unknown {by} {value!r}; expected some '
                                     f'of {", ".join(known)}')
            if len(set(order)) != len(order):
                raise StudyError(f'{where}: order lists a value twice: {order!r}')
            matched = [r for r in runs if _matches(r.labels, claim.get('where'))]
            present = {r.labels[by] for r in matched}
            absent = [v for v in order if v not in present]
            if absent:
                raise StudyError(f'{where}: order: no run of the study has {by} '
                                 f'{", ".join(map(str, absent))}' + (
                                     f' where {_where_text(claim["where"])}'
                                     if claim.get('where') else '')
                                 + f' (it runs {", ".join(sorted(map(str, present)))})')

    def empty_in(self, preset: str) -> list[str]:
        """The tables and comparisons that no run of ``preset`` matches (legitimate in a
        preset that leaves out part of the study; the report shows them empty)."""
        runs = self.preset_runs[preset] if preset in self.preset_runs else self.runs(preset)
        empty = []
        for kind, items in (('table', self.tables), ('comparison', self.comparisons)):
            for item in items:
                if not any(_matches(r.labels, item.get('where')) for r in runs):
                    name = item.get('name') or item.get('label') or ''
                    empty.append(f'{kind} {name!r} (where {_where_text(item.get("where"))})')
        return empty

    def _run(self, where, s, task, arch, algo, seed, point) -> RunSpec:
        hyper = dict((s['hyper'].get(algo) or {}))
        protocol = dict(s['protocol'])
        controller = copy.deepcopy(dict(s['controller']))
        for key, value in point:
            if key.startswith(CONTROLLER_PREFIX):  # controller.<section>.<field>
                *sections, name = key[len(CONTROLLER_PREFIX):].split('.')
                node = controller
                for section in sections:
                    node = node.setdefault(section, {})
                    if not isinstance(node, dict):
                        raise StudyError(f'{where}: grid.{algo}: {key}: {section} is not a '
                                         'section of the controller settings')
                node[name] = value
            elif key in PROTOCOL_FIELDS:
                protocol[key] = value
            else:
                hyper[key] = value
        values = {**protocol, 'task': task, 'arch': arch, 'algo': algo, 'seed': seed,
                  'hyper': hyper, 'controller': controller}
        try:
            config = RunConfig(**values)
            build_hyper(OPTIMIZER_REGISTRY[algo][1], algo, hyper)
        except (ConfigError, ValueError, TypeError) as error:
            raise StudyError(f'{where}: run {task}/{arch}/{algo}: {_one_line(error)}') from None
        suffix = ''.join(f'-{_slug(k.rsplit(".", 1)[-1])}{_slug(v)}' for k, v in point)
        name = f'{task}-{arch}-{algo}{suffix}-s{seed}'
        data = config.to_dict()
        data.pop('threads')
        return RunSpec(name, task, arch, algo, seed, point, data)


def _as_list(value) -> list:
    return value if isinstance(value, list) else [value]


def _matches(labels: dict, where) -> bool:
    """The report's rule (:meth:`lowg_evolution.study.report.Run.matches`): every field
    of ``where`` holds its value, or one of its list of values."""
    return all(labels.get(key) in _as_list(value) for key, value in (where or {}).items())


def _where_text(where) -> str:
    return ', '.join(f'{k}={v}' for k, v in (where or {}).items()) or 'every run'


def _check_fields(where: str, key: str, value, fields: list[str]) -> None:
    names = _as_list(value)
    if not names or any(not isinstance(n, str) for n in names):
        raise StudyError(f'{where}: {key} must be a field or a list of fields, got {value!r}')
    for name in names:
        if name not in fields:
            raise StudyError(f'{where}: {key}: unknown field {name!r}; a run of this study has '
                             f'{", ".join(fields)}')
    if len(set(names)) != len(names):
        raise StudyError(f'{where}: {key} lists a field twice: {value!r}')


def _check_where(where: str, condition, fields: list[str], runs: list) -> None:
    """``condition`` (a table's or comparison's ``where``): known fields, and every value
    held by some run of some preset, and some run matching all of it."""
    if condition is None:
        return
    if not isinstance(condition, dict) or not condition:
        raise StudyError(f'{where}: where must map fields to a value or a list of values, '
                         f'got {condition!r}')
    for key, value in condition.items():
        if key not in fields:
            raise StudyError(f'{where}: where: unknown field {key!r}; a run of this study has '
                             f'{", ".join(fields)}')
        values = _as_list(value)
        if not values:
            raise StudyError(f'{where}: where: {key} lists no value')
        held = []
        for run in runs:
            if key in run.labels and run.labels[key] not in held:
                held.append(run.labels[key])
        for item in values:
            if item not in held:
                raise StudyError(f'{where}: where: {key} {item!r} matches no run of the study '
                                 f'({key}: {", ".join(map(str, held))})')
    if not any(_matches(run.labels, condition) for run in runs):
        raise StudyError(f'{where}: where {_where_text(condition)} matches no run of the '
                         'study (each value does, not all together)')


def _check_table(where: str, table) -> None:
    if not isinstance(table, dict):
        raise StudyError(f'{where}: expected a mapping with name, rows and statistic(s)')
    for key in ('name', 'rows') if table.get('kind', 'table') == 'table' else ('name',):
        if key not in table:
            raise StudyError(f'{where}: missing {key!r}')
    allowed = {'name', 'title', 'where', 'rows', 'columns', 'statistic', 'statistics',
               'thesis', 'note', 'kind', 'top'}
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise StudyError(f'{where}: unknown key(s) {", ".join(unknown)}')
    stats = table.get('statistics', [table.get('statistic', 'median')])
    if not isinstance(stats, list) or not set(stats) <= set(STATISTICS):
        raise StudyError(f'{where}: statistics must be some of {", ".join(STATISTICS)}')
    if table.get('kind', 'table') not in ('table', 'grid_top'):
        raise StudyError(f'{where}: kind must be table or grid_top')


def _check_comparison(where: str, claim) -> None:
    if not isinstance(claim, dict):
        raise StudyError(f'{where}: expected a mapping with by, order (and where, label)')
    allowed = {'label', 'where', 'by', 'order', 'expect', 'thesis', 'per'}
    unknown = sorted(set(claim) - allowed)
    if unknown:
        raise StudyError(f'{where}: unknown key(s) {", ".join(unknown)}')
    if claim.get('by') not in ('task', 'arch', 'algo'):
        raise StudyError(f'{where}: by must be task, arch or algo')
    order = claim.get('order')
    if not isinstance(order, list) or len(order) < 2:
        raise StudyError(f'{where}: order must list at least two values of {claim["by"]}')
    if claim.get('expect', 'order') not in ('order', 'no_difference'):
        raise StudyError(f'{where}: expect must be order or no_difference')


def load_study(path: Path | str) -> Study:
    """Read and validate a study file (yaml.safe_load); :class:`StudyError` on any mistake."""
    path = Path(path)
    if not path.is_file():
        raise StudyError(f'study file {path} does not exist')
    try:
        data = read_yaml(path)
    except (ConfigError, ValueError) as error:
        raise StudyError(_one_line(error)) from None
    return Study(data, path)
