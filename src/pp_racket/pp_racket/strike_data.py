"""The strike data set of paper 004 (section 3.2): its file, its samples and their features.

One sample is one incoming ball hit by a random racket where its true flight crosses the
hit plane after its bounce, and the truth of the return that landed on the opponent's
half. ``pp_sim.strike_dataset`` generates the files (pp_racket does not import pp_sim);
this module reads and writes them (:func:`load`, :func:`save`) and turns samples into the
inputs and targets of the cascade's Parts (:mod:`pp_racket.cascade`) and of LWR
(:mod:`pp_racket.lwr`); the benchmark builds its requests with :meth:`StrikeSample.request`.

File format ``pp-strike-data/1``: one ``.npz`` (read with ``allow_pickle=False``) holding
one array per field of :data:`FIELDS` (first axis: the sample) and ``metadata``, a JSON
string (seed, speed mode, racket speed, the random racket's ranges, nominal racket
coefficients, counts). Conventions, all in the ``table`` frame and SI units:

* ``hit``: the ball centre at the hit; ``landing``: the ball centre at the first bounce of
  the return (z = ball radius), so a target on the table surface (z = 0) is the landing
  ``target + (0, 0, r)`` (:func:`landing_centre`);
* ``a_in``: the incoming acceleration at the hit, a central finite difference of the true
  velocity (paper 004's a_iz is ``a_in[:, 2]``);
* ``flight_time``: t0, hit to landing; ``dz_reverse[:, T]`` = z(t_T) - z(hit) at
  t_T = t0 (10 - T) / 10 for T = 0..9 (T = 0 is the landing, paper 004 Fig. 11);
* ``racket_speed``: the racket's speed along the normal (free-speed sets) or the fixed
  speed along the swing direction (fixed sets).
"""

import hashlib
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple, Union

import numpy as np

from pp_common.model_files import open_model_file, save_npz
from pp_physics.contacts import racket_rebound
from pp_physics.params import BallParams, RacketParams, TableParams
from pp_physics.simulate import simulate
from pp_racket.base import PlannerConfig, SPEED_FIXED, SPEED_FREE, StrikeRequest

FORMAT = 'pp-strike-data/1'
#: spin classes, the launcher's stroke presets, in the order of the ``spin_class`` codes
SPIN_CLASSES = ('topspin', 'backspin', 'nospin', 'sidespin')
#: time steps of the reverse trajectory (paper 004, Part 2)
REVERSE_STEPS = 10
#: cells of the landing grid per axis (paper 004: 3 x 3 on the opponent's half)
GRID = 3
#: columns of ``coefficients``: the ball's own flight and table coefficients
COEFFICIENTS = ('drag_coefficient', 'magnus_coefficient', 'spin_decay', 'restitution',
                'friction')

#: every per-sample field: name -> (trailing shape, dtype)
FIELDS: Dict[str, Tuple[Tuple[int, ...], str]] = {
    'spin_class': ((), 'int64'),
    'hit_time': ((), 'float64'),
    'hit': ((3,), 'float64'),
    'v_in': ((3,), 'float64'),
    'a_in': ((3,), 'float64'),
    'w_in': ((3,), 'float64'),
    'normal': ((3,), 'float64'),
    'angles': ((2,), 'float64'),
    'racket_velocity': ((3,), 'float64'),
    'racket_speed': ((), 'float64'),
    'v_out': ((3,), 'float64'),
    'w_out': ((3,), 'float64'),
    'landing': ((3,), 'float64'),
    'flight_time': ((), 'float64'),
    'dz_reverse': ((REVERSE_STEPS,), 'float64'),
    'cell': ((), 'int64'),
    'coefficients': ((len(COEFFICIENTS),), 'float64'),
}

PathLike = Union[str, Path]


