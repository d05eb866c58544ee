"""The offline evaluation protocols of the predictors (paper 000's, on any trajectory file).

For each trajectory (the project's CSV form, `pp_common.trajectory_io`) the reference is
the trajectory's own samples interpolated at the strike plane x = strike_x after its bounce
(:func:`find_reference`: the first crossing of the plane, moving toward the robot, after
the lowest local minimum of z near the table on the robot's half). The input is chosen by
one of two protocols (:func:`select_observations`):

- observations K (default 10): the first K observations from the trajectory's start; a
  flight with fewer than K observations before its bounce is skipped;
- lead time S: every observation stamped at or before t_strike - S, where t_strike is the
  reference's strike time (what a robot that commits S seconds before the hit can know); a
  flight with fewer than max(3, the predictor's ``min_observations``) of them is skipped.

Error = distance in the strike plane between the predicted and the reference crossing
(paper 000, Equation 33: sqrt(dy^2 + dz^2)); success = error within the 75 mm
paddle-diameter circle (radius 37.5 mm). A failed prediction (no prediction, no strike
point, or an exception from the predictor) is an error of infinity: it counts in the
median, p95, max, share over 0.5 m and success figures (and in ``failed_predictions``);
mean and SD are over the successful predictions only. Skipped flights (no reference, too
few observations) are counted and not scored. The strike-point covariance, where a
predictor gives one, is scored by the share of predictions whose reference lies inside
its 95 % y-z ellipse (:func:`covariance_coverage`). Bounce-point error (x, y) against the
trajectory's bounce sample and the prediction latency are reported too: of a fresh call
on the flight's observations (``p50/p99_latency_ms``) and of a call at one new observation
after a call on all but it (``p50/p99_step_latency_ms``: what the predictor node pays per
state, where a filter reuses what it consumed). Stamps are passed
to the predictors as recorded: duplicate stamps are the predictors' to handle (a
predictor that raises on them fails those flights), and :func:`duplicate_stamps` lets a
caller report them.
"""

import math
import time
from collections import Counter
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from pp_physics.geometry import NET_X
from pp_common.trajectory_io import ObservedTrajectory
from pp_predict.base import Prediction, Predictor
from pp_predict.bounces import find_recorded_bounce

SUCCESS_RADIUS = 0.0375     #: [m] half of paper 000's 75 mm paddle circle
CATASTROPHIC_ERROR = 0.5    #: [m] an error past this is a miss by far (``share_over_500mm``)
#: [m] samples this far behind the robot's end line (x = 0) still count as the robot's half
#: of a recorded flight: a bounce at the end line may be observed a little behind it
ROBOT_HALF_X_MIN = -0.5
DEFAULT_OBSERVATIONS = 10
MIN_OBSERVATIONS = 3        #: fewest observations any protocol gives a predictor
#: chi-square quantile of 2 degrees of freedom at 95 %: -2 ln(0.05)
CHI2_2D_95 = -2.0 * math.log(0.05)
#: [s] rounding tolerance of the lead-time cut (stamps written with 7 decimals)
LEAD_TIME_TOLERANCE = 1e-9


@dataclass
class Reference:
    """What a trajectory's own samples say happened."""

    bounce_index: int
    bounce_t: float
    bounce_point: np.ndarray
    strike_t: float
    strike_point: np.ndarray


def find_reference(traj: ObservedTrajectory, strike_x: float,
                   net_x: float = NET_X) -> Optional[Reference]:
    """The bounce and strike-plane crossing of an observed trajectory, or None.

    The bounce: :func:`pp_predict.bounces.find_recorded_bounce` on the robot's half
    (``ROBOT_HALF_X_MIN`` <= x < ``net_x``, at least 3 samples there); the strike: the
    first crossing of x = ``strike_x`` after it moving toward -x, interpolated linearly.
    """
    t, p = traj.t, traj.p
    if np.count_nonzero((p[:, 0] >= ROBOT_HALF_X_MIN) & (p[:, 0] < net_x)) < 3:
        return None
    b = find_recorded_bounce(p, ROBOT_HALF_X_MIN, net_x)
    if b is None:
        return None
    bounce_t, bounce_point = float(t[b]), p[b].copy()
    # the strike plane: first crossing of x = strike_x after the bounce, moving toward -x
    for i in range(b, len(t) - 1):
        x0, x1 = p[i, 0], p[i + 1, 0]
        if x0 >= strike_x > x1:
            a = (x0 - strike_x) / (x0 - x1)
            return Reference(b, bounce_t, bounce_point, float(t[i] + a * (t[i + 1] - t[i])),
                             p[i] + a * (p[i + 1] - p[i]))
    return None


