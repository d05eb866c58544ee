"""`pp bench vision`, detection part: speed and accuracy of the per-camera ball detector.

Frames are rendered by ``pp_sim.render`` for the cameras of ``config/rigs/paper000.yaml``
(1280x1024 unless scaled) along real launcher flights (``pp_sim.launcher``): clutter, motion
blur, shading and sensor noise as the renderer makes them. Compared, in one run:

* ``naive``: paper 000's pipeline (:func:`pp_vision.naive.detect_naive`) on the full
  frame;
* ``naive ROI``: the same on a 200 x 200 window (speed: centred on the true ball; accuracy:
  the paper's tracker, the window centred on the last detection, full frame when lost);
* ``ours search``: :class:`pp_vision.detector.BallDetector`'s full-frame search (the track
  forgotten before each frame; cold: background model too, warm: background kept);
* ``ours``: the same detector tracking along the frame sequences (one detector per camera).

Timings are single-threaded (``cv2.setNumThreads(1)``) and cover the detector call only.

``scene='hard'`` renders the harder scene instead (:func:`pp_sim.render.hard_scene`: white
and orange static objects, lamp reflections on the table, moving people with rackets,
exposure drift and steps, sensor noise, JPEG compression) with a white or an orange ball,
and runs the detector with that ball's preset (:func:`pp_vision.search.presets.detector_config`);
the naive pipeline, which already fails on the default cluttered scene, is left out there.
"""

from dataclasses import replace
import math
import time
from typing import Callable, Dict, List, Optional, Tuple

import cv2
import numpy as np

from pp_common import seeds
from pp_common.config import config_path
from pp_sim.launcher import Launcher
from pp_sim.render import no_ball_path, Renderer
from pp_vision.detector import BallDetector, Detection
from pp_vision.detector_config import DetectorConfig
from pp_vision.naive import detect_naive
from pp_vision.rig import load_rig
from pp_bench.vision_scenes import (BALLS, flight_frames, frame_class, RIG_FILE,
                                    scene_settings, SCENES)

NAIVE_ROI = 200                     #: paper 000's ROI side [px]
GAP_FRAMES = 6                      #: empty frames (no ball) before each flight
#: Harder scene: frames without the ball each camera's detector sees before the first
#: flight, not scored (a fixed camera runs long before play; the rolling refresh of the
#: background goes over the whole image once in 64 frames).
WARMUP_FRAMES = 64


def _latency_stats(lat: List[float]) -> Dict[str, float]:
    """frames/s (from the mean) and latency percentiles [ms]."""
    a = np.asarray(lat, dtype=float)
    if a.size == 0:
        return {'frames': 0, 'fps': math.nan, 'mean_ms': math.nan, 'p50_ms': math.nan,
                'p99_ms': math.nan}
    return {'frames': int(a.size), 'fps': float(1.0 / a.mean()),
            'mean_ms': float(a.mean() * 1e3), 'p50_ms': float(np.percentile(a, 50) * 1e3),
            'p99_ms': float(np.percentile(a, 99) * 1e3)}


def _roi_around(u: float, v: float, width: int, height: int,
                side: int = NAIVE_ROI) -> Tuple[int, int, int, int]:
    """(x, y, w, h) window of ``side`` centred on (u, v), shifted to lie in the image."""
    x = int(round(u - side / 2))
    y = int(round(v - side / 2))
    x = min(max(x, 0), max(width - side, 0))
    y = min(max(y, 0), max(height - side, 0))
    return x, y, side, side


class _NaiveTracker:
    """Paper 000's system: the naive pipeline on a 200 x 200 ROI around the last detection."""

    def __init__(self, config: DetectorConfig, side: int = NAIVE_ROI):
        self.config = config
        self.side = side
        self.last: Optional[Tuple[float, float]] = None

    def detect(self, image: np.ndarray) -> Detection:
        h, w = image.shape[:2]
        if self.last is not None:
            det = detect_naive(image, self.config, _roi_around(*self.last, w, h, self.side))
            if det.found:
                self.last = (det.u, det.v)
                det.tracked = True
                return det
        det = detect_naive(image, self.config)
        self.last = (det.u, det.v) if det.found else None
        return det


