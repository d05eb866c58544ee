"""``physics/ekf_mm``: the EKF over spin classes, a multiple-model filter for few
observations.

Ten observations (about 55 ms of flight) barely show a ball's spin, and the single EKF's
one broad spin prior (``physics/ekf``) then predicts a flight between the classes of
spin a launcher or a player gives. This predictor runs one EKF per spin class, each with
that class's prior (mean and spread of the topspin and sidespin components in the frame
of the flight's direction, :meth:`pp_predict.filters.BallEkf.spin_prior`), and weighs the
classes by their prior share times the likelihood of the observations under each filter
(the product of its innovation densities, ``BallEkf.log_likelihood``). The predicted flight
is the classes' flights averaged with those weights (``combine`` 'mean'; 'map' keeps the
most probable class's); its position covariance at any time of the flight
(``Prediction.covariance_at``, the hit's) is the mixture's: each class's own covariance
plus its offset from the most probable one's, weighted (a class that predicts elsewhere
and is still probable widens the hit's uncertainty; under 'mean' the predicted point lies
between the classes, inside that spread). Only classes above ``min_weight`` are rolled
out; the spin and the reason are the most probable class's, the bounce time (under
'mean') the weighted mean of the classes' (:func:`_mean_flight`).

The classes (their share, means and standard deviations) are learned by `pp train
spin-classes` (stored in ``config/models/spin_classes.json``): the calibrated simulator's
training flights (seed 1000) by launcher preset (sidespin by its sign), and the shared real
set's development split by launcher setting (the spin ``physics/ekf`` estimates from each
flight before its bounce), the real classes taking half of the prior; each class's spread
is floored at ``min_sd``. The share, ``min_sd``, ``min_weight`` and ``combine`` were chosen
on validation seed 1500 and the real development split (docs/PREDICTORS_PHYSICS.md, "Spin
classes").
"""

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Union

import numpy as np

from pp_common.config import config_path
from pp_common.model_files import read_json_model, save_json_model
from pp_physics.hit import position_at
from pp_predict.base import Prediction, Predictor
from pp_predict.physics.ekf import EkfPredictor, EkfPredictorConfig

SPIN_CLASSES_FORMAT = 'pp-spin-classes-1'
SPIN_CLASSES_FILE = 'spin_classes.json'


@dataclass(frozen=True)
class SpinClass:
    """One class of spin: its prior share and, in the flight-direction frame, the mean
    and sd of the topspin (about z x d) and sidespin (about z) components [rad/s]."""

    name: str
    share: float
    topspin_mean: float
    topspin_sd: float
    sidespin_mean: float
    sidespin_sd: float


@dataclass(frozen=True)
class MultiModelConfig:
    """The classes, how their spreads are widened, and which are rolled out."""

    classes: Sequence[SpinClass] = ()
    sd_scale: float = 1.0       #: each class's sds times this
    min_sd: float = 30.0        #: [rad/s] and at least this
    min_weight: float = 0.02    #: classes below this posterior weight are not rolled out
    #: 'mean': the weighted mean of the classes' flights (sampled on the same times from
    #: the same filter time); 'map': the most probable class's flight
    combine: str = 'mean'

    def __post_init__(self) -> None:
        if not self.classes:
            raise ValueError('MultiModelConfig: at least one spin class is needed')
        if self.combine not in ('mean', 'map'):
            raise ValueError(f"MultiModelConfig.combine must be 'mean' or 'map', got "
                             f'{self.combine!r}')
        if not (self.sd_scale > 0.0 and self.min_sd >= 0.0 and 0.0 <= self.min_weight < 1.0):
            raise ValueError('MultiModelConfig: sd_scale > 0, min_sd >= 0 and min_weight in '
                             '[0, 1) are needed')
        for c in self.classes:
            if not c.share > 0.0:
                raise ValueError(f'spin class {c.name!r}: share must be > 0, got {c.share!r}')


def fit_spin_classes(flights: Sequence[Dict[str, object]]) -> Dict[str, object]:
    """The spin classes of simulated flights' metadata (``preset``, ``v0``, ``w0`` of
    pp_sim.flight_samples): per preset, and for ``sidespin`` per sign of the sidespin,
    the share and the mean and sd of the topspin and sidespin components in the frame
    of the initial horizontal direction d (topspin about z x d)."""
    groups: Dict[str, List] = {}
    for m in flights:
        v, w = np.asarray(m['v0'], dtype=float), np.asarray(m['w0'], dtype=float)
        top, side = _flight_frame(v, w)
        name = str(m['preset'])
        if name == 'sidespin':
            name = 'sidespin_left' if side >= 0.0 else 'sidespin_right'
        groups.setdefault(name, []).append((top, side))
    total = sum(len(g) for g in groups.values())
    if not total:
        raise ValueError('no flights to learn spin classes from')
    classes = []
    for name in sorted(groups):
        a = np.array(groups[name])
        classes.append({'name': name, 'share': len(a) / total,
                        'topspin_mean': float(a[:, 0].mean()), 'topspin_sd': float(a[:, 0].std()),
                        'sidespin_mean': float(a[:, 1].mean()),
                        'sidespin_sd': float(a[:, 1].std())})
    return {'format': SPIN_CLASSES_FORMAT, 'classes': classes, 'n_flights': total}


