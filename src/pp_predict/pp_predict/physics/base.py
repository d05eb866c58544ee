"""The template of the polynomial predictors (papers 000, 002, 003): fit, then roll out.

Each call validates the observations, picks the samples to fit (:func:`fit_window`),
estimates a start state from them (the subclass's :meth:`FitRolloutPredictor.start_state`),
integrates it forward with the subclass's step and rebound functions
(:func:`pp_predict.physics.rollout.rollout`) and reports the rollout as a prediction.

The fit window: when the observations already hold a bounce (a low local minimum of z
rising after it, :func:`pp_predict.bounces.find_live_bounce`) with at least
``min_post_bounce`` samples after it, only those samples are fitted, and a robot-side bounce
is reported as observed; with fewer, the samples before it are fitted. Integration starts at
the centroid time of the fit window, where a fit's position and velocity are best determined.
"""

import math
from typing import Optional, Tuple

import numpy as np

from pp_physics.params import BallParams, TableParams
from pp_predict.base import (check_observations, check_strike_x, FlightEvent, Prediction,
                             Predictor)
from pp_predict.bounces import find_live_bounce
from pp_predict.spin import poly_position_ascending
from pp_predict.physics.rollout import (prediction_from_rollout, ReboundFn, rollout,
                                        RolloutState, StepFn)
from pp_predict.physics.uncertainty import StrikeUncertainty, window_features


def _flight_segment(t: np.ndarray, p: np.ndarray, min_post: int, table: TableParams
                    ) -> Tuple[int, int, Optional[FlightEvent], bool]:
    """(start, stop, observed robot-side bounce or None, bounced) of the part to fit."""
    b = find_live_bounce(p)
    if b is None:
        return 0, len(t), None, False
    if len(t) - (b + 1) >= min_post:
        robot = 0.0 <= p[b, 0] < table.net_x
        bounce = FlightEvent(float(t[b]), p[b].copy()) if robot else None
        return b + 1, len(t), bounce, robot
    return 0, b, None, False


def fit_window(t: np.ndarray, p: np.ndarray, window: Optional[int], min_post: int,
               table: TableParams, least: int
               ) -> Tuple[np.ndarray, np.ndarray, Optional[FlightEvent], bool]:
    """The samples to fit: (t, p, observed robot-side bounce or None, bounced).

    Args:
        t, p: validated observations (K,), (K, 3).
        window: fit at most the last ``window`` samples of the segment (None: all).
        min_post: samples after an observed bounce needed to fit them instead.
        table: geometry (the robot's half is 0 <= x < net_x).
        least: fewest samples the fit needs; fewer raise ValueError.
    """
    i0, i1, bounce, bounced = _flight_segment(t, p, min_post, table)
    if window is not None:
        i0 = max(i0, i1 - window)
    if i1 - i0 < least:
        raise ValueError(f'observations: need at least {least} samples on one side of the '
                         f'observed bounce, got {i1 - i0}')
    return t[i0:i1], p[i0:i1], bounce, bounced


def check_fit_config(config, least_order: int = 2) -> None:
    """ValueError unless ``config.order`` >= ``least_order`` and ``config.window`` (None:
    all observations) >= order + 2; the message names the config class."""
    name = type(config).__name__
    if config.order < least_order:
        raise ValueError(f'{name}.order must be >= {least_order}, got {config.order!r}')
    if config.window is not None and config.window < config.order + 2:
        raise ValueError(f'{name}.window must be >= order + 2, got {config.window!r}')


#: [rad/s] the largest spin a table-tennis ball is given to (about 150 rev/s by the best
#: players' loops; launchers far less): estimates beyond it are scaled down to it
MAX_SPIN = 1000.0
#: the normal restitution a rebound estimate is kept within (a table bounce measures 0.84 ..
#: 0.96, docs/PHYSICS.md; 0.5 and 1.0 bound what any estimate may claim)
RESTITUTION_RANGE = (0.5, 1.0)
#: [m] the least position noise assumed when a fit's residuals are smaller (noise-free input)
MIN_POSITION_SD = 2e-5
#: spins within this many standard errors of zero are mostly shrunk away (:func:`shrink_spin`)
SPIN_SHRINK_SDS = 3.0


def bound_spin(w: np.ndarray, max_spin: float = MAX_SPIN) -> np.ndarray:
    """``w`` [rad/s] scaled down to ``|w| <= max_spin`` (a copy)."""
    w = np.array(w, dtype=float)
    n = float(np.linalg.norm(w))
    if not math.isfinite(n):
        return np.zeros(3)
    return w * (max_spin / n) if n > max_spin else w


def bound_restitution(v_in: np.ndarray, v_out: np.ndarray,
                      limits: Tuple[float, float] = RESTITUTION_RANGE) -> np.ndarray:
    """``v_out`` with its vertical part set so that ``-v_out_z / v_in_z`` lies in
    ``limits`` (a copy; unchanged when the ball does not come down)."""
    v_out = np.array(v_out, dtype=float)
    vz = float(v_in[2])
    if vz < 0.0:
        e = -v_out[2] / vz
        v_out[2] = -vz * min(max(e, limits[0]), limits[1])
    return v_out


