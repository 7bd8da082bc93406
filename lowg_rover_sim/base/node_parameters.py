"""A node's ROS parameters, declared once: the schema its declarations, options and docs use.

As generate_parameter_library's YAML does for a ros2_control controller, a
:class:`ParameterSchema` lists each parameter of a node once, as a :class:`Parameter`:
name, type, default, description, read-only, an inclusive range (numbers) or the valid
values (strings), and the command-line option that sets it, if any. From it come

- the node's ``declare_parameter`` calls, with a ``ParameterDescriptor`` that carries the
  description, the range and read-only (:func:`lowg_rover_sim.base.ros_parameters.declare`,
  the only part that needs ROS);
- the argparse options of the node's command (:meth:`ParameterSchema.add_options`,
  :meth:`ParameterSchema.overrides`): an option given is the parameter's value at start,
  and a ``--ros-args -p name:=value`` overrides it; and back, the command line that
  starts a node with given values (:meth:`ParameterSchema.command_line`,
  :meth:`ParameterSchema.ros_arguments`, the graph supervisor's);
- the Markdown table of ``docs/ros.md`` (:meth:`ParameterSchema.markdown`; a test checks
  that the document holds it).

A schema is checked when it is built (a default of the wrong type or outside its range is
a bug of the schema, a ``TypeError``/``ValueError``). A value of the wrong type or outside
its range given at start is refused by rclpy's declaration (one line, the node stops);
a string outside ``choices`` by the node (:meth:`ParameterSchema.choice_problem`).

This module imports no ROS, no mujoco: the controller's schema uses it too.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
from typing import Any, Iterator, Mapping

#: the ROS type name of each Python type a parameter may have (rcl_interfaces' names)
ROS_TYPES = {bool: 'bool', int: 'integer', float: 'double', str: 'string'}


@dataclass(frozen=True)
class Parameter:
    """One ROS parameter of a node (see the module docstring)."""

    name: str
    type: type
    """bool, int, float or str: the parameter's ROS type (bool, integer, double, string)"""
    default: Any
    description: str
    read_only: bool = False
    """fixed at start (``ros2 param set`` refuses it)"""
    range: tuple[float, float] | None = None
    """int or float: the inclusive ``(low, high)`` range rclpy enforces"""
    choices: tuple[str, ...] = ()
    """str: the valid values (the node refuses any other at start)"""
    option: str | None = None
    """the command-line option that sets it (``--seed``); a bool's option names the value
    it sets: ``--no-autostart`` sets false, ``--autostart`` true"""
    default_text: str | None = None
    """how the docs state the default, where the value alone would mislead"""

    def __post_init__(self):
        if self.type not in ROS_TYPES:
            raise TypeError(f'parameter {self.name}: type {self.type!r}, expected one of '
                            'bool, int, float, str')
        default = self.default
        if self.type is float and isinstance(default, int) and not isinstance(default, bool):
            object.__setattr__(self, 'default', float(default))
            default = self.default
        if type(default) is not self.type:
            raise TypeError(f'parameter {self.name}: default {default!r} is not a '
                            f'{self.type.__name__}')
        if self.range is not None:
            if self.type not in (int, float):
                raise TypeError(f'parameter {self.name}: a range needs an int or float')
            low, high = self.range
            if not (math.isfinite(low) and math.isfinite(high) and low <= default <= high):
                raise ValueError(f'parameter {self.name}: default {default!r} outside '
                                 f'[{low}, {high}]')
        if self.choices and (self.type is not str or default not in self.choices):
            raise ValueError(f'parameter {self.name}: default {default!r} is not one of '
                             f'{self.choices}')
        if self.option is not None and self.type is bool \
                and self.option.startswith('--no-') == bool(not default):
            raise ValueError(f'parameter {self.name}: option {self.option} would set the '
                             'default')

    @property
    def ros_type(self) -> str:
        """The ROS type name: ``bool``, ``integer``, ``double`` or ``string``."""
        return ROS_TYPES[self.type]

    def constraint(self) -> str:
        """The range or the valid values in words ('' when neither)."""
        if self.range is not None:
            low, high = self.range
            return f'in [{_number(low)}, {_number(high)}]'
        if self.choices:
            return 'one of ' + ', '.join(self.choices)
        return ''

    def option_value(self) -> Any:
        """The value a bool's option sets."""
        return not self.option.startswith('--no-')