def fit_real_spin_classes(trajectories, groups: Dict[int, str],
                          min_samples: int = 20) -> List[Dict[str, object]]:
    """Spin classes of real recorded flights: per group (``groups``: trajectory id ->
    name, e.g. the recording's launcher setting), the share and the mean and sd of the
    topspin and sidespin components that ``physics/ekf`` estimates from each flight's
    observations before its bounce (at least ``min_samples`` of them; the real set has
    no measured spin)."""
    from pp_predict.bounces import find_recorded_bounce
    from pp_physics.geometry import NET_X
    rows: Dict[str, List] = {}
    for tr in trajectories:
        if tr.traj_id not in groups:
            continue
        b = find_recorded_bounce(tr.p, -0.5, NET_X)
        k = (b if b is not None else len(tr.t)) - 2
        if k < min_samples:
            continue
        f = EkfPredictor().filter_state(tr.t[:k], tr.p[:k])
        top, side = _flight_frame(f.x[3:6], f.x[6:9])
        rows.setdefault(groups[tr.traj_id], []).append((top, side))
    total = sum(len(r) for r in rows.values())
    out = []
    for name in sorted(rows):
        a = np.array(rows[name])
        out.append({'name': f'real_{name}', 'share': len(a) / total,
                    'topspin_mean': float(a[:, 0].mean()), 'topspin_sd': float(a[:, 0].std()),
                    'sidespin_mean': float(a[:, 1].mean()),
                    'sidespin_sd': float(a[:, 1].std())})
    return out


def combine_classes(sim: Dict[str, object], real: Sequence[Dict[str, object]],
                    real_share: float) -> Dict[str, object]:
    """The model of the simulator's classes and the real ones, the real ones taking
    ``real_share`` of the prior."""
    if not 0.0 <= real_share < 1.0:
        raise ValueError(f'real_share must lie in [0, 1), got {real_share!r}')
    classes = [dict(c, share=c['share'] * (1.0 - real_share)) for c in sim['classes']]
    if real and real_share > 0.0:
        classes += [dict(c, share=c['share'] * real_share) for c in real]
    return dict(sim, classes=classes, real_share=real_share)


def _flight_frame(v: np.ndarray, w: np.ndarray):
    """(topspin, sidespin) [rad/s] of spin ``w`` for a flight of velocity ``v``: about
    z x d and z, d the horizontal direction (BallEkf.spin_prior's frame)."""
    d = np.array([v[0], v[1], 0.0])
    norm = float(np.linalg.norm(d))
    d = d / norm if norm > 0.0 else np.array([-1.0, 0.0, 0.0])
    z = np.array([0.0, 0.0, 1.0])
    return float(w @ np.cross(z, d)), float(w @ z)


def save_spin_classes(model: Dict[str, object], path: Union[str, Path]) -> Path:
    """Write a model of :func:`fit_spin_classes` (checked first) as JSON."""
    spin_classes(model)
    return save_json_model(path, model)


def spin_classes(model: Dict[str, object]) -> List[SpinClass]:
    """The classes of a model; ValueError names what is malformed."""
    if not isinstance(model, dict) or model.get('format') != SPIN_CLASSES_FORMAT:
        raise ValueError(f'spin classes: format must be {SPIN_CLASSES_FORMAT!r}')
    out = []
    for c in model.get('classes') or []:
        try:
            out.append(SpinClass(str(c['name']), float(c['share']), float(c['topspin_mean']),
                                 float(c['topspin_sd']), float(c['sidespin_mean']),
                                 float(c['sidespin_sd'])))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f'spin classes: a class is malformed: {exc}') from exc
    if not out or not all(math.isfinite(v) for c in out for v in (
            c.share, c.topspin_mean, c.topspin_sd, c.sidespin_mean, c.sidespin_sd)):
        raise ValueError('spin classes: need at least one class of finite numbers')
    return out


def default_spin_classes_path() -> Path:
    """models/spin_classes.json under the config directory."""
    return config_path(f'models/{SPIN_CLASSES_FILE}')


def load_spin_classes(path: Union[str, Path, None] = None) -> List[SpinClass]:
    """The classes of a model file (default :func:`default_spin_classes_path`)."""
    path = Path(path) if path is not None else default_spin_classes_path()
    return spin_classes(read_json_model(path, 'spin classes'))


