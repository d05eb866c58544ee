"""Domain randomization of the ball and table coefficients.

:func:`sample_ball` draws one coefficient set from independent uniform distributions:

* C_D = U(drag_range)                                   default 0.29 .. 0.55
  (or, with ``drag_range=None``, nominal x (1 + U(-drag_rel, +drag_rel)))
* C_M = nominal x (1 + U(-magnus_rel, +magnus_rel))    default +-20 %
* e   = U(restitution_range)                           default 0.89 .. 0.99
* mu  = U(friction_range)                              default 0.15 .. 0.35

The C_D, e and mu ranges are calibrated on real recorded flights (``pp sim calibrate-real``
on the real development set; fits and residuals in docs/SIM.md).

A range given as None keeps the nominal value. Reproducible for a seeded generator. These
defaults are the ones every simulated data set is drawn with (``pp_sim.launcher``).

:func:`sample_racket` draws the racket's impact coefficients (paper 003, Eq. 2) the same way,
around the nominal RacketParams the planners assume:

* k_e = nominal x (1 + U(-restitution_rel, +restitution_rel))   default +-3 %
* k_v = nominal x (1 + U(-slip_rel, +slip_rel))                 default +-10 %
* k_w = nominal k_w x k_v / nominal k_v                           (tied to k_v)

The nominal values come from docs/PHYSICS.md: k_e 0.78 is the racket restitution of the MPI
robot table-tennis simulator, k_v 0.40 the rolling limit of a hollow sphere (the slip ends),
k_w = 3 k_v / (2 r^2) the rigid hollow ball's tie; paper 003 gives no numbers. The spreads
are our choice (see :data:`RACKET_RESTITUTION_REL`, :data:`RACKET_SLIP_REL`).
"""

from dataclasses import dataclass, replace
from typing import Optional, Tuple

import numpy as np

from pp_physics.params import BallParams, RacketParams, TableParams

#: Default range of the drag coefficient C_D: the 5-95 % range of the per-flight drag fitted
#: on 68 real launcher flights (``pp sim calibrate-real``: 0.30 .. 0.53, median 0.33; flights
#: with spin at 0.50-0.54, without at 0.30-0.40), widened a little. The library's nominal
#: 0.48 (the predictors' model) lies inside; the real flights without spin lie far below it.
DRAG_RANGE = (0.29, 0.55)
#: Default range of the table restitution e: the vertical restitution of the same real
#: bounces (medians 0.91 without spin, 0.97-0.99 with it) and of recorded human play (median
#: 0.93-0.94; ``pp sim stats``). The physics predictors' filters take its standard deviation,
#: 0.10 / sqrt(12) = 0.029, as the spread of e at a bounce.
RESTITUTION_RANGE = (0.89, 0.99)
#: Default range of the table friction mu: around the least-squares fit of the contact model
#: to the real bounces (mu = 0.27), wide on purpose (table surfaces, dust, ball wear).
FRICTION_RANGE = (0.15, 0.35)


@dataclass(frozen=True)
class CoefficientSpread:
    """Spreads of the randomized coefficients (see the module docstring)."""

    drag_rel: float = 0.05                       #: relative C_D spread without drag_range
    magnus_rel: float = 0.20                                      #: relative, C_M
    restitution_range: Optional[Tuple[float, float]] = RESTITUTION_RANGE  #: absolute, e
    friction_range: Optional[Tuple[float, float]] = FRICTION_RANGE        #: absolute, mu
    drag_range: Optional[Tuple[float, float]] = DRAG_RANGE                #: absolute, C_D

    def __post_init__(self) -> None:
        for name in ('drag_rel', 'magnus_rel'):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ValueError(f'CoefficientSpread.{name} must lie in [0, 1), got {value!r}')
        for name, upper in (('restitution_range', 1.0), ('friction_range', 10.0),
                            ('drag_range', 10.0)):
            rng = getattr(self, name)
            if rng is None:
                continue
            if len(rng) != 2 or not 0.0 <= rng[0] <= rng[1] <= upper:
                raise ValueError(f'CoefficientSpread.{name} must be (low, high) with '
                                 f'0 <= low <= high <= {upper}, got {rng!r}')


