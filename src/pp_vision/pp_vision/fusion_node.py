"""Fusion node: triangulates the cameras' ball detections into a 3D ball state.

Subscribes `detection_topic` (pp_msgs/BallDetection from every camera of the rig; the
camera is known by header.frame_id), groups the detections of one instant by stamp
(`sync_tolerance`), triangulates them (`method`: lsq, midpoint or paper000's camera
selection rule; reprojection gating), and publishes `state_topic` (pp_msgs/BallState:
position with covariance, velocity from a sliding polynomial fit, cameras used,
reprojection error, trajectory id).

Bad input never stops it or a camera (pp_vision.fusion.FusionCore, pp_vision.grouping):
each kind (`FUSION_FAULTS`: an unknown camera, non-finite fields, stamps out of order or
off the rig clock by more than `max_stamp_jump`, late detections, a fused point outside the
envelope `envelope.*`, ...) is counted and warned about, throttled per kind with its
running count; the counts are in the periodic report.

Intrinsics (`camera_info`): false (default), every camera's intrinsics, distortion and
resolution come from the rig file; true, from each camera's sensor_msgs/CameraInfo on
`camera_info_topic` (`{camera}/camera_info`), as image_proc users calibrate and publish
them, the poses still from the rig. Until a camera's first CameraInfo has come its
detections are not fused (counted `no_camera_info`); a CameraInfo that changes replaces the
camera's model at once (logged); one that is unreadable or that has binning or a region of
interest is refused and counted (`bad_camera_info`). `camera_info_latched` chooses the
subscription: transient local, reliable (a latched publisher: pp's rig node and simulated
cameras) or best effort, volatile (a driver that publishes one with every image).
(The detector nodes work in pixels and need no intrinsics: the fusion is where they are
used.)
"""

from collections import OrderedDict

from rclpy.node import Node
from sensor_msgs.msg import CameraInfo

from pp_common.config import find_config_file
from pp_common.diagnostics import Report
from pp_common.faults import BadInput
from pp_common.ros_checked import checked_subscription
from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import declare_dataclass_parameters, descriptor
from pp_common.ros_qos import (best_effort, camera_info_qos, declare_camera_info_latched,
                               STREAM_QOS)
from pp_msgs.msg import BallDetection, BallState
from pp_physics.envelope import Envelope, ENVELOPE_PARAMETERS
from pp_vision.adapters import camera_info_from_msg, detection_from_msg, state_to_msg
from pp_vision.calibration.camera_info import (CAMERA_INFO_TOPIC, camera_info_topics,
                                               camera_with_info)
from pp_vision.fusion import FusionCore
from pp_vision.rig import load_rig
from pp_vision.triangulation import TriangulationConfig

#: sensor-data QoS (best effort) with room for a burst from every camera of the rig: about
#: a second of three cameras at 169 fps, so that a fusion process starved of CPU for a
#: moment (two cores shared with rendering cameras) loses no detection (`pp bench e2e`
#: measured 38 of 748 states lost at a depth of 50)
DETECTION_QOS = best_effort(500)
#: the exact stamps kept of the latest detection instants (a fused state goes out with its
#: detections' stamp to the nanosecond: as a double a wall-clock stamp keeps 0.24 us)
EXACT_STAMPS = 256


