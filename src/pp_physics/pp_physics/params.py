"""Physical parameters of ball, table and racket as plain dataclasses.

All values are SI. The nominal values and where they come from are listed in docs/PHYSICS.md.
The dataclasses are frozen: derive variants with :func:`dataclasses.replace` (as
:mod:`pp_physics.randomize` does).
"""

import math
from dataclasses import dataclass, replace

#: Standard gravity [m/s^2], used as the default of :attr:`BallParams.gravity`.
GRAVITY = 9.81

#: Moment of inertia of a thin hollow sphere in units of m r^2 (I = 2/3 m r^2).
HOLLOW_SPHERE_INERTIA = 2.0 / 3.0


def _check_positive(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise ValueError(f'{type(obj).__name__}.{name} must be a finite number > 0, '
                             f'got {value!r}')


def _check_range(obj: object, name: str, low: float, high: float) -> None:
    value = getattr(obj, name)
    if not (isinstance(value, (int, float)) and low <= value <= high):
        raise ValueError(f'{type(obj).__name__}.{name} must lie in [{low}, {high}], '
                         f'got {value!r}')


@dataclass(frozen=True)
class BallParams:
    """A 40 mm celluloid/plastic ball in still air.

    The flight model is ``a = g - k_d |v| v + k_m (w x v)`` with
    ``k_d = rho A C_D / (2 m)`` [1/m] and ``k_m = rho A r C_M / (2 m)`` [1/rad] (paper 002,
    Eq. 16 with its k_d, k_m definitions; A = pi r^2).
    """

    mass: float = 0.0027                #: [kg] ITTF ball, 2.7 g
    radius: float = 0.02                #: [m] ITTF ball, 40 mm diameter
    air_density: float = 1.20           #: [kg/m^3] about 20 degC at sea level
    drag_coefficient: float = 0.48      #: C_D [-]
    magnus_coefficient: float = 0.40    #: C_M [-] in the k_m = rho A r C_M / (2 m) form
    spin_decay: float = 0.0             #: [1/s] w(t) = w(0) exp(-spin_decay t)
    gravity: float = GRAVITY            #: [m/s^2] magnitude, acting along -z

    def __post_init__(self) -> None:
        _check_positive(self, 'mass', 'radius', 'air_density', 'gravity')
        _check_range(self, 'drag_coefficient', 0.0, 10.0)
        _check_range(self, 'magnus_coefficient', 0.0, 10.0)
        _check_range(self, 'spin_decay', 0.0, 1.0e3)

    @property
    def area(self) -> float:
        """Cross-section pi r^2 [m^2]."""
        return math.pi * self.radius ** 2

    @property
    def k_d(self) -> float:
        """Drag constant rho A C_D / (2 m) [1/m]."""
        return self.air_density * self.area * self.drag_coefficient / (2.0 * self.mass)

    @property
    def k_m(self) -> float:
        """Magnus constant rho A r C_M / (2 m) [1/rad]; acceleration is k_m (w x v)."""
        return (self.air_density * self.area * self.radius * self.magnus_coefficient
                / (2.0 * self.mass))

    @property
    def inertia(self) -> float:
        """Moment of inertia of the hollow ball, 2/3 m r^2 [kg m^2]."""
        return HOLLOW_SPHERE_INERTIA * self.mass * self.radius ** 2

    @property
    def terminal_speed(self) -> float:
        """Speed at which drag balances gravity, sqrt(g / k_d) [m/s] (inf without drag)."""
        return math.inf if self.k_d == 0.0 else math.sqrt(self.gravity / self.k_d)


@dataclass(frozen=True)
class TableParams:
    """ITTF table geometry and the ball-table contact coefficients.

    Geometry in the ``table`` frame: the playing surface is z = 0, x in [0, length],
    y in [-width/2, width/2], the net plane is x = length/2 and the net spans
    |y| <= width/2 + net_overhang, 0 <= z <= net_height.
    """

    restitution: float = 0.90           #: e [-], v_z' = -e v_z
    friction: float = 0.20              #: mu [-], Coulomb friction ball-table (sliding)
    length: float = 2.74                #: [m]
    width: float = 1.525                #: [m]
    net_height: float = 0.1525          #: [m] above the playing surface
    net_overhang: float = 0.1525        #: [m] net beyond each side line
    height_above_floor: float = 0.76    #: [m] playing surface above the floor

    def __post_init__(self) -> None:
        _check_range(self, 'restitution', 0.0, 1.0)
        _check_range(self, 'friction', 0.0, 10.0)
        _check_positive(self, 'length', 'width', 'net_height', 'height_above_floor')
        _check_range(self, 'net_overhang', 0.0, 10.0)

    @property
    def net_x(self) -> float:
        """x of the net plane [m]."""
        return 0.5 * self.length

    @property
    def half_width(self) -> float:
        """Half the table width [m] (side lines at y = +-half_width)."""
        return 0.5 * self.width

    @property
    def net_half_length(self) -> float:
        """Half the net length [m]: the net spans |y| <= net_half_length."""
        return 0.5 * self.width + self.net_overhang

    @property
    def floor_z(self) -> float:
        """z of the floor [m] (negative)."""
        return -self.height_above_floor


@dataclass(frozen=True)
class RacketParams:
    """Racket-ball impact coefficients of paper 003, Equation 2, and the paddle size.

    With n the face normal (pointing out of the face, toward the ball), velocities taken
    relative to the racket and r the ball radius, Eq. 2 is equivalent to::

        s    = v0_t - r (w0 x n)          slip of the contact point, tangential
        v1   = -k_e v0_n n + v0_t - k_v s
        w1   = w0 + k_w r (n x s)

    ``k_e`` [-] is the normal coefficient of restitution at the normal impact speed
    :data:`RESTITUTION_REFERENCE_SPEED`, ``k_v`` [-] the fraction of the contact-point slip
    that the impact removes and ``k_w`` [1/m^2] its rotational counterpart. For a rigid
    hollow ball the two are tied by k_w = k_v m / I = 3 k_v / (2 r^2); k_v = 2/5 is the ball
    leaving the face rolling (1500 1/m^2 for r = 0.02 m).

    The restitution may depend on the normal impact speed q = -v0_n > 0 (a real rubber
    returns less of a harder impact): ``v0_n`` above takes k_e(q) = k_e + k_e_slope
    (q - RESTITUTION_REFERENCE_SPEED) (:meth:`restitution`). ``k_e_slope`` 0 (the default)
    is paper 003's constant k_e; every planner's impact model and the simulated world use
    the same k_e(q).
    """

    k_e: float = 0.78                   #: [-] normal restitution at the reference speed
    k_v: float = 0.40                   #: [-] tangential (slip) coefficient
    k_w: float = 1500.0                 #: [1/m^2] rotational coefficient
    radius: float = 0.075               #: [m] radius of the paddle circle for hit tests
    k_e_slope: float = 0.0              #: [s/m] change of k_e per m/s of normal impact speed

    def __post_init__(self) -> None:
        _check_range(self, 'k_e', 0.0, 1.0)
        _check_range(self, 'k_v', 0.0, 1.0)
        _check_range(self, 'k_w', 0.0, 1.0e6)
        _check_positive(self, 'radius')
        _check_range(self, 'k_e_slope', -MAX_RESTITUTION_SLOPE, MAX_RESTITUTION_SLOPE)

    def restitution(self, normal_speed: float) -> float:
        """k_e(q) [-] at the normal impact speed q = |v0_n| [m/s] (relative to the racket)."""
        return self.k_e + self.k_e_slope * (normal_speed - RESTITUTION_REFERENCE_SPEED)


#: [m/s] the normal impact speed at which RacketParams.k_e holds: the median of the free-speed
#: physics planner's strikes on launcher serves (2.5 .. 7.7 m/s, 1-99 %; docs/RACKET.md)
RESTITUTION_REFERENCE_SPEED = 5.0
#: [s/m] the largest |k_e_slope| accepted: 0.03 s/m moves k_e by 0.15 over 2.5 .. 7.5 m/s
MAX_RESTITUTION_SLOPE = 0.03
#: the session rackets of the simulated world (``sim.racket``) by name: the nominal one the
#: planners assume, and a worn rubber (k_e -10 %, k_v +30 % with k_w tied to it, and a
#: restitution that falls with the impact speed, 0.015 per m/s)
RACKET_PRESETS = {
    'nominal': RacketParams(),
    'worn': RacketParams(k_e=0.702, k_v=0.52, k_w=1950.0, k_e_slope=-0.015),
}
#: the coefficients a racket spec may name (:func:`racket_from_spec`)
RACKET_SPEC_KEYS = ('k_e', 'k_v', 'k_w', 'k_e_slope')


def racket_from_spec(spec: str, nominal: RacketParams = RacketParams()) -> RacketParams:
    """The racket of a spec: a preset name of RACKET_PRESETS, or coefficients written
    ``k_e=0.72 k_v=0.5`` (spaces or commas between them; the others are `nominal`'s, k_w
    follows k_v by the rigid-ball tie unless given). ValueError names what is wrong."""
    spec = str(spec).strip()
    if spec in RACKET_PRESETS:
        return RACKET_PRESETS[spec]
    values = {}
    for item in spec.replace(',', ' ').split():
        key, sep, text = item.partition('=')
        if not sep or key not in RACKET_SPEC_KEYS:
            raise ValueError(f'racket {spec!r}: not a preset of {sorted(RACKET_PRESETS)} nor '
                             f'coefficients like "k_e=0.72 k_v=0.5" (keys {RACKET_SPEC_KEYS})')
        try:
            values[key] = float(text)
        except ValueError:
            raise ValueError(f'racket {spec!r}: {key} {text!r} is not a number') from None
    if not values:
        raise ValueError(f'racket {spec!r}: empty; give a preset of {sorted(RACKET_PRESETS)} '
                         'or coefficients like "k_e=0.72 k_v=0.5"')
    if 'k_v' in values and 'k_w' not in values and nominal.k_v > 0.0:
        values['k_w'] = nominal.k_w * values['k_v'] / nominal.k_v
    return replace(nominal, **values)
