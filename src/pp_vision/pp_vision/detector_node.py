"""Detector node: one process per camera, one BallDetection per frame (found or not).

Sources (parameter `source`):
  topic   sensor_msgs/Image on `image_topic` from any camera driver (bgr8, rgb8, mono8 and
          the 8-bit Bayer mosaics bayer_rggb8, bayer_bggr8, bayer_gbrg8, bayer_grbg8,
          demosaiced here); the detection copies the image's header (exposure stamp,
          camera frame id). mono8 frames get the detector's brightness model only
          (`detector.mono_threshold`, `detector.mono_ramp`): no colour, no background
          model, so the ball must be brighter than everything else the camera sees
  video   a video file `video_path`, played at `video_fps` (0 = the file's rate), stamped
          with the node clock at each frame and `frame_id`; with `video_wait_for` N the
          first frame waits until N readers of the detections are matched
The simulated rig runs the same detector core inside pp_sim's camera processes.

Detectors (parameter `ball`, read-only):
  ''          (default) the tracking colour detector (pp_vision.detector.BallDetector):
              an HSV box, a background model and ROI tracking; its parameters are
              `detector.<field>` for every field of pp_vision.detector_config.DetectorConfig
  white, orange, or a file
              the cluttered-frame search (pp_vision.search.stream_search.StreamSearch) for the
              ball of that preset or of the YAML file `pp calibrate ball` writes (a path
              relative to config/ or absolute): colour, size, roundness, contrast and
              isolation on each frame, motion against a running median background and
              consistency with the track; its parameters are `stream.<field>` for every
              field of pp_vision.search.stream_search.StreamSettings. Colour and Bayer frames
              only (mono8 frames are rejected and counted)
Both sets of parameters may change at run time (validated; a bad value is refused with
the reason and the old configuration stays); a change resets the detector.

The node declares the parameters, converts the messages and calls the core
(pp_vision.detector_core.DetectorCore), which chooses the detector for the parameters,
admits each frame and detects in it. Bad frames are rejected and counted by kind
(pp_common.faults.FaultLog; the total and the kinds are in the report every 5 s, the
warning throttled per kind with its running count): a message that is no Image, an image
over `max_image_pixels` (refused before it is decoded), one that does not decode, a mono
frame for the cluttered-frame search, a frame the detector cannot search (smaller than
its coarse grid: the detector is reset). A change of encoding resets the detector:
another camera mode, whose background is not the one it kept.

The camera's calibration (`camera_info_topic`, default '' = none): the detector works in
pixels and needs no intrinsics (the fusion node triangulates with them: its `camera_info`
option takes them from the same CameraInfo, docs/ROS_INTERFACES.md), but given the
camera's sensor_msgs/CameraInfo topic (latched or with every image, as image_proc users
publish it) it checks every frame against it: a frame of another size or another camera
frame id than the CameraInfo's is refused and counted (`camera_info_mismatch`: a camera
running another mode than the calibrated one would give the fusion pixels its intrinsics
do not fit); until the first CameraInfo comes, frames are detected unchecked and the
diagnostics warn. The CameraInfo's resolution, model and focal lengths are in the
diagnostics.

Publishes `detection_topic` (pp_msgs/BallDetection, sensor-data QoS) and, when
`debug_image_rate` > 0, an annotated `debug_image` (sensor_msgs/Image) at that rate.
"""

import logging
import time

import cv2
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image

from pp_common.diagnostics import Report
from pp_common.ros_checked import checked_subscription
from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import (declare_dataclass_parameters, descriptor, updated_dataclass,
                                  ValidatedParameters)
from pp_common.ros_qos import (camera_info_qos, declare_camera_info_latched, reliable,
                               SENSOR_QOS)
from pp_msgs.msg import BallDetection
from pp_vision.adapters import (bgr_to_image_msg, camera_info_from_msg, DETECTOR_PARAM_PREFIX,
                                detection_to_msg, raw_frame_from_msg)
from pp_vision.detector_config import DetectorConfig
from pp_vision.detector_core import annotate, DetectorCore, MAX_IMAGE_PIXELS
from pp_vision.search.stream_search import StreamSettings

#: Prefix of the StreamSettings parameters.
STREAM_PARAM_PREFIX = 'stream.'

#: seconds between the node's frame-count reports
REPORT_PERIOD = 5.0
#: [s] fewest seconds between two notes of a detector reset on a new encoding
NOTE_THROTTLE = 1.0


