"""Measurement of the ball in a window of its weight image: the blob, its subpixel centre,
radius, streak and score.

Pure core (numpy and OpenCV, no rclpy). Given the ball weight of a window
(:mod:`pp_vision.colour`), the core (weight >= 0.5) nearest the expected centre is taken,
with a two-pixel fringe for the edge ramp; its weighted moments give the subpixel centre,
and a fit of a disc of radius ``r`` swept along a segment of length ``l`` (a motion-blur
streak) to the second moments gives the radius and the streak (:func:`pp_vision.fits.
streak_fit`).

**Score**: soft terms for the radius range, the streak ratio ``l / r`` (speed times
exposure over the ball radius), how well the weight fills the fitted streak, and, while
tracking, the radius change; ``min_score`` decides ``found``.

**Ball cut by the image border**: the visible part is matched against a model: the last
whole blob of the track, moved until its visible centroid agrees, so the centre stays right
as the ball leaves the image, even beyond the border; an untracked ball (entering the
image) gets a least-squares fit of a blurred disc, and at most :data:`UNTRACKED_CUT_SCORE`.
"""

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import cv2
import numpy as np

from pp_vision.detector_config import DetectorConfig
from pp_vision.fits import cut_fit, soft, streak_fit, streak_lm_fit, template_model

#: Highest score of a ball cut by the image border before it is tracked (its centre is less
#: certain: the part of the blur streak beyond the border is not seen).
UNTRACKED_CUT_SCORE = 0.75

#: (x0, y0, x1, y1) pixel box, x1 and y1 excluded.
Box = Tuple[int, int, int, int]
#: The last whole blob of a track: its weight image and its centroid (u, v) in that image.
Template = Tuple[np.ndarray, float, float]

_K5 = np.ones((5, 5), np.uint8)


@dataclass
class Blob:
    """A measured candidate."""

    u: float
    v: float
    radius: float
    length: float           # streak length [px]
    score: float
    window: Box             # x0, y0, x1, y1
    weight: np.ndarray      # weight image of the window, restricted to the blob
    cut: bool               # cut by the image border


def measure_blob(w: np.ndarray, window: Box, size: Tuple[int, int], cu: float, cv: float,
                 prior: Optional[Tuple[float, float]], template: Optional[Template],
                 config: DetectorConfig) -> Optional[Blob]:
    """Measure the blob nearest (cu, cv) in the weight image ``w`` of ``window``.

    Args:
        w: ball weight (float32 in [0, 1]) of the pixels of ``window``.
        window: where ``w`` lies in the image.
        size: (width, height) of the image, to know the border.
        cu, cv: expected centre [px].
        prior: (radius, streak length) expected from the track, None when searching.
        template: the last whole blob of the track, for a ball cut by the border.
        config: radius, streak and fill ranges of the score.

    Returns:
        The blob, or None when the window holds nothing ball-like enough to measure.
    """
    c = config
    x0, y0, x1, y1 = window
    W, H = size
    core = (w >= 0.5).view(np.uint8)
    x, y, bw, bh = cv2.boundingRect(core)
    if bw == 0:
        return None
    n = 2
    if prior is None or max(bw, bh) > 2.0 * (1.4 * prior[0] + 0.5 * prior[1]) + 4.0:
        # more than the expected ball in the window: take the core nearest (cu, cv)
        # (the compressed chains bound and fill the same pixels as the full ones)
        contours = cv2.findContours(core, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)[0]
        n = len(contours) + 1
        if n > 2:
            rects = [cv2.boundingRect(cnt) for cnt in contours]
            # ignore specks: a ball core's box is about 4 r^2
            least = max(2.0, 0.2 * c.min_radius ** 2)
            if prior is not None:
                least = max(least, prior[0] ** 2)
            best = None
            for j, (rx, ry, rw, rh) in enumerate(rects):
                d2 = (x0 + rx + 0.5 * rw - cu) ** 2 + (y0 + ry + 0.5 * rh - cv) ** 2
                if rw * rh >= least and (best is None or d2 < best[0]):
                    best = (d2, j)
            if best is None:
                return None
            k = best[1]
            x, y, bw, bh = rects[k]
        # (one core: its contour's box is the core's)
    # the core's bounding box with a 2-pixel fringe for the edge ramp
    sx0, sy0 = max(x - 2, 0), max(y - 2, 0)
    sx1, sy1 = min(x + bw + 2, x1 - x0), min(y + bh + 2, y1 - y0)
    sub = w[sy0:sy1, sx0:sx1]
    if n > 2:
        keep = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.drawContours(keep, contours, k, 1, thickness=-1)
        sub = sub * cv2.dilate(keep[sy0:sy1, sx0:sx1], _K5)
    m = cv2.moments(sub)
    m00 = m['m00']
    if m00 <= 1.0:
        return None
    u = x0 + sx0 + m['m10'] / m00
    v = y0 + sy0 + m['m01'] / m00
    a20, a02, a11 = m['mu20'] / m00, m['mu02'] / m00, m['mu11'] / m00
    mean = 0.5 * (a20 + a02)
    dev = math.sqrt(0.25 * (a20 - a02) ** 2 + a11 * a11)
    bx0, by0, bx1, by1 = x0 + sx0, y0 + sy0, x0 + sx1, y0 + sy1
    if ((bx0 == 0 and sub[:, 0].max() > 0.3) or (by0 == 0 and sub[0].max() > 0.3)
            or (bx1 == W and sub[:, -1].max() > 0.3)
            or (by1 == H and sub[-1].max() > 0.3)):
        return measure_cut(sub, bx0, by0, u, v, mean + dev, prior, template, c)
    r, ln = streak_fit(m00, max(mean - dev, 1e-6), mean + dev)
    fill = m00 / (math.pi * r * r + 2.0 * r * ln)
    score = soft(r, c.min_radius, c.max_radius, 0.25 * c.min_radius)
    score *= soft(ln / r, 0.0, c.max_streak_ratio, 0.5)
    score *= soft(fill, c.min_fill, c.max_fill, 0.15)
    if prior is not None:
        score *= soft(r / prior[0] - 1.0, -c.radius_change, c.radius_change, 0.3)
    if (sx0 == 0 and x0 > 0) or (sy0 == 0 and y0 > 0) or (
            sx1 == x1 - x0 and x1 < W) or (sy1 == y1 - y0 and y1 < H):
        score *= 0.25       # cut by the window: not measured whole (a retry is due)
    return Blob(u, v, r, ln, score, (bx0, by0, bx1, by1), sub, False)


