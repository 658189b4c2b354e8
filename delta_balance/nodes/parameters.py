"""
Node parameters declared from one table per node, with their limits and one validation.

What generate_parameter_library does for ros2_controllers, without its wheel: each node lists
:class:`Spec` rows; :func:`declare` gives every parameter a descriptor (description, read-only,
``FloatingPointRange``/``IntegerRange``, the allowed choices), so that ``ros2 param describe``
shows the limits, and one callback refuses a value outside them, or one that the row's check
refuses, with the reason, keeping the old value.
"""

from dataclasses import dataclass
from typing import Callable, Optional

from delta_balance.errors import DeltaBalanceError
from delta_balance.model.description import load_robot
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)


@dataclass(frozen=True)
class Spec:
    """
    One parameter: name, default (its type), description, and what values it takes.

    ``limits`` is an inclusive (min, max) for a number; ``choices`` the allowed strings;
    ``check`` a function of the value that raises :class:`DeltaBalanceError` to refuse it.
    """

    name: str
    default: object
    description: str
    read_only: bool = False
    limits: Optional[tuple] = None
    choices: tuple = ()
    check: Optional[Callable] = None

    def descriptor(self):
        """Build the ParameterDescriptor that ``ros2 param describe`` shows."""
        descriptor = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.limits is not None and isinstance(self.default, float):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(self.limits[0]), to_value=float(self.limits[1]))]
        elif self.limits is not None and isinstance(self.default, int) \
                and not isinstance(self.default, bool):
            descriptor.integer_range = [IntegerRange(
                from_value=int(self.limits[0]), to_value=int(self.limits[1]), step=1)]
        if self.choices:
            descriptor.additional_constraints = 'one of: ' + ', '.join(self.choices)
        return descriptor

    def error(self, value):
        """Say why ``value`` is refused, or return None (ranges are rclpy's to check)."""
        if self.choices and value not in self.choices:
            return f'{self.name} {value!r} is not one of {", ".join(self.choices)}'
        if self.check is not None:
            try:
                self.check(value)
            except DeltaBalanceError as error:
                return f'{self.name} {value!r}: {error}'
        return None


def check_robot_config(path):
    """Refuse a robot description file that does not load ('' is the built-in one)."""
    load_robot(path or None)


def check_not_empty(text):
    """Refuse an empty string."""
    if not text:
        raise DeltaBalanceError('must not be empty')


ROBOT_CONFIG = Spec('robot_config', '', "robot description YAML file ('' = the built-in "
                    'paper robot, config/paper_delta.yaml)', read_only=True,
                    check=check_robot_config)


def declare(node, table):
    """Declare every row of ``table`` on ``node``, refusing bad start-up values too."""
    specs = {spec.name: spec for spec in table}

    def validate(parameters):
        for parameter in parameters:
            spec = specs.get(parameter.name)
            reason = spec.error(parameter.value) if spec is not None else None
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(validate)
    for spec in table:
        node.declare_parameter(spec.name, spec.default, spec.descriptor())
    return {spec.name: node.get_parameter(spec.name).value for spec in table}
