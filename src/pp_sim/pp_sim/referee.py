"""Referee: judges one ball against the strike command the robot gave for it.

The command is the racket at the hit time: the ball centre it expects there (`hit_point`, the
racket centre + r n for a ball touching the face at the racket centre, r the ball radius), its
face normal n and its velocity. A ball is hit when its centre is within the paddle radius of
that point at the commanded hit time. A hit ball gets paper 003's racket impact
(pp_physics.contacts, with the coefficients of this ball's racket) at that instant and flies
on with its own coefficients; the referee then reports where it first touches something: the
opponent's half (returned), the net, the robot's own half or the floor (out).
"""

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from pp_physics.params import BallParams, RacketParams, TableParams
from pp_physics.contacts import racket_rebound
from pp_physics.simulate import simulate, Trajectory

#: the outcomes, numbered as pp_msgs/RefereeResult's OUTCOME_* constants (0 is that
#: message's OUTCOME_UNKNOWN, never a verdict); pp_sim.adapters maps them by name
OUTCOME_RETURNED = 1
OUTCOME_MISSED = 2
OUTCOME_NET = 3
OUTCOME_OUT = 4
OUTCOME_NO_GOAL = 5
OUTCOME_SERVE_FAULT = 6
OUTCOME_NAMES = {OUTCOME_RETURNED: 'returned', OUTCOME_MISSED: 'missed', OUTCOME_NET: 'net',
                 OUTCOME_OUT: 'out', OUTCOME_NO_GOAL: 'no_goal',
                 OUTCOME_SERVE_FAULT: 'serve_fault'}


@dataclass(frozen=True)
class StrikeCommand:
    """What the robot does to a ball at time `t` [s].

    ``hit_point`` is the ball centre the racket expects at the hit [m] (racket centre + r n,
    pp_physics.racket_pose.hit_point_of); ``orientation`` the face normal n (3,) or paper
    003's angles (alpha, beta) (2,); ``racket_velocity`` the velocity of the racket centre
    [m/s]; ``racket_angular_velocity`` the racket's rotation [rad/s] (it only moves the face
    point the ball meets when the ball is off centre: Eq. 2 has no racket spin).
    """

    t: float
    hit_point: Tuple[float, float, float]
    orientation: Tuple[float, ...]
    racket_velocity: Tuple[float, float, float]
    target: Tuple[float, float, float] = (math.nan, math.nan, math.nan)
    racket_angular_velocity: Tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass
class Verdict:
    """The referee's result for one ball (the fields of pp_msgs/RefereeResult)."""

    outcome: int
    detail: str
    t: float                                 #: time of the verdict [s]
    hit: bool = False
    hit_distance: float = math.nan
    cleared_net: bool = False
    landed_on_opponent_half: bool = False
    landing_point: Optional[np.ndarray] = None
    target: Optional[np.ndarray] = None
    landing_error: float = math.nan
    traj_id: int = -1                        #: the ball judged (set by the world)
    goal_id: int = -1                        #: the goal executed on it (set by the world)

    @property
    def outcome_name(self) -> str:
        """The outcome as a word."""
        return OUTCOME_NAMES[self.outcome]


def judge_incoming(traj: Trajectory, table: TableParams) -> Optional[Verdict]:
    """A fault of the serve itself (no bounce on the robot's half), else None."""
    bounces = traj.bounces
    if not bounces or bounces[0].side != 'robot':
        first = traj.events[0]
        return Verdict(OUTCOME_SERVE_FAULT, f'serve did not bounce on the robot half '
                       f'(first event: {first.kind})', float(traj.t[-1]))
    return None