def bench_detector_speed(frames: int = 400, seed: int = seeds.VISION_BENCH, scene: str = 'default',
                         ball: str = 'orange') -> Dict[str, object]:
    """Detector latency on rendered 1280x1024 frames of real flights, one thread.

    Frames are consecutive frames of launcher flights in which the ball is visible, cycling
    over the rig's cameras. Each frame goes through every method (in rotating order):
    naive full frame, naive 200 x 200 ROI at the true ball, ours full-frame search (cold:
    :meth:`BallDetector.reset` before each frame; warm: the track dropped, the background
    model kept) and ours tracking (one detector per camera along the sequences).

    Returns:
        ``{'frames', 'seed', 'resolution', 'methods': {name: {frames, fps, mean_ms, p50_ms,
        p99_ms}}, 'tracked_share', 'scene', 'ball'}``; ``ours tracking`` also reports ``ours
        tracked frames`` (latency of the frames the ROI tracker found the ball in). On the
        ``hard`` scene the naive methods are left out.
    """
    cv2.setNumThreads(1)
    rig = load_rig(str(config_path(RIG_FILE)))
    render_cfg, config = scene_settings(scene, ball)
    rng = np.random.default_rng(seed)
    launcher = Launcher(seed=seed)
    renderers = {n: Renderer(cam, render_cfg, seed=seed + i)
                 for i, (n, cam) in enumerate(rig.cameras.items())}
    trackers = {n: BallDetector(config) for n in rig.names}
    cold = BallDetector(config)
    warm = {n: BallDetector(config) for n in rig.names}
    names = ['naive full frame', 'naive 200x200 ROI', 'ours search cold', 'ours search warm',
             'ours tracking']
    if scene != 'default':
        names = names[2:]
    lat: Dict[str, List[float]] = {k: [] for k in names + ['ours tracked frames']}
    done = 0
    k = 0
    width = height = 0
    while done < frames:
        serve = launcher.serve()
        for name in rig.names:
            cam = rig[name]
            renderer = renderers[name]
            tracker = trackers[name]
            width, height = renderer.camera.width, renderer.camera.height
            for path in flight_frames(serve, cam.fps, cam.exposure, rng):
                if done >= frames:
                    break
                res = renderer.render(path)
                if not res.visible:
                    continue
                img = res.image
                u, v = res.center_uv
                roi = _roi_around(u, v, width, height)
                for j in range(len(names)):
                    method = names[(j + k) % len(names)]
                    if method == 'naive full frame':
                        t0 = time.perf_counter()
                        detect_naive(img, config)
                        dt = time.perf_counter() - t0
                    elif method == 'naive 200x200 ROI':
                        t0 = time.perf_counter()
                        detect_naive(img, config, roi)
                        dt = time.perf_counter() - t0
                    elif method == 'ours search cold':
                        cold.reset()
                        t0 = time.perf_counter()
                        cold.detect(img)
                        dt = time.perf_counter() - t0
                    elif method == 'ours search warm':
                        warm[name].reset(keep_background=True)
                        t0 = time.perf_counter()
                        warm[name].detect(img)
                        dt = time.perf_counter() - t0
                    else:
                        t0 = time.perf_counter()
                        det = tracker.detect(img)
                        dt = time.perf_counter() - t0
                        if det.tracked:
                            lat['ours tracked frames'].append(dt)
                    lat[method].append(dt)
                k += 1
                done += 1
            if done >= frames:
                break
    methods = {m: _latency_stats(v) for m, v in lat.items()}
    return {'frames': done, 'seed': seed, 'resolution': f'{width}x{height}',
            'methods': methods, 'scene': scene, 'ball': ball if scene != 'default' else 'orange',
            'tracked_share': len(lat['ours tracked frames']) / max(len(lat['ours tracking']), 1)}


