"""Model fits of a ball's weight image: the streak fit of the moments, the soft score terms,
and the two fits of a ball cut by the image border.

Pure core (numpy and OpenCV, no rclpy). A motion-blurred ball is a disc of radius ``r``
swept along a segment of length ``l`` (a stadium). Its centre and size come from the
weighted moments (:func:`streak_fit`) when the ball is whole; a ball cut by the image border
is matched instead: against the last whole blob of its track (:func:`template_model` and
:func:`cut_fit`), or, untracked, by a least-squares fit of a blurred disc
(:func:`streak_lm_fit`).
"""

import math
from typing import Callable, Tuple

import cv2
import numpy as np


def streak_fit(m00: float, lam_small: float, lam_big: float) -> Tuple[float, float]:
    """Radius and length of a uniform swept disc (stadium) with these weighted moments.

    A disc of radius r swept along a segment of length l has area ``pi r^2 + 2 r l``;
    ``lam_small`` and ``lam_big`` are the variances across and along the segment.
    A few fixed-point steps from the disc-convolved-with-segment guess.
    """
    pi, sqrt = math.pi, math.sqrt
    r = 2.0 * sqrt(max(lam_small, 1e-9))
    ln = sqrt(max(12.0 * (lam_big - lam_small), 0.0))
    tol = 1e-4 * lam_big
    for _ in range(3):
        # (each power of r taken once and reused: the same values, fewer operations)
        r3 = r ** 3
        area = pi * r * r + 2.0 * r * ln
        # across: rectangle 2r x l plus a disc of radius r
        across = (2.0 / 3.0 * ln * r3 + pi * r ** 4 / 4.0) / area
        r *= sqrt(lam_small / max(across, 1e-9))
        r3 = r ** 3
        area = pi * r * r + 2.0 * r * ln
        along = (r * ln ** 3 / 6.0 + pi * r * r * ln * ln / 4.0 + 4.0 / 3.0 * ln * r3
                 + pi * r ** 4 / 4.0) / area
        excess = lam_big - along
        if abs(excess) < tol:
            break
        # d(along)/dl is about (r l^2 / 2 + pi r^2 l / 2) / area; Newton-like step, l >= 0
        slope = (r * ln * ln / 2.0 + pi * r * r * ln / 2.0 + 4.0 / 3.0 * r3) / area
        ln = max(ln + excess / max(slope, 1e-6), 0.0)
    return r, ln


def soft(x: float, lo: float, hi: float, width: float) -> float:
    """1 inside [lo, hi], falling linearly to 0 over ``width`` outside."""
    if x < lo:
        return max(0.0, 1.0 - (lo - x) / width)
    if x > hi:
        return max(0.0, 1.0 - (x - hi) / width)
    return 1.0


def cut_fit(weight: np.ndarray, ox: int, oy: int, u: float, v: float,
            model: Callable[[float, float], np.ndarray],
            iterations: int = 8) -> Tuple[float, float, float]:
    """Centre of a ball cut by the image border, by matching a model of its weight image.

    ``weight`` is the blob's weight image, top-left pixel at (ox, oy); the pixels beyond the
    image border are simply not in it. ``model(u, v)`` renders the expected weight on the
    same pixels for a ball centred at (u, v). The centre is moved until the model's visible
    centroid matches the observed one (per-axis secant steps). Returns (u, v, rms weight
    residual).
    """
    m = cv2.moments(weight)
    a_obs = m['m00']
    cu_obs, cv_obs = m['m10'] / a_obs + ox, m['m01'] / a_obs + oy
    prev = None
    slope = [1.0, 1.0]
    for _ in range(iterations):
        mm = cv2.moments(model(u, v))
        if mm['m00'] <= 1e-6:
            break
        res = (cu_obs - (mm['m10'] / mm['m00'] + ox), cv_obs - (mm['m01'] / mm['m00'] + oy))
        if prev is not None:
            for k in range(2):
                dc = (u, v)[k] - prev[0][k]
                dr = prev[1][k] - res[k]
                if abs(dc) > 1e-3 and dr / dc > 0.05:
                    slope[k] = min(dr / dc, 1.0)
        prev = ((u, v), res)
        u += res[0] / slope[0]
        v += res[1] / slope[1]
        if abs(res[0]) < 0.005 and abs(res[1]) < 0.005:
            break
    resid = float(np.sqrt(np.mean((model(u, v) - weight) ** 2)))
    return u, v, resid


