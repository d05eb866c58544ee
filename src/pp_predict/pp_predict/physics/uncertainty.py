"""The strike-point covariance of the polynomial predictors: an empirical error model.

A polynomial predictor (papers 000, 002, 003) knows, at each call, what limits its strike
point: how many samples it fitted (``n``), how they spread in time (``S2 = sum (t -
t_c)^2``, ``S4 = sum (dt^2 - mean dt^2)^2`` about the window's centroid time ``t_c``), how
far they scatter about a quadratic fit (the residual SD ``s``, pooled over x, y, z) and how
long it extrapolates (``T`` = predicted strike time - ``t_c``). The variance of each
strike coordinate k (y, z) is modelled as a non-negative combination of what these give::

    var_k = b0 + b1 s^2 + b2 T^2 + b3 T^4 + b4 s^2 T^2 / S2 + sum_A b_A T^4 q_A
            + b_g g + b_gT g T^2
    q_A = A q / (A + q),  q = s^2 / S4,  A in SPIN_ACCELERATION_VARIANCES
    g = exp(-max(t_bounce - t_last, 0) / NEAR_BOUNCE_TIME)   (0 after an observed bounce)

(measurement noise; model error growing with the velocity and the acceleration over T; the
fit's velocity error carried over T; its curvature error ``q`` carried over T, saturating
at A: the predictors shrink a spin the window cannot resolve toward zero, so an unresolved
curvature costs at most the spread A of the Magnus acceleration; a bounce predicted within
a few tens of ms of the last observation ``t_last``, which a window may already hold without
its being detected yet), with one set of b per
predictor, per coordinate and per phase (``pre``: the bounce still to come; ``post``: the
fit is of the samples after an observed bounce). The y-z correlation ``rho`` and a scale
``kappa`` that puts 95 % of the validation errors inside the 95 % ellipse complete the
model. The coefficients are fitted on validation flights
(:mod:`pp_predict.physics.uncertainty_fit`, ``python -m pp_predict.physics.uncertainty_fit``)
and stored as JSON with the format tag
``UNCERTAINTY_MODEL_FORMAT``, one entry per predictor name. A covariance costs one
quadratic least-squares fit of the window and a few flops (about 40 us).
"""

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional, Union

import numpy as np

from pp_common.config import config_path
from pp_common.model_files import read_json_model, save_json_model

UNCERTAINTY_MODEL_FORMAT = 'pp-physics-uncertainty/1'
UNCERTAINTY_MODEL_FILE = 'physics_uncertainty.json'
PHASES = ('pre', 'post')
AXES = ('y', 'z')
#: names of the regressors of the variance model, in order (see the module doc)
#: [m^2/s^4] the saturation levels A of the curvature terms (Magnus accelerations of about
#: 1, 3 and 10 m/s^2 across the flight: a few hundred rad/s at 5-8 m/s)
SPIN_ACCELERATION_VARIANCES = (1.0, 10.0, 100.0)
#: [s] how soon a bounce still to come counts as imminent (the regressor g)
NEAR_BOUNCE_TIME = 0.06
REGRESSORS = ('1', 's^2', 'T^2', 'T^4', 's^2 T^2/S2') + tuple(
    f'T^4 q_{a:g}' for a in SPIN_ACCELERATION_VARIANCES) + ('g', 'g T^2')
#: [m] the least residual SD a window is credited with (noise-free input)
MIN_RESIDUAL_SD = 2e-5
#: [m^2] the least variance of a strike coordinate (0.5 mm SD)
MIN_VARIANCE = 2.5e-7
#: largest |rho| a model may claim (keeps the 2 x 2 block well conditioned)
MAX_CORRELATION = 0.95


