"""
The frame the robot hangs from, as up to three damped modes (the ``frame`` description key).

Mode k obeys x'' + 2 zeta w x' + w^2 x = (f . d_k) / m_k, with f the force the robot puts on
the frame, weight excluded (doc/method.md, "Frame mode").  A description without ``frame`` has a
rigid frame: ``Robot.frame`` is None.
"""

from dataclasses import dataclass
import math

from delta_balance.model.schema import check_keys, float_list, RobotDescriptionError
import numpy as np

MAX_MODES = 3
ORTHOGONALITY_TOLERANCE = 1e-6  # |cos| between two mode directions

_SCHEMA = {
    'frequency_uncertainty': float,
    'residual_tolerance': float,
    'settle_tolerance': float,
    'modes': list,
}
_MODE_SCHEMA = {
    'direction': list,
    'frequency': float,
    'damping': float,
    'modal_mass': float,
}


@dataclass(frozen=True)
class FrameMode:
    """One mode: unit ``direction`` (3,), ``frequency`` Hz, ``damping`` ratio, modal mass kg."""

    direction: np.ndarray
    frequency: float
    damping: float
    modal_mass: float

    @property
    def omega(self):
        """Undamped angular frequency w = 2 pi f, rad/s."""
        return 2.0 * math.pi * self.frequency

    @property
    def damped_omega(self):
        """Damped angular frequency w_d = w sqrt(1 - zeta^2), rad/s."""
        return self.omega * math.sqrt(1.0 - self.damping ** 2)


@dataclass(frozen=True)
class Frame:
    """
    The modes of the frame and what a move may leave on them.

    ``frequency_uncertainty`` u: each mode's frequency is only known within f (1 +- u);
    ``residual_tolerance`` (m): the residual amplitude a move may leave on any mode;
    ``settle_tolerance`` (m): the frame has settled when every mode's envelope is below it.
    """

    modes: tuple
    frequency_uncertainty: float
    residual_tolerance: float
    settle_tolerance: float


def highest_frequency(frame):
    """Return the highest frequency (Hz) a mode of ``frame`` may have, max f_k (1 + u)."""
    return max(mode.frequency for mode in frame.modes) * (1.0 + frame.frequency_uncertainty)


def frame_from_dict(data):
    """Build a Frame from the parsed ``frame`` section, naming the key and value of any fault."""
    check_keys(data, _SCHEMA, 'frame.')

    def check(name, value, allowed, valid):
        if not valid:
            raise RobotDescriptionError(f'{name} = {value!r} must be {allowed}')

    uncertainty = data['frequency_uncertainty']
    check('frame.frequency_uncertainty', uncertainty, 'in [0, 1)', 0.0 <= uncertainty < 1.0)
    for key in ('residual_tolerance', 'settle_tolerance'):
        check(f'frame.{key}', data[key], '> 0', data[key] > 0.0)
    check('frame.modes', data['modes'], f'a list of 1 to {MAX_MODES} modes',
          1 <= len(data['modes']) <= MAX_MODES)
    modes = []
    for index, mode in enumerate(data['modes']):
        name = f'frame.modes[{index}]'
        check_keys(mode, _MODE_SCHEMA, name + '.')
        direction = np.array(float_list(mode['direction'], name + '.direction', 3))
        length = np.linalg.norm(direction)
        check(name + '.direction', mode['direction'], 'of non-zero length', length > 0.0)
        check(name + '.frequency', mode['frequency'], '> 0', mode['frequency'] > 0.0)
        check(name + '.damping', mode['damping'], 'in [0, 1)', 0.0 <= mode['damping'] < 1.0)
        check(name + '.modal_mass', mode['modal_mass'], '> 0', mode['modal_mass'] > 0.0)
        modes.append(FrameMode(direction / length, float(mode['frequency']),
                               float(mode['damping']), float(mode['modal_mass'])))
    for first in range(len(modes)):
        for second in range(first + 1, len(modes)):
            check(f'frame.modes[{first}].direction', data['modes'][first]['direction'],
                  f'orthogonal to frame.modes[{second}].direction = '
                  f'{data["modes"][second]["direction"]!r}',
                  abs(modes[first].direction @ modes[second].direction)
                  <= ORTHOGONALITY_TOLERANCE)
    return Frame(modes=tuple(modes), frequency_uncertainty=float(uncertainty),
                 residual_tolerance=float(data['residual_tolerance']),
                 settle_tolerance=float(data['settle_tolerance']))
