"""Paper 004's cascade network planner (section 2.2, Table II), numpy inference: the
registry's ``cascade_paper`` (and ``cascade_spin``; the registry's ``cascade`` is the
distilled one, :mod:`pp_racket.distilled`).

Four Parts, each a small net trained on its own truth (:mod:`pp_racket.cascade_train`):

1. flight duration: (dx0, dy0, dz0, V_ix, V_iy, V_iz, a_iz) -> t0; 9 tanh units;
2. reverse trajectory: a recurrent net (12 ReLU units, state S_T) run backwards from the
   landing point: step T = 1..9 reads (dz_{T-1}, t_{T-1}, a_iz) and the state and gives
   dz_T, the height above the hit point at t_T = t0 (10 - T) / 10 (dz_0 = dz0 is known;
   the 10 equal time segments of paper 004's Fig. 11 take 9 recurrent steps);
3. outgoing vertical velocity: (dz_9, t_9) -> V_oz; 12 tanh units;
4. racket: (V_in, V_out, a_iz) -> the face angles (alpha, beta) of paper 003 (in the
   free-speed variant also the racket speed along the normal); 14 tanh units;

with the horizontal outgoing velocity from Eq. 1, (V_ox, V_oy) = (dx0, dy0) / t0. Every
Part has one hidden layer and a linear output, inputs and outputs normalized with the
training set's means and scales (stored in the model file, folded into the weights for
inference). (dx0, dy0, dz0) runs from the hit point (ball centre) to the ball centre at
the landing, one ball radius above the target on the table surface.

Our deviation, ``inputs = 'spin'`` in a model's metadata: Parts 1 and 4 also read the
incoming spin (the request's ``ball_spin``, zero when unknown). Paper 004 lets a_iz stand
for the spin, which holds for pure topspin and backspin; the launcher's balls also spin
sideways and about tilted axes, and the racket's friction turns any spin into a change of
direction (docs/RACKET.md gives the figures). The shipped ``cascade_paper`` and
``cascade_free`` have the paper's inputs.

``plan(request, truth=sample, parts='0111')`` is paper 004's ablation: bit i (Part 1..4)
is 1 for the Part's network, 0 for the truth value of the data set sample `truth` (t0;
dz_9; V_oz; the racket's angles and speed).

The model file (``pp-cascade-model/1``) is one ``.npz`` with the weights, the
normalizations and the metadata (JSON: the speed mode and racket speed it was trained for,
data seeds, validation errors) and a ``.json`` copy of the metadata beside it.
"""

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Optional, Tuple, Union

import numpy as np

from pp_common.config import find_config_file
from pp_common.model_files import open_model_file, save_model_file
from pp_racket.base import (NoSolution, Planner, PlannerConfig, RacketPlan, SPEED_FIXED,
                            SPEED_FREE, StrikeRequest)
from pp_racket.strike_data import check_bits, check_speed_setting, REVERSE_STEPS, StrikeSample

MODEL_FORMAT = 'pp-cascade-model/1'
#: paper 004 Table II: hidden units of Parts 1-4
HIDDEN = (9, 12, 12, 14)
#: the Parts' inputs: paper 004's ('paper'), or with the incoming spin added to Parts 1 and 4
INPUTS = ('paper', 'spin')
MODEL_FILES = {SPEED_FIXED: 'models/cascade_paper.npz', SPEED_FREE: 'models/cascade_free.npz'}
SPIN_MODEL_FILE = 'models/cascade_spin.npz'     #: inputs 'spin', fixed racket speed
ALL_NETS = '1111'

PathLike = Union[str, Path]


def _arr(value, name: str, shape=None) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if shape is not None and a.shape != shape:
        raise ValueError(f'{name}: shape {a.shape}, expected {shape}')
    if not np.all(np.isfinite(a)):
        raise ValueError(f'{name}: holds non-finite values')
    return a


