"""`pp bench graph`: the perception-to-goal graph alone, without the simulator's load.

Recorded detections are replayed at the timing of their exposure stamps into the real
fusion, predictor and planner processes (the demo graph's, each its own process over Fast
DDS on loopback, in a private domain), with nothing else running: what a robot PC that
receives detections from its cameras does.

* **The detections**: a bag's `ball/detections` (`--bag`), or, without one, a session the
  benchmark records first and keeps in `build/data/graph_bench/`: the simulated world and
  the three in-camera processes of the paper 000 rig, every camera at the row's rate, and
  the recorder (`pp_bag.recorder_node`) taking `ball/detections` only.
* **The replay** (this process): every exposure instant's detections are published
  together when the system clock reaches the instant (the first one 1 s after the graph
  is up, the others at the recorded intervals), each stamped with that time: the nodes run
  on the system clock (`use_sim_time` false), and every latency is a difference of two
  system-clock times.
* **Latency** per stage from the exposure stamp: the middleware's receive time at this
  process's probe of the fused state, the prediction and the STATUS_OK goal, minus their
  stamp (each stage keeps the exposure stamp of the instant it came from).
* **Node time** (`node_ms`): a node's output's source timestamp (when the node published
  it) minus the probe's receive time of its input (the instant's last detection, the
  state, the prediction of the same stamp): its own processing and queueing, plus the
  difference of the two deliveries.
* **Executor**: every node on rclpy's EventsExecutor (`executor` events, as a graph on the
  system clock may run), unless `--set NODE.executor=single`.
* **CPU** per node over the replay (user + system time, fraction of one core), with this
  process's own (`bench`: the replay and the probe share the machine with the graph), and
  **lost**: detections published but not received here (best effort), instants that two or
  more cameras saw with the ball and no fused state came for (`ball/state`); beside them
  ``states_not_predicted``: states from each flight's 10th on with no prediction of their
  stamp (the predictor's declines included: a ball past the hit volume, say).

Rows: `detections_RATE` for each rate of `--rates` (default 169, the paper 000 rig, and
400 as a stress row), and `images_169` (unless `--no-images`): two launcher flights
rendered by the rig's three cameras before the run (640x512 `bayer_rggb8`, every frame
at 169 fps, the ball-less ones between flights too: `rendered_frames`), published by
the replay on `CAMERA/image_raw` (reliable, keep last 20, as the simulated cameras
publish) into the image graph's three `pp_vision.detector_node` processes
(`graphs/demo_images.yaml`) and on through fusion, predictor and planner. Its extra
stage `detection` (exposure -> the detection's receipt here) and node `detector` (the
detection's source time minus the time its instant's frames were out of the replay; CPU:
the three detector processes together).
"""

import math
import os
import threading
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from pp_bench.e2e import cpu_seconds, cpu_since, cpu_start, latency_row, stats_ms
from pp_bench.load_run import rig_at
from pp_bringup.graph_harness import GraphHarness
from pp_bringup.launch import GraphOptions, load_graph
from pp_bringup.paths import repo_root
from pp_bringup.processes import NodeSpec
from pp_common.ros_qos import best_effort, reliable
from pp_common.stamps import time_from_ns, to_ns

GRAPH = 'graphs/demo.yaml'
#: the nodes of the graph measured
NODES = ('fusion', 'predictor', 'planner')
RATES = (169.0, 400.0)
#: balls of a recorded session
SESSION_BALLS = 5
#: [s] from the graph being up to the first replayed instant
LEAD_IN = 1.0
#: [s] after the last instant, for the last outputs
TAIL = 1.5
#: the first states of each flight a prediction is not counted missing for
PREDICTION_FROM_STATE = 10
#: the images row: the demo's image graph (detector nodes), its cameras' rate [Hz] and
#: encoding, the flights rendered, the image queue (as the cameras publish, CAMERAS.md)
IMAGE_GRAPH = 'graphs/demo_images.yaml'
IMAGE_RATE = 169.0
IMAGE_ENCODING = 'bayer_rggb8'
IMAGE_BALLS = 2
IMAGE_DEPTH = 20


