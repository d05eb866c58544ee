"""Rig node: the rig's calibration in the ecosystem's standard interfaces, for RViz, Foxglove,
image_proc and tf2 listeners.

Publishes, once at start and latched (transient local, depth 1: a late subscriber gets
them):
  /tf_static (tf2_msgs/TFMessage)  each camera's optical frame in the rig's world frame
      (`table`, pp_vision.rig_tf), the robot base (`base.frame_id` at `base.pose` in the
      table frame) when the configuration names one, and the table in a world frame
      (`world.frame_id` at `world.pose`) when it names one: the tree's root is then that
      frame, else `table`.
  <camera>/camera_info (sensor_msgs/CameraInfo) for each camera of the rig when
      `camera_info` is true: its resolution, K, D (plumb_bob or rational_polynomial as the
      rig's distortion is), R and P (pp_vision.calibration.camera_info.from_camera), the optical
      frame id, stamped with the node's clock at start. A camera driver that publishes its own
      (the simulated cameras do) makes this false.

The poses are 7 numbers `x y z qx qy qz qw` [m] (the pose of the child frame in its
parent). The transforms are sent again every `republish_period` seconds (0: only at
start), stamped anew, for tools that joined a graph whose latched samples they missed.
"""

from rclpy.node import Node
from sensor_msgs.msg import CameraInfo
from tf2_msgs.msg import TFMessage

from pp_common.config import find_config_file
from pp_common.diagnostics import Report
from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import descriptor
from pp_common.ros_qos import LATCHED_QOS
from pp_common.tf_msgs import pose_transform, tf_message
from pp_vision.adapters import camera_info_to_msg
from pp_vision.calibration.camera_info import (CAMERA_INFO_TOPIC, camera_info_topics,
                                               from_camera)
from pp_vision.rig import load_rig
from pp_vision.rig_tf import rig_transforms

#: the pose parameters' default: the identity (a frame at its parent's origin)
IDENTITY_POSE = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]


class RigNode(Node):
    """The rig's transforms and camera infos, latched."""

    def __init__(self):
        super().__init__('rig')
        with start_up_checks(self):
            self._start()

    def _start(self):
        ro = dict(read_only=True)
        self.declare_parameter('rig', 'rigs/paper000.yaml', descriptor(
            'camera rig YAML with the calibration (relative to config/)', **ro))
        self.declare_parameter('rig_scale', 1.0, descriptor(
            "image scale of the cameras' images relative to the rig calibration (the "
            'camera infos are scaled; the poses are not)', float_range=(0.05, 4.0), **ro))
        self.declare_parameter('camera_info', True, descriptor(
            "publish each camera's CameraInfo on <camera>/camera_info (false when the "
            'camera drivers publish their own)', **ro))
        self.declare_parameter('camera_info_topic', CAMERA_INFO_TOPIC, descriptor(
            'the CameraInfo topic of a camera ({camera}: its name in the rig)', **ro))
        self.declare_parameter('base.frame_id', '', descriptor(
            "the robot base's frame ('' = none in the tree)", **ro))
        self.declare_parameter('base.pose', IDENTITY_POSE, descriptor(
            'the robot base in the table frame: x y z [m] qx qy qz qw', **ro))
        self.declare_parameter('world.frame_id', '', descriptor(
            "a world frame above the table ('' = the table is the root)", **ro))
        self.declare_parameter('world.pose', IDENTITY_POSE, descriptor(
            'the table frame in the world frame: x y z [m] qx qy qz qw', **ro))
        self.declare_parameter('republish_period', 0.0, descriptor(
            'seconds between repeated /tf_static and camera infos (0: at start only)',
            float_range=(0.0, 3600.0), **ro))
        g = self.get_parameter
        rig = load_rig(find_config_file(g('rig').value))
        scale = g('rig_scale').value
        self.rig = rig.scaled(scale) if scale != 1.0 else rig
        transforms = rig_transforms(rig)
        base = g('base.frame_id').value
        if base:
            transforms.append(self._pose('base', rig.frame_id, base))
        world = g('world.frame_id').value
        if world:
            transforms.insert(0, self._pose('world', world, rig.frame_id))
        self.transforms = transforms
        self.tf_pub = self.create_publisher(TFMessage, '/tf_static', LATCHED_QOS)
        self.info_pubs = {}
        if g('camera_info').value:
            for name, topic in camera_info_topics(g('camera_info_topic').value,
                                                  self.rig.names).items():
                self.info_pubs[name] = self.create_publisher(CameraInfo, topic, LATCHED_QOS)
        self.sent = 0
        self.publish()
        period = g('republish_period').value
        if period > 0.0:
            self.create_timer(period, self.publish)
        cams = ', '.join(f'{t.child} in {t.parent}' for t in transforms)
        infos = (f'; camera infos on {", ".join(p.topic_name for p in self.info_pubs.values())}'
                 if self.info_pubs else '')
        self.get_logger().info(f'/tf_static: {cams}{infos}')

    def _pose(self, what: str, parent: str, child: str):
        try:
            return pose_transform(parent, child, self.get_parameter(f'{what}.pose').value)
        except ValueError as exc:
            raise ValueError(f'parameter {what}.pose: {exc}') from exc

    def publish(self) -> None:
        """The transforms and camera infos, stamped now."""
        stamp = self.get_clock().now().to_msg()
        self.tf_pub.publish(tf_message(self.transforms, stamp))
        for name, pub in self.info_pubs.items():
            cam = self.rig[name]
            pub.publish(camera_info_to_msg(from_camera(cam), stamp, cam.frame_id))
        self.sent += 1

    def diagnostics(self) -> Report:
        """The node's 1 Hz diagnostics (pp_common.ros_diagnostics)."""
        return Report(counts={'sent': self.sent},
                      values={'frames': ' '.join(t.child for t in self.transforms),
                              'camera_infos': len(self.info_pubs)})


def main(args=None):
    run_node(RigNode, args)


if __name__ == '__main__':
    main()
