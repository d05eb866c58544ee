"""`pp bench e2e`: the closed loop through the real DDS graph, timed from exposure to goal.

Runs the demo graph (every node a process, Fast DDS on loopback, a private domain) for a
number of balls, once per detection path: `in_camera` (the simulated camera processes
render and detect) and `images` (they publish sensor_msgs/Image; pp_vision's detector
nodes detect). A probe node in this process receives /clock, the detections, the fused
states, the predictions and the strike goals, each with its steady-clock arrival time.

Latency of a message: its arrival minus the steady time at which world time reached the
exposure stamp it carries (every stage keeps the stamp of the frames it came from: the
detection the frame's, the state the fused instant's, the prediction and the goal the
newest state's). World time reaches a stamp when the first /clock message at or past it
arrives; the world ticks every `sim.tick` seconds, so a frame waits up to one tick to
exist, which is counted. States lost: exposure instants at which at least `min_cameras`
cameras published a detection with the ball, without a fused state at that stamp.
CPU per node: user + system time of each process over the run, in % of one core, and the
simulator's (the world and its cameras, which a robot PC does not run) beside the graph's
(every other node). The graph is the demo's without the visualization node.
"""

import bisect
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Dict, List

import numpy as np

from pp_bringup.demo import wait_for_graph, set_world_cameras
from pp_bringup.demo_report import published_detections
from pp_bringup.launch import load_graph, parse_overrides
from pp_bringup.graph_harness import GraphHarness
from pp_common.ros_qos import best_effort, reliable
from pp_common.stamps import from_time, to_ns
from pp_msgs.msg import RefereeResult, StrikeGoal

PATHS = {'in_camera': 'graphs/demo.yaml', 'images': 'graphs/demo_images.yaml'}
STAGES = ['detection', 'state', 'prediction', 'goal']


class TimedProbe:
    """Messages with their steady arrival times, per stage, plus the world clock."""

    def __init__(self, g: GraphHarness):
        from pp_msgs.msg import BallDetection, BallState, PredictedTrajectory
        from rosgraph_msgs.msg import Clock
        self.clock_world: List[float] = []
        self.clock_wall: List[float] = []
        self.got: Dict[str, list] = {s: [] for s in STAGES}
        self.verdicts: list = []
        node = g.node
        node.create_subscription(Clock, '/clock', self._on_clock, reliable(1000))
        for stage, msg_type, topic, qos in [
                ('detection', BallDetection, 'ball/detections', best_effort(5000)),
                ('state', BallState, 'ball/state', reliable(5000)),
                ('prediction', PredictedTrajectory, 'ball/prediction', reliable(5000)),
                ('goal', StrikeGoal, 'strike_goal', reliable(1000))]:
            box = self.got[stage]
            node.create_subscription(msg_type, topic,
                                     lambda m, box=box: box.append((time.monotonic(), m)), qos)
        node.create_subscription(RefereeResult, 'referee/result', self.verdicts.append,
                                 reliable(100))

    def _on_clock(self, msg):
        t = from_time(msg.clock)
        if not self.clock_world or t > self.clock_world[-1]:
            self.clock_world.append(t)
            self.clock_wall.append(time.monotonic())

    def reached(self, stamp: float) -> float:
        """Steady time at which world time reached `stamp` (nan before the first clock)."""
        i = bisect.bisect_left(self.clock_world, stamp)
        return self.clock_wall[i] if i < len(self.clock_wall) else math.nan

    def latencies(self, stage: str) -> np.ndarray:
        """Latency [s] of every message of a stage whose stamp the clock reached."""
        out = []
        for wall, m in self.got[stage]:
            stamp = from_time(m.header.stamp)
            if stage == 'detection' and not m.found:
                continue
            if stage == 'goal' and m.status != StrikeGoal.STATUS_OK:
                continue
            r = self.reached(stamp)
            if not math.isnan(r):
                out.append(wall - r)
        return np.array(out)


