"""`pp viz serve` (pp_viz.serve_node) in its own process: the graph's topics over DDS out to a
Foxglove WebSocket client as `cdr` channels with `ros2msg` schemas."""

import json
import os
import signal
import socket
import struct
import subprocess
import sys
import time

from rclpy.serialization import deserialize_message
from visualization_msgs.msg import Marker, MarkerArray
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from pp_bringup.graph_harness import GraphHarness
from pp_bringup.processes import NodeSpec
from pp_common.ros_qos import LATCHED_QOS
from pp_msgs.msg import BallState

#: the WebSocket subprotocol foxglove-sdk's server speaks
SUBPROTOCOL = 'foxglove.sdk.v1'
#: the opcode of a binary message-data frame (then subscription id u32, log time u64)
MESSAGE_DATA = 1
SEPARATOR = '=' * 80
#: the status message of a subscription to a channel the server does not know
UNKNOWN_CHANNEL = 'Unknown channel ID: '


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class Client:
    """A Foxglove WebSocket client of the test: JSON ops and binary message frames."""

    def __init__(self, url: str, step):
        self.step = step                  # spins the graph while waiting
        self.channels = {}
        self.server_info = None
        self.data = {}
        self.requested = {}               # channel id -> subscription id
        self.ws = connect(url, subprotocols=[SUBPROTOCOL], open_timeout=5, legacy=True)

    def pump(self, timeout: float = 0.05) -> None:
        """Read what came within `timeout`."""
        try:
            frame = self.ws.recv(timeout=timeout)
        except TimeoutError:
            return
        if isinstance(frame, bytes):
            assert frame[0] == MESSAGE_DATA, frame[:1]
            sub_id, log_time = struct.unpack_from('<IQ', frame, 1)
            self.data.setdefault(sub_id, []).append((log_time, frame[13:]))
            return
        op = json.loads(frame)
        if op['op'] == 'serverInfo':
            self.server_info = op
        elif op['op'] == 'advertise':
            self.channels.update({c['topic']: c for c in op['channels']})
        elif op['op'] == 'status' and op['message'].startswith(UNKNOWN_CHANNEL):
            # foxglove-sdk 0.30.3 may refuse a subscription sent within moments of the
            # channel's advertisement (measured): ask again, as a client would
            channel_id = int(op['message'][len(UNKNOWN_CHANNEL):])
            self._send({self.requested[channel_id]: channel_id})

    def wait(self, condition, what: str, timeout: float = 20.0):
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, f'timed out waiting for {what}'
            self.step()
            self.pump()

    def subscribe(self, subscriptions) -> None:
        """Subscribe to topics: {subscription id: topic}."""
        ids = {sub_id: self.channels[topic]['id'] for sub_id, topic in subscriptions.items()}
        self.requested.update({channel_id: sub_id for sub_id, channel_id in ids.items()})
        self._send(ids)

    def _send(self, ids) -> None:
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': sub_id, 'channelId': channel_id} for sub_id, channel_id in ids.items()]}))

    def close(self) -> None:
        self.ws.close()


def connect_when_up(url: str, step, timeout: float = 30.0) -> Client:
    """A client of the server at `url`, once its process accepts connections."""
    deadline = time.monotonic() + timeout
    while True:
        step()
        try:
            return Client(url, step)
        except (OSError, ConnectionClosed):
            assert time.monotonic() < deadline, f'no server at {url} after {timeout:.0f} s'


def markers() -> MarkerArray:
    m = Marker(ns='table', id=0, type=Marker.CUBE, action=Marker.ADD)
    m.header.frame_id = 'table'
    m.scale.x, m.scale.y, m.scale.z = 2.74, 1.525, 0.03
    return MarkerArray(markers=[m])


def state(k: int) -> BallState:
    msg = BallState(trajectory_id=9000 + k)
    msg.header.frame_id = 'table'
    msg.position.x, msg.position.y, msg.position.z = 1.0 + k, -0.25, 0.3
    msg.cameras = ['cam_right', 'cam_left']
    return msg


