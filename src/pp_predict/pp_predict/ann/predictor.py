"""The ANN trajectory predictors of paper 000 (sections 3.4 and 4.1), in numpy.

Network 1 maps the first K = 10 observed positions (times relative to the first
observation, with or without the time stamps: 40 or 30 inputs) to the coefficients of the
pre-bounce polynomials, network 2 maps those to the post-bounce coefficients
(:mod:`pp_predict.ann.poly`; the nets and their file: :mod:`pp_predict.ann.model`). The
bounce is where the pre-bounce z(t) comes down to ``bounce_z`` (the ball centre one radius
above the table); the strike is where the post-bounce x(t) reaches the strike plane moving
toward -x, with y(t), z(t) there and the velocity from the derivatives. The single-network
baseline of section 4.1 maps the same inputs straight to the strike-plane crossing:
``[t, y, z, vx, vy, vz]`` (6 outputs).

Inference is plain numpy; training is in :mod:`pp_predict.ann.train` (torch, offline
only). ``ANN_PREDICTORS`` makes the predictors of the shipped model files by name.
"""

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from pp_common.config import find_config_file
from pp_physics.params import BallParams, GRAVITY
from pp_predict.ann.model import AnnModel, input_features, load_model
from pp_predict.ann.poly import descending_root, pv_matrix
from pp_predict.base import check_strike_x, FlightEvent, Prediction, Predictor
from pp_predict.observations import clean_observations, resample


#: stamps within this fraction of a frame of the model's grid are used as they are
GRID_TOLERANCE = 0.05


def _crossing(pv: np.ndarray, tc: float, t0: float) -> FlightEvent:
    """The event at time `tc` (since the first observation) of the (3, 6) matrix `pv`."""
    v = np.array([1.0, tc, tc * tc]) @ pv
    return FlightEvent(tc + t0, v[:3], v[3:])


@dataclass
class AnnPredictorConfig:
    """How the ANN predictors sample the predicted flight."""

    sample_dt: float = 0.005        #: [s] spacing of the sampled future points
    max_samples: int = 400          #: at most this many sampled points
    #: refuse (no prediction, with the reason) when an input or a first-net output lies
    #: more than this many training standard deviations from the training mean (the
    #: models store the mean and SD of their training inputs and outputs; the simulated
    #: test set stays within 3.3)
    range_sd: float = 4.0
    #: [s] the longest gap between observations bridged when resampling to the model's rate
    max_gap: float = 0.05


