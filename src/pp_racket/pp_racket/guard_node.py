"""Guard node: the planner's strike goals in, only the authenticated ones out to the driver.

Subscribes
  `input_topic` (pp_msgs/StrikeGoal, reliable, keep last 100, default `strike_goal`): the
    planner's goals (and whatever else is published there: a deep queue, so that a burst
    of refused goals does not push a good one out before it is judged)
Publishes
  `output_topic` (pp_msgs/StrikeGoal, reliable, default `guarded/strike_goal`): every goal
    that verifies, as it came (signature included)
  `pose_topic` (geometry_msgs/PoseStamped, default `guarded/racket/pose`) and `twist_topic`
    (geometry_msgs/TwistStamped, default `guarded/racket/twist`): the racket pose and
    velocity of each STATUS_OK goal forwarded, stamped with the hit time (the planner's
    own pair, pp_racket.adapters.pose_pair)

A robot driver subscribes to the guarded topics instead of the planner's. The core
(pp_racket.goal_auth.GoalGuard) forwards a goal only if it is signed with one of the keys
of `key_files` (several for a rotation: each under the key id in `key_ids`, or its default
id), is untouched, is fresh (its stamp at most `max_age` before the node's clock, at most
`max_ahead` after it; `use_sim_time` true puts the clock on /clock) and has a counter above
the last one accepted for its key. Every refusal is counted by kind (`unsigned`,
`unknown key_id`, `bad signature`, `stale`, `from the future`, `replayed`, `malformed`) and
warned about at most once a second per kind with the reason and the running count
(pp_common.faults.FaultLog); every `report_period` the counts are logged when they
changed, and once more when the node stops. With no key file the node warns once at start
that goals are unauthenticated and forwards every goal. A missing, short or world-readable
key file stops the node at start with one FATAL line naming it (exit 2).

    python -m pp_racket.guard_node --ros-args -p key_files:="['/etc/pp/goal.key']"
"""


import rclpy.logging
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.node import Node
from rclpy.parameter import Parameter

from pp_common.diagnostics import Report
from pp_common.ros_checked import checked_subscription
from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import descriptor, string_array
from pp_common.ros_qos import reliable, RELIABLE_QOS
from pp_msgs.msg import StrikeGoal
from pp_racket.adapters import pose_pair
from pp_racket.goal_auth import GoalGuard, GoalVerifier, key_id_of, load_key

#: [s] the default bound of a goal's age, and of how far ahead of the clock it may be
MAX_AGE = 0.5
MAX_AHEAD = 0.1
#: goals in: reliable, keep the last 100 (every goal is judged, a flood of bad ones
#: included; the planner's own queue is 10)
GOAL_IN_QOS = reliable(100)


