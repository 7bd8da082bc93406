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

The file's schema is typed (:mod:`lowg_evolution.study.schema`: :class:`StudyFile`,
:class:`Table`, :class:`Comparison`, read by :func:`lowg_rover_sim.base.typed_config.
from_mapping`). Everything is checked by :func:`load_study` / :meth:`Study.runs` before any
run starts; a mistake raises :class:`~lowg_rover_sim.base.typed_config.ConfigError`, the one
error type of configuration, with one line. That includes what the report will show
(:mod:`lowg_evolution.study.outputs`: the fields and values its tables and comparisons
name), and that ``hyper`` / ``grid`` name only algorithms the study (a preset's own: that
preset) runs. A table that matches no run of one preset (a smoke preset
leaving a task out) is legitimate: ``lowg-study run`` notes it (:meth:`Study.empty_in`).
Hyperparameter names and values are checked here; what depends on the network size
(e.g. DE needing ``2 * couples + 1`` individuals) is checked by the run itself, which then
fails alone.
"""
import copy
from dataclasses import dataclass, fields, replace
import itertools
from pathlib import Path
import re

from lowg_evolution.optimizers import hyper_class, optimizer_class
from lowg_evolution.optimizers.base import build_hyper
from lowg_evolution.run_config import ALGOS, ARCHS, RunConfig
from lowg_evolution.study.outputs import check_once, check_outputs, matches, where_text
from lowg_evolution.study.schema import AXES, Comparison, StudyFile, Table
from lowg_rover_sim.base.typed_config import ConfigError, from_mapping, read_yaml
from lowg_rover_sim.config import DEFAULT_EPISODE_STEPS
from lowg_rover_sim.tasks import TASKS

RUN_FIELDS = ('task', 'arch', 'algo', 'seed', 'threads', 'hyper', 'controller')
PROTOCOL_FIELDS = tuple(f.name for f in fields(RunConfig) if f.name not in RUN_FIELDS)
PRESET_KEYS = PROTOCOL_FIELDS + AXES + ('grid', 'hyper', 'controller')


CONTROLLER_PREFIX = 'controller.'
"""A grid field ``controller.<section>.<field>`` varies one controller setting (e.g.
``controller.snn.spike_train_length``), as ``controller`` overrides do."""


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

    def on_physics(self, physics: str, device: str | None = None) -> 'RunSpec':
        """This run with its generations evaluated on ``physics`` (on ``device``)."""
        config = {k: v for k, v in self.config.items() if k not in ('physics', 'device')}
        config = RunConfig(**config, physics=physics, device=device).to_dict()
        config.pop('threads')
        return replace(self, config=config)

    @property
    def configuration(self) -> str:
        """The run's name without its seed: runs of one configuration share it."""
        return self.name.rsplit('-s', 1)[0]

    def new_per_generation(self) -> int:
        """Individuals evaluated anew each generation (the optimizer's
        ``new_per_generation``: GA all but its elites, the others their whole population,
        NES and CMA-ES their samples)."""
        c = self.config
        hyper = build_hyper(hyper_class(self.algo), self.algo, c['hyper'])
        return optimizer_class(self.algo).new_per_generation(c['population'], hyper)

    def budget_steps(self, generations: int | None = None, final: bool = True) -> int:
        """Upper bound of the env steps (episodes x step cap) of the run's first
        ``generations`` (default: all) and, with ``final``, its final test: the unit of the
        time estimate. GA evaluates all but its elites anew; DE every trial; NES and CMA-ES
        their samples and their centre on ``retest_episodes`` (``holds_population``
        False); GA and DE re-test the population every epoch."""
        c = self.config
        generations = c['generations'] if generations is None else generations
        population = c['population']
        per_generation = self.new_per_generation() * c['episodes']
        holds_population = optimizer_class(self.algo).holds_population
        if not holds_population:
            per_generation += c['retest_episodes']
        retests = (generations // c['epoch']) * population * c['retest_episodes'] \
            if holds_population else 0
        episodes = generations * per_generation + retests + (c['final_episodes'] if final else 0)
        return int(episodes * (c['steps'] or DEFAULT_EPISODE_STEPS))


def _one_line(text) -> str:
    return ' '.join(str(text).split())


def _check_list(where: str, key: str, values, allowed=None, kind=str) -> list:
    if not isinstance(values, list) or not values:
        raise ConfigError(f'{where}: {key} must be a non-empty list, got {values!r}')
    for value in values:
        if kind is int and (not isinstance(value, int) or isinstance(value, bool) or value < 0):
            raise ConfigError(f'{where}: {key} must hold integers >= 0, got {value!r}')
        if allowed is not None and value not in allowed:
            raise ConfigError(f'{where}: unknown {key[:-1]} {value!r} in {key}; expected one '
                             f'of {", ".join(map(str, allowed))}')
    check_once(where, f'{key} lists a value', values, values)
    return list(values)


def _slug(value) -> str:
    return re.sub(r'[^A-Za-z0-9.+]+', '_', str(value)).strip('_') or 'x'


class Study:
    """A validated study file; :meth:`runs` expands one preset into its runs."""

    def __init__(self, data: dict, path: Path):
        self.path = Path(path)
        where = str(path)
        self.where = where
        self.file = from_mapping(StudyFile, data, where=where)
        self.data = data  # as written: the manifest's definition, which the report reads
        self.name = self.file.study
        self.presets = {name: (value or {}) for name, value in self.file.presets.items()}
        self.tables = [from_mapping(Table, table, where=f'{where}: tables[{index}]')
                       for index, table in enumerate(self.file.tables or [])]
        self.comparisons = [from_mapping(Comparison, claim,
                                         where=f'{where}: comparisons[{index}]')
                            for index, claim in enumerate(self.file.comparisons or [])]
        # every preset must expand, before any run starts
        self.preset_runs = {preset: self.runs(preset) for preset in self.presets}
        self._check_algorithms_run()
        check_outputs(self)

    def settings(self, preset: str) -> dict:
        """The study's axes, protocol, hyper and grid with ``preset``'s overrides applied."""
        if preset not in self.presets:
            raise ConfigError(f'{self.where}: unknown preset {preset!r}; this study has '
                             f'{", ".join(self.presets)}')
        overrides = self.presets[preset]
        where = f'{self.where}: preset {preset!r}'
        if not isinstance(overrides, dict):
            raise ConfigError(f'{where}: expected a mapping of overrides')
        unknown = sorted(set(overrides) - set(PRESET_KEYS))
        if unknown:
            raise ConfigError(f'{where}: unknown setting(s) {", ".join(unknown)}; expected '
                             f'some of {", ".join(PRESET_KEYS)}')
        protocol = dict(self.file.protocol)
        bad = sorted(set(protocol) - set(PROTOCOL_FIELDS))
        if bad:
            raise ConfigError(f'{self.where}: protocol: unknown field(s) {", ".join(bad)}; '
                             f'expected some of {", ".join(PROTOCOL_FIELDS)}')
        protocol.update({k: v for k, v in overrides.items() if k in PROTOCOL_FIELDS})
        axes = {key: overrides.get(key, getattr(self.file, key)) for key in AXES}
        hyper = overrides.get('hyper', self.file.hyper) or {}
        grid = overrides.get('grid', self.file.grid) or {}
        controller = overrides.get('controller', self.file.controller) or {}
        return {'where': where, 'protocol': protocol, 'hyper': hyper, 'grid': grid,
                'controller': controller, **axes}

    def runs(self, preset: str) -> list[RunSpec]:
        """Every run of ``preset``, validated (one-line :class:`ConfigError` otherwise)."""
        s = self.settings(preset)
        where = s['where']
        tasks = _check_list(where, 'tasks', s['tasks'], TASKS)
        archs = _check_list(where, 'archs', s['archs'], ARCHS)
        algos = _check_list(where, 'algos', s['algos'], ALGOS)
        seeds = _check_list(where, 'seeds', s['seeds'], kind=int)
        for key in ('hyper', 'grid'):
            if not isinstance(s[key], dict) or set(s[key]) - set(ALGOS):
                raise ConfigError(f'{where}: {key} must map algorithm names '
                                 f'({", ".join(ALGOS)}) to settings, got {s[key]!r}')
        runs = []
        for task, arch, algo in itertools.product(tasks, archs, algos):
            grid = s['grid'].get(algo) or {}
            if not isinstance(grid, dict):
                raise ConfigError(f'{where}: grid.{algo} must map fields to lists of values')
            keys = list(grid)
            for key in keys:
                _check_list(f'{where}: grid.{algo}', key, grid[key])
                if key in ('task', 'arch', 'algo', 'seed', 'threads'):
                    raise ConfigError(f'{where}: grid.{algo}: {key} is a run axis, not a grid '
                                     'field')
            for values in itertools.product(*(grid[k] for k in keys)):
                point = tuple(zip(keys, values))
                for seed in seeds:
                    runs.append(self._run(where, s, task, arch, algo, seed, point))
        names = [r.name for r in runs]
        if len(set(names)) != len(names):
            raise ConfigError(f'{where}: two runs share a name; check the grid values')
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
            unused = sorted(set(getattr(self.file, key)) - every)
            if unused:
                raise ConfigError(f'{self.where}: {key} for {", ".join(unused)}, an algorithm '
                                 f'the study does not run (algos: {", ".join(sorted(every))})')
        for preset, overrides in self.presets.items():
            run = {r.algo for r in self.preset_runs[preset]}
            for key in ('hyper', 'grid'):
                unused = sorted(set(overrides.get(key) or {}) - run)
                if unused:
                    raise ConfigError(f'{self.where}: preset {preset!r}: {key} for '
                                     f'{", ".join(unused)}, an algorithm the preset does not '
                                     f'run (algos: {", ".join(sorted(run))})')

    def empty_in(self, preset: str) -> list[str]:
        """The tables and comparisons that no run of ``preset`` matches (legitimate in a
        preset that leaves out part of the study; the report shows them empty)."""
        runs = self.preset_runs[preset] if preset in self.preset_runs else self.runs(preset)
        empty = []
        for kind, items in (('table', self.tables), ('comparison', self.comparisons)):
            for item in items:
                if not any(matches(r.labels, item.where) for r in runs):
                    name = getattr(item, 'name', '') or getattr(item, 'label', '')
                    empty.append(f'{kind} {name!r} (where {where_text(item.where)})')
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
                        raise ConfigError(f'{where}: grid.{algo}: {key}: {section} is not a '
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
            build_hyper(hyper_class(algo), algo, hyper)
        except (ConfigError, ValueError, TypeError) as error:
            raise ConfigError(f'{where}: run {task}/{arch}/{algo}: {_one_line(error)}') from None
        suffix = ''.join(f'-{_slug(k.rsplit(".", 1)[-1])}{_slug(v)}' for k, v in point)
        name = f'{task}-{arch}-{algo}{suffix}-s{seed}'
        data = config.to_dict()
        data.pop('threads')
        return RunSpec(name, task, arch, algo, seed, point, data)


def load_study(path: Path | str) -> Study:
    """Read and validate a study file (yaml.safe_load); :class:`ConfigError` on any mistake."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f'study file {path} does not exist')
    try:
        data = read_yaml(path)
    except (ConfigError, ValueError) as error:
        raise ConfigError(_one_line(error)) from None
    return Study(data, path)