def usable_reference(traj: ObservedTrajectory, strike_x: float, observations: int
                     ) -> Tuple[Optional[Reference], str]:
    """(reference, '') of a flight the observation-count protocol scores, else (None, why).

    Skipped: ``'no_reference'`` (:func:`find_reference` finds none) or
    ``'too_few_observations'`` (fewer than ``observations`` samples before the bounce).
    The ANN training set selects its flights by the same rule.
    """
    ref = find_reference(traj, strike_x)
    if ref is None:
        return None, 'no_reference'
    if ref.bounce_index < observations:
        return None, 'too_few_observations'
    return ref, ''


def check_protocol(observations: Optional[int] = None, lead_time: Optional[float] = None
                   ) -> Tuple[Optional[int], Optional[float]]:
    """(observations, lead_time) of one protocol; ValueError names a bad or double choice.

    Neither given: the observation-count protocol with ``DEFAULT_OBSERVATIONS``.
    """
    if observations is not None and lead_time is not None:
        raise ValueError('--observations and --lead-time are mutually exclusive: choose '
                         'one protocol')
    if lead_time is not None:
        try:
            lead_time = float(lead_time)
        except (TypeError, ValueError) as exc:
            raise ValueError(f'--lead-time must be a number [s], got {lead_time!r}') from exc
        if not (math.isfinite(lead_time) and lead_time > 0.0):
            raise ValueError(f'--lead-time must be > 0 s and finite, got {lead_time!r}')
        return None, lead_time
    if observations is None:
        observations = DEFAULT_OBSERVATIONS
    if isinstance(observations, bool) or int(observations) != observations:
        raise ValueError(f'--observations must be an integer, got {observations!r}')
    if observations < MIN_OBSERVATIONS:
        raise ValueError(f'--observations must be >= {MIN_OBSERVATIONS}, got {observations}')
    return int(observations), None


def select_observations(traj: ObservedTrajectory, ref: Reference,
                        observations: Optional[int] = None,
                        lead_time: Optional[float] = None,
                        min_observations: int = MIN_OBSERVATIONS) -> Tuple[int, str]:
    """(number of leading samples used, '') under one protocol, else (0, why skipped).

    Observations K: the first K (skipped, ``'too_few_observations'``, when fewer than K
    lie before the bounce). Lead time S: the samples with t <= ref.strike_t - S (skipped
    when fewer than max(3, ``min_observations``)).
    """
    observations, lead_time = check_protocol(observations, lead_time)
    if lead_time is None:
        if ref.bounce_index < observations:
            return 0, 'too_few_observations'
        return observations, ''
    cut = ref.strike_t - lead_time + LEAD_TIME_TOLERANCE
    k = int(np.searchsorted(traj.t, cut, side='right'))
    if k < max(MIN_OBSERVATIONS, min_observations):
        return 0, 'too_few_observations'
    return k, ''


def duplicate_stamps(traj: ObservedTrajectory) -> np.ndarray:
    """Indices i of the samples whose stamp does not exceed the previous one's."""
    return np.nonzero(np.diff(traj.t) <= 0.0)[0] + 1


def inside_ellipse_95(covariance: np.ndarray, residual_yz: np.ndarray) -> Optional[bool]:
    """Whether a y-z residual [m] lies inside the 95 % ellipse of a strike covariance.

    ``covariance``: (3, 3) x-y-z [m^2] (its y-z block is used) or (2, 2) y-z. None when it
    is unknown (None or all zeros, the messages' sentinel). A covariance that is not finite
    or not positive definite claims a certainty it cannot have: False (outside).
    """
    if covariance is None:
        return None
    c = np.asarray(covariance, dtype=float)
    c = c[1:3, 1:3] if c.shape == (3, 3) else c
    if c.shape != (2, 2):
        raise ValueError(f'strike covariance must be (3, 3) or (2, 2), got {c.shape}')
    return inside_quantile(c, residual_yz, CHI2_2D_95)


def inside_quantile(c: np.ndarray, residual, chi2: float) -> Optional[bool]:
    """Whether ``residual`` lies inside the ellipsoid of covariance ``c`` whose squared
    Mahalanobis radius is ``chi2``: None for an all-zero (unknown) ``c``, False for one
    that is not finite or not positive definite."""
    if not np.any(c):
        return None
    if not np.all(np.isfinite(c)):
        return False
    try:
        chol = np.linalg.cholesky(0.5 * (c + c.T))
    except np.linalg.LinAlgError:
        return False
    z = np.linalg.solve(chol, np.asarray(residual, dtype=float))
    return bool(z @ z <= chi2)


