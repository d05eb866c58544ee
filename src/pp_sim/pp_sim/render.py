"""Camera image generator of the simulator: a shaded, motion-blurred ball over a static scene.

Per camera the background (room, table with its lines, net, clutter: :mod:`pp_sim.scene`) is
ray-cast once by :mod:`pp_sim.raycast` and darkened by vignetting; a per-pixel ray table and a
few frames of sensor noise are made once too.
Each frame then costs a copy of the background, the ball drawn in a small patch around its
streak, and the noise added at a random offset.

The ball is drawn exactly as the camera model sees it: each patch pixel's ray is tested against
the sphere at every sub-position of the exposure, so off-axis stretching and lens distortion
come out right; the silhouette is antialiased over one pixel, the surface Lambert-shaded with a
Blinn-Phong highlight, and the sub-positions averaged (alpha-composited over the background)
for motion blur.

Options, all off by default (the default scene is unchanged by them), make the harder scene
(:func:`hard_scene`): white and orange static objects and lamp reflections on the table
(:mod:`pp_sim.scene`), moving people with swinging arms and rackets drawn on each frame
(:mod:`pp_sim.distractors`), exposure that drifts and steps over a sequence, and JPEG
compression of the noisy frame.
"""

from dataclasses import dataclass, field
import logging
import math
import time
from typing import Optional, Sequence, Tuple

import cv2
import numpy as np

from pp_sim import distractors, raycast, scene
from pp_vision.camera import BALL_RADIUS, CameraModel

_LOG = logging.getLogger(__name__)

#: Standard orange table-tennis ball [BGR].
BALL_ORANGE_BGR = (0, 115, 250)
#: Paper 000 painted its ball blue (section 2.3); use with ``table_bgr=scene.TABLE_GREEN_BGR``.
BALL_PAPER000_BGR = (205, 110, 25)
#: White table-tennis ball [BGR] (matte plastic, slightly warm).
BALL_WHITE_BGR = (228, 234, 238)

BACKGROUND_SCENE = 'scene'
BACKGROUND_PLAIN = 'plain'