def judge_strike(traj: Trajectory, command: StrikeCommand, ball: BallParams,
                 table: TableParams, racket: RacketParams,
                 t_max: float = 3.0, contact=racket_rebound
                 ) -> Tuple[Verdict, Optional[Trajectory]]:
    """Apply `command` to the incoming flight `traj`; returns the verdict and the return flight.

    `racket` holds the coefficients of the racket that hits (the simulated world draws them
    per ball) and the paddle radius of the hit test. The return flight starts at the hit
    (None when the racket missed). `contact` is the impact law, called like
    pp_physics.contacts.racket_rebound (that one by default: paper 003's Eq. 2; a
    benchmark's out-of-model racket gives its own).
    """
    target = np.asarray(command.target, dtype=float)
    if not traj.t[0] <= command.t <= traj.t[-1]:
        return Verdict(OUTCOME_MISSED, f'hit time {command.t:.3f} s is outside the flight',
                       float(traj.t[-1]), target=target), None
    p, v, w = traj.state_at(command.t, ball)
    offset = p - np.asarray(command.hit_point, dtype=float)
    dist = float(np.linalg.norm(offset))
    if dist > racket.radius:
        return Verdict(OUTCOME_MISSED, f'ball centre {dist * 1000:.0f} mm from the racket '
                       f'contact point (paddle radius {racket.radius * 1000:.0f} mm)',
                       float(traj.t[-1]), hit_distance=dist, target=target), None
    # velocity of the face point the ball meets: the centre's, plus the racket's rotation
    # about the centre for a ball off centre
    face_velocity = (np.asarray(command.racket_velocity, dtype=float)
                     + np.cross(np.asarray(command.racket_angular_velocity, dtype=float),
                                offset))
    try:
        v1, w1 = contact(v, w, command.orientation, face_velocity, racket, ball)
        ret = simulate(p, v1, w1, ball, table, t_max=t_max, t0=command.t)
    except ValueError as exc:
        return Verdict(OUTCOME_MISSED, f'racket did not meet the ball: {exc}', command.t,
                       hit_distance=dist, target=target), None
    verdict = judge_return(ret, table, target)
    verdict.hit, verdict.hit_distance = True, dist
    return verdict, ret


def judge_return(ret: Trajectory, table: TableParams, target: np.ndarray) -> Verdict:
    """Where the returned ball first lands, and whether that is a good return."""
    crossed = bool(np.any(ret.p[:, 0] > table.net_x))
    for e in ret.events:
        if e.kind == 'bounce':
            point = np.asarray(e.position, dtype=float)
            err = float(np.linalg.norm(point[:2] - target[:2])) if np.all(
                np.isfinite(target[:2])) else math.nan
            if e.side == 'opponent':
                return Verdict(OUTCOME_RETURNED, 'landed on the opponent half', e.t,
                               cleared_net=True, landed_on_opponent_half=True,
                               landing_point=point, target=target, landing_error=err)
            return Verdict(OUTCOME_OUT, 'bounced on the robot half', e.t, cleared_net=crossed,
                           landing_point=point, target=target, landing_error=err)
        if e.kind == 'net':
            return Verdict(OUTCOME_NET, 'hit the net', e.t, target=target)
        return Verdict(OUTCOME_OUT, f'did not land on the table ({e.kind} {e.detail})'.strip(),
                       e.t, cleared_net=crossed, target=target)
    return Verdict(OUTCOME_OUT, 'flight ended without landing', float(ret.t[-1]),
                   cleared_net=crossed, target=target)


def search_return_stroke(traj: Trajectory, ball: BallParams, table: TableParams,
                         racket: RacketParams = RacketParams(), t_after: float = 0.0,
                         target=(2.1, 0.0, 0.0)) -> Optional[StrikeCommand]:
    """An oracle stroke that returns this true flight, found by grid search with the referee.

    Knows the ball's true flight and coefficients (pass the ball's own `racket` to search with
    the racket the world will use), so it is no planner: it exists to test the referee, the
    world and the strike path end to end. Tries hit times after the first robot-side bounce
    (and after `t_after`), face angles and two racket speeds.
    """
    robot = [e for e in traj.bounces if e.side == 'robot']
    if not robot:
        return None
    for dt in (0.08, 0.12, 0.16, 0.05, 0.2):
        t_hit = robot[0].t + dt
        if t_hit <= t_after or t_hit > traj.t[-1]:
            continue
        p, _, _ = traj.state_at(t_hit, ball)
        for alpha in np.linspace(-0.5, 0.5, 11):
            for beta in (0.0, 0.05, -0.05, 0.1, -0.1):
                for vel in ((0.0, 0.0, 0.0), (1.5, 0.0, 0.5)):
                    cmd = StrikeCommand(t=t_hit, hit_point=tuple(p),
                                        orientation=(float(alpha), beta), racket_velocity=vel,
                                        target=tuple(target))
                    verdict, _ = judge_strike(traj, cmd, ball, table, racket)
                    if verdict.outcome == OUTCOME_RETURNED:
                        return cmd
    return None
