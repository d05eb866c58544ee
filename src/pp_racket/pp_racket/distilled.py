"""The distilled cascade planner (`cascade`): the free-speed physics planner learned, at a
fraction of its cost (numpy inference; the training is :mod:`pp_racket.distill_train`).

A cascade of three stages:

1. the *closed-form flight* (:func:`prior`): the teacher's own first guess, paper 003's
   Eqs 4-5 without spin: the flight time T0 at which the closed-form flight from the hit
   point to the target crosses the net with its centre NET_CLEARANCE over the net top
   (:func:`pp_racket.outgoing.flight_time_for_net_height`) and the v0 that reaches the
   target at T0 (:func:`pp_racket.outgoing.seed_velocity`);
2. the *outgoing-ball net*: (hit point, target, incoming velocity, incoming spin, the
   racket's coefficients, T0, v0) -> the correction of that guess to the outgoing velocity
   v1 the physics planner (`physics`, free speed, the teacher: its exact solution with
   spin, Magnus and the return limits) aims for, with the planned flight time and apex.
   It stands for paper 004's Parts 1-3 (flight time, reverse trajectory, outgoing
   vertical velocity);
3. the *impact inversion*: paper 003's Eq. 2 inverted in closed form for the racket
   moving along its normal (:func:`pp_racket.impact.face_direction_floats`, then
   :func:`pp_racket.impact.free_speed`: k_e at the impact's normal speed), in place of
   paper 004's Part 4, a net that learned that same inversion.

The racket is the config's (``PlannerConfig.racket``): its k_e, k_v and k_e_slope are
inputs of the net (:data:`RACKET_INPUTS`; the net was trained over RACKET_RANGE, the
teacher told each row's racket) and of the inversion, so a racket identified on the robot
needs no retraining. k_w is not an input: the teacher's rackets had it tied to k_v by the
rigid-ball tie (RacketParams, k_w = 1500 k_v / 0.4), as the identification assumes.

The net has ``layers`` tanh hidden layers and a linear output; its inputs and outputs are
normalized with the training set's means and scales, folded into the first and last
weights when loaded. The incoming spin is the request's ``ball_spin`` (zero when it has
none: the planner node gives the prediction's spin or its estimate, ``spin_source``).

A plan is refused (NoSolution) like the physics planner's: a target off the opponent's half,
a hit point not on the robot's side or inside the table; then a racket speed over
``max_racket_speed``, a ball that would not approach the face, or a planned apex over
``max_apex_height``. The plan's ``predicted_landing`` is the target, its ``flight_time``
and ``apex_height`` the net's.

Model file ``pp-distilled-cascade/2``: one ``.npz`` with ``w0``, ``b0``, ``w1``, ...
(weights (n_in, n_out)), ``x_mean``, ``x_scale``, ``y_mean``, ``y_scale`` and the metadata
(JSON: inputs, outputs, layers, the teacher, data seeds, validation figures), and a
``.json`` copy of the metadata beside it. A ``/1`` file (a net without the racket inputs)
is refused.
"""

import math
from dataclasses import replace
from pathlib import Path
from typing import Dict, List, Optional, Union

import numpy as np

from pp_common.config import find_config_file
from pp_common.model_files import open_model_file, save_model_file
from pp_physics.params import BallParams, RacketParams, RESTITUTION_REFERENCE_SPEED, \
    TableParams
from pp_racket.base import NoSolution, Planner, PlannerConfig, RacketPlan, SPEED_FREE, \
    StrikeRequest
from pp_racket.impact import face_direction_floats
from pp_racket.outgoing import FLIGHT_TIME_RANGE

MODEL_FORMAT = 'pp-distilled-cascade/2'
_FORMAT_WITHOUT_RACKET = 'pp-distilled-cascade/1'
MODEL_FILE = 'models/cascade_distilled.npz'
#: the request's numbers the planner reads, in order (table frame, SI units)
INPUTS = ('hit_x', 'hit_y', 'hit_z', 'target_x', 'target_y', 'v_in_x', 'v_in_y', 'v_in_z',
          'w_in_x', 'w_in_y', 'w_in_z')
