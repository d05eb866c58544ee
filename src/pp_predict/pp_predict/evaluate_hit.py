"""The hit-volume protocol of the predictors: each prediction's hit, chosen in the hit
volume by a policy (:class:`pp_predict.hit.HitChooser`), scored against the recorded
flight (the plane protocol, :mod:`pp_predict.evaluate`, is unchanged beside it).

The reference of a trajectory is its own samples under the same policy
(:func:`reference_hit`): :func:`pp_physics.hit.choose_hit` on the recorded samples after
the recorded bounce on the robot's half (:func:`pp_predict.bounces.find_recorded_bounce`,
as :func:`pp_predict.evaluate.find_reference` finds it). Each trajectory is one of:

- a reference ball (status ``hit``): scored by its error;
- a ball that never enters (``never_enters``, or no recorded bounce on the robot's half):
  scored for false hits only (a predicted hit for it is a false hit);
- skipped as ``'no_reference'`` (``undetermined``: the recording ends inside the box
  before the policy's point, so the true hit is not known).

The input is chosen as in the plane protocol: observations K, the first K samples (skipped,
``'too_few_observations'``, when fewer than K lie before the bounce; a ball with no
recorded bounce needs K samples in all); lead time S, every sample with
t <= t_hit - S, t_hit the reference hit's time (for a ball that never enters, the
bounce's time; one with no recorded bounce has no time to lead and is skipped as
``'no_reference'``), skipped when fewer than max(3, the predictor's ``min_observations``).

Error = 3D distance between the predicted hit point and the recorded ball at the predicted
hit time (:func:`pp_physics.hit.position_at`, straight lines between samples); success =
error within :data:`pp_predict.evaluate.SUCCESS_RADIUS`. A reference ball without a
predicted hit is a failure of infinite error: ``'no_hit'`` (no hit predicted),
``'no_prediction'``, ``'exception'``, or ``'outside_record'`` (a hit predicted at a time
the recording does not cover, so it cannot be scored). Failures count as in the plane
protocol (median, p95, max, share over 0.5 m, success; mean and SD over the finite
errors). ``hit_rate``: share of reference balls with a predicted hit; ``false_hit_rate``:
share of the scored never-entering balls with a predicted hit (a prediction that fails on
one is counted in ``never_enters_failed``, not as a false hit). The hit covariance, where a
predictor gives one, is scored by the share of finite-error hits whose 3D residual lies
inside its 95 % ellipsoid (:func:`inside_ellipsoid_95`).
"""

import math
from collections import Counter
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from pp_common.trajectory_io import ObservedTrajectory
from pp_physics.geometry import NET_X
from pp_physics.hit import (choose_hit, HIT, HitBox, HitChoice, HitPolicy, NEVER_ENTERS,
                            POLICY_PLANE, position_at)
from pp_predict.base import Predictor
from pp_predict.bounces import find_recorded_bounce
from pp_predict.evaluate import (check_protocol, inside_quantile, latency_figures,
                                 LEAD_TIME_TOLERANCE, mean_or_nan, MIN_OBSERVATIONS,
                                 outcome_figures, ROBOT_HALF_X_MIN, step_latency_of,
                                 timed_prediction)
from pp_predict.hit import CHI2_3D_95, HitChooser, NO_HIT_CONFIDENCE

#: [s] the reference's bounce time is taken this much before the bounce sample, so that
#: the played part starts at that sample
BOUNCE_T_OFFSET = 1e-9

REFERENCE, NEVER, SKIP = 'reference', 'never_enters', 'skip'


