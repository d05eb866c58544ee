"""Viz node: the rally as visualization_msgs/MarkerArray, for RViz and Foxglove.

Subscribes
  `state_topic` (pp_msgs/BallState, best effort): the fused ball and its recent path
  `prediction_topic` (pp_msgs/PredictedTrajectory, best effort): the predicted path and
    strike point of the latest prediction at each array
  `goal_topic` (pp_msgs/StrikeGoal, reliable): racket pose, landing target, predicted
    landing
  `result_topic` (pp_msgs/RefereeResult, reliable): the actual landing and the verdict
Publishes
  `markers_topic` (visualization_msgs/MarkerArray, transient local, depth 1, frame
    `frame_id`): the whole scene in each array (pp_viz.markers), at most `rate` arrays a
    second and only when something changed, so a late subscriber sees it all at once
  `/tf` (tf2_msgs/TFMessage): the racket frame of each STATUS_OK goal (child
    `racket_frame_id`, default `racket_goal`, of `frame_id`: the goal's racket pose),
    stamped with the goal's hit time, sent when the goal arrives: a tf2 listener looks up
    where the racket is to be at the hit

The scene is pp_viz.markers's Visualizer; this module converts messages to its inputs
and its markers to messages. Observing costs the graph little: the two streams are read
best effort (a state the viz misses is drawn by the next one), and only the newest
prediction is handed to the scene at each array (they come at the camera rate; taking one
of 120 samples costs about 30 us, its path being flat float64 arrays: `pp bench msgs`).
Unset fields are read from their *_valid flags (pp_msgs contract v2, docs/MESSAGES.md).
Every parameter is read at start (read-only); a bad value stops the node with one line
saying which.
"""

from collections import Counter
from typing import Iterable, Optional

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from rclpy.node import Node
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from pp_viz import markers as viz
from pp_common.diagnostics import Report
from pp_common.faults import FaultLog
from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import descriptor
from pp_common.ros_qos import best_effort, LATCHED_QOS, RELIABLE_QOS, reliable
from pp_common.stamps import from_time, to_time
from pp_common.tf_msgs import tf_message, Transform
from pp_msgs.msg import BallState, PredictedTrajectory, RefereeResult, StrikeGoal
from pp_common.message_types import constant_names

#: best effort, keep last 10: the viz never holds a publisher of the streams back
STREAM_VIEW_QOS = best_effort(10)
_TYPES = {viz.SPHERE: Marker.SPHERE, viz.CUBE: Marker.CUBE, viz.CYLINDER: Marker.CYLINDER,
          viz.LINE_STRIP: Marker.LINE_STRIP, viz.LINE_LIST: Marker.LINE_LIST,
          viz.TEXT: Marker.TEXT_VIEW_FACING}
OUTCOME_NAMES = constant_names(RefereeResult, 'OUTCOME_')
_SIZES = ('rate', 'trail_duration', 'lifetime', 'result_lifetime', 'ball_diameter',
          'racket_diameter', 'racket_thickness', 'line_width')


def _xyz(p):
    return (p.x, p.y, p.z)


def _rows(values, name: str) -> np.ndarray:
    """A flat x0 y0 z0 x1 ... array of a message as (N, 3); ValueError names the field
    when its length is not a multiple of 3."""
    arr = np.asarray(values, dtype=float)
    if arr.size % 3:
        raise ValueError(f'{name} must hold 3 N values (x0 y0 z0 x1 ...), got {arr.size}')
    return arr.reshape(-1, 3)


def marker_msg(spec: viz.MarkerSpec, frame_id: str) -> Marker:
    """A visualization_msgs/Marker of a MarkerSpec, in frame `frame_id`."""
    m = Marker()
    m.header.frame_id = frame_id
    m.header.stamp = to_time(spec.stamp)
    m.ns, m.id = spec.ns, int(spec.id)
    if spec.kind == viz.DELETE_ALL:
        m.action = Marker.DELETEALL
        return m
    if spec.kind == viz.DELETE:
        m.action = Marker.DELETE
        return m
    m.type = _TYPES[spec.kind]
    m.action = Marker.ADD
    p, o, s = m.pose.position, m.pose.orientation, m.scale
    p.x, p.y, p.z = spec.position
    o.x, o.y, o.z, o.w = spec.orientation
    s.x, s.y, s.z = spec.scale
    c = m.color
    c.r, c.g, c.b, c.a = spec.color
    life = to_time(spec.lifetime)
    m.lifetime = Duration(sec=life.sec, nanosec=life.nanosec)
    m.points = [Point(x=x, y=y, z=z) for x, y, z in spec.points]
    m.text = spec.text
    return m


