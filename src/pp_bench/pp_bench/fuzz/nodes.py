"""A fuzz run per node: the node in its own process (GraphHarness, a private
domain), ``n`` fuzzed messages from :class:`pp_bench.fuzz.messages.Fuzzer` on each of its input
topics, then a good input that it must answer correctly, then SIGINT (exit 0).

:func:`fuzz_node` returns ``{"messages", "crashes", "answered_after", ...}`` for one node:

  messages        fuzzed messages published (raw CDR included)
  sent            every message the probe published: the fuzz, the warm-up, the pings
                  and the good input
  received        what the node itself counted over the whole run, from its report in
                  its log (frames and rejected images, detections, states, predictions
                  and targets, those it could not deserialize among them; the
                  recorder's recording.json), None if it gave none
  crashes         1 when the process died or did not exit 0 at SIGINT
  answered_after  whether the good input after the fuzz was answered correctly: a
                  detection at the ball's pixel, fused states at the truth, a prediction
                  equal to what a fresh predictor makes of the same states, a STATUS_OK
                  goal at the strike point, the good message last in the bag
  faults          the node's own counts of bad input by kind, where it reports them

The messages go out reliable. To the detector (started with ``image_reliable``) and the
predictor, whose reliable queues hold 100, every :data:`PINGS` fuzzed messages a good
input goes too and the probe waits for its answer (a detection of that frame, a
prediction of that flight) before it goes on, so that nothing is lost when the node falls
behind; the others get them paced at ``rate`` per second (:data:`RATES`): the fusion
node's detection subscription is best effort (500 deep), the planner keeps only its
latest prediction by design (one at a time, slow enough for it to take each). What
arrived is what the node counted.
"""

import ast
import functools
import re
import time
from pathlib import Path
from typing import Callable, Dict, Optional

import numpy as np
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from pp_bench.fuzz.messages import (ball_image, detections, flight, Fuzzer, KIND_SHARES,
                                    prediction, TOPICS)
from pp_bringup.processes import NodeDied, NodeSpec
from pp_bringup.graph_harness import GraphHarness, GraphTimeout, position_states
from pp_common.config import config_path
from pp_common.stamps import from_time, to_time
from pp_common import seeds

NODES = ('detector', 'fusion', 'predictor', 'planner', 'recorder')
#: messages per second published to each node (what it keeps up with on two shared cores;
#: the detector and the predictor are paced by their pings: the rate is an upper bound;
#: the planner's physics planner takes milliseconds a plan, and it keeps one prediction)
RATES = {'detector': 2000.0, 'fusion': 500.0, 'predictor': 2000.0, 'planner': 120.0,
         'recorder': 2000.0}
#: fuzzed messages between two pings (a good input waited for), per node
PINGS = {'detector': 50, 'predictor': 50}
#: messages published back to back before the probe waits (1 for the planner, whose
#: subscription keeps only the latest prediction)
BURSTS = {'planner': 1}
DEEP = QoSProfile(depth=1000)
BEST_EFFORT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
PERIOD = 1.0 / 169.0
#: the node's report lines: a regex and what the groups add up to
_REPORTS = {
    'detector': (r'(\d+) frames, ball found in \d+, (\d+) rejected', None),
    'fusion': (r'received (\d+) detections, .*bad input (\{.*\})', 'faults'),
    'predictor': (r'received (\d+) states, bad input (\{[^}]*\})', 'faults'),
    'planner': (r'received (\d+) predictions, (\d+) targets; goals and refusals (\{.*\})',
                'counts'),
}


