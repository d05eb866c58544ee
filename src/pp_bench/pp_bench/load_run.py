"""The load run of ``pp bench reliability``: the simulated graph with every camera at a high
frame rate for minutes of simulated play, recorded; what was lost, how late, memory.

``run_load(minutes, fps)`` starts ``pp launch config/graphs/demo.yaml`` (in-camera
detection: the simulated cameras run the detector core, three cameras of the paper 000 rig
set to ``fps``) with ``--record`` in a private ROS domain with loopback discovery, and a
probe node in this process. It stops the launcher (SIGINT) once the world's ``/clock`` has
passed ``minutes`` of simulated play, then reports:

* **topics**: per topic, *published* where the publishing node counts it itself (each
  camera's frames, one BallDetection each, from its last report line; the fusion node's
  fused states), *received* by the recorder and by the probe (reliable, keep all, on the
  reliable topics), and *recorded*: read back from the bag by the independent reader
  (``mcap``). ``lost_reliable`` sums, over the reliable topics, the most that the publisher
  counted or any subscriber received, less what the bag holds. A publisher's count is that
  of its last periodic report, so messages after it are counted by the subscribers only.
* **latency** [ms, wall clock]: from the world's clock reaching a message's stamp (the
  exposure instant) to the fused state, the prediction and the strike goal; percentiles
  over the whole run, three ways: ``latency_ms`` from the probe taking the ``/clock`` tick
  to the probe taking the message (a Python node on the same machine: its own backlog is
  in the figures), ``latency_received_ms`` the same with the middleware's receive times
  (the probe's backlog left out), ``latency_published_ms`` from the world publishing the
  tick to the node publishing the message (the messages' source timestamps: the graph's
  own latency). ``latency_worst`` gives the largest received latencies of the fused
  states with their stamps (when in the run they came).
* **rss_mb**: each node process's resident memory shortly after the start (once the first
  ball is served, the warm-up done) and just before the stop, and the largest growth.

The world runs slower than real time when the cameras cannot keep up (it waits for them:
nothing is dropped for being late), so ``wall_s`` says how long the run took.
"""

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import Dict, List, Optional

import numpy as np
import yaml

from pp_bringup.paths import repo_root
from pp_common.domains import claim_domain_id

GRAPH = 'config/graphs/demo.yaml'
RIG = 'config/rigs/paper000.yaml'
#: Topics the graph publishes reliably (the QoS of pp_common.ros_qos.STREAM_QOS and
#: RELIABLE_QOS): any loss on these is a fault.
RELIABLE_TOPICS = ('/ball/state', '/ball/prediction', '/strike_goal', '/ball/truth',
                   '/referee/result', '/racket/pose')
#: Reliable topics the probe counts too (the 1 kHz truth is left to the recorder: a Python
#: probe taking it would lag behind and delay its own receive times).
PROBE_TOPICS = ('/ball/state', '/ball/prediction', '/strike_goal', '/referee/result',
                '/racket/pose')
#: Topics whose latency from the exposure instant is measured.
LATENCY_TOPICS = ('/ball/state', '/ball/prediction', '/strike_goal')


def rig_at(fps: float, folder: Path) -> Path:
    """The paper 000 rig with every camera at ``fps`` (a copy in ``folder``)."""
    doc = yaml.safe_load((repo_root() / RIG).read_text())
    for cam in doc['cameras'].values():
        cam['fps'] = float(fps)
    out = folder / f'paper000_{int(fps)}fps.yaml'
    out.write_text(yaml.safe_dump(doc, sort_keys=False))
    return out


def _children(pid: int) -> Dict[int, str]:
    """Node processes started by the launcher ``pid``: {pid: node name}."""
    out = {}
    for d in Path('/proc').iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / 'stat').read_text()
            ppid = int(stat.rsplit(')', 1)[1].split()[1])
            if ppid != pid:
                continue
            args = (d / 'cmdline').read_bytes().split(b'\0')
        except (OSError, ValueError, IndexError):
            continue
        names = [a.decode()[len('__node:='):] for a in args if a.startswith(b'__node:=')]
        out[int(d.name)] = names[0] if names else ' '.join(a.decode() for a in args[:3])
    return out


def _rss_mb(pid: int) -> Optional[float]:
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