@dataclass
class Dense:
    """One Part: ``y = (tanh(xn @ w1 + b1) @ w2 + b2) * y_scale + y_mean`` with
    ``xn = (x - x_mean) / x_scale``; weights are (n_in, n_out)."""

    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: np.ndarray
    x_mean: np.ndarray
    x_scale: np.ndarray
    y_mean: np.ndarray
    y_scale: np.ndarray

    def __post_init__(self) -> None:
        self.w1 = _arr(self.w1, 'w1')
        if self.w1.ndim != 2:
            raise ValueError(f'w1: must be (n_in, hidden), got {self.w1.shape}')
        n_in, hidden = self.w1.shape
        self.b1 = _arr(self.b1, 'b1', (hidden,))
        self.w2 = _arr(self.w2, 'w2')
        if self.w2.ndim != 2 or self.w2.shape[0] != hidden:
            raise ValueError(f'w2: must be ({hidden}, n_out), got {self.w2.shape}')
        n_out = self.w2.shape[1]
        self.b2 = _arr(self.b2, 'b2', (n_out,))
        self.x_mean = _arr(self.x_mean, 'x_mean', (n_in,))
        self.x_scale = _arr(self.x_scale, 'x_scale', (n_in,))
        self.y_mean = _arr(self.y_mean, 'y_mean', (n_out,))
        self.y_scale = _arr(self.y_scale, 'y_scale', (n_out,))
        if np.any(self.x_scale <= 0.0) or np.any(self.y_scale <= 0.0):
            raise ValueError('x_scale, y_scale: must be > 0')
        # inference folds the normalizations into the weights
        self._w1 = self.w1 / self.x_scale[:, None]
        self._b1 = self.b1 - (self.x_mean / self.x_scale) @ self.w1
        self._w2 = self.w2 * self.y_scale
        self._b2 = self.b2 * self.y_scale + self.y_mean

    @property
    def sizes(self) -> Tuple[int, int, int]:
        """(inputs, hidden units, outputs)."""
        return self.w1.shape[0], self.w1.shape[1], self.w2.shape[1]

    @property
    def n_parameters(self) -> int:
        """Weights and biases: n_in h + h + h n_out + n_out."""
        return int(self.w1.size + self.b1.size + self.w2.size + self.b2.size)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Outputs for inputs (n_in,) or (N, n_in)."""
        return np.tanh(x.dot(self._w1) + self._b1).dot(self._w2) + self._b2

    def arrays(self) -> Dict[str, np.ndarray]:
        """The stored arrays."""
        return {k: getattr(self, k) for k in ('w1', 'b1', 'w2', 'b2', 'x_mean', 'x_scale',
                                              'y_mean', 'y_scale')}


@dataclass
class Recurrent:
    """Part 2, an Elman net with ReLU state run backwards in time.

    Step T = 1..9: ``S_T = relu(u_{T-1} @ wx + S_{T-1} @ wh + b)``,
    ``dz_T = (S_T @ wo + bo) * x_scale[0] + x_mean[0]`` with
    ``u_{T-1} = ((dz_{T-1}, t_{T-1}, a_iz) - x_mean) / x_scale`` and S_0 = 0; the output is
    normalized like its dz input, so the next step reads it back unchanged.
    """

    wx: np.ndarray
    wh: np.ndarray
    b: np.ndarray
    wo: np.ndarray
    bo: np.ndarray
    x_mean: np.ndarray
    x_scale: np.ndarray

    def __post_init__(self) -> None:
        self.wx = _arr(self.wx, 'wx')
        if self.wx.ndim != 2 or self.wx.shape[0] != 3:
            raise ValueError(f'wx: must be (3, hidden), got {self.wx.shape}')
        h = self.wx.shape[1]
        self.wh = _arr(self.wh, 'wh', (h, h))
        self.b = _arr(self.b, 'b', (h,))
        self.wo = _arr(self.wo, 'wo', (h, 1))
        self.bo = _arr(self.bo, 'bo', (1,))
        self.x_mean = _arr(self.x_mean, 'x_mean', (3,))
        self.x_scale = _arr(self.x_scale, 'x_scale', (3,))
        if np.any(self.x_scale <= 0.0):
            raise ValueError('x_scale: must be > 0')
        # The fast path (:meth:`last`) runs steps 2..9 as one matrix on the augmented state
        # [S, 1, t]: the fed-back output folds into the state matrix (wh + wo wx_dz), the
        # biases ride on the constant 1, the raw time input t_{T-1} >= 0 on the last entry
        # (decremented by t0 / 10 per step, set per call); ReLU leaves both unchanged.
        h = self.hidden
        m, s = self.x_mean, self.x_scale
        aug = np.zeros((h + 2, h + 2))
        aug[:h, :h] = self.wh + self.wo @ self.wx[:1]
        aug[h + 1, :h] = self.wx[1] / s[1]
        aug[h, h] = aug[h + 1, h + 1] = 1.0
        self._aug = aug
        self._const = self.b + self.bo[0] * self.wx[0] - self.wx[1] * m[1] / s[1]
        self._first = self.b - self.wx[1] * m[1] / s[1] - self.wx[0] * m[0] / s[0]
        self._wdz = self.wx[0] / s[0]
        self._wt = self.wx[1] / s[1]
        self._wa = self.wx[2] / s[2]
        self._wa0 = self.wx[2] * m[2] / s[2]
        self._zeros = np.zeros(h + 2)

    @property
    def hidden(self) -> int:
        """State units."""
        return int(self.wx.shape[1])

    @property
    def n_parameters(self) -> int:
        """Weights and biases: 3 h + h h + h + h + 1."""
        return int(self.wx.size + self.wh.size + self.b.size + self.wo.size + self.bo.size)

    def run(self, dz0, t0, a_z) -> np.ndarray:
        """dz_T [m] for T = 0..9, (N, 10), from the landing's dz0, t0 and a_iz (each (N,))."""
        dz0 = np.atleast_1d(np.asarray(dz0, dtype=float))
        t0 = np.atleast_1d(np.asarray(t0, dtype=float))
        a_z = np.atleast_1d(np.asarray(a_z, dtype=float))
        m, s = self.x_mean, self.x_scale
        out = np.empty((dz0.shape[0], REVERSE_STEPS))
        out[:, 0] = dz0
        y = (dz0 - m[0]) / s[0]
        state = np.zeros((dz0.shape[0], self.hidden))
        an = (a_z - m[2]) / s[2]
        for step in range(1, REVERSE_STEPS):
            tn = (t0 * (REVERSE_STEPS - step + 1) / REVERSE_STEPS - m[1]) / s[1]
            u = np.column_stack([y, tn, an])
            state = np.maximum(u @ self.wx + state @ self.wh + self.b, 0.0)
            y = (state @ self.wo + self.bo)[:, 0]
            out[:, step] = y * s[0] + m[0]
        return out

    def last(self, dz0: float, t0: float, a_z: float) -> float:
        """dz_9 [m] for one ball: :meth:`run`'s last column, the planner's fast path."""
        h = self.hidden
        drive_a = a_z * self._wa - self._wa0
        mat = self._aug.copy()
        mat[h, :h] = self._const + drive_a
        mat[h, h + 1] = -0.1 * t0
        state = np.empty(h + 2)
        state[:h] = self._first + drive_a + dz0 * self._wdz + t0 * self._wt
        np.maximum(state, self._zeros, out=state)
        state[h] = 1.0
        state[h + 1] = 0.9 * t0
        other = np.empty(h + 2)
        for _ in range(REVERSE_STEPS - 2):
            state.dot(mat, out=other)
            np.maximum(other, self._zeros, out=other)
            state, other = other, state
        return (float(state[:h].dot(self.wo[:, 0])) + float(self.bo[0])) * float(
            self.x_scale[0]) + float(self.x_mean[0])

    def arrays(self) -> Dict[str, np.ndarray]:
        """The stored arrays."""
        return {k: getattr(self, k) for k in ('wx', 'wh', 'b', 'wo', 'bo', 'x_mean',
                                              'x_scale')}


