"""The QoS profiles of the pp graph, named once (shared/STYLE.md: sensor streams best
effort, commands and strike goals reliable, latched configuration transient-local)."""

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

from pp_common.ros_params import descriptor

#: Reliable, keep last 10: referee results, strike goals, commands.
RELIABLE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST)
#: Reliable, keep last 100: per-sample streams that must not lose a sample under bursts
#: (ball states, predictions): a predictor needs every state of a flight.
STREAM_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        history=HistoryPolicy.KEEP_LAST)
#: Latched configuration: a late subscriber still gets the last message.
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         history=HistoryPolicy.KEEP_LAST)
#: High-rate sensor data (images, detections): best effort, keep last 5.
SENSOR_QOS = qos_profile_sensor_data


def reliable(depth: int) -> QoSProfile:
    """Reliable, keep last `depth` (a subscriber that must absorb a burst)."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)


def best_effort(depth: int) -> QoSProfile:
    """Best effort, keep last `depth`."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT,
                      history=HistoryPolicy.KEEP_LAST)


#: the node parameter that chooses how a node subscribes to a CameraInfo topic
CAMERA_INFO_LATCHED = 'camera_info_latched'


def declare_camera_info_latched(node) -> None:
    """Declare `camera_info_latched` (read-only, default true) on `node`."""
    node.declare_parameter(CAMERA_INFO_LATCHED, True, descriptor(
        'CameraInfo subscription: true transient local, reliable (a latched '
        'publisher); false best effort, volatile (one with every image)', read_only=True))


def camera_info_qos(node) -> QoSProfile:
    """The QoS of a CameraInfo subscription as `camera_info_latched` chooses it: LATCHED_QOS
    (pp's rig node, the simulated cameras) or best effort, keep last 5 (a driver that
    publishes one with every image)."""
    return LATCHED_QOS if node.get_parameter(CAMERA_INFO_LATCHED).value else best_effort(5)
