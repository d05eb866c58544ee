"""Ray casting and shading of the static scene into one camera's background image.

:func:`render_background` casts a ray through every pixel centre of a camera, through the
camera's own distortion (:func:`pixel_directions`), so table lines and edges land where the
camera model says they do. Each ray takes the nearest of the primitives of
:mod:`pp_sim.scene` or, failing them, the room shell; surfaces are Lambert-shaded under one
directional light, the floor gets the shadows of the table and the objects, the table top
its antialiased lines, the floor and walls a procedural texture, and the net is composited
in front as a translucent plane. Deterministic for a given camera, scene and seed.
"""

from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

from pp_sim.scene import (Box, CEILING_BGR, CENTRE_LINE_WIDTH, EDGE_LINE_WIDTH, FLOOR_Z,
                          LAMP_BGR, NET_HALF_LENGTH, NET_HEIGHT, NET_MESH_ALPHA, NET_MESH_BGR,
                          NET_TAPE, NET_TAPE_BGR, NET_X, Primitive, ROOM_HI, ROOM_LO,
                          scene_primitives, SceneConfig, SKIRTING_BGR, Sphere, TABLE_HALF_WIDTH,
                          TABLE_LENGTH, TABLE_TOP, WALL_BGR)
from pp_vision.camera import CameraModel

Vec3 = Sequence[float]
_EPS = 1e-6
#: Shell face index of the ceiling (0, 1: walls across x and y, 2: floor).
_CEILING = 3


# ---------------------------------------------------------------------- intersections
def _safe_dir(d: np.ndarray) -> np.ndarray:
    """Directions with zero components nudged so divisions stay finite."""
    return np.where(np.abs(d) < 1e-12, 1e-12, d)


def intersect_box(o: np.ndarray, d: np.ndarray, lo: Vec3, hi: Vec3
                  ) -> Tuple[np.ndarray, np.ndarray]:
    """Entry distance (inf on a miss) and entry axis (0, 1, 2) of rays ``o + t d``."""
    inv = 1.0 / _safe_dir(d)
    t1 = (np.asarray(lo) - o) * inv
    t2 = (np.asarray(hi) - o) * inv
    tn = np.minimum(t1, t2)
    tf = np.maximum(t1, t2)
    axis = np.argmax(tn, axis=1)
    t_in = np.max(tn, axis=1)
    t_out = np.min(tf, axis=1)
    hit = (t_out >= t_in) & (t_in > _EPS)
    return np.where(hit, t_in, np.inf), axis


def intersect_sphere(o: np.ndarray, d: np.ndarray, center: Vec3, radius: float) -> np.ndarray:
    """Nearest positive distance to a sphere along unit rays (inf on a miss)."""
    oc = o - np.asarray(center)
    b = np.sum(d * oc, axis=1)
    c = np.sum(oc * oc, axis=-1) - radius * radius
    disc = b * b - c
    with np.errstate(invalid='ignore'):
        t = -b - np.sqrt(disc)
    return np.where((disc > 0.0) & (t > _EPS), t, np.inf)