@dataclass
class RenderConfig:
    """Settings of the simulated camera image.

    Attributes:
        ball_bgr: ball albedo [BGR 0-255] (the colour of a fully lit, non-highlight point).
        ball_radius: [m].
        noise_sigma: per-pixel, per-channel Gaussian sensor noise [DN]; 0 turns it off.
        n_blur_samples: least number of ball sub-positions across the exposure.
        max_blur_samples: most sub-positions; more are taken so they are at most
            ``blur_step_px`` apart in the image.
        blur_step_px: largest image spacing of sub-positions [px].
        clutter: robot, player and distracting objects in the background.
        background: ``scene`` (ray-cast room and table) or ``plain`` (uniform ``plain_bgr``).
        plain_bgr: colour of the plain background [BGR].
        table_bgr: playing-surface colour [BGR].
        seed: seed of the background texture and the noise (the Renderer's ``seed`` wins).
        scale: render at this fraction of the calibrated resolution (K scaled), e.g. 0.5 for
            640x512 from a 1280x1024 calibration.
        vignetting: brightness lost in the image corners, in [0, 1).
        shading: shade the ball (Lambert + highlight); off gives a flat ``ball_bgr`` disc.
        ambient: share of non-directional light on the ball, in [0, 1].
        specular: highlight strength, in [0, 1].
        shininess: Blinn-Phong exponent of the highlight.
        light_dir: direction toward the main light, table frame.
        occlusion: hide the ball behind the table top and dim it behind the net.
        net_transmission: share of the ball seen through the net mesh.
        n_noise_frames: precomputed noise frames to draw offsets from.
        supersample: ray-casting samples per pixel along each axis for the background.
        extra_objects: static primitives added to the scene (:data:`scene.HARD_OBJECTS`).
        table_gloss: lamp reflections on the playing surface, in [0, 1].
        people: people drawn on every frame, moving (:mod:`pp_sim.distractors`).
        jpeg_quality: JPEG-compress each frame at this quality (1-100; 0: no compression).
        gain_drift: amplitude of a slow sinusoidal drift of the exposure (share, e.g. 0.04).
        gain_drift_period: period of that drift [s].
        gain_step: largest exposure step (share): the exposure jumps to a new random level
            in ``1 +- gain_step`` every ``gain_step_interval`` seconds.
        gain_step_interval: time between exposure steps [s].
    """

    ball_bgr: Tuple[int, int, int] = BALL_ORANGE_BGR
    ball_radius: float = BALL_RADIUS
    noise_sigma: float = 2.0
    n_blur_samples: int = 8
    max_blur_samples: int = 64
    blur_step_px: float = 1.0
    clutter: bool = True
    background: str = BACKGROUND_SCENE
    plain_bgr: Tuple[int, int, int] = (80, 80, 80)
    table_bgr: Tuple[int, int, int] = scene.TABLE_BLUE_BGR
    seed: int = 0
    scale: float = 1.0
    vignetting: float = 0.25
    shading: bool = True
    ambient: float = 0.45
    specular: float = 0.35
    shininess: float = 24.0
    light_dir: Tuple[float, float, float] = scene.LIGHT_DIR
    occlusion: bool = True
    net_transmission: float = 0.55
    n_noise_frames: int = 2
    supersample: int = 1
    extra_objects: Tuple = ()
    table_gloss: float = 0.0
    people: Tuple = ()
    jpeg_quality: int = 0
    gain_drift: float = 0.0
    gain_drift_period: float = 4.0
    gain_step: float = 0.0
    gain_step_interval: float = 1.5

    def __post_init__(self) -> None:
        """Check ranges; ValueError names the field."""
        for key in ('ball_bgr', 'plain_bgr', 'table_bgr'):
            val = getattr(self, key)
            if len(val) != 3 or not all(0 <= c <= 255 for c in val):
                raise ValueError(f'{key}: expected three values in [0, 255], got {val!r}')
        checks = {
            'ball_radius': self.ball_radius > 0.0,
            'noise_sigma': self.noise_sigma >= 0.0,
            'n_blur_samples': int(self.n_blur_samples) >= 1,
            'max_blur_samples': int(self.max_blur_samples) >= int(self.n_blur_samples),
            'blur_step_px': self.blur_step_px > 0.0,
            'background': self.background in (BACKGROUND_SCENE, BACKGROUND_PLAIN),
            'scale': self.scale > 0.0,
            'vignetting': 0.0 <= self.vignetting < 1.0,
            'ambient': 0.0 <= self.ambient <= 1.0,
            'specular': 0.0 <= self.specular <= 1.0,
            'shininess': self.shininess > 0.0,
            'net_transmission': 0.0 <= self.net_transmission <= 1.0,
            'n_noise_frames': int(self.n_noise_frames) >= 1,
            'supersample': int(self.supersample) >= 1,
            'table_gloss': 0.0 <= self.table_gloss <= 1.0,
            'jpeg_quality': 0 <= int(self.jpeg_quality) <= 100,
            'gain_drift': 0.0 <= self.gain_drift < 1.0,
            'gain_drift_period': self.gain_drift_period > 0.0,
            'gain_step': 0.0 <= self.gain_step < 1.0,
            'gain_step_interval': self.gain_step_interval > 0.0,
        }
        for key, ok in checks.items():
            if not ok:
                raise ValueError(f'{key}: out of range, got {getattr(self, key)!r}')
        if not np.linalg.norm(self.light_dir) > 0.0:
            raise ValueError('light_dir: must be non-zero')


@dataclass
class RenderResult:
    """One rendered frame and the ground truth that goes with it.

    Attributes:
        image: (H, W, 3) uint8 BGR.
        center_uv: (2,) true projection of the ball centre at mid-exposure [px]; NaN when the
            ball is behind the camera.
        visible: centre in front of the camera, inside the image and not hidden by the table
            top or the net tape.
        radius_px: apparent radius of the ball at mid-exposure [px] (NaN behind the camera).
        blur_px: length of the projected centre's path over the exposure [px].
        occluded: the table top or the net tape hides the ball centre at mid-exposure.
        info: diagnostics (``n_samples``: sub-positions drawn; ``gain``: the exposure
            factor of the frame; ``t``: its time [s]).
    """

    image: np.ndarray
    center_uv: np.ndarray
    visible: bool
    radius_px: float
    blur_px: float
    occluded: bool = False
    info: dict = field(default_factory=dict)


