"""The cluttered-frame search on the stream (:class:`pp_vision.search.stream_search.StreamSearch`,
the detector node's ``ball`` mode) as a method of the harder-scene accuracy benchmark.

Each camera gets its own ball calibration (:func:`pp_vision.search.ball_calibration.calibrate`,
what ``pp calibrate ball`` runs) from :data:`CALIBRATION_FRAMES` labelled frames of that
camera, rendered from flights of another seed than the benchmark's (``seed +``
:data:`pp_common.seeds.VISION_SEARCH_CALIBRATION_OFFSET`), the label box the rendered ball
and its blur streak: as
a user would calibrate each camera from a few marked frames before play. The search's time
per frame is kept (:data:`TIMES`) for the table.
"""

import time
from typing import Callable, Dict, List, Tuple

import numpy as np

from pp_common import seeds
from pp_common.config import config_path
from pp_sim.launcher import Launcher
from pp_sim.render import Renderer
from pp_vision.search.ball_calibration import calibrate
from pp_vision.search.presets import preset
from pp_vision.rig import load_rig
from pp_vision.search.stream_search import StreamSearch
from pp_bench.vision_scenes import flight_frames, frame_class, RIG_FILE, scene_settings

#: Labelled frames per camera for its calibration (at most 5).
CALIBRATION_FRAMES = 5
#: The calibration's flights come from this seed offset (never the benchmark's seed).
#: Visible frames skipped between two calibration frames (spread over the flights).
CALIBRATION_STRIDE = 9
#: Row name of the method in the accuracy table.
METHOD = 'cluttered-frame search, stream (5-frame calibration per camera)'
#: Seconds per frame of each camera's search: {camera: [(seconds, tracked)]}.
TIMES: Dict[str, List[Tuple[float, bool]]] = {}


def calibration_frames(camera: str, ball: str, seed: int, stride: int = CALIBRATION_STRIDE
                       ) -> List[Tuple[np.ndarray, Tuple[float, float, float, float]]]:
    """Labelled frames of ``camera``: (image, box (u, v, width, height)) of visible balls
    whole in the image, one in ``stride``."""
    rig = load_rig(str(config_path(RIG_FILE)))
    render_cfg, _ = scene_settings('hard', ball)
    cam = rig[camera]
    renderer = Renderer(cam, render_cfg, seed=seed)
    launcher = Launcher(seed=seed)
    rng = np.random.default_rng(seed + 1)
    out, seen = [], 0
    for _ in range(200):
        for path in flight_frames(launcher.serve(), cam.fps, cam.exposure, rng):
            res = renderer.render(path)
            if frame_class(res, cam.width, cam.height) != 'visible':
                continue
            u, v = res.center_uv
            side = 2.0 * res.radius_px + res.blur_px + 4.0
            if not (side <= u <= cam.width - side and side <= v <= cam.height - side):
                continue
            seen += 1
            if seen % stride == 1 % stride:
                out.append((res.image, (float(u), float(v), side, side)))
                if len(out) == CALIBRATION_FRAMES:
                    return out
    raise RuntimeError(f'calibration frames: {camera} saw too few balls')


class _TimedSearch(StreamSearch):
    """A StreamSearch that keeps its time per frame in :data:`TIMES`."""

    def __init__(self, camera: str, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._times = TIMES.setdefault(camera, [])

    def detect(self, image):
        t0 = time.perf_counter()
        det = super().detect(image)
        self._times.append((time.perf_counter() - t0, det.tracked))
        return det


def search_methods(ball: str, seed: int) -> Dict[str, Callable[[str], StreamSearch]]:
    """{:data:`METHOD`: camera name -> its calibrated StreamSearch} for the benchmark."""
    TIMES.clear()

    def make(camera: str) -> StreamSearch:
        frames = calibration_frames(camera, ball, seed + seeds.VISION_SEARCH_CALIBRATION_OFFSET)
        return _TimedSearch(camera, calibrate(frames, preset(ball)).appearance)
    return {METHOD: make}


def search_speed() -> Dict[str, float]:
    """Mean time per frame [ms] of the searches since :func:`search_methods`: all frames,
    tracked ones, full-frame searches; frames/s over all."""
    t = [x for v in TIMES.values() for x in v]
    if not t:
        return {}
    all_s = np.array([x[0] for x in t])
    tr = np.array([x[0] for x in t if x[1]])
    full = np.array([x[0] for x in t if not x[1]])
    return {'frames': int(all_s.size), 'mean_ms': 1e3 * float(all_s.mean()),
            'tracked_mean_ms': 1e3 * float(tr.mean()) if tr.size else None,
            'search_mean_ms': 1e3 * float(full.mean()) if full.size else None,
            'fps': float(1.0 / all_s.mean())}
