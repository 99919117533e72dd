"""Output mappings of the control signal c in [0, 1] used in seed 000's experiments.

Each mapping names one SrlCommand DoF and its mode:

- ``closure``: extra-finger closure, MODE_POSITION, value = c (1 closed, 0 open; exp. 3).
- ``velocity``: robot joint velocity, MODE_VELOCITY, value = 2 c - 1 in [-1, 1]; the robot
  scales 1 to 30 deg/s (exp. 4 maps the signal to -30..30 deg/s).
- ``orientation``: MODE_POSITION 0..1 standing for -100..100 deg, reached with the central
  ``range_fraction`` (90 % in exp. 2) of the signal: value = (c - (1 - f)/2) / f, clipped.
- ``radius``: sphere radius, MODE_POSITION 0..1 standing for 0..100 cm, value = c (exp. 1).
"""

from __future__ import annotations

from dataclasses import dataclass

from srl_common.conversions import MODE_POSITION, MODE_VELOCITY

MAPPINGS = ('closure', 'velocity', 'orientation', 'radius')
#: What the normalised value stands for, for documentation and summaries.
PHYSICAL_RANGES = {'closure': (0.0, 1.0, 'closure'), 'velocity': (-30.0, 30.0, 'deg/s'),
                   'orientation': (-100.0, 100.0, 'deg'), 'radius': (0.0, 100.0, 'cm')}


@dataclass(frozen=True)
class OutputMapping:
    """Maps c to one command DoF: ``dof_name``, ``mode`` and ``value(c)``."""

    name: str
    range_fraction: float = 0.9

    def __post_init__(self) -> None:
        if self.name not in MAPPINGS:
            raise ValueError(f'output mapping {self.name!r} is not one of {MAPPINGS}')
        if not 0.0 < self.range_fraction <= 1.0:
            raise ValueError('range_fraction must be in (0, 1]')

    @property
    def dof_name(self) -> str:
        return self.name

    @property
    def mode(self) -> int:
        return MODE_VELOCITY if self.name == 'velocity' else MODE_POSITION

    def value(self, control: float) -> float:
        """The command value for c in [0, 1]."""
        if self.name == 'velocity':
            return 2.0 * control - 1.0
        if self.name == 'orientation':
            low = 0.5 * (1.0 - self.range_fraction)
            return min(max((control - low) / self.range_fraction, 0.0), 1.0)
        return control

    def hold_value(self) -> float:
        """The value sent with valid = false: zero velocity, or the range's lower end."""
        return 0.0