def exposure_positions(position: Sequence[float], velocity: Sequence[float],
                       exposure: float, n: int = 2) -> np.ndarray:
    """(n, 3) ball positions evenly spread over an exposure centred on ``position``.

    Straight-line motion at ``velocity`` [m/s] over ``exposure`` [s]; enough for a frame.
    """
    p = np.asarray(position, dtype=np.float64).reshape(3)
    v = np.asarray(velocity, dtype=np.float64).reshape(3)
    s = np.linspace(-0.5, 0.5, max(int(n), 1)) if n > 1 else np.zeros(1)
    return p[None, :] + (s * exposure)[:, None] * v[None, :]


def no_ball_path(camera: CameraModel) -> np.ndarray:
    """A ball position [m] 10 m behind ``camera`` (1x3, a one-sample exposure path): the
    renderer draws a frame without the ball."""
    return (camera.center - 10.0 * camera.R_table_from_cam[:, 2])[None]


def vignetting_map(width: int, height: int, strength: float) -> np.ndarray:
    """(H, W) float32 gain falling from 1 at the centre to 1 - strength in the corners."""
    u = (np.arange(width) - (width - 1) / 2.0) / ((width - 1) / 2.0 or 1.0)
    v = (np.arange(height) - (height - 1) / 2.0) / ((height - 1) / 2.0 or 1.0)
    r2 = (u[None, :] ** 2 + v[:, None] ** 2) / 2.0
    return (1.0 - strength * r2 * (0.6 + 0.4 * r2)).astype(np.float32)


def _resample(points: np.ndarray, n: int) -> np.ndarray:
    """Ball centres at the midpoints of ``n`` equal slices of the exposure.

    The midpoint rule keeps the streak's intensity profile that of the continuous exposure
    (a disc swept uniformly along the path), rather than over-weighting its two ends.
    """
    return _interpolate(points, (np.arange(n) + 0.5) / n)