@dataclass(frozen=True)
class WindowFeatures:
    """What a fit window tells about the error of the strike point it gives."""

    n: int                  #: samples fitted
    t_c: float              #: centroid time [s]
    s2: float               #: sum (t - t_c)^2 [s^2]
    s4: float               #: sum (dt^2 - mean dt^2)^2 [s^4]
    residual_sd: float      #: SD about a quadratic fit, pooled over x, y, z [m]
    post: bool              #: the window is the samples after an observed bounce


def window_features(t: np.ndarray, p: np.ndarray, post: bool) -> WindowFeatures:
    """The :class:`WindowFeatures` of a fit window ``t`` (K,) [s], ``p`` (K, 3) [m].

    The quadratic fit's residual comes from dot products on the orthogonal basis 1, dt,
    dt^2 made orthogonal to both.
    """
    t = np.asarray(t, dtype=float)
    p = np.asarray(p, dtype=float)
    n = len(t)
    t_c = float(t.mean())
    dt = t - t_c
    dt2 = dt * dt
    u = dt2 - dt2.mean()
    s2 = float(dt2.sum())
    s4 = float(u @ u)
    sd = MIN_RESIDUAL_SD
    if n > 3 and s2 > 0.0:
        u = u - (float(u @ dt) / s2) * dt
        uu = float(u @ u)
        pc = p - p.mean(axis=0)
        a = dt @ pc
        rss = float(np.sum(pc * pc)) - float(a @ a) / s2
        if uu > 0.0:
            b = u @ pc
            rss -= float(b @ b) / uu
        sd = max(math.sqrt(max(rss, 0.0) / (3 * (n - 3))), MIN_RESIDUAL_SD)
    return WindowFeatures(n, t_c, s2, s4, sd, bool(post))


def regressors(f: WindowFeatures, t_strike: float, bounce_lead: float = math.inf
               ) -> np.ndarray:
    """The row of :data:`REGRESSORS` for a window, a predicted strike time [s] and the time
    from the last observation to the predicted bounce [s] (``inf``: none to come)."""
    big_t = max(float(t_strike) - f.t_c, 0.0)
    t2 = big_t * big_t
    t4 = t2 * t2
    v = f.residual_sd * f.residual_sd
    slope = v * t2 / f.s2 if f.s2 > 0.0 else 0.0
    q = v / f.s4 if f.s4 > 0.0 else math.inf
    curve = [t4 * (a if math.isinf(q) else a * q / (a + q)) for a in SPIN_ACCELERATION_VARIANCES]
    near = 0.0 if f.post else math.exp(-max(float(bounce_lead), 0.0) / NEAR_BOUNCE_TIME)
    return np.array([1.0, v, t2, t4, slope] + curve + [near, near * t2])


