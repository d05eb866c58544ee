"""Detector node: one process per camera, one BallDetection per frame (found or not).

Sources (parameter `source`):
  topic   sensor_msgs/Image on `image_topic` from any camera driver (bgr8, rgb8, mono8 and
          the 8-bit Bayer mosaics bayer_rggb8, bayer_bggr8, bayer_gbrg8, bayer_grbg8,
          demosaiced here); the detection copies the image's header (exposure stamp,
          camera frame id). mono8 frames get the detector's brightness model only
          (`detector.mono_threshold`, `detector.mono_ramp`): no colour, no background
          model, so the ball must be brighter than everything else the camera sees
  video   a video file `video_path`, played at `video_fps` (0 = the file's rate), stamped
          with the node clock at each frame and `frame_id`
The simulated rig runs the same detector core inside pp_sim's camera processes.

Detectors (parameter `ball`, read-only):
  ''          (default) the tracking colour detector (pp_vision.detector.BallDetector):
              an HSV box, a background model and ROI tracking; its parameters are
              `detector.<field>` for every field of pp_vision.detector_config.DetectorConfig
  white, orange, or a file
              the cluttered-frame search (pp_vision.stream_search.StreamSearch) for the
              ball of that preset or of the YAML file `pp calibrate ball` writes (a path
              relative to config/ or absolute): colour, size, roundness, contrast and
              isolation on each frame, motion against a running median background and
              consistency with the track; its parameters are `stream.<field>` for every
              field of pp_vision.stream_search.StreamSettings. Colour and Bayer frames
              only (mono8 frames are rejected and counted)
Both sets of parameters may change at run time (validated; a bad value is refused with
the reason and the old configuration stays); a change resets the detector.

Bad frames are rejected and counted (the count is in the report every 5 s, the warning
throttled): a message that is no Image, an image that does not decode, a frame the
detector cannot search (smaller than its coarse grid: the detector is reset). A change
of encoding resets the detector: another camera mode, whose background is not the one
it kept.

Publishes `detection_topic` (pp_msgs/BallDetection, sensor-data QoS) and, when
`debug_image_rate` > 0, an annotated `debug_image` (sensor_msgs/Image) at that rate.
"""

import time

import cv2
from rclpy.node import Node
from sensor_msgs.msg import Image

from pp_common.config import find_config_file
from pp_common.ros_checked import checked_subscription
from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import (declare_dataclass_parameters, descriptor, updated_dataclass,
                                  ValidatedParameters)
from pp_common.ros_qos import reliable, SENSOR_QOS
from pp_msgs.msg import BallDetection
from pp_vision.adapters import (bgr_to_image_msg, DETECTOR_PARAM_PREFIX, detection_to_msg,
                                image_from_msg)
from pp_vision.detector import BallDetector
from pp_vision.ball_calibration import load_config
from pp_vision.detector_config import DetectorConfig
from pp_vision.images import annotate, check_image
from pp_vision.presets import PRESETS
from pp_vision.stream_search import StreamSearch, StreamSettings

#: Prefix of the StreamSettings parameters.
STREAM_PARAM_PREFIX = 'stream.'