def _interpolate(points: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation of evenly timed ``points`` at fractions ``tau``."""
    s = points.shape[0]
    if s == 1:
        return np.repeat(points, tau.shape[0], axis=0)
    f = tau * (s - 1)
    i = np.clip(np.floor(f).astype(int), 0, s - 2)
    w = (f - i)[:, None]
    return points[i] * (1.0 - w) + points[i + 1] * w


class Renderer:
    """Image generator for one camera; see the module docstring.

    Args:
        camera: calibrated camera; rendering uses ``camera.scaled(config.scale)``.
        config: render settings (defaults if None).
        seed: seed for texture and noise; overrides ``config.seed`` when given.
    """

    def __init__(self, camera: CameraModel, config: Optional[RenderConfig] = None,
                 seed: Optional[int] = None) -> None:
        """Precompute background, vignetting, pixel rays and noise for ``camera``."""
        self.config = config or RenderConfig()
        cfg = self.config
        self.seed = int(cfg.seed if seed is None else seed)
        self.camera = camera.scaled(cfg.scale) if cfg.scale != 1.0 else camera
        cam = self.camera
        H, W = cam.height, cam.width
        self._rng = np.random.default_rng(self.seed)
        self._dirs = raycast.pixel_directions(cam)
        # the widest angle of any pixel's ray from the optical axis [rad]: a ball farther
        # off the axis than this (less its angular radius) covers no pixel
        self._max_ray_angle = float(np.arccos(np.clip(np.min(self._dirs[..., 2]), -1.0, 1.0)))
        self.vignette = vignetting_map(W, H, cfg.vignetting)
        self._depth: Optional[np.ndarray] = None
        if cfg.background == BACKGROUND_PLAIN:
            bg = np.empty((H, W, 3), dtype=np.float32)
            bg[:] = cfg.plain_bgr
        else:
            scfg = scene.SceneConfig(clutter=cfg.clutter, table_bgr=cfg.table_bgr,
                                     light_dir=cfg.light_dir, supersample=cfg.supersample,
                                     extra_objects=tuple(cfg.extra_objects),
                                     table_gloss=cfg.table_gloss)
            t0 = time.perf_counter()
            depth: list = []
            bg = raycast.render_background(cam, scfg, seed=self.seed, directions=self._dirs,
                                           depth=depth if cfg.people else None)
            self._depth = depth[0] if depth else None
            bg = bg.astype(np.float32)
            _LOG.debug('background of %s at %dx%d in %.2f s', cam.name, W, H,
                       time.perf_counter() - t0)
        bg *= self.vignette[:, :, None]
        self.background = np.clip(bg + 0.5, 0, 255).astype(np.uint8)
        self._pad = 64
        self._noise_pos: list = []
        self._noise_neg: list = []
        if cfg.noise_sigma > 0.0:
            for _ in range(int(cfg.n_noise_frames)):
                n = self._rng.normal(0.0, cfg.noise_sigma, size=(H + self._pad, W + self._pad, 3))
                n = np.clip(np.rint(n), -255, 255)
                self._noise_pos.append(np.maximum(n, 0).astype(np.uint8))
                self._noise_neg.append(np.maximum(-n, 0).astype(np.uint8))
        light = np.asarray(cfg.light_dir, dtype=np.float64)
        self._light_cam = cam.R_cam_from_table @ (light / np.linalg.norm(light))
        self._albedo = np.asarray(cfg.ball_bgr, dtype=np.float64)
        self._focal = math.sqrt(cam.fx * cam.fy)
        self.frame_index = 0

    # ------------------------------------------------------------------ exposure
    def gain(self, t: float) -> float:
        """Exposure factor at time ``t`` [s]: the drift times the level of the last step."""
        cfg = self.config
        g = 1.0 + cfg.gain_drift * math.sin(2.0 * math.pi * t / cfg.gain_drift_period)
        if cfg.gain_step > 0.0:
            k = int(math.floor(t / cfg.gain_step_interval))
            if k != 0:
                u = np.random.default_rng([self.seed, k & 0x7FFFFFFF]).uniform(-1.0, 1.0)
                g *= 1.0 + cfg.gain_step * float(u)
        return g

    # ------------------------------------------------------------------ occlusion
    def _occlusion(self, points: np.ndarray) -> np.ndarray:
        """(n,) share of the ball seen along camera-to-centre segments (table top, net)."""
        out = np.ones(points.shape[0])
        if not self.config.occlusion:
            return out
        c = self.camera.center
        seg = points - c[None, :]
        with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
            s = -c[2] / seg[:, 2]
            q = c[None, :] + s[:, None] * seg
            hit = (s > 0.0) & (s < 1.0)
            hit &= (q[:, 0] >= 0.0) & (q[:, 0] <= scene.TABLE_LENGTH)
            hit &= np.abs(q[:, 1]) <= scene.TABLE_HALF_WIDTH
            out[hit] = 0.0
            s = (scene.NET_X - c[0]) / seg[:, 0]
            q = c[None, :] + s[:, None] * seg
            hit = (s > 0.0) & (s < 1.0)
            hit &= (np.abs(q[:, 1]) <= scene.NET_HALF_LENGTH) & (q[:, 2] >= 0.0)
            hit &= q[:, 2] <= scene.NET_HEIGHT
        tape = hit & (q[:, 2] >= scene.NET_HEIGHT - scene.NET_TAPE)
        out[hit] *= self.config.net_transmission
        out[tape] = 0.0
        return out

    # ------------------------------------------------------------------ frame
    def render(self, positions_over_exposure: np.ndarray,
               out: Optional[np.ndarray] = None, t: Optional[float] = None) -> RenderResult:
        """Render one frame.

        Args:
            positions_over_exposure: (S, 3) ball centres [m], table frame, evenly spaced in
                time from the start to the end of the exposure ((3,) or S = 1: static ball).
            out: optional (H, W, 3) uint8 buffer to draw into (else a new array).
            t: time of the frame [s] for the moving people and the exposure changes;
                default: the number of frames rendered before over the camera's fps.

        Returns:
            The image and the ball's ground truth, see :class:`RenderResult`.
        """
        cfg = self.config
        cam = self.camera
        pts = np.asarray(positions_over_exposure, dtype=np.float64)
        if pts.ndim == 1:
            pts = pts[None, :]
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
            raise ValueError('positions_over_exposure: expected shape (S, 3), got '
                             f'{np.shape(positions_over_exposure)}')
        if not np.all(np.isfinite(pts)):
            raise ValueError('positions_over_exposure: values must be finite')
        if out is None:
            img = self.background.copy()
        else:
            if out.shape != self.background.shape or out.dtype != np.uint8:
                raise ValueError(f'out: expected {self.background.shape} uint8, got '
                                 f'{out.shape} {out.dtype}')
            img = out
            np.copyto(img, self.background)

        t_frame = self.frame_index / cam.fps if t is None else float(t)
        self.frame_index += 1
        if cfg.people:
            distractors.draw_people(img, cam, cfg.people, t_frame, self.vignette, self._depth)
        r = cfg.ball_radius
        mid = _interpolate(pts, np.array([0.5]))
        mid_cam = cam.to_camera(mid)[0]
        center_uv = cam.project(mid)[0]
        radius_px = float(cam.apparent_radius(mid, r)[0])
        uv_path = cam.project(pts)
        seg = np.linalg.norm(np.diff(uv_path, axis=0), axis=1)
        blur_px = float(np.sum(seg)) if np.all(np.isfinite(seg)) else math.nan
        occ_mid = float(self._occlusion(mid)[0])
        in_front = mid_cam[2] > r
        visible = bool(in_front and cam.in_image(center_uv[None, :])[0] and occ_mid > 0.0)

        if pts.shape[0] == 1:
            n = 1
        else:
            path = np.sum(seg[np.isfinite(seg)]) if np.any(np.isfinite(seg)) else 0.0
            n = int(np.clip(math.ceil(path / cfg.blur_step_px) + 1, cfg.n_blur_samples,
                            cfg.max_blur_samples))
        sub = _resample(pts, n)
        self._draw_ball(img, sub, r)
        gain = self.gain(t_frame)
        if gain != 1.0:
            cv2.convertScaleAbs(img, dst=img, alpha=gain)

        if self._noise_pos:
            k = int(self._rng.integers(len(self._noise_pos)))
            oy, ox = (int(v) for v in self._rng.integers(0, self._pad + 1, size=2))
            H, W = cam.height, cam.width
            cv2.add(img, self._noise_pos[k][oy:oy + H, ox:ox + W], dst=img)
            cv2.subtract(img, self._noise_neg[k][oy:oy + H, ox:ox + W], dst=img)
        if cfg.jpeg_quality > 0:
            ok, buf = cv2.imencode('.jpg', img, [cv2.IMWRITE_JPEG_QUALITY, int(cfg.jpeg_quality)])
            np.copyto(img, cv2.imdecode(buf, cv2.IMREAD_COLOR))
        info = {'n_samples': n}
        if cfg.people or cfg.gain_drift or cfg.gain_step:
            info.update(gain=gain, t=t_frame)
        return RenderResult(image=img, center_uv=center_uv, visible=visible,
                            radius_px=radius_px, blur_px=blur_px, occluded=occ_mid == 0.0,
                            info=info)

    def _may_cover(self, c: np.ndarray, r: float) -> np.ndarray:
        """Per ball centre ``c`` (k, 3), camera frame, in front of the camera: whether the
        ball (radius ``r``, with the one-pixel antialiasing ramp) can cover a pixel, by its
        angle from the optical axis against the widest pixel ray. A ball near the camera
        plane and off to the side projects far outside the image with an enormous bound:
        drawing it would cost seconds a frame for nothing (the frames then cover no pixel)."""
        dist = np.linalg.norm(c, axis=1)
        off_axis = np.arccos(np.clip(c[:, 2] / dist, -1.0, 1.0))
        alpha = np.arcsin(np.minimum(r / dist, 1.0))
        # 0.01 rad: more than the ramp (half a pixel) of any camera here, with its distortion
        return off_axis - alpha <= self._max_ray_angle + 0.01

    def _draw_ball(self, img: np.ndarray, sub: np.ndarray, r: float) -> None:
        """Composite the ball at sub-positions ``sub`` (n, 3), table frame, into ``img``."""
        cfg = self.config
        cam = self.camera
        n = sub.shape[0]
        weight = self._occlusion(sub)
        c = cam.to_camera(sub)
        ok = (c[:, 2] > r) & (weight > 0.0)
        ok[ok] = self._may_cover(c[ok], r)
        if not np.any(ok):
            return
        c, weight = c[ok], weight[ok]
        uv = cam.project(sub[ok])
        rad = cam.apparent_radius(sub[ok], r)
        dist = np.linalg.norm(c, axis=1)
        # Bound of the stretched ellipse: equal-area radius times sqrt(d / z), plus margin.
        bound = rad * np.sqrt(dist / c[:, 2]) * 1.15 + 2.0
        good = np.isfinite(uv).all(axis=1) & np.isfinite(bound)
        if not np.any(good):
            return
        u0 = int(math.floor(np.min(uv[good, 0] - bound[good])))
        u1 = int(math.ceil(np.max(uv[good, 0] + bound[good]))) + 1
        v0 = int(math.floor(np.min(uv[good, 1] - bound[good])))
        v1 = int(math.ceil(np.max(uv[good, 1] + bound[good]))) + 1
        u0, v0 = max(u0, 0), max(v0, 0)
        u1, v1 = min(u1, cam.width), min(v1, cam.height)
        if u1 <= u0 or v1 <= v0:
            return
        d = self._dirs[v0:v1, u0:u1].reshape(-1, 3).astype(np.float64)
        dot = c @ d.T                                       # (k, P)
        dist2 = (dist * dist)[:, None]
        perp2 = np.maximum(dist2 - dot * dot, 0.0)
        theta = np.arctan2(np.sqrt(perp2), dot)
        alpha = np.arcsin(np.minimum(r / dist, 1.0))[:, None]
        # Pixels per radian near the ball, for a one-pixel antialiasing ramp.
        ppr = (rad / np.tan(alpha[:, 0]))[:, None]
        cov = np.clip(0.5 - (theta - alpha) * ppr, 0.0, 1.0) * weight[:, None]
        if cfg.shading:
            ndotv = np.sqrt(np.clip(1.0 - perp2 / (r * r), 0.0, 1.0))
            t = dot - r * ndotv
            light = self._light_cam
            dl = d @ light                                  # (P,)
            cl = c @ light                                  # (k,)
            ndotl = (t * dl[None, :] - cl[:, None]) / r
            half = np.sqrt(np.maximum(2.0 - 2.0 * dl, 1e-12))[None, :]
            ndoth = np.clip((ndotl + ndotv) / half, 0.0, 1.0)
            diffuse = cfg.ambient + (1.0 - cfg.ambient) * np.clip(ndotl, 0.0, 1.0)
            spec = cfg.specular * ndoth ** cfg.shininess
            a_diff = np.sum(cov * diffuse, axis=0) / n
            a_spec = np.sum(cov * spec, axis=0) / n
        else:
            a_diff = np.sum(cov, axis=0) / n
            a_spec = np.zeros_like(a_diff)
        alpha_px = np.sum(cov, axis=0) / n
        if not np.any(alpha_px > 0.0):
            return
        h, w = v1 - v0, u1 - u0
        patch = img[v0:v1, u0:u1].reshape(-1, 3).astype(np.float64)
        vig = self.vignette[v0:v1, u0:u1].reshape(-1, 1)
        ball = (a_diff[:, None] * self._albedo[None, :] + 255.0 * a_spec[:, None]) * vig
        res = patch * (1.0 - alpha_px[:, None]) + ball
        img[v0:v1, u0:u1] = np.clip(res + 0.5, 0, 255).astype(np.uint8).reshape(h, w, 3)


def hard_scene(ball: str = 'white', **overrides) -> RenderConfig:
    """The harder scene's render settings, for a ``white`` or an ``orange`` ball.

    The default cluttered scene plus :data:`scene.HARD_OBJECTS` (white and orange static
    objects), lamp reflections on the table (gloss 0.35), :data:`distractors.HARD_PEOPLE`
    moving, sensor noise of 3 DN, an exposure drifting by 4 % (4 s period) and stepping by
    up to 6 % every 1.5 s, and JPEG compression at quality 85; ``overrides`` replace fields.
    """
    colours = {'white': BALL_WHITE_BGR, 'orange': BALL_ORANGE_BGR}
    if ball not in colours:
        raise ValueError(f'ball: expected white or orange, got {ball!r}')
    values = dict(ball_bgr=colours[ball], extra_objects=scene.HARD_OBJECTS, table_gloss=0.35,
                  people=distractors.HARD_PEOPLE, noise_sigma=3.0, gain_drift=0.04,
                  gain_drift_period=4.0, gain_step=0.06, gain_step_interval=1.5,
                  jpeg_quality=85)
    values.update(overrides)
    return RenderConfig(**values)
