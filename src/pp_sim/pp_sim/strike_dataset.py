"""The strike training data of paper 004 (section 3.2): random rackets against served balls.

For each served ball (:mod:`pp_sim.launcher`, all four stroke presets drawn equally, per-ball
randomized coefficients) the true state where the flight crosses the hit plane x = 0.4 m
after its bounce is taken (hit time from the truth, as ``pp bench racket`` takes it); a
random racket meets it there: a face orientation (paper 003's angles alpha, beta) uniform
in a box, moving at the fixed racket velocity (``racket_speed`` along ``swing_direction``,
PlannerConfig's defaults) or, in a free-speed set, at a random speed along its normal. The
impact is paper 003's Eq. 2 with the nominal racket coefficients (the ones the planners
assume), the return flies with the ball's own coefficients. A sample is kept when its
return first lands on the opponent's half, in a cell of the 3x3 grid that still holds fewer
than ``n_per_cell`` samples, until all nine are full (paper 004: 100 per cell, 900 per
set), and when it is on the low branch: a racket reaches most landing points with two
returns, a drive and a lob (the range first grows, then shrinks as the face opens), with
different flight times; paper 004's Part 1 maps a landing to one flight time, so only the
drive is kept (the racket opened by ``branch_step`` would send the ball further). With the
fixed racket speed, a landing next to the net is a drive only for slow incoming balls (a
fast one comes back fast); those cells fill last. Each ball gives at most one sample:
``candidates`` random rackets (and each opened by ``branch_step``) are flown at once with
a coarse RK4 (``screen_dt``); in random order the first whose coarse landing falls in an
open cell on the low branch is flown exactly (:func:`pp_physics.simulate.simulate`) and
kept if its exact landing does too. The serves are integrated with 1 ms RK4 steps (the
launcher's default is 0.5 ms; the difference is far below a millimetre) to halve their
cost.

The file (``pp-strike-data/1``, read by :func:`pp_racket.strike_data.load`, the format's
home, which pp_sim may not import) holds per sample the truth every cascade Part and LWR
are trained on: hit point and time, incoming velocity, acceleration (a central finite
difference of the true velocity, ``accel_step``) and spin, the spin class, the racket's
normal, angles, velocity and speed, the outgoing velocity and spin, the landing (ball
centre at the first bounce), the flight time t0, the reverse z trajectory
z(t0 (10 - T) / 10) - z(hit) for T = 0..9, the landing cell and the ball's own
coefficients. Everything is deterministic from the seed; the shipped models use the seeds
``pp_common.seeds.RACKET_SEEDS`` (training 3000, validation 3001, test 3002).
"""

import logging
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple, Union

import numpy as np

from pp_common.jsonio import plain
from pp_common.model_files import save_npz
from pp_physics.contacts import racket_angles_from_normal, racket_normal_from_angles, \
    racket_rebound
from pp_physics.flight import rk4_step
from pp_physics.params import BallParams, RacketParams, TableParams
from pp_physics.simulate import simulate, Trajectory
from pp_sim.flight_samples import strike_crossing
from pp_physics.randomize import CoefficientSpread
from pp_sim.launcher import Launcher, LauncherConfig, PRESETS, Serve

#: The coefficient spreads of the simulator before its calibration on real flights (C_D
#: nominal +-5 %, e 0.90-0.96, mu 0.10-0.30), which the racket data sets and models used
#: before 2026-12-24; they now use the calibrated ones (pp_physics.randomize's defaults).
PRE_CALIBRATION_SPREAD = CoefficientSpread(drag_range=None, restitution_range=(0.90, 0.96),
                                           friction_range=(0.10, 0.30))

_LOG = logging.getLogger(__name__)

FORMAT = 'pp-strike-data/1'         #: defined by pp_racket.strike_data
SPEED_MODES = ('fixed', 'free')     #: pp_racket.base.SPEED_FIXED, SPEED_FREE
REVERSE_STEPS = 10
GRID = 3

ProgressFn = Callable[[str], None]


