"""Paper 004's baseline: locally weighted regression in its modified form (section 2.3).

Three regressions, chained like the cascade (:mod:`pp_racket.cascade`), each over the
stored training samples:

1. flight duration: (dx0, dy0, dz0, V_ix, V_iy, V_iz, a_iz) -> t0 (the cascade's Part 1
   inputs);
2. outgoing vertical velocity: (dz0, t0) -> V_oz (paper 004 adds t0 to ref. [5]'s
   displacement); (V_ox, V_oy) = (dx0, dy0) / t0 (Eq. 1);
3. racket: dV = V_out - V_in -> the face angles (alpha, beta) (and the racket speed along
   the normal in the free-speed variant); no a_iz: this part does not see the spin.

Each is a local linear fit around the query q, on inputs standardized with the training
set's means and standard deviations: weights ``w_i = exp(-|x_i - q|^2 / (2 h^2))``, then
``min sum_i w_i |y_i - b0 - B (x_i - q)|^2 + ridge (sum_i w_i) |B|^2`` (the ridge relative
to the weight, none on the intercept), and the prediction is b0. The bandwidth h and the
ridge of each regression are chosen on the validation set (:func:`fit`: the grid point
with the least mean-square error of the standardized targets, the truth as inputs).
Every plan solves three small weighted least-squares problems over all stored samples,
which is why LWR is slow (paper 004 section 3.5).

The model file ``pp-lwr-model/1`` (``config/models/lwr.npz``; ``lwr_free.npz``) stores the
training samples' inputs and targets of the three regressions, their normalizations, the
bandwidths and ridges, and the metadata (JSON, also beside it as ``.json``).
"""

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from pp_common.config import find_config_file
from pp_common.model_files import open_model_file, save_model_file
from pp_racket.base import (NoSolution, Planner, PlannerConfig, RacketPlan, SPEED_FIXED,
                            SPEED_FREE, StrikeRequest)
from pp_racket.strike_data import (ablation_report, check_bits, check_speed_setting, DataLike,
                                   describe, part1_inputs, racket_targets, report_landing,
                                   speed_setting, StrikeDataset, StrikeSample, truth_v_out)

MODEL_FORMAT = 'pp-lwr-model/1'
MODEL_FILES = {SPEED_FIXED: 'models/lwr.npz', SPEED_FREE: 'models/lwr_free.npz'}
PARTS = ('part1', 'part2', 'part3')
ALL_PARTS = '111'
#: paper 004's LWR ablation (1 = the regression, 0 = the truth)
ABLATION = ('001', '011', '111')
#: the validation grid of (bandwidth on standardized inputs, ridge)
BANDWIDTHS = (0.05, 0.1, 0.15, 0.2, 0.3, 0.45, 0.7, 1.0, 1.5, 2.5)
RIDGES = (1e-6, 1e-3, 1e-1, 1.0)

PathLike = Union[str, Path]


