"""The planner interface of pp_racket: a strike request in, a racket plan out (no rclpy).

Frames and units: the ``table`` frame (origin at the centre of the robot's end line on the
playing surface, +x toward the opponent, +y to the robot's left, +z up), SI units. The
racket's orientation is its face normal n (x axis of the racket frame, see
pp_physics.racket_pose); the face angles (alpha, beta) are paper 003's
(pp_physics.contacts.racket_frame).
"""

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

from pp_physics.contacts import racket_angles_from_normal
from pp_physics.params import BallParams, RacketParams, TableParams

SPEED_FIXED = 'fixed'     #: the racket moves at `racket_speed` along `swing_direction`
SPEED_FREE = 'free'       #: the planner chooses the racket velocity (along the normal)
SPEED_MODES = (SPEED_FIXED, SPEED_FREE)
#: Default bound of the planned return's apex, ball centre above the table surface [m]: a
#: drive, not a lob (docs/RACKET.md, "Return limits", gives the reasoning and numbers).
MAX_APEX_HEIGHT = 0.50
#: Default least clearance of the return's underside over the net top [m].
MIN_NET_CLEARANCE = 0.02


class NoSolution(ValueError):
    """The planner finds no racket orientation (and velocity) that reaches the target."""


def vec3(name: str, value) -> np.ndarray:
    """``value`` as a float array of shape (3,); ValueError naming ``name`` unless it is 3
    finite numbers (the one check of pp_racket's 3-vectors)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name} must be 3 finite numbers, got {value!r}') from exc
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f'{name} must be 3 finite numbers, got {value!r}')
    return arr


@dataclass(frozen=True)
class StrikeRequest:
    """What the planner is asked: hit this incoming ball so that it lands on `target`.

    ``hit_point`` is the ball centre at the hit [m]; ``ball_velocity`` the incoming velocity
    just before it [m/s]; ``ball_acceleration_z`` the incoming ball's vertical acceleration
    there [m/s^2] (paper 004's stand-in for the spin: -g plus drag and Magnus); ``ball_spin``
    the incoming spin [rad/s] when known (the truth, or a predictor's estimate), else None;
    ``target`` the landing point on the opponent's half [m] (z = 0, the table surface).
    """

    hit_point: np.ndarray
    ball_velocity: np.ndarray
    target: np.ndarray
    ball_acceleration_z: float = -9.81
    ball_spin: Optional[np.ndarray] = None
    t_hit: float = 0.0                     #: time of the hit [s] (for the node's bookkeeping)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'hit_point', vec3('hit_point', self.hit_point))
        object.__setattr__(self, 'ball_velocity', vec3('ball_velocity', self.ball_velocity))
        object.__setattr__(self, 'target', vec3('target', self.target))
        if self.ball_spin is not None:
            object.__setattr__(self, 'ball_spin', vec3('ball_spin', self.ball_spin))
        if not math.isfinite(self.ball_acceleration_z):
            raise ValueError(f'ball_acceleration_z must be finite, got '
                             f'{self.ball_acceleration_z!r}')


@dataclass(frozen=True)
class RacketPlan:
    """A planner's answer: the racket at the hit, and what the planner expects of the return.

    ``normal`` is the unit face normal (toward the ball); ``racket_velocity`` the velocity of
    the racket centre [m/s]; ``outgoing_velocity`` the ball velocity the plan aims for just
    after the hit [m/s] (nan where the planner does not compute it); ``predicted_landing``
    where the planner expects the ball to land [m] (nan where unknown); ``flight_time`` the
    planned hit-to-landing time [s] (nan where unknown); ``apex_height`` the highest point
    of the planned return's ball centre above the table surface [m] (nan where unknown).
    """

    normal: np.ndarray
    racket_velocity: np.ndarray
    outgoing_velocity: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))
    predicted_landing: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))
    flight_time: float = math.nan
    apex_height: float = math.nan

    def __post_init__(self) -> None:
        n = vec3('normal', self.normal)
        norm = float(np.linalg.norm(n))
        if not norm > 0.0:
            raise ValueError('normal must be non-zero')
        object.__setattr__(self, 'normal', n / norm)
        object.__setattr__(self, 'racket_velocity',
                           vec3('racket_velocity', self.racket_velocity))

    @classmethod
    def trusted(cls, normal: np.ndarray, racket_velocity: np.ndarray,
                outgoing_velocity: np.ndarray, predicted_landing: np.ndarray,
                flight_time: float, apex_height: float) -> 'RacketPlan':
        """The fast path of a planner that has validated its numbers once: float arrays of
        shape (3,), a finite unit ``normal``, a finite ``racket_velocity``, taken as they
        are (no copies, no checks: a caller's promise; the planner's tests hold it to it)."""
        plan = object.__new__(cls)
        put = object.__setattr__
        put(plan, 'normal', normal)
        put(plan, 'racket_velocity', racket_velocity)
        put(plan, 'outgoing_velocity', outgoing_velocity)
        put(plan, 'predicted_landing', predicted_landing)
        put(plan, 'flight_time', flight_time)
        put(plan, 'apex_height', apex_height)
        return plan

    @property
    def angles(self):
        """Paper 003's face angles (alpha, beta) [rad] of the normal."""
        return racket_angles_from_normal(self.normal)


@dataclass(frozen=True)
class PlannerConfig:
    """What every planner is told about the robot and the physics it may assume.

    ``speed_mode``: SPEED_FIXED, the racket moves at ``racket_speed`` along
    ``swing_direction`` at the hit (paper 004's robot swings at one speed; the value is
    ours) and only the orientation is planned; SPEED_FREE, the planner also chooses the
    racket velocity, at most ``max_racket_speed`` (8 m/s: paper 000's arm). ``racket``,
    ``ball`` and ``table`` are the nominal coefficients the planner assumes; the simulated
    world draws its own around them.

    The return limits (a drive, not a lob; docs/RACKET.md, "Return limits"):
    ``max_apex_height``, the highest the planned return's ball centre may rise above the
    table surface [m] (MAX_APEX_HEIGHT); ``min_net_clearance``, the least height of the
    ball's underside over the net top where the return crosses the net [m]
    (MIN_NET_CLEARANCE). A plan outside them is NoSolution.
    """

    speed_mode: str = SPEED_FIXED
    racket_speed: float = 1.5
    swing_direction: Tuple[float, float, float] = (1.0, 0.0, 0.0)
    max_racket_speed: float = 8.0
    max_apex_height: float = MAX_APEX_HEIGHT
    min_net_clearance: float = MIN_NET_CLEARANCE
    racket: RacketParams = field(default_factory=RacketParams)
    ball: BallParams = field(default_factory=BallParams)
    table: TableParams = field(default_factory=TableParams)

    def __post_init__(self) -> None:
        if self.speed_mode not in SPEED_MODES:
            raise ValueError(f'speed_mode: {self.speed_mode!r} is not one of {SPEED_MODES}')
        for key in ('racket_speed', 'max_racket_speed', 'max_apex_height',
                    'min_net_clearance'):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f'{key}: must be a finite number >= 0, got {v!r}')
        if self.racket_speed > self.max_racket_speed:
            raise ValueError(f'racket_speed {self.racket_speed} exceeds max_racket_speed '
                             f'{self.max_racket_speed}')
        d = vec3('swing_direction', self.swing_direction)
        if not np.linalg.norm(d) > 0.0:
            raise ValueError('swing_direction must be non-zero')
        object.__setattr__(self, 'swing_direction', tuple(float(x) for x in
                                                          d / np.linalg.norm(d)))

    @property
    def fixed_racket_velocity(self) -> np.ndarray:
        """The racket velocity of SPEED_FIXED [m/s]."""
        return self.racket_speed * np.asarray(self.swing_direction)


class Planner(ABC):
    """A racket planner: `plan(request) -> RacketPlan`, or NoSolution."""

    #: the registry name, e.g. 'physics'
    name: str = ''

    @abstractmethod
    def plan(self, request: StrikeRequest) -> RacketPlan:
        """The racket at the hit for `request`; raises NoSolution when there is none."""

    def parameter_count(self) -> int:
        """Learned or stored numbers the planner needs (0 for a model-based planner)."""
        return 0
