"""The rendered scenes of the vision benchmarks: the rig, the default and the harder scene's
render and detector settings, the exposure positions of a flight's frames and whether the
ball is in a frame (shared by pp_bench.vision and pp_bench.vision_search)."""

from dataclasses import replace
from typing import List, Tuple

import numpy as np

from pp_sim.flight_samples import sample_truth
from pp_sim.render import hard_scene, RenderConfig
from pp_vision.detector_config import DetectorConfig
from pp_vision.search.presets import detector_config as preset_detector_config

RIG_FILE = 'rigs/paper000.yaml'
EXPOSURE_SAMPLES = 5                #: truth positions per exposure (the renderer resamples)
END_X = -0.5                        #: a flight is followed until the ball is behind this x [m]
SCENES = ('default', 'hard')        #: the rendered scenes
BALLS = ('orange', 'white')         #: ball colours of the harder scene
#: Detector options for a fixed camera in a scene that changes (exposure, people), on top of
#: the ball's preset: the exposure gain against the background, a rolling refresh of 16 rows
#: per search frame (the whole background every 64 of them), tracks that move
#: less than 6 px over 4 frames (1.5 px a frame; a ball in flight moves more) dropped as
#: static, unmixing weight only for a ball shading of at least 0.3 and for a difference
#: from the background within 0.4 of the plane of the background and the ball colour (not a
#: person over a stale background), search candidates that were within 3 px of where they
#: are in the previous frame and tracks moving less than 3 px a frame
#: dropped (the ball in flight moves at least 4.4 px a frame in these flights). Chosen on
#: seed 1 (1200 frames a ball); the benchmark runs seed 0.
HARD_SCENE_DETECTOR = dict(bg_gain_compensation=True, bg_roll_rows=16, static_track_frames=4,
                           static_track_px=6.0, min_shading=0.3, max_colour_residual=0.4,
                           min_motion_px=3.0)
#: Per ball, on top of :data:`HARD_SCENE_DETECTOR`: the white ball over the grey floor is
#: along the background's colour, where the unmixing cannot tell coverage from shading: a
#: pixel 40 DN brighter along the ball colour counts as covered (its shaded side is then
#: not lost; the orange ball does better without). Chosen on seed 1 and on the half-size
#: frames of seed 3 (15 DN: the same on seed 1, 4 % less recall on those).
HARD_SCENE_BALL = {'white': dict(brightness_saturation=40.0), 'orange': {}}


def scene_settings(scene: str = 'default', ball: str = 'orange', scale: float = 1.0,
                   clutter: bool = True) -> Tuple[RenderConfig, DetectorConfig]:
    """Render and detector settings of a scene: the default one (orange ball, the default
    detector) or ``hard`` with a ``white`` or ``orange`` ball and that ball's preset."""
    if scene not in SCENES:
        raise ValueError(f'scene: expected one of {", ".join(SCENES)}, got {scene!r}')
    if scene == 'default':
        det = DetectorConfig()
        render = RenderConfig(scale=scale, clutter=clutter)
    else:
        if ball not in BALLS:
            raise ValueError(f'ball: expected one of {", ".join(BALLS)}, got {ball!r}')
        options = {**HARD_SCENE_DETECTOR, **HARD_SCENE_BALL[ball]}
        det = replace(preset_detector_config(ball), **options)
        render = hard_scene(ball, scale=scale, clutter=clutter)
    return render, (det.scaled(scale) if scale != 1.0 else det)


def flight_frames(serve, fps: float, exposure: float,
                  rng: np.random.Generator) -> List[np.ndarray]:
    """(S, 3) exposure positions of each camera frame of one flight (random frame phase)."""
    traj = serve.trajectory
    period = 1.0 / fps
    half = 0.5 * exposure
    mids = np.arange(traj.t[0] + half + rng.uniform(0.0, period), traj.t[-1] - half, period)
    offsets = np.linspace(-half, half, EXPOSURE_SAMPLES)
    out = []
    for t in mids:
        p, _, _ = sample_truth(traj, t + offsets)
        if p[EXPOSURE_SAMPLES // 2, 0] < END_X:
            break
        out.append(p)
    return out


def frame_class(res, width: int, height: int) -> str:
    """'visible', 'partial' (centre outside the image, part of the ball inside) or 'absent'."""
    if res.visible:
        return 'visible'
    c = res.center_uv
    if np.all(np.isfinite(c)) and not res.occluded:
        reach = res.radius_px + 0.5 * res.blur_px
        if (-0.5 - reach < c[0] < width - 0.5 + reach
                and -0.5 - reach < c[1] < height - 0.5 + reach):
            return 'partial'
    return 'absent'