def _accuracy_stats(rows: List[Tuple[str, bool, float, float, bool]]) -> Dict[str, object]:
    """Recall, false detections and centre error of one method.

    ``rows``: (frame class, found, error [px], radius [px], ball disc whole in the image).
    """
    n = len(rows)
    cls = np.array([r[0] for r in rows])
    found = np.array([r[1] for r in rows], bool)
    err = np.array([r[2] for r in rows], float)
    rad = np.array([r[3] for r in rows], float)
    whole = np.array([r[4] for r in rows], bool)
    vis = cls == 'visible'
    absent = cls == 'absent'
    good = vis & found & (err <= 3.0 * rad)
    false = (absent & found) | (vis & found & ~(err <= 3.0 * rad))
    counted = int(np.sum(vis | absent))
    e = err[good]
    ew = err[good & whole]
    eb = err[good & ~whole]

    def q(a, p):
        return float(np.percentile(a, p)) if a.size else math.nan

    def rms(a):
        return float(np.sqrt(np.mean(a ** 2))) if a.size else math.nan

    return {
        'frames': n, 'visible': int(vis.sum()), 'absent': int(absent.sum()),
        'partial': int(np.sum(cls == 'partial')),
        'partial_found': int(np.sum((cls == 'partial') & found)),
        'recall': float(good.sum() / max(vis.sum(), 1)),
        'missed': int(vis.sum() - good.sum()),
        'false': int(false.sum()),
        'false_per_1000': float(1000.0 * false.sum() / max(counted, 1)),
        'err_rms': rms(e), 'err_p50': q(e, 50), 'err_p99': q(e, 99), 'err_max': q(e, 100),
        'err_rms_whole': rms(ew), 'err_rms_border': rms(eb), 'border_hits': int(eb.size),
    }


