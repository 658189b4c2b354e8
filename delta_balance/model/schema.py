"""
The checks of a description's keys and values, shared by the robot's and the frame's sections.

Each refusal is a :class:`RobotDescriptionError` that names the key and the value at fault.
"""

import math

from delta_balance.errors import DeltaBalanceError


class RobotDescriptionError(DeltaBalanceError):
    """A robot description that cannot describe a working Delta robot."""


def check_keys(data, schema, prefix, optional=()):
    """Refuse ``data`` unless it has the keys of ``schema``, each of its kind, and no others."""
    if not isinstance(data, dict):
        raise RobotDescriptionError(f'{prefix or "the description"} must be a mapping, '
                                    f'not {data!r}')
    unknown = sorted(set(data) - set(schema) - set(optional))
    if unknown:
        raise RobotDescriptionError(f'unknown key {prefix}{unknown[0]} = {data[unknown[0]]!r}')
    for key, kind in schema.items():
        name = prefix + key
        if key not in data:
            raise RobotDescriptionError(f'missing key {name}')
        value = data[key]
        if isinstance(kind, dict):
            check_keys(value, kind, name + '.')
        elif kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise RobotDescriptionError(f'{name} = {value!r} must be a finite number')
        elif not isinstance(value, kind):
            raise RobotDescriptionError(f'{name} = {value!r} must be a {kind.__name__}')


def float_list(values, name, length):
    """Return ``values`` as floats, refused unless they are ``length`` finite numbers."""
    if len(values) != length or not all(
            isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value) for value in values):
        raise RobotDescriptionError(f'{name} = {values!r} must be {length} finite numbers')
    return [float(value) for value in values]
