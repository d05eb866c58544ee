"""Where a ball in play can physically be, and how fast: the envelope every stage checks
its input against (fused points, ball states), so that a triangulation gone wrong or a
broken sender never reaches a prediction.

The box is the table's surroundings in the ``table`` frame (pp_physics.geometry), a little
larger than the smallest playing space ITTF allows (14 m x 7 m around the table, 5 m high):
from 6 m behind the robot's end line to about 6 m behind the opponent's, 4.5 m to either
side, from just below the floor (0.76 m under the playing surface) to 6 m up. Speeds: the
fastest smashes measured reach about 30 m/s; 40 m/s leaves room for noise.
"""

from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

from pp_physics.geometry import TABLE_LENGTH


@dataclass(frozen=True)
class Envelope:
    """A box [m] in the table frame and a speed limit [m/s] (defaults: see the module doc)."""

    x_min: float = -6.0
    x_max: float = 9.0                        #: 6.26 m behind the opponent's end line
    y_max: float = 4.5                        #: |y| <= y_max
    z_min: float = -1.0
    z_max: float = 6.0
    max_speed: float = 40.0

    def __post_init__(self) -> None:
        for name in ('x_min', 'x_max', 'y_max', 'z_min', 'z_max', 'max_speed'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ValueError(f'envelope.{name}: expected a finite number, got {value!r}')
        if not (self.x_min < self.x_max and self.z_min < self.z_max):
            raise ValueError(f'envelope: x_min < x_max and z_min < z_max needed, got x '
                             f'[{self.x_min}, {self.x_max}], z [{self.z_min}, {self.z_max}]')
        if not (self.y_max > 0.0 and self.max_speed > 0.0):
            raise ValueError(f'envelope: y_max and max_speed must be > 0, got '
                             f'{self.y_max}, {self.max_speed}')

    def position_problem(self, p: Sequence[float]) -> Optional[str]:
        """None if the position ``p`` (3,) [m] lies in the box, else what is wrong."""
        x, y, z = (float(c) for c in p)
        if not (self.x_min <= x <= self.x_max and abs(y) <= self.y_max
                and self.z_min <= z <= self.z_max):
            return (f'position ({x:.4g}, {y:.4g}, {z:.4g}) m is outside the envelope '
                    f'x [{self.x_min:g}, {self.x_max:g}], |y| <= {self.y_max:g}, '
                    f'z [{self.z_min:g}, {self.z_max:g}]')
        return None

    def speed_problem(self, v: Sequence[float]) -> Optional[str]:
        """None if the velocity ``v`` (3,) [m/s] is within the speed limit, else what is
        wrong."""
        speed = math.sqrt(sum(float(c) * float(c) for c in v))
        if not speed <= self.max_speed:
            return f'speed {speed:.4g} m/s is above the limit {self.max_speed:g} m/s'
        return None


#: The envelope as node parameters ``envelope.<field>``: (field, description, range), for
#: the fusion and predictor nodes to declare alike.
ENVELOPE_PARAMETERS: Tuple[Tuple[str, str, Tuple[float, float]], ...] = (
    ('x_min', 'lowest x of a ball [m] (table frame; x = 0 is the end line of the robot)',
     (-20.0, 0.0)),
    ('x_max', 'highest x of a ball [m] (x = 2.74 is the end line of the opponent)',
     (TABLE_LENGTH, 25.0)),
    ('y_max', 'largest |y| of a ball [m]', (0.8, 20.0)),
    ('z_min', 'lowest z of a ball [m] (the floor is z = -0.76)', (-3.0, 0.0)),
    ('z_max', 'highest z of a ball [m]', (0.5, 30.0)),
    ('max_speed', 'speed limit of a ball [m/s]', (1.0, 200.0)),
)