@dataclass
class LocalRegression:
    """One locally weighted linear regression over stored samples `x` (N, d) -> `y` (N, m)."""

    x: np.ndarray
    y: np.ndarray
    x_mean: np.ndarray
    x_scale: np.ndarray
    bandwidth: float
    ridge: float

    def __post_init__(self) -> None:
        self.x = np.asarray(self.x, dtype=float)
        self.y = np.asarray(self.y, dtype=float)
        if self.x.ndim != 2 or self.y.ndim != 2 or self.x.shape[0] != self.y.shape[0]:
            raise ValueError(f'x, y: must be (N, d) and (N, m), got {self.x.shape} and '
                             f'{self.y.shape}')
        if self.x.shape[0] < 2:
            raise ValueError('x: needs at least 2 samples')
        d = self.x.shape[1]
        self.x_mean = np.asarray(self.x_mean, dtype=float).reshape(d)
        self.x_scale = np.asarray(self.x_scale, dtype=float).reshape(d)
        if np.any(self.x_scale <= 0.0):
            raise ValueError('x_scale: must be > 0')
        if not (self.bandwidth > 0.0 and math.isfinite(self.bandwidth)):
            raise ValueError(f'bandwidth: must be > 0, got {self.bandwidth!r}')
        if not self.ridge >= 0.0:
            raise ValueError(f'ridge: must be >= 0, got {self.ridge!r}')
        self._xs = (self.x - self.x_mean) / self.x_scale
        self._penalty = np.diag(np.r_[np.full(d, self.ridge), 0.0])
        self._gain = -0.5 / (self.bandwidth * self.bandwidth)

    @property
    def n_stored(self) -> int:
        """Numbers stored: N (d + m) samples, 2 d normalization, bandwidth, ridge."""
        return int(self.x.size + self.y.size + self.x_mean.size + self.x_scale.size + 2)

    def __call__(self, q) -> np.ndarray:
        """The prediction (m,) at one query (d,); NoSolution when no stored sample is near."""
        qs = (np.asarray(q, dtype=float) - self.x_mean) / self.x_scale
        d = qs.shape[0]
        diff = np.empty((self._xs.shape[0], d + 1))
        diff[:, d] = 1.0
        np.subtract(self._xs, qs, out=diff[:, :d])
        w = np.exp(self._gain * np.einsum('ij,ij->i', diff[:, :d], diff[:, :d]))
        total = float(w.sum())
        if not total > 1e-12:
            raise NoSolution('lwr: the query is far from every stored sample')
        wd = diff * w[:, None]
        try:
            beta = np.linalg.solve(wd.T.dot(diff) + self._penalty * total, wd.T.dot(self.y))
        except np.linalg.LinAlgError as exc:
            raise NoSolution('lwr: singular local fit') from exc
        return beta[d]

    def predict_many(self, q: np.ndarray, bandwidth: Optional[float] = None,
                     ridge: Optional[float] = None, chunk: int = 64) -> np.ndarray:
        """Predictions (M, m) at queries (M, d), optionally with another bandwidth/ridge
        (the validation search); rows without a near sample are nan."""
        h = self.bandwidth if bandwidth is None else bandwidth
        lam = self.ridge if ridge is None else ridge
        qs = (np.atleast_2d(np.asarray(q, dtype=float)) - self.x_mean) / self.x_scale
        d = qs.shape[1]
        penalty = np.diag(np.r_[np.full(d, lam), 0.0])
        out = np.full((qs.shape[0], self.y.shape[1]), math.nan)
        for start in range(0, qs.shape[0], chunk):
            block = qs[start:start + chunk]
            design = np.empty((block.shape[0], self._xs.shape[0], d + 1))
            design[:, :, :d] = self._xs[None, :, :] - block[:, None, :]
            design[:, :, d] = 1.0
            w = np.exp(-0.5 * np.einsum('mnd,mnd->mn', design[:, :, :d], design[:, :, :d])
                       / (h * h))
            total = w.sum(axis=1)
            wd = design * w[:, :, None]
            gram = np.matmul(wd.transpose(0, 2, 1), design) + penalty[None] * total[:, None,
                                                                                    None]
            rhs = np.matmul(wd.transpose(0, 2, 1), self.y[None])
            ok = total > 1e-12
            if ok.any():
                out[start:start + chunk][ok] = np.linalg.solve(gram[ok], rhs[ok])[:, d, :]
        return out

    def arrays(self) -> Dict[str, np.ndarray]:
        """The stored arrays."""
        return {'x': self.x, 'y': self.y, 'x_mean': self.x_mean, 'x_scale': self.x_scale,
                'bandwidth': np.array(self.bandwidth), 'ridge': np.array(self.ridge)}


@dataclass
class LwrModel:
    """The three regressions and what they were fitted for (``metadata``)."""

    part1: LocalRegression
    part2: LocalRegression
    part3: LocalRegression
    metadata: Dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.speed_mode not in (SPEED_FIXED, SPEED_FREE):
            raise ValueError(f'metadata.speed_mode: {self.speed_mode!r} is not one of '
                             f'{(SPEED_FIXED, SPEED_FREE)}')
        outs = 3 if self.speed_mode == SPEED_FREE else 2
        for name, part, (d, m) in zip(PARTS, (self.part1, self.part2, self.part3),
                                      ((7, 1), (2, 1), (3, outs))):
            if part.x.shape[1] != d or part.y.shape[1] != m:
                raise ValueError(f'{name}: {part.x.shape[1]} inputs and {part.y.shape[1]} '
                                 f'outputs, expected {d} and {m}')

    @property
    def speed_mode(self) -> str:
        """SPEED_FIXED or SPEED_FREE."""
        return str(self.metadata.get('speed_mode', ''))

    @property
    def n_stored(self) -> int:
        """Every number the three regressions store (:meth:`LocalRegression.n_stored`)."""
        return sum(p.n_stored for p in (self.part1, self.part2, self.part3))


def stored_count(n: int, free_speed: bool = False) -> int:
    """Numbers an LWR model of `n` training samples stores:
    n (7 + 1) + n (2 + 1) + n (3 + m) + 2 (7 + 2 + 3) + 3 * 2, m = 2 (3 free speed)."""
    m = 3 if free_speed else 2
    return n * (7 + 1) + n * (2 + 1) + n * (3 + m) + 2 * (7 + 2 + 3) + 3 * 2