@dataclass(frozen=True)
class ParameterSchema:
    """The parameters of the node ``node``, in declaration order."""

    node: str
    parameters: tuple[Parameter, ...]

    def __post_init__(self):
        names = [p.name for p in self.parameters]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f'{self.node}: parameters declared twice: {", ".join(twice)}')

    def __iter__(self) -> Iterator[Parameter]:
        return iter(self.parameters)

    def __getitem__(self, name: str) -> Parameter:
        for parameter in self.parameters:
            if parameter.name == name:
                return parameter
        raise KeyError(name)

    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def defaults(self) -> dict[str, Any]:
        return {p.name: p.default for p in self.parameters}

    def choice_problem(self, name: str, value: Any) -> str | None:
        """Why ``value`` is not one of the string parameter ``name``'s choices, or None."""
        choices = self[name].choices
        if not choices or value in choices:
            return None
        return f'{name} {value!r}: expected one of {", ".join(choices)}'

    # -- the command line ----------------------------------------------------------------
    def add_options(self, parser: argparse.ArgumentParser) -> None:
        """One option per parameter that has one; each defaults to None (not given)."""
        for p in self.parameters:
            if p.option is None:
                continue
            text = p.description.rstrip('.')
            if p.type is bool:
                parser.add_argument(p.option, dest=p.name, default=None,
                                    action='store_true' if p.option_value() else 'store_false',
                                    help=f'sets the {p.name} parameter to '
                                         f'{_value(p.option_value())}: {text} (default: '
                                         f'{_value(p.default)})')
                continue
            parser.add_argument(p.option, dest=p.name, type=p.type, default=None,
                                choices=p.choices or None,
                                metavar=None if p.choices else p.option.lstrip('-').upper(),
                                help=f'the {p.name} parameter: {text} (default: '
                                     f'{_value(p.default)})')

    def overrides(self, args: argparse.Namespace) -> dict[str, Any]:
        """The parameter values the options of ``args`` give (those given only)."""
        return {p.name: getattr(args, p.name) for p in self.parameters
                if p.option is not None and getattr(args, p.name, None) is not None}

    def command_line(self, values: Mapping[str, Any]) -> list[str]:
        """The options that give the parameters ``values`` (name -> value, in that order;
        None: left out) at start: the inverse of :meth:`overrides`, for a process that
        starts the node. A bool's option is given where the value is the one it sets (its
        default needs none). A parameter without an option is a ValueError."""
        argv = []
        for name, value in values.items():
            p = self[name]
            if value is None:
                continue
            if p.option is None:
                raise ValueError(f'{self.node}: parameter {name} has no command-line option '
                                 '(set it with --ros-args -p)')
            if p.type is bool:
                argv += [p.option] if bool(value) == p.option_value() else []
            else:
                argv += [p.option, value if isinstance(value, str) else repr(value)]
        return argv

    def ros_arguments(self, values: Mapping[str, Any]) -> list[str]:
        """``-p name:=value`` for each of the parameters ``values`` (name -> value, in that
        order; None: left out): what follows ``--ros-args`` on a node's command line."""
        argv = []
        for name, value in values.items():
            self[name]  # a name the node does not declare is a KeyError
            if value is not None:
                text = str(value).lower() if isinstance(value, bool) else \
                    value if isinstance(value, str) else repr(value)
                argv += ['-p', f'{name}:={text}']
        return argv

    # -- the docs ------------------------------------------------------------------------
    def markdown(self) -> str:
        """The Markdown table of the parameters (``docs/ros.md`` holds it between the
        lines ``<!-- parameters of NODE -->`` and ``<!-- end of the parameters -->``)."""
        rows = ['| parameter | type | default | range | read-only | option | meaning |',
                '|---|---|---|---|---|---|---|']
        for p in self.parameters:
            default = p.default_text or f'`{_value(p.default)}`'
            cells = (f'`{p.name}`', p.ros_type, default, p.constraint() or '-',
                     'yes' if p.read_only else 'no',
                     f'`{p.option}`' if p.option else '-', p.description.replace('|', '\\|'))
            rows.append('| ' + ' | '.join(cells) + ' |')
        return '\n'.join(rows) + '\n'


def _number(value) -> str:
    if isinstance(value, int) and abs(value) >= 10**6:
        exponent = math.log2(value) if value > 0 else 0
        if exponent.is_integer():
            return f'2^{int(exponent)}'
        exponent = math.log10(value) if value > 0 else 0
        if exponent.is_integer():
            return f'10^{int(exponent)}'
    return f'{value:g}' if isinstance(value, float) else str(value)


def _value(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f'{value:g}'
    if value == '':
        return "''"
    return str(value)
