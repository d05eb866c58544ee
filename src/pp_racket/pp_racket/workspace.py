"""The robot's reachable workspace: where it can hit, how it can hold and swing the racket,
how early it must know, and how far ahead and how fresh a goal may be: the limits every
goal is checked against, from configuration (the planner node's ``workspace.*``
parameters), validated when built (ValueError naming the field).

A strike is checked against the workspace before it goes out as a goal
(:meth:`Workspace.check`); the answer is one of the status names below, which map 1:1
onto pp_msgs/StrikeGoal's STATUS_* constants of the same name
(``pp_racket.adapters.STATUS_CODES``), and a reason that says which limit is broken and
by how much. The last gate before a goal is published (pp_racket.safety) checks the goal
message itself with the same per-limit checks (:meth:`check_point`, :meth:`check_angles`,
:meth:`check_speed`, :meth:`check_time`, :meth:`check_age`): one home for every limit.
``STATUS_STALE`` (no message constant) marks a goal from a prediction older than
``max_prediction_age``: it is never published.

The defaults describe a plausible arm, not a measured one: paper 004 states its three
workspace constraints (an orientation range, no racket/arm contact with the table, joint
limits) but gives no numbers; paper 000 gives the Staubli arm's 670 mm reach and 8.0 m/s
top end-effector speed. The box is that reach around a base behind the robot's end
line: x in [-0.2, 0.8] m (the strike plane of papers 004 and 000 is x = 0.40 m),
|y| <= 0.9 m (the table is 0.7625 m either side), z in [0.0, 0.8] m over the table top;
it bounds both the ball centre at the hit and the racket centre the goal commands (2 cm
from it along the face normal). The face angles (paper 003's alpha, beta;
pp_physics.contacts) are held within 75 degrees of the face looking straight down the
table, and the lead time (command transmission plus the arm's travel to the hit, paper
004's t_2 less the observation time) is 0.1 s. A hit more than 2 s ahead is no strike of
a rally (a serve reaches the strike plane in under 1 s), and a prediction 0.25 s old
(the lost timeout of the goal book) comes from a predictor that has stopped or a clock
that is not the node's.
"""

import math
from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

from pp_physics.hit import X_RANGE, Y_RANGE, Z_RANGE
from pp_racket.base import PlannerConfig, RacketPlan, SPEED_FIXED, StrikeRequest

STATUS_OK = 'ok'
STATUS_REJECTED_WORKSPACE = 'rejected_workspace'
STATUS_REJECTED_LIMITS = 'rejected_limits'
STATUS_NO_SOLUTION = 'no_solution'
STATUS_TOO_LATE = 'too_late'
STATUS_CANCELLED = 'cancelled'
#: Every status a goal is sent with: pp_msgs/StrikeGoal's STATUS_* constants but STATUS_UNSET.
STATUSES = (STATUS_OK, STATUS_REJECTED_WORKSPACE, STATUS_REJECTED_LIMITS, STATUS_NO_SOLUTION,
            STATUS_TOO_LATE, STATUS_CANCELLED)
#: a goal from a stale prediction: not one of STATUSES, such a goal is never published
STATUS_STALE = 'stale'

Range = Tuple[float, float]
#: [m] every box bound lies within this of the table frame's origin (a typo guard)
BOX_LIMIT = 10.0