def session_bag(rate: float, balls: int = SESSION_BALLS, folder: Optional[Path] = None,
                seed: int = 1, progress=None) -> Path:
    """A bag of `ball/detections` of a simulated session at `rate` [Hz] (recorded once,
    then reused)."""
    folder = Path(folder or repo_root() / 'build' / 'data' / 'graph_bench')
    bag = folder / f'detections_{rate:g}hz_n{balls}_seed{seed}'
    if (bag / 'metadata.yaml').exists():
        return bag
    folder.mkdir(parents=True, exist_ok=True)
    if bag.exists():                    # a session cut short: record it again
        import shutil
        shutil.rmtree(bag)
    rig = rig_at(rate, folder)
    specs = [s for s in load_graph(GRAPH, {'sim': {'n_balls': balls, 'seed': seed}},
                                   GraphOptions(rig=str(rig)))
             if s.module in ('pp_sim.sim_node', 'pp_sim.camera_node')]
    n_cams = sum(s.module == 'pp_sim.camera_node' for s in specs)
    for s in specs:
        if s.module == 'pp_sim.sim_node':
            s.parameters.update(cameras=n_cams)
    if progress:
        progress(f'recording {balls} balls at {rate:g} Hz into {bag}')
    from pp_msgs.msg import RefereeResult
    with GraphHarness(folder / f'logs_{rate:g}hz', probe_name='bench_graph_rec') as g:
        g.start(NodeSpec('recorder', 'pp_bag.recorder_node', parameters={
            'output': str(bag), 'topics': ['/ball/detections'], 'depth': 20000}))
        for s in specs:
            if s.module == 'pp_sim.camera_node':
                g.start(s)
        g.wait_for_publishers('ball/detections', n_cams, timeout=60.0)
        g.wait_for(lambda: g.node.count_subscribers('ball/detections') >= 1,
                   'the recorder on ball/detections', 60.0)
        g.subscribe(RefereeResult, 'referee/result', qos=reliable(100))
        for s in specs:
            if s.module == 'pp_sim.sim_node':
                g.start(s)
        g.wait_for_messages('referee/result', balls, timeout=120.0 + 60.0 * balls)
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            g.spin_once(0.05)
        codes = g.stop()
    if any(codes.values()):
        raise RuntimeError(f'graph bench: the recording session ended with {codes}')
    return bag


def synthetic_detections(rig_path, n_balls: int = 2, rate: float = 169.0,
                         seed: int = 7, scale: float = 0.5) -> List[object]:
    """BallDetection messages of launcher flights seen by every camera of a rig at `rate`
    (the true ball projected, no noise; pixels at `scale` of the rig's resolution, as the
    demo's cameras render and its fusion reads them: vision.yaml `rig_scale`), one exposure
    instant for all cameras; 0.5 s between flights. For tests and a bag-free look at the
    graph."""
    from pp_msgs.msg import BallDetection
    from pp_sim.launcher import Launcher, LauncherConfig
    from pp_vision.rig import load_rig
    rig = load_rig(rig_path)
    launcher = Launcher(LauncherConfig(), seed=seed)
    out, t0, frame = [], 1.0, 0
    for _ in range(n_balls):
        serve = launcher.serve()
        tr = serve.trajectory
        times = np.arange(tr.t[0], tr.t[-1], 1.0 / rate)
        pts = np.array([tr.state_at(t, serve.ball)[0] for t in times])
        for cam in (c.scaled(scale) for c in rig.cameras.values()):
            uv = cam.project(pts)
            for k, (t, (u, v)) in enumerate(zip(times, uv)):
                m = BallDetection(frame_index=frame + k, found=bool(np.all(np.isfinite(
                    (u, v))) and 0 <= u < cam.width and 0 <= v < cam.height))
                if m.found:
                    m.u, m.v, m.radius, m.score = float(u), float(v), 5.0, 1.0
                m.header.stamp = time_from_ns(int(round((t0 + t - tr.t[0]) * 1e9)))
                m.header.frame_id = cam.frame_id
                out.append(m)
        frame += len(times)
        t0 += float(tr.t[-1] - tr.t[0]) + 0.5
    return sorted(out, key=lambda m: to_ns(m.header.stamp))


