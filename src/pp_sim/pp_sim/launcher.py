"""Ball launcher: serves balls from the opponent's side toward the robot.

Like a ball machine (paper 004 used one) and like human strokes: each ball gets a stroke
preset (topspin, backspin, no-spin, sidespin), a speed and a spin rate from distributions
calibrated to recorded human play (incoming speed before the bounce median about 7 m/s,
p10 5, p90 11; spin median about 200 rad/s, p90 about 400; vertical restitution median
0.93-0.94: `pp sim stats` prints the comparison), a launch point behind and above the
opponent's end and a randomized aim point on the robot's half. With ``bounces = 2`` the
ball is a short serve instead: it bounces once on the server's half, then twice on the
robot's. The launch velocity that reaches the aim point is found by shooting with the ball's own
(randomized) physics: a drag-free ballistic guess, then over-relaxed fixed-point
corrections of the aim by the miss of the simulated bounce. A stroke too slow to reach
its aim point at all is sped up to just reach it; strokes whose shot cannot land (the
aim diverges) are redrawn after ten tries of other launch and aim points. Each ball also
gets the impact coefficients of the racket that will hit it (pp_physics.randomize.
sample_racket around ``nominal_racket``), so that no planner knows them exactly.

Spin directions for a ball moving along the horizontal unit vector u (toward the robot):
topspin is w = +omega (z x u) (the Magnus force pushes the ball down), backspin is the
opposite, sidespin is w = +-omega z (curving the ball sideways).
"""

import logging
import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

from pp_physics.params import BallParams, RacketParams, TableParams
from pp_physics.randomize import CoefficientSpread, RacketSpread, sample_ball, sample_racket
from pp_physics.simulate import simulate, Trajectory

_LOG = logging.getLogger(__name__)

PRESETS = ('topspin', 'backspin', 'nospin', 'sidespin')


@dataclass(frozen=True)
class LauncherConfig:
    """Distributions the launcher draws each ball from (SI units, `table` frame)."""

    presets: Tuple[str, ...] = PRESETS              #: stroke presets drawn from
    preset_weights: Tuple[float, ...] = (0.35, 0.25, 0.2, 0.2)
    speed_median: float = 9.4                       #: launch speed log-normal median [m/s]
    speed_log_sigma: float = 0.36                   #: log-normal sigma
    speed_range: Tuple[float, float] = (3.0, 14.0)  #: clip [m/s]
    spin_median: float = 240.0                      #: spin rate log-normal median [rad/s]
    spin_log_sigma: float = 0.54                    #: log-normal sigma (p90 ~400)
    spin_range: Tuple[float, float] = (20.0, 450.0)  #: clip [rad/s]
    nospin_sigma: float = 15.0                      #: residual spin of no-spin balls [rad/s]
    spin_axis_jitter: float = 0.25                  #: random tilt of the spin axis [rad]
    launch_x: Tuple[float, float] = (2.85, 3.30)    #: launch point box [m]
    launch_y: Tuple[float, float] = (-0.55, 0.55)
    launch_z: Tuple[float, float] = (0.15, 0.45)
    bounces: int = 1                                #: bounces on the robot's half: 1 or 2
    aim_x: Tuple[float, float] = (0.35, 1.05)       #: aim box of the first bounce [m]
    aim_y: Tuple[float, float] = (-0.6, 0.6)
    two_bounce_aim_x: Tuple[float, float] = (1.8, 2.4)  #: own-half bounce of a short serve
    two_bounce_speed: Tuple[float, float] = (3.0, 5.5)
    max_attempts: int = 80                          #: redraws before giving up on a ball
    nominal_ball: BallParams = field(default_factory=BallParams)
    nominal_table: TableParams = field(default_factory=TableParams)
    #: per-ball coefficient spreads (defaults and their reasons: pp_physics.randomize)
    spread: CoefficientSpread = field(default_factory=CoefficientSpread)
    #: the racket the planners assume, and the spread of the racket that hits each ball
    nominal_racket: RacketParams = field(default_factory=RacketParams)
    racket_spread: RacketSpread = field(default_factory=RacketSpread)
    randomize: bool = True                          #: per-ball coefficient randomization
    dt: float = 0.0005                              #: integration step [s]

    def __post_init__(self):
        unknown = [p for p in self.presets if p not in PRESETS]
        if unknown:
            raise ValueError(f'presets: unknown {unknown}; known: {list(PRESETS)}')
        if len(self.preset_weights) != len(self.presets):
            raise ValueError('preset_weights must have one weight per preset')
        if self.bounces not in (1, 2):
            raise ValueError(f'bounces must be 1 or 2, got {self.bounces}')


