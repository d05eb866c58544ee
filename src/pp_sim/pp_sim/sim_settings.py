"""The sim node's settings as plain data (no rclpy): its world and pacing parameters with
their defaults, units and ranges, and the world and pacer configuration they make.

:class:`SimSettings` holds one field per parameter (the node declares them from it with
pp_common.ros_params.declare_dataclass_parameters: the description, the range and whether
it may change at run time are the field's metadata); :meth:`SimSettings.world_config` and
:meth:`SimSettings.pacer` build the pp_sim.world and pp_sim.pacing configuration. The
constants the pacing needs beyond the parameters are named here with their reasons.
"""

from dataclasses import dataclass, field
from typing import Optional, Tuple

from pp_physics.params import RACKET_PRESETS, racket_from_spec, RacketParams
from pp_physics.randomize import RacketSpread
from pp_sim.launcher import LauncherConfig, PRESETS
from pp_sim.pacing import Pacer
from pp_sim.world import WorldConfig

#: [world s per wall s] the slowest and the fastest world time (parameter `rate`)
RATE_RANGE = (0.01, 10.0)
#: [s] wall time after which a silent camera (gone, or starved on a loaded machine) stops
#: holding the world back
CAMERA_STALE = 3.0
#: [s] world time stops this long before the first serve until the expected cameras are up
CAMERA_HOLD_LEAD = 0.3
#: the largest seed (a 31-bit integer, as a ROS integer parameter range gives it)
MAX_SEED = 2 ** 31 - 1

_WORLD = WorldConfig()
_LAUNCHER = LauncherConfig()
_SPREAD = RacketSpread()


def _field(default, doc: str, bounds: Optional[Tuple[float, float]] = None,
           read_only: bool = True):
    """A field with its parameter's description, closed range and read-only flag."""
    meta = {'doc': doc, 'read_only': read_only}
    if bounds is not None:
        meta['range'] = bounds
    return field(default=default, metadata=meta)


def checked_rate(rate: float) -> float:
    """``rate`` [world s per wall s] as a float; ValueError unless within RATE_RANGE."""
    lo, hi = RATE_RANGE
    if not lo <= rate <= hi:
        raise ValueError(f'rate must be in [{lo:g}, {hi:g}]')
    return float(rate)


@dataclass(frozen=True)
class SimSettings:
    """The sim node's world and pacing parameters (see the module doc)."""

    seed: int = _field(0, 'seed of the launcher and randomization', (0, MAX_SEED))
    rate: float = _field(1.0, 'world seconds per wall second', RATE_RANGE, read_only=False)
    truth_rate: float = _field(_WORLD.truth_rate, 'truth samples per second [Hz]',
                               (10.0, 10000.0))
    n_balls: int = _field(_WORLD.n_balls, 'balls to serve, 0 = no limit', (0, 1000000))
    truth_batch: int = _field(
        10, 'most truth samples in one ball/truth_batch message, the truth the cameras '
        'read (pp_sim.truth_batch: a batch also goes out before each /clock that would pass '
        'its samples, at the end of a ball, while the world waits for a camera, at shutdown)',
        (1, 1000))
    tick: float = _field(
        0.002, 'steady-clock period of the world updates and of /clock [s]: a frame exists '
        'up to one tick after its exposure ends', (0.0005, 0.05))
    pause: float = _field(_WORLD.pause, 'pause between balls [s]', (0.0, 60.0))
    first_serve: float = _field(_WORLD.first_serve, 'world time of the first serve [s]',
                                (0.0, 60.0))
    bounces: int = _field(_LAUNCHER.bounces, 'bounces on the robot half (1 or 2)', (1, 2))
    presets: Tuple[str, ...] = _field(PRESETS, f'stroke presets to draw from, of '
                                      f'{list(PRESETS)}')
    randomize: bool = _field(
        _LAUNCHER.randomize, 'draw per-ball drag, Magnus, restitution and friction '
        'coefficients, and the racket coefficients k_e, k_v, k_w')
    racket: str = _field(
        'nominal', 'the session racket: a preset of '
        f'{sorted(RACKET_PRESETS)} or coefficients like "k_e=0.72 k_v=0.5 k_e_slope=-0.01" '
        '(the others nominal; k_w follows k_v); each ball draws its own around it with the '
        'spreads below')
    racket_restitution_spread: float = _field(
        _SPREAD.restitution_rel, 'relative spread of the racket restitution k_e: U(-s, s)',
        (0.0, 0.5))
    racket_slip_spread: float = _field(
        _SPREAD.slip_rel, 'relative spread of the racket slip coefficient k_v (k_w '
        'follows): U(-s, s)', (0.0, 0.5))
    max_camera_lag: float = _field(
        0.0, 'world time may run at most this far ahead of the newest frame of the slowest '
        'camera [s] (0: real time regardless of the cameras)', (0.0, 10.0))
    cameras: int = _field(
        0, f'cameras to wait for: world time stops {CAMERA_HOLD_LEAD} s before the first '
        'serve until this many publishers of camera_topic exist or cameras have published '
        '(0: no wait)', (0, 64))
    clock_subscribers: int = _field(
        0, f'nodes on sim time to wait for: world time stops {CAMERA_HOLD_LEAD} s before the '
        'first serve until /clock has matched this many subscriptions (a node that hears '
        'no /clock keeps time 0 and drops what the world sends it; 0: no wait)', (0, 256))
    adopt_goal_ids: bool = _field(
        True, 'take a goal of a trajectory id first seen while a ball is in play for that '
        'ball (the vision numbers balls its own way); false: ids must match')

    def __post_init__(self) -> None:
        unknown = [p for p in self.presets if p not in PRESETS]
        if unknown or not self.presets:
            raise ValueError(f'presets: unknown {unknown}; known: {list(PRESETS)}')
        self.session_racket()           # ValueError names a bad racket

    def session_racket(self) -> RacketParams:
        """The session racket of ``racket`` (pp_physics.params.racket_from_spec)."""
        return racket_from_spec(self.racket)

    def world_config(self) -> WorldConfig:
        """The world these settings make: the launcher draws from ``presets`` with the
        default weights of those presets."""
        weights = dict(zip(PRESETS, _LAUNCHER.preset_weights))
        spread = RacketSpread(restitution_rel=self.racket_restitution_spread,
                              slip_rel=self.racket_slip_spread)
        launcher = LauncherConfig(presets=tuple(self.presets),
                                  preset_weights=tuple(weights[p] for p in self.presets),
                                  bounces=self.bounces, randomize=self.randomize,
                                  nominal_racket=self.session_racket(),
                                  racket_spread=spread)
        return WorldConfig(truth_rate=self.truth_rate, pause=self.pause,
                           first_serve=self.first_serve, n_balls=self.n_balls,
                           launcher=launcher, adopt_goal_ids=self.adopt_goal_ids)

    def pacer(self, wall0: float) -> Pacer:
        """The world's pacer from steady time ``wall0`` [s]: ``rate``, lockstep with the
        cameras within ``max_camera_lag``, world time held before the first serve until
        ``cameras`` have published."""
        return Pacer(self.rate, self.max_camera_lag, stale=CAMERA_STALE, wall0=wall0,
                     expect=self.cameras,
                     hold=max(0.0, self.first_serve - CAMERA_HOLD_LEAD))
