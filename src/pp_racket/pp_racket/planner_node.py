"""Planner node: predicted trajectories in, strike goals out.

Subscribes
  `prediction_topic` (pp_msgs/PredictedTrajectory, reliable): the predictor's output
  `target_topic` (geometry_msgs/PointStamped, frame `frame_id`): a landing target that
    overrides the rally pattern until a point with a NaN coordinate clears it
  `identification.state_topic` (pp_msgs/BallState): the fused states, whose return
    flights identify the racket
Publishes
  `goal_topic` (pp_msgs/StrikeGoal, reliable): every goal, also the rejected ones with
    their reason, the too-late ones and the cancels; each signed just before it is
    published when `auth.key_file` names a key (pp_racket.goal_auth; unsigned, with one
    warning at start, when it is '')
  `pose_topic` (geometry_msgs/PoseStamped) and `twist_topic` (geometry_msgs/TwistStamped):
    the racket pose and velocity of each STATUS_OK goal, stamped with the hit time
  `identification.topic` (diagnostic_msgs/DiagnosticArray, default `diagnostics`): the
    identified racket (status `planner: racket identification`: k_e, k_e_slope, k_v, k_w,
    their standard deviations, strikes used and refused) after each strike and every 5 s
Services
  `~/reset_racket_model` (std_srvs/Trigger): the identified racket back to the nominal one

Racket identification (`identification.enabled`, default true; pp_racket.identification):
each STATUS_OK goal that stands for its ball is paired with the fused states of its return,
whose fit taken back to the hit time is the outgoing velocity (pp_racket.strike_observer);
the racket model estimator (pp_racket.racket_model) takes the strike or refuses it with the
reason (logged), and the planner is built again with the identified racket. The estimate
is read from `identification.file` at start and saved there at shutdown when it moved.

On each prediction the core (pp_racket.pipeline) does the work: its strike request
(pp_racket.adapters) for the ball's landing target (pp_racket.targets), its age (a
prediction older than `workspace.max_prediction_age` is stale: no goal), what to do
(pp_racket.goals: plan, re-plan at most every `replan_period`, too late, cancel; a
ball's first goal waits for a strike sigma within `send_sigma` or, at the latest, for
its deadline minus `send_margin`), the
plan of the `planner`, the workspace check (pp_racket.workspace), the goal, and the last
gate (pp_racket.safety): an OK goal goes out only inside every limit and before its
deadline. Time is the node's clock: in simulation run it with `use_sim_time` true, so
that it follows the world's /clock like the predictions' stamps.

`spin_source` (pp_racket.adapters.SPIN_SOURCES; default auto: the prediction's
`strike_spin` when `strike_spin_valid`, else the estimate from its velocities) says where
the planner's incoming spin comes from; each plan counts the source used (`spin_prediction`,
`spin_estimate`, `spin_none` in the report), and a change of the source used is logged.
The hit point is the planner's choice on the predicted flight through the workspace box
(pp_physics.hit): `hit_policy` (default `rising`: the first point rising through
`hit_height` above the table; `apex`, `falling`, `plane` at x = `strike_x`, or
`prediction`: the hit the prediction carries). A prediction that chose by the same
policy, height and box gives its own hit, with its covariance (the predictor's defaults
are the planner's); another is chosen on the prediction's samples after its bounce.
`planner`, `target_pattern`, `default_target`, `spin_source`, the hit parameters, the send
and re-plan parameters may change at run time (validated first, refused with the reason);
the speed mode (free by default: the benchmark's best row), the return limits
(`return.max_apex_height`, `return.min_net_clearance`: PlannerConfig) and the workspace
limits (`workspace.*`: the fields of pp_racket.workspace.Workspace with their ranges) are
read-only and checked at start: a bad or inconsistent value stops the node with one line
saying which (exit 2). Refusals (an unreadable message, a prediction refused or stale, a
target refused, a planner failure, a goal the gate refuses) are counted by kind in the
core's FaultLog (pp_common.faults) and warned about at most once a second per kind, with
the running count; the counts are in the report every 5 s.
"""

from typing import Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped
from rclpy.node import Node
from std_srvs.srv import Trigger

from pp_common.ros_checked import checked_subscription
from pp_common.ros_node import run_node, start_up_checks
from pp_common.diagnostics import Report
from pp_common.ros_params import declare_dataclass_parameters, descriptor, ValidatedParameters
from pp_common.ros_qos import reliable, RELIABLE_QOS, STREAM_QOS
from pp_common.stamps import from_time
from pp_msgs.msg import BallState, PredictedTrajectory, StrikeGoal
from pp_physics.hit import DEFAULT_HEIGHT, DEFAULT_PLANE_X, DEFAULT_POLICY, HitPolicy, POLICIES
from pp_racket.adapters import (check_spin_source, pose_pair, SPIN_AUTO, SPIN_SOURCES,
                                STATUS_NAMES, target_from_msg)
