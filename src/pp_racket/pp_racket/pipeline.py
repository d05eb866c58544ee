"""The planner node's core (no rclpy): a prediction message in, the goal messages to
publish out, every goal through the safety gate.

:class:`PlannerCore` does what the node does on each prediction and each poll, so that a
test or a bench can drive it with any input sequence and a clock of its own:

1. the prediction's frame and fields (pp_racket.adapters; a bad one is refused, counted),
   and the incoming spin from ``spin_source`` (pp_racket.adapters.SPIN_SOURCES: by default
   the prediction's own when it gives one, else the estimate from its velocities);
2. its age: a prediction stamped further than ``workspace.max_prediction_age`` from the
   clock is stale (the predictor stopped, a backlog; or from the future: another clock):
   refused, counted,
   and the goal book never sees it, so a goal out for the ball is cancelled once the
   book's ``lost_timeout`` passes without a fresh prediction;
3. the goal book's action (pp_racket.goals: plan, re-plan, too late, cancel; a ball's
   first goal waits for a strike sigma within ``send_sigma``, from the prediction's
   ``strike_point_covariance`` (pp_racket.adapters.strike_sigma), or for its last moment,
   when :meth:`PlannerCore.poll` plans it if no prediction came);
4. for a plan: the hit point against the box, the planner, the workspace check;
5. the goal message, stamped with the prediction's stamp, and the last gate
   (pp_racket.safety.gate) on the clock read again: a refused STATUS_OK goal goes out
   with the gate's status and reason instead, a stale one not at all.

A first goal held counts ``first_goal_held`` (once per ball), one planned at its last
moment by the poll ``first_goal_last_moment``. Each plan counts the source its spin came
from in ``counts`` (``spin_prediction``, ``spin_estimate``, ``spin_none``:
:data:`SPIN_COUNTS`), and ``spin_used`` is the source of
the latest plan's. Refusals are counted in ``counts`` and in ``faults`` (a
pp_common.faults.FaultLog by kind, :data:`PLANNER_FAULTS`, with the latest reason of each:
the node logs its throttled lines) and reported through ``on_refusal(what, reason)``; so
are numpy's floating-point warnings inside a planner (the plan itself then goes through
the checks and the gate as any other). Time comes from ``clock()`` [s], the node's clock.

With an ``identification`` (pp_racket.identification.Identification), every STATUS_OK goal
sent and every cancel is told to it, and :meth:`PlannerCore.poll_identification` ends the
strikes whose return was seen, building the planner again with the identified racket when
one moved the estimate.
"""

import time
import warnings
from collections import Counter
from typing import Callable, List, Optional

from pp_common.faults import FaultLog
from pp_common.stamps import from_time
from pp_msgs.msg import PredictedTrajectory, StrikeGoal
from pp_physics.hit import HitBox, HitPolicy, inset
from pp_racket.adapters import (cancel_goal, check_spin_source, goal_to_msg, planner_hit,
                                SPIN_AUTO, SPIN_USED, STATUS_CODES, strike_request,
                                strike_sigma)
from pp_racket.base import NoSolution, Planner, PlannerConfig
from pp_racket.goals import ACTION_CANCEL, ACTION_PLAN, ACTION_TOO_LATE, GoalBook
from pp_racket.identification import Identification
from pp_racket.registry import make_planner
from pp_racket.safety import gate
from pp_racket.targets import TargetSelector
from pp_racket.workspace import (STATUS_NO_SOLUTION, STATUS_OK, STATUS_REJECTED_LIMITS,
                                 STATUS_STALE)
from pp_racket.workspace import Workspace

#: [s] a prediction stamped further than this from the clock means the two clocks differ
#: (use_sim_time false against a simulated world, say): the stale reason says so
CLOCK_SKEW_WARNING = 5.0
#: stands in for the target of a prediction without a strike (which plans nothing)
NO_TARGET = (0.0, 0.0, 0.0)

#: the kinds of refusal counted (the node adds its own: unreadable messages, targets)
PLANNER_FAULTS = ('prediction rejected', 'prediction stale', 'prediction from the future',
                  'planner numeric warning', 'planner failed', 'goal stale',
                  'goal refused by the safety gate')

#: the spin source used -> its counter in ``PlannerCore.counts`` (one per plan)
SPIN_COUNTS = {used: f'spin_{used}' for used in SPIN_USED}

Refusal = Callable[[str, str], None]


def _ignore(what: str, reason: str) -> None:
    return None


