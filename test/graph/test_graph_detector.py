"""The detector node in its own process on a sensor_msgs/Image topic: detections per frame
for colour, Bayer and mono encodings, bad images rejected while the node goes on."""

import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image

from pp_common.config import config_path
from pp_common.stamps import time_from_ns
from pp_bringup.processes import NodeDied, NodeSpec
from pp_bringup.graph_harness import GraphHarness
from pp_msgs.msg import BallDetection
from pp_sim.render import exposure_positions, RenderConfig, Renderer
from pp_vision.detector_config import DetectorConfig
from pp_vision.images import from_bgr
from pp_vision.rig import load_rig

QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)


def image_msg(img, encoding, stamp_ns, frame_id='cam_left_optical'):
    msg = Image(height=img.shape[0], width=img.shape[1], encoding=encoding)
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = frame_id
    msg.step = img.shape[1] * (1 if img.ndim == 2 else 3)
    msg.data = np.ascontiguousarray(img).tobytes()
    return msg


def test_detector_node_on_an_image_topic(tmp_path):
    cam = load_rig(str(config_path('rigs/paper000.yaml'))).cameras['cam_left']
    renderer = Renderer(cam, RenderConfig(scale=0.5), seed=0)
    frames = [renderer.render(exposure_positions([0.5 + 0.03 * k, 0.1, 0.25], [-6, 0, 0.5],
                                                 cam.exposure, 5)) for k in range(6)]
    scaled = DetectorConfig().scaled(0.5)
    params = {'source': 'topic', 'image_topic': 'cam_left/image_raw', 'image_reliable': True,
              'detector.min_radius': scaled.min_radius, 'detector.max_radius': scaled.max_radius,
              'detector.coarse_factor': scaled.coarse_factor}
    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('detector', 'pp_vision.detector_node', parameters=params))
        g.subscribe(BallDetection, 'ball/detections', qos=QOS)
        # 640x512 bgr8 frames are larger than Fast DDS's shared-memory segment: reliable
        pub = g.publisher(Image, 'cam_left/image_raw', qos=QoSProfile(depth=5))
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'detector subscribed')
        g.wait_for_publishers('ball/detections')

        def send(msg):
            """Publish until the detection of this frame (by stamp) comes (best effort)."""
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec)

            def got():
                return [d for d in g.received['ball/detections']
                        if (d.header.stamp.sec, d.header.stamp.nanosec) == key]
            for _ in range(40):
                pub.publish(msg)
                try:
                    g.wait_for(got, f'the detection of frame {key}', 0.5)
                    return got()[0]
                except AssertionError:
                    continue
            raise AssertionError(f'no detection of frame {key}')

        good = [send(image_msg(frames[0].image, 'bgr8', 1000)),
                send(image_msg(frames[1].image[:, :, ::-1], 'rgb8', 2000))]
        bad = image_msg(frames[2].image, 'yuv422', 3000)
        short = image_msg(frames[2].image, 'bgr8', 4000)
        short.data = short.data[:1000]
        log = tmp_path / 'detector.log'

        def rejected_until(msg, text):
            """Publish a bad frame until the node logs its rejection naming `text`."""
            for _ in range(40):
                pub.publish(msg)
                try:
                    g.wait_for(lambda: text in log.read_text(), f'a rejection of {text}', 0.3)
                    return
                except AssertionError:
                    continue
            raise AssertionError(f'the node never logged the rejection of {text}')

        odd = image_msg(from_bgr(frames[2].image, 'bayer_rggb8')[:, :639], 'bayer_rggb8', 7000)
        rejected_until(bad, 'yuv422')           # all rejected: no detection comes of them
        rejected_until(short, 'data')
        rejected_until(odd, 'width, height')
        rejected_until(image_msg(np.zeros((1, 1), np.uint8), 'mono8', 9000), 'too small')
        good.append(send(image_msg(frames[3].image, 'bgr8', 5000)))
        # a Bayer mosaic (R at (0, 0)) is demosaiced; mono8 gets the brightness model only,
        # which the node says once (the orange ball is not brighter than the scene)
        good.append(send(image_msg(from_bgr(frames[4].image, 'bayer_rggb8'), 'bayer_rggb8',
                                   6000)))
        mono = send(image_msg(from_bgr(frames[5].image, 'mono8'), 'mono8', 8000))
        g.wait_for(lambda: 'brightness model only' in log.read_text(), 'the mono8 notice')
        stamps = {d.header.stamp.nanosec for d in g.received['ball/detections']}
        assert not stamps & {3000, 4000, 7000, 9000}
        for d, f in zip(good, (frames[0], frames[1], frames[3], frames[4])):
            assert d.found and d.header.frame_id == 'cam_left_optical'
            assert np.hypot(d.u - f.center_uv[0], d.v - f.center_uv[1]) < 0.5
        assert mono.header.frame_id == 'cam_left_optical'
        assert g.stop() == {'detector': 0}
    text = log.read_text()
    assert text.count('brightness model only') == 1          # once per encoding
    assert 'rejected: width, height: a Bayer mosaic needs even sides' in text


