"""`pp demo`: the closed loop on the simulated world, each ball followed and reported.

Starts the graph file's nodes as processes in a private ROS domain (loopback discovery):
the simulated world, its cameras (detecting in the camera processes, or publishing
images to pp_vision's detector nodes with `--images`), fusion, predictor, planner, and,
with `--record DIR`, a recorder writing the session as a rosbag2 (MCAP) bag. A monitor
node follows the truth, the detections, the fused states, the predictions, the strike
goals and the referee: one line per ball as its verdict comes, a summary table at the
end, a plot with `--plot PNG`, the figures with `--json PATH`.

SIGINT (Ctrl-C), SIGTERM and SIGHUP end a run early: the nodes are stopped (SIGINT, then
SIGTERM, then SIGKILL, `pp_bringup.processes`), the recorder last, so that the bag is
closed, and the balls judged so far are reported with the signal named (`interrupted` in
the figures).
"""

import bisect
import dataclasses
import json
import math
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional

from pp_bringup.demo_report import (ball_report, frames_seen, goal_report, live_line,
                                    racket_estimate,
                                    outcome_counts, published_detections, summary_tables,
                                    TAIL, truth_arrays, verdict_report)
from pp_bringup.launch import load_graph, parse_overrides
from pp_bringup.processes import NodeSpec
from pp_bringup.graph_harness import GraphHarness
from pp_common.ros_qos import best_effort, reliable
from pp_common.stamps import from_time
from pp_racket.identification import STATUS_NAME as IDENTIFICATION_STATUS

#: topics the monitor counts (reliable ones: what it receives is what was published)
COUNTED = ['ball/truth', 'ball/state', 'ball/prediction', 'strike_goal', 'referee/result']


