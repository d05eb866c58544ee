"""``physics/ekf``: the project's predictor, the EKF of :mod:`pp_predict.filters`.

The filter (spin prior, drag estimated from its prior, full model, spin-aware bounce) runs
through the observations, incrementally over a growing flight; its state is rolled out with
the full model at the estimated drag (:mod:`pp_predict.physics.rollout`) and its covariance
carried to the strike plane. The only predictor that estimates the spin, it also gives the
spin at the strike (``Prediction.strike_spin``) and its covariance block.

Measurement noise: :meth:`EkfPredictor.predict` uses the configured default
(``EkfConfig.noise_along`` / ``noise_across``, anisotropic about the flight direction) for
every observation; :meth:`EkfPredictor.predict_with_covariance` takes each observation's
own position covariance where it is known (the node passes the fused states'
``position_covariance``), floored at ``EkfConfig.min_noise``, and the default where it is
not. Observations merged for a duplicate stamp get the mean of their known covariances
(the same frame reported twice: its noise, not less).
"""

from bisect import bisect_left
from dataclasses import dataclass, field
from typing import List, Optional, Tuple

import numpy as np

from pp_predict.base import (check_observations, check_strike_x, FlightEvent, Prediction,
                             Predictor)
from pp_predict.filters import (BallEkf, EkfConfig, physical_rebound, rebound_jacobian,
                                TableState, transition_matrix)
from pp_predict.measurement import covariance_problems
from pp_predict.physics.base import bound_spin
from pp_predict.physics.rollout import (prediction_from_rollout, Rollout, rollout,
                                        RolloutConfig, standard_step)


#: physical limits of the estimated drag coefficient C_D (a smooth 40 mm ball: 0.3-0.6 over
#: the Reynolds numbers and spin ratios of play; real flights fitted at 0.29-0.54)
DRAG_LIMITS = (0.2, 0.7)


@dataclass(frozen=True)
class EkfPredictorConfig:
    """The project's EKF predictor: filter settings, forward integration, covariance."""

    filter: EkfConfig = field(default_factory=EkfConfig)
    rollout: RolloutConfig = field(default_factory=RolloutConfig)
    covariance: bool = True             #: propagate the filter covariance to the strike
    covariance_every: int = 8           #: rollout steps per covariance step


