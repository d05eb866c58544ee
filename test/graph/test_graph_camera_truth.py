"""A simulated camera process fed the truth in batches (ball/truth_batch) renders and
detects the frames it rendered from the same truth one sample at a time; a bad batch is
dropped, counted and logged, and the camera goes on.

The probe plays the world as the sim node does: /clock before the ball, then a falling
flight in front of cam_left as 1 kHz truth in batches of 10, about in real time, then
/clock after it. The same truth fed one sample at a time into the camera's core in this
process (pp_sim.camera_sim.SimCamera, the same camera, scale, detector settings and seed,
from the same first frame) gives the frames of a camera fed one sample per message; the
detections must be those, field for field.
"""

import dataclasses
import math
import time

import numpy as np
import yaml
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from pp_bringup.graph_harness import GraphHarness, WorldClock
from pp_bringup.processes import NodeSpec
from pp_common.config import config_path
from pp_common.ros_params import dataclass_from_values
from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallDetection, BallTruthBatch
from pp_sim.adapters import truth_batch_to_msg
from pp_sim.camera_sim import SimCamera
from pp_sim.render import RenderConfig
from pp_sim.world import TruthSample
from pp_vision.adapters import detection_to_msg
from pp_vision.detector_config import DetectorConfig
from pp_vision.rig import load_rig

CAMERA, SEED = 'cam_left', 1
T0 = 2.0                                    # world time of the first truth sample [s]
FLIGHT = 0.15                               # [s]: about 25 frames at 169 fps
BATCH = 10
P0, V = np.array([1.2, 0.1, 0.25]), np.array([-6.0, 0.0, 0.5])
G = np.array([0.0, 0.0, -9.81])
DEEP_SENSOR = QoSProfile(depth=2000, reliability=ReliabilityPolicy.BEST_EFFORT)
FIELDS = ('found', 'u', 'v', 'radius', 'score', 'tracked', 'frame_index')


def samples():
    n = int(round(FLIGHT * 1000)) + 1
    tau = 0.001 * np.arange(n)
    return [TruthSample(T0 + x, 0, P0 + V * x + 0.5 * G * x * x, V + G * x, np.zeros(3))
            for x in tau]


def detector_config():
    """The cameras' detector settings (config/sim_cameras.yaml)."""
    params = yaml.safe_load(config_path('sim_cameras.yaml').read_text())
    values = params['/**']['ros__parameters']
    fields = dict(dataclasses.asdict(DetectorConfig()), **values['detector'])
    return dataclass_from_values(DetectorConfig, fields), values['scale']


def reference_detections(first_clock, last_clock, truth, end):
    """The camera's core fed as the camera node fed it one sample at a time: its
    detections by frame index, as messages."""
    detector, scale = detector_config()
    cam = load_rig(str(config_path('rigs/paper000.yaml'))).cameras[CAMERA]
    sim = SimCamera(cam, RenderConfig(scale=scale), detector, seed=SEED)
    sim.skip_to(first_clock)
    frames = sim.advance(last_clock, wall=0.0)
    for s in truth:
        sim.add_truth(s.t, s.traj_id, s.p, s.v, wall=0.0)
        frames += sim.advance(s.t, wall=0.0)
    while frames[-1].stamp < end:
        frames += sim.advance(end + 0.01, wall=10.0)     # the truth has gone quiet
    return {f.index: detection_to_msg(f.detection, to_time(f.stamp), sim.camera.frame_id,
                                      f.index, 0.0) for f in frames}