class _Probe:
    """A probe node: the world clock's wall times and the receive times of the topics."""

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,
                               ReliabilityPolicy)
        from rosgraph_msgs.msg import Clock
        from pp_common.message_types import import_message
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('load_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.clock_sim: List[float] = []
        self.clock_wall: List[float] = []
        #: the ticks' middleware receive and source times [s, system clock]
        self.clock_recv: List[float] = []
        self.clock_src: List[float] = []
        self.received: Dict[str, int] = {}
        #: per topic (stamp, taken [monotonic], received, published [system clock]) [s]
        self.stamps: Dict[str, List[tuple]] = {t: [] for t in LATENCY_TOPICS}
        best = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(Clock, '/clock', self._on_clock, best)
        keep_all = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)
        types = {'/ball/state': 'pp_msgs/msg/BallState',
                 '/ball/prediction': 'pp_msgs/msg/PredictedTrajectory',
                 '/strike_goal': 'pp_msgs/msg/StrikeGoal',
                 '/referee/result': 'pp_msgs/msg/RefereeResult',
                 '/racket/pose': 'geometry_msgs/msg/PoseStamped'}
        for topic in PROBE_TOPICS:
            self.received[topic] = 0
            self.node.create_subscription(import_message(types[topic]), topic,
                                          self._counter(topic), keep_all)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def _on_clock(self, msg, info):
        self.clock_sim.append(msg.clock.sec + 1e-9 * msg.clock.nanosec)
        self.clock_wall.append(time.monotonic())
        self.clock_recv.append(1e-9 * info['received_timestamp'])
        self.clock_src.append(1e-9 * info['source_timestamp'])

    def _counter(self, topic):
        def cb(msg, info):
            self.received[topic] += 1
            if topic in self.stamps:
                s = msg.header.stamp
                self.stamps[topic].append((s.sec + 1e-9 * s.nanosec, time.monotonic(),
                                           1e-9 * info['received_timestamp'],
                                           1e-9 * info['source_timestamp']))
        return cb

    @property
    def sim_time(self) -> float:
        return self.clock_sim[-1] if self.clock_sim else 0.0

    def latencies_ms(self, topic: str, how: str = 'taken') -> np.ndarray:
        """Wall time from the clock reaching each message's stamp to the message [ms]:
        `how` 'taken' by the probe, 'received' by its middleware, 'published'."""
        ticks, col = {'taken': (self.clock_wall, 1), 'received': (self.clock_recv, 2),
                      'published': (self.clock_src, 3)}[how]
        return latencies_ms(self.clock_sim, ticks,
                            [(m[0], m[col]) for m in self.stamps[topic]])

    def worst(self, topic: str, n: int = 10) -> List[Dict[str, float]]:
        """The `n` largest received latencies of `topic` [ms] with their stamps [s]."""
        return largest_latencies(self.clock_sim, self.clock_recv,
                                 [(m[0], m[2]) for m in self.stamps[topic]], n)

    def close(self):
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        import rclpy
        rclpy.try_shutdown(context=self.context)


def latencies_ms(clock_sim, clock_wall, stamps) -> np.ndarray:
    """Per message, the wall time from the first clock tick at or after its stamp to its
    receipt [ms]: ``clock_sim``/``clock_wall`` the ticks' world and wall times [s],
    ``stamps`` (stamp, wall receive time) pairs [s]; messages stamped after the last tick
    are left out."""
    if len(clock_sim) == 0 or len(stamps) == 0:
        return np.zeros(0)
    cs, cw = np.asarray(clock_sim, float), np.asarray(clock_wall, float)
    order = np.argsort(cs, kind='stable')
    cs, cw = cs[order], cw[order]
    st = np.asarray(stamps, float)
    k = np.searchsorted(cs, st[:, 0] - 1e-9)
    ok = k < len(cs)
    return 1e3 * (st[ok, 1] - cw[k[ok]])


def largest_latencies(clock_sim, clock_wall, stamps, n: int = 10) -> List[Dict[str, float]]:
    """The `n` largest of `latencies_ms(clock_sim, clock_wall, stamps)`, largest first,
    each {"stamp" [s], "ms"}."""
    if len(clock_sim) == 0:
        return []
    last = max(clock_sim)
    kept = [m for m in stamps if m[0] - 1e-9 <= last]       # as latencies_ms leaves out
    lat = latencies_ms(clock_sim, clock_wall, kept)
    return [{'stamp': round(float(kept[i][0]), 3), 'ms': round(float(lat[i]), 1)}
            for i in np.argsort(-lat, kind='stable')[:n]]


