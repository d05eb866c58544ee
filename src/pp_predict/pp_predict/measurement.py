"""Checks of the position covariances that come with observations (no rclpy).

A fused ball state carries its position covariance (``pp_msgs/BallState``); before a filter
takes one as its measurement noise it must be finite, symmetric and positive semi-definite
(:func:`covariance_problems`), and it is floored (:func:`floor_covariance`) so that an
over-confident covariance cannot make the filter brittle.
"""

from typing import Optional, Tuple

import numpy as np


#: relative tolerance of :func:`covariance_problem` (of the largest entry's magnitude)
COVARIANCE_TOLERANCE = 1e-6


def covariance_problems(cov: np.ndarray, tolerance: float = COVARIANCE_TOLERANCE
                        ) -> Optional[Tuple[int, str]]:
    """The first of a stack (M, 3, 3) of position covariances [m^2] that cannot be a
    measurement noise, as (index, short phrase naming the problem), or None if all can.

    Each must be finite, symmetric and positive semi-definite (every principal minor >= 0),
    within ``tolerance`` relative to the block's largest entry (to its power for the
    minors). Vectorized: cheap enough for every call of a predictor.
    """
    c = np.asarray(cov, dtype=float)
    if c.ndim != 3 or c.shape[1:] != (3, 3):
        return 0, f'not 3 x 3 (shape {c.shape})'
    finite = np.isfinite(c).all(axis=(1, 2))
    c = np.where(finite[:, None, None], c, 0.0)
    s = np.abs(c).max(axis=(1, 2))
    tol = tolerance * s
    asym = np.abs(c - np.transpose(c, (0, 2, 1))).max(axis=(1, 2))
    symmetric = asym <= tol
    m = 0.5 * (c + np.transpose(c, (0, 2, 1)))
    a, b, d = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    xy, xz, yz = m[:, 0, 1], m[:, 0, 2], m[:, 1, 2]
    minors2 = np.stack([a * b - xy * xy, a * d - xz * xz, b * d - yz * yz], axis=1)
    det = a * minors2[:, 2] - xy * (xy * d - yz * xz) + xz * (xy * yz - b * xz)
    psd = ((np.stack([a, b, d], axis=1) >= -tol[:, None]).all(axis=1)
           & (minors2 >= -(tol * s)[:, None]).all(axis=1) & (det >= -tol * s * s))
    ok = finite & symmetric & psd
    if ok.all():
        return None
    i = int(np.argmin(ok))
    if not finite[i]:
        return i, 'not finite'
    if not symmetric[i]:
        return i, f'not symmetric (largest |c_ij - c_ji| = {asym[i]:.3g} m^2)'
    low = float(np.linalg.eigvalsh(m[i])[0])
    return i, f'not positive semi-definite (smallest eigenvalue {low:.3g} m^2)'


def covariance_problem(cov: np.ndarray, tolerance: float = COVARIANCE_TOLERANCE
                       ) -> Optional[str]:
    """What is wrong with one (3, 3) position covariance [m^2] as a measurement noise (a
    short phrase), or None: see :func:`covariance_problems`."""
    c = np.asarray(cov, dtype=float)
    if c.shape != (3, 3):
        return f'not 3 x 3 (shape {c.shape})'
    found = covariance_problems(c[None], tolerance)
    return None if found is None else found[1]


def floor_covariance(cov: np.ndarray, min_sd: float) -> np.ndarray:
    """``cov`` (3, 3) or a stack (..., 3, 3) [m^2] with each block's eigenvalues raised to
    at least ``min_sd^2`` (one batched eigen-decomposition).

    A block with no eigenvalue below the floor keeps its values exactly.
    """
    c = np.asarray(cov, dtype=float)
    floor = min_sd * min_sd
    vals, vecs = np.linalg.eigh(0.5 * (c + np.swapaxes(c, -1, -2)))
    low = vals[..., 0] < floor
    if not np.any(low):
        return c
    out = np.array(c)
    v = vecs[low]
    out[low] = (v * np.maximum(vals[low], floor)[..., None, :]) @ np.swapaxes(v, -1, -2)
    return out