class FusionNode(Node):
    """Detections of all cameras in, ball states out."""

    def __init__(self):
        super().__init__('fusion')
        with start_up_checks(self):
            self._start()
        self.get_logger().info(f'fusing {sorted(self.by_frame)} ({self.method}) -> '
                               f'{self.pub.topic_name}')
        self.create_timer(5.0, self._report)

    def _start(self):
        ro = dict(read_only=True)
        self.declare_parameter('rig', 'rigs/paper000.yaml', descriptor(
            'camera rig YAML with the calibration (relative to config/)', **ro))
        self.declare_parameter('rig_scale', 1.0, descriptor(
            'image scale of the detections relative to the rig calibration '
            '(0.5 for cameras rendering 640x512 from a 1280x1024 calibration)',
            float_range=(0.05, 4.0), **ro))
        self.declare_parameter('method', 'lsq', descriptor(
            'triangulation: lsq (all cameras), midpoint (best pair) or paper000 '
            '(its camera-selection rule)', **ro))
        self.declare_parameter('pixel_sigma', 0.3, descriptor(
            'detection noise for the covariance [px]',
            float_range=(0.01, 20.0), **ro))
        self.declare_parameter('gate_px', 3.0, descriptor(
            'RMS reprojection error above which the worst camera is dropped [px]',
            float_range=(0.1, 100.0), **ro))
        self.declare_parameter('min_cameras', 2, descriptor(
            'cameras needed for a 3D point', int_range=(2, 16), **ro))
        self.declare_parameter('sync_tolerance', 0.001, descriptor(
            'detections closer in time than this are one instant [s]',
            float_range=(0.0, 0.05), **ro))
        self.declare_parameter('max_delay', 0.1, descriptor(
            'how far the rig clock (stamp time) may run ahead before an '
            'instant is fused without a silent camera [s]',
            float_range=(0.0, 5.0), **ro))
        self.declare_parameter('max_stamp_jump', 5.0, descriptor(
            'a detection whose stamp is further than this from the rig clock (the median '
            'of the latest stamps of the cameras) is not fused; its camera restarts at its next '
            'frame on the clock [s] (> max_delay)', float_range=(0.1, 3600.0), **ro))
        envelope = declare_dataclass_parameters(
            self, Envelope, 'envelope.', read_only=True,
            ranges={name: bounds for name, _, bounds in ENVELOPE_PARAMETERS},
            docs={name: f'{text}; a fused point outside is not published'
                  for name, text, _ in ENVELOPE_PARAMETERS})
        self.declare_parameter('velocity_window', 7, descriptor(
            'points in the sliding velocity fit', int_range=(4, 50), **ro))
        self.declare_parameter('detection_topic', 'ball/detections', descriptor(
            'BallDetection input', **ro))
        self.declare_parameter('state_topic', 'ball/state', descriptor(
            'BallState output', **ro))
        self.declare_parameter('frame_id', 'table', descriptor(
            'world frame of the rig and the output', **ro))
        self.declare_parameter('camera_info', False, descriptor(
            "take each camera's intrinsics, distortion and resolution from its CameraInfo "
            'on camera_info_topic instead of the rig file (poses from the rig)', **ro))
        self.declare_parameter('camera_info_topic', CAMERA_INFO_TOPIC, descriptor(
            'the CameraInfo topic of a camera ({camera}: its name in the rig)', **ro))
        declare_camera_info_latched(self)
        g = self.get_parameter
        self.rig = load_rig(find_config_file(g('rig').value))
        if g('rig_scale').value != 1.0:
            self.rig = self.rig.scaled(g('rig_scale').value)
        method = g('method').value
        if method not in ('lsq', 'midpoint', 'paper000'):
            raise ValueError(f'parameter method: {method!r} is not lsq, midpoint or paper000')
        tri = TriangulationConfig(method=method, pixel_sigma=g('pixel_sigma').value,
                                  gate_px=g('gate_px').value,
                                  min_cameras=g('min_cameras').value)
        if not g('max_stamp_jump').value > g('max_delay').value:
            raise ValueError(f'parameter max_stamp_jump: {g("max_stamp_jump").value} must '
                             f'exceed max_delay {g("max_delay").value}')
        self.core = FusionCore(self.rig, tri, tolerance=g('sync_tolerance').value,
                               velocity_window=g('velocity_window').value,
                               max_delay=g('max_delay').value,
                               max_jump=g('max_stamp_jump').value, envelope=envelope)
        self.method = method
        self.by_frame = {cam.frame_id: name for name, cam in self.rig.cameras.items()}
        self.frame_id = g('frame_id').value
        self.pub = self.create_publisher(BallState, g('state_topic').value, STREAM_QOS)
        self.sub = checked_subscription(self, BallDetection, g('detection_topic').value,
                                        self._on_detection, DETECTION_QOS, self._on_malformed)
        self.infos = {}                  # camera -> its latest CameraInfo (camera_info)
        self.info_subs = []
        if g('camera_info').value:
            qos = camera_info_qos(self)
            for name, topic in camera_info_topics(g('camera_info_topic').value,
                                                  self.rig.names).items():
                self.info_subs.append(self.create_subscription(
                    CameraInfo, topic, lambda msg, n=name: self._on_camera_info(n, msg), qos))
        self.received = 0
        self.published = 0
        self.age_seconds = 0.0           # sum of the published states' age at publishing [s]
        self._exact = OrderedDict()      # stamp [s] -> its detections' builtin Time

    def diagnostics(self) -> Report:
        """The node's 1 Hz diagnostics (pp_common.ros_diagnostics): the state's age is
        the node's clock at publishing less the state's stamp."""
        stats = self.core.stats
        return Report(counts={'detections': self.received, 'states': self.published,
                              'instants': stats.get('groups', 0),
                              'not_fused': stats.get('not_fused', 0)},
                      faults=self.core.faults.counts,
                      timing={'state_age': (self.age_seconds, self.published)},
                      values={'method': self.method, 'cameras': len(self.by_frame)})

    def _report(self):
        stats = self.core.stats
        faults = self.core.faults
        if stats.get('groups') or faults.total:
            self.get_logger().info(f'received {self.received} detections, instants {stats}, '
                                   f'bad input {faults.counts}')

    def _on_malformed(self, exc: Exception):
        self.received += 1
        faults = self.core.faults
        faults.add('malformed', f'a message on {self.sub.topic_name} is no BallDetection: '
                   f'{exc}')
        faults.warn_due(self.get_logger())

    def _on_camera_info(self, name: str, msg: CameraInfo):
        faults = self.core.faults
        try:
            info = camera_info_from_msg(msg, name)
            if self.infos.get(name) == info:
                return                   # the same again (a driver's, beside every image)
            cam = camera_with_info(self.core.rig[name], info)
        except ValueError as exc:
            faults.add('bad_camera_info', f'CameraInfo of {name} refused: {exc}')
            faults.warn_due(self.get_logger())
            return
        self.core.set_camera(cam)
        self.infos[name] = info
        self.get_logger().info(f'{name}: intrinsics from its CameraInfo: {cam.width}x'
                               f'{cam.height}, fx {cam.fx:.2f}, fy {cam.fy:.2f}, cx '
                               f'{cam.cx:.2f}, cy {cam.cy:.2f}, {info.distortion_model} '
                               f'{[round(float(d), 6) for d in info.d]}')

    def _on_detection(self, msg: BallDetection):
        faults = self.core.faults
        self.received += 1
        try:
            frame_id, stamp, found, u, v = detection_from_msg(msg)
            camera = self.by_frame.get(frame_id)
            if camera is None:
                raise faults.refuse('unknown_camera', f'header.frame_id {frame_id!r} is no '
                                    f'camera of the rig ({sorted(self.by_frame)})')
            if self.info_subs and camera not in self.infos:
                raise faults.refuse('no_camera_info', f'detection of {camera} not fused: '
                                    'its CameraInfo has not come yet (camera_info true)')
            self._exact[stamp] = msg.header.stamp
            if len(self._exact) > EXACT_STAMPS:
                self._exact.popitem(last=False)
            states = self.core.add(camera, stamp, found, u, v)
        except BadInput:
            states = []                     # counted by the core
        except ValueError as exc:
            faults.add('malformed', f'detection from {msg.header.frame_id!r}: {exc}')
            states = []
        for s in states:
            self.pub.publish(state_to_msg(s, self.frame_id, self._exact_stamp(s.stamp)))
        if states:
            now = self.get_clock().now().nanoseconds * 1e-9
            self.published += len(states)
            self.age_seconds += sum(now - s.stamp for s in states)
        faults.warn_due(self.get_logger())

    def _exact_stamp(self, stamp: float):
        """The detections' builtin Time of a fused stamp [s] (the core may give it back a
        rounding away, as a mean of equal doubles), or None."""
        exact = self._exact.get(stamp)
        if exact is None:
            for key in reversed(self._exact):
                if abs(key - stamp) < 1e-6:
                    return self._exact[key]
        return exact


def main(args=None):
    run_node(FusionNode, args)


if __name__ == '__main__':
    main()