@dataclass(frozen=True)
class StrikeSample:
    """One sample of a :class:`StrikeDataset` (the fields of :data:`FIELDS`, one row each)."""

    spin_class: int
    hit_time: float
    hit: np.ndarray
    v_in: np.ndarray
    a_in: np.ndarray
    w_in: np.ndarray
    normal: np.ndarray
    angles: np.ndarray
    racket_velocity: np.ndarray
    racket_speed: float
    v_out: np.ndarray
    w_out: np.ndarray
    landing: np.ndarray
    flight_time: float
    dz_reverse: np.ndarray
    cell: int
    coefficients: np.ndarray

    @property
    def spin_name(self) -> str:
        """The spin class as a word."""
        return SPIN_CLASSES[self.spin_class]

    @property
    def target(self) -> np.ndarray:
        """The landing point on the table surface (z = 0): the sample's own 'desired' target."""
        return np.array([self.landing[0], self.landing[1], 0.0])

    def request(self, target=None, with_spin: bool = True) -> StrikeRequest:
        """The planner's request for this ball: the true state at the hit, aimed at `target`
        (default: where this sample's return landed)."""
        return StrikeRequest(hit_point=self.hit, ball_velocity=self.v_in,
                             target=self.target if target is None else target,
                             ball_acceleration_z=float(self.a_in[2]),
                             ball_spin=self.w_in if with_spin else None,
                             t_hit=float(self.hit_time))

    def ball_params(self, nominal: BallParams = BallParams()) -> BallParams:
        """The ball's own flight coefficients."""
        c = self.coefficients
        return replace(nominal, drag_coefficient=float(c[0]), magnus_coefficient=float(c[1]),
                       spin_decay=float(c[2]))

    def table_params(self, nominal: TableParams = TableParams()) -> TableParams:
        """The ball's own table coefficients."""
        return replace(nominal, restitution=float(self.coefficients[3]),
                       friction=float(self.coefficients[4]))


@dataclass
class StrikeDataset:
    """A strike data set: per-sample arrays (:data:`FIELDS`) and its generator's metadata."""

    arrays: Dict[str, np.ndarray]
    metadata: Dict[str, object]

    def __post_init__(self) -> None:
        missing = [k for k in FIELDS if k not in self.arrays]
        if missing:
            raise ValueError(f'arrays: missing fields {missing}')
        n = None
        for name, (shape, dtype) in FIELDS.items():
            arr = np.asarray(self.arrays[name], dtype=dtype)
            if n is None:
                n = arr.shape[0] if arr.ndim else -1
            if arr.shape != (n,) + shape:
                raise ValueError(f'{name}: shape {arr.shape}, expected ({n},) + {shape}')
            if arr.dtype.kind == 'f' and not np.all(np.isfinite(arr)):
                raise ValueError(f'{name}: holds non-finite values')
            self.arrays[name] = arr
        codes = self.arrays['spin_class']
        if codes.size and (codes.min() < 0 or codes.max() >= len(SPIN_CLASSES)):
            raise ValueError(f'spin_class: codes must lie in [0, {len(SPIN_CLASSES)})')
        mode = self.metadata.get('speed_mode')
        if mode not in (SPEED_FIXED, SPEED_FREE):
            raise ValueError(f'metadata.speed_mode: {mode!r} is not one of '
                             f'{(SPEED_FIXED, SPEED_FREE)}')

    def __len__(self) -> int:
        return int(self.arrays['hit'].shape[0])

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get('arrays')
        if arrays is not None and name in FIELDS:
            return arrays[name]
        raise AttributeError(name)

    @property
    def speed_mode(self) -> str:
        """SPEED_FIXED or SPEED_FREE: how the random racket moved."""
        return str(self.metadata['speed_mode'])

    @property
    def seed(self) -> int:
        """The generator's seed."""
        return int(self.metadata.get('seed', -1))

    def sample(self, i: int) -> StrikeSample:
        """Sample `i`."""
        if not -len(self) <= i < len(self):
            raise IndexError(f'sample {i} is outside the {len(self)} samples')
        row = {}
        for name, (shape, _) in FIELDS.items():
            value = self.arrays[name][i]
            row[name] = value.copy() if shape else value.item()
        return StrikeSample(**row)

    def subset(self, index) -> 'StrikeDataset':
        """The samples at `index` (an index array or a boolean mask), same metadata."""
        return StrikeDataset({k: v[index] for k, v in self.arrays.items()},
                             dict(self.metadata))

    def counts_per_cell(self) -> np.ndarray:
        """Samples per landing cell, (GRID * GRID,)."""
        return np.bincount(self.arrays['cell'], minlength=GRID * GRID)