class AnnPredictor(Predictor):
    """A dual-ANN (paper 000) or single-ANN (its section 4.1 baseline) predictor.

    Given several models (trained for different numbers of observations K), each call uses
    the one with the largest K not above the observations given. A model reads the first K
    observations (more are accepted and ignored); the flight is sampled from the last
    observation given to the strike.
    """

    def __init__(self, model: Union[AnnModel, Sequence[AnnModel]], name: Optional[str] = None,
                 config: Optional[AnnPredictorConfig] = None) -> None:
        models = [model] if isinstance(model, AnnModel) else list(model)
        if not models or not all(isinstance(m, AnnModel) for m in models):
            raise ValueError('model: need one AnnModel or a sequence of them')
        models.sort(key=lambda m: m.observations)
        ks = [m.observations for m in models]
        if len(set(ks)) != len(ks):
            raise ValueError(f'model: the models must read different numbers of '
                             f'observations, got {ks}')
        self.models = models
        self.model = models[0]          #: the model for the fewest observations
        self.name = name or ('dual_ann' if self.model.kind == 'dual' else 'single_ann')
        self.config = config or AnnPredictorConfig()
        if not self.config.sample_dt > 0.0 or self.config.max_samples < 1:
            raise ValueError('config: sample_dt must be > 0 and max_samples >= 1')
        if not self.config.range_sd > 0.0 or not self.config.max_gap > 0.0:
            raise ValueError('config: range_sd and max_gap must be > 0')
        self.min_observations = self.model.observations
        self._steps = self.config.sample_dt * np.arange(1, self.config.max_samples + 1)
        for m in self.models:
            # the first call pays for caches and numpy's first dispatches: pay it here
            t = np.arange(m.observations) / 169.0
            self.predict(t, np.stack([3.0 - 9.0 * t, 0.0 * t, 0.3 + 0.0 * t], axis=1))

    @classmethod
    def from_file(cls, path: Union[str, Path, Sequence[Union[str, Path]]],
                  name: Optional[str] = None,
                  config: Optional[AnnPredictorConfig] = None) -> 'AnnPredictor':
        """A predictor for the model file `path` (.npz), or for several files."""
        if isinstance(path, (str, Path)):
            return cls(load_model(path), name, config)
        return cls([load_model(p) for p in path], name, config)

    def model_for(self, n_observations: int) -> AnnModel:
        """The model used for `n_observations` observations (largest K not above it)."""
        chosen = self.models[0]
        for m in self.models[1:]:
            if m.observations <= n_observations:
                chosen = m
        return chosen

    def coefficients(self, t: np.ndarray, p: np.ndarray,
                     model: Optional[AnnModel] = None) -> Tuple[np.ndarray, ...]:
        """Raw net outputs for validated observations: (pre, post) coefficients of a dual
        model, (strike outputs,) of a single one (`model`: default the one for len(t))."""
        m = model or self.model_for(len(t))
        x = input_features(t, p, m.observations, m.with_time)
        if m.kind == 'dual':
            c1 = m.nets[0](x)
            return c1, m.nets[1](c1)
        return (m.nets[0](x),)

    def predict(self, t: np.ndarray, p: np.ndarray, strike_x: float = 0.4) -> Prediction:
        """Predict the rest of the flight from observations `t` (K,), `p` (K, 3).

        The observations are resampled to the model's training rate (linear interpolation,
        :func:`pp_predict.observations.resample`); a gap longer than ``config.max_gap`` or
        too short a span is refused (:class:`~pp_predict.observations.Refusal`, a
        ValueError). Inputs or first-net outputs outside the training range return a
        prediction without a strike whose ``reason`` says which.
        """
        obs = clean_observations(t, p, self.min_observations)
        strike_x = check_strike_x(strike_x)
        model = self.model if len(self.models) == 1 else self.model_for(len(obs.t))
        k = model.observations
        t0 = float(obs.t[0])
        tk = t0 + np.arange(k) / model.rate_hz
        if len(obs.t) >= k and np.max(np.abs(obs.t[:k] - tk)) <= GRID_TOLERANCE / model.rate_hz:
            pk, used = obs.p[:k], k                 # already at the model's rate
        else:
            pk = resample(obs, model.rate_hz, k, self.config.max_gap)
            # the observations the resampled grid was interpolated from
            used = min(len(obs.t), int(np.searchsorted(obs.t, tk[-1] - 1e-9)) + 1)
        t_ref = float(obs.t[used - 1])
        net = model.nets[0]
        x = input_features(tk, pk, k, model.with_time)
        c1 = net(x)
        reason = self._out_of_range(x, c1, net)
        if reason is not None:
            return Prediction(self.name, t_ref, used, reason=reason)
        if model.kind == 'dual':
            pred = self._dual(model, obs.t, t0, c1, model.nets[1](c1), strike_x)
        else:
            pred = self._single(model, obs.t, t0, c1, strike_x)
        pred.t_ref, pred.observations_used = t_ref, used
        return pred

    def _out_of_range(self, x: np.ndarray, y: np.ndarray, net) -> Optional[str]:
        """Why the inputs ``x`` or outputs ``y`` of the first net are outside its training
        range (more than ``config.range_sd`` training SDs from the mean), else None."""
        lim = self.config.range_sd
        for what, v, mean, sd in (('input', x, net.x_mean, net.x_scale),
                                  ('output', y, net.y_mean, net.y_scale)):
            z = np.abs(v - mean)
            if (z > lim * sd).any():
                z /= sd
                i = int(np.argmax(z))
                return (f'{self.name}: net 1 {what} {i} = {v[i]:.4g} is {z[i]:.1f} training '
                        f'SDs from its training mean {mean[i]:.4g} (limit {lim:g})')
        return None

    def _dual(self, model, t, t0, c1, c2, strike_x) -> Prediction:
        k = model.observations
        t_now = float(t[-1]) - t0
        m1 = pv_matrix(c1, model.degrees_pre)
        m2 = pv_matrix(c2, model.degrees_post)
        z0, z1, z2 = m1[:, 2].tolist()
        x0, x1, x2 = m2[:, 0].tolist()
        tb = descending_root(z2, z1, z0 - model.bounce_z)
        ts = descending_root(x2, x1, x0 - strike_x)
        bounce = None if tb is None else _crossing(m1, tb, t0)
        strike = None if ts is None else _crossing(m2, ts, t0)
        t_end = ts if ts is not None else tb
        if self.end_x is not None and tb is not None:
            # through the hit volume: until the post-bounce flight is past x = end_x
            te = descending_root(x2, x1, x0 - min(self.end_x, strike_x))
            if te is not None and te > tb:
                t_end = te
        if t_end is None or t_end <= t_now:
            return Prediction(self.name, float(t[-1]), k, bounce=bounce, strike=strike)
        dt = self.config.sample_dt
        n = min(self.config.max_samples, int((t_end - t_now) / dt) + 1)
        basis = np.empty((n, 3))
        basis[:, 0] = 1.0
        times = basis[:, 1]
        np.add(self._steps[:n], t_now, out=times)
        if times[-1] > t_end:
            times[-1] = t_end
        np.multiply(times, times, out=basis[:, 2])
        # samples before the bounce (times[i] = t_now + (i + 1) dt) follow the first set
        if tb is None or tb > times[-1]:
            nb = n
        else:
            nb = min(n, max(0, math.ceil((tb - t_now) / dt - 1.0)))
        if nb == n:
            pv = basis @ m1
        elif nb == 0:
            pv = basis @ m2
        else:
            pv = np.empty((n, 6))
            np.matmul(basis[:nb], m1, out=pv[:nb])
            np.matmul(basis[nb:], m2, out=pv[nb:])
        return Prediction(self.name, float(t[-1]), k, times + t0, pv[:, :3], pv[:, 3:],
                          bounce, strike)

    def _single(self, model, t, t0, s, strike_x) -> Prediction:
        k = model.observations
        pred = Prediction(self.name, float(t[-1]), k)
        v = s[3:6]
        point = np.array([model.strike_x, s[1], s[2]])
        ts = float(s[0])
        if strike_x != model.strike_x:
            # another plane: move along the predicted velocity (straight line)
            if not v[0] < 0.0:
                return pred
            dt = (strike_x - model.strike_x) / v[0]
            ts += dt
            point = point + v * dt
            point[0] = strike_x
        pred.strike = FlightEvent(ts + t0, point, v.copy())
        pred.sample_times = np.array([ts + t0])
        pred.points = point[None, :].copy()
        pred.velocities = v[None, :].copy()
        if self.end_x is not None:
            _ballistic_through_volume(pred, self.end_x, self.config.sample_dt)
        return pred