class PlannerCore:
    """Predictions to gated strike goals (see the module doc). ``planner``, its
    ``planner_name``, ``targets``, ``spin_source`` and ``book.config`` may be replaced
    between calls; ``workspace`` and ``planner_config`` are fixed. ValueError for an
    unknown ``spin_source``."""

    def __init__(self, planner: Planner, planner_name: str, planner_config: PlannerConfig,
                 workspace: Workspace, book: GoalBook, targets: TargetSelector,
                 clock: Callable[[], float], frame_id: str = 'table',
                 spin_source: str = SPIN_AUTO, on_refusal: Refusal = _ignore,
                 hit_policy: Optional[HitPolicy] = None,
                 identification: Optional[Identification] = None):
        self.planner, self.planner_name = planner, planner_name
        self.planner_config, self.workspace = planner_config, workspace
        self.book, self.targets, self.clock = book, targets, clock
        self.frame_id, self.spin_source = frame_id, check_spin_source(spin_source)
        self.on_refusal = on_refusal
        #: the racket identification (None: none), told of every OK goal and cancel
        self.identification = identification
        #: the planner's hit policy (None: the prediction's hit), chosen in the workspace box
        self.hit_policy = hit_policy
        # the ball centre's box: the workspace box less the racket's offset from it
        r = planner_config.ball.radius
        self.hit_box = HitBox(inset(workspace.x_range, r), inset(workspace.y_range, r),
                              inset(workspace.z_range, r))
        self.radius = planner_config.ball.radius
        self.counts = Counter()
        self.faults = FaultLog(PLANNER_FAULTS)
        self.spin_used = None   # the spin source of the latest plan (SPIN_USED)
        self._source = None     # the stamp (builtin_interfaces/Time) of the prediction in hand
        self._spin = None       # the spin source of the request in hand

    def refuse(self, what: str, reason: str) -> None:
        """Count a refusal (``counts``, ``faults``) and report it."""
        self.counts[what] += 1
        self.faults.add(what, reason)
        self.on_refusal(what, f'{reason} ({self.counts[what]} so far)')

    def on_prediction(self, msg: PredictedTrajectory) -> List[StrikeGoal]:
        """The goals to publish for a prediction, in order (often none)."""
        now = self.clock()
        try:
            if msg.header.frame_id != self.frame_id:
                raise ValueError(f'frame_id {msg.header.frame_id!r} is not '
                                 f'{self.frame_id!r}')
            tid = int(msg.trajectory_id)
            # a ball's first goal: the earliest hit the robot can make (its lead time and
            # the send margin from now on); once an OK goal stands, its hit is refined
            # where the policy puts it (moving it later each time the deadline came near
            # would slide the hit to the box's far side)
            t_min = (None if self.book.ok_stands(tid)
                     else now + self.workspace.lead_time + self.book.config.send_margin)
            own = planner_hit(msg, self.hit_box, self.hit_policy, t_min)
            has_strike = msg.strike_valid if own is None else own is not False
            # a ball takes its pattern target once it has a strike to plan
            target = self.targets.target_for(tid)[0] if has_strike else NO_TARGET
            request, spin = strike_request(msg, target, self.planner_config.ball,
                                           self.spin_source, own)
            # the prediction's strike covariance says how sure it is, also of a hit the
            # planner chose on its flight (the first goal's hold, send_sigma)
            sigma = strike_sigma(msg) if request is not None else None
        except ValueError as exc:
            self.refuse('prediction rejected', str(exc))
            return []
        stamp = from_time(msg.header.stamp)
        status, reason = self.workspace.check_age(stamp, now)
        if status != STATUS_OK:
            if abs(stamp - now) > CLOCK_SKEW_WARNING:
                reason += ('; the stamps are not on the node clock (against a simulated '
                           'world, set use_sim_time true)')
            self.refuse('prediction stale' if now > stamp else 'prediction from the future',
                        reason)
            return []
        self._source, self._spin = msg.header.stamp, spin
        try:
            action = self.book.on_prediction(tid, now, stamp, request, sigma)
            held = self.book.first_goals_held - self.counts['first_goal_held']
            if held:
                self.counts['first_goal_held'] += held
            return self._act(action, now, stamp)
        finally:
            self._source = self._spin = None

    def poll(self) -> List[StrikeGoal]:
        """The cancels of the balls lost by now, and the held first goals whose last
        moment has come."""
        now = self.clock()
        out = []
        for action in self.book.poll(now):
            if action.kind == ACTION_PLAN:
                self.counts['first_goal_last_moment'] += 1
            out += self._act(action, now, now)
        return out

    def _act(self, action, now: float, stamp: float) -> List[StrikeGoal]:
        tid, req = action.trajectory_id, action.request
        if action.kind == ACTION_PLAN:
            return self._plan(tid, req, now, stamp)
        if action.kind == ACTION_TOO_LATE:
            gid = self.book.sent(tid, StrikeGoal.STATUS_TOO_LATE, now, req)
            return [self._stamped(goal_to_msg(stamp, self.frame_id, tid, gid, self.planner_name,
                                              StrikeGoal.STATUS_TOO_LATE, action.reason, req,
                                              None, self.workspace.lead_time, self.radius))]
        if action.kind == ACTION_CANCEL:
            if self.identification is not None:
                self.identification.on_cancel(tid)
            gid = self.book.sent(tid, StrikeGoal.STATUS_CANCELLED, now)
            return [self._stamped(cancel_goal(stamp, self.frame_id, tid, gid,
                                              self.planner_name, action.reason, req,
                                              self.workspace.lead_time))]
        return []

    def _solve(self, tid: int, req, now: float):
        """(status name, reason, plan or None) of a request."""
        status, reason = self.workspace.check_hit_point(req.hit_point)
        if status != STATUS_OK:                # no plan for a ball the arm cannot reach
            return status, reason, None
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter('always', RuntimeWarning)
                plan = self.planner.plan(req)
            numeric = [w for w in caught if issubclass(w.category, RuntimeWarning)]
            if numeric:     # counted and logged by the node, not printed on stderr
                self.refuse('planner numeric warning', f'planner {self.planner_name} on '
                            f'ball {tid}: numpy warned {len(numeric)} time(s), first: '
                            f'{numeric[0].message}')
            status, reason = self.workspace.check(req, plan, now)
        except NoSolution as exc:
            status, reason = self.workspace.check(req, None, now)
            return status, (str(exc) if status == STATUS_NO_SOLUTION else reason), None
        except Exception as exc:   # a planner fault (or a malformed plan) must not stop us
            self.refuse('planner failed', f'planner {self.planner_name} on ball {tid}: '
                        f'{exc!r}')
            return STATUS_NO_SOLUTION, f'planner failed: {exc!r}', None
        return status, reason, plan

    def _stamped(self, goal: StrikeGoal) -> StrikeGoal:
        """The goal with the exact stamp of the prediction in hand (seconds as a double
        keep a wall-clock stamp only to 0.24 us)."""
        if self._source is not None:
            goal.header.stamp = type(self._source)(sec=self._source.sec,
                                                   nanosec=self._source.nanosec)
        return goal

    def _goal(self, stamp: float, code: int, reason: str, req, plan) -> StrikeGoal:
        return self._stamped(goal_to_msg(stamp, self.frame_id, 0, 0, self.planner_name, code,
                                         reason, req, plan, self.workspace.lead_time,
                                         self.radius))

    def _plan(self, tid: int, req, now: float, stamp: float) -> List[StrikeGoal]:
        if self._spin is not None:
            self.spin_used = self._spin
            self.counts[SPIN_COUNTS[self._spin]] += 1
        t0 = time.perf_counter()
        status, reason, plan = self._solve(tid, req, now)
        self.counts['plan_seconds'] += time.perf_counter() - t0
        self.counts['plans'] += 1
        code = STATUS_CODES[status]
        if code == StrikeGoal.STATUS_OK:
            try:
                goal = self._goal(stamp, code, reason, req, plan)
                status, reason = gate(goal, self.workspace, self.clock(), self.frame_id,
                                      self.radius)
            except ValueError as exc:    # a plan the message cannot carry
                status, reason = STATUS_REJECTED_LIMITS, f'goal not representable: {exc}'
            if status == STATUS_STALE:
                self.refuse('goal stale', reason)
                return []
            if status != STATUS_OK:
                self.refuse('goal refused by the safety gate', reason)
                code, reason, plan = STATUS_CODES[status], f'safety gate: {reason}', None
        if code != StrikeGoal.STATUS_OK:
            goal = self._goal(stamp, code, reason, req, None)
        goal.trajectory_id = int(tid)
        goal.goal_id = self.book.sent(tid, code, now, req)
        if self.identification is not None and code == StrikeGoal.STATUS_OK:
            racket = getattr(self.planner, 'config', self.planner_config).racket
            self.identification.on_goal(tid, goal.goal_id, req, plan, racket)
        return [goal]

    def poll_identification(self, now: float):
        """The strikes the identification ended by ``now`` (pp_racket.strike_observer.
        StrikeOutcome); when one moved the estimate, the planner is built again with it."""
        if self.identification is None:
            return []
        out = self.identification.poll(now)
        if any(o.used for o in out):
            self.use_identified_racket()
        return out

    def use_identified_racket(self) -> None:
        """Build the planner again for the identification's configuration (the identified
        racket while it is enabled, else the nominal one)."""
        if self.identification is not None:
            self.planner = make_planner(self.planner_name,
                                        self.identification.planner_config())