def load_detections(bag) -> List[object]:
    """The BallDetection messages of a bag, by exposure stamp."""
    from pp_bag.replay import open_bag
    from pp_bag.tools import read_messages
    b = open_bag(bag)
    try:
        msgs = [m for _, m in read_messages(b, 'ball/detections')]
    finally:
        close = getattr(b, 'close', None)
        if close:
            close()
    if not msgs:
        raise ValueError(f'{bag}: no ball/detections in the bag')
    return sorted(msgs, key=lambda m: to_ns(m.header.stamp))


class Probe:
    """The graph's outputs with the middleware's receive and source times [ns]. The
    subscriptions take raw CDR bytes (decoded after the run): a probe that deserializes as
    it goes falls behind, and a reliable reader that falls behind holds its writers up."""

    def __init__(self, g: GraphHarness):
        from pp_msgs.msg import BallDetection, BallState, PredictedTrajectory, StrikeGoal
        self.types = {'detection': BallDetection, 'state': BallState,
                      'prediction': PredictedTrajectory, 'goal': StrikeGoal}
        self.raw: Dict[str, list] = {s: [] for s in self.types}
        for stage, topic, qos in [
                ('detection', 'ball/detections', best_effort(20000)),
                ('state', 'ball/state', reliable(20000)),
                ('prediction', 'ball/prediction', reliable(20000)),
                ('goal', 'strike_goal', reliable(5000))]:
            box = self.raw[stage]
            g.node.create_subscription(
                self.types[stage], topic, lambda m, info, box=box: box.append(
                    (info['received_timestamp'], info['source_timestamp'], m)), qos,
                raw=True)

    @property
    def got(self) -> Dict[str, list]:
        """(received [ns], source [ns], message) per stage, decoded."""
        from rclpy.serialization import deserialize_message
        if not hasattr(self, '_got'):
            self._got = {s: [(rx, src, deserialize_message(b, self.types[s]))
                             for rx, src, b in v] for s, v in self.raw.items()}
        return self._got


def replay_groups(groups: Dict[int, list], late: Optional[list] = None,
                  out: Optional[Dict[int, int]] = None) -> int:
    """Publish each instant's (publisher, message) pairs (keyed by their stamp [ns]) when
    the system clock reaches it, the first `LEAD_IN` from now, the others at the recorded
    intervals, each stamped with that time; returns how many. ``late`` gets each
    instant's publishing delay after its time [s]; ``out`` maps each new stamp [ns] to
    the system time its last message was out [ns]."""
    keys = sorted(groups)
    t0_ns = time.time_ns() + int(LEAD_IN * 1e9)
    sent = 0
    for k in keys:
        ns = t0_ns + (k - keys[0])           # integer nanoseconds: the instants stay exact
        while True:
            left = (ns - time.time_ns()) * 1e-9
            if left <= 0.0:
                break
            time.sleep(left - 0.0005 if left > 0.001 else 0.0)
        for pub, m in groups[k]:
            m.header.stamp = time_from_ns(ns)
            pub.publish(m)
            sent += 1
        done = time.time_ns()
        if late is not None:
            late.append((done - ns) * 1e-9)
        if out is not None:
            out[ns] = done
    return sent