def hops(probe: 'TimedProbe') -> Dict[str, np.ndarray]:
    """Per-hop latency [s] on the probe's steady clock, independent of world time: a fused
    state after the last detection of its instant, a prediction after the state it was
    made from (same stamp), a goal after its prediction (same stamp)."""
    last_det: Dict[int, float] = {}
    for wall, m in probe.got['detection']:
        if m.found:
            k = to_ns(m.header.stamp)
            last_det[k] = max(last_det.get(k, wall), wall)
    first = {}
    for stage in ('state', 'prediction'):
        first[stage] = {}
        for wall, m in probe.got[stage]:
            first[stage].setdefault(to_ns(m.header.stamp), wall)
    out = {}
    for name, stage, before in [('detection->state', 'state', last_det),
                                ('state->prediction', 'prediction', first['state']),
                                ('prediction->goal', 'goal', first['prediction'])]:
        x = [wall - before[to_ns(m.header.stamp)] for wall, m in probe.got[stage]
             if to_ns(m.header.stamp) in before
             and (stage != 'goal' or m.status == StrikeGoal.STATUS_OK)]
        out[name] = np.array(x)
    return out


def stats_ms(x: np.ndarray) -> Dict[str, float]:
    """p50, p99 and max [ms] of durations x [s], with their count (nan without any)."""
    if not len(x):
        return {'p50': math.nan, 'p99': math.nan, 'max': math.nan, 'n': 0}
    return {'p50': float(np.percentile(x, 50) * 1e3), 'p99': float(np.percentile(x, 99) * 1e3),
            'max': float(x.max() * 1e3), 'n': int(len(x))}


def _lost_states(probe: TimedProbe, min_cameras: int) -> Dict[str, int]:
    found: Dict[int, set] = {}
    for _, m in probe.got['detection']:
        if m.found:
            found.setdefault(to_ns(m.header.stamp), set()).add(m.header.frame_id)
    fused = {to_ns(m.header.stamp) for _, m in probe.got['state']}
    expected = {k for k, cams in found.items() if len(cams) >= min_cameras}
    return {'expected': len(expected), 'fused': len(expected & fused),
            'lost': len(expected - fused)}


def cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of a process so far (nan when it cannot be read)."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return math.nan


def cpu_start(procs) -> Dict[str, tuple]:
    """Each graph process's CPU time and the steady time now, for :func:`cpu_since`."""
    return {p.spec.name: (cpu_seconds(p.popen.pid), time.monotonic()) for p in procs}


def cpu_since(procs, start: Dict[str, tuple]) -> Dict[str, float]:
    """Each process's CPU since :func:`cpu_start` [fraction of one core]."""
    out = {}
    for p in procs:
        c0, w0 = start.get(p.spec.name, (math.nan, math.nan))
        out[p.spec.name] = (cpu_seconds(p.popen.pid) - c0) / (time.monotonic() - w0)
    return out


def latency_row(label: str, name: str, v: Dict[str, float]) -> str:
    """One markdown row of a latency table: | label | name | p50 | p99 | max | n |."""
    return (f'| {label} | {name} | {v["p50"]:.2f} | {v["p99"]:.2f} | {v["max"]:.2f} | '
            f'{v["n"]} |')


def run_path(path: str, balls: int, sets: List[str], log_dir: Path,
             timeout: float) -> Dict[str, object]:
    """One detection path, `balls` balls; the figures of `--json`'s paths[path]."""
    overrides = parse_overrides(sets)
    overrides.setdefault('sim', {})['n_balls'] = balls
    # the robot's pipeline: the visualization node (an observer) is left out
    specs = [s for s in load_graph(PATHS[path], overrides)
             if s.module != 'pp_viz.viz_node']
    set_world_cameras(specs)
    with GraphHarness(log_dir / path, probe_name='bench_e2e') as g:
        probe = TimedProbe(g)
        wait_for_graph(g, specs, monitors=0)
        cpu0 = cpu_start(g.group.procs)
        g.wait_for(lambda: len(probe.verdicts) >= balls, f'{balls} referee results',
                   timeout=timeout)
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:        # the last goals and states arrive
            g.spin_once(0.02)
        cpu = {name: 100.0 * c for name, c in cpu_since(g.group.procs, cpu0).items()}
        world = probe.clock_world[-1] if probe.clock_world else math.nan
        wall = (probe.clock_wall[-1] - probe.clock_wall[0]) if probe.clock_wall else math.nan
        g.stop()
    published = sum(published_detections([m for _, m in probe.got['detection']]).values())
    topics = {'ball/detections': {'published': published,
                                  'received': len(probe.got['detection'])}}
    for stage, topic in [('state', 'ball/state'), ('prediction', 'ball/prediction'),
                         ('goal', 'strike_goal')]:
        n = len(probe.got[stage])
        topics[topic] = {'published': n, 'received': n}
    shares = cpu_shares(cpu, {s.name: s.module for s in specs})
    returned = sum(1 for r in probe.verdicts if r.outcome == RefereeResult.OUTCOME_RETURNED)
    lost = _lost_states(probe, 2)
    return {'latency_ms': {s: stats_ms(probe.latencies(s)) for s in STAGES},
            'hops_ms': {k: stats_ms(v) for k, v in hops(probe).items()},
            'topics': topics, 'lost_states': lost['lost'], 'states': lost,
            'returned_rate': returned / max(1, len(probe.verdicts)),
            'balls': len(probe.verdicts), 'cpu_percent': cpu, 'cpu_share': shares,
            'real_time_factor': (world - probe.clock_world[0]) / wall
            if probe.clock_world and wall > 0 else math.nan}