@dataclass
class Serve:
    """One launched ball: initial state, its own coefficients, and its true flight.

    ``racket`` is the impact coefficients of the racket that will hit this ball (drawn per
    ball around the nominal racket when randomizing).
    """

    preset: str
    p0: np.ndarray
    v0: np.ndarray
    w0: np.ndarray
    ball: BallParams
    table: TableParams
    aim: np.ndarray
    trajectory: Trajectory
    racket: RacketParams = field(default_factory=RacketParams)

    def info(self) -> Dict[str, object]:
        """Plain-data description (for metadata files)."""
        return {
            'preset': self.preset,
            'p0': self.p0.tolist(), 'v0': self.v0.tolist(), 'w0': self.w0.tolist(),
            'speed': float(np.linalg.norm(self.v0)),
            'spin_rate': float(np.linalg.norm(self.w0)),
            'drag_coefficient': self.ball.drag_coefficient,
            'magnus_coefficient': self.ball.magnus_coefficient,
            'spin_decay': self.ball.spin_decay,
            'restitution': self.table.restitution,
            'friction': self.table.friction,
            'racket_k_e': self.racket.k_e,
            'racket_k_v': self.racket.k_v,
            'racket_k_w': self.racket.k_w,
            'racket_k_e_slope': self.racket.k_e_slope,
            'aim': self.aim.tolist(),
        }


def spin_vector(preset: str, direction: np.ndarray, rate: float,
                rng: np.random.Generator, jitter: float = 0.0) -> np.ndarray:
    """Spin [rad/s] of a stroke preset for a ball flying along `direction`."""
    u = np.array([direction[0], direction[1], 0.0])
    u /= np.linalg.norm(u)
    z = np.array([0.0, 0.0, 1.0])
    top = np.cross(z, u)
    if preset == 'topspin':
        axis = top
    elif preset == 'backspin':
        axis = -top
    elif preset == 'sidespin':
        axis = z * rng.choice([-1.0, 1.0])
    elif preset == 'nospin':
        return rng.normal(0.0, rate, 3)
    else:
        raise ValueError(f'preset {preset!r} unknown; known: {list(PRESETS)}')
    if jitter > 0.0:
        axis = axis + rng.normal(0.0, jitter, 3)
        axis /= np.linalg.norm(axis)
    return rate * axis


def ballistic_velocity(p0: np.ndarray, target: np.ndarray, speed: float,
                       g: float = 9.81) -> Optional[np.ndarray]:
    """Drag-free launch velocity of magnitude `speed` from p0 through target (low arc).

    Returns None when `speed` cannot reach the target.
    """
    d = target[:2] - p0[:2]
    dist = float(np.linalg.norm(d))
    dz = float(target[2] - p0[2])
    s2 = speed * speed
    disc = s2 * s2 - g * (g * dist * dist + 2.0 * dz * s2)
    if disc < 0.0 or dist == 0.0:
        return None
    tan_theta = (s2 - math.sqrt(disc)) / (g * dist)
    theta = math.atan(tan_theta)
    horiz = d / dist * speed * math.cos(theta)
    return np.array([horiz[0], horiz[1], speed * math.sin(theta)])


def first_contact(traj: Trajectory):
    """The first event of a trajectory (bounce, net, floor...), or None."""
    return traj.events[0] if traj.events else None


