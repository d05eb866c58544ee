"""Tests of the message adapters, built without rclpy.init."""

import numpy as np
from builtin_interfaces.msg import Time

from pp_vision.adapters import (bgr_to_image_msg, DETECTOR_PARAM_PREFIX, detection_from_msg,
                                detection_to_msg)
from pp_vision.detector import Detection
from pp_vision.images import to_bgr


def test_bgr_image_message_round_trip():
    img = np.random.default_rng(0).integers(0, 256, (6, 7, 3), dtype=np.uint8)
    msg = bgr_to_image_msg(img, Time(sec=3, nanosec=5), 'cam_optical')
    assert (msg.height, msg.width, msg.encoding, msg.step) == (6, 7, 'bgr8', 21)
    assert msg.header.frame_id == 'cam_optical' and msg.header.stamp.sec == 3
    np.testing.assert_array_equal(
        to_bgr(msg.data, msg.width, msg.height, msg.encoding, msg.step), img)


def test_detection_message_round_trip():
    det = Detection(found=True, u=10.5, v=20.25, radius=4.0, score=0.9, tracked=True)
    msg = detection_to_msg(det, Time(sec=1, nanosec=500_000_000), 'cam', 7, 0.002)
    assert msg.frame_index == 7 and msg.tracked and msg.score == 0.9
    assert detection_from_msg(msg) == ('cam', 1.5, True, 10.5, 20.25)
    empty = detection_to_msg(Detection(), Time(), 'cam', 8, 0.001)
    assert not empty.found and empty.u == 0.0


def test_parameter_prefix():
    assert DETECTOR_PARAM_PREFIX == 'detector.'


def test_a_state_keeps_its_detections_stamp_to_the_nanosecond():
    """A wall-clock stamp as a double keeps only 0.24 us: the state goes out with the
    detections' own Time when the node gives it."""
    from pp_common.stamps import from_time
    from pp_vision.adapters import state_to_msg
    from pp_vision.fusion import FusedState
    stamp = Time(sec=1_798_157_000, nanosec=123_456_789)
    state = FusedState(from_time(stamp), 3, np.zeros(3), np.eye(3) * 1e-6, None,
                       ('cam_left', 'cam_right'), 0.1)
    exact = state_to_msg(state, 'table', stamp)
    assert (exact.header.stamp.sec, exact.header.stamp.nanosec) == (1_798_157_000, 123_456_789)
    assert exact.header.stamp is not stamp           # a copy, not the detection's own
    rounded = state_to_msg(state, 'table')
    assert rounded.header.stamp.sec == 1_798_157_000
    assert abs(rounded.header.stamp.nanosec - 123_456_789) < 1000