def save(dataset: StrikeDataset, path: PathLike) -> Path:
    """Write `dataset` to `path` (.npz, format :data:`FORMAT`); returns the path."""
    path = Path(path)
    if path.suffix != '.npz':
        raise ValueError(f'path: a strike data file ends in .npz, got {path}')
    return save_npz(path, dataset.arrays, dict(dataset.metadata, format=FORMAT, n=len(dataset)))


def load(path: PathLike) -> StrikeDataset:
    """Read a strike data file; ValueError names a bad or missing field."""
    with open_model_file(path, FORMAT, 'strike data file') as (data, meta):
        return StrikeDataset({name: np.array(data[name]) for name in FIELDS}, meta)


#: a data set, or the path of its file
DataLike = Union[str, Path, 'StrikeDataset']


def describe(data: DataLike) -> Tuple[StrikeDataset, Dict[str, object]]:
    """A data set (given, or loaded from its file) and what a model's metadata records of
    it: seed, size, and for a file its name and SHA-256."""
    if isinstance(data, StrikeDataset):
        return data, {'seed': data.seed, 'n': len(data)}
    path = Path(data)
    ds = load(path)
    return ds, {'seed': ds.seed, 'n': len(ds), 'file': path.name,
                'sha256': hashlib.sha256(path.read_bytes()).hexdigest()}


# ---- what a model trained on a data set knows -----------------------------------------------

def speed_setting(dataset: StrikeDataset) -> Dict[str, object]:
    """The racket setting a data set was made with: what a model trained on it knows."""
    meta = dataset.metadata
    out: Dict[str, object] = {'speed_mode': dataset.speed_mode}
    if dataset.speed_mode == SPEED_FIXED:
        try:
            out['racket_speed'] = float(meta['racket_speed'])
            out['swing_direction'] = [float(x) for x in meta['swing_direction']]
        except (KeyError, TypeError) as exc:
            raise ValueError(f'metadata: a fixed-speed set needs racket_speed and '
                             f'swing_direction ({exc})') from exc
    else:
        out['speed_range'] = [float(x) for x in meta.get('config', {}).get('speed_range', [])]
    return out


def check_speed_setting(metadata: Dict[str, object], config: PlannerConfig, what: str) -> None:
    """ValueError unless `config` asks for the racket speed a model was trained with
    (`metadata` holds :func:`speed_setting`'s keys); `what` names the model."""
    mode = metadata.get('speed_mode')
    if config.speed_mode != mode:
        raise ValueError(f'speed_mode: the {what} model was trained for {mode!r} racket '
                         f'speed, the config asks for {config.speed_mode!r}')
    if mode == SPEED_FIXED:
        speed = float(metadata.get('racket_speed', math.nan))
        direction = np.asarray(metadata.get('swing_direction', (math.nan,) * 3), dtype=float)
        if not abs(config.racket_speed - speed) <= 1e-9:
            raise ValueError(f'racket_speed: the {what} model was trained for {speed} m/s, '
                             f'the config asks for {config.racket_speed} m/s')
        if direction.shape != (3,) or not np.allclose(direction, config.swing_direction,
                                                      atol=1e-9):
            raise ValueError(f'swing_direction: the {what} model was trained for '
                             f'{direction.tolist()}, the config asks for '
                             f'{list(config.swing_direction)}')


def check_bits(parts: str, n: int) -> str:
    """Ablation bits (paper 004): `parts` as n characters '0' (the Part is replaced by the
    truth) or '1' (the Part's model), else ValueError."""
    if not (isinstance(parts, str) and len(parts) == n and set(parts) <= {'0', '1'}):
        raise ValueError(f'parts: must be {n} characters of 0 and 1, got {parts!r}')
    return parts


# ---- the grid of the opponent's half -------------------------------------------------------