def intersect_capsule(o: np.ndarray, d: np.ndarray, a: Vec3, b: Vec3,
                      radius: float) -> np.ndarray:
    """Nearest positive distance to a capsule along unit rays (inf on a miss)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ba = b - a
    oa = o - a
    baba = float(ba @ ba)
    bard = d @ ba
    baoa = oa @ ba
    rdoa = np.sum(d * oa, axis=1)
    oaoa = np.sum(oa * oa, axis=-1)
    qa = baba - bard * bard
    qb = baba * rdoa - baoa * bard
    qc = baba * oaoa - baoa * baoa - radius * radius * baba
    h = qb * qb - qa * qc
    out = np.full(d.shape[0], np.inf)
    with np.errstate(invalid='ignore', divide='ignore'):
        t = (-qb - np.sqrt(h)) / qa
        y = baoa + t * bard
    body = (h >= 0.0) & (y > 0.0) & (y < baba) & (t > _EPS)
    out[body] = t[body]
    for end in (a, b):
        ts = intersect_sphere(o, d, end, radius)
        out = np.where(~body & (ts < out), ts, out)
    return out


def _capsule_normal(p: np.ndarray, a: Vec3, b: Vec3, radius: float) -> np.ndarray:
    """Outward normals at points ``p`` on a capsule's surface."""
    a = np.asarray(a, dtype=np.float64)
    ba = np.asarray(b, dtype=np.float64) - a
    h = np.clip((p - a) @ ba / float(ba @ ba), 0.0, 1.0)
    n = p - a - h[:, None] * ba
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def intersect(prim: Primitive, o: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Distance to any primitive along unit rays ``o + t d`` (inf on a miss)."""
    if isinstance(prim, Box):
        return intersect_box(o, d, prim.lo, prim.hi)[0]
    if isinstance(prim, Sphere):
        return intersect_sphere(o, d, prim.center, prim.radius)
    return intersect_capsule(o, d, prim.a, prim.b, prim.radius)


def bounding_sphere(prim: Primitive) -> Tuple[np.ndarray, float]:
    """Centre [m] and radius [m] of a sphere enclosing ``prim``."""
    if isinstance(prim, Box):
        lo, hi = np.asarray(prim.lo, float), np.asarray(prim.hi, float)
        return (lo + hi) / 2.0, float(np.linalg.norm(hi - lo)) / 2.0
    if isinstance(prim, Sphere):
        return np.asarray(prim.center, float), float(prim.radius)
    a, b = np.asarray(prim.a, float), np.asarray(prim.b, float)
    return (a + b) / 2.0, float(np.linalg.norm(b - a)) / 2.0 + prim.radius


def _normal(prim: Primitive, p: np.ndarray, o: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Outward surface normals of ``prim`` at hit points ``p`` of rays ``o + t d``."""
    if isinstance(prim, Box):
        _, axis = intersect_box(o, d, prim.lo, prim.hi)
        n = np.zeros_like(p)
        n[np.arange(p.shape[0]), axis] = -np.sign(d[np.arange(p.shape[0]), axis])
        return n
    if isinstance(prim, Sphere):
        return (p - np.asarray(prim.center)) / prim.radius
    return _capsule_normal(p, prim.a, prim.b, prim.radius)


# ---------------------------------------------------------------------- textures
def _hash2(i: np.ndarray, j: np.ndarray, seed: int) -> np.ndarray:
    """Deterministic pseudo-random values in [0, 1) per integer cell."""
    h = (i.astype(np.int64) * 73856093) ^ (j.astype(np.int64) * 19349663) ^ (seed * 83492791)
    h = (h ^ (h >> 13)) * 1274126177
    return ((h ^ (h >> 16)) & 0xFFFF) / 65536.0


def _box_coverage(p: np.ndarray, half: np.ndarray, a: float, b: float) -> np.ndarray:
    """Share of the footprint [p - half, p + half] inside the interval [a, b]."""
    lo = np.maximum(p - half, a)
    hi = np.minimum(p + half, b)
    return np.clip((hi - lo) / (2.0 * half), 0.0, 1.0)


def _table_line_coverage(x: np.ndarray, y: np.ndarray, fx: np.ndarray,
                         fy: np.ndarray) -> np.ndarray:
    """Antialiased coverage of the edge lines and the centre line on the playing surface."""
    w = EDGE_LINE_WIDTH
    hw = TABLE_HALF_WIDTH
    cov = _box_coverage(y, fy, hw - w, hw)
    cov = np.maximum(cov, _box_coverage(y, fy, -hw, -hw + w))
    cov = np.maximum(cov, _box_coverage(x, fx, 0.0, w))
    cov = np.maximum(cov, _box_coverage(x, fx, TABLE_LENGTH - w, TABLE_LENGTH))
    cl = CENTRE_LINE_WIDTH / 2.0
    cov = np.maximum(cov, _box_coverage(y, fy, -cl, cl))
    return cov


def _floor_colour(x: np.ndarray, y: np.ndarray, base: np.ndarray) -> np.ndarray:
    """Sports-hall floor: long planks with staggered joints and mottled brightness."""
    plank = np.floor(y / 0.14)
    offset = _hash2(plank, plank * 0 + 7, 1) * 1.3
    board = np.floor((x + offset) / 1.3)
    k = 1.0 + 0.08 * (_hash2(plank, board, 2) - 0.5)
    k *= 1.0 + 0.04 * np.sin(x * 9.0 + plank) * np.sin(y * 5.0 + board)
    fy_ = np.abs(y / 0.14 - np.round(y / 0.14))
    fx_ = np.abs((x + offset) / 1.3 - np.round((x + offset) / 1.3))
    joint = (fy_ < 0.02) | (fx_ < 0.003)
    k = np.where(joint, k * 0.8, k)
    return base[None, :] * k[:, None]


def _wall_colour(p: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Walls: light panels above a dark skirting; ceiling: grey with bright light panels."""
    z = p[:, 2]
    out = np.empty(p.shape, dtype=np.float64)
    out[:] = WALL_BGR
    along = np.where(axis == 0, p[:, 1], p[:, 0])
    panel = np.abs(along / 1.2 - np.round(along / 1.2)) < 0.01
    out[panel] *= 0.85
    out[z < FLOOR_Z + 0.15] = SKIRTING_BGR
    ceil = axis == _CEILING
    out[ceil] = CEILING_BGR
    lamp = ceil & (np.abs(p[:, 0] % 2.0 - 1.0) < 0.3) & (np.abs(p[:, 1] % 2.5 - 1.25) < 0.15)
    out[lamp] = LAMP_BGR
    return out


def _net_alpha(p: np.ndarray) -> np.ndarray:
    """Opacity of the net at points ``p`` on its plane: mesh, opaque white tape at the top."""
    inside = (np.abs(p[:, 1]) <= NET_HALF_LENGTH) & (p[:, 2] >= 0.0) & (p[:, 2] <= NET_HEIGHT)
    return np.where(inside, np.where(p[:, 2] >= NET_HEIGHT - NET_TAPE, 1.0, NET_MESH_ALPHA),
                    0.0)


# ---------------------------------------------------------------------- renderer
def pixel_directions(camera: CameraModel) -> np.ndarray:
    """(H, W, 3) float32 unit ray directions of every pixel centre, optical frame."""
    u, v = np.meshgrid(np.arange(camera.width, dtype=np.float64),
                       np.arange(camera.height, dtype=np.float64))
    xy = camera.undistort_pixels(np.stack([u.ravel(), v.ravel()], axis=1))
    d = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d.reshape(camera.height, camera.width, 3).astype(np.float32)


def _nearest_hits(o: np.ndarray, d: np.ndarray, objs: List[Primitive]
                  ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per ray: distance to the nearest surface, shell face index, primitive index (-1: shell).

    Shell faces: 0 and 1 the walls across x and y, 2 the floor, 3 the ceiling.
    """
    # Room shell: the rays leave the box the camera is in through floor, walls or ceiling.
    inv = 1.0 / _safe_dir(d)
    t1 = (ROOM_LO - o) * inv
    t2 = (ROOM_HI - o) * inv
    tf = np.maximum(t1, t2)
    t_best = np.min(tf, axis=1)
    shell_axis = np.argmin(tf, axis=1)
    shell_axis = np.where((shell_axis == 2) & (d[:, 2] > 0.0), _CEILING, shell_axis)
    obj_id = np.full(d.shape[0], -1, dtype=np.int64)
    for k, prim in enumerate(objs):
        # Only rays that pass the primitive's bounding sphere are tested.
        c, rad = bounding_sphere(prim)
        oc = c - o
        proj = d @ oc
        perp2 = float(oc @ oc) - proj * proj
        cand = np.nonzero((perp2 < rad * rad) & (proj > -rad) & (proj - rad < t_best))[0]
        if cand.size == 0:
            continue
        t = intersect(prim, o, d[cand])
        closer = t < t_best[cand]
        t_best[cand[closer]] = t[closer]
        obj_id[cand[closer]] = k
    return t_best, shell_axis, obj_id


def _table_top_colour(cfg: SceneConfig, p: np.ndarray, on_top: np.ndarray,
                      shape: Tuple[int, int]) -> np.ndarray:
    """Colour of the playing surface at the hit points ``p[on_top]``, lines antialiased.

    The lines are averaged over each pixel's footprint on the surface, taken from the
    spacing of neighbouring hit points in the (H, W) image ``shape``.
    """
    xg = p[:, 0].reshape(shape)
    yg = p[:, 1].reshape(shape)
    half_x = 0.5 * (np.abs(np.gradient(xg, axis=0)) + np.abs(np.gradient(xg, axis=1)))
    half_y = 0.5 * (np.abs(np.gradient(yg, axis=0)) + np.abs(np.gradient(yg, axis=1)))
    half_x = np.clip(half_x.ravel()[on_top], 5e-5, 0.025)
    half_y = np.clip(half_y.ravel()[on_top], 5e-5, 0.025)
    cov = _table_line_coverage(p[on_top, 0], p[on_top, 1], half_x, half_y)
    base = np.asarray(cfg.table_bgr, float)
    line = np.asarray(cfg.line_bgr, float)
    return base + cov[:, None] * (line - base)


def _floor_shadowed(p_floor: np.ndarray, objs: List[Primitive], light: np.ndarray
                    ) -> np.ndarray:
    """Which floor points ``p_floor`` (n, 3) see a primitive toward the unit ``light``."""
    blocked = np.zeros(p_floor.shape[0], dtype=bool)
    px, py = p_floor[:, 0].copy(), p_floor[:, 1].copy()
    for prim in objs:
        # Shadow of the bounding sphere on the floor: within rad / L_z of its centre.
        c, rad = bounding_sphere(prim)
        cf = c[:2] - (c[2] - FLOOR_Z) / light[2] * light[:2]
        near = (px - cf[0]) ** 2 + (py - cf[1]) ** 2 < (rad / light[2]) ** 2
        cand = np.nonzero(near)[0]
        if cand.size == 0:
            continue
        origin = p_floor[cand] + 1e-4 * light
        dl = np.broadcast_to(light, origin.shape)
        blocked[cand] |= np.isfinite(intersect(prim, origin, dl))
    return blocked


#: Blur of the lamps' reflections on the semi-gloss playing surface [m on the ceiling].
LAMP_REFLECTION_BLUR = 0.35


def _lamp_reflection(p: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Brightness [DN] the ceiling lamps add, mirrored, at table-top points ``p`` seen along
    ``d``: the reflected ray's hit on the ceiling, weighed by a soft lamp footprint (a
    semi-gloss surface blurs the mirror image), fading with the viewing angle (Fresnel-like).
    """
    dr = d * np.array([1.0, 1.0, -1.0])
    up = np.maximum(dr[:, 2], 1e-6)
    q = p + ((ROOM_HI[2] - p[:, 2]) / up)[:, None] * dr
    w = LAMP_REFLECTION_BLUR
    cx = np.clip((0.3 + w / 2 - np.abs(q[:, 0] % 2.0 - 1.0)) / w, 0.0, 1.0)
    cy = np.clip((0.15 + w / 2 - np.abs(q[:, 1] % 2.5 - 1.25)) / w, 0.0, 1.0)
    grazing = 0.35 + 0.65 * (1.0 - up) ** 2
    return float(LAMP_BGR[0]) * cx * cy * grazing


def _composite_net(colour: np.ndarray, o: np.ndarray, d: np.ndarray,
                   t_best: np.ndarray) -> None:
    """Blend the net, a translucent plane, over whatever each ray hit behind it (in place)."""
    with np.errstate(divide='ignore', invalid='ignore'):
        t_net = (NET_X - o[0]) / _safe_dir(d[:, 0])
    front = (t_net > _EPS) & (t_net < t_best)
    if not np.any(front):
        return
    pn = o + t_net[front, None] * d[front]
    a = _net_alpha(pn)
    tape = pn[:, 2] >= NET_HEIGHT - NET_TAPE
    net_col = np.where(tape[:, None], np.array(NET_TAPE_BGR, dtype=np.float64),
                       np.array(NET_MESH_BGR, dtype=np.float64))
    colour[front] = colour[front] * (1.0 - a[:, None]) + net_col * a[:, None]


def render_background(camera: CameraModel, config: Optional[SceneConfig] = None,
                      seed: int = 0, directions: Optional[np.ndarray] = None,
                      depth: Optional[list] = None) -> np.ndarray:
    """Ray-cast the static scene as seen by ``camera``; (H, W, 3) uint8 BGR, no vignetting.

    ``directions`` may pass in :func:`pixel_directions` of ``camera`` if already computed
    (ignored when supersampling). Takes about 1.5 s at 640x512 and 5 s at 1280x1024 on one
    core; it is meant to be done once per camera. A list passed as ``depth`` gets the (H, W)
    float32 distance [m] from the camera centre to the surface each pixel sees appended.
    """
    cfg = config or SceneConfig()
    ss = max(1, int(cfg.supersample))
    cam = camera.scaled(ss) if ss > 1 else camera
    H, W = cam.height, cam.width
    if directions is None or ss > 1:
        directions = pixel_directions(cam)
    d_cam = directions.reshape(-1, 3).astype(np.float64)
    d = d_cam @ cam.R_cam_from_table
    o = cam.center
    n_px = d.shape[0]

    objs = scene_primitives(cfg)
    t_best, shell_axis, obj_id = _nearest_hits(o, d, objs)
    p = o + t_best[:, None] * d

    light = np.asarray(cfg.light_dir, dtype=np.float64)
    light /= np.linalg.norm(light)
    colour = np.empty((n_px, 3))
    normal = np.empty((n_px, 3))

    # The room shell: textured floor, walls and ceiling.
    shell = obj_id < 0
    floor = shell & (shell_axis == 2)
    colour[floor] = _floor_colour(p[floor, 0], p[floor, 1], np.asarray(cfg.floor_bgr, float))
    colour[shell & ~floor] = _wall_colour(p[shell & ~floor], shell_axis[shell & ~floor])
    normal[shell] = 0.0
    normal[floor, 2] = 1.0
    for ax in (0, 1, _CEILING):
        m = shell & (shell_axis == ax)
        if ax == _CEILING:
            normal[m, 2] = -1.0
        else:
            normal[m, ax] = -np.sign(d[m, ax])

    # The primitives: flat colours, the table top with its lines and darker sides.
    top_mask = None
    for k, prim in enumerate(objs):
        m = obj_id == k
        if not np.any(m):
            continue
        normal[m] = _normal(prim, p[m], o, d[m])
        colour[m] = prim.bgr
        if prim.name == TABLE_TOP:
            on_top = m & (normal[:, 2] > 0.5)
            colour[on_top] = _table_top_colour(cfg, p, on_top, (H, W))
            colour[m & ~on_top] = np.asarray(cfg.table_bgr, float) * 0.75
            top_mask = on_top

    # Lambert shading, floor shadows of the table and the objects.
    ndotl = np.clip(normal @ light, 0.0, 1.0)
    shade = cfg.ambient + (1.0 - cfg.ambient) * ndotl
    shade[shell & ~floor] = np.maximum(shade[shell & ~floor], 0.8)
    if cfg.shadow < 1.0:
        fl = np.nonzero(floor)[0]
        shade[fl[_floor_shadowed(p[fl], objs, light)]] *= cfg.shadow

    colour *= shade[:, None]
    if cfg.table_gloss > 0.0 and top_mask is not None:
        colour[top_mask] += cfg.table_gloss * _lamp_reflection(p[top_mask], d[top_mask])[:, None]
    _composite_net(colour, o, d, t_best)

    rng = np.random.default_rng(seed)
    if cfg.texture_noise > 0.0:
        colour += rng.normal(0.0, cfg.texture_noise, size=(n_px, 1))
    img = np.clip(colour, 0, 255).reshape(H, W, 3).astype(np.uint8)
    if depth is not None:
        dist = t_best.reshape(H, W).astype(np.float32)
        if ss > 1:
            dist = cv2.resize(dist, (camera.width, camera.height),
                              interpolation=cv2.INTER_NEAREST)
        depth.append(dist)
    if ss > 1:
        img = cv2.resize(img, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
    if cfg.optics_blur_px > 0.0:
        img = cv2.GaussianBlur(img, (0, 0), cfg.optics_blur_px)
    return img
