"""Declaring a :class:`~lowg_rover_sim.base.node_parameters.ParameterSchema` on an rclpy node.

:func:`declare` declares every parameter of the schema on the node, in the schema's
order, each with a ``ParameterDescriptor`` holding its type, description, read-only and
range (``integer_range`` with step 1, ``floating_point_range`` with step 0: any value
within), its valid values in ``additional_constraints``. A value given at start
(``--ros-args -p name:=value``) of the wrong type or out of range makes rclpy refuse the
declaration (an ``InvalidParameterTypeException``/``InvalidParameterValueException``, a
``ValueError`` the node runner reports in one line); a string outside ``choices`` is
refused here (a ValueError, one line).

It imports rcl_interfaces, so only the node modules import it.
"""
from typing import Any, Mapping

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)

from lowg_rover_sim.base.node_parameters import Parameter, ParameterSchema

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


def descriptor(parameter: Parameter) -> ParameterDescriptor:
    """The ``ParameterDescriptor`` of ``parameter``."""
    out = ParameterDescriptor(type=_TYPES[parameter.type], description=parameter.description,
                              read_only=parameter.read_only)
    if parameter.range is not None:
        low, high = parameter.range
        if parameter.type is int:
            out.integer_range = [IntegerRange(from_value=low, to_value=high, step=1)]
        else:
            out.floating_point_range = [FloatingPointRange(
                from_value=float(low), to_value=float(high), step=0.0)]
    if parameter.choices:
        out.additional_constraints = 'one of ' + ', '.join(parameter.choices)
    return out


def declare(node, schema: ParameterSchema, values: Mapping[str, Any] | None = None) -> dict:
    """Declare ``schema``'s parameters on ``node`` (defaults: ``values`` over the schema's)
    and return their values at start (a ``--ros-args`` override wins), by name."""
    values = values or {}
    unknown = sorted(set(values) - set(schema.names()))
    if unknown:
        raise TypeError(f'{schema.node}: no such parameters: {", ".join(unknown)}')
    out = {}
    for parameter in schema:
        default = values.get(parameter.name, parameter.default)
        if parameter.type is float and isinstance(default, int):
            default = float(default)
        node.declare_parameter(parameter.name, default, descriptor(parameter))
        out[parameter.name] = node.get_parameter(parameter.name).value
        problem = schema.choice_problem(parameter.name, out[parameter.name])
        if problem is not None:
            raise ValueError(problem)
    return out