@dataclass(frozen=True)
class StrikeDataConfig:
    """How one strike data set is drawn (SI units, ``table`` frame)."""

    n_per_cell: int = 100                       #: samples per cell of the 3x3 grid
    speed_mode: str = 'fixed'                   #: 'fixed' or 'free' (racket speed)
    racket_speed: float = 1.5                   #: [m/s] fixed mode, along swing_direction
    swing_direction: Tuple[float, float, float] = (1.0, 0.0, 0.0)
    speed_range: Tuple[float, float] = (0.25, 4.0)   #: [m/s] free mode, along the normal
    alpha_range: Tuple[float, float] = (-0.55, 0.55)  #: [rad] paper 003's alpha (yaw)
    beta_range: Tuple[float, float] = (-1.05, 0.6)    #: [rad] paper 003's beta (pitch)
    hit_x: float = 0.4                          #: [m] hit plane (paper 004: X = 400 mm)
    candidates: int = 128                       #: random rackets screened per ball
    #: [rad] a return is kept only if the racket opened by this much (beta smaller) would
    #: send the ball further: the low branch (see the module docstring)
    branch_step: float = 0.02
    screen_dt: float = 0.01                     #: [s] RK4 step of the coarse screening
    accel_step: float = 1e-3                    #: [s] half width of the acceleration's
    #: central difference
    max_serves_per_sample: int = 20             #: give up after this many serves per sample
    racket: RacketParams = field(default_factory=RacketParams)  #: nominal impact
    launcher: LauncherConfig = field(default_factory=lambda: LauncherConfig(
        preset_weights=(0.25, 0.25, 0.25, 0.25), dt=0.001))

    def __post_init__(self) -> None:
        if self.speed_mode not in SPEED_MODES:
            raise ValueError(f'speed_mode: {self.speed_mode!r} is not one of {SPEED_MODES}')
        if self.n_per_cell < 1:
            raise ValueError(f'n_per_cell: must be >= 1, got {self.n_per_cell}')
        if self.candidates < 1:
            raise ValueError(f'candidates: must be >= 1, got {self.candidates}')
        for name in ('speed_range', 'alpha_range', 'beta_range'):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f'{name}: must be (low, high) with low <= high')
        if self.speed_range[0] < 0.0:
            raise ValueError('speed_range: speeds must be >= 0')
        if not np.linalg.norm(self.swing_direction) > 0.0:
            raise ValueError('swing_direction: must be non-zero')
        if not (self.screen_dt > 0.0 and self.accel_step > 0.0 and self.branch_step > 0.0):
            raise ValueError('screen_dt, accel_step, branch_step: must be > 0')


@dataclass
class Incoming:
    """A served ball's true state at the hit plane."""

    serve: Serve
    t: float
    p: np.ndarray
    v: np.ndarray
    w: np.ndarray
    a: np.ndarray


def incoming_at_hit_plane(serve: Serve, hit_x: float, accel_step: float) -> Optional[Incoming]:
    """The true state where the serve crosses x = hit_x after its bounce (the crossing as
    ``pp bench racket`` finds it), with the acceleration by central difference; None when
    it does not cross there or crosses within 2 accel_step of its bounce."""
    traj = serve.trajectory
    c = strike_crossing(traj, hit_x)
    if c is None:
        return None
    t = float(c['t'])
    bounce_t = max(e.t for e in traj.bounces if e.side == 'robot' and e.t <= t)
    if t - 2.0 * accel_step <= bounce_t or t + accel_step > traj.t[-1]:
        return None
    p, v, w = traj.state_at(t, serve.ball)
    _, v_minus, _ = traj.state_at(t - accel_step, serve.ball)
    _, v_plus, _ = traj.state_at(t + accel_step, serve.ball)
    return Incoming(serve, t, p, v, w, (v_plus - v_minus) / (2.0 * accel_step))


def cell_of(x: float, y: float, table: TableParams) -> int:
    """Cell of the 3x3 grid of the opponent's half (pp_racket.strike_data.cell_of's order:
    row from the net, column from +y), or -1."""
    fx = (x - table.net_x) / (table.length - table.net_x)
    fy = (table.half_width - y) / table.width
    if not (0.0 <= fx <= 1.0 and 0.0 <= fy <= 1.0):
        return -1
    return min(GRID - 1, int(fx * GRID)) * GRID + min(GRID - 1, int(fy * GRID))