def published_counts(log_dir: Path) -> Dict[str, int]:
    """What the publishing nodes counted: BallDetections (each camera's frames, from its
    last report) and fused states."""
    frames = 0
    for log in log_dir.glob('cam_*.log'):
        hits = re.findall(r'(\d+) frames, ball visible', log.read_text())
        frames += int(hits[-1]) if hits else 0
    out = {'/ball/detections': frames}
    fusion = log_dir / 'fusion.log'
    if fusion.exists():
        hits = re.findall(r"'fused': (\d+)", fusion.read_text())
        if hits:
            out['/ball/state'] = int(hits[-1])
    return out


def _recorded(bag: Path) -> Dict[str, int]:
    """Messages per topic in the bag, read with the independent reader (mcap)."""
    from mcap.reader import make_reader
    counts: Dict[str, int] = {}
    for path in sorted(bag.glob('*.mcap')):
        with open(path, 'rb') as f:
            summary = make_reader(f).get_summary()
        if summary is None or summary.statistics is None:
            continue
        for cid, n in summary.statistics.channel_message_counts.items():
            topic = summary.channels[cid].topic
            counts[topic] = counts.get(topic, 0) + n
    return counts


def _percentiles(a: np.ndarray) -> Dict[str, float]:
    if a.size == 0:
        return {'n': 0}
    p = np.percentile(a, [50, 90, 99, 100])
    return {'n': int(a.size), 'p50': float(p[0]), 'p90': float(p[1]), 'p99': float(p[2]),
            'max': float(p[3])}


def run_load(minutes: float = 10.0, fps: float = 200.0, workdir: Optional[Path] = None,
             say=print) -> Dict[str, object]:
    """The load run (module docstring); ``workdir`` keeps the bag and logs (default: a
    temporary folder, removed)."""
    if minutes <= 0 or fps <= 0:
        raise ValueError(f'load: minutes and fps must be > 0, got {minutes}, {fps}')
    tmp = None
    if workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix='pp-load-')
        workdir = Path(tmp.name)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    # a private domain, loopback only, for the graph and the probe (this process)
    domain = claim_domain_id()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env = dict(os.environ)
    rig = rig_at(fps, workdir)
    bag, logs = workdir / 'bag', workdir / 'logs'
    cmd = [sys.executable, '-m', 'pp_bringup.cli', 'launch', str(repo_root() / GRAPH),
           '--rig', str(rig), '--record', str(bag), '--log-dir', str(logs),
           '--stop-timeout', '20']
    probe = _Probe()
    out = open(workdir / 'launch.out', 'w')
    proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT,
                            cwd=str(repo_root()))
    t0 = time.monotonic()
    rss_start: Dict[str, float] = {}
    rss_end: Dict[str, float] = {}
    target = 60.0 * minutes
    last_say = t0
    try:
        while proc.poll() is None and probe.sim_time < target:
            time.sleep(0.5)
            if not rss_start and probe.sim_time > min(5.0, 0.1 * target):
                rss_start = {name: _rss_mb(pid) for pid, name in _children(proc.pid).items()}
            if time.monotonic() - last_say > 60.0:
                last_say = time.monotonic()
                say(f'load: {probe.sim_time / 60.0:.2f} of {minutes:g} simulated minutes '
                    f'after {(last_say - t0) / 60.0:.1f} min')
        if proc.poll() is not None:
            raise RuntimeError(f'load: the launcher exited with {proc.returncode} at '
                               f'{probe.sim_time:.1f} s of simulated play '
                               f'(see {workdir / "launch.out"})')
        rss_end = {name: _rss_mb(pid) for pid, name in _children(proc.pid).items()}
        sim_reached = probe.sim_time
        wall = time.monotonic() - t0
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=120)
        time.sleep(1.0)     # the probe's last deliveries
    finally:
        if proc.poll() is None:
            proc.kill()
        probe.close()
        out.close()
    published = published_counts(logs)
    recorded = _recorded(bag)
    report = _read_recording(bag)
    topics = {}
    lost = 0
    for topic in sorted(set(recorded) | set(published) | set(RELIABLE_TOPICS)):
        row = {'published': published.get(topic),
               'received': report.get(topic, {}).get('received'),
               'probe_received': probe.received.get(topic),
               'recorded': recorded.get(topic, 0),
               'reliable': topic in RELIABLE_TOPICS}
        if row['reliable']:
            # the most that the publisher counted (its last report) or any subscriber got
            had = max(row['published'] or 0, row['probe_received'] or 0, row['received'] or 0)
            row['lost'] = max(int(had) - row['recorded'], 0)
            lost += row['lost']
        topics[topic] = row
    growth = [rss_end[n] - rss_start[n] for n in rss_end
              if rss_end.get(n) is not None and rss_start.get(n) is not None]
    result = {'minutes': sim_reached / 60.0, 'fps': fps, 'cameras': 3, 'wall_s': wall,
              'domain': domain, 'topics': topics, 'lost_reliable': lost,
              'latency_ms': {t: _percentiles(probe.latencies_ms(t)) for t in LATENCY_TOPICS},
              'latency_received_ms': {t: _percentiles(probe.latencies_ms(t, 'received'))
                                      for t in LATENCY_TOPICS},
              'latency_published_ms': {t: _percentiles(probe.latencies_ms(t, 'published'))
                                       for t in LATENCY_TOPICS},
              'latency_worst': probe.worst('/ball/state'),
              'rss_mb': {n: {'start': rss_start.get(n), 'end': rss_end.get(n)}
                         for n in sorted(rss_end)},
              'rss_growth_mb': max(growth) if growth else None}
    if tmp is not None:
        tmp.cleanup()
    return result