class GuardNode(Node):
    """Forwards the planner's goals that verify to the driver's topics."""

    def __init__(self):
        super().__init__('guard')
        ro = dict(read_only=True)
        with start_up_checks(self):
            self.declare_parameter('key_files', Parameter.Type.STRING_ARRAY, descriptor(
                'key files of the keys accepted (hex text, mode 0600: pp auth keygen); '
                'several for a rotation; empty: every goal forwarded, unauthenticated',
                **ro))
            self.declare_parameter('key_ids', Parameter.Type.STRING_ARRAY, descriptor(
                'the key id of each key file, in order (empty, or an empty entry: the '
                "key's default id, the first 8 hex digits of its SHA-256)", **ro))
            self.declare_parameter('max_age', MAX_AGE, descriptor(
                "oldest a goal's stamp may be against the node's clock [s]",
                float_range=(0.001, 60.0), **ro))
            self.declare_parameter('max_ahead', MAX_AHEAD, descriptor(
                "furthest a goal's stamp may be ahead of the node's clock [s]",
                float_range=(0.0, 60.0), **ro))
            self.declare_parameter('report_period', 5.0, descriptor(
                'seconds between two reports of the counts', float_range=(0.1, 3600.0),
                **ro))
            for name, default, what in (
                    ('input_topic', 'strike_goal', "StrikeGoal input: the planner's goals"),
                    ('output_topic', 'guarded/strike_goal', 'StrikeGoal output: goals that '
                                                            'verify'),
                    ('pose_topic', 'guarded/racket/pose', 'PoseStamped output'),
                    ('twist_topic', 'guarded/racket/twist', 'TwistStamped output')):
                self.declare_parameter(name, default, descriptor(what, **ro))
            self.core = GoalGuard(self._verifier())
        g = self.get_parameter
        self.goal_pub = self.create_publisher(StrikeGoal, g('output_topic').value,
                                              RELIABLE_QOS)
        self.pose_pub = self.create_publisher(PoseStamped, g('pose_topic').value,
                                              RELIABLE_QOS)
        self.twist_pub = self.create_publisher(TwistStamped, g('twist_topic').value,
                                               RELIABLE_QOS)
        self.sub = checked_subscription(self, StrikeGoal, g('input_topic').value,
                                        self._on_goal, GOAL_IN_QOS, self._on_malformed)
        self.received = 0
        self._reported = None
        self.create_timer(g('report_period').value, self._report)
        v = self.core.verifier
        if v is None:
            self.get_logger().warning(
                f'goals are unauthenticated: no key_files given, every goal on '
                f'{self.sub.topic_name} is forwarded to {self.goal_pub.topic_name}')
        else:
            self.get_logger().info(
                f'forwarding goals that verify: {self.sub.topic_name} -> '
                f'{self.goal_pub.topic_name}, {self.pose_pub.topic_name}, '
                f'{self.twist_pub.topic_name}; key ids {", ".join(v.key_ids)}; stamps '
                f'within {v.max_age_s:g} s old, {v.max_ahead_s:g} s ahead')

    def _verifier(self):
        """The verifier of the key files (None: none given); ValueError names a bad one."""
        files = [f for f in string_array(self, 'key_files') if f]
        ids = string_array(self, 'key_ids')
        if ids and len(ids) != len(files):
            raise ValueError(f'parameter key_ids: {len(ids)} ids for {len(files)} key files')
        if not files:
            return None
        keys = {}
        for k, path in enumerate(files):
            key = load_key(path)
            kid = (ids[k] if ids else '') or key_id_of(key)
            if kid in keys:
                raise ValueError(f'parameter key_files: {path} has key id {kid!r}, as an '
                                 'earlier file')
            keys[kid] = key
        g = self.get_parameter
        return GoalVerifier.with_keys(keys, g('max_age').value, g('max_ahead').value)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _log_faults(self) -> None:
        self.core.faults.warn_due(self.get_logger())

    def _on_malformed(self, exc: Exception) -> None:
        self.received += 1
        self.core.faults.add('malformed', f'a message on {self.sub.topic_name} is not '
                             f'readable: {exc}')
        self._log_faults()

    def _on_goal(self, goal: StrikeGoal) -> None:
        self.received += 1
        if self.core.admit(goal, self._now()):
            self.goal_pub.publish(goal)
            if goal.status == StrikeGoal.STATUS_OK:
                pose, twist = pose_pair(goal)
                self.pose_pub.publish(pose)
                self.twist_pub.publish(twist)
        self._log_faults()

    def diagnostics(self) -> Report:
        """The node's 1 Hz diagnostics (pp_common.ros_diagnostics): refused goals are its
        faults, by reason."""
        return Report(counts={'received': self.received, 'forwarded': self.core.forwarded},
                      faults=self.core.faults.counts,
                      values={'authenticated': self.core.verifier is not None})

    def _summary(self) -> str:
        refused = {k: n for k, n in self.core.faults.counts.items() if n}
        return (f'received {self.received} goals, forwarded {self.core.forwarded}, '
                f'refused {sum(refused.values())} {refused}')

    def _report(self) -> None:
        self._log_faults()
        line = self._summary()
        if line != self._reported and self.received:
            self._reported = line
            self.get_logger().info(line)

    def destroy_node(self):
        """Log the counts a last time (after Ctrl-C the context is down: no rosout)."""
        if getattr(self, 'core', None) is not None and self.received:
            rclpy.logging.get_logger(f'{self.get_name()}.summary').info(
                'stopped: ' + self._summary())
        return super().destroy_node()


def main(args=None):
    run_node(GuardNode, args)


if __name__ == '__main__':
    main()
