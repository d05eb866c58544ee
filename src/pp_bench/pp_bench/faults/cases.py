"""The fault cases of `pp_bench.faults.inject.faults()`: a node of a running `pp launch`
graph killed with SIGKILL, and what the rest of the graph does, measured by a probe node
on the run's private ROS domain.

- `detector_killed`: the image-path demo graph (`graphs/demo_images.yaml`, its detector
  nodes with `respawn: true, standby: true`: the respawn from a warm spare process); one
  camera's detector is killed once its spare is waiting: the fused states that keep
  coming from the other cameras and their 3D error against the truth, then the respawn,
  split into process start, node up (its first log line), discovery (the probe sees its
  publisher) and the first detection with the ball found. `detector_killed_cold`: the
  same without the spare (a new process imports everything after the crash).
- `predictor_killed`: the demo graph, the predictor respawned; no accepted strike goal
  planned from a prediction older than the kill may come later than `STALE_GRACE`.
- `recorder_killed`: the demo graph with `--record`; the graph goes on (the recorder is
  not a required node), the bag is repaired (`pp_bag.recover.recover`, as `pp bag reindex`)
  and read by the `mcap` reader; `lost`: the reliable messages the probe received before
  the kill that the repaired bag lacks (at most the last `chunk_period` of data).

Each returns {"survived", "recovery_s", "lost", ...}; times are [s] of the steady clock.
"""

import os
import re
import signal
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from pp_bench.faults.runs import (bag_summary, launch_cmd, marked_processes, Run,
                                  STOP_BOUND, wait_recording)
from pp_bench.faults.measure import back_to_tracking, error_mm, stream_time
from pp_common.stamps import from_time

#: [s] for a message in flight when the node was killed
STALE_GRACE = 0.5
#: the camera whose detector `detector_killed` kills
VICTIM = 'cam_aux'
#: a camera that sees the ball through the victim's outage (its optical frame)
WITNESS = 'cam_left_optical'
#: the world at a fixed rate, not held back by the camera that lost its detector (the
#: sim's lockstep would stop the world, and so the other cameras, until it is back)
DETECTOR_SETS = ('sim.max_camera_lag=0.0', 'sim.rate=0.2')


class Probe:
    """An rclpy node in the test process on the run's domain; messages kept with their
    receive time (steady clock)."""

    def __init__(self, domain: int, name: str = 'faults_probe'):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.got: Dict[str, List[tuple]] = {}

    def subscribe(self, msg_type, topic: str, qos) -> List[tuple]:
        """Collect (receive time, message) of `topic`: the time the middleware received
        it (not when the probe took it: a backlog taken after a kill is no later)."""
        box = self.got.setdefault(topic, [])
        offset = time.monotonic() - time.time()

        def take(msg, info):
            ns = info.get('received_timestamp') or time.time_ns()
            box.append((ns * 1e-9 + offset, msg))
        self.node.create_subscription(msg_type, topic, take, qos)
        return box

    def until(self, condition, timeout: float, alive: Optional[Run] = None) -> bool:
        """Spin until `condition()` or `timeout` (or the run has exited)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            if alive is not None and alive.popen.poll() is not None:
                return bool(condition())
            self.executor.spin_once(timeout_sec=0.01)
        return bool(condition())

    def close(self) -> None:
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _graph(work: Path, source: str, respawn: List[str], standby: bool = False) -> Path:
    """`source` (under config/) with `respawn: true, respawn_delay: 0` (and `standby`) on
    the nodes whose name (before substitution) is in `respawn`; written next to the run."""
    from ruamel.yaml import YAML
    from pp_common.config import config_path
    yaml = YAML(typ='safe')
    data = yaml.load(config_path(source).read_text())
    for entry in data['nodes']:
        if entry['name'] in respawn:
            entry.update({'respawn': True, 'respawn_delay': 0.0, 'max_respawns': 3,
                          'standby': standby})
    path = work / 'graph.yaml'
    with open(path, 'w') as f:
        yaml.dump(data, f)
    return path


def _start(work: Path, graph: Path, bag: Optional[Path] = None, extra=()) -> tuple:
    from pp_common.ros_qos import best_effort, reliable
    from pp_msgs.msg import BallDetection, BallState, PredictedTrajectory, StrikeGoal
    work.mkdir(parents=True, exist_ok=True)
    run = Run(launch_cmd(str(graph), bag, extra=extra), work)
    probe = Probe(int(run.env['ROS_DOMAIN_ID']))
    probe.subscribe(BallDetection, 'ball/detections', best_effort(1000))
    probe.subscribe(BallState, 'ball/state', reliable(1000))
    probe.subscribe(BallState, 'ball/truth', reliable(5000))
    probe.subscribe(PredictedTrajectory, 'ball/prediction', reliable(1000))
    probe.subscribe(StrikeGoal, 'strike_goal', reliable(100))
    return run, probe


def _boot_to_steady() -> float:
    """Add to a CLOCK_BOOTTIME reading [s] to get the steady clock's."""
    return time.monotonic() - time.clock_gettime(time.CLOCK_BOOTTIME)