def part_data(ds: StrikeDataset) -> Dict[str, Tuple[np.ndarray, np.ndarray]]:
    """(inputs, targets) of the three regressions from the truth of `ds`."""
    x1 = part1_inputs(ds.hit, ds.landing, ds.v_in, ds.a_in[:, 2])
    v_out = truth_v_out(ds)
    return {
        'part1': (x1, ds.flight_time[:, None]),
        'part2': (np.column_stack([x1[:, 2], ds.flight_time]), ds.v_out[:, 2:3]),
        'part3': (v_out - ds.v_in, racket_targets(ds)),
    }


def save_model(model: LwrModel, path: PathLike) -> Path:
    """Write `model` to `path` (.npz) and its metadata to the .json beside; returns the path."""
    arrays = {f'{name}_{key}': value for name in PARTS
              for key, value in getattr(model, name).arrays().items()}
    return save_model_file(path, arrays, dict(model.metadata, stored_numbers=model.n_stored),
                           MODEL_FORMAT)


def load_model(path: PathLike) -> LwrModel:
    """Read a model written by :func:`save_model`; ValueError names a bad or missing field."""
    with open_model_file(path, MODEL_FORMAT) as (data, meta):
        parts = [LocalRegression(data[f'{p}_x'], data[f'{p}_y'], data[f'{p}_x_mean'],
                                 data[f'{p}_x_scale'], float(data[f'{p}_bandwidth']),
                                 float(data[f'{p}_ridge'])) for p in PARTS]
        return LwrModel(*parts, metadata=meta)


class LwrPlanner(Planner):
    """Paper 004's modified LWR: target and incoming ball to racket angles (and speed)."""

    name = 'lwr'

    def __init__(self, model: LwrModel, config: Optional[PlannerConfig] = None) -> None:
        self.config = config or PlannerConfig(speed_mode=model.speed_mode)
        check_speed_setting(model.metadata, self.config, 'lwr')
        self.model = model
        self._radius = float(self.config.ball.radius)
        self._free = self.config.speed_mode == SPEED_FREE

    def parameter_count(self) -> int:
        """Numbers the model stores (:func:`stored_count`)."""
        return self.model.n_stored

    def plan(self, request: StrikeRequest, truth: Optional[StrikeSample] = None,
             parts: str = ALL_PARTS) -> RacketPlan:
        """The racket for `request`; with `truth`, regressions whose bit in `parts` is 0 are
        replaced by the sample's truth (t0; V_oz; the racket). NoSolution when the query is
        far from the stored samples, the flight time is not positive or the speed is out
        of (0, max_racket_speed]."""
        if parts != ALL_PARTS:
            check_bits(parts, 3)
            if truth is None:
                raise ValueError(f'truth: a data set sample is needed for parts {parts!r}')
        m = self.model
        hit, target, v_in = request.hit_point, request.target, request.ball_velocity
        delta = np.array([target[0] - hit[0], target[1] - hit[1],
                          target[2] + self._radius - hit[2]])
        if parts[0] == '1':
            t0 = float(m.part1(np.concatenate([delta, v_in,
                                               (request.ball_acceleration_z,)]))[0])
        else:
            t0 = float(truth.flight_time)
        if not (t0 > 0.0 and math.isfinite(t0)):
            raise NoSolution(f'lwr: flight time {t0:.3f} s is not positive')
        v_oz = float(m.part2(np.array([delta[2], t0]))[0]) if parts[1] == '1' \
            else float(truth.v_out[2])
        v_out = np.array([delta[0] / t0, delta[1] / t0, v_oz])
        if parts[2] == '1':
            y = m.part3(v_out - v_in)
        else:
            y = np.array([truth.angles[0], truth.angles[1], truth.racket_speed])
        alpha, beta = float(y[0]), float(y[1])
        if not (math.isfinite(alpha) and math.isfinite(beta) and math.isfinite(v_oz)):
            raise NoSolution('lwr: the regression gave a non-finite result')
        cb = math.cos(beta)
        normal = np.array([math.cos(alpha) * cb, math.sin(alpha) * cb, -math.sin(beta)])
        if self._free:
            speed = float(y[2])
            if not 0.0 < speed <= self.config.max_racket_speed:
                raise NoSolution(f'lwr: racket speed {speed:.2f} m/s is outside '
                                 f'(0, {self.config.max_racket_speed}]')
            velocity = speed * normal
        else:
            velocity = self.config.fixed_racket_velocity
        return RacketPlan(normal, velocity, outgoing_velocity=v_out,
                          predicted_landing=np.array(target, dtype=float), flight_time=t0)


def make(config: Optional[PlannerConfig] = None) -> LwrPlanner:
    """The LWR planner of the shipped model for `config`'s speed mode (config/models/
    lwr.npz, or lwr_free.npz); ValueError when the file is missing or the config asks for
    another racket speed than the model's."""
    config = config or PlannerConfig()
    return LwrPlanner(load_model(find_config_file(MODEL_FILES[config.speed_mode])), config)