def figures(probe: Probe, sent: int, min_cameras: int = 2,
            images_out: Optional[Dict[int, int]] = None) -> Dict[str, object]:
    """The row's latency, node time and losses (module doc). ``images_out``: an images
    row's time each instant's frames were out [ns] by stamp, for the detectors' stage."""
    from pp_msgs.msg import StrikeGoal
    got = probe.got
    lat = {}
    node = {}
    if images_out is not None:
        lat['detection'] = stats_ms(np.array(
            [(rx - to_ns(m.header.stamp)) * 1e-9 for rx, _, m in got['detection']]))
        node['detector'] = stats_ms(np.array(
            [(src - images_out[to_ns(m.header.stamp)]) * 1e-9
             for _, src, m in got['detection'] if to_ns(m.header.stamp) in images_out]))
    for stage in ('state', 'prediction', 'goal'):
        x = [(rx - to_ns(m.header.stamp)) * 1e-9 for rx, _, m in got[stage]
             if stage != 'goal' or m.status == StrikeGoal.STATUS_OK]
        lat[stage] = stats_ms(np.array(x))
    last_det: Dict[int, int] = {}
    cams: Dict[int, set] = {}
    for rx, _, m in got['detection']:
        if m.found:
            k = to_ns(m.header.stamp)
            last_det[k] = max(last_det.get(k, rx), rx)
            cams.setdefault(k, set()).add(m.header.frame_id)
    state_rx = {}
    for rx, _, m in got['state']:
        state_rx.setdefault(to_ns(m.header.stamp), rx)
    pred_rx = {}
    for rx, _, m in got['prediction']:
        pred_rx.setdefault(to_ns(m.header.stamp), rx)
    for name, stage, before in (('fusion', 'state', last_det),
                                ('predictor', 'prediction', state_rx),
                                ('planner', 'goal', pred_rx)):
        x = [(src - before[to_ns(m.header.stamp)]) * 1e-9 for _, src, m in got[stage]
             if to_ns(m.header.stamp) in before
             and (stage != 'goal' or m.status == StrikeGoal.STATUS_OK)]
        node[name] = stats_ms(np.array(x))
    expected = {k for k, c in cams.items() if len(c) >= min_cameras}
    fused = set(state_rx)
    by_flight: Dict[int, List[int]] = {}
    for _, _, m in got['state']:
        by_flight.setdefault(int(m.trajectory_id), []).append(to_ns(m.header.stamp))
    want = {k for ks in by_flight.values() for k in sorted(ks)[PREDICTION_FROM_STATE - 1:]}
    lost = {'ball/detections': max(0, sent - len(got['detection'])),
            'ball/state': len(expected - fused)}
    # the predictor's own compute per prediction (its message's processing_time)
    compute = stats_ms(np.array([m.processing_time for _, _, m in got['prediction']]))
    return {'latency_ms': lat, 'node_ms': node, 'lost': lost, 'predictor_compute_ms': compute,
            'states_not_predicted': len(want - set(pred_rx)),
            'messages': {s: len(v) for s, v in got.items()}, 'detections_sent': sent,
            'instants_expected': len(expected),
            'goals_ok': sum(1 for _, _, m in got['goal'] if m.status == StrikeGoal.STATUS_OK)}


