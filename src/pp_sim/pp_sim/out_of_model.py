"""The out-of-model truth: flights whose physics no predictor shares (`--truth out-of-model`).

The predictors model ``a = g - k_d |v| v + k_m (w x v)`` with constant coefficients and
constant spin, and the table bounce of :mod:`pp_physics.contacts` (fixed e, mu; paper002 a
linear map). This truth differs in every part, with its own integrator (fixed-step RK4 on
the 9-state, the bounce time refined by bisection); the laws, their values and why each
differs are in docs/SIM.md, "Out-of-model truth". The configuration was fixed before any
predictor was scored on it and is never tuned on predictor results.

* Drag: ``C_D(Re, S) = C_D0(Re) + dC_D S^2 / (S^2 + S_D^2)``, C_D0 the smooth-sphere
  correlation of Morrison (2013), S = r |w| / |v| the spin ratio.
* Lift: ``C_L(S) = S / (a + b S)`` (saturating, not proportional to |w|), along w x v.
* Spin decay: ``dw/dt = -c |v| w``.
* Rebound: ``e = e0 - e1 |v_n|`` (falls with impact speed), a grip-slip friction law with a
  tangential restitution of the contact point, spin about the normal damped, and the
  table normal tilted at random per bounce (surface scatter).
* Observations: 178 Hz, stamp jitter, dropped frames (single and bursts), outliers.

The serves come from :class:`pp_sim.launcher.Launcher` (so they look like the in-model
ones); each launch state is flown with these laws and kept only if it bounces as the
launcher's rule asks (once on the robot's half, nothing else first).
"""

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from pp_physics.geometry import side_of
from pp_physics.params import BallParams, TableParams
from pp_physics.simulate import (EVENT_BOUNCE, EVENT_END, EVENT_FLOOR, EVENT_NET, Event,
                                 MIN_BOUNCE_SPEED, Trajectory)
from pp_common.jsonio import plain, write_json
from pp_common.trajectory_io import ObservedTrajectory
from pp_sim.flight_samples import (add_dense_truth, anisotropic_noise, meta_path,
                                   sample_truth, strike_crossing,
                                   write_observations_and_truth)
from pp_sim.launcher import ballistic_velocity, Launcher, Serve

State = Tuple[float, ...]   # (px, py, pz, vx, vy, vz, wx, wy, wz)
_BISECT_ITERATIONS = 40
#: the serves the launcher may draw per kept flight before the generator gives up
MAX_DRAWS_PER_FLIGHT = 50
#: aim corrections of a serve (the launcher's shooting, with these laws) and the miss of
#: the first bounce that ends them [m]
AIM_ITERATIONS = 8
AIM_TOLERANCE = 0.02


@dataclass(frozen=True)
class FlightLaw:
    """Aerodynamics of the out-of-model ball (SI)."""

    kinematic_viscosity: float = 1.5e-5   #: nu of air at 20 degC [m^2/s] (Re = |v| D / nu)
    cd_spin_rise: float = 0.15            #: dC_D: C_D rise from S = 0 to large S [-]
    cd_spin_scale: float = 0.30           #: S_D: spin ratio of half the rise [-]
    lift_a: float = 1.6                   #: C_L = S / (a + b S): 1/a is the slope at S = 0
    lift_b: float = 2.5                   #: 1/b is the plateau at large S
    spin_decay: float = 0.05              #: c in dw/dt = -c |v| w [1/m] (2 s at 10 m/s)
    drag_rel: float = 0.05                #: per-ball scale of C_D, U(1 - rel, 1 + rel)
    lift_rel: float = 0.10                #: per-ball scale of C_L


@dataclass(frozen=True)
class ReboundLaw:
    """The out-of-model table bounce."""

    e0: float = 0.97                      #: e = e0 - e1 |v_n| [-]
    e1: float = 0.02                      #: [s/m]
    e_range: Tuple[float, float] = (0.75, 0.97)   #: clip of e
    e0_spread: float = 0.01               #: per-ball e0 + U(-spread, spread)
    friction: Tuple[float, float] = (0.16, 0.28)  #: per-ball Coulomb mu, uniform
    tangential_restitution: float = 0.10  #: e_x: a gripping contact point leaves at -e_x s
    normal_spin_loss: float = 0.10        #: share of the spin about the normal lost
    tilt_sd: float = 0.3                  #: table normal tilt per bounce and axis, SD [deg]