def _spec(node: str, log_dir: Path) -> NodeSpec:
    if node == 'detector':
        # the rolling background refresh on: with the default (off) a noise frame that
        # comes first after a reset (a new size or encoding) stays the background for
        # good and the ball is never found again (pp_vision.detector keeps its first
        # frame as the background); a finding of this fuzz, not cured in the node
        return NodeSpec('detector', 'pp_vision.detector_node', parameters={
            'image_reliable': True, 'image_depth': 100, 'detector.bg_roll_rows': 4})
    if node == 'fusion':
        return NodeSpec('fusion', 'pp_vision.fusion_node',
                        params_files=[str(config_path('vision.yaml'))])
    if node == 'predictor':
        return NodeSpec('predictor', 'pp_predict.predictor_node', parameters={
            'predictor': 'physics/ekf', 'observations': 10})
    if node == 'planner':
        return NodeSpec('planner', 'pp_racket.planner_node', parameters={
            'use_sim_time': False})
    if node == 'recorder':
        return NodeSpec('recorder', 'pp_bag.recorder_node', parameters={
            'output': str(log_dir / 'bag'), 'topics': ['/ball/state']})
    raise ValueError(f'no fuzz run for node {node!r}; known: {", ".join(NODES)}')


class _Run:
    """One node's fuzz run: the harness, its publishers, the output it answers on."""

    def __init__(self, g: GraphHarness, node: str, log_dir: Path):
        self.g, self.node, self.log_dir = g, node, log_dir
        self.pubs = {topic: g.publisher(cls, topic, DEEP) for topic, cls, _ in TOPICS[node]}
        self.types = {topic: cls for topic, cls, _ in TOPICS[node]}
        self.sent = 0
        self.extra: Dict[str, object] = {}     # figures of the good input
        for pub in self.pubs.values():
            g.wait_for(lambda p=pub: p.get_subscription_count() > 0,
                       f'{node} subscribed to {pub.topic_name}', timeout=30.0)

    def now(self) -> float:
        return self.g.node.get_clock().now().nanoseconds * 1e-9

    def publish(self, topic: str, payload) -> bool:
        """Publish a message or raw CDR; False if the probe cannot even send it."""
        try:
            self.pubs[topic].publish(payload)
        except Exception:       # noqa: B902  a value rclpy refuses to serialize
            return False
        self.sent += 1
        return True

    def report_offset(self) -> int:
        log = self.log_dir / f'{self.node}.log'
        return len(log.read_text(errors='replace')) if log.exists() else 0

    def report_after(self, offset: int, timeout: float = 12.0) -> Optional[re.Match]:
        """The node's first report line written after ``offset`` chars of its log."""
        if self.node not in _REPORTS:
            return None
        pattern = re.compile(_REPORTS[self.node][0])
        log = self.log_dir / f'{self.node}.log'
        found = []

        def seen():
            found[:] = list(pattern.finditer(log.read_text(errors='replace')[offset:]))
            return bool(found)
        try:
            self.g.wait_for(seen, f'a report of {self.node}', timeout)
        except GraphTimeout:
            return None
        return found[-1]


def _received(node: str, match) -> Dict[str, object]:
    if match is None:
        return {'received': None}
    groups = match.groups()
    if node == 'detector':
        return {'received': int(groups[0]) + int(groups[1])}
    if node == 'planner':
        return {'received': int(groups[0]) + int(groups[1]),
                'counts': ast.literal_eval(groups[2])}
    return {'received': int(groups[0]), 'faults': ast.literal_eval(groups[1])}


def _send_until(run: _Run, topic: str, msg, answered: Callable[[], bool], what: str,
                tries: int = 20, timeout: float = 0.5) -> bool:
    """Publish ``msg`` until ``answered()`` (best effort may lose one)."""
    for _ in range(tries):
        run.publish(topic, msg)
        try:
            run.g.wait_for(answered, what, timeout)
            return True
        except GraphTimeout:
            continue
    return False


# the good input of each node: warm_up(run) before the fuzz, good(run) -> answered after