_RADIUS = BallParams().radius


def _ballistic_through_volume(pred: Prediction, end_x: float, dt: float) -> None:
    """A single-output prediction's flight through the hit volume: the net knows only
    the state at its plane, so the flight is the gravity-only parabola through it, from
    where it comes up from the table (its bounce: the ball centre one radius above it on the
    way back in time) until it is past x = ``end_x``."""
    p, v = pred.strike.point, pred.strike.velocity
    g = GRAVITY
    # back in time to the table: z + vz tau - g tau^2 / 2 = r, tau < 0
    disc = v[2] * v[2] + 2.0 * g * (p[2] - _RADIUS)
    if not (v[0] < 0.0 and disc >= 0.0):
        return
    tau_b = (v[2] - math.sqrt(disc)) / g
    tau_e = max((end_x - p[0]) / v[0], 0.0)
    tau = np.arange(tau_b, tau_e + dt, dt)
    tau = tau[tau > tau_b]
    ts = pred.strike.t
    pred.sample_times = ts + tau
    pred.points = p + np.outer(tau, v) + np.outer(0.5 * tau * tau, [0.0, 0.0, -g])
    pred.velocities = v + np.outer(tau, [0.0, 0.0, -g])
    b = p + tau_b * v + 0.5 * tau_b * tau_b * np.array([0.0, 0.0, -g])
    after = v + tau_b * np.array([0.0, 0.0, -g])
    pred.bounce = FlightEvent(ts + tau_b, b, after * np.array([1.0, 1.0, -1.0]))


def default_model_path(name: str) -> Path:
    """The shipped model file `name`: models/<name>.npz of the config directory
    (pp_common.config; ConfigNotFoundError names the places looked in)."""
    return find_config_file(f'models/{name}.npz')


def _factory(name: str, files: Sequence[str]) -> Callable[..., AnnPredictor]:
    def make(model_path=None, config: Optional[AnnPredictorConfig] = None) -> AnnPredictor:
        paths = model_path or [default_model_path(f) for f in files]
        if isinstance(paths, (list, tuple)) and len(paths) == 1:
            paths = paths[0]
        return AnnPredictor.from_file(paths, name, config)
    make.__doc__ = (f'The {name} predictor; model_path: a .npz file or a list of them '
                    f'(default {", ".join(f + ".npz" for f in files)} in config/models).')
    return make


#: model files of each predictor; `dual_ann_multi` uses the tuned K = 10 model from 10
#: observations, the K = 20 one from 20 and the K = 30 one from 30
PREDICTOR_MODELS: Dict[str, Tuple[str, ...]] = {
    'dual_ann': ('dual_ann',),
    'single_ann': ('single_ann',),
    'dual_ann_tuned': ('dual_ann_tuned',),
    'dual_ann_multi': ('dual_ann_tuned', 'dual_ann_k20', 'dual_ann_k30'),
}

#: predictor name -> factory(model_path=None) returning the Predictor
ANN_PREDICTORS: Dict[str, Callable[..., AnnPredictor]] = {
    name: _factory(name, files) for name, files in PREDICTOR_MODELS.items()
}
