"""Planner node: predicted trajectories in, strike goals out.

Subscribes
  `prediction_topic` (pp_msgs/PredictedTrajectory, reliable): the predictor's output
  `target_topic` (geometry_msgs/PointStamped, frame `frame_id`): a landing target that
    overrides the rally pattern until a point with a NaN coordinate clears it
Publishes
  `goal_topic` (pp_msgs/StrikeGoal, reliable): every goal, also the rejected ones with
    their reason, the too-late ones and the cancels
  `pose_topic` (geometry_msgs/PoseStamped) and `twist_topic` (geometry_msgs/TwistStamped):
    the racket pose and velocity of each STATUS_OK goal, stamped with the hit time

On each prediction: its strike request (pp_racket.adapters) for the ball's landing target
(pp_racket.targets), what to do (pp_racket.goals: plan, re-plan at most every
`replan_period`, too late, cancel), the plan of the `planner`, the workspace check
(pp_racket.workspace), the goal. Time is the node's clock: in simulation run it with
`use_sim_time` true, so that it follows the world's /clock like the predictions' stamps.

`planner`, `target_pattern`, `default_target` and the re-plan parameters may change at
run time (validated first, refused with the reason); the speed mode and the workspace are
read-only and checked at start: a bad value stops the node with one line saying which.
"""

import time
from collections import Counter

from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped
from rclpy.node import Node

from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import (declare_dataclass_parameters, descriptor,
                                  ValidatedParameters)
from pp_common.ros_qos import reliable, RELIABLE_QOS
from pp_common.stamps import from_time
from pp_msgs.msg import PredictedTrajectory, StrikeGoal
from pp_racket.adapters import cancel_goal, goal_to_msg, pose_pair, request_from_prediction
from pp_racket.adapters import target_from_msg
from pp_racket.base import NoSolution, PlannerConfig, SPEED_MODES
from pp_racket.goals import ACTION_CANCEL, ACTION_PLAN, ACTION_TOO_LATE, GoalBook, GoalConfig
from pp_racket.registry import make_planner, planner_names
from pp_racket.targets import PATTERNS, TargetSelector
from pp_racket.workspace import STATUS_NO_SOLUTION as WS_NO_SOLUTION
from pp_racket.workspace import STATUS_OK as WS_OK, STATUSES, Workspace

#: predictions in: reliable, keep the latest only: a planner slower than the predictor
#: plans from the newest prediction instead of working through a backlog of stale ones
PREDICTION_QOS = reliable(1)
#: [s] how often lost balls are looked for
POLL_PERIOD = 0.01
#: [s] a prediction stamped further than this from the node's clock means the two clocks
#: differ (use_sim_time false against a simulated world, say)
CLOCK_SKEW_WARNING = 5.0
#: stands in for the target of a prediction without a strike (which plans nothing)
NO_TARGET = (0.0, 0.0, 0.0)
_GOAL_PARAMS = ('replan_period', 'replan_distance', 'lost_timeout')
_TARGET_PARAMS = ('target_pattern', 'default_target')
_STATUS_NAMES = {getattr(StrikeGoal, n): n[len('STATUS_'):].lower()
                 for n in dir(StrikeGoal) if n.startswith('STATUS_')}