def write_video(path, frames):
    """The rendered ``frames`` as an MJPG video at ``path``; returns ``path``."""
    import cv2
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*'MJPG'), 30.0,
                             (frames[0].image.shape[1], frames[0].image.shape[0]))
    assert writer.isOpened(), 'no MJPG writer in this OpenCV build'
    for f in frames:
        writer.write(f.image)
    writer.release()
    return path


def test_detector_node_on_a_video_file(tmp_path):
    cam = load_rig(str(config_path('rigs/paper000.yaml'))).cameras['cam_left']
    renderer = Renderer(cam, RenderConfig(scale=0.5), seed=1)
    frames = [renderer.render(exposure_positions([0.5 + 0.03 * k, 0.1, 0.25], [-6, 0, 0.5],
                                                 cam.exposure, 5)) for k in range(20)]
    video = write_video(tmp_path / 'ball.avi', frames)
    scaled = DetectorConfig().scaled(0.5)
    params = {'source': 'video', 'video_path': str(video), 'video_fps': 30.0,
              'video_loop': True, 'frame_id': 'cam_left_optical',
              'detector.min_radius': scaled.min_radius, 'detector.max_radius': scaled.max_radius,
              'detector.coarse_factor': scaled.coarse_factor}
    with GraphHarness(tmp_path) as g:
        g.subscribe(BallDetection, 'ball/detections', qos=QOS)
        g.start(NodeSpec('detector', 'pp_vision.detector_node', parameters=params))
        dets = g.wait_for_messages('ball/detections', 25, timeout=30)
        assert g.stop() == {'detector': 0}
    assert all(d.header.frame_id == 'cam_left_optical' for d in dets)
    found = [d for d in dets if d.found]
    assert len(found) >= 20
    # the video loops: every detection is near one of the rendered centres (JPEG-compressed)
    centres = np.array([f.center_uv for f in frames])
    for d in found:
        assert np.min(np.hypot(centres[:, 0] - d.u, centres[:, 1] - d.v)) < 1.0


def _white_frames(count, seed):
    """Frames of cam_left (1280x1024) of the harder scene with a white ball crossing."""
    from pp_sim.render import hard_scene
    cam = load_rig(str(config_path('rigs/paper000.yaml'))).cameras['cam_left']
    renderer = Renderer(cam, hard_scene('white'), seed=seed)
    return [renderer.render(exposure_positions([0.4 + 0.04 * k, 0.1 - 0.01 * k, 0.3],
                                               [-6, 0, 0.5], cam.exposure, 5))
            for k in range(count)]


def test_detector_node_with_a_calibrated_ball(tmp_path):
    """`pp calibrate ball`'s file as the node's `ball` parameter: the cluttered-frame
    search finds the white ball of a video; a file that is not a ball config stops the node
    at start with one line (exit 2)."""
    from pp_vision.search.ball_calibration import calibrate, save_config
    from pp_vision.search.presets import preset
    train = _white_frames(5, seed=3)
    boxes = [(f.center_uv[0], f.center_uv[1], 2 * f.radius_px + f.blur_px + 4,
              2 * f.radius_px + f.blur_px + 4) for f in train]
    cal = calibrate([(f.image, b) for f, b in zip(train, boxes)], preset('white'))
    ball = tmp_path / 'cam_left_ball.yaml'
    save_config(ball, cal.appearance)
    frames = _white_frames(12, seed=4)
    video = write_video(tmp_path / 'white.avi', frames)
    params = {'source': 'video', 'video_path': str(video), 'video_fps': 20.0,
              'frame_id': 'cam_left_optical', 'ball': str(ball), 'video_wait_for': 1}
    with GraphHarness(tmp_path) as g:
        g.subscribe(BallDetection, 'ball/detections', qos=QOS)
        g.start(NodeSpec('detector', 'pp_vision.detector_node', parameters=params))
        dets = g.wait_for_messages('ball/detections', len(frames), timeout=60)
        assert g.stop() == {'detector': 0}
    log = (tmp_path / 'detector.log').read_text()
    assert 'cluttered-frame search for the calibrated ball' in log
    # from the fifth frame on, the running background's motion term drops the static
    # look-alikes the first frames (single-frame mode) may take for the ball
    late = [d for d in dets if 4 <= d.frame_index < len(frames)]
    assert len(late) == len(frames) - 4
    for d in late:      # the lit cap of the ball: about a pixel above the rendered centre
        u, v = frames[d.frame_index].center_uv
        assert d.found and np.hypot(d.u - u, d.v - v) < 3.0
    bad = tmp_path / 'not_a_ball.yaml'
    bad.write_text('detector: {}\n')
    (tmp_path / 'bad').mkdir()
    with GraphHarness(tmp_path / 'bad') as g:
        g.start(NodeSpec('detector', 'pp_vision.detector_node',
                         parameters=dict(params, ball=str(bad))))
        with pytest.raises(NodeDied, match=r"(?s)'detector'.*exited with code 2"):
            g.wait_for(lambda: False, 'the node to exit', 30)
    text = (tmp_path / 'bad' / 'detector.log').read_text()
    assert 'Traceback' not in text
    assert f'parameter ball: {bad}: expected a mapping with a "ball" key' in text