def _uniform(rng: np.random.Generator, bounds: Optional[Tuple[float, float]],
             nominal: float) -> float:
    if bounds is None:
        return nominal
    return float(rng.uniform(bounds[0], bounds[1]))


def sample_ball(rng: np.random.Generator, nominal_ball: BallParams = BallParams(),
                nominal_table: TableParams = TableParams(),
                spread: CoefficientSpread = CoefficientSpread()
                ) -> Tuple[BallParams, TableParams]:
    """Draw one randomized (BallParams, TableParams) pair around the nominal ones.

    Only C_D, C_M, the table restitution and the table friction change; everything else
    (mass, geometry, ...) is copied from the nominal parameters.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f'rng must be a numpy.random.Generator, got {type(rng).__name__}')
    if spread.drag_range is None:
        c_d = nominal_ball.drag_coefficient * (1.0 + rng.uniform(-spread.drag_rel,
                                                                 spread.drag_rel))
    else:
        c_d = rng.uniform(spread.drag_range[0], spread.drag_range[1])
    c_m = nominal_ball.magnus_coefficient * (1.0 + rng.uniform(-spread.magnus_rel,
                                                               spread.magnus_rel))
    e = _uniform(rng, spread.restitution_range, nominal_table.restitution)
    mu = _uniform(rng, spread.friction_range, nominal_table.friction)
    ball = replace(nominal_ball, drag_coefficient=float(c_d), magnus_coefficient=float(c_m))
    table = replace(nominal_table, restitution=e, friction=mu)
    return ball, table


#: Default relative spread of the racket restitution k_e (our choice; no paper here measures
#: a rubber's restitution): the scatter of one rubber from hit to hit (where on the blade the
#: ball meets it, ball to ball), and paper 003 (section 6.2 ii) names the linear Eq. 2 itself
#: as a source of outgoing-velocity error. +-3 % of 0.78 is 0.757 .. 0.803. A return's landing
#: point moves by about 25 mm per 1 % of k_e, so this spread alone costs a perfect nominal
#: plan tens of millimetres (measured in docs/SIM.md).
RACKET_RESTITUTION_REL = 0.03
#: Default relative spread of the racket slip coefficient k_v (our choice): 0.40 is the
#: rolling limit; a rubber that does not quite end the slip sits below it, one that springs
#: back tangentially above it. +-10 % is 0.36 .. 0.44; k_w follows k_v (the rigid-ball tie).
RACKET_SLIP_REL = 0.10


@dataclass(frozen=True)
class RacketSpread:
    """Relative spreads of the randomized racket coefficients (see the module docstring)."""

    restitution_rel: float = RACKET_RESTITUTION_REL              #: relative, k_e
    slip_rel: float = RACKET_SLIP_REL                            #: relative, k_v (and k_w)

    def __post_init__(self) -> None:
        for name in ('restitution_rel', 'slip_rel'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 <= value < 1.0):
                raise ValueError(f'RacketSpread.{name} must lie in [0, 1), got {value!r}')


def sample_racket(rng: np.random.Generator, nominal: RacketParams = RacketParams(),
                  spread: RacketSpread = RacketSpread()) -> RacketParams:
    """Draw one racket's impact coefficients around `nominal` (k_e, k_v; k_w tied to k_v).

    k_e and k_v are clipped to [0, 1]; the paddle radius is copied.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f'rng must be a numpy.random.Generator, got {type(rng).__name__}')
    k_e = nominal.k_e * (1.0 + rng.uniform(-spread.restitution_rel, spread.restitution_rel))
    scale = 1.0 + rng.uniform(-spread.slip_rel, spread.slip_rel)
    k_v = min(1.0, nominal.k_v * scale)
    k_w = nominal.k_w * (k_v / nominal.k_v) if nominal.k_v > 0.0 else nominal.k_w
    return replace(nominal, k_e=float(min(1.0, k_e)), k_v=float(k_v), k_w=float(k_w))