def _detector(run: _Run, k0: int) -> bool:
    """30 frames of a ball moving 1 px a frame, each sent until its detection comes: the
    last five found within 0.5 px of the ball's centre (``recovered_after``: the frames
    before the first of the correct run that ends the sequence; the rolling background
    refresh takes about the image height over ``detector.bg_roll_rows`` frames to mend a
    background poisoned by a noise frame)."""
    box = run.g.received['ball/detections']
    ok = []
    for k in range(30):
        u, v = 14.0 + 1.0 * k, 20.0 + 0.2 * k
        msg = ball_image(u, v)
        msg.header.frame_id = 'cam_left_optical'
        msg.header.stamp.sec, msg.header.stamp.nanosec = 50_000 + k0 + k, 0

        def got(s=msg.header.stamp.sec):
            return any(d.header.stamp.sec == s for d in box)
        if not _send_until(run, 'image_raw', msg, got, f'the detection of frame {k}'):
            return False
        d = next(d for d in box if d.header.stamp.sec == msg.header.stamp.sec)
        ok.append(bool(d.found) and abs(d.u - u) < 0.5 and abs(d.v - v) < 0.5)
    run.extra['recovered_after'] = len(ok) - next(
        (k for k, good in enumerate(reversed(ok)) if not good), len(ok))
    return all(ok[-5:])


def _fusion(run: _Run, t0: float) -> bool:
    """60 instants of a flight seen by the rig: the last 40 fused within 1 mm of the
    truth."""
    rig = _rig()
    box = run.g.received['ball/state']
    t = t0 + np.arange(60) * PERIOD
    p = flight(t - t[0])
    for k in range(60):
        for m in detections(rig, t[k], p[k]):
            run.publish('ball/detections', m)
        run.g.spin_once(0.002)
    want = {round(tk, 6): pk for tk, pk in zip(t[20:], p[20:])}

    def fused():
        got = {round(from_time(s.header.stamp), 6): s for s in box}
        return all(tk in got for tk in want)
    try:
        run.g.wait_for(fused, 'fused states of the good flight', 30.0)
    except GraphTimeout:
        return False
    got = {round(from_time(s.header.stamp), 6): s for s in box}
    return all(np.linalg.norm([got[tk].position.x - pk[0], got[tk].position.y - pk[1],
                               got[tk].position.z - pk[2]]) < 1e-3 for tk, pk in want.items())


def _rig():
    from pp_vision.rig import load_rig
    return load_rig(config_path('rigs/paper000.yaml')).scaled(0.5)     # as in vision.yaml


def _ping(run: _Run, i: int) -> bool:
    """Ping ``i``: a good input, its answer waited for (10 s)."""
    g = run.g
    if run.node == 'detector':
        box = g.received['ball/detections']
        msg = ball_image(32.0, 24.0)
        msg.header.frame_id = 'cam_left_optical'
        msg.header.stamp.sec = 800_000 + i
        run.publish('image_raw', msg)
        answered = functools.partial(lambda s: any(d.header.stamp.sec == s for d in box),
                                     msg.header.stamp.sec)
    else:
        traj, tid, box = _good_flight(), 7000 + i, g.received['ball/prediction']
        for msg in position_states(tid, 20_000.0 + 10.0 * i + traj.t[:10], traj.p[:10]):
            run.publish('ball/state', msg)
        answered = functools.partial(lambda t: any(m.trajectory_id == t for m in box), tid)
    try:
        g.wait_for(answered, f'ping {i} of {run.node}', 10.0)
        return True
    except GraphTimeout:
        return False


@functools.lru_cache(maxsize=1)
def _good_flight():
    """A generated flight (states up to its strike) for the predictor's good input."""
    from pp_sim.dataset import GeneratorConfig, generate
    from pp_common.trajectory_io import read_trajectories
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        generate(GeneratorConfig(n=1, seed=seeds.FUZZ_FLIGHTS), Path(d) / 'flights.csv')
        return read_trajectories(Path(d) / 'flights.csv')[0]