def test_a_camera_fed_truth_batches_detects_the_frames_of_single_samples(tmp_path):
    cams = [str(config_path('sim_cameras.yaml'))]
    truth = samples()
    with GraphHarness(tmp_path) as g:
        g.subscribe(BallDetection, 'ball/detections', qos=DEEP_SENSOR)
        g.start(NodeSpec(CAMERA, 'pp_sim.camera_node', params_files=cams,
                         parameters={'camera': CAMERA, 'seed': SEED}))
        clock_pub = g.publisher(Clock, '/clock', qos=10)
        pub = g.publisher(BallTruthBatch, 'ball/truth_batch', qos=QoSProfile(depth=1000))
        g.wait_for(lambda: pub.get_subscription_count() > 0 and
                   clock_pub.get_subscription_count() > 0, 'the camera on truth and clock',
                   timeout=60)
        g.wait_for_publishers('ball/detections', 1, timeout=60)
        dets = g.received['ball/detections']
        log = tmp_path / f'{CAMERA}.log'
        # the camera's first frame follows from the first message it takes: every clock
        # of the first burst lies between the end of one exposure and the next
        period, half = 1.0 / 169.0, 0.001
        k = math.ceil((T0 - 1.0 - half) / period)
        first = k * period + half + 1e-4            # just after frame k's exposure ends
        clock = WorldClock(clock_pub, first - 0.001)
        for _ in range(4):
            clock.tick(0.001, first + 0.003)

        def ticking():
            """A /clock tick 10 ms further; true once detections of empty frames flow."""
            clock.tick(0.01, T0 - 0.01)
            return len(dets) >= 3
        g.wait_for(ticking, 'detections of the empty frames before the ball', timeout=60)
        last_clock = clock.t
        # a malformed batch (a position short) is dropped and told about, nothing else
        bad = truth_batch_to_msg(truth[:BATCH], 'table')
        bad.positions = bad.positions[:-1]
        pub.publish(bad)
        g.wait_for(lambda: 'bad_truth_batch: 1 so far' in log.read_text(),
                   'the camera to log the bad batch', timeout=30)
        # the flight in batches of 10, about in real time; no /clock meanwhile (one could
        # overtake the first batch and find the camera without truth)
        start, sent = time.monotonic(), 0

        def flown():
            nonlocal sent
            due = min(len(truth), int((time.monotonic() - start) * 1000) + 1)
            while due - sent >= BATCH or (due == len(truth) and sent < due):
                n = min(BATCH, due - sent)
                pub.publish(truth_batch_to_msg(truth[sent:sent + n], 'table'))
                sent += n
            return sent == len(truth)
        g.wait_for(flown, 'the flight published', timeout=30)
        t_end = truth[-1].t
        g.wait_for(lambda: bool(dets) and from_time(dets[-1].header.stamp) > t_end - 0.015,
                   'the detections of the flight', timeout=30)
        # back in time, then not finite: dropped and counted
        pub.publish(truth_batch_to_msg(truth[50:60], 'table'))
        nan = truth_batch_to_msg([TruthSample(t_end + 0.001, 0, np.full(3, np.nan), V,
                                              np.zeros(3))], 'table')
        pub.publish(nan)
        clock.t = t_end

        def after():
            """World time goes on without a ball; true once its frames are detected."""
            clock.tick(0.005, t_end + 2.0)
            return bool(dets) and from_time(dets[-1].header.stamp) > t_end + 0.05
        g.wait_for(after, 'the detections past the end of the flight', timeout=30)
        g.wait_for(lambda: 'bad_truth_batch: 3 so far' in log.read_text(),
                   'the camera to count three bad batches', timeout=30)
        dets = list(dets)
        codes = g.stop()
    assert codes == {CAMERA: 0}, codes
    ref = reference_detections(first, last_clock, truth, from_time(dets[-1].header.stamp))
    assert min(ref) == k + 1                         # the first frame the camera renders
    got = {d.frame_index: d for d in dets}
    assert len(got) == len(dets) and set(got) <= set(ref)
    flight = [i for i in got if ref[i].found]
    assert len(flight) >= 15, f'{len(flight)} frames with the ball compared'
    for i, d in got.items():
        assert d.header.stamp == ref[i].header.stamp
        assert d.header.frame_id == ref[i].header.frame_id
        for name in FIELDS:
            assert getattr(d, name) == getattr(ref[i], name), (i, name)