def bench_detector_accuracy(frames: int = 5000, seed: int = seeds.VISION_BENCH,
                            resolution_scale: float = 1.0,
                            clutter: bool = True, scene: str = 'default',
                            ball: str = 'orange', extra=None) -> Dict[str, object]:
    """Recall, false detections and centre error on rendered frame sequences.

    Consecutive frames of launcher flights (ball at all speeds, bounce included), each flight
    seen by the next camera of the rig in turn after ``GAP_FRAMES`` empty frames, from
    launch until the ball is past the robot; one persistent detector per camera and method,
    so tracking, losses and reacquisition are exercised. Methods: ours, naive full frame,
    naive ROI (paper 000's tracker: a 200 x 200 ROI around its last detection, full frame
    when lost) and the same seeded with the true ball at the first visible frame of each
    flight.
    ``resolution_scale`` renders at that fraction of 1280x1024 and scales the detector
    settings with :meth:`DetectorConfig.scaled`; ``clutter=False`` renders the scene without
    the robot, the player and the distractors (paper 000's conditions, for the naive
    pipeline).

    Frame classes: *visible* (the renderer's ``visible``: centre in the image, not hidden),
    *partial* (centre outside the image but part of the ball or its streak inside: neither
    a miss nor a false detection, reported apart) and *absent*. A detection is a true
    positive on a visible frame within 3 radii of the true mid-exposure centre; false
    detections are finds on absent frames and finds further off on visible ones (per 1000
    visible or absent frames). Centre errors [px] are of true positives, overall and split
    into balls whose disc lies whole in the image and balls cut by its border.
    ``scene='hard'``: the harder scene with a ``ball`` of that colour (only ours is run,
    and the methods of ``extra``: {name: a function of the camera name giving a detector}).
    """
    cv2.setNumThreads(1)
    rig = load_rig(str(config_path(RIG_FILE)))
    render_cfg, config = scene_settings(scene, ball, resolution_scale, clutter)
    rng = np.random.default_rng(seed + 1)
    launcher = Launcher(seed=seed)
    renderers = {n: Renderer(cam, render_cfg, seed=seed + i)
                 for i, (n, cam) in enumerate(rig.cameras.items())}
    methods = {
        'ours': {n: BallDetector(config) for n in rig.names},
        'naive full frame': {n: None for n in rig.names},
        'naive ROI (paper 000)': {n: _NaiveTracker(config) for n in rig.names},
        'naive ROI, seeded': {n: _NaiveTracker(config) for n in rig.names},
    }
    if scene != 'default':
        methods = {'ours': methods['ours']}
        methods.update({m: {n: make(n) for n in rig.names} for m, make in (extra or {}).items()})
        for name, cam in rig.cameras.items():
            for _ in range(WARMUP_FRAMES):
                img = renderers[name].render(no_ball_path(renderers[name].camera)).image
                for dets in methods.values():
                    dets[name].detect(img)
    rows: Dict[str, List] = {m: [] for m in methods}
    tracked = 0
    flights = 0
    done = 0
    t_start = time.perf_counter()
    while done < frames:
        serve = launcher.serve()
        name = rig.names[flights % len(rig.names)]      # each flight seen by one camera
        flights += 1
        cam = rig[name]
        renderer = renderers[name]
        width, height = renderer.camera.width, renderer.camera.height
        # the camera runs before the serve: a few frames without the ball first
        paths = [no_ball_path(renderer.camera)] * GAP_FRAMES
        paths += flight_frames(serve, cam.fps, cam.exposure, rng)
        seeded = False
        for path in paths:
            if done >= frames:
                break
            res = renderer.render(path)
            cls = frame_class(res, width, height)
            u, v = res.center_uv
            r = res.radius_px
            reach = r + 0.5 * res.blur_px
            whole = bool(cls == 'visible' and reach - 0.5 <= u <= width - 0.5 - reach
                         and reach - 0.5 <= v <= height - 0.5 - reach)
            if cls == 'visible' and not seeded and 'naive ROI, seeded' in methods:
                # the paper's tracker given the true ball at the first visible frame
                methods['naive ROI, seeded'][name].last = (float(u), float(v))
                seeded = True
            for m, dets in methods.items():
                det = detect_naive(res.image, config) if dets[name] is None \
                    else dets[name].detect(res.image)
                if m == 'ours' and det.tracked:
                    tracked += 1
                err = math.hypot(det.u - u, det.v - v) if det.found and cls != 'absent' \
                    else math.nan
                rows[m].append((cls, det.found, err, r, whole))
            done += 1
    stats = {m: _accuracy_stats(rr) for m, rr in rows.items()}
    any_rows = rows['ours']
    vis_rows = [x for x in any_rows if x[0] == 'visible']
    return {'frames': done, 'flights': flights, 'seed': seed,
            'resolution_scale': resolution_scale, 'clutter': clutter, 'scene': scene,
            'ball': ball if scene != 'default' else 'orange',
            'resolution': f'{renderers[rig.names[0]].camera.width}x'
                          f'{renderers[rig.names[0]].camera.height}',
            'radius_px_range': [float(min(x[3] for x in vis_rows)),
                                float(max(x[3] for x in vis_rows))] if vis_rows else [],
            'ours_tracked_share': tracked / max(done, 1),
            'seconds': time.perf_counter() - t_start,
            'methods': stats}