def shrink_spin(w: np.ndarray, t: np.ndarray, p: np.ndarray, coef: np.ndarray, tc: float,
                ball: BallParams) -> np.ndarray:
    """``w`` [rad/s] shrunk by what the fit can resolve, then bounded by :data:`MAX_SPIN`.

    A spin shows only through the curvature of the fitted window: the Magnus acceleration
    ``k_m |w| |v|`` competes with the standard error of the fit's acceleration, ``2 SE(c2)``
    from the fit's residual position noise (at least :data:`MIN_POSITION_SD`) and the
    window's times. A 10-sample window (50 ms) resolves only a few hundred rad/s, so its
    spin estimate is mostly noise and would be rolled out into a strike metres away; the
    estimate is scaled by ``|w|^2 / (|w|^2 + sd_w^2)`` (the shrinkage of a noisy
    estimate toward zero spin), which leaves well resolved spins (long windows) alone.
    """
    w = np.asarray(w, dtype=float)
    dt = np.asarray(t, dtype=float) - tc
    order = len(coef) - 1
    speed = float(np.linalg.norm(coef[1])) if order >= 1 else 0.0
    if order < 2 or ball.k_m <= 0.0 or speed <= 0.0 or len(dt) <= order + 1:
        return bound_spin(w)
    vander = np.vander(dt, order + 1, increasing=True)
    resid = np.asarray(p, dtype=float) - poly_position_ascending(coef, dt)
    dof = 3 * (len(dt) - order - 1)
    sd_p = max(math.sqrt(float(np.sum(resid * resid)) / dof), MIN_POSITION_SD)
    try:
        se_c2 = sd_p * math.sqrt(float(np.linalg.inv(vander.T @ vander)[2, 2]))
    except np.linalg.LinAlgError:
        return np.zeros(3)
    sd_w = SPIN_SHRINK_SDS * 2.0 * se_c2 / (ball.k_m * speed)
    w2 = float(w @ w)
    if not math.isfinite(w2):
        return np.zeros(3)
    return bound_spin(w * (w2 / (w2 + sd_w * sd_w)) if w2 > 0.0 else w)


def state_tuple(position: np.ndarray, velocity: np.ndarray, spin: np.ndarray
                ) -> RolloutState:
    """The 9-tuple of a rollout from three (3,) arrays."""
    return tuple(position.tolist()) + tuple(velocity.tolist()) + tuple(spin.tolist())


def bounce_lead(pred: Prediction) -> float:
    """[s] from a prediction's last observation to its bounce (``inf`` without one)."""
    return math.inf if pred.bounce is None else float(pred.bounce.t) - pred.t_ref


class FitRolloutPredictor(Predictor):
    """Fit the observations, estimate a start state, roll it out (see the module doc).

    Subclasses set ``name``, ``min_observations`` and, in ``__init__``, ``config`` (with
    ``window``, ``min_post_bounce``, ``table``, ``ball`` and ``rollout`` fields), ``_step``
    (a :data:`~pp_predict.physics.rollout.StepFn`) and ``_rebound`` (a
    :data:`~pp_predict.physics.rollout.ReboundFn`, or a method), and implement the two
    hooks :meth:`fit_samples` and :meth:`start_state`. With an ``uncertainty`` model
    (:class:`~pp_predict.physics.uncertainty.StrikeUncertainty`, set by the registry from
    the shipped model file) a strike comes with its covariance; without one it is None.
    """

    _step: StepFn
    _rebound: ReboundFn
    uncertainty: Optional[StrikeUncertainty] = None

    def fit_samples(self) -> int:
        """Fewest samples the fit of :meth:`start_state` needs."""
        raise NotImplementedError

    def start_state(self, t: np.ndarray, p: np.ndarray) -> Tuple[float, RolloutState]:
        """(time [s], state) to integrate from, estimated from the fit window ``t``, ``p``."""
        raise NotImplementedError

    def predict(self, t: np.ndarray, p: np.ndarray, strike_x: float = 0.4) -> Prediction:
        """Predict from observations ``t`` (K,) [s], ``p`` (K, 3) [m]; see the module doc."""
        t, p = check_observations(t, p, self.min_observations)
        sx = check_strike_x(strike_x)
        c = self.config
        ts, ps, bounce, bounced = self.window(t, p)
        t0, state = self.start_state(ts, ps)
        ro = rollout(state, t0, float(t[-1]), sx, self._step, self._rebound, c.table,
                     c.ball.radius, c.rollout, bounced, self.end_x)
        pred = prediction_from_rollout(self.name, t[-1], len(ts), ro, bounce)
        if self.uncertainty is not None:
            features, lead, model = window_features(ts, ps, bounced), bounce_lead(pred), \
                self.uncertainty
            if pred.strike is not None:
                pred.strike_covariance = model.covariance(features, pred.strike.t, lead)
            pred.covariance_at = lambda t_s: model.point_covariance(features, t_s, lead)
        return pred

    def window(self, t: np.ndarray, p: np.ndarray
               ) -> Tuple[np.ndarray, np.ndarray, Optional[FlightEvent], bool]:
        """The fit window of checked observations (:func:`fit_window` with the config)."""
        c = self.config
        return fit_window(t, p, c.window, c.min_post_bounce, c.table, self.fit_samples())