def test_an_oversized_image_is_rejected_before_decoding(tmp_path):
    params = {'source': 'topic', 'image_topic': 'cam/image_raw', 'max_image_pixels': 1000}
    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('detector', 'pp_vision.detector_node', parameters=params))
        g.subscribe(BallDetection, 'ball/detections', qos=QOS)
        pub = g.publisher(Image, 'cam/image_raw', qos=QOS)
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'detector subscribed')
        log = tmp_path / 'detector.log'
        big = image_msg(np.zeros((48, 64, 3), np.uint8), 'bgr8', 1000)
        g.warm_up(lambda k: pub.publish(big),
                  lambda: 'is more than max_image_pixels = 1000' in log.read_text(),
                  'the rejection of a 64 x 48 image')
        assert not g.received['ball/detections']
        assert g.stop() == {'detector': 0}
    assert 'rejected: width, height: 64 x 48 is more than max_image_pixels = 1000' in \
        log.read_text()


def test_a_matched_publisher_that_sends_nothing_is_reported(tmp_path):
    """A camera matched but silent (stalled, or a reader that gets no data) is a warning
    at each report, with a running count."""
    params = {'source': 'topic', 'image_topic': 'cam/image_raw'}
    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('detector', 'pp_vision.detector_node', parameters=params))
        pub = g.publisher(Image, 'cam/image_raw', qos=QOS)
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'detector subscribed')
        log = tmp_path / 'detector.log'
        g.wait_for(lambda: '(2 such reports so far)' in log.read_text(),
                   'two reports of a silent camera', timeout=30.0)
        assert g.stop() == {'detector': 0}
    text = log.read_text()
    assert 'no frame on /cam/image_raw in the last 5 s though 1 publisher(s) are matched ' \
        '(1 such reports so far)' in text


def test_frames_are_checked_against_the_cameras_camera_info(tmp_path):
    """camera_info_topic: frames of the CameraInfo's size and camera are detected; a frame
    of another size (another camera mode) is refused and counted; the CameraInfo is in the
    diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import CameraInfo
    from pp_common.ros_qos import LATCHED_QOS
    from pp_vision.adapters import camera_info_to_msg
    from pp_vision.calibration.camera_info import from_camera
    cam = load_rig(str(config_path('rigs/paper000.yaml'))).scaled(0.5).cameras['cam_left']
    frame = Renderer(cam, RenderConfig(), seed=0).render(
        exposure_positions([0.6, 0.1, 0.25], [-6, 0, 0.5], cam.exposure, 5))
    scaled = DetectorConfig().scaled(0.5)
    params = {'image_topic': 'cam_left/image_raw', 'image_reliable': True,
              'camera_info_topic': 'cam_left/camera_info',
              'detector.min_radius': scaled.min_radius, 'detector.max_radius': scaled.max_radius,
              'detector.coarse_factor': scaled.coarse_factor}
    with GraphHarness(tmp_path) as g:
        info_pub = g.publisher(CameraInfo, 'cam_left/camera_info', qos=LATCHED_QOS)
        info_pub.publish(camera_info_to_msg(from_camera(cam), time_from_ns(0),
                                            'cam_left_optical'))
        g.start(NodeSpec('detector', 'pp_vision.detector_node', parameters=params))
        dets = g.received.setdefault('ball/detections', [])
        diags = g.received.setdefault('diagnostics', [])
        g.subscribe(BallDetection, 'ball/detections', qos=QOS)
        g.subscribe(DiagnosticArray, 'diagnostics')
        pub = g.publisher(Image, 'cam_left/image_raw', qos=QoSProfile(depth=5))
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'detector subscribed')
        log = tmp_path / 'detector.log'
        g.wait_for(lambda: 'checked against the CameraInfo' in log.read_text(),
                   'the detector took the CameraInfo')
        half = image_msg(frame.image[::2, ::2].copy(), 'bgr8', 1000)
        good = image_msg(frame.image, 'bgr8', 2000)
        other = image_msg(frame.image, 'bgr8', 3000, frame_id='cam_right_optical')

        def status():
            for a in reversed(diags):
                for s in a.status:
                    if s.name == '/detector':
                        return {kv.key: kv.value for kv in s.values}
            return {}
        g.wait_for(lambda: pub.publish(half) or pub.publish(other)
                   or int(status().get('faults.camera_info_mismatch', 0)) >= 2,
                   'both mismatched frames refused and counted', timeout=30.0)
        g.wait_for(lambda: pub.publish(good) or any(d.header.stamp.nanosec == 2000
                                                    for d in dets),
                   'the detection of the matching frame', timeout=30.0)
        assert status()['camera_info'].startswith('640x512 plumb_bob')
        assert g.stop() == {'detector': 0}
    assert not {d.header.stamp.nanosec for d in dets} & {1000, 3000}
    [hit] = [d for d in dets if d.header.stamp.nanosec == 2000][:1]
    assert hit.found and np.hypot(hit.u - frame.center_uv[0], hit.v - frame.center_uv[1]) < 0.5
    assert 'is not the 640x512' in log.read_text()