def _f(x: float, fmt: str) -> str:
    return '-' if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def format_detector_tables(speed: Dict[str, object], accuracy: Dict[str, object]) -> str:
    """Markdown tables of :func:`bench_detector_speed` and :func:`bench_detector_accuracy`."""
    where = _scene_words(speed)
    lines = [f'Detector speed, {speed["frames"]} frames at {speed["resolution"]}{where}, one '
             f'thread (ROI tracker found the ball in {100.0 * speed["tracked_share"]:.1f} % of '
             'the tracking frames):', '',
             '| method | frames/s | mean [ms] | p50 [ms] | p99 [ms] |', '|---|---|---|---|---|']
    for name, s in speed['methods'].items():
        lines.append(f'| {name} | {_f(s["fps"], ".0f")} | {_f(s["mean_ms"], ".3f")} | '
                     f'{_f(s["p50_ms"], ".3f")} | {_f(s["p99_ms"], ".3f")} |')
    a = accuracy
    first = next(iter(a['methods'].values()))
    scene = 'cluttered scene' if a.get('clutter', True) else 'scene without clutter'
    if a.get('scene', 'default') != 'default':
        scene = _scene_words(a)[2:] + ('' if a.get('clutter', True) else ', without clutter')
    lines += ['', f'Detector accuracy, {a["frames"]} frames at {a["resolution"]}, {scene} '
              f'({a["flights"]} flights over the rig\'s cameras; {first["visible"]} with the '
              f'ball visible, {first["absent"]} without, {first["partial"]} partly outside the '
              f'image; ours tracked {100.0 * a["ours_tracked_share"]:.1f} % of the frames):', '',
              '| method | recall | missed | false / 1000 frames | centre RMS [px] | p50 [px] | '
              'p99 [px] | max [px] | RMS whole ball [px] | RMS cut by border [px] (n) |',
              '|---|---|---|---|---|---|---|---|---|---|']
    for name, s in a['methods'].items():
        lines.append(f'| {name} | {100.0 * s["recall"]:.2f} % | {s["missed"]} | '
                     f'{s["false_per_1000"]:.2f} | {_f(s["err_rms"], ".3f")} | '
                     f'{_f(s["err_p50"], ".3f")} | {_f(s["err_p99"], ".3f")} | '
                     f'{_f(s["err_max"], ".2f")} | {_f(s["err_rms_whole"], ".3f")} | '
                     f'{_f(s["err_rms_border"], ".3f")} ({s["border_hits"]}) |')
    return '\n'.join(lines)


#: Input sizes the learned cue is timed at: a 1920x1080 frame at the cluttered-frame
#: search's resolution (4x area average) and a 1280x1024 rig frame at the tracking
#: detector's ``learned_factor`` 2.
LEARNED_SIZES = ((480, 270), (640, 512))


def bench_learned_cue(reps: int = 40, seed: int = seeds.VISION_BENCH) -> Dict[str, object]:
    """The learned cue's cost per full-frame search, one thread: ``{'model', 'parameters',
    'sizes': {'WxH': {mean_ms, p50_ms, p99_ms}}}`` (random frames: the cost does not depend
    on the content)."""
    from pp_vision.search.learned_cue import LearnedCue
    cv2.setNumThreads(1)
    cue = LearnedCue()
    rng = np.random.default_rng(seed)
    sizes: Dict[str, object] = {}
    for w, h in LEARNED_SIZES:
        img = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        cue.heatmap(img)                    # the first run allocates
        lat = []
        for _ in range(reps):
            t0 = time.perf_counter()
            cue.heatmap(img)
            lat.append(1e3 * (time.perf_counter() - t0))
        a = np.asarray(lat)
        sizes[f'{w}x{h}'] = {'mean_ms': float(a.mean()), 'p50_ms': float(np.percentile(a, 50)),
                             'p99_ms': float(np.percentile(a, 99)), 'runs': reps}
    return {'model': str(cue.path.name), 'parameters': cue.meta.get('parameters'),
            'sizes': sizes}


def format_learned_cue(res: Dict[str, object]) -> str:
    """The learned cue's cost as a table."""
    lines = [f'Learned cue ({res["model"]}, {res["parameters"]} parameters, cv2.dnn, one '
             'thread): cost per full-frame search', '',
             '| input | mean [ms] | p50 [ms] | p99 [ms] |', '|---|---|---|---|']
    for size, m in res['sizes'].items():
        lines.append(f'| {size} | {m["mean_ms"]:.2f} | {m["p50_ms"]:.2f} | {m["p99_ms"]:.2f} |')
    return '\n'.join(lines)