def _read_recording(bag: Path) -> Dict[str, Dict[str, int]]:
    """The recorder's own received/written counts (recording.json), {} if absent."""
    import json
    p = bag / 'recording.json'
    if not p.exists():
        return {}
    doc = json.loads(p.read_text())
    return doc.get('topics', doc) if isinstance(doc, dict) else {}


def _mb(x) -> str:
    return '-' if x is None else f'{x:.1f}'


def format_load(load: Dict[str, object]) -> str:
    """The load run's tables: per topic, latency, memory."""
    lines = [f'Load: {load["minutes"]:.2f} simulated minutes, {load["cameras"]} cameras at '
             f'{load["fps"]:.0f} frames/s, in-camera detection, recorded ({load["wall_s"]:.0f} '
             f's of wall time); lost on reliable topics: {load["lost_reliable"]}', '',
             '| topic | reliable | published | received (recorder) | received (probe) | '
             'recorded |', '|---|---|---|---|---|---|']
    for topic, r in load['topics'].items():
        cells = [r.get(k) for k in ('published', 'received', 'probe_received', 'recorded')]
        lines.append(f'| {topic} | {"yes" if r["reliable"] else "no"} | '
                     + ' | '.join('-' if c is None else str(c) for c in cells) + ' |')
    lines += ['', '| latency from the exposure [ms] | measured at | n | p50 | p90 | p99 | max |',
              '|---|---|---|---|---|---|---|']
    ways = (('latency_ms', 'taken by the probe'),
            ('latency_received_ms', 'received (middleware)'),
            ('latency_published_ms', 'published'))
    for key, how in ways:
        for topic, q in load.get(key, {}).items():
            if q.get('n'):
                lines.append(f'| {topic} | {how} | {q["n"]} | {q["p50"]:.1f} | '
                             f'{q["p90"]:.1f} | {q["p99"]:.1f} | {q["max"]:.1f} |')
    if load.get('latency_worst'):
        lines.append('\nlargest received latencies of /ball/state [ms] (stamp [s]): ' + ', '.join(
            f'{w["ms"]:.0f} ({w["stamp"]:.1f})' for w in load['latency_worst']))
    lines += ['', '| node | RSS at start [MB] | RSS at end [MB] |', '|---|---|---|']
    for node, r in load['rss_mb'].items():
        lines.append(f'| {node} | {_mb(r["start"])} | {_mb(r["end"])} |')
    lines.append(f'\nlargest RSS growth: {_mb(load["rss_growth_mb"])} MB')
    return '\n'.join(lines)


def main(argv=None) -> int:
    """``python -m pp_bench.load_run [--minutes M] [--fps F] [--json PATH]``: the load
    run alone (``pp bench reliability`` runs it after its other sections), its tables."""
    import argparse
    from pp_common.cli_errors import check_positive, one_line_errors
    parser = one_line_errors(argparse.ArgumentParser(prog='python -m pp_bench.load_run'))
    parser.add_argument('--minutes', type=float, default=10.0, help='simulated minutes')
    parser.add_argument('--fps', type=float, default=200.0, help='camera frame rate')
    parser.add_argument('--json', metavar='PATH', help='write the figures as JSON')
    args = parser.parse_args(argv)
    try:
        check_positive(args.minutes, '--minutes')
        check_positive(args.fps, '--fps')
    except ValueError as exc:
        parser.error(str(exc))
    result = run_load(args.minutes, args.fps)
    print(format_load(result))
    if args.json:
        from pp_common.jsonio import write_json
        write_json(args.json, result)
    return 1 if result['lost_reliable'] else 0


if __name__ == '__main__':
    raise SystemExit(main())