def measure_cut(sub: np.ndarray, bx0: int, by0: int, u: float, v: float, lam_big: float,
                prior: Optional[Tuple[float, float]], template: Optional[Template],
                config: DetectorConfig) -> Blob:
    """A blob cut by the image border: fit a model to its visible part.

    ``sub`` is the blob's weight image, top-left pixel at (bx0, by0); (u, v) its visible
    centroid and ``lam_big`` its larger second moment. The model is ``template``, the last
    whole blob of the track, when the ball is tracked (``prior`` given), else a blurred disc
    of unknown radius and streak (an untracked ball entering the image).
    """
    c = config
    if prior is not None and template is not None:
        tmpl, tu, tv = template
        model = template_model(sub.shape, bx0, by0, tmpl, tu, tv)
        r, ln = prior[0], prior[1]
        u, v, resid = cut_fit(sub, bx0, by0, u, v, model)
    else:
        # cheap tests first: a ball's visible part has a plausible area and fills at least
        # a quarter of its box (a border-cut disc slice about a third)
        area = float(sub.sum())
        most = math.pi * c.max_radius ** 2 * (1.0 + c.max_streak_ratio)
        if not (0.25 * math.pi * c.min_radius ** 2 <= area <= most
                and area >= 0.25 * sub.size):
            h, w = sub.shape
            return Blob(u, v, 0.0, 0.0, 0.0, (bx0, by0, bx0 + w, by0 + h), sub, True)
        r = min(max(2.0 * math.sqrt(lam_big), c.min_radius), c.max_radius)
        u, v, r, ln, resid = streak_lm_fit(sub, bx0, by0, u, v, r, c.alpha_saturation)
    score = soft(r, c.min_radius, c.max_radius, 0.25 * c.min_radius)
    score *= soft(ln / r, 0.0, c.max_streak_ratio, 0.5)
    score *= soft(resid, 0.0, 0.12, 0.15)
    if prior is None or template is None:
        # how much of a streak lies beyond the border is ambiguous: off by up to half
        # the blur along the border normal
        score = min(score, UNTRACKED_CUT_SCORE)
    h, w = sub.shape
    return Blob(u, v, r, ln, score, (bx0, by0, bx0 + w, by0 + h), sub, True)