from pp_racket.base import MAX_APEX_HEIGHT, MIN_NET_CLEARANCE, PlannerConfig, SPEED_MODES
from pp_racket.goal_auth import GoalSigner, load_key
from pp_racket.goals import GoalBook, GoalConfig
from pp_racket.identification import Identification, STATUS_NAME
from pp_racket.pipeline import PlannerCore
from pp_racket.registry import make_planner, planner_names
from pp_racket.targets import PATTERNS, TargetSelector
from pp_racket.workspace import Workspace

#: predictions in: reliable, keep the latest only: a planner slower than the predictor
#: plans from the newest prediction instead of working through a backlog of stale ones
PREDICTION_QOS = reliable(1)
#: [s] how often lost balls are looked for
POLL_PERIOD = 0.01
#: [s] between two reports of what the node received and sent
REPORT_PERIOD = 5.0
_GOAL_PARAMS = ('send_sigma', 'send_margin', 'replan_period', 'replan_distance',
                'lost_timeout')
_TARGET_PARAMS = ('target_pattern', 'default_target')
#: the parameters of the planner's hit choice; `hit_policy` HIT_FROM_PREDICTION takes the
#: prediction's hit as it is
_HIT_PARAMS = ('hit_policy', 'hit_height', 'strike_x')
HIT_FROM_PREDICTION = 'prediction'


