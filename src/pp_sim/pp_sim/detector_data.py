"""Rendered training and validation crops for a small learned ball-heatmap network.

Frames come from the simulator's renderer (:mod:`pp_sim.render`) for the cameras of
``config/rigs/paper000.yaml`` at half size (640x512), in the harder scene
(:func:`pp_sim.render.hard_scene`: white and orange static objects, lamp reflections on the
table, moving people with rackets), along launcher flights (:mod:`pp_sim.launcher`): a few
frames at random times of each serve, for every camera, with a white or an orange ball.
Some frames are rendered with the ball 10 m behind the camera (no ball in them).

Each frame is then changed at random: exposure gain, a white-balance cast, sensor noise,
gamma, brightness and contrast, optional Gaussian blur and JPEG compression; then 2 to 4
crops are cut from it, each from the frame resized by its own factor so that the ball's
radius in the crop lies in :data:`RADIUS_RANGE`, and each flipped left-right at random.
A positive crop holds a ball that is whole in the frame and not hidden, its disc and motion
streak at least :data:`EDGE_MARGIN` px inside the crop; a negative crop is at least
:data:`CLEAR_MARGIN` px clear of any part of a ball (reflected copies in a padded frame
included).

One Renderer is built per camera and ball colour (the ray-cast background is the expensive
part) and kept for the whole call; its sensor noise, JPEG compression and exposure changes
are turned off and done here instead, so that they can change from frame to frame.
"""

from dataclasses import replace
import math
from typing import Dict, List, Optional, Tuple

import cv2
import numpy as np

from pp_common.config import config_path
from pp_sim.flight_samples import sample_truth
from pp_sim.launcher import Launcher
from pp_sim.render import hard_scene, no_ball_path, RenderConfig, Renderer
from pp_vision.rig import load_rig

RIG_FILE = 'rigs/paper000.yaml'
BALLS = ('white', 'orange')         #: ball colours
RENDER_SCALE = 0.5                  #: frames at this fraction of the rig's 1280x1024
MIN_CROP = 32                       #: smallest crop side [px]
RADIUS_RANGE = (1.2, 10.0)          #: ball radius in a positive crop [px] (log-uniform)
SHRINK_RANGE = (0.25, 2.0)          #: resize factor of a frame before cutting
EDGE_MARGIN = 4                     #: least gap between a positive's ball and crop edge [px]
CLEAR_MARGIN = 2.0                  #: least gap between a negative crop and a ball [px]
EXPOSURE_SAMPLES = 5                #: ball positions per exposure (the renderer resamples)
END_X = -0.5                        #: frames are drawn until the ball is behind this x [m]
FRAMES_PER_CAMERA = 8               #: frames rendered per serve and camera
CROPS_PER_FRAME = (2, 4)            #: crops cut from each frame (inclusive range)
POSITIVES_PER_FRAME = 2             #: most positive crops of one frame
NO_BALL_SHARE = 0.15                #: frames rendered without the ball, while negatives lack
PEOPLE_SHARE = 0.7                  #: flights with the moving people drawn
GAIN_RANGE = (0.6, 1.5)             #: exposure gain (log-uniform)
WHITE_BALANCE_RANGE = (0.8, 1.2)    #: per-channel gain of the colour cast
NOISE_SIGMA_RANGE = (0.0, 6.0)      #: Gaussian sensor noise [DN]
GAMMA_RANGE = (0.7, 1.4)            #: gamma (log-uniform)
CONTRAST_RANGE = (0.75, 1.3)        #: contrast factor about mid-grey
BRIGHTNESS_RANGE = (-20.0, 20.0)    #: brightness offset [DN]
BLUR_SHARE = 0.5                    #: frames blurred
BLUR_SIGMA_RANGE = (0.2, 1.2)       #: Gaussian blur [px]
JPEG_QUALITY_RANGE = (40, 95)       #: JPEG quality (inclusive)
_NOISE_PAD = 64                     #: margin of the noise frames for random offsets [px]
_STALL_FRAMES = 2000                #: frames without a new crop before giving up


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    """A draw log-uniform in [lo, hi]."""
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _exposure_paths(serve, fps: float, exposure: float, k: int,
                    rng: np.random.Generator) -> List[np.ndarray]:
    """(S, 3) ball positions [m] over the exposures of ``k`` frames at random times of a
    flight, from launch until the ball is behind :data:`END_X`; half of them of the flight
    mirrored across the table's centre line (y to -y: the scene's table is symmetric)."""
    traj = serve.trajectory
    half = 0.5 * exposure
    behind = np.nonzero(traj.p[:, 0] < END_X)[0]
    t_end = traj.t[behind[0]] if behind.size else traj.t[-1]
    if t_end - half <= traj.t[0] + half:
        return []
    offsets = np.linspace(-half, half, EXPOSURE_SAMPLES)
    mids = np.sort(rng.uniform(traj.t[0] + half, t_end - half, size=k))
    mirror = rng.random(k) < 0.5
    return [sample_truth(traj, t + offsets)[0] * ([1.0, -1.0, 1.0] if m else 1.0)
            for t, m in zip(mids, mirror)]