class DetectorNode(Node):
    """Runs the ball detector core on one camera's frames."""

    def __init__(self):
        super().__init__('detector')
        with start_up_checks(self):
            self._start()

    def _start(self):
        """Parameters, the detector, the source and the publishers."""
        ro = dict(read_only=True)
        g = self.get_parameter
        self.declare_parameter('source', 'topic', descriptor(
            'frame source: topic or video', **ro))
        self.declare_parameter('image_topic', 'image_raw', descriptor(
            'sensor_msgs/Image topic (source=topic)', **ro))
        self.declare_parameter('image_reliable', False, descriptor(
            'subscribe to the images with reliable QoS, keep last image_depth (else '
            'sensor-data best effort, which matches any publisher); large frames travel '
            'as many fragments, and best effort loses a frame with any one of them '
            '(needs a reliable publisher)', **ro))
        self.declare_parameter('image_depth', 20, descriptor(
            'queue depth of the reliable image subscription (image_reliable)',
            int_range=(1, 100), **ro))
        self.declare_parameter('max_image_pixels', MAX_IMAGE_PIXELS, descriptor(
            'largest image accepted, width x height [px] (default 5120 x 5120); a larger '
            'one is rejected before it is decoded', int_range=(4, 1 << 30), **ro))
        self.declare_parameter('video_path', '', descriptor(
            'video file (source=video)', **ro))
        self.declare_parameter('video_fps', 0.0, descriptor(
            "playback rate [Hz], 0 = the file's own (source=video)", **ro))
        self.declare_parameter('video_loop', False, descriptor(
            'restart the video at its end', **ro))
        self.declare_parameter('video_wait_for', 0, descriptor(
            'subscribers of the detection topic to wait for before the first video frame '
            '(0: play at once; like `pp bag play --wait-for`)', int_range=(0, 100), **ro))
        self.declare_parameter('frame_id', 'camera_optical', descriptor(
            'camera frame id for video frames (topic frames keep theirs)', **ro))
        self.declare_parameter('detection_topic', 'ball/detections', descriptor(
            'where BallDetection goes', **ro))
        self.declare_parameter('camera_info_topic', '', descriptor(
            "the camera's sensor_msgs/CameraInfo: each frame is checked against its size and "
            "frame id ('' = no check)", **ro))
        declare_camera_info_latched(self)
        self.declare_parameter('debug_image_rate', 0.0, descriptor(
            'annotated debug image rate [Hz], 0 = off'))
        self.declare_parameter('ball', '', descriptor(
            "the ball's appearance for the cluttered-frame search: white, orange or a "
            '`pp calibrate ball` YAML file (relative to config/); empty = the tracking '
            'colour detector (detector.*)', **ro))
        config = declare_dataclass_parameters(self, DetectorConfig, DETECTOR_PARAM_PREFIX)
        stream = declare_dataclass_parameters(self, StreamSettings, STREAM_PARAM_PREFIX)
        self.core = DetectorCore(config, stream, g('ball').value,
                                 g('max_image_pixels').value, self._note)
        ValidatedParameters(self, self._validate, self._apply)
        self.pub = self.create_publisher(BallDetection, g('detection_topic').value,
                                         SENSOR_QOS)
        self.debug_pub = self.create_publisher(Image, 'debug_image', SENSOR_QOS)
        self.detect_time = 0.0          # wall time of decoding and detection [s]
        self.detect_cpu = 0.0           # CPU time of this thread in them [s]
        self._reported = (0, 0.0, 0.0)  # frames, detect time and CPU at the last report
        self.silent = 0                 # reports with no frame though a publisher matched
        self._last_debug = 0.0
        source = g('source').value
        if source == 'topic':
            qos = (reliable(g('image_depth').value) if g('image_reliable').value
                   else SENSOR_QOS)
            self.sub = checked_subscription(self, Image, g('image_topic').value,
                                            self._on_image, qos, self._on_malformed)
            where = self.sub.topic_name
        elif source == 'video':
            path = g('video_path').value
            self.cap = cv2.VideoCapture(path)
            if not self.cap.isOpened():
                raise ValueError(f'parameter video_path: cannot open video {path!r}')
            fps = g('video_fps').value or self.cap.get(cv2.CAP_PROP_FPS) or 30.0
            self.timer = self.create_timer(1.0 / fps, self._on_video_timer)
            where = f'{path} at {fps:.1f} fps'
        else:
            raise ValueError(f'parameter source: {source!r} is not one of topic, video')
        self.info = None
        info_topic = g('camera_info_topic').value
        if info_topic:
            qos = camera_info_qos(self)
            self.info_sub = self.create_subscription(CameraInfo, info_topic,
                                                     self._on_camera_info, qos)
        self.create_timer(REPORT_PERIOD, self._report)
        self.get_logger().info(f'detecting the ball in {where} -> {self.pub.topic_name} '
                               f'with {self.core.description}')

    def _note(self, level: int, text: str) -> None:
        """A note of the core (no fault) in the node's log."""
        if level >= logging.WARNING:
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text, throttle_duration_sec=NOTE_THROTTLE)

    def _log_faults(self) -> None:
        self.core.faults.warn_due(self.get_logger())

    def diagnostics(self) -> Report:
        """The node's 1 Hz diagnostics (pp_common.ros_diagnostics)."""
        core = self.core
        silent = (hasattr(self, 'sub') and self._reported[0] == core.frames
                  and self.sub.get_publisher_count() > 0 and self.silent > 0)
        values = {'detector': core.description}
        warning = 'no frame though a camera is matched' if silent else ''
        if hasattr(self, 'info_sub'):
            if self.info is None:
                warning = warning or f'no CameraInfo on {self.info_sub.topic_name} yet'
            else:
                values['camera_info'] = (f'{self.info.width}x{self.info.height} '
                                         f'{self.info.distortion_model} fx {self.info.k[0]:.2f}'
                                         f' fy {self.info.k[4]:.2f}')
        return Report(counts={'frames': core.frames, 'found': core.found},
                      faults=core.faults.counts,
                      timing={'detect': (self.detect_time, core.frames)},
                      values=values, warning=warning)

    def _on_camera_info(self, msg: CameraInfo):
        try:
            info = camera_info_from_msg(msg)
        except ValueError as exc:
            self.core.faults.add('malformed', f'CameraInfo on {self.info_sub.topic_name} '
                                 f'refused: {exc}')
            self._log_faults()
            return
        if info != self.info:
            self.get_logger().info(f'frames checked against the CameraInfo of '
                                   f'{msg.header.frame_id!r}: {info.width}x{info.height}')
        self.info = info
        self.core.camera_info = (info.width, info.height, msg.header.frame_id)

    def _report(self):
        core, faults = self.core, self.core.faults
        n = core.frames - self._reported[0]
        t = self.detect_time - self._reported[1]
        cpu = self.detect_cpu - self._reported[2]
        if n or faults.total:
            kinds = {k: c for k, c in faults.counts.items() if c}
            self.get_logger().info(
                f'{core.frames} frames, ball found in {core.found}, {faults.total} '
                f'rejected{f" {kinds}" if kinds else ""}; decoding and detection '
                f'{1e3 * t / max(n, 1):.2f} ms per frame ({1e3 * cpu / max(n, 1):.2f} ms '
                f'CPU) over the last {n}')
        elif hasattr(self, 'sub') and self.sub.get_publisher_count() > 0:
            # matched but nothing arrives: a stalled camera, or a reader that gets no data
            # (seen after a cold respawn of a SIGKILLed detector: docs/LAUNCH.md, Faults)
            self.silent += 1
            self.get_logger().warning(
                f'no frame on {self.sub.topic_name} in the last {REPORT_PERIOD:.0f} s though '
                f'{self.sub.get_publisher_count()} publisher(s) are matched '
                f'({self.silent} such reports so far)')
        self._reported = (core.frames, self.detect_time, self.detect_cpu)
        self._log_faults()

    def _validate(self, params):
        """The (detector, stream) settings `params` make; ValueError if they are invalid."""
        try:
            return (updated_dataclass(self.core.config, params, DETECTOR_PARAM_PREFIX),
                    updated_dataclass(self.core.stream, params, STREAM_PARAM_PREFIX))
        except ValueError as exc:
            raise ValueError(f'detector parameters: {exc}') from exc

    def _apply(self, settings):
        self.core.configure(*settings)

    def _on_malformed(self, exc: Exception):
        self.core.faults.add('malformed', f'a message on {self.sub.topic_name} is no Image: '
                             f'{exc}')
        self._log_faults()

    def _on_image(self, msg: Image):
        t0, c0 = time.perf_counter(), time.thread_time()
        image = self.core.admit(raw_frame_from_msg(msg))
        if image is None:
            self._log_faults()
            return
        self._process(image, msg.header, t0, c0)

    def _on_video_timer(self):
        if self.core.frames == 0 and \
                self.pub.get_subscription_count() < self.get_parameter('video_wait_for').value:
            return                              # the reader is not matched yet
        ok, image = self.cap.read()
        if not ok:
            if self.get_parameter('video_loop').value:
                self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                self.core.reset()
                return
            self.get_logger().info(f'video ended after {self.core.frames} frames')
            self.timer.cancel()
            return
        msg = Image()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.get_parameter('frame_id').value
        self._process(image, msg.header)

    def _process(self, image, header, t0=None, c0=None):
        """Detect in `image`; `t0`, `c0`: perf_counter and thread_time when its decoding
        began (default now)."""
        t0 = time.perf_counter() if t0 is None else t0
        c0 = time.thread_time() if c0 is None else c0
        index = self.core.frames
        det = self.core.detect(image, header.frame_id)
        if det is None:                         # counted by the core
            self._log_faults()
            return
        dt = time.perf_counter() - t0
        self.detect_cpu += time.thread_time() - c0
        self.pub.publish(detection_to_msg(det, header.stamp, header.frame_id, index, dt))
        self.detect_time += dt
        rate = self.get_parameter('debug_image_rate').value
        now = time.monotonic()
        if rate > 0.0 and now - self._last_debug >= 1.0 / rate:
            self._last_debug = now
            self.debug_pub.publish(bgr_to_image_msg(annotate(image, det), header.stamp,
                                                    header.frame_id))


def main(args=None):
    run_node(DetectorNode, args)


if __name__ == '__main__':
    main()