def screen(p: np.ndarray, v: np.ndarray, w: np.ndarray, ball: BallParams, table: TableParams,
           dt: float, t_max: float = 2.5) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coarse first contact of many returns from one point: cell (K,), time (K,) and
    point (K, 2) where each comes down through z = radius.

    RK4 steps of `dt` on all K returns at once until each comes down through z = radius
    (cell of the crossing, -1 off the opponent's half) or crosses the net plane low (cell
    -1, point nan).
    """
    k = v.shape[0]
    pos = np.repeat(p[None, :], k, axis=0)
    vel, spin = v.copy(), w.copy()
    cell = np.full(k, -1)
    t_land = np.full(k, math.nan)
    xy = np.full((k, 2), math.nan)
    alive = np.ones(k, dtype=bool)
    r, net_top = ball.radius, table.net_height + ball.radius
    t = 0.0
    while alive.any() and t < t_max:
        idx = np.flatnonzero(alive)
        p0 = pos[idx]
        p1, v1, w1 = rk4_step(p0, vel[idx], spin[idx], dt, ball)
        t += dt
        net = (p0[:, 0] < table.net_x) & (p1[:, 0] >= table.net_x)
        s_net = (table.net_x - p0[:, 0]) / np.where(net, p1[:, 0] - p0[:, 0], 1.0)
        z_net = p0[:, 2] + s_net * (p1[:, 2] - p0[:, 2])
        hit_net = net & (z_net < net_top)
        down = (p1[:, 2] < r) & ~hit_net
        s = (p0[:, 2] - r) / np.where(down, p0[:, 2] - p1[:, 2], 1.0)
        for j in np.flatnonzero(down):
            x = p0[j, 0] + s[j] * (p1[j, 0] - p0[j, 0])
            y = p0[j, 1] + s[j] * (p1[j, 1] - p0[j, 1])
            cell[idx[j]] = cell_of(x, y, table)
            t_land[idx[j]] = t - dt + s[j] * dt
            xy[idx[j]] = (x, y)
        alive[idx[down | hit_net]] = False
        pos[idx], vel[idx], spin[idx] = p1, v1, w1
    return cell, t_land, xy


def _random_rackets(rng: np.random.Generator, cfg: StrikeDataConfig):
    """K random rackets: angles (K, 2), speeds (K,)."""
    k = cfg.candidates
    angles = np.column_stack([rng.uniform(*cfg.alpha_range, size=k),
                              rng.uniform(*cfg.beta_range, size=k)])
    if cfg.speed_mode == 'free':
        speeds = rng.uniform(*cfg.speed_range, size=k)
    else:
        speeds = np.full(k, float(cfg.racket_speed))
    return angles, speeds


def _rackets(angles: np.ndarray, speeds: np.ndarray, cfg: StrikeDataConfig):
    """Normals (K, 3) and velocities (K, 3) of rackets at `angles` moving at `speeds`."""
    normals = np.array([racket_normal_from_angles(a, b) for a, b in angles])
    if cfg.speed_mode == 'free':
        return normals, normals * speeds[:, None]
    d = np.asarray(cfg.swing_direction, dtype=float)
    return normals, speeds[:, None] * (d / np.linalg.norm(d))[None, :]


def _sample_row(inc: Incoming, normal, vel, speed, v1, w1, ret: Trajectory, landing_event,
                cell: int) -> Dict[str, object]:
    t0 = float(landing_event.t - inc.t)
    steps = (REVERSE_STEPS - np.arange(REVERSE_STEPS)) / REVERSE_STEPS
    dz = np.empty(REVERSE_STEPS)
    landing = np.asarray(landing_event.position, dtype=float)
    dz[0] = landing[2] - inc.p[2]
    for i in range(1, REVERSE_STEPS):
        p, _, _ = ret.state_at(inc.t + t0 * steps[i], inc.serve.ball)
        dz[i] = p[2] - inc.p[2]
    ball, table = inc.serve.ball, inc.serve.table
    return {
        'spin_class': PRESETS.index(inc.serve.preset), 'hit_time': inc.t, 'hit': inc.p,
        'v_in': inc.v, 'a_in': inc.a, 'w_in': inc.w, 'normal': normal,
        'angles': np.array(racket_angles_from_normal(normal)), 'racket_velocity': vel,
        'racket_speed': speed, 'v_out': v1, 'w_out': w1, 'landing': landing,
        'flight_time': t0, 'dz_reverse': dz, 'cell': cell,
        'coefficients': np.array([ball.drag_coefficient, ball.magnus_coefficient,
                                  ball.spin_decay, table.restitution, table.friction]),
    }


def _try_ball(inc: Incoming, cfg: StrikeDataConfig, rng: np.random.Generator,
              counts: np.ndarray, stats: Dict[str, int]) -> Optional[Dict[str, object]]:
    """One sample from this ball (a racket whose return lands in an open cell on the low
    branch), or None."""
    ball, table = inc.serve.ball, inc.serve.table
    angles, speeds = _random_rackets(rng, cfg)
    k = len(speeds)
    # each racket and the same racket opened by branch_step (beta smaller: face turned up)
    opened = angles - np.array([0.0, cfg.branch_step])
    normals, vels = _rackets(np.concatenate([angles, opened]), np.concatenate([speeds, speeds]),
                             cfg)
    out = [racket_rebound(inc.v, inc.w, n, vr, cfg.racket, ball) for n, vr in zip(normals, vels)]
    v1s = np.array([o[0] for o in out])
    w1s = np.array([o[1] for o in out])
    cells, t_land, xy = screen(inc.p, v1s, w1s, ball, table, cfg.screen_dt)
    stats['candidates'] += k
    reach = np.hypot(*(xy - inc.p[:2]).T)
    low = reach[k:] > reach[:k]         # nan (no landing) compares False
    cells, t_land = cells[:k], t_land[:k]
    open_cells = (cells >= 0) & (counts[np.maximum(cells, 0)] < cfg.n_per_cell)
    stats['high_branch'] += int(np.sum(open_cells & ~low))
    for j in np.flatnonzero(open_cells & low)[:3]:
        stats['exact_flights'] += 1
        ret = simulate(inc.p, v1s[j], w1s[j], ball, table, t_max=float(t_land[j]) + 0.2,
                       t0=inc.t)
        first = ret.events[0]
        if first.kind != 'bounce' or first.side != 'opponent':
            continue
        cell = cell_of(first.position[0], first.position[1], table)
        if cell < 0 or counts[cell] >= cfg.n_per_cell:
            continue
        return _sample_row(inc, normals[j], vels[j], float(speeds[j]), v1s[j], w1s[j], ret,
                           first, cell)
    return None


Arrays = Dict[str, np.ndarray]


def generate_dataset(cfg: StrikeDataConfig, seed: int,
                     progress: Optional[ProgressFn] = None) -> Tuple[Arrays, Dict[str, object]]:
    """Draw one data set; returns (arrays, metadata) in the file's layout."""
    t_start = time.perf_counter()
    launcher = Launcher(cfg.launcher, seed=seed)
    rng = np.random.default_rng([seed, 7])
    n_cells = GRID * GRID
    counts = np.zeros(n_cells, dtype=int)
    rows: List[Dict[str, object]] = []
    stats = {'serves': 0, 'no_crossing': 0, 'candidates': 0, 'high_branch': 0,
             'exact_flights': 0}
    max_serves = cfg.max_serves_per_sample * cfg.n_per_cell * n_cells
    while counts.min() < cfg.n_per_cell:
        if stats['serves'] >= max_serves:
            raise RuntimeError(f'strike data: only {counts.tolist()} samples per cell after '
                               f'{stats["serves"]} serves; widen the racket ranges')
        serve = launcher.serve()
        stats['serves'] += 1
        inc = incoming_at_hit_plane(serve, cfg.hit_x, cfg.accel_step)
        if inc is None:
            stats['no_crossing'] += 1
            continue
        row = _try_ball(inc, cfg, rng, counts, stats)
        if row is None:
            continue
        rows.append(row)
        counts[row['cell']] += 1
        if progress and len(rows) % 100 == 0:
            progress(f'seed {seed}: {len(rows)}/{cfg.n_per_cell * n_cells} samples, '
                     f'{stats["serves"]} serves, per cell {counts.tolist()}')
    arrays = {name: np.array([r[name] for r in rows]) for name in rows[0]}
    meta = {
        'format': FORMAT, 'generator': __name__, 'seed': int(seed), 'n': len(rows),
        'spin_classes': list(PRESETS), 'speed_mode': cfg.speed_mode,
        'config': _config_dict(cfg), **stats,
        'samples_per_spin_class': np.bincount(arrays['spin_class'],
                                              minlength=len(PRESETS)).tolist(),
        'generation_time_s': round(time.perf_counter() - t_start, 2),
    }
    if cfg.speed_mode == 'fixed':
        meta['racket_speed'] = float(cfg.racket_speed)
        meta['swing_direction'] = [float(x) for x in np.asarray(cfg.swing_direction)
                                   / np.linalg.norm(cfg.swing_direction)]
    return arrays, meta


