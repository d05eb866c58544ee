"""People who move in the harder scene: players and spectators with swinging arms and rackets.

The static scene (:mod:`pp_sim.scene`) is ray-cast once per camera; people move, so they are
drawn on every frame instead, cheaply: each body part is a capsule (legs, torso, arms, neck)
or a sphere (head, the racket's blade), projected through the camera model and filled with
OpenCV's antialiased lines and circles over the background, before the ball. They stand
beyond the far end of the table and along the far barrier, behind every flight as the rig's
cameras see it, so drawing them under the ball is the right order.

A :class:`Person` walks back and forth along a line and swings one arm (holding a racket or
not); :func:`person_parts` gives the parts at time ``t``; :func:`draw_people` draws them.
Colours are BGR, 0-255: skin tones, clothing (white and light shirts too, since a white ball
has to be told from them) and rackets with red and black rubber.
"""

from dataclasses import dataclass
import math
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

from pp_sim.scene import FLOOR_Z, SKIN, SKIN_DARK, WHITE
from pp_vision.camera import CameraModel

BGR = Tuple[int, int, int]
#: Sub-pixel bits of the OpenCV drawing calls.
_SHIFT = 4
_ONE = 1 << _SHIFT

#: Clothing and racket colours of the moving people.
SHIRT_BLUE = (150, 80, 30)
SHIRT_LIGHT = (215, 225, 230)
SHIRT_SALMON = (90, 120, 230)
TROUSERS = (50, 45, 45)
RUBBER_RED = (40, 30, 190)
#: Steps per second of a walking person [Hz].
STEP_RATE = 1.6
RUBBER_BLACK = (30, 30, 30)
HANDLE = (55, 75, 95)


@dataclass(frozen=True)
class Person:
    """A person standing at ``(x, y)`` [m] (table frame, on the floor), facing ``-x``.

    Attributes:
        x, y: feet position at the middle of the walk [m].
        walk: half the length of the walk back and forth along y [m] (0: stands).
        walk_period: time for there and back [s].
        swing_period: time of one arm swing [s].
        phase: phase of walk and swing [rad].
        racket: the swinging hand holds a racket (red rubber, or black with ``black``).
        shirt_bgr, skin_bgr, trousers_bgr: colours [BGR].
        height: standing height [m].
        black: the racket's rubber facing the cameras is black.
    """

    x: float
    y: float
    walk: float = 0.0
    walk_period: float = 4.0
    swing_period: float = 1.0
    phase: float = 0.0
    racket: bool = False
    shirt_bgr: BGR = SHIRT_BLUE
    skin_bgr: BGR = SKIN
    trousers_bgr: BGR = TROUSERS
    height: float = 1.75
    black: bool = False


#: The harder scene's people: the opponent (racket, moving along the far end line), a
#: spectator in a light shirt walking along the far barrier, one waving beyond the far
#: corner, a coach behind the robot's end swinging a racket for practice.
HARD_PEOPLE: Tuple[Person, ...] = (
    Person(3.3, 0.75, walk=0.45, walk_period=3.1, swing_period=0.9, racket=True,
           shirt_bgr=SHIRT_BLUE),
    Person(4.9, 0.0, walk=2.4, walk_period=9.0, swing_period=1.1, phase=1.0,
           shirt_bgr=SHIRT_LIGHT, skin_bgr=SKIN_DARK),
    Person(4.2, 2.5, walk=0.3, walk_period=5.0, swing_period=0.6, phase=2.0,
           shirt_bgr=SHIRT_SALMON),
    Person(3.9, -2.3, walk=0.4, walk_period=6.0, swing_period=0.8, phase=3.0, racket=True,
           black=True, shirt_bgr=WHITE, height=1.65),
)

# a part: (kind 'c' capsule or 's' sphere, end a, end b, radius [m], colour)
Part = Tuple[str, np.ndarray, np.ndarray, float, BGR]


