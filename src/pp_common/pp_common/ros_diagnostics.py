"""Every pp node's 1 Hz `diagnostics` (diagnostic_msgs/DiagnosticArray), in one home.

`run_node` attaches it to each node it runs: a timer on the steady clock (so that it ticks
once a wall second under a simulated /clock too, and on the EventsExecutor) asks the node's
`diagnostics()` (a `pp_common.diagnostics.Report`, or a list of them) and publishes their
statuses, named after the node (`/fusion`, `/cam_right: camera`), stamped with the node's
clock. A node without the method still says it is alive (level OK, no values). The
parameter `diagnostics_period` [s] sets the period (0: none published).
"""

from typing import List

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from pp_common.diagnostics import Diagnostics, PERIOD, Report, Status
from pp_common.ros_params import descriptor
from pp_common.ros_qos import RELIABLE_QOS

#: the topic of every node's diagnostics (the ROS convention: rqt_runtime_monitor reads it)
TOPIC = 'diagnostics'
PARAMETER = 'diagnostics_period'


def status_msg(status: Status) -> DiagnosticStatus:
    """The message of one plain status."""
    return DiagnosticStatus(level=bytes([status.level]), name=status.name,
                            message=status.message, hardware_id=status.hardware_id,
                            values=[KeyValue(key=k, value=v) for k, v in status.values])


def declare_period(node: Node) -> float:
    """The node's `diagnostics_period` parameter (declared here unless declared already;
    the start-up check declares it before the node's own parameters)."""
    if not node.has_parameter(PARAMETER):
        node.declare_parameter(PARAMETER, PERIOD, descriptor(
            "seconds between the node's diagnostics on /diagnostics (steady clock); "
            '0: none', float_range=(0.0, 60.0), read_only=True))
    return float(node.get_parameter(PARAMETER).value)


class NodeDiagnostics:
    """The diagnostics publisher and timer of one node."""

    def __init__(self, node: Node) -> None:
        period = declare_period(node)
        self.node = node
        self._by_id = {}
        self.pub = None
        if period <= 0.0:
            return
        self.pub = node.create_publisher(DiagnosticArray, TOPIC, RELIABLE_QOS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.timer = node.create_timer(period, self.publish, clock=self._steady)

    def _reports(self) -> List[Report]:
        make = getattr(self.node, 'diagnostics', None)
        try:
            reports = make() if callable(make) else Report()
        except Exception as exc:        # noqa: BLE001: a report's bug must not stop a node
            self.node.get_logger().error(f'diagnostics: {type(exc).__name__}: {exc}',
                                         throttle_duration_sec=60.0)
            reports = Report(error=f'diagnostics failed: {type(exc).__name__}: {exc}')
        return list(reports) if isinstance(reports, (list, tuple)) else [reports]

    def publish(self) -> None:
        """One DiagnosticArray of the node's reports now."""
        now = self._steady.now().nanoseconds * 1e-9
        name = self.node.get_fully_qualified_name()
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        for report in self._reports():
            key = report.hardware_id
            if key not in self._by_id:
                self._by_id[key] = Diagnostics(f'{name}: {key}' if key else name)
            msg.status.append(status_msg(self._by_id[key].status(now, report)))
        self.pub.publish(msg)