def template_model(shape: Tuple[int, int], ox: int, oy: int, template: np.ndarray,
                   tu: float, tv: float) -> Callable[[float, float], np.ndarray]:
    """Weight image of the last whole blob (centroid at template pixel (tu, tv)), moved."""
    h, w = shape

    def model(cu: float, cv: float) -> np.ndarray:
        shift = np.float32([[1.0, 0.0, ox - cu + tu], [0.0, 1.0, oy - cv + tv]])
        return cv2.warpAffine(template, shift, (w, h), flags=cv2.INTER_LINEAR
                              | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT,
                              borderValue=0.0)
    return model


def streak_lm_fit(weight: np.ndarray, ox: int, oy: int, u: float, v: float, r: float,
                  saturation: float, iterations: int = 5
                  ) -> Tuple[float, float, float, float, float]:
    """Least-squares fit of a blurred ball (centre, radius, streak vector) to a weight image.

    For a ball cut by the image border and not tracked yet: the model is a disc of radius
    ``r`` swept along the streak vector (6 sub-positions, coverage saturated like the
    unmixing weight), fitted pixel by pixel to the visible ``weight`` (top-left pixel at
    (ox, oy)) by Levenberg-Marquardt with forward-difference derivatives (about 1 ms).
    Returns (u, v, r, streak length, rms weight residual).
    """
    h, w = weight.shape
    xs = np.arange(w, dtype=np.float32)[None, None, :] + ox
    ys = np.arange(h, dtype=np.float32)[None, :, None] + oy
    s = ((np.arange(6, dtype=np.float32) + 0.5) / 6.0 - 0.5)[:, None, None]
    obs = weight.ravel().astype(np.float64)

    def model(q: np.ndarray) -> np.ndarray:
        dist = np.sqrt((xs - np.float32(q[0]) - s * np.float32(q[3])) ** 2
                       + (ys - np.float32(q[1]) - s * np.float32(q[4])) ** 2)
        cov = np.clip(np.float32(q[2] + 0.5) - dist, 0.0, 1.0).mean(axis=0)
        cov *= 1.0 / saturation
        return np.minimum(cov, 1.0).ravel().astype(np.float64)

    q = np.array([u, v, r, 0.3 * r, 0.3 * r])
    pred = model(q)
    res = pred - obs
    cost = float(res @ res)
    lam = 1e-2
    eye = np.eye(5) * 0.1
    for _ in range(iterations):
        jac = np.empty((obs.size, 5))
        for k in range(5):
            dq = np.zeros(5)
            dq[k] = 0.1
            jac[:, k] = (model(q + dq) - pred) * 10.0
        jtj = jac.T @ jac
        g = jac.T @ res
        improved = False
        for _ in range(3):
            try:
                delta = np.linalg.solve(jtj + lam * (np.diag(np.diag(jtj)) + eye), -g)
            except np.linalg.LinAlgError:
                break
            cand = q + delta
            cand[2] = max(cand[2], 0.5)
            pred_c = model(cand)
            res_c = pred_c - obs
            cost_c = float(res_c @ res_c)
            if cost_c < cost:
                q, pred, res, cost = cand, pred_c, res_c, cost_c
                lam = max(lam * 0.3, 1e-4)
                improved = True
                break
            lam *= 10.0
        if not improved or np.max(np.abs(delta[:2])) < 0.01:
            break
    return (float(q[0]), float(q[1]), float(q[2]), float(math.hypot(q[3], q[4])),
            math.sqrt(cost / obs.size))