def person_parts(person: Person, t: float) -> List[Part]:
    """The body parts of ``person`` at time ``t`` [s], back to front (drawing order)."""
    p = person
    s = p.height / 1.75
    w = 2.0 * math.pi
    y = p.y + p.walk * math.sin(w * t / p.walk_period + p.phase)
    stride = 0.15 * s * math.sin(w * STEP_RATE * t + p.phase) if p.walk > 0.0 else 0.0
    f = FLOOR_Z
    hip = f + 0.9 * s
    shoulder = f + 1.45 * s
    parts: List[Part] = []

    def cap(a, b, r, col):
        parts.append(('c', np.array(a, float), np.array(b, float), r, col))

    for side, sgn in ((0.12 * s, 1.0), (-0.12 * s, -1.0)):
        cap((p.x + sgn * stride, y + side, f + 0.06), (p.x, y + side, hip), 0.07 * s,
            p.trousers_bgr)
    cap((p.x, y, hip + 0.12 * s), (p.x, y, shoulder - 0.1 * s), 0.17 * s, p.shirt_bgr)
    cap((p.x, y, shoulder), (p.x, y, shoulder + 0.1 * s), 0.05 * s, p.skin_bgr)
    parts.append(('s', np.array((p.x, y, shoulder + 0.2 * s)), np.zeros(3), 0.11 * s,
                  p.skin_bgr))
    # the still arm hangs; the other swings forward and up about the shoulder
    cap((p.x, y + 0.22 * s, shoulder - 0.03), (p.x - 0.05, y + 0.27 * s, hip + 0.05),
        0.045 * s, p.skin_bgr)
    ang = 0.9 + 0.8 * math.sin(w * t / p.swing_period + p.phase)
    sh = np.array((p.x, y - 0.22 * s, shoulder - 0.03))
    el = sh + 0.3 * s * np.array((-math.sin(ang), -0.25, -math.cos(ang)))
    ang2 = ang + 0.6
    hand = el + 0.28 * s * np.array((-math.sin(ang2), -0.1, -math.cos(ang2)))
    cap(sh, el, 0.045 * s, p.skin_bgr)
    cap(el, hand, 0.04 * s, p.skin_bgr)
    if p.racket:
        tip = hand + 0.1 * (hand - el) / max(np.linalg.norm(hand - el), 1e-9)
        cap(hand, tip, 0.015, HANDLE)
        blade = tip + 0.08 * (hand - el) / max(np.linalg.norm(hand - el), 1e-9)
        parts.append(('s', blade, np.zeros(3), 0.075,
                      RUBBER_BLACK if p.black else RUBBER_RED))
    return parts


def _pixel(uv: np.ndarray) -> Tuple[int, int]:
    """Fixed-point pixel coordinates for OpenCV's drawing (clipped to stay in int range)."""
    u, v = np.clip(uv, -1e5, 1e5)
    return int(round(u * _ONE)), int(round(v * _ONE))


def draw_people(img: np.ndarray, camera: CameraModel, people: Sequence[Person], t: float,
                gain: Optional[np.ndarray] = None, depth: Optional[np.ndarray] = None) -> None:
    """Draw ``people`` at time ``t`` [s] into ``img`` (BGR uint8, in place).

    ``gain``: (H, W) vignetting of the camera, applied at each part's centre. ``depth``:
    (H, W) distance [m] to the static surface each pixel sees (:func:`raycast.render_background`);
    a person is hidden where the scene is nearer than the person (behind the table).
    """
    fx = math.sqrt(camera.fx * camera.fy)
    H, W = img.shape[:2]
    for person in people:
        parts = person_parts(person, t)
        pts = np.array([q for part in parts for q in (part[1], part[2])])
        cam = camera.to_camera(pts)
        if np.any(cam[:, 2] < 0.1):
            continue                                # (partly) behind the camera
        uv = camera.project(pts)
        if not np.all(np.isfinite(uv)):
            continue
        rad = np.array([fx * part[3] for part in parts for _ in (0, 1)]) / cam[:, 2]
        x0 = int(max(np.floor(np.min(uv[:, 0] - rad)) - 2, 0))
        y0 = int(max(np.floor(np.min(uv[:, 1] - rad)) - 2, 0))
        x1 = int(min(np.ceil(np.max(uv[:, 0] + rad)) + 3, W))
        y1 = int(min(np.ceil(np.max(uv[:, 1] + rad)) + 3, H))
        if x1 <= x0 or y1 <= y0:
            continue
        layer = np.zeros((y1 - y0, x1 - x0, 3), np.uint8)
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        off = np.array([x0, y0], float)
        for k, (kind, _, _, _, col) in enumerate(parts):
            ia, ib = 2 * k, 2 * k + 1
            colour = np.asarray(col, float)
            if gain is not None:
                cu = int(np.clip(uv[ia, 0], 0, W - 1))
                cv_ = int(np.clip(uv[ia, 1], 0, H - 1))
                colour = colour * float(gain[cv_, cu])
            colour = tuple(float(c) for c in colour)
            pa = _pixel(uv[ia] - off)
            if kind == 's':
                r_fix = max(int(round(rad[ia] * _ONE)), 1)
                cv2.circle(layer, pa, r_fix, colour, -1, cv2.LINE_AA, _SHIFT)
                cv2.circle(mask, pa, r_fix, 255, -1, cv2.LINE_AA, _SHIFT)
                continue
            pb = _pixel(uv[ib] - off)
            thick = max(int(round(rad[ia] + rad[ib])), 1)
            cv2.line(layer, pa, pb, colour, thick, cv2.LINE_AA, _SHIFT)
            cv2.line(mask, pa, pb, 255, thick, cv2.LINE_AA, _SHIFT)
        alpha = mask.astype(np.float32) * (1.0 / 255.0)
        if depth is not None:
            dist = float(np.mean(np.linalg.norm(cam, axis=1)))
            alpha[depth[y0:y1, x0:x1] < dist] = 0.0
        # the layer is drawn over black, so it already holds alpha * colour at the edges
        out = img[y0:y1, x0:x1].astype(np.float32) * (1.0 - alpha[:, :, None])
        out += layer.astype(np.float32) * (alpha[:, :, None] > 0.0)
        img[y0:y1, x0:x1] = np.clip(out + 0.5, 0, 255).astype(np.uint8)
