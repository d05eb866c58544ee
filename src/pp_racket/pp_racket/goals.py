"""The planner node's goal bookkeeping: when to plan, re-plan, give up or cancel (no rclpy).

A :class:`GoalBook` keeps, per trajectory id, the latest strike request and the goals sent
for it, and answers each new prediction with an :class:`Action`:

- ``plan``: plan this request and send the goal (the first goal of a ball: see below; then
  a newer prediction at most every ``replan_period`` seconds, or at once when the hit
  point or the target moved by more than ``replan_distance``);
- ``too_late``: the prediction arrived after the deadline (hit time - lead time) and no
  STATUS_OK goal stands for the ball: send one STATUS_TOO_LATE goal, once. Once the
  deadline of the goals sent for a ball has passed, the ball is settled: its hit time no
  longer moves, and later predictions (which may follow the returned ball) change nothing;
- ``cancel``: a prediction with no strike (``request`` None) after a goal was sent and
  before its deadline: the prediction was withdrawn, send a STATUS_CANCELLED goal;
- ``none``: nothing to send (older or repeated prediction, rate limit, a first goal
  held, or a settled ball whose STATUS_OK or STATUS_TOO_LATE goal stands).

The first goal of a ball goes out as soon as its prediction is sure enough or at the last
moment that still meets the deadline, whichever comes first: a strike-valid prediction
whose strike point's standard deviation (``sigma`` [m], the square root of the largest
eigenvalue of its covariance; None when the predictor gives none) is at most
``send_sigma`` plans at once; a less certain one is held until ``send_by`` (the deadline
minus ``send_margin``). From then on the next prediction plans, and :meth:`GoalBook.poll`
plans the held request itself when no prediction comes, so that the goal is out before
the deadline. A prediction without a covariance is not held. Then it re-plans as above.

A STATUS_OK goal stands until a STATUS_CANCELLED one is sent for the ball: a later goal of
another status (a re-plan rejected, no solution, too late) replaces nothing at the driver
(pp_msgs/StrikeGoal), so the book still counts the OK goal as out. It is cancelled when the
ball is lost or its prediction withdrawn, and its ball settles at the deadline without a
STATUS_TOO_LATE goal.

:meth:`GoalBook.poll` finds balls that are lost: a goal is out, its deadline is still
ahead, and no prediction came for ``lost_timeout`` seconds; each gets one ``cancel``.
A goal settles at its deadline: the driver is committed from then on, so no later goal
(re-plan or cancel) is sent for the ball, except one STATUS_TOO_LATE when no STATUS_OK goal
stands. The node
reports every goal it sends with :meth:`GoalBook.sent`, which hands out the goal ids
(increasing over the node's life, shared by all trajectories). Memory is bounded: a
trajectory is forgotten ``forget_after`` seconds after its hit, and beyond
``max_trajectories`` the least recently seen one goes.

All times are seconds on one clock (the node's, which in simulation follows /clock), and
are passed in.
"""

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import List, NamedTuple, Optional

import numpy as np

from pp_msgs.msg import StrikeGoal
from pp_racket.base import StrikeRequest

ACTION_NONE = 'none'
ACTION_PLAN = 'plan'
ACTION_TOO_LATE = 'too_late'
ACTION_CANCEL = 'cancel'
#: how the reason of a ``none`` action for a held first goal begins
FIRST_GOAL_HELD = 'first goal held'

#: statuses of goals the planner made from a request (a later OK goal may replace them)
_PLANNED = (StrikeGoal.STATUS_OK, StrikeGoal.STATUS_REJECTED_WORKSPACE,
            StrikeGoal.STATUS_REJECTED_LIMITS, StrikeGoal.STATUS_NO_SOLUTION)
_STATUSES = _PLANNED + (StrikeGoal.STATUS_TOO_LATE, StrikeGoal.STATUS_CANCELLED)


@dataclass(frozen=True)
class GoalConfig:
    """How goals follow the predictions (see the module doc); times [s], distances [m]."""

    lead_time: float = 0.1          #: the driver needs a goal this long before the hit
    send_sigma: float = 0.05        #: a first goal waits for a strike sigma this small [m]
    send_margin: float = 0.02       #: ... or for the deadline minus this, at the latest [s]
    replan_period: float = 0.02     #: fewest seconds between two plans of one ball
    replan_distance: float = 0.01   #: a hit point or target move that re-plans at once
    lost_timeout: float = 0.25      #: no prediction for this long before the hit: lost
    forget_after: float = 2.0       #: a trajectory is dropped this long after its hit
    max_trajectories: int = 64      #: most trajectories kept at once

    def __post_init__(self) -> None:
        for key in ('lead_time', 'send_sigma', 'send_margin', 'replan_period',
                    'replan_distance', 'lost_timeout', 'forget_after'):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f'{key}: must be a finite number >= 0, got {v!r}')
        if not (isinstance(self.max_trajectories, int) and self.max_trajectories >= 1):
            raise ValueError(f'max_trajectories: must be an integer >= 1, got '
                             f'{self.max_trajectories!r}')