def cell_of(x, y, table: TableParams = TableParams()) -> np.ndarray:
    """Cell index ``row * GRID + column`` of points on the opponent's half; -1 outside it.

    Rows split x in [net_x, length] in GRID equal parts (row 0 next to the net); columns
    split y from +half_width to -half_width (column 0 on the robot's left, +y). Cell k has
    the centre ``grid_centres()[k]`` (the order of paper 004's 3x3 targets in the benchmark).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    fx = (x - table.net_x) / (table.length - table.net_x)
    fy = (table.half_width - y) / table.width
    inside = (fx >= 0.0) & (fx <= 1.0) & (fy >= 0.0) & (fy <= 1.0)
    ix = np.clip(np.floor(fx * GRID), 0, GRID - 1).astype(int)
    iy = np.clip(np.floor(fy * GRID), 0, GRID - 1).astype(int)
    return np.where(inside, ix * GRID + iy, -1)


def grid_centres(table: TableParams = TableParams()) -> np.ndarray:
    """Centres (GRID * GRID, 3) of the cells on the table surface (z = 0), in cell order."""
    xs = table.net_x + (np.arange(GRID) + 0.5) * (table.length - table.net_x) / GRID
    ys = table.half_width - (np.arange(GRID) + 0.5) * table.width / GRID
    return np.array([[x, y, 0.0] for x in xs for y in ys])


# ---- features of the cascade's Parts and of LWR --------------------------------------------

def landing_centre(target, ball_radius: float) -> np.ndarray:
    """The ball centre at the landing for a target on the table surface (z = 0) [m]."""
    t = np.asarray(target, dtype=float)
    return t + np.array([0.0, 0.0, ball_radius])


def part1_inputs(hit, landing, v_in, a_z) -> np.ndarray:
    """Part 1's (and LWR part 1's) 7 inputs (N, 7): dx0, dy0, dz0, V_ix, V_iy, V_iz, a_iz,
    with (dx0, dy0, dz0) = landing centre - hit."""
    hit = np.atleast_2d(np.asarray(hit, dtype=float))
    landing = np.atleast_2d(np.asarray(landing, dtype=float))
    v_in = np.atleast_2d(np.asarray(v_in, dtype=float))
    a_z = np.atleast_1d(np.asarray(a_z, dtype=float))
    return np.column_stack([landing - hit, v_in, a_z])


def reverse_times(t0) -> np.ndarray:
    """t_T = t0 (10 - T) / 10 for T = 0..9, (N, 10) [s] (Part 2's time inputs)."""
    t0 = np.atleast_1d(np.asarray(t0, dtype=float))
    steps = (REVERSE_STEPS - np.arange(REVERSE_STEPS)) / REVERSE_STEPS
    return t0[:, None] * steps[None, :]


def eq1_velocity(delta_xy, t0) -> np.ndarray:
    """Paper 004's Eq. 1, the horizontal outgoing velocity (N, 2): (dx0, dy0) / t0."""
    d = np.atleast_2d(np.asarray(delta_xy, dtype=float))[:, :2]
    t0 = np.atleast_1d(np.asarray(t0, dtype=float))
    if np.any(t0 <= 0.0):
        raise ValueError('t0: flight times must be > 0')
    return d / t0[:, None]


def part4_inputs(v_in, v_out, a_z) -> np.ndarray:
    """Part 4's 7 inputs (N, 7): V_in (3), V_out (3), a_iz."""
    return np.column_stack([np.atleast_2d(np.asarray(v_in, dtype=float)),
                            np.atleast_2d(np.asarray(v_out, dtype=float)),
                            np.atleast_1d(np.asarray(a_z, dtype=float))])


def truth_v_out(dataset: StrikeDataset) -> np.ndarray:
    """The outgoing velocity the racket Parts are trained on (N, 3): Eq. 1's horizontal part
    from the true t0 and the true V_oz (so that Eq. 1's drag bias is the same in training
    and at inference)."""
    delta = dataset.landing - dataset.hit
    return np.column_stack([eq1_velocity(delta, dataset.flight_time), dataset.v_out[:, 2]])


def racket_targets(dataset: StrikeDataset) -> np.ndarray:
    """What the racket Part predicts (N, 2) alpha, beta [rad], or (N, 3) with the racket's
    speed along the normal [m/s] in a free-speed set."""
    if dataset.speed_mode == SPEED_FREE:
        return np.column_stack([dataset.angles, dataset.racket_speed])
    return dataset.angles.copy()


# ---- executing another racket against a sample's ball --------------------------------------

@dataclass(frozen=True)
class Replay:
    """Where a sample's ball goes when hit by some racket: its first contact after the hit."""

    landed: bool                    #: first contact is a bounce on the opponent's half
    outcome: str                    #: 'landed', 'net', 'own_half', 'out', 'no_contact'
    landing: np.ndarray             #: ball centre at the first bounce (nan if none)
    flight_time: float = math.nan   #: hit to that bounce [s]


def replay(sample: StrikeSample, normal, racket_velocity,
           racket: RacketParams = RacketParams(), t_max: float = 2.5) -> Replay:
    """Hit `sample`'s incoming ball with a racket of face normal `normal` moving at
    `racket_velocity` (paper 003's impact with `racket`), then fly it with the ball's own
    coefficients: the executed landing of a plan, as the data set's truth was made."""
    ball = sample.ball_params()
    table = sample.table_params()
    nan3 = np.full(3, math.nan)
    try:
        v1, w1 = racket_rebound(sample.v_in, sample.w_in, normal, racket_velocity, racket, ball)
        ret = simulate(sample.hit, v1, w1, ball, table, t_max=t_max, t0=sample.hit_time)
    except ValueError:
        return Replay(False, 'no_contact', nan3)
    first = ret.events[0]
    if first.kind == 'bounce':
        landed = first.side == 'opponent'
        return Replay(landed, 'landed' if landed else 'own_half',
                      np.asarray(first.position, dtype=float),
                      float(first.t - sample.hit_time))
    return Replay(False, 'net' if first.kind == 'net' else 'out', nan3)


def landing_errors(dataset: StrikeDataset, plans, racket: RacketParams = RacketParams(),
                   targets: Optional[np.ndarray] = None) -> np.ndarray:
    """Executed landing error [m] of one plan per sample (None for no plan): the distance in
    the table plane from the target (default each sample's own landing); inf where the
    ball does not land on the opponent's half or there is no plan."""
    out = np.full(len(dataset), math.inf)
    for i, plan in enumerate(plans):
        if plan is None:
            continue
        s = dataset.sample(i)
        r = replay(s, plan.normal, plan.racket_velocity, racket)
        if r.landed:
            goal = s.landing if targets is None else targets[i]
            out[i] = float(np.hypot(r.landing[0] - goal[0], r.landing[1] - goal[1]))
    return out


def error_report(dataset: StrikeDataset, errors_m: np.ndarray) -> Dict[str, object]:
    """:func:`error_summary` of all samples and per spin class (``by_spin``)."""
    e = np.asarray(errors_m, dtype=float)
    out: Dict[str, object] = dict(error_summary(e))
    out['by_spin'] = {name: error_summary(e[dataset.spin_class == k])
                      for k, name in enumerate(SPIN_CLASSES)
                      if np.any(dataset.spin_class == k)}
    return out


def error_summary(errors_m: np.ndarray) -> Dict[str, float]:
    """mean/SD/p95 of the finite errors [mm] and the share that landed."""
    e = np.asarray(errors_m, dtype=float)
    ok = np.isfinite(e)
    mm = e[ok] * 1e3
    if not mm.size:
        return {'n': int(e.size), 'landed': 0.0, 'mean_mm': math.nan, 'sd_mm': math.nan,
                'p95_mm': math.nan}
    return {'n': int(e.size), 'landed': float(ok.mean()), 'mean_mm': float(mm.mean()),
            'sd_mm': float(mm.std()), 'p95_mm': float(np.percentile(mm, 95))}


def report_landing(progress, report: Dict[str, Dict[str, object]], label: str = '') -> None:
    """Tell `progress` (a print-like callable, or None) each row of an :func:`ablation_report`
    as `LABEL validation landing error BITS: MEAN mm (SD SD), LANDED% landed`."""
    if progress:
        for bits, r in report.items():
            progress(f'{label}validation landing error {bits}: {r["mean_mm"]:.1f} mm '
                     f'(SD {r["sd_mm"]:.1f}), {r["landed"] * 100:.1f}% landed')


def ablation_report(planner, dataset: 'StrikeDataset', ablation: Sequence[str]
                    ) -> Dict[str, Dict[str, object]]:
    """Executed landing error on `dataset` per Part bits of a planner that takes
    ``plan(request, truth=sample, parts=bits)``: each sample aimed at its own landing, its
    ball hit with the nominal racket as the data were made (:func:`error_report`)."""
    out = {}
    for bits in ablation:
        plans = []
        for i in range(len(dataset)):
            s = dataset.sample(i)
            try:
                plans.append(planner.plan(s.request(), truth=s, parts=bits))
            except ValueError:
                plans.append(None)
        out[bits] = error_report(dataset, landing_errors(dataset, plans))
    return out