@dataclass
class CascadeModel:
    """The four Parts and what they were trained for (``metadata``: speed mode, racket
    speed and direction, data seeds, validation errors)."""

    part1: Dense
    part2: Recurrent
    part3: Dense
    part4: Dense
    metadata: Dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.speed_mode not in (SPEED_FIXED, SPEED_FREE):
            raise ValueError(f'metadata.speed_mode: {self.speed_mode!r} is not one of '
                             f'{(SPEED_FIXED, SPEED_FREE)}')
        if self.inputs not in INPUTS:
            raise ValueError(f'metadata.inputs: {self.inputs!r} is not one of {INPUTS}')
        outs = 3 if self.speed_mode == SPEED_FREE else 2
        extra = 3 if self.inputs == 'spin' else 0
        expected = ((7 + extra, 1), (2, 1), (7 + extra, outs))
        for name, part, (n_in, n_out) in zip(('part1', 'part3', 'part4'),
                                             (self.part1, self.part3, self.part4), expected):
            if part.sizes[0] != n_in or part.sizes[2] != n_out:
                raise ValueError(f'{name}: {part.sizes[0]} inputs and {part.sizes[2]} '
                                 f'outputs, expected {n_in} and {n_out}')

    @property
    def speed_mode(self) -> str:
        """SPEED_FIXED or SPEED_FREE."""
        return str(self.metadata.get('speed_mode', ''))

    @property
    def inputs(self) -> str:
        """'paper' (a_iz stands for the spin) or 'spin' (Parts 1 and 4 also read the
        incoming spin: our deviation, see the module docstring)."""
        return str(self.metadata.get('inputs', 'paper'))

    @property
    def n_parameters(self) -> int:
        """Weights and biases of the four Parts (normalizations not counted)."""
        return sum(p.n_parameters for p in (self.part1, self.part2, self.part3, self.part4))

    @property
    def hidden(self) -> Tuple[int, int, int, int]:
        """Hidden units of Parts 1-4."""
        return (self.part1.sizes[1], self.part2.hidden, self.part3.sizes[1],
                self.part4.sizes[1])