def learned_method(ball: str) -> Callable[[str], BallDetector]:
    """The hard scene's tracking detector for ``ball`` with the learned cue on its searches
    (``learned_model`` the shipped model, the other learned settings their defaults)."""
    from pp_vision.search.learned_cue import DEFAULT_MODEL
    _, config = scene_settings('hard', ball)
    cfg = replace(config, learned_model=DEFAULT_MODEL)
    return lambda camera: BallDetector(cfg)


def _scene_words(res: Dict[str, object]) -> str:
    """', hard scene, white ball (white preset)' for results of the harder scene, else ''."""
    if res.get('scene', 'default') == 'default':
        return ''
    return f', {res["scene"]} scene, {res["ball"]} ball ({res["ball"]} preset)'


def bench_scenes(scene: str = 'default', frames: int = 300, accuracy_frames: int = 5000,
                 clutter: bool = True, seed: int = seeds.VISION_BENCH, print_fn=print,
                 search: bool = True) -> Dict[str, object]:
    """Speed and accuracy on the ``default`` scene, the ``hard`` one (white and orange ball)
    or ``both``; prints the tables with ``print_fn`` and returns the figures. On the hard
    scene, ``search`` adds the cluttered-frame search on the stream, calibrated per camera
    (:mod:`pp_bench.vision_search`).

    JSON keys: ``detector_speed`` and ``detector_accuracy`` for the default scene (as
    before), ``hard_scene: {white|orange: {detector_speed, detector_accuracy}}`` (the hard
    scene's accuracy also with the learned cue on the tracking detector's searches), and
    ``learned_cue`` (:func:`bench_learned_cue`).
    """
    if scene not in SCENES + ('both',):
        raise ValueError(f'--scene {scene}: expected default, hard or both')
    out: Dict[str, object] = {}
    if scene in ('default', 'both'):
        speed = bench_detector_speed(frames=frames, seed=seed)
        acc = bench_detector_accuracy(frames=accuracy_frames, seed=seed, clutter=clutter)
        print_fn(format_detector_tables(speed, acc))
        out.update(detector_speed=speed, detector_accuracy=acc)
    if scene in ('hard', 'both'):
        hard: Dict[str, object] = {}
        from pp_bench.vision_search import search_methods, search_speed
        for ball in BALLS:
            speed = bench_detector_speed(frames=frames, seed=seed, scene='hard', ball=ball)
            extra = {'ours, learned cue on searches': learned_method(ball)}
            if search:
                extra.update(search_methods(ball, seed))
            acc = bench_detector_accuracy(frames=accuracy_frames, seed=seed, clutter=clutter,
                                          scene='hard', ball=ball, extra=extra)
            print_fn('')
            print_fn(format_detector_tables(speed, acc))
            if search:
                acc['search_speed'] = sp = search_speed()
                print_fn(f'\nCluttered-frame search on the stream: {sp["fps"]:.0f} frames/s '
                         f'(mean {sp["mean_ms"]:.2f} ms; tracked {sp["tracked_mean_ms"]:.2f} '
                         f'ms, full frame {sp["search_mean_ms"]:.2f} ms), one thread')
            hard[ball] = {'detector_speed': speed, 'detector_accuracy': acc}
        out['hard_scene'] = hard
    out['learned_cue'] = cue = bench_learned_cue(seed=seed)
    print_fn('')
    print_fn(format_learned_cue(cue))
    return out


def main(argv: Optional[List[str]] = None) -> int:
    """``python -m pp_bench.vision [--scene default|hard|both] [--frames N]
    [--accuracy-frames N] [--json PATH]``: the detector tables alone."""
    import argparse
    parser = argparse.ArgumentParser(prog='python -m pp_bench.vision')
    parser.add_argument('--scene', default='hard', choices=list(SCENES) + ['both'])
    parser.add_argument('--frames', type=int, default=300)
    parser.add_argument('--accuracy-frames', type=int, default=5000)
    parser.add_argument('--json', metavar='PATH')
    args = parser.parse_args(argv)
    res = bench_scenes(args.scene, args.frames, args.accuracy_frames)
    if args.json:
        from pp_common.jsonio import write_json
        write_json(args.json, res)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
