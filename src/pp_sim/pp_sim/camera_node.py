"""Simulated camera node: one process per camera of the rig.

Renders the camera's frames from the true ball state (`ball/truth_batch`: the sim node's
1 kHz truth, several samples a message, pp_msgs/BallTruthBatch; world time from `/clock`
between balls). Parameter `output`:

  detections  run pp_vision's detector core on each frame in this process and publish the
              same pp_msgs/BallDetection a real camera's detector node publishes, so no
              frame crosses DDS; the rendered frames may be published at a low rate as
              well (`image_rate` > 0), for inspection
  images      publish every frame as sensor_msgs/Image on `<camera>/image_raw`, as an
              industrial camera's driver does (stamp: the middle of the exposure; frame
              id: the camera's optical frame), for pp_vision's detector node; no detection

Either way the camera's sensor_msgs/CameraInfo (pp_vision.calibration.camera_info.from_camera of
the rendered camera: its resolution, K, D, R, P; frame id its optical frame) is published on
`<camera>/camera_info`, latched (transient local) at start and, with images, again beside
each image with the image's stamp, as camera drivers do for image_proc.

Images are rendered in colour and sent in `image_encoding` (bgr8, rgb8, mono8 or a Bayer
mosaic such as bayer_rggb8: pp_vision.images.from_bgr), reliable, keep last `image_depth`.

Truth batches come in through pp_sim.adapters.truth_batch_from_msg; a batch that is
malformed (no samples, arrays of the wrong length), not finite, or goes back in time (within
itself or before the truth already held) is dropped whole and counted (`bad_truth_batch`,
pp_common.faults.FaultLog, warned about throttled, with its count).
"""


from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image

from pp_common.config import find_config_file
from pp_common.diagnostics import Report
from pp_common.faults import FaultLog
from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import declare_dataclass_parameters, descriptor
from pp_common.ros_qos import LATCHED_QOS, reliable, SENSOR_QOS
from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallDetection, BallTruthBatch
from pp_sim.adapters import truth_batch_from_msg
from pp_sim.camera_sim import SimCamera
from pp_sim.render import RenderConfig
from pp_vision.adapters import (bgr_to_image_msg, camera_info_to_msg, DETECTOR_PARAM_PREFIX,
                                detection_to_msg)
from pp_vision.calibration.camera_info import from_camera
from pp_vision.detector_config import DetectorConfig
from pp_vision.images import ENCODINGS
from pp_vision.rig import load_rig

#: the truth batches (pp_sim.truth_batch), deep enough for a second of 1 kHz truth even at
#: one sample a batch
TRUTH_QOS = reliable(1000)
#: the image stream: reliable, keep last `image_depth` (docs/CAMERAS.md, "Image stream").
#: A 640x512 bgr8 frame (983 KB) is larger than Fast DDS's 512 KB shared-memory segment and
#: a Bayer or mono one (328 KB) fills most of it, so frames go as many fragments; under best
#: effort one lost fragment loses the frame, reliable repairs it while the frame is still
#: in the writer's history. Measured on two busy cores: 328 KB frames all arrive at depth
#: 20 (118 ms at 169 fps), bgr8 ones need about 50. Keep-last never blocks the camera: a
#: detector that falls behind gets the newest frames. Best-effort subscribers match too.
IMAGE_DEPTH = 20
OUTPUTS = ('detections', 'images')
#: history of the /clock subscription [messages]
CLOCK_DEPTH = 10
#: [s] between two reports of the frames rendered
REPORT_PERIOD = 5.0
#: the kinds of bad input counted: a truth batch malformed, not finite or back in time
CAMERA_FAULTS = ('bad_truth_batch',)


