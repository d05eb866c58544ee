"""The hit a prediction carries: chosen in the hit volume by a policy (pp_physics.hit).

:class:`HitChooser` is what the predictor node and the evaluation put after every
predictor: it has the predictor sample its flight through the hit volume (``end_x``:
the box's far side, less :data:`END_MARGIN`), then replaces the prediction's strike (the
strike-plane crossing the predictor found) by the policy's hit on the sampled flight
after the bounce, with its position covariance there (``Prediction.covariance_at``) and
its spin (``Prediction.spin_at``). Under the ``plane`` policy the predictor's own
crossing stays (paper 000's protocol, unchanged). The hit's covariance is the predictor's
scaled by a factor on its SD per predictor (``covariance_scales``, fitted on validation
data by `pp train hit-covariance` so that 95 % of the hits' 3D errors lie in their 95 %
ellipsoid: :func:`fit_scale`).

Never silent: when the predicted flight does not enter the box after its bounce, the
chance that the ball enters anyway is estimated from its covariance (each
sampled point of the played flight: the product over x, y, z of the normal probability
that the coordinate lies within the box's range, at the point's variances; the largest
over the points). Below ``1 - no_hit_confidence`` the prediction says "no hit" (no
strike, the reason and the probability); otherwise its hit is the point where that chance
is largest, with its covariance: a ball that may come is planned for, and the planner's
workspace check says whether it can be reached. A prediction without a covariance (the
networks) is weighed with an isotropic SD of :data:`NO_COVARIANCE_SD` (0.1 m) for the
chance (its hit's covariance stays unknown). A hit on the predicted flight has
``hit_probability`` 1; so has one whose sampled flight ends inside the box before the
policy's point (its last sampled point there is the hit); one whose samples end before
the box, or at the bounce, is weighed by its chance like a flight that does not enter.
"""

import functools
import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence

import numpy as np

from pp_common.config import config_path
from pp_common.model_files import read_json_model, save_json_model

from pp_physics.hit import (choose_hit, HIT, HitBox, HitPolicy, played_part, POLICY_PLANE,
                            UNDETERMINED)
from pp_predict.base import FlightEvent, Prediction, Predictor

#: [m] the flight is sampled this far past the box's far side (x < x_min)
END_MARGIN = 0.05
#: the default confidence of a "no hit": at most 5 % chance that the ball enters
NO_HIT_CONFIDENCE = 0.95
#: every how many sampled points the chance of entering is evaluated
PROBABILITY_EVERY = 3
#: [m] the position SD a prediction without a covariance (the networks) is taken to have
#: for the chance that its ball enters the volume: its "no hit" is not certain either
NO_COVARIANCE_SD = 0.1
_UNKNOWN = np.eye(3) * NO_COVARIANCE_SD ** 2
#: the covariance scales of the hit, per predictor (config/models/hit_covariance.json)
HIT_COVARIANCE_FILE = 'hit_covariance.json'
HIT_COVARIANCE_FORMAT = 'pp-hit-covariance-1'
#: chi-square quantile of 3 degrees of freedom at 95 %
CHI2_3D_95 = 7.814727903251178


@functools.lru_cache(maxsize=1)
def shipped_scales() -> Dict[str, float]:
    """The shipped covariance scales (predictor name -> factor on the position SD), {}
    where the file is missing."""
    path = config_path(f'models/{HIT_COVARIANCE_FILE}')
    if not path.is_file():
        return {}
    return check_scales(read_json_model(path, 'hit covariance scales'))


def check_scales(model) -> Dict[str, float]:
    """The scales of a hit-covariance model; ValueError names what is malformed."""
    if not isinstance(model, dict) or model.get('format') != HIT_COVARIANCE_FORMAT:
        raise ValueError(f'hit covariance scales: format must be {HIT_COVARIANCE_FORMAT!r}')
    scales = model.get('scales')
    if not isinstance(scales, dict) or not all(
            isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0
            for v in scales.values()):
        raise ValueError('hit covariance scales: "scales" must map names to positive numbers')
    return {str(k): float(v) for k, v in scales.items()}


