"""Conversions between pp_vision's core types and ROS messages (no rclpy needed), and the
names under which the detector's configuration appears as ROS parameters."""

import math
from typing import Optional

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import Image

from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallDetection, BallState
from pp_vision.detector import Detection
from pp_vision.detector_core import RawFrame
from pp_vision.images import ENCODINGS, from_bgr, to_bgr

#: The detector's settings are the ROS parameters `detector.<field>`, one for each field of
#: pp_vision.detector_config.DetectorConfig (the detector node and pp_sim's camera node).
DETECTOR_PARAM_PREFIX = 'detector.'


def detection_to_msg(det: Detection, stamp: Time, frame_id: str, frame_index: int,
                     processing_time: float) -> BallDetection:
    """A detector result as a BallDetection (found or not) for one frame."""
    msg = BallDetection()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.frame_index = int(frame_index)
    msg.found = bool(det.found)
    if det.found:
        msg.u, msg.v = float(det.u), float(det.v)
        msg.radius = float(det.radius)
        msg.score = float(det.score)
    msg.tracked = bool(det.tracked)
    msg.processing_time = float(processing_time)
    return msg


def detection_from_msg(msg: BallDetection):
    """(frame_id, stamp [s], found, u, v); ValueError names a malformed field."""
    if not msg.header.frame_id:
        raise ValueError('header.frame_id is empty: the camera cannot be identified')
    if msg.found and not (math.isfinite(msg.u) and math.isfinite(msg.v)):
        raise ValueError(f'u, v not finite ({msg.u}, {msg.v})')
    return msg.header.frame_id, from_time(msg.header.stamp), bool(msg.found), msg.u, msg.v


def state_to_msg(state, frame_id: str, stamp: Optional[Time] = None) -> BallState:
    """A fused state (pp_vision.fusion.FusedState) as a BallState; ``stamp``: the exact
    stamp of its detections (a double keeps a wall-clock stamp only to 0.24 us), else the
    state's own."""
    msg = BallState()
    msg.header.stamp = (Time(sec=stamp.sec, nanosec=stamp.nanosec) if stamp is not None
                        else to_time(state.stamp))
    msg.header.frame_id = frame_id
    msg.trajectory_id = int(state.trajectory_id)
    p = state.position
    msg.position.x, msg.position.y, msg.position.z = float(p[0]), float(p[1]), float(p[2])
    if state.velocity is not None:
        v = state.velocity
        msg.velocity.x, msg.velocity.y, msg.velocity.z = float(v[0]), float(v[1]), float(v[2])
        msg.velocity_valid = True
    msg.position_covariance = [float(x) for x in np.asarray(state.covariance).reshape(9)]
    msg.cameras = list(state.cameras)
    msg.reprojection_error_valid = True
    msg.reprojection_error = float(state.reprojection_error)
    return msg


def bgr_to_image_msg(image: np.ndarray, stamp: Time, frame_id: str,
                     encoding: str = 'bgr8') -> Image:
    """A sensor_msgs/Image of the BGR image `image` (HxWx3 uint8) in `encoding`.

    `encoding`: bgr8, rgb8, mono8 or a Bayer mosaic (pp_vision.images.from_bgr: what a
    camera of that kind would send); rows unpadded (step = width x channels).
    """
    data = from_bgr(image, encoding)
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(data.shape[0]), int(data.shape[1])
    msg.encoding = encoding
    msg.step = msg.width * ENCODINGS[encoding]
    msg.data = data.tobytes()
    return msg


def image_from_msg(msg: Image) -> np.ndarray:
    """The pixels of a sensor_msgs/Image as BGR (HxWx3) or mono8 (HxW) uint8.

    Decodes bgr8, rgb8, mono8 and the 8-bit Bayer mosaics (pp_vision.images.to_bgr);
    ValueError names the malformed field (unsupported encoding, data not step x height).
    """
    return to_bgr(msg.data, msg.width, msg.height, msg.encoding, msg.step)


def raw_frame_from_msg(msg: Image) -> RawFrame:
    """The fields of a sensor_msgs/Image as the detector core's RawFrame (not decoded: the
    core checks the size first)."""
    return RawFrame(frame_id=msg.header.frame_id, width=msg.width, height=msg.height,
                    encoding=msg.encoding, step=msg.step, data=msg.data)
