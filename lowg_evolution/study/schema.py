"""The study file's schema: typed, frozen dataclasses read by the project's one loader.

:class:`StudyFile` is a whole ``config/studies/*.yaml``, :class:`Table` one of its
``tables``, :class:`Comparison` one of its ``comparisons``; each is built with
:func:`lowg_rover_sim.base.typed_config.from_mapping` (unknown keys, missing keys and wrong
types refused in one line naming the file and the key) and checks its ranges in
``__post_init__``, raising :class:`~lowg_rover_sim.base.typed_config.ConfigError`, the one
error type of configuration. What depends on the runs the study makes (a table's fields,
a ``where``'s values, a preset's overrides) is checked by :class:`~lowg_evolution.study.
spec.Study` and :mod:`lowg_evolution.study.outputs`. The axes (``tasks``, ``archs``,
``algos``, ``seeds``) and a preset's overrides are checked there too: a preset may
replace them, so they are checked after its overrides apply.
"""
from dataclasses import dataclass, field
from typing import Any, Literal

from lowg_rover_sim.base.typed_config import check_at_least, check_types, ConfigError, invalid

AXES = ('tasks', 'archs', 'algos', 'seeds')
REQUIRED_PRESETS = ('thesis', 'quick', 'smoke')
STATISTICS = ('median', 'mean', 'std')


@dataclass(frozen=True)
class Table:
    """One of the report's tables (:mod:`lowg_evolution.study.tables`)."""

    name: str
    """The table's heading, e.g. 'Table 8' (also its figures' file names)."""
    title: str = ''
    """What it shows, after the name."""
    kind: Literal['table', 'grid_top'] = 'table'
    """``table``: rows x columns (or rows x statistics); ``grid_top``: the best grid
    points per algorithm."""
    rows: Any = None
    """A field (or a list of fields) whose values make the rows; required for a table."""
    columns: Any = None
    """A field (or list) whose values make the columns; without it a row per statistic."""
    where: dict | None = None
    """Only the runs whose fields hold these values (a value or a list of them)."""
    statistic: Literal['median', 'mean', 'std'] = 'median'
    """The statistic of a table with columns."""
    statistics: Any = None
    """The statistics of a table without columns (some of median, mean, std)."""
    thesis: dict | None = None
    """The thesis' values: row -> column (or statistic) -> value."""
    note: str = ''
    """A paragraph under the table."""
    top: int = 12
    """How many grid points a ``grid_top`` shows."""

    def __post_init__(self):
        check_types(self)
        if self.kind == 'table' and self.rows is None:
            raise ConfigError('rows: missing; expected a field or a list of fields')
        statistics = [self.statistic] if self.statistics is None else self.statistics
        if not isinstance(statistics, list) or not set(statistics) <= set(STATISTICS):
            raise invalid('statistics', f'some of {", ".join(STATISTICS)}', self.statistics)
        check_at_least(self, 1, 'top')


@dataclass(frozen=True)
class Comparison:
    """One of the thesis' claims, tested by the report (:mod:`lowg_evolution.study.claims`)."""

    by: Literal['task', 'arch', 'algo']
    """The field whose values are compared."""
    order: Any
    """At least two values of ``by``, best first (``expect: order``)."""
    label: str = ''
    """What the claim is about, e.g. 'the Moon'."""
    where: dict | None = None
    """Only the runs whose fields hold these values."""
    per: str | None = None
    """Test the claim separately for each value of this field."""
    expect: Literal['order', 'no_difference'] = 'order'
    """``order``: each value's mean above the next's; ``no_difference``: none differ."""
    thesis: str = ''
    """What the thesis found, shown beside the verdict."""

    def __post_init__(self):
        check_types(self)
        if not isinstance(self.order, list) or len(self.order) < 2:
            raise ConfigError(f'order: must list at least two values of {self.by}, got '
                              f'{self.order!r}')


@dataclass(frozen=True)
class StudyFile:
    """A study file (:mod:`lowg_evolution.study.spec` says what each part does)."""

    study: str
    """The study's name (a study directory holds one study and preset)."""
    protocol: dict
    """The runs' settings: fields of :class:`~lowg_evolution.run_config.RunConfig`."""
    presets: dict
    """Preset name -> overrides of protocol fields, axes, hyper, grid and controller;
    every study has ``thesis``, ``quick`` and ``smoke``."""
    tasks: Any = None
    """The tasks (names of :data:`lowg_rover_sim.tasks.TASKS`); required."""
    archs: Any = None
    """The architectures; required."""
    algos: Any = None
    """The algorithms; required."""
    seeds: Any = None
    """The seeds (integers >= 0); required."""
    title: str = ''
    """The report's first line."""
    description: str = ''
    """A paragraph of the report."""
    hyper: dict = field(default_factory=dict)
    """Per algorithm, its hyperparameters (default: the thesis' values)."""
    grid: dict = field(default_factory=dict)
    """Per algorithm, field -> list of values: hyperparameters, protocol fields or
    ``controller.<section>.<field>``."""
    controller: dict = field(default_factory=dict)
    """Overrides of the controller's settings (:mod:`lowg_snn_controller.config`)."""
    tables: Any = None
    """The report's tables, a list of :class:`Table`."""
    comparisons: Any = None
    """The thesis' claims, a list of :class:`Comparison`."""
    timing: Any = None
    """Notes on the study's timing (unused by the report)."""
    thesis_timing: dict = field(default_factory=dict)
    """The thesis' seconds per epoch: algo -> arch -> seconds (Table 16)."""

    def __post_init__(self):
        check_types(self)
        for key in AXES:
            if getattr(self, key) is None:
                raise ConfigError(f'{key}: missing; expected a non-empty list')
        missing = [p for p in REQUIRED_PRESETS if p not in self.presets]
        if missing:
            raise ConfigError(f'missing preset(s) {", ".join(missing)} (every study has '
                              f'{", ".join(REQUIRED_PRESETS)})')
        for key in ('tables', 'comparisons'):
            if not isinstance(getattr(self, key) or [], list):
                raise invalid(key, 'a list', getattr(self, key))