@dataclass(frozen=True)
class ObservationEffects:
    """What the out-of-model cameras do to the observations (its own noise, fixed with the
    rest: the in-model default noise was later calibrated on real data, this stays)."""

    fps: float = 178.0                    #: frame rate of the real sets [Hz]
    noise_along: float = 0.003            #: RMS noise along the velocity [m]
    noise_across: float = 0.001           #: RMS noise across the velocity [m]
    stamp_jitter: float = 0.0002          #: RMS stamp error against the exposure [s]
    drop_rate: float = 0.02               #: share of frames lost one at a time
    burst_rate: float = 0.005             #: per frame, the start of a burst of lost frames
    burst_length: Tuple[int, int] = (2, 8)    #: frames per burst, uniform (inclusive)
    outlier_rate: float = 0.01            #: share of frames with an outlier position
    outlier_size: Tuple[float, float] = (0.02, 0.06)  #: outlier offset [m], random direction


@dataclass(frozen=True)
class OutOfModelConfig:
    """The whole out-of-model truth (fixed; see docs/SIM.md)."""

    flight: FlightLaw = field(default_factory=FlightLaw)
    rebound: ReboundLaw = field(default_factory=ReboundLaw)
    observation: ObservationEffects = field(default_factory=ObservationEffects)
    dt: float = 0.00025                   #: RK4 step [s]
    t_max: float = 3.0                    #: [s]
    max_range: float = 3.0                #: [m] outside the table footprint: end


@dataclass(frozen=True)
class BallCoefficients:
    """One ball's draw of the out-of-model coefficients."""

    drag_scale: float = 1.0
    lift_scale: float = 1.0
    e0: float = 0.97
    friction: float = 0.22

    @staticmethod
    def draw(cfg: OutOfModelConfig, rng: Optional[np.random.Generator]
             ) -> 'BallCoefficients':
        """Per-ball coefficients (rng None: the nominal ones)."""
        f, r = cfg.flight, cfg.rebound
        if rng is None:
            return BallCoefficients(1.0, 1.0, r.e0, 0.5 * sum(r.friction))
        return BallCoefficients(
            float(1.0 + rng.uniform(-f.drag_rel, f.drag_rel)),
            float(1.0 + rng.uniform(-f.lift_rel, f.lift_rel)),
            float(r.e0 + rng.uniform(-r.e0_spread, r.e0_spread)),
            float(rng.uniform(*r.friction)))


def morrison_cd(re: float) -> float:
    """Smooth-sphere drag coefficient at Reynolds number `re` (Morrison 2013 correlation)."""
    re = max(re, 1e-6)
    x = re / 263000.0
    return (24.0 / re + 2.6 * (re / 5.0) / (1.0 + (re / 5.0) ** 1.52)
            + 0.411 * x ** -7.94 / (1.0 + x ** -8.0) + 0.25 * (re / 1e6) / (1.0 + re / 1e6))


def drag_coefficient(speed: float, spin: float, law: FlightLaw, radius: float) -> float:
    """C_D(Re, S) of the out-of-model ball at `speed` [m/s] and spin rate `spin` [rad/s]."""
    s = radius * spin / max(speed, 1e-9)
    return (morrison_cd(speed * 2.0 * radius / law.kinematic_viscosity)
            + law.cd_spin_rise * s * s / (s * s + law.cd_spin_scale ** 2))


def lift_coefficient(speed: float, spin: float, law: FlightLaw, radius: float) -> float:
    """C_L(S) = S / (a + b S) of the out-of-model ball."""
    s = radius * spin / max(speed, 1e-9)
    return s / (law.lift_a + law.lift_b * s)