def reference_hit(traj: ObservedTrajectory, box: HitBox, policy: HitPolicy,
                  net_x: float = NET_X) -> Tuple[str, Optional[int], Optional[HitChoice]]:
    """(kind, bounce sample index or None, reference hit or None) of a recorded flight.

    kind: ``'reference'`` (the policy's hit on the recorded samples after the bounce),
    ``'never_enters'`` (no recorded bounce on the robot's half, or the played part never
    enters ``box``) or ``'skip'`` (undetermined: the recording ends before the policy's
    point, or still falling over the robot's half before any bounce)."""
    t, p = traj.t, traj.p
    if np.count_nonzero((p[:, 0] >= ROBOT_HALF_X_MIN) & (p[:, 0] < net_x)) < 3:
        return NEVER, None, None
    b = find_recorded_bounce(p, ROBOT_HALF_X_MIN, net_x)
    if b is None:
        # a recording that stops on its way down over the robot's half, before its bounce,
        # says nothing of where the ball went: undetermined, not a ball that never enters
        if len(t) >= 2 and 0.0 <= p[-1, 0] < net_x and p[-1, 2] < p[-2, 2]:
            return SKIP, None, None
        return NEVER, None, None
    status, choice = choose_hit(t, p, None, float(t[b]) - BOUNCE_T_OFFSET, box, policy)
    if status == HIT:
        return REFERENCE, b, choice
    return (NEVER if status == NEVER_ENTERS else SKIP), b, None


def select_hit_observations(traj: ObservedTrajectory, bounce: Optional[int],
                            t_event: Optional[float], observations: Optional[int],
                            lead_time: Optional[float], min_observations: int
                            ) -> Tuple[int, str]:
    """(number of leading samples used, '') of one flight, else (0, why skipped).

    ``bounce``: the recorded bounce's sample index (None: none); ``t_event``: the time the
    lead time is taken before (the reference hit, or the bounce of a ball that never
    enters; None: skipped under the lead-time protocol as ``'no_reference'``)."""
    if lead_time is None:
        have = len(traj.t) if bounce is None else bounce
        return (observations, '') if have >= observations else (0, 'too_few_observations')
    if t_event is None:
        return 0, 'no_reference'
    k = int(np.searchsorted(traj.t, t_event - lead_time + LEAD_TIME_TOLERANCE, side='right'))
    if k < max(MIN_OBSERVATIONS, min_observations):
        return 0, 'too_few_observations'
    return k, ''


def inside_ellipsoid_95(covariance: Optional[np.ndarray], residual: np.ndarray
                        ) -> Optional[bool]:
    """Whether a 3D residual [m] lies inside the 95 % ellipsoid of a (3, 3) position
    covariance [m^2]. None when it is unknown (None or all zeros); a covariance that is
    not finite or not positive definite: False (it claims a certainty it cannot have)."""
    if covariance is None:
        return None
    c = np.asarray(covariance, dtype=float)
    if c.shape != (3, 3):
        raise ValueError(f'hit covariance must be (3, 3), got {c.shape}')
    return inside_quantile(c, residual, CHI2_3D_95)