def fit_scale(residuals: Sequence) -> Optional[float]:
    """The factor on the position SD that puts 95 % of ``residuals`` ((residual (3,),
    covariance (3, 3) or None) of scored hits) inside their 95 % ellipsoid, or None
    without a known covariance."""
    d2: List[float] = []
    for r, cov in residuals:
        if cov is None or not np.any(cov):
            continue
        try:
            d2.append(float(r @ np.linalg.solve(cov, r)))
        except np.linalg.LinAlgError:
            continue
    if not d2:
        return None
    return math.sqrt(float(np.quantile(d2, 0.95)) / CHI2_3D_95)


def save_scales(scales: Dict[str, float], path, **meta) -> None:
    """Write the scales (and ``meta``) as a hit-covariance model."""
    model = dict(meta, format=HIT_COVARIANCE_FORMAT, scales=dict(scales))
    check_scales(model)
    save_json_model(path, model)


def _phi(z: float) -> float:
    return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))


def inside_probability(point: np.ndarray, covariance: np.ndarray, box: HitBox) -> float:
    """The chance [0, 1] that a normal point (mean ``point``, ``covariance`` (3, 3)) lies
    in ``box``, the coordinates taken as independent (the diagonal)."""
    prob = 1.0
    for k, (lo, hi) in enumerate((box.x_range, box.y_range, box.z_range)):
        sd = math.sqrt(max(float(covariance[k, k]), 0.0))
        x = float(point[k])
        if sd == 0.0:
            prob *= 1.0 if lo <= x <= hi else 0.0
        else:
            prob *= _phi((hi - x) / sd) - _phi((lo - x) / sd)
    return prob


