"""`pp launch` in real processes: clean shutdown on SIGTERM, escalation to SIGKILL,
respawn of a crashed node, and the demo graph beside an outside process (a stand-in robot
driver) that receives the planner's PoseStamped goals on the same ROS domain."""

import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from pp_common.domains import ensure_private_domain
from pp_common.config import config_path


def launch(tmp_path, *args, log='out.txt'):
    """Start `pp launch ARGS` (its module) in a private domain; output to a file."""
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)
    ensure_private_domain(env)
    env['PYTHONPATH'] = os.pathsep.join([str(tmp_path), env.get('PYTHONPATH', '')])
    out = open(tmp_path / log, 'wb')
    proc = subprocess.Popen([sys.executable, '-m', 'pp_bringup.commands.launch', *map(str, args),
                             '--log-dir', str(tmp_path / 'logs')],
                            stdout=out, stderr=subprocess.STDOUT, env=env)
    out.close()
    return proc, env


def wait_output(tmp_path, pattern, proc, timeout=30.0, log='out.txt'):
    """Wait until the launcher's output matches `pattern` (a regex); the match."""
    deadline = time.monotonic() + timeout
    while True:
        text = (tmp_path / log).read_text(errors='replace')
        m = re.search(pattern, text, re.M)
        if m:
            return m
        assert proc.poll() is None or time.monotonic() < deadline, text
        assert time.monotonic() < deadline, f'no {pattern!r} in:\n{text}'
        time.sleep(0.05)


def pids(text):
    return [int(p) for p in re.findall(r'started \S+ \(\S+, pid (\d+)\)', text)]


def gone(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return Path(f'/proc/{pid}/stat').read_text().split()[2] == 'Z'


def graph(tmp_path, text):
    path = tmp_path / 'graph.yaml'
    path.write_text(textwrap.dedent(text))
    return path


def test_sigterm_stops_every_node_cleanly_within_the_bound(tmp_path):
    path = graph(tmp_path, '''
        nodes:
          - {name: relay_a, module: pp_bringup.relay_node}
          - {name: relay_b, module: pp_bringup.relay_node, namespace: side,
             remappings: {in: /relay_a/out}}
        ''')
    proc, _ = launch(tmp_path, path, '--stop-timeout', 3)
    wait_output(tmp_path, r'\[relay_b\] .*relaying .*/relay_a/out', proc)
    wait_output(tmp_path, r'\[relay_a\] .*relaying', proc)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(20) == 0
    text = (tmp_path / 'out.txt').read_text()
    # "(on SIGINT)": each node ended within the first stop step (--stop-timeout 3 s); a node
    # still alive after it would have been sent SIGTERM and say so (no wall-clock bound)
    assert re.search(r'relay_a: exit code 0 \(on SIGINT\)', text), text
    assert re.search(r'relay_b: exit code 0 \(on SIGINT\)', text), text
    assert 'stopping (SIGTERM)' in text and 'clean' in text
    assert len(pids(text)) == 2 and all(gone(p) for p in pids(text))
    # full logs per node in the run's folder
    assert 'relaying' in (tmp_path / 'logs' / 'relay_b.log').read_text()
    assert 'stopping (SIGTERM)' in (tmp_path / 'logs' / 'launch.log').read_text()


def test_a_node_with_a_warm_standby_is_respawned_from_it(tmp_path):
    path = graph(tmp_path, '''
        nodes:
          - {name: relay_a, module: pp_bringup.relay_node, respawn: true, respawn_delay: 0,
             standby: true}
        ''')
    proc, _ = launch(tmp_path, path, '--duration', 90)
    spare = int(wait_output(tmp_path, r'relay_a: standby started \(pid (\d+)\)', proc)[1])
    wait_output(tmp_path, r'^\[relay_a\] standby: pp_bringup.relay_node imported in', proc)
    wait_output(tmp_path, r'\[relay_a\] .*relaying', proc)
    first = pids((tmp_path / 'out.txt').read_text())[0]
    os.kill(first, signal.SIGKILL)
    wait_output(tmp_path, rf'relay_a: restarted \(respawn 1 of 3, warm standby, pid {spare}\)',
                proc)
    wait_output(tmp_path, r'(?s)warm standby.*\[relay_a\] .*relaying', proc)   # running again
    # a new spare for the next crash, a while after the respawn
    again = int(wait_output(tmp_path, r'(?s)warm standby.*relay_a: standby started \(pid (\d+)\)',
                            proc)[1])
    assert again != spare
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(20) == 0
    text = (tmp_path / 'out.txt').read_text()
    assert 'relay_a: exit code 0 (on SIGINT)' in text and 'Traceback' not in text, text
    assert all(gone(p) for p in (first, spare, again))


STANDIN = '''
import os, signal, sys, time
mode = sys.argv[1]
if mode == 'deaf':
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
marker = os.path.join(os.path.dirname(__file__), 'crashed_once')
if mode == 'crash_once' and not os.path.exists(marker):
    open(marker, 'w').close()
    print('reading the calibration... bad calibration file, giving up', flush=True)
    sys.exit(3)
if mode == 'crash_always':
    print('no camera found', flush=True)
    sys.exit(4)
print('running', mode, flush=True)
try:
    while True:
        time.sleep(0.01)
except KeyboardInterrupt:
    pass
'''


def standin_graph(tmp_path, nodes):
    (tmp_path / 'standin_mod.py').write_text(STANDIN)
    return graph(tmp_path, 'nodes:\n' + ''.join(
        f'  - {{name: {name}, module: standin_mod, args: [{mode}]{extra}}}\n'
        for name, mode, extra in nodes))


def test_a_node_that_ignores_sigint_is_killed_and_the_run_is_not_clean(tmp_path):
    path = standin_graph(tmp_path, [('good', 'polite', ''), ('deaf', 'deaf', '')])
    proc, _ = launch(tmp_path, path, '--no-check', '--stop-timeout', 0.5, '--duration', 30)
    wait_output(tmp_path, r'\[deaf\] running', proc)
    wait_output(tmp_path, r'\[good\] running', proc)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)                 # Ctrl-C
    assert proc.wait(20) == 1
    text = (tmp_path / 'out.txt').read_text()
    assert time.monotonic() - t0 < 0.5 + 3 + 2, text
    assert 'good: exit code 0 (on SIGINT)' in text
    assert 'deaf: exit code -9 (on SIGKILL)' in text
    assert 'NOT clean' in text and all(gone(p) for p in pids(text))


