"""Graph test harness: real node processes plus a probe node in the test process.

    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('relay', 'pp_bringup.relay_node', parameters={...}))
        sub = g.subscribe(BallState, 'out')
        pub = g.publisher(BallState, 'in')
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'relay subscribed')
        ...

Every wait spins the probe node until its condition holds or a steady-clock deadline
passes, and fails at once, with the node's last output, when a node process dies.
"""

import subprocess
import time
from pathlib import Path
from typing import Callable, Dict, Iterator, List, Optional, Tuple

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock

from pp_bringup.processes import NodeSpec, ProcessGroup
from pp_common.domains import ensure_private_domain
from pp_common.ros_qos import RELIABLE_QOS
from pp_common.stamps import to_time
from pp_msgs.msg import BallState


def position_states(trajectory_id: int, stamps, positions,
                    frame_id: str = 'table') -> Iterator[BallState]:
    """BallState messages of a track that gives positions only (no velocity, no
    covariance), as a ball state stream fed to a predictor: one per (stamp [s], position
    [m]) pair."""
    for t, p in zip(stamps, positions):
        msg = BallState(trajectory_id=int(trajectory_id))
        msg.header.stamp = to_time(float(t))
        msg.header.frame_id = frame_id
        msg.position.x, msg.position.y, msg.position.z = map(float, p)
        yield msg


class WorldClock:
    """The probe playing the world's /clock: each :meth:`tick` publishes world time a step
    further, never past a limit (a test waits on the graph while the clock ticks)."""

    def __init__(self, publisher, t: float):
        self.publisher = publisher
        self.t = float(t)

    def tick(self, step: float, limit: float) -> None:
        """Publish world time `step` [s] further, at most `limit` [s]."""
        self.t = min(self.t + step, limit)
        self.publisher.publish(Clock(clock=to_time(self.t)))


class GraphTimeout(AssertionError):
    """A condition the graph test waited for did not happen in time."""


class GraphHarness:
    """Node processes of one test and a probe node to talk to them."""

    def __init__(self, log_dir: Path, probe_name: str = 'probe'):
        self.domain_id = ensure_private_domain()
        self.group = ProcessGroup(Path(log_dir))
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.node = rclpy.create_node(probe_name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: Dict[str, List[object]] = {}
        self.exit_codes: Optional[Dict[str, int]] = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def start(self, spec: NodeSpec):
        """Start a node process."""
        return self.group.start(spec)

    def subscribe(self, msg_type, topic: str, qos=RELIABLE_QOS, raw: bool = False):
        """Subscribe the probe to `topic`; messages collect in `self.received[topic]`."""
        box = self.received.setdefault(topic, [])
        return self.node.create_subscription(msg_type, topic, box.append, qos, raw=raw)

    def publisher(self, msg_type, topic: str, qos=RELIABLE_QOS):
        """A publisher of the probe node."""
        return self.node.create_publisher(msg_type, topic, qos)

    def spin_once(self, timeout: float = 0.02):
        """Process pending callbacks of the probe; fail if a node died."""
        self.group.check()
        self.executor.spin_once(timeout_sec=timeout)

    def wait_for(self, condition: Callable[[], bool], what: str, timeout: float = 20.0):
        """Spin until `condition()` is true; raise GraphTimeout naming `what` otherwise."""
        deadline = time.monotonic() + timeout
        while True:
            self.group.check()
            if condition():
                return
            if time.monotonic() > deadline:
                raise GraphTimeout(f'timed out after {timeout:.0f} s waiting for {what}; '
                                   f'nodes running: {self.group.running()}')
            self.executor.spin_once(timeout_sec=0.02)

    def warm_up(self, publish: Callable[[int], None], replied: Callable[[], bool], what: str,
                tries: int = 30, timeout: float = 1.0, drain: float = 0.5) -> None:
        """Discovery matches each direction on its own: call ``publish(k)`` (k = 0, 1, ...,
        throwaway traffic) until ``replied()`` holds within ``timeout`` of a try, then spin
        ``drain`` seconds so that late replies arrive before the caller clears them.
        AssertionError naming ``what`` if no try got a reply."""
        for k in range(tries):
            publish(k)
            try:
                self.wait_for(replied, what, timeout=timeout)
                break
            except GraphTimeout:
                continue
        else:
            raise AssertionError(f'no {what} came back in {tries} tries of {timeout:g} s')
        end = time.monotonic() + drain
        self.wait_for(lambda: time.monotonic() > end, f'{what}s to drain')

    def wait_for_messages(self, topic: str, n: int, timeout: float = 20.0) -> List[object]:
        """Wait until `n` messages arrived on a subscribed topic; return them."""
        box = self.received[topic]
        self.wait_for(lambda: len(box) >= n, f'{n} messages on {topic} (got {len(box)})',
                      timeout)
        return box

    def wait_for_publishers(self, topic: str, n: int = 1, timeout: float = 20.0):
        """Wait until `topic` has `n` publishers in the graph."""
        self.wait_for(lambda: self.node.count_publishers(topic) >= n,
                      f'{n} publisher(s) on {topic}', timeout)

    def wait_for_subscribers(self, topic: str, n: int = 1, timeout: float = 20.0):
        """Wait until `topic` has `n` subscribers in the graph."""
        self.wait_for(lambda: self.node.count_subscribers(topic) >= n,
                      f'{n} subscriber(s) on {topic}', timeout)

    def run(self, cmd: List[str], what: str, timeout: float = 60.0) -> Tuple[int, str]:
        """Run `cmd` (a `pp bag play`, say) in its own process to its end, spinning the
        probe meanwhile (its subscriptions take what the command publishes); its exit code
        and its output (stdout and stderr). A command still running after `timeout` is
        killed and GraphTimeout raised."""
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)
        try:
            self.wait_for(lambda: proc.poll() is not None, f'{what} to end', timeout)
        finally:
            if proc.poll() is None:
                proc.kill()
            out = proc.stdout.read()
            proc.stdout.close()
        return proc.wait(), out

    def stop(self, timeout: float = 10.0) -> Dict[str, int]:
        """Stop the node processes (SIGINT); returns their exit codes."""
        if self.exit_codes is None:
            self.exit_codes = self.group.stop(timeout)
        return self.exit_codes

    def close(self):
        """Stop the nodes and shut the probe down."""
        self.stop()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
