"""Parameters declared up front with descriptors, and validated with a reason.

Each node lists its parameters as :class:`ParamSpec` entries. :func:`declare_parameters`
registers one validation callback (so a bad value from a params file, ``-p`` or ``ros2
param set`` is rejected with its reason, also at declaration) and declares every parameter
with its description, range and read-only flag. The same lists make README's parameter
tables (``test/ros/parameter_docs.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

Value = bool | int | float | str | tuple[str, ...]


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: default (its type is the parameter's type), description and limits.

    A tuple default is a string array; an empty one is declared typed but unset, and reads
    as an empty list.
    """

    name: str
    default: Value
    description: str
    read_only: bool = True
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    check: Callable[[object], str | None] | None = None

    def descriptor(self) -> ParameterDescriptor:
        desc = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.choices:
            desc.additional_constraints = f"one of {', '.join(self.choices)}"
        if self.low is not None and self.high is not None:
            if isinstance(self.default, float):
                desc.floating_point_range = [
                    FloatingPointRange(from_value=float(self.low), to_value=float(self.high), step=0.0)
                ]
            elif isinstance(self.default, int) and not isinstance(self.default, bool):
                desc.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high), step=1)]
        return desc

    def declared_value(self) -> object:
        """What ``declare_parameter`` gets: the default, a list, or the array type when empty."""
        if isinstance(self.default, tuple):
            return list(self.default) if self.default else Parameter.Type.STRING_ARRAY
        return self.default

    def problem(self, value: object) -> str | None:
        """Why ``value`` is not acceptable, or ``None``."""
        if self.choices and value not in self.choices:
            return f"must be one of {list(self.choices)}, got {value!r}"
        if isinstance(value, float) and value != value:
            return "must not be NaN"
        return self.check(value) if self.check else None


def declare_parameters(node: Node, specs: list[ParamSpec]) -> dict[str, object]:
    """Declare ``specs`` on ``node`` and return their values; a bad value raises with its reason."""
    by_name = {s.name: s for s in specs}

    def validate(params: list[Parameter]) -> SetParametersResult:
        for param in params:
            spec = by_name.get(param.name)
            reason = spec.problem(param.value) if spec else None
            if reason:
                return SetParametersResult(successful=False, reason=f"parameter {param.name} {reason}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(validate)
    for spec in specs:
        try:
            node.declare_parameter(spec.name, spec.declared_value(), spec.descriptor())
        except InvalidParameterTypeException as exc:
            raise ParameterTypeError(type_error_message(spec, str(exc))) from None
    return {s.name: _value(node, s) for s in specs}


class ParameterTypeError(ParameterException):
    """A parameter given as another type than its declared one, with what to write instead."""

    def __init__(self, message: str) -> None:
        Exception.__init__(self, message)


#: How a value of each declared type is written on the command line.
_WRITTEN = {
    float: "a double, with a decimal point (600.0, not 600)",
    bool: "a bool (true or false)",
    int: "an integer (5, not 5.0)",
    str: "a string",
    tuple: 'a string array (-p "NAME:=[a, b]")',
}


def type_error_message(spec: ParamSpec, message: str) -> str:
    """rclpy's type error (``Trying to set parameter 'x' to '600' of type 'INTEGER', expecting type
    'DOUBLE': x``) without its repeated name, and how this parameter's type is written: an
    integer for a double is the usual slip (``-p reinit_gap_s:=600``), which ROS does not convert."""
    suffix = f": {spec.name}"
    message = message[: -len(suffix)] if message.endswith(suffix) else message
    kind = bool if isinstance(spec.default, bool) else type(spec.default)
    quoted = kind in (float, int, bool) and "of type 'STRING'" in message
    unquote = ", not in quotes (a quoted value is a string)" if quoted else ""
    return f"{message}; {spec.name} takes {_WRITTEN[kind].replace('NAME', spec.name)}{unquote}"


def _value(node: Node, spec: ParamSpec) -> object:
    value = node.get_parameter_or(spec.name).value
    return [] if value is None and isinstance(spec.default, tuple) else value