class Action(NamedTuple):
    """What to do for a trajectory: one of the ACTION_* kinds, its request (the latest
    one; None for a cancel without one) and why."""

    kind: str
    trajectory_id: int
    request: Optional[StrikeRequest]
    reason: str = ''


@dataclass
class _Ball:
    """What the book knows of one trajectory."""

    request: Optional[StrikeRequest] = None   #: latest strike request
    t_hit: float = math.nan                   #: latest predicted hit time [s]
    stamp: float = -math.inf                  #: stamp of the latest prediction [s]
    seen: float = -math.inf                   #: when it arrived (book clock) [s]
    status: Optional[int] = None              #: status of the last goal sent
    goal_id: int = 0                          #: id of the last goal sent (0 = none)
    planned_at: float = -math.inf             #: when the last plan was sent [s]
    planned_hit: Optional[np.ndarray] = None  #: hit point of the last plan
    planned_target: Optional[np.ndarray] = None
    ok_stands: bool = False                   #: a STATUS_OK goal sent, not cancelled since
    held: bool = False                        #: a first goal held for a surer prediction
    was_held: bool = False                    #: ... at some time (counted once)


def _moved(a: Optional[np.ndarray], b: np.ndarray, distance: float) -> bool:
    return a is None or float(np.linalg.norm(a - b)) > distance