def covariance_coverage(inside: Sequence[Optional[bool]]) -> Optional[float]:
    """Share of True among the known verdicts of :func:`inside_ellipse_95`; None if none."""
    known = [v for v in inside if v is not None]
    return float(np.mean(known)) if known else None


def error_percentile(errors: Sequence[float], q: float) -> float:
    """Percentile q of errors that may be infinite (linear interpolation, as numpy's).

    A percentile that interpolates toward an infinite error is infinite; nan when empty.
    """
    s = np.sort(np.asarray(errors, dtype=float))
    if len(s) == 0:
        return math.nan
    pos = q / 100.0 * (len(s) - 1)
    lo, hi = int(math.floor(pos)), int(math.ceil(pos))
    frac = pos - lo
    if frac == 0.0 or s[lo] == s[hi]:
        return float(s[lo])
    if not math.isfinite(s[hi]):
        return math.inf
    return float(s[lo] + frac * (s[hi] - s[lo]))


def error_figures(errors: Sequence[float]) -> Dict[str, float]:
    """The figures of errors [m] that may be infinite (failed predictions): mean and SD
    over the finite ones, median, p95 and max over all [mm], the share over
    ``CATASTROPHIC_ERROR`` and the share within ``SUCCESS_RADIUS`` (nan when empty)."""
    e = np.asarray(errors, dtype=float)
    finite = e[np.isfinite(e)]
    n = len(e)
    return {
        'mean_error_mm': float(finite.mean() * 1e3) if len(finite) else math.nan,
        'sd_error_mm': float(finite.std() * 1e3) if len(finite) else math.nan,
        'median_error_mm': error_percentile(e, 50) * 1e3,
        'p95_error_mm': error_percentile(e, 95) * 1e3,
        'max_error_mm': float(e.max() * 1e3) if n else math.nan,
        'share_over_500mm': float(np.mean(e > CATASTROPHIC_ERROR)) if n else math.nan,
        'success_rate': float(np.mean(e <= SUCCESS_RADIUS)) if n else math.nan,
    }


def mean_or_nan(values: Sequence[float], scale: float = 1.0) -> float:
    """The mean of `values` times `scale`; nan when there are none."""
    return float(np.mean(values) * scale) if len(values) else math.nan


def percentile_or_nan(values: Sequence[float], q: float) -> float:
    """Percentile `q` of `values`; nan when there are none."""
    return float(np.percentile(values, q)) if len(values) else math.nan


def outcome_figures(predictor: Predictor, errors: Sequence[float], skipped: Counter,
                    failures: Counter, messages: Counter,
                    inside: Sequence[Optional[bool]]) -> Dict[str, object]:
    """The keys each evaluation's result starts with: the predictor, the balls scored,
    skipped and failed (by kind, with the commonest messages), the error figures (a
    failure at an infinite error) and the covariance coverage of the known verdicts."""
    return {
        'predictor': predictor.name,
        'n': len(errors),
        'skipped': sum(skipped.values()),
        'skipped_detail': skipped,
        'failed_predictions': sum(failures.values()),
        'failure_detail': failures,
        'failure_messages': dict(messages.most_common(5)),
        **error_figures(errors),
        'covariance_coverage_95': covariance_coverage(inside),
        'covariance_n': sum(v is not None for v in inside),
    }


def latency_figures(latencies: Sequence[float],
                    step_latencies: Sequence[float]) -> Dict[str, float]:
    """p50 and p99 [ms] of the whole-flight calls and of the one-step calls [s]."""
    lat, step = np.asarray(latencies) * 1e3, np.asarray(step_latencies) * 1e3
    return {
        'p50_latency_ms': percentile_or_nan(lat, 50),
        'p99_latency_ms': percentile_or_nan(lat, 99),
        'p50_step_latency_ms': percentile_or_nan(step, 50),
        'p99_step_latency_ms': percentile_or_nan(step, 99),
    }