class CameraNode(Node):
    """One simulated camera: truth in, detections or images out."""

    def __init__(self):
        super().__init__('camera')
        with start_up_checks(self):
            self._start_up()

    def _start_up(self):
        """Parameters, the rig's camera, the renderer and detector, the topics."""
        ro = dict(read_only=True)
        for key, default, desc in [
            ('rig', 'rigs/paper000.yaml', 'camera rig YAML (relative to config/)'),
            ('camera', 'cam_left', 'name of this camera in the rig'),
            ('phase', 0.0, 'exposure time offset of frame 0 [s] (0: cameras in sync)'),
            ('seed', 0, 'seed of the sensor noise'),
            ('detection_topic', 'ball/detections', 'where BallDetection goes'),
            ('truth_topic', 'ball/truth_batch', 'the true ball state in batches '
             '(pp_msgs/BallTruthBatch, from the sim node)'),
            ('output', 'detections', 'detections (detector core in this process) or images '
             '(every frame as sensor_msgs/Image on <camera>/image_raw, no detection)'),
            ('image_encoding', 'bgr8', 'encoding of the published images: ' +
             ', '.join(ENCODINGS)),
        ]:
            self.declare_parameter(key, default, descriptor(desc, **ro))
        self.declare_parameter('image_rate', 0.0, descriptor(
            'output detections: rendered-image publishing rate [Hz] (0: off); output '
            'images publishes every frame', float_range=(0.0, 1000.0), **ro))
        self.declare_parameter('image_depth', IMAGE_DEPTH, descriptor(
            'history of the reliable image publisher [frames]', int_range=(1, 200), **ro))
        self.declare_parameter('scale', 0.5, descriptor(
            'render scale of the calibrated resolution (0.5: 1280x1024 -> 640x512)',
            float_range=(0.1, 1.0), **ro))
        detector = declare_dataclass_parameters(self, DetectorConfig, DETECTOR_PARAM_PREFIX,
                                                read_only=True)  # built once
        g = self.get_parameter
        rig = load_rig(find_config_file(g('rig').value))
        name = g('camera').value
        if name not in rig.cameras:
            raise ValueError(f'parameter camera: {name!r} is not in the rig ({rig.names})')
        self.output = g('output').value
        if self.output not in OUTPUTS:
            raise ValueError(f'parameter output: {self.output!r} is not one of '
                             f'{", ".join(OUTPUTS)}')
        self.encoding = g('image_encoding').value
        if self.encoding not in ENCODINGS:
            raise ValueError(f'parameter image_encoding: {self.encoding!r} is not one of '
                             f'{", ".join(ENCODINGS)}')
        images = self.output == 'images'
        self.sim = SimCamera(rig.cameras[name], RenderConfig(scale=g('scale').value),
                             None if images else detector, phase=g('phase').value,
                             seed=g('seed').value)
        self.frame_id = self.sim.camera.frame_id
        self.pub = (None if images else
                    self.create_publisher(BallDetection, g('detection_topic').value,
                                          SENSOR_QOS))
        self.image_rate = g('image_rate').value
        # output images: every frame (a period of 0 s)
        self.image_period = 0.0 if images else (
            1.0 / self.image_rate if self.image_rate > 0.0 else None)
        self.image_pub = (self.create_publisher(Image, f'{name}/image_raw',
                                                reliable(g('image_depth').value))
                          if self.image_period is not None else None)
        # the camera's CameraInfo (of the rendered resolution), latched at start and, with
        # images, beside each image with its stamp (what image_proc's camera subscriber
        # pairs)
        self.info = from_camera(self.sim.camera)
        self.info_msg = camera_info_to_msg(self.info, self.get_clock().now().to_msg(),
                                           self.frame_id)
        self.info_pub = self.create_publisher(CameraInfo, f'{name}/camera_info', LATCHED_QOS)
        self.info_pub.publish(self.info_msg)
        self._last_image = -1e9
        self.images = 0
        self.now = None
        self.frames = 0
        self.found = 0
        self.visible = 0
        self.faults = FaultLog(CAMERA_FAULTS)
        self.create_timer(REPORT_PERIOD, self._report)
        self.create_subscription(BallTruthBatch, g('truth_topic').value, self._on_truth,
                                 TRUTH_QOS)
        self.create_subscription(Clock, '/clock', self._on_clock, CLOCK_DEPTH)
        out = (f'{self.image_pub.topic_name} ({self.encoding})' if images else
               self.pub.topic_name)
        self.get_logger().info(
            f'camera {name} ({self.sim.camera.width}x{self.sim.camera.height} at '
            f'{1 / self.sim.period:.0f} fps) -> {out}')

    def diagnostics(self) -> Report:
        """The node's 1 Hz diagnostics (pp_common.ros_diagnostics)."""
        counts = {'frames': self.frames, 'visible': self.visible, 'images': self.images}
        if self.output != 'images':
            counts['found'] = self.found
        return Report(counts=counts, faults=self.faults.counts, hardware_id='camera',
                      values={'resolution': f'{self.info.width}x{self.info.height}'})

    def _report(self):
        if self.frames:
            detected = ('' if self.output == 'images' else
                        f', detected in {self.found}')
            sent = f', {self.images} images published' if self.image_pub else ''
            bad = f', bad input {self.faults.counts}' if self.faults.total else ''
            self.get_logger().info(f'{self.frames} frames, ball visible in {self.visible}'
                                   f'{detected}{sent}{bad}')
        self.faults.warn_due(self.get_logger())

    def _start(self, t: float):
        if self.now is None:
            self.sim.skip_to(t)
        self.now = t if self.now is None else max(self.now, t)

    def _on_truth(self, msg: BallTruthBatch):
        try:
            batch = truth_batch_from_msg(msg)
            self._start(float(batch.t[0]))
            self.sim.add_truth_batch(batch)
        except ValueError as exc:
            ids = sorted(set(msg.trajectory_id))[:3]
            self.faults.add('bad_truth_batch', f'truth batch of {len(msg.sample_times)} '
                            f'samples (ball {ids}) dropped: {exc}')
            self.faults.warn_due(self.get_logger())
            return
        self.now = max(self.now, float(batch.t[-1]))
        self._emit()

    def _on_clock(self, msg: Clock):
        self._start(from_time(msg.clock))
        self._emit()

    def _emit(self):
        for frame in self.sim.advance(self.now):
            self.frames += 1
            self.visible += bool(frame.truth.visible)
            stamp = to_time(frame.stamp)
            if frame.detection is not None:
                self.found += bool(frame.detection.found)
                self.pub.publish(detection_to_msg(frame.detection, stamp, self.frame_id,
                                                  frame.index, frame.processing_time))
            if self.image_pub is not None and \
                    frame.stamp - self._last_image >= self.image_period:
                self._last_image = frame.stamp
                self.image_pub.publish(bgr_to_image_msg(frame.truth.image, stamp,
                                                        self.frame_id, self.encoding))
                self.info_msg.header.stamp = stamp      # built once: only the stamp moves
                self.info_pub.publish(self.info_msg)
                self.images += 1


def main(args=None):
    run_node(CameraNode, args)


if __name__ == '__main__':
    main()