#: the racket's numbers the planner reads (PlannerConfig.racket: k_e [-], k_v [-],
#: k_e_slope [s/m]; k_w tied to k_v)
RACKET_INPUTS = ('racket_k_e', 'racket_k_v', 'racket_k_e_slope')
#: the numbers a plan depends on: the request's and the racket's (the trainer's rows)
PLAN_INPUTS = INPUTS + RACKET_INPUTS
#: the net's inputs: PLAN_INPUTS and the closed-form flight (:func:`prior`)
NET_INPUTS = PLAN_INPUTS + ('prior_t', 'prior_vx', 'prior_vy', 'prior_vz')
#: the rackets of the teacher data (pp_bringup.distill_data), uniform in each coefficient:
#: (low, high) of k_e [-], k_v [-], k_e_slope [s/m]; the planner extrapolates outside
RACKET_RANGE = {'k_e': (0.62, 0.90), 'k_v': (0.28, 0.62), 'k_e_slope': (-0.025, 0.010)}
#: the plan's numbers: the outgoing velocity, the flight time (hit to landing), the apex
OUTPUTS = ('v_out_x', 'v_out_y', 'v_out_z', 'flight_time', 'apex_height')
#: the net's outputs: OUTPUTS less the closed-form flight's (v1 - v0, T - T0, apex)
NET_OUTPUTS = ('dv_x', 'dv_y', 'dv_z', 'dt', 'apex_height')
#: [m] the closed-form flight's centre over the net top (the physics planner's rule,
#: pp_racket.physics_planner.NET_CLEARANCE)
NET_CLEARANCE = 0.20

PathLike = Union[str, Path]


def features(hit, target, v_in, w_in) -> np.ndarray:
    """The request's numbers (:data:`INPUTS`) for arrays of requests: each argument (N, 3)
    (the target's z is not used); returns (N, 11)."""
    hit, target = np.atleast_2d(hit), np.atleast_2d(target)
    return np.concatenate([hit, target[:, :2], np.atleast_2d(v_in), np.atleast_2d(w_in)],
                          axis=1)


def racket_features(racket: RacketParams) -> np.ndarray:
    """The racket's numbers (:data:`RACKET_INPUTS`), (3,)."""
    return np.array([racket.k_e, racket.k_v, racket.k_e_slope], dtype=float)


def racket_of(row, nominal: RacketParams = RacketParams()) -> RacketParams:
    """The racket of a row of RACKET_INPUTS (k_e, k_v, k_e_slope): `nominal`'s radius, k_w
    tied to k_v as in `nominal` (the rigid-ball tie)."""
    k_e, k_v, slope = (float(c) for c in row)
    return replace(nominal, k_e=k_e, k_v=k_v, k_e_slope=slope,
                   k_w=nominal.k_w * k_v / nominal.k_v)


def prior(x: np.ndarray, ball: BallParams = BallParams(),
          table: TableParams = TableParams()) -> np.ndarray:
    """The closed-form flight (stage 1) for rows x of :data:`INPUTS` (N, 11; or of
    PLAN_INPUTS, the racket columns not used): (N, 4) of
    T0 [s] and v0 [m/s], as pp_racket.outgoing computes them (float for float): the flight
    to the aim point (target, ball centre one radius up) whose closed-form height at the
    net is NET_CLEARANCE over the net top, T0 within FLIGHT_TIME_RANGE."""
    x = np.atleast_2d(x)
    k, g, r = ball.k_d, ball.gravity, ball.radius
    dx, dy, dz = x[:, 3] - x[:, 0], x[:, 4] - x[:, 1], r - x[:, 2]
    rho = np.expm1(k * (table.net_x - x[:, 0])) / np.expm1(k * dx)
    rise = table.net_height + NET_CLEARANCE - (x[:, 2] * (1.0 - rho) + rho * r)
    lo, hi = FLIGHT_TIME_RANGE
    t = np.sqrt(np.maximum(rise, 0.0) / (0.5 * g * rho * (1.0 - rho)))
    t = np.clip(np.where(rise > 0.0, t, lo), lo, hi)
    vx = np.sign(dx) * np.expm1(k * np.abs(dx)) / (k * t)
    vy = np.sign(dy) * np.expm1(k * np.abs(dy)) / (k * t)
    vz = 0.5 * g * t + dz / t
    return np.stack([t, vx, vy, vz], axis=1)


