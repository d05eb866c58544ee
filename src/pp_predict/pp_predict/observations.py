"""The one input check of every predictor: observations as recorded, made safe to use.

Real tracking runs at its own frame rate (178-180 Hz for the MPI recordings, 169 Hz for the
project's simulated rig), drops frames, leaves gaps and repeats stamps. Every predictor's
entry point (:func:`pp_predict.base.check_observations`) passes its input through
:func:`clean_observations`:

* shapes: ``t`` (K,), ``p`` (K, 3); NaN or Inf in either is rejected naming the first bad
  index;
* exact duplicate stamps (the same frame reported twice) are merged into one observation at
  the mean position and counted (``merged``);
* stamps that still do not increase after merging (out of order) are rejected with a
  ValueError naming the index and both stamps (the input must come in time order);
* the actual frame rate (``rate_hz``, from the median step) and the largest gap
  (``max_gap``) are reported, with ``gaps``: the steps longer than ``gap_limit``.

A predictor that assumes a fixed frame rate (the ANN predictors, trained on 169 Hz input
without time stamps or with the stamps of that rate) resamples to its rate with
:func:`resample` and refuses (:class:`Refusal`) a gap it cannot bridge.
"""

import math
from dataclasses import dataclass

import numpy as np

#: [s] a step longer than this is a gap (about 4 frames at 180 Hz; the MPI set's largest
#: step is 22 ms)
GAP_LIMIT = 0.025


class Refusal(ValueError):
    """A predictor declines these observations (a ValueError; the message says why)."""


@dataclass
class Observations:
    """Checked observations and what the check found (rate and gaps computed on demand)."""

    t: np.ndarray           #: (K,) [s] strictly increasing
    p: np.ndarray           #: (K, 3) [m]
    merged: int = 0         #: input observations merged into another with the same stamp
    gap_limit: float = GAP_LIMIT    #: [s] a longer step counts as a gap

    @property
    def rate_hz(self) -> float:
        """1 / median step [Hz] (nan with one observation)."""
        return float(1.0 / np.median(np.diff(self.t))) if len(self.t) > 1 else math.nan

    @property
    def max_gap(self) -> float:
        """[s] the largest step (0 with one observation)."""
        return float(np.max(np.diff(self.t))) if len(self.t) > 1 else 0.0

    @property
    def gaps(self) -> int:
        """Steps longer than ``gap_limit``."""
        return int(np.count_nonzero(np.diff(self.t) > self.gap_limit))


def clean_observations(t, p, min_observations: int = 1,
                       gap_limit: float = GAP_LIMIT) -> Observations:
    """Checked :class:`Observations` of ``t`` (K,), ``p`` (K, 3); ValueError names the
    problem (shape, too few, a non-finite value, a stamp out of order)."""
    t = np.asarray(t, dtype=float)
    p = np.asarray(p, dtype=float)
    if t.ndim != 1 or p.shape != (len(t), 3):
        raise ValueError(f'observations: t must be (K,) and p (K, 3), got {t.shape} and '
                         f'{p.shape}')
    if not (np.isfinite(t).all() and np.isfinite(p).all()):
        bad = ~np.isfinite(t) | ~np.all(np.isfinite(p), axis=1)
        i = int(np.argmax(bad))
        raise ValueError(f'observations: index {i} is not finite (t = {float(t[i])!r}, '
                         f'p = {p[i].tolist()})')
    merged = 0
    if len(t) > 1 and (t[1:] == t[:-1]).any():
        keep = np.ones(len(t), dtype=bool)
        keep[1:] = t[1:] != t[:-1]
        starts = np.flatnonzero(keep)
        counts = np.diff(np.append(starts, len(t)))
        p = np.add.reduceat(p, starts, axis=0) / counts[:, None]
        t = t[starts]
        merged = int(len(keep) - len(starts))
    if len(t) < min_observations:
        extra = f' after merging {merged} duplicate stamps' if merged else ''
        raise ValueError(f'observations: need at least {min_observations}, got {len(t)}'
                         f'{extra}')
    dt = t[1:] - t[:-1]
    if (dt <= 0.0).any():
        i = int(np.argmax(dt <= 0.0)) + 1
        raise ValueError(f'observations: stamps must increase; index {i} has '
                         f't = {float(t[i])!r} after t = {float(t[i - 1])!r} (index {i - 1})')
    return Observations(t, p, merged, gap_limit)


def _inverse3(m: np.ndarray) -> np.ndarray:
    """Inverse of a 3 x 3 matrix by its adjugate (numpy's solvers cost more at this size)."""
    (a, b, c), (d, e, f), (g, h, i) = m.tolist()
    adj = np.array([[e * i - f * h, c * h - b * i, b * f - c * e],
                    [f * g - d * i, a * i - c * g, c * d - a * f],
                    [d * h - e * g, b * g - a * h, a * e - b * d]])
    return adj / (a * adj[0, 0] + b * adj[1, 0] + c * adj[2, 0])


def resample(obs: Observations, rate_hz: float, k: int, max_gap: float = 0.05,
             max_extrapolation: float = 2.5) -> np.ndarray:
    """(k, 3) positions at ``t0 + i / rate_hz``, i = 0..k-1, from ``obs``.

    Inside the observed span the positions are interpolated linearly (over a gap up to
    ``max_gap`` [s]); grid times after the last observation, at most ``max_extrapolation``
    frames of ``rate_hz``, come from a quadratic fit of the last observations (along the
    last step with fewer than 4). Raises
    :class:`Refusal` for a wider gap in the grid's span or a grid reaching further.
    """
    t, p = obs.t, obs.p
    grid = t[0] + np.arange(k) / rate_hz
    reach = grid[-1] - t[-1]
    if reach > max_extrapolation / rate_hz + 1e-9:
        need = int(math.ceil(reach * obs.rate_hz)) if math.isfinite(obs.rate_hz) else k
        raise Refusal(f'observations: {len(t)} observations at {obs.rate_hz:.1f} Hz span '
                      f'{t[-1] - t[0]:.4f} s, the model reads {k} at {rate_hz:.1f} Hz '
                      f'({grid[-1] - t[0]:.4f} s); about {need} more needed')
    steps = np.diff(t)
    wide = (steps > max_gap) & (t[:-1] < grid[-1])     # gaps the grid's span covers
    if np.any(wide):
        i = int(np.argmax(wide)) + 1
        raise Refusal(f'observations: a gap of {steps[i - 1]:.4f} s before index {i} '
                      f'(t = {float(t[i])!r}) is longer than {max_gap} s')
    # linear between the neighbouring observations
    i = np.clip(np.searchsorted(t, grid), 1, len(t) - 1)
    w = (grid - t[i - 1]) / (t[i] - t[i - 1])
    out = p[i - 1] + w[:, None] * (p[i] - p[i - 1])
    late = grid > t[-1]
    if late.any() and len(t) >= 4:
        # past the last observation: a quadratic fit of the last (up to 6) observations
        s = t[-6:] - t[-1]
        a = np.stack([np.ones_like(s), s, s * s])
        coef = _inverse3(a @ a.T) @ (a @ p[-6:])
        g = grid[late] - t[-1]
        out[late] = coef[0] + g[:, None] * coef[1] + (g * g)[:, None] * coef[2]
    return out