class StrikeUncertainty:
    """One predictor's fitted error model: ``covariance(features, t_strike)``."""

    def __init__(self, entry: Dict[str, object], name: str = 'predictor'):
        self.name = name
        self._b = {}
        self._rho = {}
        self._kappa = {}
        for phase in PHASES:
            sub = entry.get(phase) if isinstance(entry, dict) else None
            if not isinstance(sub, dict):
                raise ValueError(f'uncertainty model of {name}: {phase!r} is missing')
            for axis in AXES:
                b = np.asarray(sub.get(axis), dtype=float)
                if b.shape != (len(REGRESSORS),) or not np.all(np.isfinite(b)) or np.any(
                        b < 0.0):
                    raise ValueError(f'uncertainty model of {name}: {phase}.{axis} must be '
                                     f'{len(REGRESSORS)} finite numbers >= 0, got '
                                     f'{sub.get(axis)!r}')
                self._b[phase, axis] = b
            rho, kappa = sub.get('rho'), sub.get('kappa')
            if not isinstance(rho, (int, float)) or not abs(rho) <= MAX_CORRELATION:
                raise ValueError(f'uncertainty model of {name}: {phase}.rho must lie in '
                                 f'[-{MAX_CORRELATION}, {MAX_CORRELATION}], got {rho!r}')
            if not isinstance(kappa, (int, float)) or not (0.0 < kappa < 1e6):
                raise ValueError(f'uncertainty model of {name}: {phase}.kappa must be > 0, '
                                 f'got {kappa!r}')
            self._rho[phase], self._kappa[phase] = float(rho), float(kappa)

    def yz_covariance(self, f: WindowFeatures, t_strike: float,
                      bounce_lead: float = math.inf) -> np.ndarray:
        """The (2, 2) y-z covariance [m^2] of the strike point at ``t_strike`` [s] (the
        bounce predicted ``bounce_lead`` [s] after the last observation)."""
        phase = 'post' if f.post else 'pre'
        x = regressors(f, t_strike, bounce_lead)
        k = self._kappa[phase]
        vy = k * max(float(x @ self._b[phase, 'y']), MIN_VARIANCE)
        vz = k * max(float(x @ self._b[phase, 'z']), MIN_VARIANCE)
        c = self._rho[phase] * math.sqrt(vy * vz)
        return np.array([[vy, c], [c, vz]])

    def covariance(self, f: WindowFeatures, t_strike: float,
                   bounce_lead: float = math.inf) -> np.ndarray:
        """The (3, 3) x-y-z strike covariance [m^2]; the x row and column are zero (the
        strike lies in the plane x = strike_x), as the EKF's."""
        out = np.zeros((3, 3))
        out[1:3, 1:3] = self.yz_covariance(f, t_strike, bounce_lead)
        return out

    def point_covariance(self, f: WindowFeatures, t_hit: float,
                         bounce_lead: float = math.inf) -> np.ndarray:
        """The (3, 3) covariance [m^2] of the predicted ball centre at time ``t_hit``
        (a hit in the hit volume, not on a plane): the y-z block of :meth:`covariance`
        there and, for x (along the flight, where a timing error shows, a component the
        plane model does not fit), the larger of the y and z variances, uncorrelated."""
        out = self.covariance(f, t_hit, bounce_lead)
        out[0, 0] = max(out[1, 1], out[2, 2])
        return out


def default_uncertainty_model_path() -> Path:
    """models/physics_uncertainty.json under the config directory (need not exist)."""
    return config_path(f'models/{UNCERTAINTY_MODEL_FILE}')


def validate_uncertainty_model(model: Dict[str, object]) -> Dict[str, object]:
    """The model if every predictor entry is well formed; ValueError naming the bad one."""
    if not isinstance(model, dict) or model.get('format') != UNCERTAINTY_MODEL_FORMAT:
        got = model.get('format') if isinstance(model, dict) else type(model).__name__
        raise ValueError(f'uncertainty model: format must be {UNCERTAINTY_MODEL_FORMAT!r}, '
                         f'got {got!r}')
    predictors = model.get('predictors')
    if not isinstance(predictors, dict):
        raise ValueError('uncertainty model: "predictors" must map names to models')
    for name, entry in predictors.items():
        StrikeUncertainty(entry, name)
    return model


def save_uncertainty_model(model: Dict[str, object], path: Union[str, Path]) -> Path:
    """Write a model (``format``, ``predictors``, bookkeeping) as JSON."""
    validate_uncertainty_model(model)
    return save_json_model(path, model)


def load_uncertainty_model(path: Union[str, Path]) -> Dict[str, object]:
    """Read a model written by :func:`save_uncertainty_model`; ValueError naming the file."""
    path = Path(path)
    data = read_json_model(path, 'an uncertainty model')
    try:
        return validate_uncertainty_model(data)
    except ValueError as exc:
        raise ValueError(f'{path}: {exc}') from exc


def uncertainty_for(model: Optional[Dict[str, object]], name: str
                    ) -> Optional[StrikeUncertainty]:
    """The :class:`StrikeUncertainty` of predictor ``name`` in ``model``, or None."""
    if model is None:
        return None
    entry = model['predictors'].get(name)
    return None if entry is None else StrikeUncertainty(entry, name)