class PlannerNode(Node):
    """Plans a strike goal for each predicted ball and re-plans as predictions improve."""

    def __init__(self):
        super().__init__('planner')
        ro = dict(read_only=True)
        params = [
            ('planner', 'physics', descriptor(f'racket planner, one of {planner_names()}')),
            ('speed_mode', 'fixed', descriptor(
                f'racket speed: {SPEED_MODES[0]} (racket_speed along swing_direction) or '
                f'{SPEED_MODES[1]} (the planner chooses it)', **ro)),
            ('racket_speed', 1.5, descriptor('racket speed of the fixed mode [m/s]',
                                             float_range=(0.0, 20.0), **ro)),
            ('swing_direction', [1.0, 0.0, 0.0], descriptor(
                'racket velocity direction of the fixed mode (table frame)', **ro)),
            ('max_racket_speed', 8.0, descriptor('fastest racket of the free mode [m/s]',
                                                 float_range=(0.0, 20.0), **ro)),
            ('target_pattern', 'fixed', descriptor(f'landing targets, one of {PATTERNS}')),
            ('default_target', [2.1, 0.0, 0.0], descriptor(
                "landing target of the fixed pattern [m] (opponent's half, z = 0)")),
            ('replan_period', 0.05, descriptor('fewest seconds between two plans of a ball',
                                               float_range=(0.0, 10.0))),
            ('replan_distance', 0.02, descriptor(
                'hit point or target move that re-plans at once [m]',
                float_range=(0.0, 10.0))),
            ('lost_timeout', 0.25, descriptor(
                'no prediction for this long before the hit cancels the goal [s]',
                float_range=(0.001, 10.0))),
            ('spin_estimate', True, descriptor(
                'give the planner the incoming spin the predicted velocities imply at the '
                'strike (else the spin is unknown)')),
            ('frame_id', 'table', descriptor('world frame of predictions and goals', **ro)),
            ('prediction_topic', 'ball/prediction', descriptor('PredictedTrajectory input',
                                                               **ro)),
            ('target_topic', 'racket/target', descriptor('PointStamped target input', **ro)),
            ('goal_topic', 'strike_goal', descriptor('StrikeGoal output', **ro)),
            ('pose_topic', 'racket/pose', descriptor('PoseStamped output', **ro)),
            ('twist_topic', 'racket/twist', descriptor('TwistStamped output', **ro)),
        ]
        with start_up_checks(self):
            for name, default, desc in params:
                self.declare_parameter(name, default, desc)
            self._configure()
        g = self.get_parameter
        self.counts = Counter()
        self.goal_pub = self.create_publisher(StrikeGoal, g('goal_topic').value, RELIABLE_QOS)
        self.pose_pub = self.create_publisher(PoseStamped, g('pose_topic').value, RELIABLE_QOS)
        self.twist_pub = self.create_publisher(TwistStamped, g('twist_topic').value,
                                               RELIABLE_QOS)
        self.pred_sub = self.create_subscription(
            PredictedTrajectory, g('prediction_topic').value, self._on_prediction, PREDICTION_QOS)
        self.target_sub = self.create_subscription(
            PointStamped, g('target_topic').value, self._on_target, RELIABLE_QOS)
        self.timer = self.create_timer(POLL_PERIOD, self._poll)
        ValidatedParameters(self, self._validate, self._apply)
        self.get_logger().info(
            f'planner {self.planner_name} ({self.planner_config.speed_mode} speed), targets '
            f'{self.targets.pattern}: {self.pred_sub.topic_name} -> {self.goal_pub.topic_name}')

    def _configure(self):
        """Build the cores from the start-up parameters; ValueError names a bad one."""
        g = self.get_parameter
        self.workspace = declare_dataclass_parameters(self, Workspace, 'workspace.',
                                                      read_only=True)
        try:
            self.planner_config = PlannerConfig(
                speed_mode=g('speed_mode').value, racket_speed=g('racket_speed').value,
                swing_direction=tuple(g('swing_direction').value),
                max_racket_speed=g('max_racket_speed').value)
        except TypeError as exc:
            raise ValueError(str(exc)) from exc
        self.frame_id = g('frame_id').value
        self.radius = self.planner_config.ball.radius
        self.planner_name = g('planner').value
        self.planner = make_planner(self.planner_name, self.planner_config)
        self.targets = self._make_targets({})
        self.book = GoalBook(self._goal_config({}))

    def _goal_config(self, new) -> GoalConfig:
        v = {k: new.get(k, self.get_parameter(k).value) for k in _GOAL_PARAMS}
        return GoalConfig(lead_time=self.workspace.lead_time, **v)

    def _make_targets(self, new) -> TargetSelector:
        v = {k: new.get(k, self.get_parameter(k).value) for k in _TARGET_PARAMS}
        return TargetSelector(v['target_pattern'], tuple(v['default_target']),
                              self.planner_config.table)

    def _validate(self, params):
        """The cores a parameter update needs (ValueError refuses it)."""
        new = {p.name: p.value for p in params}
        change = {}
        if 'planner' in new:
            change['planner'] = (new['planner'], make_planner(new['planner'],
                                                              self.planner_config))
        if any(k in new for k in _TARGET_PARAMS):
            change['targets'] = self._make_targets(new)
        if any(k in new for k in _GOAL_PARAMS):
            change['goals'] = self._goal_config(new)
        return change

    def _apply(self, change):
        if 'planner' in change:
            self.planner_name, self.planner = change['planner']
            self.get_logger().info(f'switched to planner {self.planner_name}')
        if 'targets' in change:
            change['targets'].override = self.targets.override
            self.targets = change['targets']
            self.get_logger().info(f'target pattern {self.targets.pattern}')
        if 'goals' in change:
            self.book.config = change['goals']

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _refuse(self, what: str, exc: Exception) -> None:
        self.counts[what] += 1
        self.get_logger().warning(f'{what}: {exc} ({self.counts[what]} so far)',
                                  throttle_duration_sec=1.0)

    def _on_target(self, msg: PointStamped):
        try:
            point = target_from_msg(msg, self.frame_id)
            if point is None:
                self.targets.clear_override()
                self.get_logger().info('target override cleared')
            else:
                self.targets.set_override(point)
                self.get_logger().info(f'target override {point.round(3).tolist()}')
        except ValueError as exc:
            self._refuse('target refused', exc)

    def _on_prediction(self, msg: PredictedTrajectory):
        now = self._now()
        try:
            if msg.header.frame_id != self.frame_id:
                raise ValueError(f'frame_id {msg.header.frame_id!r} is not '
                                 f'{self.frame_id!r}')
            tid = int(msg.trajectory_id)
            # a ball takes its pattern target once it has a strike to plan
            target = self.targets.target_for(tid)[0] if msg.strike_valid else NO_TARGET
            request = request_from_prediction(msg, target, self.planner_config.ball,
                                              self.get_parameter('spin_estimate').value)
        except ValueError as exc:
            self._refuse('prediction rejected', exc)
            return
        stamp = from_time(msg.header.stamp)
        if abs(stamp - now) > CLOCK_SKEW_WARNING:
            self.get_logger().warning(
                f'prediction stamped {stamp - now:+.1f} s from the node clock (against a '
                f'simulated world, set use_sim_time true)', throttle_duration_sec=5.0)
        self._act(self.book.on_prediction(tid, now, stamp, request), now, stamp)

    def _poll(self):
        now = self._now()
        for action in self.book.poll(now):
            self._act(action, now, now)

    def _act(self, action, now: float, stamp: float):
        tid, req = action.trajectory_id, action.request
        if action.kind == ACTION_PLAN:
            self._plan(tid, req, now, stamp)
        elif action.kind == ACTION_TOO_LATE:
            gid = self.book.sent(tid, StrikeGoal.STATUS_TOO_LATE, now, req)
            self._publish(goal_to_msg(stamp, self.frame_id, tid, gid, self.planner_name,
                                      StrikeGoal.STATUS_TOO_LATE, action.reason, req, None,
                                      self.workspace.lead_time, self.radius))
        elif action.kind == ACTION_CANCEL:
            gid = self.book.sent(tid, StrikeGoal.STATUS_CANCELLED, now)
            self._publish(cancel_goal(stamp, self.frame_id, tid, gid, self.planner_name,
                                      action.reason, req, self.workspace.lead_time))

    def _plan(self, tid: int, req, now: float, stamp: float):
        plan = None
        t0 = time.perf_counter()
        status, reason = self.workspace.check_hit_point(req.hit_point)
        if status == WS_OK:                    # no plan for a ball the arm cannot reach
            try:
                plan = self.planner.plan(req)
            except NoSolution as exc:
                status, reason = self.workspace.check(req, None, now)
                reason = str(exc) if status == WS_NO_SOLUTION else reason
            except Exception as exc:   # a planner fault must not stop the node
                status, reason = WS_NO_SOLUTION, f'planner failed: {exc!r}'
                self.get_logger().error(f'planner {self.planner_name} failed on ball {tid}: '
                                        f'{exc!r}', throttle_duration_sec=1.0)
            else:
                status, reason = self.workspace.check(req, plan, now)
        status = STATUSES.index(status)
        self.counts['plan_seconds'] += time.perf_counter() - t0
        gid = self.book.sent(tid, status, now, req)
        goal = goal_to_msg(stamp, self.frame_id, tid, gid, self.planner_name, status, reason,
                           req, plan, self.workspace.lead_time, self.radius)
        self._publish(goal)
        if status == StrikeGoal.STATUS_OK:
            pose, twist = pose_pair(goal)
            self.pose_pub.publish(pose)
            self.twist_pub.publish(twist)

    def _publish(self, goal: StrikeGoal):
        self.goal_pub.publish(goal)
        name = _STATUS_NAMES.get(goal.status, str(goal.status))
        self.counts[name] += 1
        if goal.status == StrikeGoal.STATUS_OK:
            self.get_logger().debug(f'goal {goal.goal_id} for ball {goal.trajectory_id}')
        else:
            self.get_logger().info(
                f'goal {goal.goal_id} for ball {goal.trajectory_id}: {name}: {goal.reason} '
                f'({self.counts[name]} {name} so far)', throttle_duration_sec=0.5)


def main(args=None):
    run_node(PlannerNode, args)


if __name__ == '__main__':
    main()