#: seconds between the node's frame-count reports
REPORT_PERIOD = 5.0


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
        self.declare_parameter('max_image_pixels', 26_214_400, descriptor(
            'largest image accepted, width x height [px] (default 5120 x 5120); a larger '
            'one is rejected before it is decoded', int_range=(4, 1 << 30), **ro))
        self.declare_parameter('video_path', '', descriptor(
            'video file (source=video)', **ro))
        self.declare_parameter('video_fps', 0.0, descriptor(
            "playback rate [Hz], 0 = the file's own (source=video)", **ro))
        self.declare_parameter('video_loop', False, descriptor(
            'restart the video at its end', **ro))
        self.declare_parameter('frame_id', 'camera_optical', descriptor(
            'camera frame id for video frames (topic frames keep theirs)', **ro))
        self.declare_parameter('detection_topic', 'ball/detections', descriptor(
            'where BallDetection goes', **ro))
        self.declare_parameter('debug_image_rate', 0.0, descriptor(
            'annotated debug image rate [Hz], 0 = off'))
        self.declare_parameter('ball', '', descriptor(
            "the ball's appearance for the cluttered-frame search: white, orange or a "
            '`pp calibrate ball` YAML file (relative to config/); empty = the tracking '
            'colour detector (detector.*)', **ro))
        self.config = declare_dataclass_parameters(self, DetectorConfig, DETECTOR_PARAM_PREFIX)
        self.stream = declare_dataclass_parameters(self, StreamSettings, STREAM_PARAM_PREFIX)
        self.appearance = self._appearance(g('ball').value)
        self.detector = self._make_detector()
        ValidatedParameters(self, self._validate, self._apply)
        self.pub = self.create_publisher(BallDetection, g('detection_topic').value,
                                         SENSOR_QOS)
        self.debug_pub = self.create_publisher(Image, 'debug_image', SENSOR_QOS)
        self.frames = 0
        self.found = 0
        self.rejected = 0
        self.detect_time = 0.0          # wall time of decoding and detection [s]
        self.detect_cpu = 0.0           # CPU time of this thread in them [s]
        self._reported = (0, 0.0, 0.0)  # frames, detect time and CPU at the last report
        self.silent = 0                 # reports with no frame though a publisher matched
        self._encodings = set()
        self._encoding = None           # the encoding of the latest frame detected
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
        self.create_timer(REPORT_PERIOD, self._report)
        what = ('the tracking colour detector' if self.appearance is None else
                f'the cluttered-frame search for the {self.appearance.name} ball '
                f'({g("ball").value})')
        self.get_logger().info(f'detecting the ball in {where} -> {self.pub.topic_name} '
                               f'with {what}')

    def _report(self):
        n = self.frames - self._reported[0]
        t = self.detect_time - self._reported[1]
        cpu = self.detect_cpu - self._reported[2]
        if n or self.rejected:
            self.get_logger().info(
                f'{self.frames} frames, ball found in {self.found}, {self.rejected} '
                f'rejected; decoding and detection {1e3 * t / max(n, 1):.2f} ms per frame '
                f'({1e3 * cpu / max(n, 1):.2f} ms CPU) over the last {n}')
        elif hasattr(self, 'sub') and self.sub.get_publisher_count() > 0:
            # matched but nothing arrives: a stalled camera, or a reader that gets no data
            # (seen after a cold respawn of a SIGKILLed detector: docs/LAUNCH.md, Faults)
            self.silent += 1
            self.get_logger().warning(
                f'no frame on {self.sub.topic_name} in the last {REPORT_PERIOD:.0f} s though '
                f'{self.sub.get_publisher_count()} publisher(s) are matched '
                f'({self.silent} such reports so far)')
        self._reported = (self.frames, self.detect_time, self.detect_cpu)

    def _appearance(self, ball):
        """The BallAppearance of the `ball` parameter (None: the colour detector)."""
        if not ball:
            return None
        if ball in PRESETS:
            return PRESETS[ball]
        try:
            return load_config(find_config_file(ball))
        except (FileNotFoundError, ValueError) as exc:
            raise ValueError(f'parameter ball: {exc}') from None

    def _make_detector(self):
        if self.appearance is None:
            return BallDetector(self.config)
        return StreamSearch(self.appearance, self.stream)

    def _validate(self, params):
        """The (detector, stream) settings `params` make; ValueError if they are invalid."""
        try:
            return (updated_dataclass(self.config, params, DETECTOR_PARAM_PREFIX),
                    updated_dataclass(self.stream, params, STREAM_PARAM_PREFIX))
        except ValueError as exc:
            raise ValueError(f'detector parameters: {exc}') from exc

    def _apply(self, settings):
        if settings != (self.config, self.stream):
            self.config, self.stream = settings
            self.detector = self._make_detector()

    def _on_malformed(self, exc: Exception):
        self.rejected += 1
        self.get_logger().warning(f'a message on {self.sub.topic_name} is no Image: {exc} '
                                  f'({self.rejected} rejected so far)',
                                  throttle_duration_sec=1.0)

    def _on_image(self, msg: Image):
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            limit = self.get_parameter('max_image_pixels').value
            if msg.width * msg.height > limit:
                raise ValueError(f'width, height: {msg.width} x {msg.height} is more than '
                                 f'max_image_pixels = {limit}')
            image = check_image(image_from_msg(msg))      # decodable and detectable
        except (TypeError, ValueError) as exc:
            self.rejected += 1
            self.get_logger().warning(f'image {msg.header.frame_id} rejected: {exc} '
                                      f'({self.rejected} rejected so far)',
                                      throttle_duration_sec=1.0)
            return
        if image.ndim == 2 and self.appearance is not None:
            self.rejected += 1
            self.get_logger().warning(
                f'image {msg.header.frame_id} rejected: {msg.encoding} frames carry no '
                f'colour, and parameter ball = {self.get_parameter("ball").value!r} needs '
                f'colour or Bayer frames ({self.rejected} rejected so far)',
                throttle_duration_sec=1.0)
            return
        if msg.encoding not in self._encodings:
            self._encodings.add(msg.encoding)
            if image.ndim == 2:
                c = self.config
                self.get_logger().warning(
                    f'{msg.encoding} frames from {msg.header.frame_id}: brightness model '
                    f'only (ball brighter than detector.mono_threshold = '
                    f'{c.mono_threshold} DN, ramp {c.mono_ramp} DN; no colour, no '
                    f'background): send colour or Bayer frames unless the ball is the '
                    f'brightest thing in view')
        if msg.encoding != self._encoding:
            # another encoding is another camera mode: the background and the track were
            # of the frames before (the detector resets itself on a new frame size)
            if self._encoding is not None:
                self.detector.reset()
                self.get_logger().info(
                    f'frames from {msg.header.frame_id} now in {msg.encoding} (were '
                    f'{self._encoding}): detector reset', throttle_duration_sec=1.0)
            self._encoding = msg.encoding
        self._process(image, msg.header, t0, c0)

    def _on_video_timer(self):
        ok, image = self.cap.read()
        if not ok:
            if self.get_parameter('video_loop').value:
                self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                self.detector.reset()
                return
            self.get_logger().info(f'video ended after {self.frames} frames')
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
        try:
            det = self.detector.detect(image)
        except (cv2.error, ValueError) as exc:   # a frame the detector cannot search
            self.rejected += 1                   # (smaller than its coarse grid, say)
            self.detector.reset()
            self.get_logger().warning(
                f'image {header.frame_id} rejected: {image.shape[1]}x{image.shape[0]} '
                f'frame: the detector failed on it ({str(exc).strip()[-120:]}); detector '
                f'reset ({self.rejected} rejected so far)', throttle_duration_sec=1.0)
            return
        dt = time.perf_counter() - t0
        self.detect_cpu += time.thread_time() - c0
        self.pub.publish(detection_to_msg(det, header.stamp, header.frame_id, self.frames, dt))
        self.frames += 1
        self.found += bool(det.found)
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