#: the simulator's processes (the world and its rendering cameras): what a robot PC does
#: not run
SIMULATOR_MODULES = ('pp_sim.sim_node', 'pp_sim.camera_node')


def cpu_shares(cpu: Dict[str, float], modules: Dict[str, str]) -> Dict[str, float]:
    """The simulator's CPU (world and cameras) beside the graph's (every other node) [%
    of a core], and the simulator's fraction of the two."""
    sim = sum(c for name, c in cpu.items() if modules.get(name) in SIMULATOR_MODULES
              and math.isfinite(c))
    graph = sum(c for name, c in cpu.items() if modules.get(name) not in SIMULATOR_MODULES
                and math.isfinite(c))
    total = sim + graph
    return {'simulator_percent': sim, 'graph_percent': graph,
            'simulator_fraction': sim / total if total > 0 else math.nan}


def bench_e2e(balls: int = 10, paths=('in_camera', 'images'), sets=(),
              log_dir=None, timeout=None) -> Dict[str, object]:
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix='pp-bench-e2e-'))
    out = {'balls': balls, 'paths': {}, 'log_dir': str(log_dir)}
    for path in paths:
        out['paths'][path] = run_path(path, balls, list(sets), log_dir,
                                      timeout or 90.0 + 15.0 * balls)
    return out


def format_e2e(res: Dict[str, object]) -> str:
    lines = ['| path | stage | p50 [ms] | p99 [ms] | max [ms] | messages |',
             '|---|---|---|---|---|---|']
    for path, r in res['paths'].items():
        for s in STAGES:
            lines.append(latency_row(path, f'exposure -> {s}', r['latency_ms'][s]))
    lines += ['', '| path | hop | p50 [ms] | p99 [ms] | max [ms] | messages |',
              '|---|---|---|---|---|---|']
    for path, r in res['paths'].items():
        for hop, v in r['hops_ms'].items():
            lines.append(latency_row(path, hop, v))
    lines += ['', '| path | balls | returned | states lost / expected | real-time factor | '
              'detections published / received |', '|---|---|---|---|---|---|']
    for path, r in res['paths'].items():
        d = r['topics']['ball/detections']
        lines.append(f'| {path} | {r["balls"]} | {100 * r["returned_rate"]:.0f} % | '
                     f'{r["lost_states"]} / {r["states"]["expected"]} | '
                     f'{r["real_time_factor"]:.2f} | {d["published"]} / {d["received"]} |')
    lines += ['', '| path | node | CPU [% of a core] |', '|---|---|---|']
    for path, r in res['paths'].items():
        for name, c in r['cpu_percent'].items():
            lines.append(f'| {path} | {name} | {c:.0f} |')
    lines += ['', '| path | simulator (world, cameras) [% of a core] | graph [% of a core] | '
              "simulator's share |", '|---|---|---|---|']
    for path, r in res['paths'].items():
        sh = r['cpu_share']
        lines.append(f'| {path} | {sh["simulator_percent"]:.0f} | {sh["graph_percent"]:.0f} | '
                     f'{100 * sh["simulator_fraction"]:.0f} % |')
    return '\n'.join(lines)