class EkfPredictor(Predictor):
    """``physics/ekf``: the EKF, then the full model with a spin-aware bounce.

    Keeps the filter of the current flight between calls: a call with the same
    observations (and covariances) plus new ones only filters the new ones (the consumed
    prefix is compared exactly; anything else restarts the filter), so the result equals a
    fresh call's.
    """

    name = 'physics/ekf'
    min_observations = 3
    recursive = True

    def __init__(self, config: EkfPredictorConfig = EkfPredictorConfig()):
        self.config = config
        self._filter = BallEkf(config.filter)
        self._step = standard_step(config.filter.ball)
        self._t = np.zeros(0)
        self._p = np.zeros((0, 3))
        self._cov = np.zeros((0, 3, 3))

    def reset(self) -> None:
        """Forget the flight."""
        self._filter.reset()
        self._t = np.zeros(0)
        self._p = np.zeros((0, 3))
        self._cov = np.zeros((0, 3, 3))

    def _rebound(self, s: TableState) -> TableState:
        f = self.config.filter
        return physical_rebound(s, f.ball, f.table)

    def filter_state(self, t: np.ndarray, p: np.ndarray,
                     covariances: Optional[np.ndarray] = None) -> BallEkf:
        """The filter after all of ``t``, ``p`` (reusing the consumed prefix), with the
        observations' ``covariances`` (see :meth:`predict_with_covariance`)."""
        t_in = t
        t, p = check_observations(t, p, self.min_observations)
        cov = observation_covariances(covariances, t_in, len(t))
        n = self._filter.n
        if n and (len(t) < n or not (np.array_equal(t[:n], self._t[:n])
                                     and np.array_equal(p[:n], self._p[:n])
                                     and np.array_equal(cov[:n], self._cov[:n],
                                                        equal_nan=True))):
            self.reset()
            n = 0
        known = ~np.isnan(cov[n:, 0, 0])
        noise = cov[n:].copy()
        if known.any():
            noise[known] = self._filter.measurement_noise(noise[known])
        for k in range(n, len(t)):
            self._filter.add(float(t[k]), p[k], noise[k - n] if known[k - n] else None)
        self._t, self._p, self._cov = t.copy(), p.copy(), cov
        if not np.all(np.isfinite(self._filter.x)):
            self.reset()
            raise ValueError('observations: the filter diverged on these observations')
        return self._filter

    def predict(self, t: np.ndarray, p: np.ndarray, strike_x: float = 0.4) -> Prediction:
        """Predict from observations ``t`` (K,) [s], ``p`` (K, 3) [m] with the configured
        observation noise; see the class doc."""
        return self.predict_with_covariance(t, p, None, strike_x)

    def predict_with_covariance(self, t: np.ndarray, p: np.ndarray,
                                covariances: Optional[np.ndarray],
                                strike_x: float = 0.4) -> Prediction:
        """Predict from observations ``t`` (K,) [s], ``p`` (K, 3) [m] and their position
        ``covariances`` (K, 3, 3) [m^2]: an all-NaN block (or None in a sequence) where
        unknown, the configured noise used there; None: unknown for all (= :meth:`predict`).

        A known covariance that is not finite, symmetric and positive semi-definite raises
        ValueError naming its index and the problem.
        """
        sx = check_strike_x(strike_x)
        ekf = self.filter_state(t, p, covariances)
        c = self.config
        f = c.filter
        bounce = None
        for b in ekf.bounces:
            if 0.0 <= b.before[0] < f.table.net_x:
                bounce = FlightEvent(b.t, np.array(b.before[0:3]), np.array(b.before[3:6]))
                break
        x = ekf.x.copy()
        x[6:9] = bound_spin(x[6:9])         # the filter's spin within physical limits
        if f.drag_sd > 0.0:                 # the estimated drag within physical limits
            x[9] = min(max(x[9], DRAG_LIMITS[0] * f.k_d_per_c_d),
                       DRAG_LIMITS[1] * f.k_d_per_c_d)
        state = tuple(x[0:9].tolist())
        k_d = float(x[9])
        step = self._step if f.drag_sd == 0.0 else standard_step(f.ball, k_d)
        ro = rollout(state, ekf.t, ekf.t, sx, step, self._rebound, f.table,
                     f.ball.radius, c.rollout, bounce is not None, self.end_x)
        pred = prediction_from_rollout(self.name, ekf.t, ekf.n, ro, bounce)
        pred.spin_at = lambda t_s: spin_at(ro, step, t_s)
        if c.covariance:
            carrier = CovarianceCarrier(ekf.P, ekf.t, tuple(ekf.x.tolist()), ro, k_d, f,
                                        c.covariance_every)
            pred.covariance_at = lambda t_s: carrier.at(t_s)[0:3, 0:3].copy()
        if ro.strike is not None:
            pred.strike_spin = strike_spin(ro, step)
            if c.covariance:
                pred.strike_covariance, pred.strike_spin_covariance = \
                    strike_covariance(carrier, ro)
        return pred


def strike_covariance(carrier: 'CovarianceCarrier', ro: Rollout
                      ) -> Tuple[np.ndarray, np.ndarray]:
    """The filter covariance carried to the rollout's strike: (position block projected on
    the strike plane [m^2], spin block [rad^2/s^2])."""
    cov = carrier.at(ro.strike.t)
    v = ro.strike.velocity
    j = np.eye(3)
    if abs(v[0]) > 1e-6:
        j[:, 0] -= v / v[0]          # slide each perturbed point along v to the plane
    return j @ cov[0:3, 0:3] @ j.T, cov[6:9, 6:9].copy()


