"""Conversions between pp_vision's core types and ROS messages (no rclpy needed), and the
names under which the detector's configuration appears as ROS parameters."""

import math
from typing import Optional

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import CameraInfo, Image

from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallDetection, BallState
from pp_vision.calibration.camera_info import camera_info_from_dict, CameraInfoData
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


def camera_info_to_msg(info: CameraInfoData, stamp: Time, frame_id: str) -> CameraInfo:
    """``info`` as a sensor_msgs/CameraInfo of the camera's optical frame ``frame_id``
    (binning 0, the full image as the region of interest: the camera's own image)."""
    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.width, msg.height = int(info.width), int(info.height)
    msg.distortion_model = info.distortion_model
    msg.d = [float(v) for v in info.d]
    msg.k = [float(v) for v in info.k]
    msg.r = [float(v) for v in info.r]
    msg.p = [float(v) for v in info.p]
    return msg


def camera_info_from_msg(msg: CameraInfo, camera_name: str = '') -> CameraInfoData:
    """The plain camera info of a CameraInfo; ValueError names the bad field (checked as
    a calibration file is: pp_vision.calibration.camera_info). Binning and a region of interest are
    refused: the detections are in the full image's pixels."""
    if msg.binning_x > 1 or msg.binning_y > 1:
        raise ValueError(f'binning: {msg.binning_x}x{msg.binning_y} is not supported '
                         '(the detections are in full-resolution pixels)')
    roi = msg.roi
    if roi.width or roi.height or roi.x_offset or roi.y_offset:
        raise ValueError('roi: a region of interest is not supported (the detections are '
                         'in full-image pixels)')
    data = {'image_width': int(msg.width), 'image_height': int(msg.height),
            'camera_name': camera_name or msg.header.frame_id,
            'distortion_model': msg.distortion_model,
            'camera_matrix': {'rows': 3, 'cols': 3, 'data': [float(v) for v in msg.k]},
            'distortion_coefficients': {'rows': 1, 'cols': len(msg.d),
                                        'data': [float(v) for v in msg.d]},
            'rectification_matrix': {'rows': 3, 'cols': 3,
                                     'data': [float(v) for v in msg.r]},
            'projection_matrix': {'rows': 3, 'cols': 4, 'data': [float(v) for v in msg.p]}}
    return camera_info_from_dict(data, where='camera_info')