def parameter_count(hidden=HIDDEN, free_speed: bool = False, spin_input: bool = False) -> int:
    """Weights and biases of a cascade with `hidden` units per Part:
    (k h1 + h1 + h1 + 1) + (3 h2 + h2^2 + h2 + h2 + 1) + (2 h3 + h3 + h3 + 1)
    + (k h4 + h4 + h4 m + m), k = 7 inputs (10 with the spin), m = 2 outputs (3 in the
    free-speed variant)."""
    h1, h2, h3, h4 = hidden
    m = 3 if free_speed else 2
    k = 10 if spin_input else 7
    return ((k * h1 + h1 + h1 + 1) + (3 * h2 + h2 * h2 + h2 + h2 + 1)
            + (2 * h3 + h3 + h3 + 1) + (k * h4 + h4 + h4 * m + m))


def save_model(model: CascadeModel, path: PathLike) -> Path:
    """Write `model` to `path` (.npz) and its metadata to the .json beside; returns the path."""
    arrays = {f'{name}_{key}': value for name in ('part1', 'part2', 'part3', 'part4')
              for key, value in getattr(model, name).arrays().items()}
    return save_model_file(path, arrays, dict(model.metadata, hidden=list(model.hidden),
                                              parameters=model.n_parameters), MODEL_FORMAT)


def load_model(path: PathLike) -> CascadeModel:
    """Read a model written by :func:`save_model`; ValueError names a bad or missing field."""
    with open_model_file(path, MODEL_FORMAT) as (data, meta):

        def part(cls, name, keys):
            return cls(**{k: data[f'{name}_{k}'] for k in keys})
        dense = ('w1', 'b1', 'w2', 'b2', 'x_mean', 'x_scale', 'y_mean', 'y_scale')
        return CascadeModel(part(Dense, 'part1', dense),
                            part(Recurrent, 'part2', ('wx', 'wh', 'b', 'wo', 'bo',
                                                      'x_mean', 'x_scale')),
                            part(Dense, 'part3', dense), part(Dense, 'part4', dense), meta)