def marker_array(specs: Iterable[viz.MarkerSpec], frame_id: str) -> MarkerArray:
    """The MarkerArray of a list of MarkerSpecs."""
    return MarkerArray(markers=[marker_msg(s, frame_id) for s in specs])


def feed_state(core: viz.Visualizer, now: float, msg: BallState) -> None:
    """Hand a BallState to the scene."""
    core.on_state(now, msg.trajectory_id, from_time(msg.header.stamp), _xyz(msg.position))


def feed_prediction(core: viz.Visualizer, now: float, msg: PredictedTrajectory) -> None:
    """Hand a PredictedTrajectory to the scene (its positions and, if valid, its
    strike)."""
    strike = _xyz(msg.strike_point) if msg.strike_valid else None
    core.on_prediction(now, msg.trajectory_id, from_time(msg.header.stamp),
                       _rows(msg.positions, 'positions'), strike)


def feed_goal(core: viz.Visualizer, now: float, msg: StrikeGoal) -> None:
    """Hand a StrikeGoal to the scene (the racket only for a STATUS_OK goal; the target
    when strike_valid, the predicted landing when predicted_landing_valid). A cancel
    withdraws the racket; a goal of any other status (a rejected re-plan) replaces nothing
    (pp_msgs/StrikeGoal): the scene keeps the goal the driver keeps."""
    ok = msg.status == StrikeGoal.STATUS_OK
    if not ok and msg.status != StrikeGoal.STATUS_CANCELLED:
        return
    o = msg.racket_pose.orientation
    target = _xyz(msg.target_point) if msg.strike_valid else None
    landing = _xyz(msg.predicted_landing_point) if msg.predicted_landing_valid else None
    core.on_goal(now, msg.trajectory_id, from_time(msg.header.stamp), ok,
                 _xyz(msg.racket_pose.position), (o.x, o.y, o.z, o.w), target, landing)


def feed_result(core: viz.Visualizer, now: float, msg: RefereeResult) -> None:
    """Hand a RefereeResult to the scene (the landing only when landing_valid, its
    distance from the target only when target_valid too)."""
    landing = _xyz(msg.landing_point) if msg.landing_valid else None
    error = msg.landing_error if msg.landing_valid and msg.target_valid else None
    core.on_result(now, msg.trajectory_id, from_time(msg.header.stamp),
                   OUTCOME_NAMES.get(msg.outcome, str(msg.outcome)), landing, error)