@dataclass
class HitChooser:
    """The hit of each prediction in ``box`` by ``policy`` (see the module doc)."""

    box: HitBox = field(default_factory=HitBox)
    policy: HitPolicy = field(default_factory=HitPolicy)
    no_hit_confidence: float = NO_HIT_CONFIDENCE
    #: predictor name -> factor on the hit's position SD, fitted on validation data
    #: (`pp train hit-covariance`; None: the shipped ones, 1 where none)
    covariance_scales: Optional[Dict[str, float]] = None

    def __post_init__(self) -> None:
        c = self.no_hit_confidence
        if not (isinstance(c, (int, float)) and 0.5 <= c < 1.0):
            raise ValueError(f'no_hit_confidence must lie in [0.5, 1), got {c!r}')

    @property
    def end_x(self) -> Optional[float]:
        """[m] where the predictors' sampled flight may end (None: the plane protocol)."""
        if self.policy.name == POLICY_PLANE:
            return None
        return self.box.x_range[0] - END_MARGIN

    def prepare(self, predictor: Predictor) -> Predictor:
        """``predictor``, set to sample its flight through the box."""
        predictor.end_x = self.end_x
        return predictor

    def apply(self, pred: Prediction) -> Prediction:
        """``pred`` with its hit by the policy (in place; returned)."""
        pred.hit_policy = self.policy.name
        if self.policy.name == POLICY_PLANE:
            return pred
        if not len(pred.sample_times) and pred.strike is None and pred.reason:
            return pred                 # declined by the predictor, with its reason
        bounce_t = None if pred.bounce is None else float(pred.bounce.t)
        status, choice = choose_hit(pred.sample_times, pred.points, pred.velocities,
                                    bounce_t, self.box, self.policy)
        plane_spin_cov = pred.strike_spin_covariance
        pred.strike, pred.strike_covariance = None, None
        pred.strike_spin, pred.strike_spin_covariance = None, None
        if status == HIT:
            pred.hit_probability = 1.0
            self._set(pred, choice.t, choice.point, choice.velocity, plane_spin_cov)
            pred.reason = None
            return self._landing_chance(pred)
        if status == UNDETERMINED:
            # the sampled flight ends in the box before the policy's point (a horizon):
            # the ball comes, so its last sampled point in the box is the hit (samples
            # that end before the box, or at the bounce, are weighed below instead)
            part = played_part(np.asarray(pred.sample_times), np.asarray(pred.points),
                               bounce_t)
            k = part.stop - 1
            if (part.stop - part.start >= 2 and pred.velocities is not None
                    and self.box.contains(pred.points[k])):
                pred.hit_probability = 1.0
                self._set(pred, float(pred.sample_times[k]), pred.points[k],
                          pred.velocities[k], plane_spin_cov)
                pred.reason = None
                return self._landing_chance(pred)
        best = self._most_likely(pred, bounce_t)
        if best is None:
            pred.no_hit = True
            pred.hit_probability = None
            pred.reason = (f'{pred.predictor}: no hit: the predicted flight has no bounce on '
                           'its way to the robot' if pred.bounce is None else
                           f'{pred.predictor}: no hit: the predicted flight has no samples '
                           'after its bounce')
            return pred
        prob, k = best
        pred.hit_probability = prob
        if prob < 1.0 - self.no_hit_confidence:
            pred.no_hit = True
            pred.reason = (f'{pred.predictor}: no hit: the predicted flight does not enter '
                           f'the hit volume after its bounce (chance it does: {prob:.1%}, '
                           f'confidence {self.no_hit_confidence:g})')
            return pred
        if pred.velocities is None:
            pred.no_hit = True
            pred.reason = f'{pred.predictor}: no hit: the predicted flight has no velocities'
            return pred
        self._set(pred, float(pred.sample_times[k]), pred.points[k], pred.velocities[k],
                  plane_spin_cov)
        pred.reason = None
        return self._landing_chance(pred, prob)

    def _landing_chance(self, pred: Prediction, entering: float = 1.0) -> Prediction:
        """A predicted bounce just behind the robot's end line (the rollout flies one,
        pp_predict.physics.rollout.END_LINE_MARGIN): the chance that the ball lands on the
        table is that of the bounce's x being at least 0 at the position SD there. Below
        1 - ``no_hit_confidence``: no hit (the ball goes long); else the hit stands with
        that chance as its ``hit_probability``."""
        b = pred.bounce
        if b is None or b.point[0] >= 0.0 or pred.strike is None:
            return pred
        cov = self._covariance(pred, float(b.t))
        sd = math.sqrt(max(float((_UNKNOWN if cov is None else cov)[0, 0]), 0.0))
        chance = entering * (1.0 - _phi(-float(b.point[0]) / sd) if sd > 0.0 else 0.0)
        pred.hit_probability = chance
        if chance < 1.0 - self.no_hit_confidence:
            pred.strike = None
            pred.strike_covariance = pred.strike_spin = pred.strike_spin_covariance = None
            pred.no_hit = True
            pred.reason = (f'{pred.predictor}: no hit: the ball lands {-b.point[0]:.2f} m '
                           f'behind the end line (chance it lands on the table: {chance:.1%}, '
                           f'confidence {self.no_hit_confidence:g})')
        return pred

    def _covariance(self, pred: Prediction, t: float) -> Optional[np.ndarray]:
        """The prediction's position covariance at ``t``, scaled for its predictor."""
        cov = pred.covariance_at(float(t)) if pred.covariance_at is not None else None
        if cov is None:
            return None
        scales = shipped_scales() if self.covariance_scales is None else self.covariance_scales
        k = scales.get(pred.predictor, 1.0)
        return cov * (k * k) if k != 1.0 else cov

    def _set(self, pred: Prediction, t: float, point, velocity, spin_cov) -> None:
        if velocity is None:
            return
        pred.strike = FlightEvent(float(t), np.asarray(point, dtype=float).copy(),
                                  np.asarray(velocity, dtype=float).copy())
        if pred.covariance_at is not None:
            pred.strike_covariance = self._covariance(pred, t)
        if pred.spin_at is not None:
            pred.strike_spin = pred.spin_at(float(t))
            pred.strike_spin_covariance = spin_cov

    def _most_likely(self, pred: Prediction, bounce_t: Optional[float]):
        """(chance, sample index) of the played point likeliest inside the box, or None
        without a bounce, a played flight or a covariance."""
        if bounce_t is None:
            return None
        part = played_part(np.asarray(pred.sample_times), np.asarray(pred.points), bounce_t)
        idx = list(range(part.start, part.stop, PROBABILITY_EVERY))
        if not idx:
            return None
        best = None
        for k in idx:
            cov = self._covariance(pred, float(pred.sample_times[k]))
            if cov is None:
                cov = _UNKNOWN
            prob = inside_probability(pred.points[k], cov, self.box)
            if best is None or prob > best[0]:
                best = (prob, k)
        return best