def run_row(dets: Sequence[object], rig: Path, log_dir: Path,
            sets: Sequence[str] = (), frames: Optional[Sequence[tuple]] = None
            ) -> Dict[str, object]:
    """Replay the detections into the graph, or with ``frames`` (:func:`rendered_frames`)
    the images into the image graph's detector nodes; the row's figures. ``sets``:
    parameter overrides `node.param=value` (as `pp launch --set`)."""
    from pp_bringup.launch import parse_overrides
    from pp_vision.rig import load_rig
    overrides = parse_overrides(list(sets))
    cameras = list(load_rig(rig).cameras)
    detectors = [f'{c}_detector' for c in cameras] if frames is not None else []
    for n in list(NODES) + detectors:
        overrides.setdefault(n, {})['use_sim_time'] = False
        # a robot's graph on the system clock: every node on the EventsExecutor unless
        # `--set NODE.executor=single` (docs/LAUNCH.md, "The executor of a node")
        overrides[n].setdefault('executor', 'events')
    graph = GRAPH if frames is None else IMAGE_GRAPH
    specs = [s for s in load_graph(graph, overrides, GraphOptions(rig=str(rig)))
             if s.name in NODES or s.name in detectors]
    with GraphHarness(log_dir, probe_name='bench_graph') as g:
        probe = Probe(g)
        for s in specs:
            g.start(s)
        g.wait_for(lambda: g.node.count_subscribers('ball/detections') >= 2,
                   'the fusion node on ball/detections', 60.0)
        for topic in ('ball/state', 'ball/prediction', 'strike_goal'):
            g.wait_for_publishers(topic, 1, timeout=60.0)
        if frames is None:
            from pp_msgs.msg import BallDetection
            pub = g.publisher(BallDetection, 'ball/detections', best_effort(1000))
            items = [(to_ns(m.header.stamp), pub, m) for m in dets]
        else:
            from sensor_msgs.msg import Image
            pubs = {c: g.publisher(Image, f'{c}/image_raw', reliable(IMAGE_DEPTH))
                    for c in cameras}
            for c in cameras:
                g.wait_for(lambda c=c: pubs[c].get_subscription_count() >= 1,
                           f'the detector node on {c}/image_raw', 60.0)
            g.wait_for_publishers('ball/detections', len(cameras), timeout=60.0)
            items = [(k, pubs[c], m) for k, c, m in frames]
        groups: Dict[int, list] = {}        # each instant's (publisher, message) pairs
        for k, pub, m in items:
            groups.setdefault(k, []).append((pub, m))
        stop = threading.Event()

        def spin():
            while not stop.is_set():
                g.executor.spin_once(timeout_sec=0.01)
        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
        cpu0 = cpu_start(g.group.procs)
        own0 = (cpu_seconds(os.getpid()), time.monotonic())
        late: List[float] = []
        out_ns: Dict[int, int] = {}
        try:
            sent = replay_groups(groups, late, out_ns)
            time.sleep(TAIL)
        finally:
            stop.set()
            spinner.join(timeout=5.0)
        cpu = cpu_since(g.group.procs, cpu0)
        # this process: the replay and the probe, which share the machine with the graph
        cpu['bench'] = (cpu_seconds(os.getpid()) - own0[0]) / (time.monotonic() - own0[1])
        codes = g.stop()
    out = figures(probe, sent, images_out=out_ns if frames is not None else None)
    if detectors:
        cpu['detector'] = sum(cpu[d] for d in detectors)   # the three together
    out.update(cpu=cpu, exit_codes=codes, replay_late_ms=stats_ms(np.array(late)))
    return out


def rendered_frames(rig_path, n_balls: int = IMAGE_BALLS, seed: int = 7,
                    scale: float = 0.5, encoding: str = IMAGE_ENCODING) -> List[tuple]:
    """(stamp [ns], camera name, sensor_msgs/Image) of launcher flights (0.5 s apart) as
    every camera of a rig renders them (pp_sim.camera_sim.SimCamera, no detector, the
    demo's 640x512 at ``scale`` 0.5 and its frame rate), in ``encoding``: the frames a
    camera driver would publish, every frame of the session, the ball-less ones between
    flights included. Rendered once, before the replay."""
    from pp_common.stamps import to_time
    from pp_sim.camera_sim import SimCamera
    from pp_sim.launcher import Launcher, LauncherConfig
    from pp_sim.render import RenderConfig
    from pp_sim.truth_batch import TruthBatch
    from pp_vision.adapters import bgr_to_image_msg
    from pp_vision.rig import load_rig
    rig = load_rig(rig_path)
    launcher = Launcher(LauncherConfig(), seed=seed)
    flights, t0 = [], 1.0
    for i in range(n_balls):
        serve = launcher.serve()
        tr = serve.trajectory
        ts = np.arange(tr.t[0], tr.t[-1], 0.001)
        states = [tr.state_at(float(t), serve.ball) for t in ts]
        flights.append(TruthBatch(t=t0 + ts - tr.t[0], traj_id=np.full(len(ts), i + 1),
                                  p=[st[0] for st in states], v=[st[1] for st in states]))
        t0 += float(tr.t[-1] - tr.t[0]) + 0.5
    out = []
    for number, (name, cam) in enumerate(rig.cameras.items()):
        sim = SimCamera(cam, RenderConfig(scale=scale), None, seed=number)
        sim.skip_to(1.0)
        wall = 0.0

        def messages(now: float):
            """The frames exposed by world time `now`, as (stamp [ns], camera, Image)."""
            for frame in sim.advance(now, max_frames=10 ** 6, wall=wall):
                stamp = to_time(frame.stamp)
                out.append((to_ns(stamp), name, bgr_to_image_msg(
                    frame.truth.image, stamp, sim.camera.frame_id, encoding)))
        for flight in flights:
            # the gap before the flight: ball-less frames (the truth quiet for long)
            wall += 10.0 * sim.truth_quiet
            messages(float(flight.t[0]))
            sim.add_truth_batch(flight, wall=wall)
            messages(float(flight.t[-1]))
    return out