def _predictor(run: _Run, tid: int, t0: float) -> bool:
    """20 states of a flight: the prediction after the 20th equals what a fresh
    physics/ekf predictor makes of them with the node's default hit choice (hit within
    1 um)."""
    from pp_predict.hit import HitChooser
    from pp_predict.registry import make_predictor
    traj = _good_flight()
    box = run.g.received['ball/prediction']
    for msg in position_states(tid, t0 + traj.t[:20], traj.p[:20]):
        run.publish('ball/state', msg)
    try:
        run.g.wait_for(lambda: any(m.trajectory_id == tid and m.observations_used == 20
                                   for m in box), 'the prediction of the good flight', 30.0)
    except GraphTimeout:
        return False
    got = next(m for m in box if m.trajectory_id == tid and m.observations_used == 20)
    t_in = np.array([from_time(to_time(t0 + t)) for t in traj.t[:20]])
    chooser = HitChooser()
    want = chooser.apply(chooser.prepare(make_predictor('physics/ekf')).predict_with_covariance(
        t_in, traj.p[:20], None, 0.4))
    if want.strike is None:
        return not got.strike_valid
    s = got.strike_point
    return bool(got.strike_valid and np.linalg.norm(
        np.array([s.x, s.y, s.z]) - want.strike.point) < 1e-6)


def _planner(run: _Run, tid: int) -> bool:
    """The override cleared, then a fresh prediction of a reachable strike: a STATUS_OK
    goal for it, its hit point the strike point."""
    from geometry_msgs.msg import PointStamped
    from pp_msgs.msg import StrikeGoal
    clear = PointStamped()
    clear.header.frame_id = 'table'
    clear.point.x = float('nan')
    run.publish('racket/target', clear)
    box = run.g.received['strike_goal']
    hit = np.array([0.35, 0.0, 0.3])

    def ok_goal():
        return [m for m in box if m.trajectory_id == tid and m.status == StrikeGoal.STATUS_OK]
    for k in range(20):
        if _send_until(run, 'ball/prediction', prediction(run.now(), tid + k, hit=hit),
                       lambda t=tid + k: any(m.trajectory_id == t for m in box),
                       'a goal of the good prediction', tries=1, timeout=1.0):
            tid = tid + k
            break
    else:
        return False
    goals = ok_goal()
    return bool(goals) and bool(np.linalg.norm(
        [goals[0].hit_point.x - hit[0], goals[0].hit_point.y - hit[1],
         goals[0].hit_point.z - hit[2]]) < 1e-9)


def _recorder(run: _Run) -> bool:
    """A last good state: the bag (closed at SIGINT) ends with it."""
    from pp_msgs.msg import BallState
    msg = BallState(trajectory_id=424242)
    msg.header.stamp = to_time(77_777.0)
    msg.header.frame_id = 'table'
    run.publish('ball/state', msg)
    run.g.spin_once(0.5)
    return True                 # checked in the bag after the stop


def _recorder_bag(log_dir: Path) -> Dict[str, object]:
    """What the recorder counted (recording.json) and whether its bag is readable and ends
    with the good state."""
    import json
    from pp_bag.replay import open_bag, resolve_topic
    from pp_msgs.msg import BallState
    bag_dir = log_dir / 'bag'
    out = {'received': None, 'answered_after': False}
    try:
        topics = json.loads((bag_dir / 'recording.json').read_text())['topics']
        out['received'] = topics['/ball/state']['received']
        out['written'] = topics['/ball/state']['written']
    except (OSError, ValueError, KeyError, TypeError):
        pass
    try:
        last, count = None, 0
        with open_bag(bag_dir) as bag:
            name = resolve_topic('/ball/state', bag.topics)
            for _, _t, raw in bag.messages([name]):
                last, count = raw, count + 1
        out['in_bag'] = count
        out['answered_after'] = last is not None and deserialize_message(
            bytes(last), BallState).trajectory_id == 424242
    except Exception as exc:   # noqa: B902  an unreadable bag is a failed answer
        out['bag_error'] = repr(exc)
    return out