class VizNode(Node):
    """Publishes the markers of the rally the pp topics describe."""

    def __init__(self):
        super().__init__('viz')
        ro = dict(read_only=True)
        d = viz.VizConfig()
        docs = {'rate': 'most marker arrays per second [Hz] (updates coalesce)',
                'trail_duration': 'fused states in the recent path [s] (by stamp)',
                'lifetime': "a ball's markers without a refresh [s]",
                'result_lifetime': "the referee's verdict markers [s]",
                'ball_diameter': 'ball sphere [m]', 'racket_diameter': 'racket disc [m]',
                'racket_thickness': 'racket disc [m]', 'line_width': 'paths [m]'}
        params = [('frame_id', d.frame_id, descriptor('world frame of inputs and markers',
                                                      **ro))]
        params += [(k, float(getattr(d, k)), descriptor(docs[k], float_range=(1e-3, 1e3),
                                                        **ro)) for k in _SIZES]
        params += [(f'{k}_topic', topic, descriptor(what, **ro)) for k, topic, what in (
            ('state', 'ball/state', 'BallState input'),
            ('prediction', 'ball/prediction', 'PredictedTrajectory input'),
            ('goal', 'strike_goal', 'StrikeGoal input'),
            ('result', 'referee/result', 'RefereeResult input'),
            ('markers', 'viz/markers', 'MarkerArray output'))]
        params.append(('max_points', d.max_points, descriptor(
            'most points of a path (evenly thinned out)', int_range=(2, 100000), **ro)))
        params.append(('racket_frame_id', 'racket_goal', descriptor(
            "child frame of each STATUS_OK goal's racket pose on /tf, stamped with its hit "
            "time ('' = none)", **ro)))
        with start_up_checks(self):
            for name, default, desc in params:
                self.declare_parameter(name, default, desc)
            g = self.get_parameter
            config = viz.VizConfig(frame_id=g('frame_id').value,
                                   max_points=g('max_points').value,
                                   **{k: g(k).value for k in _SIZES})
        self.core = viz.Visualizer(config)
        self.frame_id = config.frame_id
        #: bad input by kind: `<Type> refused` (the one way every node counts it)
        self.faults = FaultLog(())
        #: messages handled and marker arrays published
        self.counts = Counter()
        self._prediction: Optional[PredictedTrajectory] = None
        self._feed_prediction = self._input(feed_prediction)
        self.pub = self.create_publisher(MarkerArray, g('markers_topic').value, LATCHED_QOS)
        self.racket_frame = g('racket_frame_id').value
        self.tf_pub = (self.create_publisher(TFMessage, '/tf', reliable(100))
                       if self.racket_frame else None)

        def feed_goal_and_frame(core: viz.Visualizer, now: float, msg: StrikeGoal) -> None:
            feed_goal(core, now, msg)
            self._racket_tf(msg)
        self.subs = [
            self.create_subscription(BallState, g('state_topic').value,
                                     self._input(feed_state), STREAM_VIEW_QOS),
            self.create_subscription(PredictedTrajectory, g('prediction_topic').value,
                                     self._on_prediction, STREAM_VIEW_QOS),
            self.create_subscription(StrikeGoal, g('goal_topic').value,
                                     self._input(feed_goal_and_frame), RELIABLE_QOS),
            self.create_subscription(RefereeResult, g('result_topic').value,
                                     self._input(feed_result), RELIABLE_QOS)]
        self.timer = self.create_timer(1.0 / config.rate, self._tick)
        self._tick()                    # the table at once, latched for late subscribers
        self.get_logger().info(
            f'markers of {", ".join(s.topic_name for s in self.subs)} -> '
            f'{self.pub.topic_name} (frame {self.frame_id}, at most {config.rate:g} Hz)')

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _input(self, feed):
        def callback(msg):
            try:
                if msg.header.frame_id != self.frame_id:
                    raise ValueError(f'frame_id {msg.header.frame_id!r} is not '
                                     f'{self.frame_id!r}')
                feed(self.core, self._now(), msg)
            except ValueError as exc:
                what = f'{type(msg).__name__} refused'
                self.faults.add(what, f'{what}: {exc}')
                self.faults.warn_due(self.get_logger())
        return callback

    def _racket_tf(self, msg: StrikeGoal) -> None:
        """The racket frame of a STATUS_OK goal on /tf at its hit time (child
        `racket_frame_id` of the goal's frame), for tf2 listeners and the 3D panels; a goal
        `_input` admitted (its frame checked), a bad pose a ValueError it counts."""
        if self.tf_pub is None or msg.status != StrikeGoal.STATUS_OK or not msg.strike_valid:
            return
        p, o = msg.racket_pose.position, msg.racket_pose.orientation
        tf = Transform(self.frame_id, self.racket_frame, (p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
        self.tf_pub.publish(tf_message([tf], msg.hit_time))
        self.counts['racket_transforms'] += 1

    def diagnostics(self) -> Report:
        """The node's 1 Hz diagnostics (pp_common.ros_diagnostics)."""
        return Report(counts=dict(self.counts), faults=self.faults.counts)

    def _on_prediction(self, msg: PredictedTrajectory):
        self._prediction = msg
        self.counts['predictions'] += 1

    def _tick(self):
        if self._prediction is not None:
            msg, self._prediction = self._prediction, None
            self._feed_prediction(msg)
        specs = self.core.take(self._now())
        if specs is not None:
            self.pub.publish(marker_array(specs, self.frame_id))
            self.counts['arrays'] += 1


def main(args=None):
    run_node(VizNode, args)


if __name__ == '__main__':
    main()