def test_a_crashed_node_is_respawned_and_its_crash_reported(tmp_path):
    path = standin_graph(tmp_path, [
        ('flaky', 'crash_once', ', respawn: true, respawn_delay: 0.2, max_respawns: 2'),
        ('nocam', 'crash_always', ', respawn: true, respawn_delay: 0.1, max_respawns: 1, '
                                  'required: false'),
    ])
    proc, _ = launch(tmp_path, path, '--no-check', '--duration', 30)
    wait_output(tmp_path, r'\[flaky\] running crash_once', proc)
    wait_output(tmp_path, r'nocam: crashed .*gave up after 1 respawns; not required', proc)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(20) == 0                        # nocam is not required
    text = (tmp_path / 'out.txt').read_text()
    assert re.search(r'flaky: crashed with exit code 3; respawning in 0.2 s; its last output',
                     text), text
    assert '  | reading the calibration... bad calibration file, giving up' in text
    assert 'flaky: restarted (respawn 1 of 2' in text
    assert 'flaky: exit code 0 (on SIGINT)' in text
    assert text.count('[nocam] no camera found') == 2          # the start and 1 respawn
    # the log keeps every run of the node
    log = (tmp_path / 'logs' / 'flaky.log').read_text()
    assert 'giving up' in log and 'running crash_once' in log


def test_a_required_node_that_stays_down_stops_the_graph(tmp_path):
    path = standin_graph(tmp_path, [
        ('other', 'polite', ''),
        ('nocam', 'crash_always', ', respawn: true, respawn_delay: 0.1, max_respawns: 1'),
    ])
    proc, _ = launch(tmp_path, path, '--no-check', '--duration', 30)
    assert proc.wait(30) == 1
    text = (tmp_path / 'out.txt').read_text()
    assert 'nocam: crashed with exit code 4; gave up after 1 respawns; stopping the graph' \
        in text
    assert 'stopping (required node nocam down)' in text
    assert 'other: exit code 0 (on SIGINT)' in text


DRIVER = '''
"""A stand-in robot driver: plain rclpy, subscribes the planner's PoseStamped goals."""
import sys
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.executors import ExternalShutdownException

rclpy.init()
node = rclpy.create_node('robot_driver')
def on_pose(msg):
    p = msg.pose.position
    print(f'pose {msg.header.frame_id} {p.x:.3f} {p.y:.3f} {p.z:.3f}', flush=True)
node.create_subscription(PoseStamped, sys.argv[1], on_pose, 10)
print('driver up', flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
finally:
    node.destroy_node()
    rclpy.try_shutdown()
'''


def test_an_outside_robot_driver_receives_the_planners_poses(tmp_path):
    """`pp launch` of the demo graph runs in the environment's domain: a separate plain
    rclpy process there receives the racket poses (topic racket/pose, config/racket.yaml)."""
    # the parameter check of this graph has its own test (src/pp_bringup/test/test_graph_check.py)
    proc, env = launch(tmp_path, config_path('graphs/demo.yaml'), '--duration', 90,
                       '--no-check', '--set', 'sim.rate=0.25', '--set', 'sim.n_balls=2',
                       '--set', 'sim.first_serve=1.0')
    (tmp_path / 'driver.py').write_text(DRIVER)
    with open(tmp_path / 'driver.txt', 'wb') as out:
        driver = subprocess.Popen([sys.executable, str(tmp_path / 'driver.py'), 'racket/pose'],
                                  stdout=out, stderr=subprocess.STDOUT, env=env)
    try:
        wait_output(tmp_path, r'^pose table ', driver, timeout=80, log='driver.txt')
    finally:
        driver.send_signal(signal.SIGINT)
        driver_rc = driver.wait(20)
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(30)
    text = (tmp_path / 'out.txt').read_text()
    assert rc == 0, text[-3000:]
    assert driver_rc == 0
    poses = [ln.split() for ln in (tmp_path / 'driver.txt').read_text().splitlines()
             if ln.startswith('pose ')]
    # racket centres inside the workspace box (x: pp_racket.workspace's default range)
    assert poses and all(-0.2 <= float(x) <= 0.8 for _, _, x, _, _ in poses), poses
    for name in ('sim', 'cam_right', 'cam_left', 'cam_aux', 'rig', 'fusion', 'predictor',
                 'planner'):
        assert f'{name}: exit code 0 (on SIGINT)' in text