class MultiModelEkfPredictor(Predictor):
    """``physics/ekf_mm``: one EKF per spin class (see the module doc)."""

    name = 'physics/ekf_mm'
    recursive = True           #: its members keep their filters between calls
    min_observations = 3

    def __init__(self, config: Optional[MultiModelConfig] = None,
                 base: EkfPredictorConfig = EkfPredictorConfig()):
        self.config = config or MultiModelConfig(tuple(load_spin_classes()))
        c = self.config
        self.members = []
        for k in c.classes:
            f = replace(base.filter, topspin_mean=k.topspin_mean, sidespin_mean=k.sidespin_mean,
                        topspin_sd=max(k.topspin_sd * c.sd_scale, c.min_sd),
                        sidespin_sd=max(k.sidespin_sd * c.sd_scale, c.min_sd))
            self.members.append(EkfPredictor(replace(base, filter=f)))
        shares = np.array([k.share for k in c.classes])
        self.log_prior = np.log(shares / shares.sum())
        self.weights = np.full(len(self.members), 1.0 / len(self.members))

    def reset(self) -> None:
        for m in self.members:
            m.reset()

    def predict(self, t: np.ndarray, p: np.ndarray, strike_x: float = 0.4) -> Prediction:
        return self.predict_with_covariance(t, p, None, strike_x)

    def predict_with_covariance(self, t: np.ndarray, p: np.ndarray,
                                covariances: Optional[np.ndarray],
                                strike_x: float = 0.4) -> Prediction:
        """The classes' mean flight (``combine`` 'mean', or the most probable class's,
        'map'), with the mixture's covariance."""
        filters = [m.filter_state(t, p, covariances) for m in self.members]
        log_w = self.log_prior + np.array([f.log_likelihood for f in filters])
        log_w -= log_w.max()
        w = np.exp(log_w)
        w /= w.sum()
        self.weights = w
        best = int(np.argmax(w))
        preds: Dict[int, Prediction] = {}
        for k in np.flatnonzero(w >= self.config.min_weight).tolist() + [best]:
            if k not in preds:
                m = self.members[k]
                m.end_x = self.end_x
                preds[k] = m.predict_with_covariance(t, p, covariances, strike_x)
        pred = preds[best]
        if self.config.combine == 'mean' and len(preds) > 1:
            _mean_flight(pred, preds, w)
        pred.predictor = self.name
        if pred.reason:
            pred.reason = pred.reason.replace('physics/ekf', self.name, 1)
        flights = {k: (pr.sample_times, pr.points, pr.covariance_at)
                   for k, pr in preds.items()}
        if pred.covariance_at is not None:
            pred.covariance_at = lambda ts: _mixture(ts, best, flights, w)
        if pred.strike is not None and pred.strike_covariance is not None:
            mixed = _mixture(pred.strike.t, best, flights, w, plane=pred.strike_covariance)
            if mixed is not None:
                pred.strike_covariance = mixed
        return pred


def _mean_flight(pred: Prediction, preds: Dict[int, Prediction], w: np.ndarray) -> None:
    """``pred``'s samples replaced by the weighted mean of the classes' flights on its
    own sample times (each class's flight interpolated there: a table contact adds a
    sample at its own time), its bounce time the weighted mean of theirs (the mean flight
    dips near it where the classes bounce at different times; the hit choice takes no
    dip within pp_physics.hit.SECOND_CONTACT_AFTER of the bounce for a second contact)."""
    times = np.asarray(pred.sample_times, dtype=float)
    if len(times) < 2 or any(pr.velocities is None or len(pr.sample_times) < 2
                             for pr in preds.values()):
        return
    total = sum(w[k] for k in preds)
    points, velocities = np.zeros((len(times), 3)), np.zeros((len(times), 3))
    for k, pr in preds.items():
        tk = np.asarray(pr.sample_times, dtype=float)
        for j in range(3):
            points[:, j] += w[k] * np.interp(times, tk, pr.points[:, j])
            velocities[:, j] += w[k] * np.interp(times, tk, pr.velocities[:, j])
    pred.points, pred.velocities = points / total, velocities / total
    bounces = [(w[k], pr.bounce.t) for k, pr in preds.items() if pr.bounce is not None]
    if pred.bounce is not None and bounces:
        pred.bounce.t = sum(a * b for a, b in bounces) / sum(a for a, _ in bounces)


def _mixture(ts: float, best: int, flights: Dict[int, tuple], w: np.ndarray,
             plane: Optional[np.ndarray] = None) -> Optional[np.ndarray]:
    """The covariance at ``ts`` of the classes' predicted positions (``flights``: class
    -> (times, points, covariance_at)) about the chosen one's: each class's own (the
    chosen one's ``plane`` block at the strike when given) plus its offset, weighted over
    the classes rolled out."""
    times, points, cov_at = flights[best]
    p_ref = position_at(times, points, ts)
    if p_ref is None or cov_at is None:
        return None
    total, out = 0.0, np.zeros((3, 3))
    for k, (times_k, points_k, cov_k) in flights.items():
        own = plane if (k == best and plane is not None) else (
            cov_k(ts) if cov_k is not None else None)
        q = position_at(times_k, points_k, ts)
        if own is None or q is None:
            continue
        d = q - p_ref
        if plane is not None:
            d[0] = 0.0          # the strike plane's block: no spread along x
        out += w[k] * (own + np.outer(d, d))
        total += w[k]
    return out / total if total > 0.0 else None