def _config_dict(cfg: StrikeDataConfig) -> Dict[str, object]:
    d = asdict(cfg)
    d['launcher'] = {'presets': list(cfg.launcher.presets),
                     'preset_weights': list(cfg.launcher.preset_weights),
                     'randomize': cfg.launcher.randomize}
    return plain(d)


def generate(n_per_cell: int, seed: int, speed_mode: str, out: Union[str, Path],
             config: Optional[StrikeDataConfig] = None,
             progress: Optional[ProgressFn] = None) -> Path:
    """Generate a strike data set of `n_per_cell` samples per landing cell into `out` (.npz,
    format ``pp-strike-data/1``); returns the path. `config` gives everything else (its
    n_per_cell and speed_mode are replaced by the arguments)."""
    from dataclasses import replace
    out = Path(out)
    if out.suffix != '.npz':
        raise ValueError(f'out: a strike data file ends in .npz, got {out}')
    cfg = replace(config or StrikeDataConfig(), n_per_cell=int(n_per_cell),
                  speed_mode=speed_mode)
    arrays, meta = generate_dataset(cfg, int(seed), progress)
    save_npz(out, arrays, meta)
    _LOG.info('%s: %d samples from %d serves in %.1f s', out, meta['n'], meta['serves'],
              meta['generation_time_s'])
    return out