def evaluate_hit(predictor: Predictor, trajectories: Sequence[ObservedTrajectory],
                 box: HitBox, policy: HitPolicy, observations: Optional[int] = None,
                 lead_time: Optional[float] = None,
                 no_hit_confidence: float = NO_HIT_CONFIDENCE,
                 step_latency: bool = False, chooser: Optional[HitChooser] = None,
                 residuals: Optional[list] = None) -> Dict[str, object]:
    """Score ``predictor`` on ``trajectories`` under the hit-volume protocol (module doc)
    with one input protocol (observations K or lead time S, as
    :func:`pp_predict.evaluate.check_protocol`); returns the figures.

    The keys of :func:`pp_predict.evaluate.evaluate` (``strike_x``: the plane of the
    ``plane`` policy, else None; ``strike_time_error_ms`` = ``hit_time_error_ms``), plus
    ``hit_box`` [x_min, x_max, y_min, y_max, z_min, z_max], ``hit_policy``, ``hit_rate``,
    ``false_hit_rate``, ``hits``, ``n_never_enters``, ``false_hits``,
    ``never_enters_failed``, ``mean_lead_s`` (mean time from the last observation used to
    the reference hit), ``hit_time_error_ms`` (mean |predicted - reference hit time|) and
    ``no_hit_confidence``. Counts and figures over the reference balls (``n``) unless
    named for the never-entering ones. ``step_latency`` as in the plane protocol.
    ``chooser``: the hit choice to score (default: ``box``, ``policy`` and
    ``no_hit_confidence`` with the shipped covariance scales; given, its own box, policy
    and confidence are the protocol's); ``residuals``: a list that
    gets (residual (3,), covariance (3, 3) or None) of every scored hit.
    """
    observations, lead_time = check_protocol(observations, lead_time)
    chooser = chooser or HitChooser(box, policy, no_hit_confidence)
    box, policy, no_hit_confidence = chooser.box, chooser.policy, chooser.no_hit_confidence
    min_obs = max(MIN_OBSERVATIONS, int(getattr(predictor, 'min_observations', 0)))
    errors: List[float] = []
    bounce_errors: List[float] = []
    latencies: List[float] = []
    step_latencies: List[float] = []
    time_errors: List[float] = []
    leads: List[float] = []
    used: List[int] = []
    inside: List[Optional[bool]] = []
    skipped = {'no_reference': 0, 'too_few_observations': 0}
    failures = {'no_prediction': 0, 'no_hit': 0, 'exception': 0, 'outside_record': 0}
    messages: Counter = Counter()
    hits = n_never = false_hits = never_failed = 0
    end_x = predictor.end_x
    chooser.prepare(predictor)
    try:
        for traj in trajectories:
            kind, b, ref = reference_hit(traj, box, policy)
            if kind == SKIP:
                skipped['no_reference'] += 1
                continue
            t_event = ref.t if ref is not None else (None if b is None else float(traj.t[b]))
            k, why = select_hit_observations(traj, b, t_event, observations, lead_time,
                                             min_obs)
            if not k:
                skipped[why] += 1
                continue
            t_in, p_in = traj.t[:k], traj.p[:k]
            pred, latency, failure, message = timed_prediction(
                predictor, t_in, p_in, chooser.policy.plane_x, chooser.apply)
            if failure == 'no_strike':
                failure = ''            # scored below: no hit for a ball that comes fails
            latencies.append(latency)
            if step_latency and k - 1 >= min_obs:
                step = step_latency_of(predictor, t_in, p_in, chooser.policy.plane_x,
                                       chooser.apply)
                if step is not None:
                    step_latencies.append(step)
            hit = None if pred is None else pred.strike
            if kind == NEVER:
                n_never += 1
                never_failed += bool(failure)
                false_hits += hit is not None
                continue
            used.append(k)
            leads.append(ref.t - float(t_in[-1]))
            if pred is not None and pred.bounce is not None:
                bounce_errors.append(float(np.linalg.norm(pred.bounce.point[:2]
                                                          - traj.p[b, :2])))
            if not failure and hit is None:
                failure = 'no_hit'
            if hit is not None:
                hits += 1
                time_errors.append(float(hit.t - ref.t))
                truth = position_at(traj.t, traj.p, float(hit.t))
                if truth is None:
                    failure = 'outside_record'
            if failure:
                # counted as a failure at the worst error, never silently dropped
                failures[failure] += 1
                if message:
                    messages[message[:200]] += 1
                errors.append(math.inf)
                continue
            d = np.asarray(hit.point, dtype=float) - truth
            errors.append(float(np.linalg.norm(d)))
            inside.append(inside_ellipsoid_95(pred.strike_covariance, d))
            if residuals is not None:
                residuals.append((d, pred.strike_covariance))
    finally:
        predictor.end_x = end_x
    n = len(errors)
    hit_time_error = mean_or_nan(np.abs(time_errors), 1e3)
    return {
        **outcome_figures(predictor, errors, skipped, failures, messages, inside),
        'bounce_error_mm': mean_or_nan(bounce_errors, 1e3),
        'strike_time_error_ms': hit_time_error,
        'hit_time_error_ms': hit_time_error,
        **latency_figures(latencies, step_latencies),
        'protocol': 'lead_time' if lead_time is not None else 'observations',
        'observations': observations,
        'lead_time_s': lead_time,
        'mean_observations_used': mean_or_nan(used),
        'mean_lead_s': mean_or_nan(leads),
        'strike_x': policy.plane_x if policy.name == POLICY_PLANE else None,
        'hit_box': box.as_list(),
        'hit_policy': policy.name,
        'no_hit_confidence': no_hit_confidence,
        'hits': hits,
        'hit_rate': hits / n if n else math.nan,
        'n_never_enters': n_never,
        'false_hits': false_hits,
        'never_enters_failed': never_failed,
        'false_hit_rate': false_hits / n_never if n_never else math.nan,
    }