def fuzz_node(node: str, n: int = 10_000, seed: int = 0, log_dir='.',
              rate: Optional[float] = None, kinds=KIND_SHARES) -> Dict[str, object]:
    """Fuzz one node (a name of :data:`NODES`) with ``n`` messages; see the module doc."""
    log_dir = Path(log_dir) / node
    log_dir.mkdir(parents=True, exist_ok=True)
    rate = rate or RATES[node]
    t_start = time.monotonic()
    result = {'messages': 0, 'crashes': 0, 'answered_after': False}
    with GraphHarness(log_dir) as g:
        g.start(_spec(node, log_dir))
        outputs = {'detector': ('ball/detections', 'BallDetection', BEST_EFFORT),
                   'fusion': ('ball/state', 'BallState', DEEP),
                   'predictor': ('ball/prediction', 'PredictedTrajectory', DEEP),
                   'planner': ('strike_goal', 'StrikeGoal', DEEP)}
        if node in outputs:
            topic, cls, qos = outputs[node]
            g.subscribe(getattr(__import__('pp_msgs.msg', fromlist=[cls]), cls), topic, qos)
            g.wait_for_publishers(topic, timeout=30.0)
        run = None
        try:
            run = _Run(g, node, log_dir)
            _warm_up(run)
            fuzzer = Fuzzer(seed, rig=_rig() if node == 'fusion' else None, kinds=kinds)
            interval = 1.0 / rate
            next_t = time.monotonic()
            window, burst = PINGS.get(node), BURSTS.get(node, 20)
            if window:
                result.update(pings=0, pings_unanswered=0)
            for i, (kind, topic, payload) in enumerate(fuzzer.messages(node, n, run.now)):
                result['messages'] += run.publish(topic, payload)
                if window and i % window == window - 1:
                    result['pings'] += 1
                    result['pings_unanswered'] += not _ping(run, i // window)
                if i % burst == burst - 1:
                    next_t += burst * interval
                    g.spin_once(0.0)
                    while time.monotonic() < next_t:
                        g.spin_once(min(0.005, max(0.0, next_t - time.monotonic())))
                    for box in g.received.values():     # keep the probe's memory flat
                        del box[:-200]
            offset = run.report_offset()
            result['answered_after'] = _good(run)
            result.update(run.extra)
            if node != 'recorder':
                result.update(_received(node, run.report_after(offset)))
        except NodeDied as exc:
            result['crashes'] = 1
            result['error'] = str(exc)[-2000:]
        codes = g.stop()
        result['exit_code'] = codes.get(node)
        if codes.get(node) != 0:
            result['crashes'] = 1
            result['answered_after'] = False
    if node == 'recorder' and not result['crashes']:
        bag = _recorder_bag(log_dir)
        result['answered_after'] = result['answered_after'] and bag.pop('answered_after')
        result.update(bag)
    result['sent'] = run.sent if run is not None else 0
    result['seconds'] = round(time.monotonic() - t_start, 1)
    return result


def _warm_up(run: _Run) -> None:
    """Traffic until the node answers (discovery both ways), then drain."""
    g, node = run.g, run.node
    if node == 'detector':
        box = g.received['ball/detections']
        g.warm_up(lambda k: run.publish('image_raw', ball_image(20.0, 20.0)),
                  lambda: bool(box), 'warm-up detection')
    elif node == 'fusion':
        rig, box = _rig(), g.received['ball/state']

        def publish(k):
            for m in detections(rig, 99.0 + k * PERIOD, flight([k * PERIOD])[0]):
                run.publish('ball/detections', m)
        g.warm_up(publish, lambda: bool(box), 'warm-up state')
    elif node == 'predictor':
        if not _predictor(run, 9000, 100.0):
            raise AssertionError('the predictor gave no correct prediction before the fuzz')
    elif node == 'planner':
        g.warm_up(lambda k: run.publish('ball/prediction', prediction(run.now(), 9000 + k)),
                  lambda: bool(g.received['strike_goal']), 'warm-up goal')
    elif node == 'recorder':
        g.wait_for(lambda: run.pubs['ball/state'].get_subscription_count() > 0,
                   'the recorder subscribed')
    for box in g.received.values():
        box.clear()


def _good(run: _Run) -> bool:
    node = run.node
    if node == 'detector':
        return _detector(run, 0)
    if node == 'fusion':
        return _fusion(run, 5000.0)
    if node == 'predictor':
        return _predictor(run, 9100, 5000.0)
    if node == 'planner':
        return _planner(run, 9500)
    return _recorder(run)