def bench_graph(rates: Sequence[float] = RATES, bag: Optional[str] = None,
                log_dir: Optional[str] = None, progress=None,
                sets: Sequence[str] = (), images: bool = True) -> Dict[str, object]:
    """The rows (module doc) as a JSON-ready dict: ``{"rows": {ROW: {...}}}``."""
    import tempfile
    log = Path(log_dir or tempfile.mkdtemp(prefix='pp-bench-graph-'))
    out: Dict[str, object] = {'rows': {}, 'log_dir': str(log), 'set': list(sets)}
    for rate in rates:
        if not rate > 0:
            raise ValueError(f'rates must be > 0, got {rate}')
        row = f'detections_{rate:g}'
        source = Path(bag) if bag else session_bag(rate, progress=progress)
        dets = load_detections(source)
        rig = rig_at(rate, log)
        if progress:
            progress(f'{row}: replaying {len(dets)} detections from {source}')
        r = run_row(dets, rig, log / row, sets)
        r['bag'] = str(source)
        out['rows'][row] = r
    if images:
        row = f'images_{IMAGE_RATE:g}'
        rig = rig_at(IMAGE_RATE, log)
        if progress:
            progress(f'{row}: rendering {IMAGE_BALLS} flights ({IMAGE_ENCODING})')
        frames = rendered_frames(rig)
        if progress:
            progress(f'{row}: replaying {len(frames)} frames into the detector nodes')
        out['rows'][row] = run_row([], rig, log / row, sets, frames)
    out['cpu_count'] = os.cpu_count()
    return out


def format_graph(res: Dict[str, object]) -> str:
    """The benchmark's tables."""
    lines = ['| row | stage | p50 [ms] | p99 [ms] | max [ms] | messages |',
             '|---|---|---|---|---|---|']
    for row, r in res['rows'].items():
        for stage, v in r['latency_ms'].items():
            lines.append(latency_row(row, f'exposure -> {stage}', v))
    lines += ['', '| row | node | own time p50 [ms] | p99 [ms] | CPU [% of a core] |',
              '|---|---|---|---|---|']
    for row, r in res['rows'].items():
        for name in r['node_ms']:           # the detectors first on an images row
            v = r['node_ms'][name]
            lines.append(f'| {row} | {name} | {v["p50"]:.2f} | {v["p99"]:.2f} | '
                         f'{100 * r["cpu"].get(name, math.nan):.0f} |')
    lines += [f'| {row} | bench (replay, probe) | - | - | '
              f'{100 * r["cpu"].get("bench", math.nan):.0f} |' for row, r in res['rows'].items()]
    lines += ['', '| row | detections sent | lost: detections | states | states not '
              'predicted | OK goals | replay late p50 / p99 [ms] |',
              '|---|---|---|---|---|---|---|']
    for row, r in res['rows'].items():
        lo, late = r['lost'], r['replay_late_ms']
        lines.append(f'| {row} | {r["detections_sent"]} | {lo["ball/detections"]} | '
                     f'{lo["ball/state"]} of {r["instants_expected"]} | '
                     f'{r["states_not_predicted"]} | {r["goals_ok"]} | '
                     f'{late["p50"]:.2f} / {late["p99"]:.2f} |')
    return '\n'.join(lines)
