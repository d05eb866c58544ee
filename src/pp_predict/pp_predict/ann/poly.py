"""The polynomial coefficient sets of the ANN predictors (paper 000, Eqs 16-21).

A set holds, per axis x, y, z, the coefficients of a polynomial in the time ``t`` [s] since
the first observation, **highest power first**: for the paper's degrees (1, 1, 2)
``[a1, b1, a2, b2, a3, b3, c3]`` with::

    x(t) = a1 t + b1,  y(t) = a2 t + b2,  z(t) = a3 t^2 + b3 t + c3

(quadratic x and y give 9 coefficients). Inside, a set is scattered into the (3, 3) matrix
M of ascending powers, positions = [1, t, t^2] @ M. (The physics predictors' fits are
ascending arrays about a centre time instead: :func:`pp_predict.spin.poly_fit_ascending`.)
"""

import functools
import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

DEGREES = (1, 1, 2)     #: paper 000: x and y linear, z quadratic in t
COEFFICIENTS = ('a1', 'b1', 'a2', 'b2', 'a3', 'b3', 'c3')
BOUNCE_Z = 0.02     #: [m] ball centre height at the bounce (one ball radius)


def n_coefficients(degrees: Sequence[int] = DEGREES) -> int:
    """Number of coefficients of polynomials of `degrees` (x, y, z): 7 for (1, 1, 2)."""
    return int(sum(d + 1 for d in degrees))


def coefficient_names(degrees: Sequence[int] = DEGREES) -> List[str]:
    """Names of the coefficients, highest power first per axis (paper 000 Eqs. 16-18):
    a1, b1, a2, b2, a3, b3, c3 for (1, 1, 2)."""
    return [f'{"abc"[i]}{axis}' for axis, d in enumerate(degrees, start=1)
            for i in range(d + 1)]


def check_degrees(degrees: Sequence[int]) -> Tuple[int, int, int]:
    """Validated polynomial degrees (x, y, z): x, y linear or quadratic, z quadratic."""
    degrees = tuple(int(d) for d in degrees)
    if len(degrees) != 3 or degrees[0] not in (1, 2) or degrees[1] not in (1, 2) \
            or degrees[2] != 2:
        raise ValueError(f'degrees: (x, y, z) must be 1 or 2 for x and y and 2 for z, got '
                         f'{degrees}')
    return degrees


@functools.lru_cache(maxsize=None)
def _matrix_index(degrees: Tuple[int, ...]) -> np.ndarray:
    """Flat indices into the (3, 3) polynomial matrix of each coefficient."""
    return np.array([3 * power + axis for axis, d in enumerate(degrees)
                     for power in range(d, -1, -1)])


def poly_matrix(c: np.ndarray, degrees: Sequence[int] = DEGREES) -> np.ndarray:
    """(3, 3) matrix M of ascending powers of the set `c`: positions = [1, t, t^2] @ M."""
    m = np.zeros(9)
    m[_matrix_index(tuple(degrees))] = c
    return m.reshape(3, 3)


@functools.lru_cache(maxsize=None)
def _pv_index(degrees: Tuple[int, ...]) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scatter of the coefficients into the (3, 6) position-velocity matrix: flat indices,
    source coefficients and multipliers."""
    idx, src, mult = [], [], []
    j = 0
    for axis, d in enumerate(degrees):
        for power in range(d, -1, -1):
            idx.append(6 * power + axis)
            src.append(j)
            mult.append(1.0)
            if power > 0:
                idx.append(6 * (power - 1) + 3 + axis)
                src.append(j)
                mult.append(float(power))
            j += 1
    return np.array(idx), np.array(src), np.array(mult)


def pv_matrix(c: np.ndarray, degrees: Tuple[int, ...]) -> np.ndarray:
    """(3, 6) matrix: [position, velocity] = [1, t, t^2] @ it."""
    idx, src, mult = _pv_index(degrees)
    m = np.zeros(18)
    m[idx] = c[src] * mult
    return m.reshape(3, 6)


def poly_position_descending(c: np.ndarray, t, degrees: Sequence[int] = DEGREES
                             ) -> np.ndarray:
    """Positions (..., 3) of the (highest power first) set `c` at times `t` [s] (scalar or
    (M,))."""
    t = np.asarray(t, dtype=float)
    m = poly_matrix(c, degrees)
    return m[0] + t[..., None] * m[1] + (t * t)[..., None] * m[2]


def poly_velocity_descending(c: np.ndarray, t, degrees: Sequence[int] = DEGREES
                             ) -> np.ndarray:
    """Velocities (..., 3) of the (highest power first) set `c` at times `t` [s]."""
    t = np.asarray(t, dtype=float)
    m = poly_matrix(c, degrees)
    return m[1] + 2.0 * t[..., None] * m[2]


def descending_root(q2: float, q1: float, q0: float) -> Optional[float]:
    """The root of q2 t^2 + q1 t + q0 where the polynomial decreases, or None."""
    disc = q1 * q1 - 4.0 * q2 * q0
    if disc < 0.0:
        return None
    sq = math.sqrt(disc)
    if q1 < 0.0:
        return 2.0 * q0 / (sq - q1)      # the stable form; also the linear case q2 = 0
    if q2 == 0.0:
        return None
    return (-q1 - sq) / (2.0 * q2)


def bounce_time(c: np.ndarray, bounce_z: float = BOUNCE_Z,
                degrees: Sequence[int] = DEGREES) -> Optional[float]:
    """Time [s] where the pre-bounce z(t) of `c` comes down to `bounce_z`, or None."""
    m = poly_matrix(c, degrees)
    return descending_root(float(m[2, 2]), float(m[1, 2]), float(m[0, 2]) - bounce_z)


def strike_time(c: np.ndarray, strike_x: float,
                degrees: Sequence[int] = DEGREES) -> Optional[float]:
    """Time [s] where the post-bounce x(t) of `c` reaches `strike_x` moving toward -x."""
    m = poly_matrix(c, degrees)
    return descending_root(float(m[2, 0]), float(m[1, 0]), float(m[0, 0]) - strike_x)