class OutOfModelFlight:
    """Flies one ball with the out-of-model laws (`fly`), bounces drawn from `rng`."""

    def __init__(self, cfg: OutOfModelConfig, coeffs: BallCoefficients,
                 rng: np.random.Generator, ball: BallParams = BallParams(),
                 table: TableParams = TableParams()):
        self.cfg, self.coeffs, self.rng = cfg, coeffs, rng
        self.ball, self.table = ball, table
        self._q = ball.air_density * ball.area / (2.0 * ball.mass)   # rho A / (2 m) [1/m]

    def derivative(self, s: State) -> State:
        """d/dt of the 9-state."""
        law, r = self.cfg.flight, self.ball.radius
        vx, vy, vz, wx, wy, wz = s[3:9]
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        spin = math.sqrt(wx * wx + wy * wy + wz * wz)
        q = self._q * speed
        cd = self.coeffs.drag_scale * drag_coefficient(speed, spin, law, r)
        ax, ay, az = -q * cd * vx, -q * cd * vy, -self.ball.gravity - q * cd * vz
        if spin > 0.0:
            cl = self.coeffs.lift_scale * lift_coefficient(speed, spin, law, r) / spin
            ax += q * cl * (wy * vz - wz * vy)
            ay += q * cl * (wz * vx - wx * vz)
            az += q * cl * (wx * vy - wy * vx)
        d = -law.spin_decay * speed
        return (vx, vy, vz, ax, ay, az, d * wx, d * wy, d * wz)

    def step(self, s: State, h: float) -> State:
        """One classical RK4 step of length `h`."""
        k1 = self.derivative(s)
        k2 = self.derivative(tuple(a + 0.5 * h * b for a, b in zip(s, k1)))
        k3 = self.derivative(tuple(a + 0.5 * h * b for a, b in zip(s, k2)))
        k4 = self.derivative(tuple(a + h * b for a, b in zip(s, k3)))
        return tuple(a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                     for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4))

    def rebound(self, v: np.ndarray, w: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Velocity and spin after a table bounce (a fresh surface tilt from the rng)."""
        law, r = self.cfg.rebound, self.ball.radius
        tilt = np.radians(law.tilt_sd) * self.rng.normal(size=2)
        n = np.array([tilt[0], tilt[1], 1.0])
        n /= np.linalg.norm(n)
        vn = float(v @ n)
        vt = v - vn * n
        e = float(np.clip(self.coeffs.e0 - law.e1 * abs(vn), *law.e_range))
        slip = vt + r * np.cross(w, -n)             # velocity of the contact point
        # hollow sphere: an impulse J changes the slip by (1 + m r^2 / I) J / m = 5/2 J / m
        grip = -(1.0 + law.tangential_restitution) * slip / 2.5
        limit = self.coeffs.friction * (1.0 + e) * abs(vn)
        norm = float(np.linalg.norm(grip))
        dv = grip if norm <= limit or norm == 0.0 else grip * (limit / norm)
        v1 = vt + dv - e * vn * n
        w1 = w + 1.5 / r * np.cross(dv, n)
        w1 = w1 - law.normal_spin_loss * float(w1 @ n) * n
        return v1, w1

    def fly(self, p0, v0, w0) -> Trajectory:
        """The flight from a launch state until the floor, the net, a stop or t_max."""
        cfg, tb, r = self.cfg, self.table, self.ball.radius
        s: State = tuple(float(x) for x in (*p0, *v0, *w0))
        t = 0.0
        ts, states, events = [t], [s], []
        passed_table = False
        while True:
            n = self.step(s, cfg.dt)
            h = cfg.dt
            x, y, z = n[0:3]
            on = 0.0 <= x <= tb.length and abs(y) <= tb.half_width
            if n[2] < r and s[2] >= r and s[5] < 0.0 and on:
                h, n = self._contact(s, cfg.dt)
                v1, w1 = self.rebound(np.array(n[3:6]), np.array(n[6:9]))
                events.append(self._event(EVENT_BOUNCE, t + h, n, v1, w1))
                t += h
                n = (*n[0:3], *v1.tolist(), *w1.tolist())
                ts.append(t)
                states.append(n)
                s = n
                if v1[2] < MIN_BOUNCE_SPEED:
                    events.append(self._event(EVENT_END, t, n, detail='at_rest'))
                    break
                continue
            if (s[0] - tb.net_x) * (n[0] - tb.net_x) <= 0.0 and s[0] != n[0]:
                a = (tb.net_x - s[0]) / (n[0] - s[0])
                yc, zc = s[1] + a * (n[1] - s[1]), s[2] + a * (n[2] - s[2])
                if abs(yc) <= tb.net_half_length and -r < zc < tb.net_height + r:
                    events.append(self._event(EVENT_NET, t + a * h, n))
                    break
            t += h
            ts.append(t)
            states.append(n)
            s = n
            passed_table |= z < 0.0 and not on
            if passed_table and z <= tb.floor_z + r:
                events.append(self._event(EVENT_FLOOR, t, n))
                break
            if (abs(x - 0.5 * tb.length) > 0.5 * tb.length + cfg.max_range
                    or abs(y) > tb.half_width + cfg.max_range or z > 10.0):
                events.append(self._event(EVENT_END, t, n, detail='out_of_range'))
                break
            if t >= cfg.t_max:
                events.append(self._event(EVENT_END, t, n, detail='t_max'))
                break
        a = np.array(states)
        return Trajectory(np.array(ts), a[:, 0:3], a[:, 3:6], a[:, 6:9], events)

    def _contact(self, s: State, h: float) -> Tuple[float, State]:
        """(sub-step, state) at which the centre comes down to z = r (bisection)."""
        lo, hi, s_lo = 0.0, h, s
        for _ in range(_BISECT_ITERATIONS):
            mid = 0.5 * (lo + hi)
            m = self.step(s, mid)
            if m[2] >= self.ball.radius:
                lo, s_lo = mid, m
            else:
                hi = mid
        return lo, s_lo

    def _event(self, kind: str, t: float, s: State, v1=None, w1=None,
               detail: str = '') -> Event:
        v, w = np.array(s[3:6]), np.array(s[6:9])
        return Event(kind, float(t), np.array(s[0:3]), v, w,
                     v if v1 is None else v1, w if w1 is None else w1,
                     side_of(s[0], self.table), detail)


def drag_free_landing(p0: np.ndarray, v0: np.ndarray, z: float, g: float) -> np.ndarray:
    """Where a drag-free ball launched at (p0, v0) comes down through height `z`."""
    a, b, c = -0.5 * g, v0[2], p0[2] - z
    t = (-b - math.sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a)
    return np.array([p0[0] + v0[0] * t, p0[1] + v0[1] * t, z])


def aim_serve(serve: Serve, flight: OutOfModelFlight) -> Optional[Tuple[np.ndarray, Trajectory]]:
    """(launch velocity, flight) whose first bounce meets the serve's aim point with these
    laws (the launcher's over-relaxed shooting, same speed and spin), or None."""
    g, target = flight.ball.gravity, serve.aim
    speed = float(np.linalg.norm(serve.v0))
    v0 = serve.v0
    aim = drag_free_landing(serve.p0, v0, target[2], g)
    for _ in range(AIM_ITERATIONS):
        traj = flight.fly(serve.p0, v0, serve.w0)
        first = traj.events[0]
        if first.kind != EVENT_BOUNCE:
            return None
        miss = first.position[:2] - target[:2]
        if np.linalg.norm(miss) < AIM_TOLERANCE:
            return v0, traj
        aim[:2] -= 1.4 * miss
        v0 = ballistic_velocity(serve.p0, aim, speed, g)
        if v0 is None:
            return None
    return None


def observe(traj: Trajectory, effects: ObservationEffects, noise_along: float,
            noise_across: float, start_x: float, end_x: float,
            rng: np.random.Generator) -> Tuple[np.ndarray, np.ndarray, Dict[str, int]]:
    """Stamps, observed positions and effect counts of one flight.

    Frames at `effects.fps` (random phase) while start_x >= x >= end_x (never again once
    behind end_x); dropped frames removed; the anisotropic noise of the in-model set; then
    outliers; the stamps get their jitter last (the position is where the ball was at the
    exposure, the stamp says a little off), kept increasing.
    """
    period = 1.0 / effects.fps
    times = np.arange(rng.uniform(0.0, period), traj.t[-1], period)
    p, v, _ = sample_truth(traj, times)
    keep = (p[:, 0] >= end_x) & (p[:, 0] <= start_x) & ~(np.cumsum(p[:, 0] < end_x) > 0)
    frames = len(times)
    window = int(np.count_nonzero(keep))
    lost = rng.random(frames) < effects.drop_rate
    single = int(np.count_nonzero(lost & keep))
    starts = np.nonzero(rng.random(frames) < effects.burst_rate)[0]
    lo, hi = effects.burst_length
    for i in starts:
        lost[i:i + int(rng.integers(lo, hi + 1))] = True
    dropped = int(np.count_nonzero(lost & keep))
    keep &= ~lost
    times, p, v = times[keep], p[keep], v[keep]
    k = len(times)
    p = p + anisotropic_noise(v, noise_along, noise_across, rng)
    out = rng.random(k) < effects.outlier_rate
    m = int(np.count_nonzero(out))
    direction = rng.normal(size=(m, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    p[out] += direction * rng.uniform(*effects.outlier_size, (m, 1))
    stamps = times + rng.normal(0.0, effects.stamp_jitter, k)
    stamps = np.maximum.accumulate(stamps)
    stamps[1:] = np.maximum(stamps[1:], stamps[:-1] + 1e-6)   # strictly increasing
    return stamps, p, {'frames': window,
                       'dropped_single': single, 'dropped': dropped, 'outliers': m}


def generate_out_of_model(gen, out, progress=None) -> Dict[str, object]:
    """`pp sim generate --truth out-of-model`: `gen` (a pp_sim.dataset.GeneratorConfig) into
    `out` with the in-model layout (CSV, .truth.npz, .meta.json); returns the meta."""
    cfg = gen.out_of_model or OutOfModelConfig()
    out = Path(out)
    launcher = Launcher(gen.launcher, seed=gen.seed)
    phys_rng = np.random.default_rng([gen.seed, 2])
    obs_rng = np.random.default_rng([gen.seed, 3])
    o = gen.observation
    observed: List[ObservedTrajectory] = []
    metas: List[Dict[str, object]] = []
    dense = {'traj_id': [], 't': [], 'p': [], 'v': [], 'w': []}
    draws = 0
    for tid in range(gen.n):
        for _ in range(MAX_DRAWS_PER_FLIGHT):
            serve = launcher.serve()
            draws += 1
            coeffs = BallCoefficients.draw(cfg, phys_rng if gen.launcher.randomize else None)
            flight = OutOfModelFlight(cfg, coeffs, phys_rng, gen.launcher.nominal_ball,
                                      gen.launcher.nominal_table)
            shot = aim_serve(serve, flight)
            if shot is not None and launcher._valid(shot[1], flight.table):
                v0, traj = shot
                break
        else:
            raise RuntimeError(f'out-of-model: no valid flight in {MAX_DRAWS_PER_FLIGHT} '
                               'serves; check the launcher settings')
        t, p, counts = observe(traj, cfg.observation, cfg.observation.noise_along,
                               cfg.observation.noise_across,
                               o.start_x, o.end_x, obs_rng)
        observed.append(ObservedTrajectory(tid, t, p))
        metas.append(_trajectory_meta(tid, serve, v0, coeffs, traj, gen.strike_x, counts))
        add_dense_truth(dense, tid, traj, gen.truth_rate)
        if progress is not None:
            progress(tid + 1, gen.n)
    write_observations_and_truth(out, observed, dense)
    meta = {
        'format': 'pp-sim-dataset/1', 'truth': 'out-of-model',
        'n': gen.n, 'seed': gen.seed, 'strike_x': gen.strike_x, 'truth_rate': gen.truth_rate,
        'observation': {'noise_along': cfg.observation.noise_along,
                        'noise_across': cfg.observation.noise_across,
                        'start_x': o.start_x, 'end_x': o.end_x},
        'out_of_model': plain(asdict(cfg)),
        'launcher': plain(asdict(gen.launcher)),
        'serves_drawn': draws,
        'trajectories': metas,
    }
    write_json(meta_path(out), meta)
    return meta


def _trajectory_meta(tid, serve, v0, coeffs, traj, strike_x, counts):
    """The per-trajectory truth summary of the meta file (as pp_sim.dataset's)."""
    end = traj.events[-1]
    return {
        'traj_id': tid, 'preset': serve.preset,
        'p0': serve.p0.tolist(), 'v0': v0.tolist(), 'w0': serve.w0.tolist(),
        'v0_launcher': serve.v0.tolist(), 'speed': float(np.linalg.norm(v0)),
        'spin_rate': float(np.linalg.norm(serve.w0)),
        'coefficients': asdict(coeffs), 'aim': serve.aim.tolist(),
        'bounces': [{'t': float(e.t), 'point': [float(x) for x in e.position], 'side': e.side,
                     'impact_speed': float(-e.velocity[2]),
                     'restitution': float(-e.velocity_after[2] / e.velocity[2])}
                    for e in traj.events if e.kind == EVENT_BOUNCE],
        'end': {'kind': end.kind, 't': float(end.t), 'detail': end.detail},
        'observation': counts,
        'strike': strike_crossing(traj, strike_x),
    }