def _process_start(pid: int) -> Optional[float]:
    """Steady-clock time at which process `pid` started (/proc, 10 ms resolution)."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return int(fields[19]) / os.sysconf('SC_CLK_TCK') + _boot_to_steady()


def _first_log_after(log: Path, wall_after: float) -> Optional[float]:
    """Steady-clock time of the node's first ROS log line stamped after `wall_after`."""
    try:
        text = log.read_text(errors='replace')
    except OSError:
        return None
    offset = time.monotonic() - time.time()
    for m in re.finditer(r'^\[\w+\] \[(\d+\.\d+)\]', text, re.M):
        if float(m.group(1)) > wall_after:
            return float(m.group(1)) + offset
    return None


def _finish(run: Run, probe: Probe) -> int:
    probe.close()
    return run.close()


def _victim_camera(graph: Path):
    """The victim's camera model, from the graph's rig."""
    import yaml
    from pp_common.config import config_path
    from pp_vision.rig import load_rig
    rig = (yaml.safe_load(graph.read_text()) or {}).get('rig', 'rigs/paper000.yaml')
    return load_rig(str(config_path(rig)))[VICTIM]


def _has_standby(graph: Path, node: str) -> bool:
    """Whether `graph` gives `node` (or its `{camera}` template) a warm spare."""
    import yaml
    for entry in (yaml.safe_load(graph.read_text()) or {}).get('nodes', []):
        if entry.get('name') in (node, node.replace(VICTIM, '{camera}')):
            return bool(entry.get('standby'))
    return False


def _standby_ready(log: Path) -> bool:
    """Whether the node's log has its spare's line saying it waits (pp_bringup.standby)."""
    try:
        return re.search(r'standby: \S+ imported in', log.read_text(errors='replace')) \
            is not None
    except OSError:
        return False


