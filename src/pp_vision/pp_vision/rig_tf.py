"""The rig's frames as transforms of the tree (no rclpy): each camera's optical frame in the
rig's world frame (`table`), from the same calibration the fusion node triangulates with.

An optical frame is REP 103's camera optical convention (z forward along the optical axis,
x right, y down in the image); its pose in `table` is the camera's centre and the rotation
`R_table_from_cam` of `pp_vision.camera.CameraModel`, so a point p in the optical frame is
`R p + centre` in the table frame.
"""

from typing import List

from pp_common.tf_msgs import Transform
from pp_vision.camera import rotation_to_quaternion
from pp_vision.rig import Rig


def camera_transform(rig: Rig, name: str) -> Transform:
    """The pose of camera ``name``'s optical frame in the rig's world frame."""
    cam = rig[name]
    return Transform(rig.frame_id, cam.frame_id, tuple(cam.center),
                     tuple(rotation_to_quaternion(cam.R_table_from_cam)))


def rig_transforms(rig: Rig) -> List[Transform]:
    """Every camera's optical frame in the rig's world frame, in file order."""
    return [camera_transform(rig, name) for name in rig.names]