class CovarianceCarrier:
    """The filter covariance ``P`` of state ``x_ekf`` at ``t_ekf`` carried along a rollout
    (at its drag ``k_d`` [1/m], through its table contacts) to any later time.

    The knots are every ``every``-th rollout sample, and each contact (before, after).
    The covariance at each knot is kept once computed, so that the prediction's several
    questions (the hit's, the strike plane's) share the propagation up to the earlier of
    their times; each answer equals a fresh carry from ``t_ekf``.
    """

    def __init__(self, P: np.ndarray, t_ekf: float, x_ekf: Tuple[float, ...], ro: Rollout,
                 k_d: float, config: EkfConfig, every: int = 8):
        self.k_d, self.config = k_d, config
        every = max(1, every)
        contact_times = {ct for ct, _, _ in ro.contacts}
        knots: List[Tuple[float, TableState, Optional[TableState]]] = [
            (tk, sk, None) for k, (tk, sk) in enumerate(zip(ro.times, ro.states))
            if k % every == 0 and tk not in contact_times]
        knots += [(ct, before, after) for ct, before, after in ro.contacts if t_ekf <= ct]
        knots.sort(key=lambda x: x[0])
        self.knots = knots
        self.times = [k[0] for k in knots]
        #: (time, state, covariance) after the first i knots, for i = 0, 1, ...
        self.done: List[Tuple[float, TableState, np.ndarray]] = [(t_ekf, x_ekf, P.copy())]

    def _carry(self, cov: np.ndarray, s: TableState, h: float) -> np.ndarray:
        if h <= 0.0:
            return cov
        fm = transition_matrix(np.array(s[3:6]), np.array(s[6:9]), h, self.config.ball,
                               self.k_d)
        return fm @ cov @ fm.T

    def at(self, t_s: float) -> np.ndarray:
        """The full state covariance at ``t_s`` [s] (a new array)."""
        f = self.config
        need = bisect_left(self.times, t_s)        # the knots before t_s
        while len(self.done) <= need:
            t_prev, s_prev, cov = self.done[-1]
            tk, sk, after = self.knots[len(self.done) - 1]
            cov = self._carry(cov, s_prev, tk - t_prev)
            if after is not None:
                _, g, qb = rebound_jacobian(sk, f.ball, f.table, f.restitution_sd,
                                            f.friction_sd)
                self.done.append((tk, after, g @ cov @ g.T + qb))
            else:
                self.done.append((tk, sk, cov))
        t_prev, s_prev, cov = self.done[need]
        return self._carry(cov, s_prev, t_s - t_prev).copy()


def spin_at(ro: Rollout, step, t_s: float) -> np.ndarray:
    """The spin of a rollout's state at ``t_s`` [rad/s] (see :func:`strike_spin`)."""
    t_k, s_k = ro.times[0], ro.states[0]
    for tk, sk in zip(ro.times, ro.states):
        if tk > t_s:
            break
        t_k, s_k = tk, sk
    h = t_s - t_k
    return np.array((step(s_k, h) if h > 0.0 else s_k)[6:9], dtype=float)


def strike_spin(ro: Rollout, step) -> np.ndarray:
    """The spin of a rollout's state at its strike [rad/s]: the last state at or before
    the strike time (after a contact there, the state just after it), stepped to it."""
    return spin_at(ro, step, ro.strike.t)


def observation_covariances(covariances, t_in, k: int) -> np.ndarray:
    """(k, 3, 3) [m^2] covariances of the checked observations, NaN blocks where unknown.

    ``covariances``: None, or one (3, 3) block (or None) per input observation ``t_in`` (as
    given, before duplicate stamps are merged: the k merged observations get the mean of
    their known blocks). ValueError names the first bad block.
    """
    if covariances is None:
        return np.full((k, 3, 3), np.nan)
    if not isinstance(covariances, np.ndarray):
        covariances = [np.full((3, 3), np.nan) if c is None else c for c in covariances]
    c = np.asarray(covariances, dtype=float)
    t_in = np.asarray(t_in, dtype=float)
    if c.shape != (len(t_in), 3, 3):
        raise ValueError(f'covariances: need one (3, 3) block per observation, '
                         f'({len(t_in)}, 3, 3), got {c.shape}')
    nans = np.isnan(c).sum(axis=(1, 2))
    known = nans == 0
    partial = (nans > 0) & (nans < 9)
    if partial.any():
        raise ValueError(f'covariances: index {int(np.argmax(partial))} is not finite '
                         '(partly NaN; all NaN means unknown)')
    if known.any():
        found = covariance_problems(c[known])
        if found is not None:
            i = int(np.flatnonzero(known)[found[0]])
            raise ValueError(f'covariances: index {i} is {found[1]}')
    if k == len(t_in):
        return c
    # duplicate stamps merged (as pp_predict.observations.clean_observations does)
    keep = np.ones(len(t_in), dtype=bool)
    keep[1:] = t_in[1:] != t_in[:-1]
    starts = np.flatnonzero(keep)
    sums = np.add.reduceat(np.where(known[:, None, None], c, 0.0), starts, axis=0)
    counts = np.add.reduceat(known.astype(float), starts)
    out = np.full((len(starts), 3, 3), np.nan)
    has = counts > 0
    out[has] = sums[has] / counts[has, None, None]
    return out