def detector_killed(work: Path, ready_timeout: float = 120.0, recover_timeout: float = 30.0,
                    sets: Sequence[str] = DETECTOR_SETS, graph: Optional[Path] = None,
                    standby: bool = True) -> Dict[str, object]:
    """Kill one camera's detector; fusion on the others, respawn, tracking back.
    `sets`: `--set` overrides of the graph's parameters; `graph`: a graph file with the
    node `VICTIM_detector` (respawn: true), else the image-path demo graph, its detectors
    with a warm spare if `standby`. With a spare the kill waits until it is ready.

    `recovery_s`: from the kill to the respawned detector back to tracking, the earlier
    of two proofs: the first found ball of it that fusion used (`first_found_fused`; it
    waits for the ball to come into the camera's view), and, from the probe's own
    subscription (which may match the new publisher later than fusion), its first
    detection if it found the ball in its first frame with the ball in view (the truth
    projected into the camera), else its first detection with the ball found.
    `parts_s` has the steps."""
    victim = f'{VICTIM}_detector'
    work.mkdir(parents=True, exist_ok=True)
    if graph is None:
        graph = _graph(work, 'graphs/demo_images.yaml', ['{camera}_detector'], standby)
    warm = _has_standby(graph, victim)
    log = work / 'logs' / f'{victim}.log'
    run, probe = _start(work, graph, extra=[a for x in sets for a in ('--set', x)])
    dets, states = probe.got['ball/detections'], probe.got['ball/state']
    frame = f'{VICTIM}_optical'
    try:
        def tracking():
            return sum(VICTIM in m.cameras for _, m in states) >= 10
        t_start = time.monotonic()
        ready = probe.until(tracking, ready_timeout, run)
        if warm:
            ready = ready and probe.until(lambda: _standby_ready(log), ready_timeout, run)
        t_ready = time.monotonic()
        # kill as a camera first sees a new ball (a found detection 0.3 s of world time
        # after the last one): the others see it while the detector is down

        seen_upto = {'i': len(dets), 'last': None}

        def new_flight():
            for _, m in dets[seen_upto['i']:]:
                if m.found and m.header.frame_id == WITNESS:
                    stamp, last = from_time(m.header.stamp), seen_upto['last']
                    seen_upto['last'] = stamp
                    if last is not None and stamp - last > 0.3:
                        return True
            seen_upto['i'] = len(dets)
            return False
        probe.until(new_flight, ready_timeout, run)
        pid = run.pid_of(victim)
        before = [(t, m) for t, m in dets if m.header.frame_id == frame]
        endpoints = probe.node.get_publishers_info_by_topic
        old_gids = {tuple(i.endpoint_gid) for i in endpoints('ball/detections')
                    if i.node_name == victim}
        t_kill, wall_kill = time.monotonic(), time.time()
        os.kill(pid, signal.SIGKILL)
        new = {}

        def back():
            if 'pid' not in new:
                p = run.pid_of(victim, after=1)
                if p is None:
                    return False
                new['pid'], new['seen'] = p, time.monotonic()
                new['start'] = _process_start(p)
                # a spare started before the kill: its frames count from the kill on
                new['after'] = max(new['start'] or t_kill, t_kill)
            if 'discovered' not in new and any(
                    i.node_name == victim and tuple(i.endpoint_gid) not in old_gids
                    for i in endpoints('ball/detections')):
                new['discovered'] = time.monotonic()
            return any(t > new['seen'] and m.header.frame_id == frame and m.found
                       for t, m in dets[-50:])
        recovered = probe.until(back, recover_timeout, run)
        t_back = next((t for t, m in dets if t > new.get('seen', t_kill)
                       and m.header.frame_id == frame and m.found), None)
        t_first = next((t for t, m in dets if t > new.get('seen', t_kill)
                        and m.header.frame_id == frame), None)
        s_back = next((from_time(m.header.stamp) for t, m in dets
                       if t == t_back and m.header.frame_id == frame), float('inf'))
        # fusion (behind the cameras on a loaded machine) past the detector's return
        probe.until(lambda: sum(from_time(m.header.stamp) > s_back for _, m in states[-50:])
                    >= 10, 30.0, run)
        # in world time (stamps): the dead detector's last frame, and the first frame
        # of the respawned one that fusion used (the probe, a subscriber of its own,
        # may match the new publisher later than fusion does)
        s_old = max((from_time(m.header.stamp) for t, m in dets
                     if m.header.frame_id == frame and t < new.get('seen', t_kill)),
                    default=0.0)
        stream = [(t, from_time(m.header.stamp)) for t, m in dets
                  if t > new.get('seen', t_kill) and m.header.frame_id == frame]
        used = sorted(from_time(m.header.stamp) for _, m in states if VICTIM in m.cameras
                      and from_time(m.header.stamp) > s_old)
        # not a last frame of the dead detector the probe missed: after the new start
        s_fused = next((u for u in used if (stream_time(u, stream) or 0.0)
                        >= new.get('after', t_kill)), s_back)
        t_fused = stream_time(s_fused, stream)
        down = [(t, m) for t, m in states if s_old < from_time(m.header.stamp) < s_fused]
        after = [(t, m) for t, m in states if from_time(m.header.stamp) >= s_fused]
        truth = probe.got['ball/truth']
        back = back_to_tracking([(t, m) for t, m in dets if t > new.get('seen', t_kill)
                                 and m.header.frame_id == frame],
                                _victim_camera(graph), truth)
        three = [(t, m) for t, m in states if t < t_kill and VICTIM in m.cameras]
        running = run.popen.poll() is None
        timeline = {'ready': t_ready - t_start, 'kill': t_kill - t_start,
                    'end': time.monotonic() - t_start}
    finally:
        left = _finish(run, probe)
    p_start = new.get('start')
    node_up = _first_log_after(log, wall_kill)
    lost = None
    if s_fused < float('inf') and len(before) > 2:
        stamps = [from_time(m.header.stamp) for _, m in before]
        period = sorted(b - a for a, b in zip(stamps, stamps[1:]))[len(stamps) // 2]
        lost = max(0, round((s_fused - s_old) / period) - 1) if period > 0 else None
    # the frame fusion used, when the probe lacks it, is timed by the stream's pace: never
    # before the node was up (its first log line; a warm spare's process is older)
    lower = node_up if node_up is not None else p_start
    if t_fused is not None and lower is not None:
        t_fused = max(t_fused, lower)
    # back to tracking: the earliest proof, a found ball fusion used or the probe's frames
    proofs = [t for t in (t_fused, back['tracking']) if t is not None]
    launched = run.text()

    def since(t):
        return None if t is None else round(t - t_kill, 3)
    return {'survived': bool(ready and recovered and running and down),
            'recovery_s': since(min(proofs) if proofs else None), 'lost': lost,
            'ready': ready, 'recovered': bool(recovered), 'graph_running': running,
            'respawned_pid': new.get('pid'),
            'warm_standby': warm and re.search(
                rf'{victim}: restarted \(respawn 1 of \d+, warm standby', launched) is not None,
            'parts_s': {'launcher_respawn': since(new.get('seen')),
                        'process_start': since(p_start), 'node_up': since(node_up),
                        'discovered': since(new.get('discovered')),
                        'first_detection_probe': since(t_first),
                        'first_found_probe': since(t_back),
                        'first_in_view_probe': since(back['first_in_view']),
                        'first_found_fused': since(t_fused)},
            'states_while_down': len(down),
            'cameras_while_down': sorted({c for _, m in down for c in m.cameras}),
            'error_mm': {'with_it': error_mm(three[-200:], truth),
                         'while_down': error_mm(down, truth),
                         'after': error_mm(after, truth)},
            'timeline_s': {k: round(v, 1) for k, v in timeline.items()},
            'children_left': left, 'work': str(work)}


def predictor_killed(work: Path, ready_timeout: float = 120.0,
                     recover_timeout: float = 30.0) -> Dict[str, object]:
    """Kill the predictor: no stale goal while it is down, predictions back."""
    from pp_msgs.msg import StrikeGoal
    work.mkdir(parents=True, exist_ok=True)
    graph = _graph(work, 'graphs/demo.yaml', ['predictor'])
    run, probe = _start(work, graph)
    preds, goals = probe.got['ball/prediction'], probe.got['strike_goal']
    states = probe.got['ball/state']
    try:
        ready = probe.until(lambda: len(preds) >= 5, ready_timeout, run)
        t_kill = time.monotonic()
        last_stamp = max((from_time(m.header.stamp) for _, m in preds), default=0.0)
        os.kill(run.pid_of('predictor'), signal.SIGKILL)
        seen = {}

        def back():
            if 'pid' not in seen and run.pid_of('predictor', after=1) is not None:
                seen['t'] = time.monotonic()
                seen['pid'] = run.pid_of('predictor', after=1)
            return 'pid' in seen and any(t > seen['t'] for t, _ in preds[-20:])
        recovered = probe.until(back, recover_timeout, run)
        t_back = next((t for t, _ in preds if t > seen.get('t', t_kill)), None)
        probe.until(lambda: False, 2.0, run)      # goals planned after the respawn
        running = run.popen.poll() is None
    finally:
        left = _finish(run, probe)
    stale = [m for t, m in goals if t > t_kill + STALE_GRACE
             and m.status == StrikeGoal.STATUS_OK
             and from_time(m.header.stamp) <= last_stamp]
    t_end = t_back if t_back is not None else time.monotonic()
    unpredicted = sum(1 for t, _ in states if t_kill < t <= t_end)
    return {'survived': bool(ready and recovered and running and not stale),
            'recovery_s': None if t_back is None else round(t_back - t_kill, 3),
            'lost': unpredicted, 'stale_goals': len(stale), 'ready': ready,
            'goals_after_kill': sum(1 for t, _ in goals if t > t_kill),
            'children_left': left, 'work': str(work)}


def recorder_killed(work: Path, ready_timeout: float = 120.0,
                    run_after: float = 3.0) -> Dict[str, object]:
    """SIGKILL the recorder: the graph goes on, the bag is repaired and read."""
    from pp_bag.recover import recover
    work.mkdir(parents=True, exist_ok=True)
    bag = work / 'bag'
    run, probe = _start(work, 'graphs/demo.yaml', bag)
    truth, states = probe.got['ball/truth'], probe.got['ball/state']
    try:
        ready = wait_recording(bag, run, '/ball/state', ready_timeout)
        probe.until(lambda: len(states) > 0, 10.0, run)
        processes = len(marked_processes(run.token))
        t_kill = time.monotonic()
        os.kill(run.pid_of('recorder'), signal.SIGKILL)
        probe.until(lambda: False, run_after, run)
        # the graph goes on: the launcher and every other node still run
        running = (run.popen.poll() is None
                   and len(marked_processes(run.token)) == processes - 1)
        received = {'/ball/truth': [(t, _key(m)) for t, m in truth if t < t_kill],
                    '/ball/state': [(t, _key(m)) for t, m in states if t < t_kill]}
        if run.popen.poll() is None:
            os.killpg(run.popen.pid, signal.SIGINT)
            run.popen.wait(STOP_BOUND)
    finally:
        left = _finish(run, probe)
    t0 = time.monotonic()
    try:
        recover(bag)
        repaired = True
    except (OSError, ValueError):
        repaired = False
    took = time.monotonic() - t0
    readable, messages, per_topic = bag_summary(bag)
    in_bag = _bag_keys(bag, list(received)) if repaired else {}
    missing = [t for topic, got in received.items() for t, k in got
               if k not in in_bag.get(topic, set())]
    return {'survived': bool(ready and running and repaired and readable),
            'recovery_s': round(took, 3), 'lost': len(missing),
            'lost_span_s': round(t_kill - min(missing), 3) if missing else 0.0,
            'bag_readable': readable, 'messages': messages,
            'received_before_kill': {t: len(v) for t, v in received.items()},
            'recorded': {t: per_topic.get(t, 0) for t in received},
            'children_left': left, 'work': str(work)}


def _key(msg) -> tuple:
    """A ball state's identity: its flight and stamp."""
    return int(msg.trajectory_id), msg.header.stamp.sec, msg.header.stamp.nanosec


def _bag_keys(bag: Path, topics: List[str]) -> Dict[str, set]:
    """{topic: {_key of each ball state}} of a (repaired) bag, read with rosbags."""
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader
    from pp_msgs.msg import BallState
    out: Dict[str, set] = {t: set() for t in topics}
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic in out]
        for conn, _, data in reader.messages(conns):
            out[conn.topic].add(_key(deserialize_message(data, BallState)))
    return out


#: the cases by name, in the order `faults()` runs them
def detector_killed_cold(work: Path, **kwargs) -> Dict[str, object]:
    """`detector_killed` with the detectors respawned cold (no warm spare)."""
    return detector_killed(work, standby=False, **kwargs)


CASES = {'detector_killed': detector_killed, 'detector_killed_cold': detector_killed_cold,
         'predictor_killed': predictor_killed, 'recorder_killed': recorder_killed}
