"""Typed configuration: frozen dataclasses read from YAML, every key and value checked.

The one idiom for every config section of the project (as CleanRL's ``Args``): a frozen
dataclass whose fields hold the defaults, each field followed by its docstring, and whose
``__post_init__`` calls :func:`check_types` and then checks the ranges (raising
:class:`ConfigError` with a message that starts with the field's name, e.g. with
:func:`invalid`). A YAML file holds overrides only.

:func:`from_mapping` builds a dataclass from a mapping (a YAML file's content) over its
defaults, or over ``base``: a nested dataclass is a nested mapping merged the same way.
It refuses, with one line naming the file, the dotted key and what is expected:

- an unknown key (the valid ones listed), a missing required key;
- a value of the wrong type: ``bool`` is only true/false (never an int, and a string
  ``'false'`` is not a bool); ``int`` is an integer, not a bool; ``float`` takes an int
  (converted to float) but not a bool; ``str``; ``Literal[...]`` one of its values;
  ``tuple[float, float]`` a list of two numbers; ``dict[str, X]`` a mapping of X; a bare
  ``dict`` any mapping with string keys (whose user checks the values); ``None`` (YAML
  ``null``) only where the field is Optional (``int | None``). A mapping-valued field
  (a section, a ``dict``) given as ``null`` (a key with nothing under it) is empty.

:func:`read_yaml` reads a file with :class:`UniqueKeyLoader` (``yaml.SafeLoader`` that
refuses a key given twice in one mapping) and turns a missing file, a YAML syntax error
or a duplicate key into one line naming the file and the line.

:func:`field_docs` reads the fields' docstrings (what a command line's ``--help``, a
parameter table, shows).

This module imports only yaml, dataclasses and typing (and the standard library's
``ast``, ``inspect``, ``math`` and ``types``), so the controller package, which knows no
simulator, uses it too.
"""
from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import types
import typing
from typing import Any, Literal, Mapping, Union

import yaml

from lowg_rover_sim.base.cli import UserError

_MISSING = dataclasses.MISSING


class ConfigError(UserError):
    """A configuration file or value that does not fit; the message is one line."""


def invalid(key: str, expected: str, value: Any) -> ConfigError:
    """``ConfigError('<key>: expected <expected>, got <value>')`` (raise it)."""
    return ConfigError(f'{key}: expected {expected}, got {_got(value)}')


# -- YAML ---------------------------------------------------------------------------------
class DuplicateKeyError(yaml.constructor.ConstructorError):
    """A key given twice in one YAML mapping."""


class UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` whose mappings refuse a repeated key (PyYAML keeps the last)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first_line: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == 'tag:yaml.org,2002:merge':
                    continue  # '<<: *anchor' merges may be overridden by explicit keys
                key = self.construct_object(key_node, deep=True)
                try:
                    seen = key in first_line
                except TypeError:  # an unhashable key: SafeLoader refuses it below
                    continue
                if seen:
                    raise DuplicateKeyError(
                        None, None,
                        f'duplicate key {key!r} (first given on line {first_line[key] + 1}); '
                        'each key may appear once', key_node.start_mark)
                first_line[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def read_yaml(path) -> Any:
    """Parse the YAML file ``path`` (safe, duplicate keys refused); ConfigError otherwise.

    The error names the file and, for a syntax error or a duplicate key, its line.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            return yaml.load(stream, Loader=UniqueKeyLoader)  # a SafeLoader subclass
    except FileNotFoundError:
        raise ConfigError(f'config file {path} does not exist') from None
    except IsADirectoryError:
        raise ConfigError(f'config file {path} is a directory, expected a YAML file') from None
    except PermissionError:
        raise ConfigError(f'config file {path} cannot be read (permission denied)') from None
    except OSError as error:
        raise ConfigError(f'config file {path} cannot be read ({error.strerror or error})') \
            from None
    except UnicodeDecodeError:
        raise ConfigError(f'config file {path} is not UTF-8 text, expected a YAML file') \
            from None
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        where = f'{path}, line {mark.line + 1}, column {mark.column + 1}' if mark else str(path)
        problem = ' '.join(str(error.problem or error.context or error).split())
        if isinstance(error, DuplicateKeyError):
            raise ConfigError(f'{where}: {problem}') from None
        raise ConfigError(f'{where}: not valid YAML: {problem}') from None
    except yaml.YAMLError as error:
        raise ConfigError(f'{path}: not valid YAML: {" ".join(str(error).split())}') from None


# -- dataclasses from mappings --------------------------------------------------------------
def from_mapping(cls: type, data: Any, *, where: str | None = None, base: Any = None,
                 key: str = ''):
    """Build the frozen dataclass ``cls`` from ``data`` (a mapping of overrides).

    ``base``: an instance of ``cls`` whose values stand for the keys ``data`` omits
    (default: the fields' defaults). ``where`` (e.g. the file name) and ``key`` (the dotted
    key of ``data`` in its file) prefix the error messages. Raises ConfigError (one line).
    """
    try:
        return _build(cls, {} if data is None else data, key, base)
    except ConfigError as error:
        raise ConfigError(f'{where}: {error}' if where else str(error)) from None


def load_file(cls: type, path, *, base: Any = None):
    """:func:`read_yaml` ``path`` and build ``cls`` from it (an empty file: the defaults)."""
    return from_mapping(cls, read_yaml(path), where=str(path), base=base)


def _build(cls: type, data: Any, key: str, base: Any):
    if not isinstance(data, Mapping):
        expected = f'a mapping of {_section_name(cls)} settings'
        if not key:  # the whole file
            raise ConfigError(f'expected {expected}, got {_got(data)}')
        raise invalid(key, expected, data)
    hints = _type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls) if f.init}
    values = {}
    for name, value in data.items():
        dotted = _join(key, name)
        if name not in known:
            raise ConfigError(f'unknown key {dotted!r}; valid keys: {", ".join(known)}')
        child_base = getattr(base, name) if base is not None else _default(known[name])
        values[name] = _coerce(hints[name], value, dotted, child_base)
    if base is None:
        missing = [n for n, f in known.items() if n not in values
                   and f.default is _MISSING and f.default_factory is _MISSING]
        if missing:
            raise ConfigError(f'{_join(key, missing[0])}: missing; expected '
                              f'{_describe(hints[missing[0]])}')
    try:
        return dataclasses.replace(base, **values) if base is not None else cls(**values)
    except ConfigError as error:  # a range check of __post_init__, naming its field
        raise ConfigError(f'{key}.{error}' if key else str(error)) from None


def check_types(obj: Any) -> None:
    """Check every field of the dataclass instance ``obj`` against its annotation, with the
    loader's rules, and normalise it (int -> float, list -> tuple); ConfigError naming the
    field otherwise. Called first by each config dataclass' ``__post_init__``, so that a
    config built in code (``cls(**values)``) is held to the rules of one read from a file.
    """
    hints = _type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        checked = _coerce(hints[f.name], value, f.name)
        if checked is not value:
            object.__setattr__(obj, f.name, checked)


_HINTS: dict[type, dict[str, Any]] = {}


def _type_hints(cls: type) -> dict[str, Any]:
    hints = _HINTS.get(cls)
    if hints is None:
        hints = _HINTS[cls] = typing.get_type_hints(cls)
    return hints


def _default(f: dataclasses.Field) -> Any:
    if f.default is not _MISSING:
        return f.default
    if f.default_factory is not _MISSING:
        return f.default_factory()
    return None


def _coerce(tp: Any, value: Any, key: str, base: Any = None) -> Any:
    """``value`` checked against the type ``tp`` (and converted: int -> float, list ->
    tuple, mapping -> dataclass); ConfigError naming ``key`` otherwise."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        others = [a for a in args if a is not type(None)]
        if len(others) != 1:
            raise TypeError(f'{key}: only Optional[X] unions are supported, not {tp}')
        if value is None or not isinstance(value, Mapping):
            try:
                return _coerce(others[0], value, key, base)
            except ConfigError:
                raise invalid(key, _describe(tp), value) from None
        return _coerce(others[0], value, key, base)
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value  # built already, and checked by its own __post_init__
        return _build(tp, {} if value is None else value, key,
                      base if isinstance(base, tp) else None)
    if origin is Literal:
        if isinstance(value, bool) or value not in args \
                or not any(type(value) is type(a) for a in args):
            raise invalid(key, _describe(tp), value)
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise invalid(key, _describe(tp), value)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise invalid(key, _describe(tp), value)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise invalid(key, _describe(tp), value)
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise invalid(key, _describe(tp), value)
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)) or len(value) != len(args) \
                or Ellipsis in args:
            raise invalid(key, _describe(tp), value)
        try:
            return tuple(_coerce(a, v, key) for a, v in zip(args, value))
        except ConfigError:
            raise invalid(key, _describe(tp), value) from None
    if tp is dict or origin is dict:
        if value is None:
            return {}
        if not isinstance(value, Mapping):
            raise invalid(key, _describe(tp), value)
        value_type = args[1] if args else Any
        out = {}
        for name, item in value.items():
            if not isinstance(name, str):
                raise invalid(f'{key} key', 'str', name)
            out[name] = _coerce(value_type, item, _join(key, name))
        return out
    raise TypeError(f'{key}: unsupported config type {tp!r}')  # a schema bug, not the user's


def _describe(tp: Any) -> str:
    """What a value of type ``tp`` looks like, for an error message."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (Union, types.UnionType):
        others = [a for a in args if a is not type(None)]
        return ' or '.join(_describe(a) for a in others) + ' or null'
    if dataclasses.is_dataclass(tp):
        return f'a mapping of {_section_name(tp)} settings'
    if origin is Literal:
        return 'one of ' + ', '.join(repr(a) for a in args)
    if origin is tuple:
        if all(a is float for a in args) and len(args) == 2:
            return 'a [low, high] pair of numbers'
        return f'a list of {len(args)} values ({", ".join(_describe(a) for a in args)})'
    if tp is dict or origin is dict:
        return 'a mapping'
    return {bool: 'bool (true or false)', int: 'int', float: 'float', str: 'str'}.get(
        tp, str(tp))


def _got(value: Any) -> str:
    if value is None:
        return 'null'
    if isinstance(value, bool):
        return f'bool ({str(value).lower()})'
    if isinstance(value, (str, int, float)):
        return f'{type(value).__name__} ({value!r})'
    if isinstance(value, Mapping):
        return 'a mapping'
    if isinstance(value, (list, tuple)):
        return f'a list ({list(value)!r})'
    return f'{type(value).__name__} ({value!r})'


def _section_name(cls: type) -> str:
    return cls.__name__


def _join(key: str, name: Any) -> str:
    return f'{key}.{name}' if key else str(name)


def field_docs(cls: type) -> dict[str, str]:
    """Field name -> its docstring (the string literal after the field, whitespace
    folded to single spaces) of the dataclass ``cls``; '' for a field without one."""
    docs = {f.name: '' for f in dataclasses.fields(cls)}
    tree = ast.parse(inspect.cleandoc('\n' + inspect.getsource(cls)))
    body = tree.body[0].body
    for node, after in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) \
                and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant) \
                and isinstance(after.value.value, str) and node.target.id in docs:
            docs[node.target.id] = ' '.join(after.value.value.split())
    return docs


# -- range checks for __post_init__ ----------------------------------------------------------
def check_at_least(obj: Any, minimum: float, *names: str) -> None:
    """Each field ``names`` of ``obj`` is a finite number >= ``minimum`` (None allowed for
    an Optional field left unset)."""
    for name in names:
        value = getattr(obj, name)
        if value is None:
            continue
        if not _finite_number(value) or value < minimum:
            raise invalid(name, f'{_kind(value)} >= {minimum:g}', value)


def check_positive(obj: Any, *names: str) -> None:
    """Each field ``names`` of ``obj`` is a finite number > 0."""
    for name in names:
        value = getattr(obj, name)
        if not _finite_number(value) or value <= 0:
            raise invalid(name, f'{_kind(value)} > 0', value)


def check_in(obj: Any, name: str, low: float, high: float) -> None:
    """Field ``name`` of ``obj`` lies in ``[low, high)`` (None allowed: unset)."""
    value = getattr(obj, name)
    if value is not None and not (_finite_number(value) and low <= value < high):
        raise invalid(name, f'a number in [{low:g}, {high:g})', value)


def _kind(value: Any) -> str:
    return 'int' if isinstance(value, int) else 'a finite number'


def _finite_number(value: Any) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))
