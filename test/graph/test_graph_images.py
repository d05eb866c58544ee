"""The image path over DDS: a simulated camera in `output: images` publishes every frame as
sensor_msgs/Image, pp_vision's detector node (its own process) detects on them; detections
carry the frame's exposure stamp and the camera's frame id.

The probe plays the world: /clock before the ball (empty frames, so the graph is connected
before it flies), then a short straight flight as 1 kHz truth in front of cam_left, paced at
about real time, in batches (ball/truth_batch) as the sim node sends them.
"""

import re
import time

import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from pp_bringup.processes import NodeSpec
from pp_bringup.graph_harness import GraphHarness, WorldClock
from pp_common.config import config_path
from pp_common.stamps import from_time
from pp_msgs.msg import BallDetection, BallTruthBatch
from pp_sim.adapters import truth_batch_to_msg
from pp_sim.world import TruthSample
from pp_vision.rig import load_rig

CAMERA = 'cam_left'
T0 = 2.0                                    # world time of the first truth sample [s]
FLIGHT = 0.12                               # [s]: about 20 frames at 169 fps
P0, V = np.array([1.2, 0.1, 0.25]), np.array([-6.0, 0.0, 0.5])
DEEP_SENSOR = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)


def truth(t):
    return TruthSample(t, 0, P0 + V * (t - T0), V, np.zeros(3))


def run_images_graph(tmp_path, encoding):
    """Camera (images, `encoding`) -> detector node; returns the detections and the log."""
    cams = [str(config_path('sim_cameras.yaml'))]
    with GraphHarness(tmp_path) as g:
        g.subscribe(BallDetection, 'ball/detections', qos=DEEP_SENSOR)
        g.start(NodeSpec('detector', 'pp_vision.detector_node', params_files=cams,
                         parameters={'image_topic': f'{CAMERA}/image_raw',
                                     'image_reliable': True}))
        g.start(NodeSpec(CAMERA, 'pp_sim.camera_node', params_files=cams, parameters={
            'camera': CAMERA, 'seed': 1, 'output': 'images', 'image_encoding': encoding}))
        clock = WorldClock(g.publisher(Clock, '/clock', qos=10), T0 - 1.0)
        pub = g.publisher(BallTruthBatch, 'ball/truth_batch', qos=QoSProfile(depth=1000))
        g.wait_for_subscribers('ball/truth_batch', 1, timeout=60)
        g.wait_for_publishers('ball/detections', 1, timeout=60)
        dets = g.received['ball/detections']

        def ticking():
            """A /clock tick 10 ms further; true once detections of empty frames flow."""
            clock.tick(0.01, T0 - 0.01)
            return len(dets) >= 3
        g.wait_for(ticking, 'detections of the empty frames before the ball', timeout=60)
        assert not any(d.found for d in dets)
        # the flight, about in real time: the samples whose time has come, at every spin
        start, n = time.monotonic(), int(round(FLIGHT * 1000)) + 1
        sent = 0

        def flown():
            nonlocal sent
            due = min(n, int((time.monotonic() - start) * 1000) + 1)
            for k in range(sent, due, 10):          # the samples due, at most 10 a batch
                pub.publish(truth_batch_to_msg([truth(T0 + i * 0.001)
                                                for i in range(k, min(due, k + 10))], 'table'))
            sent = due
            return sent == n
        g.wait_for(flown, 'the flight published', timeout=30)
        clock.t = t_end = T0 + FLIGHT
        # the truth alone advances the camera's time to the end of the flight; a /clock
        # now could overtake truth still queued and turn its frames ball-less
        g.wait_for(lambda: bool(dets) and from_time(dets[-1].header.stamp) > t_end - 0.015,
                   'the detections of the flight', timeout=30)

        def after():
            """World time goes on without a ball; true once its frames are detected."""
            clock.tick(0.005, t_end + 2.0)
            return bool(dets) and from_time(dets[-1].header.stamp) > t_end + 0.05
        g.wait_for(after, 'the detections past the end of the flight', timeout=30)
        dets = list(dets)
        codes = g.stop()
    assert codes == {'detector': 0, CAMERA: 0}, codes
    return dets, (tmp_path / 'detector.log').read_text(), (tmp_path / f'{CAMERA}.log')


def check_stamps(dets):
    """Every detection is of cam_left, stamped mid-exposure of one frame; none twice."""
    cam = load_rig(str(config_path('rigs/paper000.yaml'))).cameras[CAMERA].scaled(0.5)
    assert {d.header.frame_id for d in dets} == {cam.frame_id}
    stamps = np.array([from_time(d.header.stamp) for d in dets])
    k = stamps * cam.fps                    # phase 0: frame k is exposed around k / fps
    assert np.allclose(k, np.round(k), atol=1e-5), 'a stamp is not a frame time'
    assert len(set(np.round(k).astype(int))) == len(dets), 'a frame detected twice'
    return cam, stamps


@pytest.mark.parametrize('encoding', ['bayer_rggb8', 'bgr8'])
def test_detector_node_on_simulated_colour_images(tmp_path, encoding):
    dets, log, _ = run_images_graph(tmp_path, encoding)
    cam, stamps = check_stamps(dets)
    # the frames whose whole exposure the flight covers show the ball
    half = cam.exposure / 2
    inflight = [(d, s) for d, s in zip(dets, stamps)
                if s - half > T0 + 1e-6 and s + half < T0 + FLIGHT - 1e-6]
    assert len(inflight) >= 15, f'{len(inflight)} in-flight frames detected on'
    uv = cam.project(np.array([P0 + V * (s - T0) for _, s in inflight]))
    err = np.array([np.hypot(d.u - u, d.v - v) if d.found else np.inf
                    for (d, _), (u, v) in zip(inflight, uv)])
    assert np.sum(err < 0.5) >= len(inflight) - 1, err       # the first may be a search
    assert np.median(err) < 0.2, err
    outside = [d for d, s in zip(dets, stamps) if s + half < T0 or s - half > T0 + FLIGHT]
    assert outside and not any(d.found for d in outside)
    assert 'rejected:' not in log


def test_detector_node_on_simulated_mono_images(tmp_path):
    """mono8 reaches the detector (stamps, frame ids, one detection per frame) and the node
    says it has only the brightness model: the orange ball (luminance about 120-190 DN)
    is no brighter than the scene's white lines and walls, so it is not asserted found."""
    dets, log, cam_log = run_images_graph(tmp_path, 'mono8')
    check_stamps(dets)
    assert re.search(r'mono8 frames from cam_left_optical: brightness model only', log)
    assert 'cam_left/image_raw (mono8)' in cam_log.read_text()