class Monitor:
    """What the demo's probe node receives, by topic."""

    def __init__(self, g: GraphHarness):
        from pp_msgs.msg import (BallDetection, BallState, PredictedTrajectory, RefereeResult,
                                 StrikeGoal)
        from rosgraph_msgs.msg import Clock
        from diagnostic_msgs.msg import DiagnosticArray
        self.truth: Dict[int, list] = {}
        self.detections: list = []
        self.fused: list = []
        self.predictions: list = []
        self.goals: list = []
        # when each goal was published, and each /clock message with its value: DDS
        # source timestamps [s, wall clock], so that a busy monitor dates them right
        self.goal_sent: list = []
        self.clock_sent: list = []
        self.clock_value: list = []
        self.verdicts: list = []
        self.camera_stamps: Dict[str, float] = {}
        node = g.node
        node.create_subscription(BallState, 'ball/truth', self._on_truth, reliable(5000))
        node.create_subscription(RefereeResult, 'referee/result', self.verdicts.append,
                                 reliable(100))
        node.create_subscription(BallDetection, 'ball/detections', self._on_detection,
                                 best_effort(5000))
        node.create_subscription(BallState, 'ball/state', self.fused.append, reliable(5000))
        node.create_subscription(PredictedTrajectory, 'ball/prediction',
                                 self.predictions.append, reliable(5000))
        node.create_subscription(StrikeGoal, 'strike_goal', self._on_goal, reliable(500))
        node.create_subscription(Clock, '/clock', self._on_clock, reliable(1000))
        #: the planner's racket identification, its latest status (key -> value)
        self.racket: Dict[str, str] = {}
        node.create_subscription(DiagnosticArray, 'diagnostics', self._on_diagnostics,
                                 reliable(100))

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == IDENTIFICATION_STATUS:
                self.racket = {kv.key: kv.value for kv in status.values}

    def _on_clock(self, msg, info):
        self.clock_sent.append(info['source_timestamp'] * 1e-9)
        self.clock_value.append(from_time(msg.clock))

    def _on_goal(self, msg, info):
        self.goals.append(msg)
        self.goal_sent.append(info['source_timestamp'] * 1e-9)

    def real_time_factor(self) -> float:
        """World seconds per wall second over the run: the /clock messages' world time
        against their source timestamps, first to last (nan before two)."""
        if len(self.clock_sent) < 2 or not self.clock_sent[-1] > self.clock_sent[0]:
            return math.nan
        return ((self.clock_value[-1] - self.clock_value[0])
                / (self.clock_sent[-1] - self.clock_sent[0]))

    def world_time(self, wall: float) -> float:
        """The world clock [s] when a message was published at `wall` [s, its source
        timestamp]: the last /clock published before it (NaN before the first)."""
        i = bisect.bisect_right(self.clock_sent, wall) - 1
        return self.clock_value[i] if i >= 0 else math.nan

    def _on_truth(self, msg):
        self.truth.setdefault(int(msg.trajectory_id), []).append(msg)

    def _on_detection(self, msg):
        self.detections.append(msg)
        self.camera_stamps[msg.header.frame_id] = from_time(msg.header.stamp)

    def counts(self) -> Dict[str, int]:
        """Messages received per counted topic; detections: what the cameras published."""
        out = {'ball/truth': sum(len(v) for v in self.truth.values()),
               'ball/state': len(self.fused), 'ball/prediction': len(self.predictions),
               'strike_goal': len(self.goals), 'referee/result': len(self.verdicts)}
        out['ball/detections'] = sum(published_detections(self.detections).values())
        return out

    def ball(self, traj_id: int, verdict) -> Dict[str, object]:
        """Everything about one ball, by the time window of its truth."""
        truth = self.truth.get(traj_id, [])
        b: Dict[str, object] = {'ball': traj_id}
        if truth:
            v, s = truth[0].velocity, truth[0].spin
            b['speed'] = math.sqrt(v.x ** 2 + v.y ** 2 + v.z ** 2)
            b['spin'] = math.sqrt(s.x ** 2 + s.y ** 2 + s.z ** 2)
            t0, t1 = from_time(truth[0].header.stamp), from_time(truth[-1].header.stamp)
            # samples the monitor missed (truth on a fixed grid, reliable: should be 0)
            if len(truth) > 2:
                dt = sorted(from_time(b_.header.stamp) - from_time(a_.header.stamp)
                            for a_, b_ in zip(truth, truth[1:]))[len(truth) // 2]
                b['truth_missing'] = max(0, int(round((t1 - t0) / dt)) + 1 - len(truth))
        else:
            t0, t1 = 0.0, -1.0
        fused = [m for m in self.fused if t0 <= from_time(m.header.stamp) <= t1 + TAIL]
        ids = {m.trajectory_id for m in fused}
        preds = [m for m in self.predictions if m.trajectory_id in ids]
        mine = [k for k, m in enumerate(self.goals)
                if t0 <= from_time(m.hit_time) <= t1 + TAIL]
        goals = [self.goals[k] for k in mine]
        b.update(ball_report(truth, fused, preds))
        b['frames_seen'] = frames_seen(self.detections, t0, t1)
        executed = verdict.goal_id if verdict.goal_valid else None
        b.update(goal_report(truth, goals, [self.world_time(self.goal_sent[k]) for k in mine],
                             executed))
        b.update(verdict_report(verdict))
        if self.racket:
            b['racket_estimate'] = racket_estimate(self.racket)
        b['_fused'] = fused
        b['_preds'] = preds
        return b


def _plot_data(balls: Dict[int, Dict[str, object]], mon: Monitor) -> List[Dict[str, object]]:
    import numpy as np
    out = []
    for k, b in sorted(balls.items()):
        tr = truth_arrays(mon.truth.get(k, []))
        fused = b.get('_fused') or []
        preds = [m for m in b.get('_preds') or [] if m.strike_valid]
        item = {'truth': tr if tr is not None else np.zeros((0, 4)),
                'fused': np.array([[from_time(m.header.stamp), m.position.x, m.position.y,
                                    m.position.z] for m in fused]).reshape(-1, 4),
                'predicted_strike': [(from_time(m.strike_time), m.strike_point.x,
                                      m.strike_point.y, m.strike_point.z) for m in preds],
                'target': tuple(b['target_point']) if 'target_point' in b else None,
                'landing': tuple(b['landing_point']) if 'landing_point' in b else None,
                'outcome': b.get('outcome', '-')}
        if preds:
            item['predicted_path'] = np.array(preds[-1].positions, dtype=float).reshape(-1, 3)
        out.append(item)
    return out


def detection_sources(specs: List[NodeSpec]) -> int:
    """Nodes of the graph that publish ball/detections (one per camera)."""
    return sum(1 for s in specs if s.module == 'pp_vision.detector_node' or (
        s.module == 'pp_sim.camera_node'
        and s.parameters.get('output', 'detections') == 'detections'))


def set_world_cameras(specs: List[NodeSpec]) -> None:
    """The simulated world waits for every camera of the graph before its first ball."""
    n = detection_sources(specs)
    for s in specs:
        if s.module == 'pp_sim.sim_node':
            s.parameters.setdefault('cameras', n)


def _graph_specs(args) -> List[NodeSpec]:
    overrides = parse_overrides(args.set)
    if 'n_balls' in overrides.get('sim', {}):
        raise ValueError('--set sim.n_balls: the demo serves --balls N balls (at least one); '
                         'give --balls instead')
    overrides.setdefault('sim', {})['n_balls'] = args.balls
    graph = 'graphs/demo_images.yaml' if args.images else args.graph
    specs = load_graph(graph, overrides)
    set_world_cameras(specs)
    if args.record:
        bag = Path(args.record)
        if bag.exists():
            raise ValueError(f'--record {bag}: already exists (give a new directory)')
        specs.insert(0, NodeSpec('recorder', 'pp_bag.recorder_node',
                                 parameters={'output': str(bag.resolve())},
                                 stop_last=True))
    # every parameter against the nodes' declarations, as `pp launch` does: a bad --set
    # (an unknown predictor, a value out of range) is refused before anything starts
    from pp_bringup.graph_check import check_specs
    problems = check_specs(specs, graph)
    if problems:
        raise ValueError('; '.join(problems) + '; nothing started')
    return specs


class StopSignals:
    """SIGINT, SIGTERM and SIGHUP while the block runs only set `signal` (the first one's
    name): the demo's waits end at their next look (50 Hz), no KeyboardInterrupt lands
    inside rclpy, and the node processes are then stopped in order. Main thread only."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __init__(self):
        self.signal: Optional[str] = None
        self._previous: Dict[int, object] = {}

    def _on_signal(self, signum, frame):
        self.signal = self.signal or signal.Signals(signum).name

    def __bool__(self) -> bool:
        return self.signal is not None

    def __enter__(self):
        self._previous = {s: signal.signal(s, self._on_signal) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc):
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        return False


def _wait(g: GraphHarness, condition, what: str, timeout: float, stop=None) -> None:
    """`g.wait_for`, ended early (without an error) by a signal `stop` records."""
    g.wait_for(lambda: bool(stop) or condition(), what, timeout=timeout)


def wait_for_graph(g: GraphHarness, specs: List[NodeSpec], monitors: int = 1,
                   stop: Optional[StopSignals] = None) -> List[NodeSpec]:
    """Start every node but the world, wait until they (and `monitors` probes of the
    truth) listen and the monitors know the predictor's and the planner's publishers (a
    reliable reader matched late loses what came before: the first ball's goals), start
    the world (not after a signal `stop` records)."""
    world = [s for s in specs if s.module == 'pp_sim.sim_node']
    for spec in specs:
        if spec not in world and not stop:
            g.start(spec)
    count = {m: sum(1 for s in specs if s.module == m) for m in (
        'pp_sim.camera_node', 'pp_vision.fusion_node', 'pp_vision.detector_node',
        'pp_bag.recorder_node', 'pp_predict.predictor_node', 'pp_racket.planner_node')}
    subs, pubs = g.node.count_subscribers, g.node.count_publishers
    # the cameras read the truth in batches (ball/truth_batch), the monitors per sample
    n_cams = count['pp_sim.camera_node']
    _wait(g, lambda: subs('ball/truth_batch') >= n_cams,
          f'{n_cams} subscriber(s) on ball/truth_batch', 60.0, stop)
    _wait(g, lambda: subs('ball/truth') >= monitors, f'{monitors} subscriber(s) on ball/truth',
          60.0, stop)
    # ball/state's readers: the predictor, the planner (its racket identification), the
    # monitors
    n_state = max(2, count['pp_predict.predictor_node'] + count['pp_racket.planner_node']
                  + monitors)
    if count['pp_vision.fusion_node']:
        _wait(g, lambda: subs('ball/state') >= n_state,
              f'{n_state} subscriber(s) on ball/state', 60.0, stop)
    # the detections come from the detector nodes or, without them, from the cameras
    n_det = count['pp_vision.detector_node'] or count['pp_sim.camera_node']
    if n_det:
        _wait(g, lambda: pubs('ball/detections') >= n_det,
              f'{n_det} publisher(s) on ball/detections', 60.0, stop)
    for module, topic in (('pp_predict.predictor_node', 'ball/prediction'),
                          ('pp_racket.planner_node', 'strike_goal')):
        if monitors and count[module]:
            _wait(g, lambda: pubs(topic) >= count[module],
                  f'{count[module]} publisher(s) on {topic}', 60.0, stop)
    if count['pp_bag.recorder_node']:
        # the recorder subscribes to topics as their publishers appear
        _wait(g, lambda: subs('ball/state') >= n_state + 1,
              'the recorder to subscribe to ball/state', 60.0, stop)
    if stop:
        return world
    # every node on sim time (and the monitors) must hear the world's clock before the
    # first serve: a node matched late keeps time 0 and rejects the first ball's messages
    # as from the future
    n_clock = subs('/clock')
    world = [dataclasses.replace(s, parameters=dict(s.parameters, clock_subscribers=n_clock))
             for s in world]
    for spec in world:
        g.start(spec)
    _wait(g, lambda: pubs('referee/result') >= 1, '1 publisher(s) on referee/result', 30.0,
          stop)
    return world


def run_demo(args) -> Dict[str, object]:
    """Run the demo graph for `args.balls` balls; returns the figures (--json's content).
    A signal (SIGINT, SIGTERM, SIGHUP) ends it early with the balls judged so far."""
    with StopSignals() as stop:
        specs = _graph_specs(args)      # the parameter check runs a process of its own
        if stop:
            raise KeyboardInterrupt     # nothing started yet: `pp: interrupted`
        return _run(args, specs, stop)


def _run(args, specs: List[NodeSpec], stop: StopSignals) -> Dict[str, object]:
    log_dir = Path(args.log_dir or tempfile.mkdtemp(prefix='pp-demo-'))
    timeout = args.timeout or 90.0 + 15.0 * args.balls
    print(f'pp demo: {len(specs)} nodes ({", ".join(s.name for s in specs)}), '
          f'{args.balls} balls; node logs in {log_dir}', flush=True)
    balls: Dict[int, Dict[str, object]] = {}
    with GraphHarness(log_dir, probe_name='demo_monitor') as g:
        print(f'ROS_DOMAIN_ID={g.domain_id}, discovery on localhost only', flush=True)
        mon = Monitor(g)
        t_start = time.monotonic()
        wait_for_graph(g, specs, stop=stop)
        print(f'pp demo: the graph is up ({len(specs)} nodes running and discovered)',
              flush=True)
        n_cameras = detection_sources(specs)
        shown = 0

        def verdicts_in():
            nonlocal shown
            for r in mon.verdicts[shown:]:
                b = balls[int(r.trajectory_id)] = mon.ball(int(r.trajectory_id), r)
                print(live_line(int(r.trajectory_id), b), flush=True)
            shown = len(mon.verdicts)
            return len(mon.verdicts) >= args.balls

        _wait(g, verdicts_in, f'{args.balls} referee results', timeout, stop)
        # let every camera's detections catch up with the end of the last flight, and
        # the fusion, predictor and planner go quiet, before the final figures
        end = max((from_time(m[-1].header.stamp) for m in mon.truth.values() if m),
                  default=0.0) + TAIL
        quiet = {'n': -1, 'since': time.monotonic()}

        def settled():
            n = len(mon.fused) + len(mon.predictions) + len(mon.goals)
            if n != quiet['n']:
                quiet['n'], quiet['since'] = n, time.monotonic()
            caught_up = (len(mon.camera_stamps) >= n_cameras
                         and min(mon.camera_stamps.values()) >= end)
            return caught_up and time.monotonic() - quiet['since'] > 0.5
        _wait(g, settled, 'the cameras to catch up with the last ball', 120.0, stop)
        for r in mon.verdicts:
            balls[int(r.trajectory_id)] = mon.ball(int(r.trajectory_id), r)
        wall = time.monotonic() - t_start
        if stop:
            print(f'\npp demo: {stop.signal} after {len(balls)} of {args.balls} balls; '
                  f'stopping the {len(g.group.running())} nodes', flush=True)
        codes = g.stop()
        # what the nodes published before they stopped and the monitor has not taken yet
        drain_until = time.monotonic() + 0.5
        while time.monotonic() < drain_until:
            g.executor.spin_once(timeout_sec=0.02)
        counts = mon.counts()
        rtf = mon.real_time_factor()
        cameras = sorted(published_detections(mon.detections))
        plot_data = _plot_data(balls, mon) if args.plot else None
    result = _finish(args, balls, counts, cameras, codes, wall, log_dir, plot_data, rtf)
    result['interrupted'] = stop.signal
    if stop:
        # the command line's interrupted exit (`pp: interrupted`, 130), the figures so far
        # written first
        result['ok'] = False
        if args.json:
            from pp_common.jsonio import write_json
            write_json(args.json, result)
        print(f'pp demo: interrupted by {stop.signal}; every node stopped', file=sys.stderr,
              flush=True)
        raise KeyboardInterrupt
    return result


def _recorded(bag: Path) -> Dict[str, int]:
    try:
        info = json.loads((bag / 'recording.json').read_text())
    except (OSError, ValueError):
        return {}
    return {t.lstrip('/'): int(v.get('written', 0)) for t, v in info.get('topics', {}).items()}


def _finish(args, balls, counts, cameras, codes, wall, log_dir, plot_data,
            real_time_factor=math.nan):
    ok = all(c == 0 for c in codes.values()) and len(balls) >= args.balls
    print()
    print(summary_tables(balls, cameras))
    outcomes = outcome_counts(balls)
    returned = outcomes['returned']
    print(f'\n{len(balls)} balls, {returned} returned ({100.0 * returned / max(1, len(balls)):.0f}'
          f' %) in {wall:.1f} s, the world at {real_time_factor:.2f} x real time; node exit '
          f'codes: {codes}')
    bag = Path(args.record).resolve() if args.record else None
    recorded = _recorded(bag) if bag is not None else {}
    topics = {t: {'published': n, 'recorded': recorded.get(t) if bag else None}
              for t, n in sorted(counts.items())}
    if bag is not None:
        print(f'session recorded in {bag}')
        print('| topic | published | recorded |\n|---|---|---|')
        for t, v in topics.items():
            print(f'| {t} | {v["published"]} | {v["recorded"]} |')
    if args.plot:
        from pp_bringup.demo_plot import plot_session
        plot_session(plot_data, args.plot)
        print(f'plot written to {args.plot}')
    per_ball = [{k: v for k, v in b.items() if not k.startswith('_')}
                for _, b in sorted(balls.items())]
    for b in per_ball:
        b['fused_states'] = b.get('fused', 0)
        b.setdefault('strike_error_mm', None)
        b.setdefault('landing_error_mm', None)
    estimates = [b['racket_estimate'] for b in per_ball if b.get('racket_estimate')]
    if estimates and not estimates[-1].get('enabled'):
        print('racket identification off: the planner assumed the nominal racket')
    elif estimates:
        e = estimates[-1]
        print(f'racket identified after {len(balls)} balls: k_e {e["k_e"]:.3f}, k_e_slope '
              f'{e["k_e_slope"]:+.4f} s/m, k_v {e["k_v"]:.3f} ({e["strikes_used"]:.0f} '
              f'strikes used, {e["strikes_refused"]:.0f} refused)')
    return {'ok': ok, 'balls': len(balls), 'returned': returned, 'outcomes': outcomes,
            'racket_identification': estimates[-1] if estimates else None,
            'per_ball': per_ball, 'bag': str(bag) if bag else None, 'topics': topics,
            'wall_s': wall, 'real_time_factor': real_time_factor, 'exit_codes': codes,
            'log_dir': str(log_dir),
            'images': bool(args.images)}