class PlannerNode(Node):
    """Plans a strike goal for each predicted ball and re-plans as predictions improve."""

    def __init__(self):
        super().__init__('planner')
        ro = dict(read_only=True)
        params = [
            ('planner', 'physics', descriptor(f'racket planner, one of {planner_names()}')),
            ('speed_mode', 'free', descriptor(
                f'racket speed: {SPEED_MODES[0]} (racket_speed along swing_direction) or '
                f'{SPEED_MODES[1]} (the planner chooses it)', **ro)),
            ('racket_speed', 1.5, descriptor('racket speed of the fixed mode [m/s]',
                                             float_range=(0.0, 20.0), **ro)),
            ('swing_direction', [1.0, 0.0, 0.0], descriptor(
                'racket velocity direction of the fixed mode (table frame)', **ro)),
            ('max_racket_speed', 8.0, descriptor('fastest racket of the free mode [m/s]',
                                                 float_range=(0.0, 20.0), **ro)),
            ('return.max_apex_height', MAX_APEX_HEIGHT, descriptor(
                "highest the planned return's ball centre may rise above the table surface "
                '[m]: a drive, not a lob (no paper gives a drive apex: docs/RACKET.md, '
                '"Return limits", has the reasoning); the free mode chooses the flight time '
                'under it, the fixed mode refuses a return over it',
                float_range=(0.0, 5.0), **ro)),
            ('return.min_net_clearance', MIN_NET_CLEARANCE, descriptor(
                "least height of the return's underside over the net top [m]",
                float_range=(0.0, 1.0), **ro)),
            ('target_pattern', 'fixed', descriptor(f'landing targets, one of {PATTERNS}')),
            ('default_target', [2.1, 0.0, 0.0], descriptor(
                "landing target of the fixed pattern [m] (opponent's half, z = 0)")),
            ('send_sigma', GoalConfig.send_sigma, descriptor(
                "a ball's first goal goes out once its strike point's standard deviation "
                "(from the prediction's strike_point_covariance) is at most this [m]; a "
                'prediction without a covariance sends at once', float_range=(0.0, 10.0))),
            ('send_margin', GoalConfig.send_margin, descriptor(
                'a held first goal goes out at the latest this long before its deadline [s] '
                '(at least the poll period, so that the poll finds it)',
                float_range=(POLL_PERIOD, 1.0))),
            ('replan_period', 0.05, descriptor('fewest seconds between two plans of a ball',
                                               float_range=(0.0, 10.0))),
            ('replan_distance', 0.02, descriptor(
                'hit point or target move that re-plans at once [m]',
                float_range=(0.0, 10.0))),
            ('lost_timeout', 0.25, descriptor(
                'no prediction for this long before the hit cancels the goal [s]',
                float_range=(0.001, 10.0))),
            ('spin_source', SPIN_AUTO, descriptor(
                f'incoming spin at the strike, one of {list(SPIN_SOURCES)}: auto = the '
                "prediction's strike_spin when valid, else the estimate from its velocities; "
                "prediction = the prediction's only; none = unknown")),
            ('hit_policy', DEFAULT_POLICY, descriptor(
                f'where to hit on the predicted flight through the workspace box, one of '
                f'{list(POLICIES)} or prediction (the hit the prediction carries); a '
                'prediction that chose by the same policy and box gives its own hit, with '
                'its covariance (pp_physics.hit)')),
            ('hit_height', DEFAULT_HEIGHT, descriptor(
                'ball centre height above the playing surface of the rising and falling '
                'policies [m]', float_range=(0.02, 1.0))),
            ('strike_x', DEFAULT_PLANE_X, descriptor(
                'strike plane x of the plane policy [m] (table frame)',
                float_range=(-0.5, 1.37))),
            ('identification.enabled', True, descriptor(
                'identify the racket contact from the returns the cameras see and plan with '
                'the estimate (pp_racket.racket_model); false: the nominal racket')),
            ('identification.file', '', descriptor(
                'file the identified racket is read from at start and saved to at shutdown '
                "('': none; a missing file starts from the nominal racket)", **ro)),
            ('identification.state_topic', 'ball/state', descriptor(
                'BallState input: the fused states of the return flights', **ro)),
            ('identification.topic', 'diagnostics', descriptor(
                'DiagnosticArray output: the estimate after each strike and every '
                f'{REPORT_PERIOD:g} s', **ro)),
            ('frame_id', 'table', descriptor('world frame of predictions and goals', **ro)),
            ('prediction_topic', 'ball/prediction', descriptor('PredictedTrajectory input',
                                                               **ro)),
            ('target_topic', 'racket/target', descriptor('PointStamped target input', **ro)),
            ('goal_topic', 'strike_goal', descriptor('StrikeGoal output', **ro)),
            ('pose_topic', 'racket/pose', descriptor('PoseStamped output', **ro)),
            ('twist_topic', 'racket/twist', descriptor('TwistStamped output', **ro)),
            ('auth.key_file', '', descriptor(
                'key file every goal is signed with just before it is published (hex text, '
                'mode 0600: pp auth keygen; pp_racket.goal_auth); empty: goals '
                'unauthenticated',
                **ro)),
            ('auth.key_id', '', descriptor(
                "the key's id in the goals ('': the first 8 hex digits of its SHA-256)",
                **ro)),
        ]
        with start_up_checks(self):
            for name, default, desc in params:
                self.declare_parameter(name, default, desc)
            self._configure()
            self.signer = self._signer()
        g = self.get_parameter
        self.goal_pub = self.create_publisher(StrikeGoal, g('goal_topic').value, RELIABLE_QOS)
        self.pose_pub = self.create_publisher(PoseStamped, g('pose_topic').value, RELIABLE_QOS)
        self.twist_pub = self.create_publisher(TwistStamped, g('twist_topic').value,
                                               RELIABLE_QOS)
        self.pred_sub = checked_subscription(
            self, PredictedTrajectory, g('prediction_topic').value, self._on_prediction,
            PREDICTION_QOS, lambda exc: self._on_malformed('predictions', exc))
        self.target_sub = checked_subscription(
            self, PointStamped, g('target_topic').value, self._on_target, RELIABLE_QOS,
            lambda exc: self._on_malformed('targets', exc))
        self.state_sub = checked_subscription(
            self, BallState, g('identification.state_topic').value, self._on_state,
            STREAM_QOS, lambda exc: self._on_malformed('states', exc))
        self.diag_pub = self.create_publisher(DiagnosticArray,
                                              g('identification.topic').value, RELIABLE_QOS)
        self.reset_srv = self.create_service(Trigger, '~/reset_racket_model', self._on_reset)
        self.timer = self.create_timer(POLL_PERIOD, self._poll)
        self.received = {'predictions': 0, 'targets': 0, 'states': 0}
        self._reported = None
        self.create_timer(REPORT_PERIOD, self._report)
        ValidatedParameters(self, self._validate, self._apply)
        self.get_logger().info(
            f'planner {self.core.planner_name} ({self.planner_config.speed_mode} speed), '
            f'targets {self.core.targets.pattern}: {self.pred_sub.topic_name} -> '
            f'{self.goal_pub.topic_name}')
        self.get_logger().info(f'racket identification '
                               f'{"on" if self.identification.enabled else "off"}: '
                               f'{self.identification.loaded}')
        if self.signer is None:
            self.get_logger().warning(f'goals on {self.goal_pub.topic_name} are '
                                      'unauthenticated: no auth.key_file given')
        else:
            self.get_logger().info(f'goals signed with key_id {self.signer.key_id}')

    def _configure(self):
        """Build the cores from the start-up parameters; ValueError names a bad one."""
        g = self.get_parameter
        # the read-only `workspace.*` parameters, with their ranges (ValueError names a bad
        # or inconsistent one)
        self.workspace = declare_dataclass_parameters(self, Workspace, 'workspace.',
                                                      read_only=True)
        try:
            self.planner_config = PlannerConfig(
                speed_mode=g('speed_mode').value, racket_speed=g('racket_speed').value,
                swing_direction=tuple(g('swing_direction').value),
                max_racket_speed=g('max_racket_speed').value,
                max_apex_height=g('return.max_apex_height').value,
                min_net_clearance=g('return.min_net_clearance').value)
        except TypeError as exc:
            raise ValueError(str(exc)) from exc
        self.workspace.check_planner_config(self.planner_config)
        self.frame_id = g('frame_id').value
        name = g('planner').value
        self.identification = Identification(self.planner_config,
                                             g('identification.enabled').value,
                                             g('identification.file').value)
        self.core = PlannerCore(
            make_planner(name, self.identification.planner_config()), name,
            self.planner_config, self.workspace, GoalBook(self._goal_config({})),
            self._make_targets({}), self._now, frame_id=self.frame_id,
            spin_source=g('spin_source').value, hit_policy=self._hit_policy({}),
            identification=self.identification)
        self._spin_logged = None

    def _hit_policy(self, new) -> Optional[HitPolicy]:
        """The planner's hit policy of the parameters (None: the prediction's hit)."""
        v = {k: new.get(k, self.get_parameter(k).value) for k in _HIT_PARAMS}
        if v['hit_policy'] == HIT_FROM_PREDICTION:
            return None
        if v['hit_policy'] not in POLICIES:
            raise ValueError(f"hit_policy {v['hit_policy']!r} is not one of "
                             f'{list(POLICIES) + [HIT_FROM_PREDICTION]}')
        return HitPolicy(v['hit_policy'], plane_x=float(v['strike_x']),
                         height=float(v['hit_height']))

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
            change['planner'] = (new['planner'], make_planner(
                new['planner'], self.identification.planner_config()))
        if 'identification.enabled' in new:
            change['identification'] = bool(new['identification.enabled'])
        if any(k in new for k in _TARGET_PARAMS):
            change['targets'] = self._make_targets(new)
        if any(k in new for k in _GOAL_PARAMS):
            change['goals'] = self._goal_config(new)
        if 'spin_source' in new:
            change['spin_source'] = check_spin_source(new['spin_source'])
        if any(k in new for k in _HIT_PARAMS):
            change['hit_policy'] = self._hit_policy(new)
        return change

    def _apply(self, change):
        core = self.core
        if 'planner' in change:
            core.planner_name, core.planner = change['planner']
            self.get_logger().info(f'switched to planner {core.planner_name}')
        if 'identification' in change:
            self.identification.enabled = change['identification']
            core.use_identified_racket()
            self.get_logger().info(f'racket identification '
                                   f'{"on" if change["identification"] else "off"}')
            self._publish_identification()
        if 'targets' in change:
            change['targets'].override = core.targets.override
            core.targets = change['targets']
            self.get_logger().info(f'target pattern {core.targets.pattern}')
        if 'goals' in change:
            core.book.config = change['goals']
        if 'spin_source' in change:
            core.spin_source = change['spin_source']
            self.get_logger().info(f'spin source {core.spin_source}')
        if 'hit_policy' in change:
            core.hit_policy = change['hit_policy']
            self.get_logger().info('hit policy '
                                   f'{getattr(core.hit_policy, "name", HIT_FROM_PREDICTION)}')

    @property
    def counts(self):
        """What the node has refused and sent: the core's counters by kind."""
        return self.core.counts

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _log_faults(self) -> None:
        """The refusals' log lines due (pp_common.faults.FaultLog: at most one a second for
        each kind, so that a flood of one kind does not hide another, with its count)."""
        self.core.faults.warn_due(self.get_logger())

    def diagnostics(self) -> Report:
        """The node's 1 Hz diagnostics (pp_common.ros_diagnostics); the racket estimate
        is also its own status on `identification.topic`."""
        counts = self.core.counts
        return Report(counts={**self.received, **{k: n for k, n in counts.items()
                                                  if k not in ('plan_seconds', 'plans')}},
                      faults=self.core.faults.counts,
                      timing={'plan': (counts['plan_seconds'], counts['plans'])},
                      values={'planner': self.get_parameter('planner').value,
                              'racket': self.identification.describe()})

    def _report(self):
        self._publish_identification()
        counts = {k: n for k, n in self.counts.items() if k != 'plan_seconds'}
        now = (dict(self.received), counts)
        if now != self._reported and any(self.received.values()):
            self._reported = now
            self.get_logger().info(
                f'received {self.received["predictions"]} predictions, '
                f'{self.received["targets"]} targets; goals and refusals {counts}; '
                f'{self.received["states"]} ball states')

    def _on_malformed(self, what: str, exc: Exception):
        self.received[what] += 1
        self.core.refuse('message malformed', f'a message of the {what} is not readable: '
                         f'{exc}')
        self._log_faults()

    def _on_target(self, msg: PointStamped):
        self.received['targets'] += 1
        try:
            point = target_from_msg(msg, self.frame_id)
            if point is None:
                self.core.targets.clear_override()
                self.get_logger().info('target override cleared')
            else:
                self.core.targets.set_override(point)
                self.get_logger().info(f'target override {point.round(3).tolist()}')
        except ValueError as exc:
            self.core.refuse('target refused', str(exc))
        self._log_faults()

    def _on_prediction(self, msg: PredictedTrajectory):
        self.received['predictions'] += 1
        for goal in self.core.on_prediction(msg):
            self._publish(goal)
        if self.core.spin_used != self._spin_logged:
            self._spin_logged = self.core.spin_used
            self.get_logger().info(f'plans take the incoming spin from: {self._spin_logged} '
                                   f'(spin_source {self.core.spin_source}, ball '
                                   f'{msg.trajectory_id})')
        self._log_faults()

    def _poll(self):
        for goal in self.core.poll():
            self._publish(goal)
        outcomes = self.core.poll_identification(self._now())
        for o in outcomes:
            if o.used:
                self.get_logger().info(f'strike of ball {o.strike.trajectory_id} used: '
                                       f'{self.identification.describe()}')
            else:
                self.get_logger().info(f'strike of ball {o.strike.trajectory_id} not used: '
                                       f'{o.reason}')
        if outcomes:
            self._publish_identification()
        self._log_faults()

    def _on_state(self, msg: BallState):
        self.received['states'] += 1
        if msg.header.frame_id != self.frame_id:
            self.core.refuse('state rejected', f'a ball state in frame '
                             f'{msg.header.frame_id!r}, not {self.frame_id!r}')
            self._log_faults()
            return
        p = msg.position
        self.identification.on_state(from_time(msg.header.stamp), (p.x, p.y, p.z))

    def _on_reset(self, request, response):
        self.identification.reset()
        self.core.use_identified_racket()
        response.success = True
        response.message = f'racket model reset to the nominal racket: ' \
                           f'{self.identification.describe()}'
        self.get_logger().info(response.message)
        self._publish_identification()
        return response

    def _publish_identification(self) -> None:
        """The estimate as one DiagnosticStatus on `identification.topic`."""
        message, values = self.identification.status()
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=STATUS_NAME,
                                  message=message, hardware_id='racket',
                                  values=[KeyValue(key=k, value=v) for k, v in values])
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.header.frame_id = self.frame_id
        self.diag_pub.publish(arr)

    def destroy_node(self):
        """Save the identified racket (identification.file) before the node goes."""
        ident = getattr(self, 'identification', None)
        if ident is not None and ident.path:
            try:
                path = ident.save()
                if path is not None:
                    self.get_logger().info(f'identified racket saved to {path}: '
                                           f'{ident.describe()}')
            except OSError as exc:
                self.get_logger().error(f'identified racket not saved to {ident.path}: '
                                        f'{exc}')
        return super().destroy_node()

    def _signer(self) -> Optional[GoalSigner]:
        """The signer of `auth.key_file` (None: none given); ValueError names a bad one."""
        path = self.get_parameter('auth.key_file').value
        if not path:
            return None
        return GoalSigner(load_key(path), key_id=self.get_parameter('auth.key_id').value)

    def _publish(self, goal: StrikeGoal):
        if self.signer is not None:
            self.signer.sign(goal)
        self.goal_pub.publish(goal)
        if goal.status == StrikeGoal.STATUS_OK:
            pose, twist = pose_pair(goal)
            self.pose_pub.publish(pose)
            self.twist_pub.publish(twist)
        name = STATUS_NAMES.get(goal.status, str(goal.status))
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