class Launcher:
    """Draws serves from a LauncherConfig with a seeded generator.

    The racket coefficients come from a second stream spawned from the same seed, so that
    drawing them leaves the serves of a seed as they were.
    """

    def __init__(self, config: LauncherConfig = LauncherConfig(), seed: int = 0):
        self.config = config
        self.rng = np.random.default_rng(seed)
        self.racket_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])

    def _draw_speed(self) -> float:
        c = self.config
        if c.bounces == 2:
            return float(self.rng.uniform(*c.two_bounce_speed))
        s = c.speed_median * math.exp(self.rng.normal(0.0, c.speed_log_sigma))
        return float(np.clip(s, *c.speed_range))

    def _draw_spin_rate(self, preset: str) -> float:
        c = self.config
        if preset == 'nospin':
            return c.nospin_sigma
        r = c.spin_median * math.exp(self.rng.normal(0.0, c.spin_log_sigma))
        return float(np.clip(r, *c.spin_range))

    def _aim(self, p0, target, speed, w_rate, preset, ball, table):
        """Shoot: correct the aim point until the simulated first bounce hits the target."""
        aim = target.copy()
        w0 = None
        # a stroke too slow to reach the aim point at all is sped up to just reach it
        dist = float(np.linalg.norm(target[:2] - p0[:2]))
        speed = max(speed, 1.15 * math.sqrt(ball.gravity * dist))
        for _ in range(12):
            v0 = ballistic_velocity(p0, aim, speed, ball.gravity)
            if v0 is None:
                return None
            if w0 is None:
                w0 = spin_vector(preset, v0, w_rate, self.rng, self.config.spin_axis_jitter)
            t_guess = np.linalg.norm(aim[:2] - p0[:2]) / max(1.0, np.hypot(v0[0], v0[1]))
            traj = simulate(p0, v0, w0, ball, table, t_max=min(3.0, 1.5 * t_guess + 0.15),
                            dt=self.config.dt)
            ev = first_contact(traj)
            if ev is not None and ev.kind == 'net':
                aim[2] += 0.15          # aim higher to clear the net, then correct again
                continue
            if ev is None or ev.kind != 'bounce':
                return None
            miss = ev.position[:2] - target[:2]
            if np.linalg.norm(miss) < 0.02:
                return v0, w0
            aim[:2] -= 1.4 * miss       # over-relaxed: the plain fixed point converges ~3x
            if abs(aim[0] - p0[0]) > 6.0 or abs(aim[1]) > 3.0 or aim[2] > 2.0:
                return None
        return None

    def serve(self) -> Serve:
        """Draw one serve whose flight bounces on the robot's half as configured."""
        c = self.config
        for attempt in range(c.max_attempts):
            # the stroke (preset, speed, spin, coefficients) is kept across redraws of the
            # launch and aim points, so that hard strokes are not selected away
            if attempt % 10 == 0:
                preset = str(self.rng.choice(c.presets, p=np.asarray(c.preset_weights)
                                             / np.sum(c.preset_weights)))
                if c.randomize:
                    ball, table = sample_ball(self.rng, c.nominal_ball, c.nominal_table,
                                              c.spread)
                else:
                    ball, table = c.nominal_ball, c.nominal_table
                speed = self._draw_speed()
                rate = self._draw_spin_rate(preset)
            p0 = np.array([self.rng.uniform(*c.launch_x), self.rng.uniform(*c.launch_y),
                           self.rng.uniform(*c.launch_z)])
            ax = c.two_bounce_aim_x if c.bounces == 2 else c.aim_x
            target = np.array([self.rng.uniform(*ax), self.rng.uniform(*c.aim_y),
                               ball.radius])
            shot = self._aim(p0, target, speed, rate, preset, ball, table)
            if shot is None:
                continue
            v0, w0 = shot
            traj = simulate(p0, v0, w0, ball, table, t_max=3.0, dt=c.dt)
            if self._valid(traj, table):
                racket = (sample_racket(self.racket_rng, c.nominal_racket, c.racket_spread)
                          if c.randomize else c.nominal_racket)
                return Serve(preset, p0, v0, w0, ball, table, target, traj, racket)
        raise RuntimeError(f'launcher: no valid serve in {c.max_attempts} attempts; '
                           'check the speed and aim ranges')

    def _valid(self, traj: Trajectory, table: TableParams) -> bool:
        """The flight bounces exactly `bounces` times on the robot's half, before anything else."""
        bounces = [e for e in traj.events if e.kind == 'bounce']
        if any(e.kind == 'net' for e in traj.events):
            return False
        robot = [e for e in bounces if 0.0 <= e.position[0] < table.net_x]
        if len(robot) != self.config.bounces:
            return False
        if self.config.bounces == 2:
            # a short serve: one bounce on the server's half, then two on the robot's
            return (bounces[0].position[0] > table.net_x
                    and all(0.0 <= e.position[0] < table.net_x for e in bounces[1:3]))
        return all(0.0 <= e.position[0] < table.net_x for e in bounces[:len(robot)])

    def serves(self, n: int) -> List[Serve]:
        """Draw `n` serves."""
        return [self.serve() for _ in range(n)]