class GoalBook:
    """Per-trajectory goal state of a planner node (see the module doc)."""

    def __init__(self, config: GoalConfig = GoalConfig()):
        self.config = config
        self.balls: 'OrderedDict[int, _Ball]' = OrderedDict()
        self.last_goal_id = 0
        #: balls whose first goal the book held for a surer prediction (each counted once)
        self.first_goals_held = 0

    def __len__(self) -> int:
        return len(self.balls)

    def deadline(self, t_hit: float) -> float:
        """The time by which a goal for a hit at `t_hit` must be out [s]."""
        return t_hit - self.config.lead_time

    def send_by(self, t_hit: float) -> float:
        """The last moment to plan a held first goal for a hit at `t_hit` [s]: the
        deadline minus ``send_margin``."""
        return self.deadline(t_hit) - self.config.send_margin

    def ok_stands(self, trajectory_id: int) -> bool:
        """Whether a STATUS_OK goal of the trajectory stands (sent, not cancelled)."""
        ball = self.balls.get(trajectory_id)
        return ball is not None and ball.ok_stands

    def last_status(self, trajectory_id: int) -> Optional[int]:
        """Status of the last goal sent for a trajectory (None: none, or forgotten)."""
        ball = self.balls.get(trajectory_id)
        return None if ball is None else ball.status

    def on_prediction(self, trajectory_id: int, now: float, stamp: float,
                      request: Optional[StrikeRequest],
                      sigma: Optional[float] = None) -> Action:
        """The action for a prediction stamped `stamp` arriving at `now`; `request` is its
        strike request, or None when it predicts no strike; `sigma` [m] the standard
        deviation of its strike point (None: unknown)."""
        self._prune(now)
        tid = int(trajectory_id)
        ball = self.balls.get(tid)
        if ball is None:
            ball = self.balls[tid] = _Ball()
            self._bound()
        self.balls.move_to_end(tid)
        if not stamp > ball.stamp:
            return Action(ACTION_NONE, tid, ball.request,
                          f'prediction stamped {stamp:.4f} s is not newer than '
                          f'{ball.stamp:.4f} s')
        ball.stamp, ball.seen = stamp, now
        if request is None:
            ball.held = False                   # a withdrawn strike is never planned later
            if self._goal_out(ball) and not now > self.deadline(ball.t_hit):
                return Action(ACTION_CANCEL, tid, ball.request,
                              'prediction withdrawn (no strike predicted)')
            return Action(ACTION_NONE, tid, None, 'no strike predicted')
        if ball.status is not None and now > self.deadline(ball.t_hit):
            # past the deadline of the goals sent: the ball is settled, whatever a later
            # prediction says (after the hit it may follow the returned ball)
            if ball.ok_stands or ball.status == StrikeGoal.STATUS_TOO_LATE:
                return Action(ACTION_NONE, tid, ball.request, 'past the deadline; settled')
            return Action(ACTION_TOO_LATE, tid, ball.request or request,
                          self._late_reason(now, ball.t_hit))
        if now > self.deadline(request.t_hit):
            # too late for this hit time; an OK goal that stands keeps its own (the world
            # executes it, and a cancel or a lost ball is still judged by its deadline)
            if not ball.ok_stands:
                ball.request, ball.t_hit = request, request.t_hit
            return Action(ACTION_TOO_LATE, tid, request, self._late_reason(now, request.t_hit))
        ball.request, ball.t_hit = request, request.t_hit
        if ball.status in _PLANNED:
            d = self.config.replan_distance
            moved = (_moved(ball.planned_hit, request.hit_point, d)
                     or _moved(ball.planned_target, request.target, d))
            if not moved and now - ball.planned_at < self.config.replan_period:
                return Action(ACTION_NONE, tid, request, 'rate limited')
        elif (ball.status is None and sigma is not None and sigma > self.config.send_sigma
              and now < self.send_by(request.t_hit)):
            ball.held = True
            if not ball.was_held:
                ball.was_held = True
                self.first_goals_held += 1
            return Action(ACTION_NONE, tid, request,
                          f'{FIRST_GOAL_HELD}: strike sigma {sigma * 1e3:.0f} mm above '
                          f'send_sigma {self.config.send_sigma * 1e3:.0f} mm, until '
                          f'{self.send_by(request.t_hit):.3f} s')
        ball.held = False
        return Action(ACTION_PLAN, tid, request)

    def _late_reason(self, now: float, t_hit: float) -> str:
        return (f'prediction {(now - self.deadline(t_hit)) * 1e3:.0f} ms after the deadline '
                f'(hit at {t_hit:.3f} s, lead time {self.config.lead_time * 1e3:.0f} ms)')

    def sent(self, trajectory_id: int, status: int, now: float,
             request: Optional[StrikeRequest] = None) -> int:
        """Record a goal sent for a trajectory (status STATUS_*, planned from `request`
        when it was planned); returns its goal id."""
        if status not in _STATUSES:
            raise ValueError(f'status: unknown goal status {status!r}')
        tid = int(trajectory_id)
        ball = self.balls.get(tid)
        if ball is None:
            ball = self.balls[tid] = _Ball()
            self._bound()
        self.last_goal_id += 1
        ball.status, ball.goal_id = int(status), self.last_goal_id
        if status == StrikeGoal.STATUS_OK:
            ball.ok_stands = True
        elif status == StrikeGoal.STATUS_CANCELLED:
            ball.ok_stands = False
        if status in _PLANNED and request is not None:
            ball.planned_at = now
            ball.planned_hit = request.hit_point.copy()
            ball.planned_target = request.target.copy()
        return self.last_goal_id

    def poll(self, now: float) -> List[Action]:
        """A ``cancel`` for every ball lost at `now`, and a ``plan`` for every held first
        goal whose last moment has come (see the module doc)."""
        self._prune(now)
        out = []
        for tid, ball in self.balls.items():
            if (ball.held and ball.status is None and ball.request is not None
                    and self.send_by(ball.t_hit) <= now <= self.deadline(ball.t_hit)
                    and now - ball.seen <= self.config.lost_timeout):
                ball.held = False
                out.append(Action(ACTION_PLAN, tid, ball.request,
                                  'held first goal: its last moment'))
                continue
            if (self._goal_out(ball) and not now > self.deadline(ball.t_hit)
                    and now - ball.seen > self.config.lost_timeout):
                out.append(Action(ACTION_CANCEL, tid, ball.request,
                                  f'ball lost: no prediction for {now - ball.seen:.3f} s '
                                  f'(lost_timeout {self.config.lost_timeout:.3f} s)'))
        return out

    @staticmethod
    def _goal_out(ball: _Ball) -> bool:
        return ball.status in _PLANNED or ball.ok_stands

    def _prune(self, now: float) -> None:
        old = [tid for tid, b in self.balls.items()
               if now > b.t_hit + self.config.forget_after
               or (math.isnan(b.t_hit) and now > b.seen + self.config.forget_after)]
        for tid in old:
            del self.balls[tid]

    def _bound(self) -> None:
        while len(self.balls) > self.config.max_trajectories:
            self.balls.popitem(last=False)