def _check_arguments(n, seed, crop, positive_share, ball) -> None:
    """ValueError or TypeError naming the bad argument of :func:`rendered_crops`."""
    for key, val in (('n', n), ('seed', seed), ('crop', crop)):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)):
            raise TypeError(f'{key}: expected an integer, got {val!r}')
    if n < 1:
        raise ValueError(f'n: expected at least 1 crop, got {n}')
    if seed < 0:
        raise ValueError(f'seed: expected a non-negative integer, got {seed}')
    if crop < MIN_CROP:
        raise ValueError(f'crop: expected a side of at least {MIN_CROP} px, got {crop}')
    if not 0.0 <= float(positive_share) <= 1.0:
        raise ValueError(f'positive_share: expected a share in [0, 1], got {positive_share!r}')
    if ball not in BALLS + ('both',):
        raise ValueError(f'ball: expected white, orange or both, got {ball!r}')


class _Augment:
    """The per-frame changes of a rendered frame (see the module docstring)."""

    def __init__(self, height: int, width: int, rng: np.random.Generator) -> None:
        """Two frames of unit Gaussian noise, read at random offsets."""
        self.height, self.width = height, width
        shape = (height + _NOISE_PAD, width + _NOISE_PAD, 3)
        self.noise = [rng.standard_normal(shape, dtype=np.float32) for _ in range(2)]

    def __call__(self, img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A changed copy of the (H, W, 3) uint8 BGR frame ``img``."""
        if rng.random() < BLUR_SHARE:
            img = cv2.GaussianBlur(img, (0, 0), float(rng.uniform(*BLUR_SIGMA_RANGE)))
        gains = rng.uniform(*WHITE_BALANCE_RANGE, size=3) * _log_uniform(rng, *GAIN_RANGE)
        f = img.astype(np.float32)
        f *= gains.astype(np.float32)
        sigma = float(rng.uniform(*NOISE_SIGMA_RANGE))
        k = int(rng.integers(len(self.noise)))
        oy, ox = (int(v) for v in rng.integers(0, _NOISE_PAD + 1, size=2))
        f += sigma * self.noise[k][oy:oy + self.height, ox:ox + self.width]
        np.clip(f + 0.5, 0.0, 255.0, out=f)
        out = f.astype(np.uint8)
        gamma = _log_uniform(rng, *GAMMA_RANGE)
        contrast = float(rng.uniform(*CONTRAST_RANGE))
        brightness = float(rng.uniform(*BRIGHTNESS_RANGE))
        x = 255.0 * (np.arange(256) / 255.0) ** gamma
        lut = np.clip((x - 128.0) * contrast + 128.0 + brightness + 0.5, 0, 255)
        out = cv2.LUT(out, lut.astype(np.uint8))
        quality = int(rng.integers(JPEG_QUALITY_RANGE[0], JPEG_QUALITY_RANGE[1] + 1))
        _, buf = cv2.imencode('.jpg', out, [cv2.IMWRITE_JPEG_QUALITY, quality])
        return cv2.imdecode(buf, cv2.IMREAD_COLOR)


def _copies(p: float, length: int, pad: int) -> List[float]:
    """Positions along one axis [px] where a point at ``p`` appears in a frame of ``length``
    pixels padded by ``pad`` on each side with ``cv2.BORDER_REFLECT_101`` (padded pixel
    coordinates; the point itself first, then its mirror images over a few periods, those
    beyond the padding too: a ball there may still reach into it)."""
    out = [p + pad]
    if pad == 0:
        return out
    period = 2 * (length - 1)
    for k in range(-3, 4):
        for q in (p + k * period, -p + k * period):
            if abs(q - p) > 1e-9:
                out.append(q + pad)
    return out


def _rect_gap(u: float, v: float, x0: int, y0: int, side: int) -> float:
    """Distance [px] of the point (u, v) from the pixel square of ``side`` at (x0, y0)
    (pixel-centre coordinates; 0 inside)."""
    du = max(x0 - 0.5 - u, 0.0, u - (x0 + side - 0.5))
    dv = max(y0 - 0.5 - v, 0.0, v - (y0 + side - 0.5))
    return math.hypot(du, dv)


def _resized_window(image: np.ndarray, s: float, x0: int, y0: int, crop: int,
                    pad: Tuple[int, int]) -> Tuple[np.ndarray, float, float]:
    """The ``crop`` x ``crop`` window at (x0, y0) of ``image`` resized by ``s`` and padded by
    ``pad`` (x, y) on each side, and the origin of the window returned [px] in those
    coordinates (within half a pixel of (x0, y0)).

    Only the part of the frame under the window is resized when no padding is needed: an
    area (or linear) resize of a part maps source pixel edges onto output pixel edges as
    the whole frame's does (u' = s (u - start + 0.5) - 0.5), so the window returned starts
    at the whole resized frame's pixel s * start + j0 for an integer j0.
    """
    interp = cv2.INTER_AREA if s < 1.0 else cv2.INTER_LINEAR
    H, W = image.shape[:2]
    if pad == (0, 0):
        xs, ys = int(math.floor(x0 / s)), int(math.floor(y0 / s))
        j0, i0 = int(round(x0 - s * xs)), int(round(y0 - s * ys))
        xe = min(W, xs + int(math.ceil((j0 + crop) / s)) + 3)
        ye = min(H, ys + int(math.ceil((i0 + crop) / s)) + 3)
        part = cv2.resize(image[ys:ye, xs:xe], None, fx=s, fy=s, interpolation=interp)
        if part.shape[0] >= i0 + crop and part.shape[1] >= j0 + crop:
            return part[i0:i0 + crop, j0:j0 + crop], s * xs + j0, s * ys + i0
    small = cv2.resize(image, None, fx=s, fy=s, interpolation=interp)
    if pad != (0, 0):
        small = cv2.copyMakeBorder(small, pad[1], pad[1], pad[0], pad[0],
                                   cv2.BORDER_REFLECT_101)
    return small[y0:y0 + crop, x0:x0 + crop], float(x0), float(y0)


def _cut(image: np.ndarray, centre: np.ndarray, radius: float, reach: float,
         positive: bool, crop: int,
         rng: np.random.Generator) -> Optional[Tuple[np.ndarray, np.ndarray, float]]:
    """One crop of the frame resized at random: (crop image, ball centre in it [px] or NaN,
    ball radius in it [px] or NaN), or None when no window fits.

    Args:
        image: (H, W, 3) uint8 frame.
        centre: (2,) ball centre in the frame [px] (NaN: no ball drawn).
        radius: ball radius in the frame [px].
        reach: radius plus half the motion streak [px]: no negative comes this close.
        positive: cut a window holding the ball, else one clear of it.
        crop: side of the crop [px].
        rng: random generator.
    """
    H, W = image.shape[:2]
    has_ball = bool(np.all(np.isfinite(centre)) and math.isfinite(radius) and radius > 0.0)
    if has_ball:
        lo = max(RADIUS_RANGE[0], SHRINK_RANGE[0] * radius)
        hi = min(RADIUS_RANGE[1], SHRINK_RANGE[1] * radius)
        if lo > hi:
            if positive:
                return None
            lo, hi = SHRINK_RANGE[0] * radius, SHRINK_RANGE[1] * radius
        s = _log_uniform(rng, lo, hi) / radius
    else:
        if positive:
            return None
        s = _log_uniform(rng, *SHRINK_RANGE)
    # the resized frame (as OpenCV sizes it) and its padding up to the crop
    w, h = int(round(W * s)), int(round(H * s))
    px, py = max(0, crop - w), max(0, crop - h)
    wp, hp = w + 2 * px, h + 2 * py
    # resize maps pixel edges onto pixel edges: u' = s (u + 0.5) - 0.5
    balls: List[Tuple[float, float]] = []
    u = v = math.nan
    if has_ball:
        u, v = (s * (float(c) + 0.5) - 0.5 for c in centre)
        balls = [(a, b) for a in _copies(u, w, px) for b in _copies(v, h, py)]
        u, v = balls[0]
    # half a pixel more: the window cut may start half a pixel off the one drawn
    clear = s * reach + CLEAR_MARGIN + 0.5
    edge = s * reach + EDGE_MARGIN + 0.5
    for _ in range(20):
        if positive:
            lo_x = max(0, math.ceil(u - (crop - 1 - edge)))
            hi_x = min(wp - crop, math.floor(u - edge))
            lo_y = max(0, math.ceil(v - (crop - 1 - edge)))
            hi_y = min(hp - crop, math.floor(v - edge))
            if lo_x > hi_x or lo_y > hi_y:
                return None
            x0 = int(rng.integers(lo_x, hi_x + 1))
            y0 = int(rng.integers(lo_y, hi_y + 1))
            others = balls[1:]
        else:
            x0 = int(rng.integers(0, wp - crop + 1))
            y0 = int(rng.integers(0, hp - crop + 1))
            others = balls
        if all(_rect_gap(a, b, x0, y0, crop) > clear for a, b in others):
            break
    else:
        return None
    window, ox, oy = _resized_window(image, s, x0, y0, crop, (px, py))
    c = np.array([u - ox, v - oy] if positive else [math.nan, math.nan], np.float32)
    if rng.random() < 0.5:
        window = window[:, ::-1]
        c[0] = crop - 1 - c[0]
    return np.ascontiguousarray(window), c, (s * radius if positive else math.nan)


def _positive_ball(res, width: int, height: int) -> bool:
    """The ball is in front of the camera, not hidden, and its disc and streak lie whole in
    the frame."""
    if not res.visible or res.occluded or not math.isfinite(res.radius_px):
        return False
    u, v = res.center_uv
    blur = res.blur_px if math.isfinite(res.blur_px) else 0.0
    reach = res.radius_px + 0.5 * blur
    return bool(reach - 0.5 <= u <= width - 0.5 - reach
                and reach - 0.5 <= v <= height - 0.5 - reach)


def rendered_crops(n: int, seed: int, crop: int = 96, positive_share: float = 0.7,
                   ball: str = 'both') -> dict:
    """Rendered crops of the harder scene, with and without a ball, for a ball heatmap.

    See the module docstring for how frames are rendered, changed and cut. The crops come
    in random order; exactly ``round(n * positive_share)`` hold a ball. The same arguments
    give the same crops.

    Args:
        n: number of crops.
        seed: seed of the launcher's serves, the renderers' backgrounds and every random
            choice (non-negative).
        crop: side of the square crops [px], at least :data:`MIN_CROP`.
        positive_share: share of the crops that hold a ball, in [0, 1].
        ball: ``white``, ``orange`` or ``both`` (a colour drawn per serve and camera).

    Returns:
        ``{'images': (n, crop, crop, 3) uint8 BGR, 'centres': (n, 2) float32 ball centre
        (u, v) in the crop [px] (the top-left pixel's centre is (0, 0); NaN without a
        ball), 'radii': (n,) float32 apparent ball radius in the crop [px] (NaN without a
        ball), 'colour': list of n 'white' or 'orange' (the ball colour of the frame)}``.

    Raises:
        ValueError: ``n`` < 1, ``seed`` < 0, ``crop`` < :data:`MIN_CROP`,
            ``positive_share`` outside [0, 1] or an unknown ``ball``, the argument named.
        TypeError: ``n``, ``seed`` or ``crop`` not an integer.
    """
    _check_arguments(n, seed, crop, positive_share, ball)
    n, seed, crop = int(n), int(seed), int(crop)
    colours = BALLS if ball == 'both' else (ball,)
    n_pos = int(round(n * float(positive_share)))
    n_neg = n - n_pos
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])
    rig = load_rig(str(config_path(RIG_FILE)))
    launcher = Launcher(seed=seed)
    configs: Dict[str, Tuple[RenderConfig, RenderConfig]] = {}
    for colour in colours:
        with_people = hard_scene(colour, scale=RENDER_SCALE, noise_sigma=0.0, jpeg_quality=0,
                                 gain_drift=0.0, gain_step=0.0)
        configs[colour] = (with_people, replace(with_people, people=()))
    renderers: Dict[Tuple[str, str], Renderer] = {}
    augment: Optional[_Augment] = None

    images = np.empty((n, crop, crop, 3), dtype=np.uint8)
    centres = np.full((n, 2), np.nan, dtype=np.float32)
    radii = np.full(n, np.nan, dtype=np.float32)
    colour_of: List[str] = []
    pos = neg = stall = 0
    while pos + neg < n:
        serve = launcher.serve()
        for name in rig.names:
            cam = rig[name]
            colour = colours[int(rng.integers(len(colours)))]
            key = (name, colour)
            if key not in renderers:
                # a texture seed of its own per call seed, camera and colour (seeds S and
                # S + 1 share no background)
                index = rig.names.index(name) + len(rig.names) * BALLS.index(colour)
                tex = int(np.random.SeedSequence([seed, index]).generate_state(1)[0] >> 1)
                renderers[key] = Renderer(cam, configs[colour][0], seed=tex)
            renderer = renderers[key]
            # render() reads its config per frame: the people are drawn or not per flight
            renderer.config = configs[colour][0 if rng.random() < PEOPLE_SHARE else 1]
            width, height = renderer.camera.width, renderer.camera.height
            if augment is None:
                augment = _Augment(height, width, rng)
            for path in _exposure_paths(serve, cam.fps, cam.exposure, FRAMES_PER_CAMERA, rng):
                if pos + neg >= n:
                    break
                if neg < n_neg and rng.random() < NO_BALL_SHARE:
                    path = no_ball_path(renderer.camera)
                # the people at a random time of their walk and swing
                res = renderer.render(path, t=float(rng.uniform(0.0, 600.0)))
                whole = _positive_ball(res, width, height)
                stall += 1
                if stall > _STALL_FRAMES:
                    raise RuntimeError(f'rendered_crops: no new crop in {_STALL_FRAMES} '
                                       'rendered frames')
                if not whole and neg >= n_neg:
                    continue
                img = augment(res.image, rng)
                blur = res.blur_px if math.isfinite(res.blur_px) else 0.0
                reach = res.radius_px + 0.5 * blur
                frame_pos = 0
                for _ in range(int(rng.integers(CROPS_PER_FRAME[0], CROPS_PER_FRAME[1] + 1))):
                    left_pos, left_neg = n_pos - pos, n_neg - neg
                    if left_pos + left_neg == 0:
                        break
                    positive = (whole and left_pos > 0 and frame_pos < POSITIVES_PER_FRAME
                                and rng.random() < left_pos / (left_pos + left_neg))
                    if not positive and left_neg == 0:
                        continue
                    got = _cut(img, res.center_uv, res.radius_px, reach, positive, crop, rng)
                    if got is None:
                        continue
                    i = pos + neg
                    images[i], centres[i], radii[i] = got
                    colour_of.append(colour)
                    pos += positive
                    neg += not positive
                    frame_pos += positive
                    stall = 0
    order = rng.permutation(n)
    return {'images': images[order], 'centres': centres[order], 'radii': radii[order],
            'colour': [colour_of[i] for i in order]}
