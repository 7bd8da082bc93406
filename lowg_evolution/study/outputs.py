"""What the report will show, checked against the runs the study makes.

A table's ``rows``, ``columns`` and ``where`` and a comparison's ``where`` and ``per``
name only fields a run has (task, arch, algo, seed and the grid's fields); each ``where``
value is held by some run of some preset and some run matches all of it; a comparison's
``order`` lists values of its ``by`` that the study runs. A mistake is a
:class:`~lowg_rover_sim.base.typed_config.ConfigError` of one line, before any run starts.
"""
from lowg_evolution.run_config import ALGOS, ARCHS
from lowg_rover_sim.base.typed_config import ConfigError
from lowg_rover_sim.tasks import TASKS


def check_outputs(study) -> None:
    """Every table and comparison names fields the runs have and values some run of
    some preset has (a smoke preset may leave a table empty: see :meth:`empty_in`)."""
    fields = study.label_fields
    runs = [r for preset_runs in study.preset_runs.values() for r in preset_runs]
    for index, table in enumerate(study.tables):
        where = f'{study.where}: tables[{index}] ({table.name})'
        for key in ('rows', 'columns'):
            if getattr(table, key) is not None:
                _check_fields(where, key, getattr(table, key), fields)
        rows = table.rows
        both = set(as_list(rows) if rows is not None else []) \
            & set(as_list(table.columns or []))
        if both:
            raise ConfigError(f'{where}: {", ".join(sorted(map(str, both)))} in both rows '
                             'and columns')
        _check_where(where, table.where, fields, runs)
    for index, claim in enumerate(study.comparisons):
        where = f'{study.where}: comparisons[{index}]' + (
            f' ({claim.label})' if claim.label else '')
        _check_where(where, claim.where, fields, runs)
        per = claim.per
        if per is not None and (per not in fields or per == claim.by):
            raise ConfigError(f'{where}: per must be a field other than by ({claim.by}), '
                             f'one of {", ".join(fields)}; got {per!r}')
        by, order = claim.by, claim.order
        known = {'task': TASKS, 'arch': ARCHS, 'algo': ALGOS}[by]
        for value in order:
            if value not in known:
                raise ConfigError(f'{where}: order: unknown {by} {value!r}; expected some '
                                 f'of {", ".join(known)}')
        check_once(where, 'order lists a value', order, order)
        matched = [r for r in runs if matches(r.labels, claim.where)]
        present = {r.labels[by] for r in matched}
        absent = [v for v in order if v not in present]
        if absent:
            raise ConfigError(f'{where}: order: no run of the study has {by} '
                             f'{", ".join(map(str, absent))}' + (
                                 f' where {where_text(claim.where)}'
                                 if claim.where else '')
                             + f' (it runs {", ".join(sorted(map(str, present)))})')


def as_list(value) -> list:
    return value if isinstance(value, list) else [value]


def matches(labels: dict, where) -> bool:
    """The report's rule (:meth:`lowg_evolution.study.report.Run.matches`): every field
    of ``where`` holds its value, or one of its list of values."""
    return all(labels.get(key) in as_list(value) for key, value in (where or {}).items())


def where_text(where) -> str:
    return ', '.join(f'{k}={v}' for k, v in (where or {}).items()) or 'every run'


def check_once(where: str, what: str, items: list, shown) -> None:
    """Refuse ``items`` that hold a value twice (``shown``: as the file wrote it); values
    are told apart by their repr, so unhashable ones (a grid's lists) are checked too."""
    if len(set(map(repr, items))) != len(items):
        raise ConfigError(f'{where}: {what} twice: {shown!r}')


def _check_fields(where: str, key: str, value, fields: list[str]) -> None:
    names = as_list(value)
    if not names or any(not isinstance(n, str) for n in names):
        raise ConfigError(f'{where}: {key} must be a field or a list of fields, got {value!r}')
    for name in names:
        if name not in fields:
            raise ConfigError(f'{where}: {key}: unknown field {name!r}; a run of this study has '
                             f'{", ".join(fields)}')
    check_once(where, f'{key} lists a field', names, value)


def _check_where(where: str, condition, fields: list[str], runs: list) -> None:
    """``condition`` (a table's or comparison's ``where``): known fields, and every value
    held by some run of some preset, and some run matching all of it."""
    if condition is None:
        return
    if not isinstance(condition, dict) or not condition:
        raise ConfigError(f'{where}: where must map fields to a value or a list of values, '
                         f'got {condition!r}')
    for key, value in condition.items():
        if key not in fields:
            raise ConfigError(f'{where}: where: unknown field {key!r}; a run of this study has '
                             f'{", ".join(fields)}')
        values = as_list(value)
        if not values:
            raise ConfigError(f'{where}: where: {key} lists no value')
        held = []
        for run in runs:
            if key in run.labels and run.labels[key] not in held:
                held.append(run.labels[key])
        for item in values:
            if item not in held:
                raise ConfigError(f'{where}: where: {key} {item!r} matches no run of the study '
                                 f'({key}: {", ".join(map(str, held))})')
    if not any(matches(run.labels, condition) for run in runs):
        raise ConfigError(f'{where}: where {where_text(condition)} matches no run of the '
                         'study (each value does, not all together)')