class CascadePlanner(Planner):
    """Paper 004's cascade: target and incoming ball to racket angles (and speed)."""

    name = 'cascade_paper'

    def __init__(self, model: CascadeModel, config: Optional[PlannerConfig] = None) -> None:
        self.config = config or PlannerConfig(speed_mode=model.speed_mode)
        check_speed_setting(model.metadata, self.config, 'cascade_paper')
        self.model = model
        self._radius = float(self.config.ball.radius)
        self._fixed_velocity = self.config.fixed_racket_velocity
        self._free = self.config.speed_mode == SPEED_FREE
        self._spin = model.inputs == 'spin'

    def parameter_count(self) -> int:
        """Weights and biases of the four Parts (:func:`parameter_count`)."""
        return self.model.n_parameters

    def plan(self, request: StrikeRequest, truth: Optional[StrikeSample] = None,
             parts: str = ALL_NETS) -> RacketPlan:
        """The racket for `request`; with `truth`, Parts whose bit in `parts` is 0 are
        replaced by the sample's truth (paper 004's ablation). NoSolution for a flight
        time <= 0, a speed outside (0, max_racket_speed] or a non-finite result."""
        if parts != ALL_NETS:
            check_bits(parts, 4)
            if truth is None:
                raise ValueError('truth: a data set sample is needed to replace Parts '
                                 f'{parts!r} by the truth')
        m = self.model
        hit = request.hit_point
        target = request.target
        dx = float(target[0] - hit[0])
        dy = float(target[1] - hit[1])
        dz = float(target[2] + self._radius - hit[2])
        v_in = request.ball_velocity
        a_z = float(request.ball_acceleration_z)
        spin = ()
        if self._spin:
            spin = request.ball_spin if request.ball_spin is not None else np.zeros(3)
        if parts[0] == '1':
            t0 = float(m.part1(np.array([dx, dy, dz, v_in[0], v_in[1], v_in[2], a_z, *spin]))[0])
        else:
            t0 = float(truth.flight_time)
        if not (t0 > 0.0 and math.isfinite(t0)):
            raise NoSolution(f'cascade: flight time {t0:.3f} s is not positive')
        dz9 = m.part2.last(dz, t0, a_z) if parts[1] == '1' else float(truth.dz_reverse[-1])
        if parts[2] == '1':
            v_oz = float(m.part3(np.array([dz9, t0 / REVERSE_STEPS]))[0])
        else:
            v_oz = float(truth.v_out[2])
        v_out = np.array([dx / t0, dy / t0, v_oz])
        if parts[3] == '1':
            y = m.part4(np.concatenate([v_in, v_out, (a_z,), spin]))
        else:
            y = np.array([truth.angles[0], truth.angles[1], truth.racket_speed])
        alpha, beta = float(y[0]), float(y[1])
        cb = math.cos(beta)
        normal = np.array([math.cos(alpha) * cb, math.sin(alpha) * cb, -math.sin(beta)])
        if self._free:
            speed = float(y[2])
            if not 0.0 < speed <= self.config.max_racket_speed:
                raise NoSolution(f'cascade: racket speed {speed:.2f} m/s is outside '
                                 f'(0, {self.config.max_racket_speed}]')
            velocity = speed * normal
        else:
            velocity = self._fixed_velocity
        if not (math.isfinite(alpha) and math.isfinite(beta) and math.isfinite(v_oz)):
            raise NoSolution('cascade: the network gave a non-finite result')
        return RacketPlan(normal, velocity, outgoing_velocity=v_out,
                          predicted_landing=np.array(target, dtype=float), flight_time=t0)


def make(config: Optional[PlannerConfig] = None) -> CascadePlanner:
    """The cascade planner of the shipped model for `config`'s speed mode
    (config/models/cascade_paper.npz, or cascade_free.npz for SPEED_FREE); ValueError when the
    file is missing or the config asks for another racket speed than the model's."""
    config = config or PlannerConfig()
    return CascadePlanner(load_model(find_config_file(MODEL_FILES[config.speed_mode])),
                          config)


def make_spin(config: Optional[PlannerConfig] = None) -> CascadePlanner:
    """The cascade whose Parts 1 and 4 also read the incoming spin (our deviation,
    config/models/cascade_spin.npz, fixed racket speed); ValueError as :func:`make`."""
    planner = CascadePlanner(load_model(find_config_file(SPIN_MODEL_FILE)),
                             config or PlannerConfig())
    planner.name = 'cascade_spin'
    return planner