def timed_prediction(predictor: Predictor, t_in, p_in, strike_x: float,
                     finish: Optional[Callable[[Prediction], Prediction]] = None
                     ) -> Tuple[Optional[Prediction], float, str, str]:
    """(prediction or None, latency [s], failure kind or '', exception message or '') of a
    fresh call; ``finish`` (e.g. a hit choice, pp_predict.hit.HitChooser.apply) is applied
    to the prediction inside the timed call. Failure kinds: 'exception', 'no_prediction',
    'no_strike'."""
    predictor.reset()
    t0 = time.perf_counter()
    try:
        pred = predictor.predict(t_in, p_in, strike_x)
        if pred is not None and finish is not None:
            pred = finish(pred)
    except Exception as exc:    # any exception is a failed prediction, counted
        return None, time.perf_counter() - t0, 'exception', f'{type(exc).__name__}: {exc}'
    latency = time.perf_counter() - t0
    if pred is None:
        return None, latency, 'no_prediction', ''
    if pred.strike is None:
        return pred, latency, 'no_strike', ''
    return pred, latency, '', ''


def step_latency_of(predictor: Predictor, t_in, p_in, strike_x: float,
                    finish: Optional[Callable[[Prediction], Prediction]] = None
                    ) -> Optional[float]:
    """Latency [s] of the call (and ``finish``) at one new observation after a call on all
    but it (what the predictor node pays per state: a filter reuses what it consumed), or
    None if either call fails."""
    predictor.reset()
    try:
        predictor.predict(t_in[:-1], p_in[:-1], strike_x)
        t0 = time.perf_counter()
        pred = predictor.predict(t_in, p_in, strike_x)
        if pred is not None and finish is not None:
            finish(pred)
    except Exception:           # the fresh call's failure is what is counted
        return None
    return time.perf_counter() - t0


def evaluate(predictor: Predictor, trajectories: Sequence[ObservedTrajectory],
             observations: Optional[int] = None, strike_x: float = 0.4,
             lead_time: Optional[float] = None, step_latency: bool = False
             ) -> Dict[str, object]:
    """Score `predictor` on `trajectories` with one protocol above; returns the figures.

    ``step_latency``: also time the call at the last observation after one on all but it
    (two more calls per flight; the figures are NaN without).

    Figures are floats in mm, ms and shares; an infinite figure is ``math.inf``, an
    undefined one ``math.nan`` (``covariance_coverage_95``: None without any covariance).
    """
    observations, lead_time = check_protocol(observations, lead_time)
    min_obs = max(MIN_OBSERVATIONS, int(getattr(predictor, 'min_observations', 0)))
    errors: List[float] = []
    bounce_errors: List[float] = []
    latencies: List[float] = []
    step_latencies: List[float] = []
    time_errors: List[float] = []
    used: List[int] = []
    inside: List[Optional[bool]] = []
    skipped = {'no_reference': 0, 'too_few_observations': 0}
    failures = {'no_prediction': 0, 'no_strike': 0, 'exception': 0}
    messages: Counter = Counter()
    for traj in trajectories:
        ref = find_reference(traj, strike_x)
        if ref is None:
            skipped['no_reference'] += 1
            continue
        k, why = select_observations(traj, ref, observations, lead_time, min_obs)
        if not k:
            skipped[why] += 1
            continue
        used.append(k)
        pred, latency, failure, message = timed_prediction(predictor, traj.t[:k],
                                                           traj.p[:k], strike_x)
        latencies.append(latency)
        if step_latency and k - 1 >= min_obs:
            step = step_latency_of(predictor, traj.t[:k], traj.p[:k], strike_x)
            if step is not None:
                step_latencies.append(step)
        if failure:
            # counted as a failure at the worst error, never silently dropped
            failures[failure] += 1
            if message:
                messages[message[:200]] += 1
            errors.append(math.inf)
            continue
        d = pred.strike.point - ref.strike_point
        errors.append(float(math.hypot(d[1], d[2])))
        time_errors.append(float(pred.strike.t - ref.strike_t))
        inside.append(inside_ellipse_95(pred.strike_covariance, d[1:3]))
        if pred.bounce is not None:
            bounce_errors.append(float(np.linalg.norm(pred.bounce.point[:2]
                                                      - ref.bounce_point[:2])))
    return {
        **outcome_figures(predictor, errors, skipped, failures, messages, inside),
        'bounce_error_mm': mean_or_nan(bounce_errors, 1e3),
        'strike_time_error_ms': mean_or_nan(np.abs(time_errors), 1e3),
        **latency_figures(latencies, step_latencies),
        'protocol': 'lead_time' if lead_time is not None else 'observations',
        'observations': observations,
        'lead_time_s': lead_time,
        'mean_observations_used': mean_or_nan(used),
        'strike_x': strike_x,
    }