def _field(default, doc: str, bounds: Optional[Range] = None):
    """A dataclass field with its parameter description and, for a number, the closed
    range its parameter descriptor declares (``bounds``)."""
    meta = {'doc': doc}
    if bounds is not None:
        meta['range'] = bounds
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Workspace:
    """Box of the ball centre at the hit and of the racket centre [m], face-angle limits
    [deg], racket speed limit [m/s], lead time, horizon and prediction age [s] (see the
    module docstring for the defaults)."""

    x_range: Range = _field(X_RANGE, 'workspace box: x of the ball centre at the hit '
                            'and of the racket centre, (min, max) [m]; the hit volume')
    y_range: Range = _field(Y_RANGE, 'workspace box: y, (min, max) [m]')
    z_range: Range = _field(Z_RANGE, 'workspace box: z, (min, max) [m]')
    max_alpha_deg: float = _field(75.0, 'largest |alpha| (face turned about z) [deg]',
                                  (0.0, 90.0))
    max_beta_deg: float = _field(75.0, 'largest |beta| (face tilted down/up) [deg]',
                                 (0.0, 90.0))
    max_racket_speed: float = _field(8.0, 'largest racket speed at the hit [m/s]',
                                     (0.0, 20.0))
    lead_time: float = _field(0.1, 'the driver needs the goal this long before the hit [s]',
                              (0.0, 5.0))
    horizon: float = _field(2.0, 'no goal for a hit further ahead than this [s]',
                            (0.0, 60.0))
    max_prediction_age: float = _field(
        0.25, 'no goal from a prediction stamped further than this from the node clock, '
        'either way (stale: the predictor stopped) [s]', (0.0, 10.0))

    def __post_init__(self) -> None:
        for name in ('x_range', 'y_range', 'z_range'):
            value = getattr(self, name)
            try:
                lo, hi = (float(v) for v in value)
            except (TypeError, ValueError):
                raise ValueError(f'Workspace.{name} must be (low, high), got {value!r}') \
                    from None
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f'Workspace.{name} must be finite with low < high, got '
                                 f'{value!r}')
            if max(abs(lo), abs(hi)) > BOX_LIMIT:
                raise ValueError(f'Workspace.{name} must lie within +-{BOX_LIMIT} m of the '
                                 f'table origin, got {value!r}')
            object.__setattr__(self, name, (lo, hi))
        for name in ('max_alpha_deg', 'max_beta_deg'):
            value = getattr(self, name)
            if not (_number(value) and 0.0 < value <= 90.0):
                raise ValueError(f'Workspace.{name} must lie in (0, 90] degrees, got '
                                 f'{value!r}')
        for name in ('max_racket_speed', 'horizon', 'max_prediction_age'):
            value = getattr(self, name)
            if not (_number(value) and value > 0.0):
                raise ValueError(f'Workspace.{name} must be a finite number > 0, got '
                                 f'{value!r}')
        if not (_number(self.lead_time) and self.lead_time >= 0.0):
            raise ValueError(f'Workspace.lead_time must be a finite number >= 0, got '
                             f'{self.lead_time!r}')
        if not self.horizon > self.lead_time:
            raise ValueError(f'Workspace.horizon {self.horizon!r} s must exceed '
                             f'Workspace.lead_time {self.lead_time!r} s (else no goal is '
                             f'ever in time)')

    def check_planner_config(self, config: PlannerConfig) -> None:
        """ValueError, naming both parameters, when the planner is configured to swing
        faster than the workspace allows (every goal would be refused)."""
        if config.speed_mode == SPEED_FIXED:
            name, speed = 'racket_speed', config.racket_speed
        else:
            name, speed = 'max_racket_speed', config.max_racket_speed
        if speed > self.max_racket_speed:
            raise ValueError(f'{name} {speed!r} m/s exceeds workspace.max_racket_speed '
                             f'{self.max_racket_speed!r} m/s')

    def deadline(self, t_hit: float) -> float:
        """When the driver must have the goal for a hit at ``t_hit`` [s]: t_hit - lead_time."""
        return float(t_hit) - self.lead_time

    def check_point(self, point, what: str = 'hit point') -> Tuple[str, str]:
        """(STATUS_OK, '') or (STATUS_REJECTED_WORKSPACE, which side of the box, by how
        much) for a point [m] (``what`` names it in the reason); ValueError unless 3
        finite numbers."""
        p = np.asarray(point, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f'{what.replace(" ", "_")} must be 3 finite numbers, got '
                             f'{point!r}')
        for k, (lo, hi) in enumerate((self.x_range, self.y_range, self.z_range)):
            axis, value = 'xyz'[k], float(p[k])
            if not value >= lo:
                return STATUS_REJECTED_WORKSPACE, (
                    f'{what} {axis} {value:.2f} m below the workspace minimum {lo:.2f} m '
                    f'(by {lo - value:.2f} m)')
            if not value <= hi:
                return STATUS_REJECTED_WORKSPACE, (
                    f'{what} {axis} {value:.2f} m above the workspace maximum {hi:.2f} m '
                    f'(by {value - hi:.2f} m)')
        return STATUS_OK, ''

    def check_hit_point(self, hit_point) -> Tuple[str, str]:
        """:meth:`check_point` of the ball centre at the hit (a property of the ball)."""
        return self.check_point(hit_point, 'hit point')

    def check_angles(self, alpha: float, beta: float) -> Tuple[str, str]:
        """(STATUS_OK, '') or (STATUS_REJECTED_LIMITS, which angle, by how much) for the face
        angles (alpha, beta) [rad]; a non-finite angle is refused."""
        for name, value, limit in (('alpha', alpha, self.max_alpha_deg),
                                   ('beta', beta, self.max_beta_deg)):
            value = math.degrees(float(value))
            if not abs(value) <= limit:
                return STATUS_REJECTED_LIMITS, (
                    f'face angle {name} {value:.1f} deg beyond the limit +-{limit:.1f} deg '
                    f'(by {abs(value) - limit:.1f} deg)')
        return STATUS_OK, ''

    def check_speed(self, velocity) -> Tuple[str, str]:
        """(STATUS_OK, '') or (STATUS_REJECTED_LIMITS, by how much) for the racket velocity
        [m/s]; a non-finite velocity is refused."""
        speed = float(np.linalg.norm(np.asarray(velocity, dtype=float)))
        if not speed <= self.max_racket_speed:
            return STATUS_REJECTED_LIMITS, (
                f'racket speed {speed:.2f} m/s over the limit {self.max_racket_speed:.2f} m/s '
                f'(by {speed - self.max_racket_speed:.2f} m/s)')
        return STATUS_OK, ''

    def check_plan(self, plan: RacketPlan) -> Tuple[str, str]:
        """(STATUS_OK, '') or (STATUS_REJECTED_LIMITS, which limit, by how much)."""
        status, reason = self.check_angles(*plan.angles)
        if status != STATUS_OK:
            return status, reason
        return self.check_speed(plan.racket_velocity)

    def check_time(self, t_hit: float, now: float) -> Tuple[str, str]:
        """(STATUS_OK, '') or (STATUS_TOO_LATE, by how much the deadline has passed), or
        (STATUS_REJECTED_LIMITS, ...) for a hit further than ``horizon`` ahead."""
        for name, value in (('t_hit', t_hit), ('now', now)):
            if not _number(value):
                raise ValueError(f'{name} must be a finite number, got {value!r}')
        deadline = self.deadline(t_hit)
        if now > deadline:
            return STATUS_TOO_LATE, (
                f'too late by {(now - deadline) * 1000:.0f} ms: the hit at {t_hit:.3f} s '
                f'needs the goal by {deadline:.3f} s (lead time {self.lead_time:.3f} s), '
                f'now {now:.3f} s')
        if t_hit - now > self.horizon:
            return STATUS_REJECTED_LIMITS, (
                f'hit {t_hit - now:.3f} s ahead, beyond the horizon {self.horizon:.3f} s')
        return STATUS_OK, ''

    def check_age(self, stamp: float, now: float) -> Tuple[str, str]:
        """(STATUS_OK, '') or (STATUS_STALE, how old) for a prediction stamped ``stamp``
        at ``now`` [s]: it may lie at most ``max_prediction_age`` from the clock, either
        way (a stamp from the future is another clock's)."""
        for name, value in (('stamp', stamp), ('now', now)):
            if not _number(value):
                raise ValueError(f'{name} must be a finite number, got {value!r}')
        age = now - stamp
        if not abs(age) <= self.max_prediction_age:
            when = 'old' if age > 0.0 else 'in the future'
            return STATUS_STALE, (
                f'prediction stamped {stamp:.3f} s is {abs(age):.3f} s {when} at {now:.3f} s '
                f'(max_prediction_age {self.max_prediction_age:.3f} s)')
        return STATUS_OK, ''

    def check(self, request: StrikeRequest, plan: Optional[RacketPlan],
              now: float) -> Tuple[str, str]:
        """The status and reason of a strike: the hit point against the box first (a
        property of the ball), then ``plan`` (None: the planner found no solution) against
        the angle and speed limits, then the time ``now`` [s] against the deadline of
        ``request.t_hit`` and the horizon. (STATUS_OK, '') when all pass."""
        for status, reason in (self.check_hit_point(request.hit_point),
                               self._check_plan_or_none(plan),
                               self.check_time(request.t_hit, now)):
            if status != STATUS_OK:
                return status, reason
        return STATUS_OK, ''

    def _check_plan_or_none(self, plan: Optional[RacketPlan]) -> Tuple[str, str]:
        if plan is None:
            return STATUS_NO_SOLUTION, 'the planner found no racket state for this target'
        return self.check_plan(plan)


def _number(value) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))