def test_serve_advertises_the_graph_and_forwards_cdr(tmp_path):
    port = free_port()
    with GraphHarness(tmp_path) as g:
        latched = g.publisher(MarkerArray, 'viz/markers', qos=LATCHED_QOS)
        published_markers = markers()
        latched.publish(published_markers)
        states = g.publisher(BallState, 'ball/state')
        g.start(NodeSpec('viz_serve', 'pp_viz.serve_node',
                         parameters={'port': port, 'discovery_period': 0.1}))
        client = connect_when_up(f'ws://127.0.0.1:{port}', g.spin_once)
        client.wait(lambda: client.server_info is not None, 'serverInfo')
        client.wait(lambda: {'/ball/state', '/viz/markers'} <= set(client.channels),
                    'the graph topics advertised')
        ball = client.channels['/ball/state']
        assert (ball['encoding'], ball['schemaName'], ball['schemaEncoding']) == \
            ('cdr', 'pp_msgs/msg/BallState', 'ros2msg')
        schema = ball['schema']
        assert schema.startswith('std_msgs/Header header\n')
        for dep in ('std_msgs/Header', 'builtin_interfaces/Time', 'geometry_msgs/Point',
                    'geometry_msgs/Vector3'):
            assert f'{SEPARATOR}\nMSG: {dep}\n' in schema, dep
        assert client.channels['/viz/markers']['schemaName'] == \
            'visualization_msgs/msg/MarkerArray'
        assert '/rosout' not in client.channels

        client.subscribe({1: '/ball/state', 2: '/viz/markers'})
        # the latched array, published before the server existed, comes on subscribing
        client.wait(lambda: client.data.get(2), 'the latched MarkerArray')
        got = deserialize_message(client.data[2][0][1], MarkerArray)
        assert got == published_markers

        # the ball states: the server subscribes over DDS on the client's request, so
        # publish until one comes through
        sent = {}
        for k in range(60):
            sent[9000 + k] = state(k)
            states.publish(sent[9000 + k])
            try:
                client.wait(lambda: client.data.get(1), 'a BallState', timeout=0.5)
                break
            except AssertionError:
                continue
        log_time, data = client.data[1][0]
        got = deserialize_message(data, BallState)      # the CDR bytes as published
        assert got == sent[got.trajectory_id]
        assert abs(log_time * 1e-9 - time.time()) < 60.0          # the receive time

        # a second client gets the latched array too (subscribed anew for it)
        second = Client(f'ws://127.0.0.1:{port}', g.spin_once)
        second.wait(lambda: '/viz/markers' in second.channels, 'advertise (second client)')
        second.subscribe({5: '/viz/markers'})
        second.wait(lambda: second.data.get(5), 'the latched MarkerArray (second client)')
        assert deserialize_message(second.data[5][0][1], MarkerArray) == published_markers
        second.close()
        client.close()
        assert g.stop() == {'viz_serve': 0}


def pp(*args, **kw):
    return subprocess.Popen([sys.executable, '-m', 'pp_bringup.cli', 'viz', 'serve', *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ), **kw)


def test_pp_viz_serve_ends_on_ctrl_c_with_exit_0(tmp_path):
    port = free_port()
    proc = pp('--port', str(port))
    try:
        client = connect_when_up(f'ws://127.0.0.1:{port}', lambda: time.sleep(0.05))
        client.wait(lambda: client.server_info is not None, 'serverInfo')
        client.close()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert f'ws://127.0.0.1:{port}' in err + out
    assert 'Traceback' not in err


def test_pp_viz_serve_refuses_a_remote_host_and_a_bad_port():
    for args, word in ((['--host', '192.0.2.1'], '--allow-remote'),
                       (['--port', '70000'], '0-65535')):
        proc = pp(*args)
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 2, (args, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith('pp: error: --'), err
        assert word in lines[0]


def test_pp_viz_serve_help_names_the_defaults():
    from pp_viz.serve import DEFAULT_HOST, DEFAULT_PORT
    out = subprocess.run([sys.executable, '-m', 'pp_bringup.cli', 'viz', 'serve', '--help'],
                         capture_output=True, text=True, timeout=30, check=True).stdout
    text = ' '.join(out.split())
    assert f'default {DEFAULT_HOST}' in text and f'default {DEFAULT_PORT}' in text