def net_rows(x: np.ndarray, y: Optional[np.ndarray] = None, ball: BallParams = BallParams(),
             table: TableParams = TableParams()):
    """(the net's inputs NET_INPUTS, and for plans y (N, 5) of OUTPUTS its targets
    NET_OUTPUTS) for rows x of PLAN_INPUTS (N, 14): what the trainer fits."""
    x = np.atleast_2d(x)
    if x.shape[1] != len(PLAN_INPUTS):
        raise ValueError(f'x: rows of the {len(PLAN_INPUTS)} PLAN_INPUTS, got {x.shape[1]} '
                         'columns')
    pr = prior(x, ball, table)
    xn = np.concatenate([np.atleast_2d(x), pr], axis=1)
    if y is None:
        return xn
    y = np.atleast_2d(y)
    yn = np.concatenate([y[:, 0:3] - pr[:, 1:4], y[:, 3:4] - pr[:, 0:1], y[:, 4:5]], axis=1)
    return xn, yn


class DistilledModel:
    """The outgoing-ball net (NET_INPUTS -> NET_OUTPUTS):
    ``y = net((x - x_mean) / x_scale) * y_scale + y_mean``,
    tanh hidden layers, linear output; ``weights`` [(w, b), ...] with w (n_in, n_out)."""

    def __init__(self, weights: List, x_mean, x_scale, y_mean, y_scale,
                 metadata: Optional[Dict[str, object]] = None) -> None:
        if not weights:
            raise ValueError('distilled cascade: no layers')
        self.weights = [(np.asarray(w, dtype=float), np.asarray(b, dtype=float))
                        for w, b in weights]
        self.x_mean, self.x_scale = np.asarray(x_mean, float), np.asarray(x_scale, float)
        self.y_mean, self.y_scale = np.asarray(y_mean, float), np.asarray(y_scale, float)
        self.metadata = dict(metadata or {})
        n_in, n_out = len(NET_INPUTS), len(NET_OUTPUTS)
        shapes_ok = (self.weights[0][0].shape[0] == n_in == self.x_mean.shape[0]
                     == self.x_scale.shape[0]
                     and self.weights[-1][0].shape[1] == n_out == self.y_mean.shape[0]
                     == self.y_scale.shape[0])
        for (w, b), (w_next, _) in zip(self.weights, self.weights[1:] + [(None, None)]):
            shapes_ok &= b.shape == (w.shape[1],)
            if w_next is not None:
                shapes_ok &= w_next.shape[0] == w.shape[1]
        if not shapes_ok:
            raise ValueError('distilled cascade: the layer shapes do not chain from '
                             f'{n_in} inputs to {n_out} outputs')
        arrays = [a for wb in self.weights for a in wb]
        arrays += [self.x_mean, self.x_scale, self.y_mean, self.y_scale]
        if not all(np.all(np.isfinite(a)) for a in arrays) or not (
                np.all(self.x_scale > 0) and np.all(self.y_scale > 0)):
            raise ValueError('distilled cascade: weights or scales not finite (or a scale '
                             '<= 0)')
        # the normalizations folded into the first and the last layer, for inference
        folded = [list(wb) for wb in self.weights]
        w, b = folded[0]
        folded[0] = [w / self.x_scale[:, None], b - (self.x_mean / self.x_scale) @ w]
        w, b = folded[-1]
        folded[-1] = [w * self.y_scale, b * self.y_scale + self.y_mean]
        self._hidden = [(w, b) for w, b in folded[:-1]]
        self._out = tuple(folded[-1])

    @property
    def n_parameters(self) -> int:
        """Weights and biases (the normalization constants not counted)."""
        return int(sum(w.size + b.size for w, b in self.weights))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The net's outputs (:data:`NET_OUTPUTS`) for its inputs x (NET_INPUTS), (18,) or
        (N, 18)."""
        h = x
        for w, b in self._hidden:
            h = np.tanh(h @ w + b)
        w, b = self._out
        return h @ w + b


def save_model(model: DistilledModel, path: PathLike) -> Path:
    """Write `model` to `path` (.npz) and its metadata to the .json beside; returns the path."""
    arrays = {'x_mean': model.x_mean, 'x_scale': model.x_scale, 'y_mean': model.y_mean,
              'y_scale': model.y_scale}
    for k, (w, b) in enumerate(model.weights):
        arrays[f'w{k}'], arrays[f'b{k}'] = w, b
    meta = dict(model.metadata, inputs=list(NET_INPUTS), outputs=list(NET_OUTPUTS),
                layers=[int(w.shape[1]) for w, _ in model.weights[:-1]],
                parameters=model.n_parameters)
    return save_model_file(path, arrays, meta, MODEL_FORMAT)


def load_model(path: PathLike) -> DistilledModel:
    """Read a model written by :func:`save_model`; ValueError names a bad or missing field
    (and says so for a ``pp-distilled-cascade/1`` file, a net without the racket inputs)."""
    try:
        with open_model_file(path, MODEL_FORMAT, 'distilled cascade') as (data, meta):
            if list(meta.get('inputs', ())) != list(NET_INPUTS) or list(
                    meta.get('outputs', ())) != list(NET_OUTPUTS):
                raise ValueError(f'inputs/outputs are not {NET_INPUTS} -> {NET_OUTPUTS}')
            n = len(meta.get('layers', ())) + 1
            weights = [(data[f'w{k}'], data[f'b{k}']) for k in range(n)]
            return DistilledModel(weights, data['x_mean'], data['x_scale'], data['y_mean'],
                                  data['y_scale'], meta)
    except ValueError as exc:
        if repr(_FORMAT_WITHOUT_RACKET) in str(exc):
            raise ValueError(f'{path}: format {_FORMAT_WITHOUT_RACKET!r} (a net without the '
                             f'racket inputs) is not {MODEL_FORMAT!r}: retrain it with '
                             '`pp train cascade`') from exc
        raise


class DistilledCascadePlanner(Planner):
    """The outgoing-ball net, then the closed-form impact inversion (free racket speed),
    both for the racket of `config` (PlannerConfig.racket)."""

    name = 'cascade'

    def __init__(self, model: DistilledModel, config: Optional[PlannerConfig] = None) -> None:
        config = config or PlannerConfig(speed_mode=SPEED_FREE)
        if config.speed_mode != SPEED_FREE:
            raise ValueError('cascade (distilled): the racket speed is planned (free speed); '
                             f'speed_mode {config.speed_mode!r} has no model')
        self.config = config
        self.model = model
        t, b = config.table, config.ball
        self._r = float(b.radius)
        racket = config.racket
        self._kv, self._ke = float(racket.k_v), float(racket.k_e)
        self._slope = float(racket.k_e_slope)
        self._b = self._kv * self._r
        # pp_racket.impact.free_speed's quadratic k1 q^2 + bq q - (v1n - v0n) = 0
        self._bq = 1.0 + self._ke - self._slope * RESTITUTION_REFERENCE_SPEED
        self._net_x, self._length = float(t.net_x), float(t.length)
        self._half_width = float(t.half_width)
        self._max_speed = float(config.max_racket_speed)
        self._max_apex = float(config.max_apex_height)
        self._k, self._g = float(b.k_d), float(b.gravity)
        if not self._k > 0.0:
            raise ValueError('cascade (distilled): the closed-form flight needs drag (k_d > 0)')
        self._net_top = float(t.net_height) + NET_CLEARANCE
        self._x = np.empty(len(NET_INPUTS))
        self._x[len(INPUTS):len(PLAN_INPUTS)] = racket_features(racket)

    def parameter_count(self) -> int:
        """Weights and biases of the net (the inversion has none)."""
        return self.model.n_parameters

    def plan(self, request: StrikeRequest) -> RacketPlan:
        """The racket for `request` (see the module docstring for what is refused)."""
        p1, target, v0 = request.hit_point, request.target, request.ball_velocity
        tx, ty = float(target[0]), float(target[1])
        hw = self._half_width               # pp_physics.geometry.on_table, in floats
        if not (self._net_x < tx <= self._length and abs(ty) <= hw):
            raise NoSolution(f'target ({tx:.2f}, {ty:.2f}) m is not on the opponent half')
        px, py, pz = float(p1[0]), float(p1[1]), float(p1[2])
        if not px < self._net_x:
            raise NoSolution(f'hit point x {px:.2f} m is not on the robot side of the net')
        if pz < self._r and 0.0 <= px and abs(py) <= hw:
            raise NoSolution(f'hit point z {pz:.3f} m is inside the table')
        w0 = request.ball_spin
        x = self._x
        x[0], x[1], x[2], x[3], x[4] = px, py, pz, tx, ty
        x[5:8] = v0
        if w0 is None:
            wx = wy = wz = 0.0
        else:
            wx, wy, wz = float(w0[0]), float(w0[1]), float(w0[2])
        x[8], x[9], x[10] = wx, wy, wz
        # stage 1, the closed-form flight (:func:`prior`, float for float)
        k, r = self._k, self._r
        dx, dy = tx - px, ty - py
        rho = math.expm1(k * (self._net_x - px)) / math.expm1(k * dx)
        rise = self._net_top - (pz * (1.0 - rho) + rho * r)
        lo, hi = FLIGHT_TIME_RANGE
        t0 = math.sqrt(rise / (0.5 * self._g * rho * (1.0 - rho))) if rise > 0.0 else lo
        t0 = min(max(t0, lo), hi)
        p_vx = math.copysign(math.expm1(k * abs(dx)) / (k * t0), dx)
        p_vy = math.copysign(math.expm1(k * abs(dy)) / (k * t0), dy)
        p_vz = 0.5 * self._g * t0 + (r - pz) / t0
        x[14], x[15], x[16], x[17] = t0, p_vx, p_vy, p_vz
        dvx, dvy, dvz, dt, apex = self.model(x).tolist()
        v1x, v1y, v1z, t_flight = p_vx + dvx, p_vy + dvy, p_vz + dvz, t0 + dt
        if apex > self._max_apex:
            raise NoSolution(f'cascade: the return rises to {apex:.3f} m, over the apex limit '
                             f'{self._max_apex:.3f} m')
        # Eq. 2 inverted (pp_racket.impact.invert_free and free_speed, in plain floats)
        v0x, v0y, v0z = float(v0[0]), float(v0[1]), float(v0[2])
        kv1 = 1.0 - self._kv
        nx, ny, nz, _ = face_direction_floats(v1x - kv1 * v0x, v1y - kv1 * v0y,
                                              v1z - kv1 * v0z, wx, wy, wz, self._b)
        v0n = v0x * nx + v0y * ny + v0z * nz
        d = v1x * nx + v1y * ny + v1z * nz - v0n
        bq = self._bq
        disc = bq * bq + 4.0 * self._slope * d
        if not math.isfinite(disc):
            raise NoSolution('cascade: the network gave a non-finite result')
        if not disc >= 0.0:
            raise NoSolution('cascade: no racket speed gives this normal velocity')
        root = bq + math.sqrt(disc)
        q = 2.0 * d / root if root != 0.0 else math.nan   # the normal impact speed
        if not q > 0.0:
            raise NoSolution('cascade: the ball would not approach the racket face')
        s = v0n + q
        if not (abs(s) <= self._max_speed and math.isfinite(s) and t_flight > 0.0):
            raise NoSolution(f'cascade: racket speed {abs(s):.2f} m/s over the limit '
                             f'{self._max_speed:.2f} m/s' if math.isfinite(s)
                             else 'cascade: the network gave a non-finite result')
        return RacketPlan.trusted(np.array([nx, ny, nz]), np.array([s * nx, s * ny, s * nz]),
                                  np.array([v1x, v1y, v1z]), np.array([tx, ty, 0.0]),
                                  t_flight, apex)


def make(config: Optional[PlannerConfig] = None) -> DistilledCascadePlanner:
    """The distilled cascade of the shipped model (config/models/cascade_distilled.npz);
    ValueError when the file is missing or `config` asks for a fixed racket speed."""
    return DistilledCascadePlanner(load_model(find_config_file(MODEL_FILE)),
                                   config or PlannerConfig(speed_mode=SPEED_FREE))