# ---- fitting: the bandwidths and ridges chosen on validation --------------------------------

def fit(train_ds: StrikeDataset, val_ds: StrikeDataset,
        bandwidths: Sequence[float] = BANDWIDTHS, ridges: Sequence[float] = RIDGES,
        progress: Optional[Callable[[str], None]] = None) -> LwrModel:
    """Store `train_ds`; per regression the (bandwidth, ridge) of the grid with the least
    validation error (mean square of the targets standardized by the training set's)."""
    setting = speed_setting(train_ds)
    if speed_setting(val_ds) != setting:
        raise ValueError(f'validation: made with {speed_setting(val_ds)}, the training set '
                         f'with {setting}')
    if train_ds.seed >= 0 and train_ds.seed == val_ds.seed:
        raise ValueError(f'validation: seed {val_ds.seed} is the training seed')
    t_start = time.perf_counter()
    tr, va = part_data(train_ds), part_data(val_ds)
    parts, records = [], {}
    for name in PARTS:
        x, y = tr[name]
        mean, scale = x.mean(axis=0), x.std(axis=0)
        scale = np.where(scale > 1e-12, scale, 1.0)
        y_scale = np.where(y.std(axis=0) > 1e-12, y.std(axis=0), 1.0)
        reg = LocalRegression(x, y, mean, scale, bandwidths[0], ridges[0])
        grid = []
        for h in bandwidths:
            for lam in ridges:
                pred = reg.predict_many(va[name][0], h, lam)
                err = ((pred - va[name][1]) / y_scale) ** 2
                mse = float(np.mean(err)) if np.all(np.isfinite(err)) else math.inf
                grid.append({'bandwidth': h, 'ridge': lam, 'validation_mse': mse})
        best = min(grid, key=lambda g: g['validation_mse'])
        if not math.isfinite(best['validation_mse']):
            raise ValueError(f'{name}: no bandwidth of the grid reaches every validation '
                             'sample')
        pred = reg.predict_many(va[name][0], best['bandwidth'], best['ridge'])
        rms = np.sqrt(np.mean((pred - va[name][1]) ** 2, axis=0))
        records[name] = {'bandwidth': best['bandwidth'], 'ridge': best['ridge'],
                         'validation_mse': best['validation_mse'],
                         'validation_rms': rms.tolist(), 'grid': grid}
        if progress:
            progress(f'lwr {name}: bandwidth {best["bandwidth"]} ridge {best["ridge"]:g} '
                     f'validation rms {np.round(rms, 4).tolist()}')
        parts.append(LocalRegression(x, y, mean, scale, best['bandwidth'], best['ridge']))
    meta = dict(setting, method='paper 004 modified LWR (section 2.3)', parts=records,
                fit_time_s=round(time.perf_counter() - t_start, 2),
                validation_rms_units={'part1': 't0 [s]', 'part2': 'V_oz [m/s]',
                                      'part3': 'alpha, beta [rad] (, speed [m/s])'})
    model = LwrModel(*parts, metadata=meta)
    meta['stored_numbers'] = model.n_stored
    return model


def landing_ablation(model: LwrModel, ds: StrikeDataset,
                     ablation: Sequence[str] = ABLATION) -> Dict[str, Dict[str, object]]:
    """Executed landing error on `ds` per bits (each sample aimed at its own landing, hit
    with the nominal racket as the data was made)."""
    meta = model.metadata
    config = PlannerConfig(speed_mode=SPEED_FREE) if model.speed_mode == SPEED_FREE else \
        PlannerConfig(racket_speed=float(meta['racket_speed']),
                      swing_direction=tuple(meta['swing_direction']))
    planner = LwrPlanner(model, config)
    return ablation_report(planner, ds, ablation)


def fit_and_save(out_path: PathLike, train_data: DataLike, validation_data: DataLike,
                 progress: Optional[Callable[[str], None]] = None,
                 ablation: Sequence[str] = ABLATION,
                 test_seed: Optional[int] = None) -> Dict[str, object]:
    """Fit on `train_data`, choose on `validation_data` (files or sets), write the model to
    `out_path` (.npz + .json) and return its metadata (with the executed landing error on
    validation per ablation bits)."""
    train_ds, train_desc = describe(train_data)
    val_ds, val_desc = describe(validation_data)
    model = fit(train_ds, val_ds, progress=progress)
    meta = dict(model.metadata)
    meta['data'] = {'train': train_desc, 'validation': val_desc, 'test_seed': test_seed}
    if ablation:
        meta['validation_landing'] = landing_ablation(model, val_ds, ablation)
        report_landing(progress, meta['validation_landing'], 'lwr ')
    model.metadata = meta
    save_model(model, out_path)
    return meta
