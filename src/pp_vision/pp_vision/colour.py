"""The ball's colour models: the HSV box, the coarse search mask and the per-pixel ball weight.

Pure core (numpy and OpenCV, no rclpy). The ball weight of a pixel is in [0, 1]; it comes
from one of two models:

* *background unmixing* (colour images where the background is known, see
  :mod:`pp_vision.background`). A pixel over background ``b`` is ``p = (1 - a) b + a L c``
  (coverage ``a``, ball colour direction ``c``, shading ``L``); projecting out ``c`` gives
  ``a = -(u . (p - b)) / |u|^2``, ``u`` the part of ``b`` orthogonal to ``c``: the coverage,
  whatever the ball's shading. The specular highlight adds white, which lowers ``a``, and
  raises the ball-colour amount ``a L``, so the weight is
  ``clip(max(a, a L) / alpha_saturation)``; pixels that do not differ from the background
  (``|p - b|^2 < bg_gate``) get none, and with ``min_shading`` nor do pixels whose implied
  shading ``L`` is below it (a dark thing moving over a lighter background), with
  ``max_colour_residual`` nor do pixels whose difference ``p - b`` leaves the plane of ``b``
  and ``c`` by more than that share of it (``(p - b) . (b x c) / (|u| |p - b|)``: a person
  over a stale background), and with ``brightness_saturation`` a pixel that much brighter
  than ``b`` along ``c`` gets full weight (a white ball over a grey floor, where ``b`` is
  along ``c`` and coverage cannot be told from shading). For a
  motion-blurred ball ``a`` is the share of the exposure the pixel was covered, so the
  weighted centroid is the streak's: the mid-exposure centre, with no bias from shading,
  table lines or edges behind the ball.
* *colour* (mono images, or where the background is not known yet): a saturation ramp
  inside the HSV box (mono: a brightness ramp above ``mono_threshold``). Biased where the
  ball's edge blends into other colours, so it is the fallback.
"""

from typing import Optional, Sequence

import cv2
import numpy as np

from pp_vision.detector_config import DetectorConfig

#: ``cv2.transform`` matrix that sums the three channels of an image.
SUM_CHANNELS = np.ones((1, 3), np.float32)
#: ``cv2.LUT`` table of the squares of 0-255.
SQUARES_U16 = (np.arange(256, dtype=np.uint16) ** 2).reshape(1, 256)
#: Windows from this many pixels on are unmixed on the pixels past ``bg_gate`` only.
GATED_PIXELS = 4096


def hsv_mask(hsv: np.ndarray, lower: Sequence[int], upper: Sequence[int]) -> np.ndarray:
    """inRange on an HSV image; a hue range with lower > upper wraps through 0."""
    if lower[0] <= upper[0]:
        return cv2.inRange(hsv, tuple(lower), tuple(upper))
    lo2 = (0, lower[1], lower[2])
    hi1 = (179, upper[1], upper[2])
    return cv2.bitwise_or(cv2.inRange(hsv, tuple(lower), hi1), cv2.inRange(hsv, lo2, tuple(upper)))


class ColourModel:
    """The colour settings of a :class:`DetectorConfig`, prepared for the per-frame work."""

    def __init__(self, config: DetectorConfig) -> None:
        """Prepare constants from ``config``."""
        self.config = c = config
        self.lower = tuple(int(x) for x in c.hsv_lower)
        self.upper = tuple(int(x) for x in c.hsv_upper)
        self.coarse_lower = (self.lower[0], max(self.lower[1], c.coarse_min_saturation),
                             self.lower[2])
        s0, s1 = c.saturation_ramp
        self._s0 = float(s0)
        self._s_scale = 1.0 / float(s1 - s0)
        col = np.asarray(c.ball_bgr, dtype=np.float64)
        c_hat = (col / np.linalg.norm(col)).astype(np.float32)
        c_row = c_hat.reshape(1, 3)
        self._reject_c = (np.eye(3) - np.outer(c_hat, c_hat)).astype(np.float32)
        c_norm = float(np.linalg.norm(col))
        self._c_row_sat = c_row / (c_norm * c.alpha_saturation)
        self._c_row_norm = c_row / c_norm
        self._w_scale = -1.0 / c.alpha_saturation
        # b x c_hat = cross @ b: the direction out of the plane of b and the ball colour
        cx, cy, cz = (float(x) for x in c_hat)
        self._cross = np.array([[0.0, cz, -cy], [-cz, 0.0, cx], [cy, -cx, 0.0]], np.float32)
        self._resid2 = float(c.max_colour_residual) ** 2
        self._c_row_dn = (c_row / float(c.brightness_saturation)
                          if c.brightness_saturation > 0.0 else None)

    def coarse_mask(self, small: np.ndarray) -> np.ndarray:
        """Mask (uint8, 255 = ball-like) of a subsampled frame for the full-frame search.

        Mono: brighter than ``mono_threshold``; colour: inside the HSV box with the stricter
        saturation floor ``coarse_min_saturation``.
        """
        if small.ndim == 2:
            return cv2.inRange(small, self.config.mono_threshold + 1, 255)
        hsv = cv2.cvtColor(small, cv2.COLOR_BGR2HSV)
        return hsv_mask(hsv, self.coarse_lower, self.upper)

    def coarse_mask_where(self, small: np.ndarray, where: np.ndarray) -> np.ndarray:
        """:meth:`coarse_mask` of a BGR ``small`` where the mask ``where`` is set, 0 elsewhere
        (the same as their ``bitwise_and``; only those pixels are converted)."""
        idx = np.flatnonzero(where)
        if 4 * idx.size > where.size:
            return cv2.bitwise_and(self.coarse_mask(small), where)   # most of the frame
        out = np.zeros(where.shape, np.uint8)
        if idx.size:
            px = small.reshape(-1, 3)[idx].reshape(-1, 1, 3)
            hsv = cv2.cvtColor(px, cv2.COLOR_BGR2HSV)
            out.reshape(-1)[idx] = hsv_mask(hsv, self.coarse_lower, self.upper).reshape(-1)
        return out

    def mono_weights(self, patch: np.ndarray) -> np.ndarray:
        """Brightness ramp of a mono8 patch: 0 at ``mono_threshold``, 1 ``mono_ramp`` above."""
        w = (patch.astype(np.float32) - float(self.config.mono_threshold)) * (
            1.0 / self.config.mono_ramp)
        return np.clip(w, 0.0, 1.0, out=w)

    def colour_weights(self, patch: np.ndarray) -> np.ndarray:
        """Saturation ramp inside the HSV box of a BGR patch (float32 in [0, 1])."""
        hsv = cv2.cvtColor(patch, cv2.COLOR_BGR2HSV)
        mask = hsv_mask(hsv, self.lower, self.upper)
        w = (hsv[:, :, 1].astype(np.float32) - self._s0) * self._s_scale
        np.clip(w, 0.0, 1.0, out=w)
        w[mask == 0] = 0.0
        return w

    def unmixing_weights(self, patch: np.ndarray, bg: np.ndarray) -> np.ndarray:
        """Saturated coverage of a BGR patch over its background ``bg`` (module docstring).

        A window of :data:`GATED_PIXELS` or more is unmixed on its pixels past ``bg_gate``
        only (the others get no weight): the same weights, for less work.
        """
        gate = self.config.bg_gate
        h, w = patch.shape[:2]
        if h * w < GATED_PIXELS or not 0.0 < gate < 65535.0:
            return self._unmix(patch, bg)
        # |p - b|^2 [DN^2] (saturating at 65535, past the gate anyway)
        dd = cv2.transform(cv2.LUT(cv2.absdiff(patch, bg), SQUARES_U16), SUM_CHANNELS)
        idx = np.flatnonzero(dd > gate)
        out = np.zeros(h * w, np.float32)
        if idx.size:
            # cv2.transform's float rounding of a pixel depends on where it lies in the
            # array: the 3x3 ones are taken on the whole window, as for a small one
            b = bg.astype(np.float32)
            u = cv2.transform(b, self._reject_c).reshape(-1, 3)
            bx = (cv2.transform(b, self._cross).reshape(-1, 3) if self._resid2 > 0.0
                  else None)

            def rows(img: np.ndarray) -> np.ndarray:
                return np.take(np.ascontiguousarray(img).reshape(-1, 3), idx,
                               axis=0).reshape(-1, 1, 3)
            wg = self._unmix(rows(patch), rows(bg), rows(u),
                             None if bx is None else rows(bx), True)
            out[idx] = wg.reshape(-1)
        return out.reshape(h, w)

    def _unmix(self, patch: np.ndarray, bg: np.ndarray, u: Optional[np.ndarray] = None,
               bx: Optional[np.ndarray] = None, gated: bool = False) -> np.ndarray:
        """:meth:`unmixing_weights` of pixels (HxWx3 uint8 each).

        ``u`` and ``bx``: ``bg`` (float32) without its ball-colour part and crossed with
        it, where already computed; ``gated``: every pixel is past ``bg_gate``.
        """
        b = bg.astype(np.float32)
        d = cv2.subtract(patch, bg, dtype=cv2.CV_32F)
        if u is None:
            u = cv2.transform(b, self._reject_c)             # b without its ball-colour part
        uu = cv2.transform(cv2.multiply(u, u), SUM_CHANNELS)
        np.maximum(uu, self.config.bg_min_contrast, out=uu)
        # coverage a = -(u . d) / |u|^2, saturated at alpha_saturation
        w = cv2.divide(cv2.transform(cv2.multiply(d, u), SUM_CHANNELS), uu,
                       scale=self._w_scale)
        if self.config.highlight_correction:
            # ball-colour amount a L = ((p - (1 - a) b) . c_hat) / |c|, raised by the highlight
            al = cv2.transform(d, self._c_row_sat)
            al += w * cv2.transform(b, self._c_row_norm)
            if self.config.min_shading > 0.0:
                # al / w is the shading of the ball colour: a dark occluder has about none
                w[al < self.config.min_shading * w] = 0.0
            np.maximum(w, al, out=w)
        if self._c_row_dn is not None:
            # brighter than the background along c by brightness_saturation [DN]: covered,
            # however shaded (a white ball over a grey floor, where b is along c)
            np.maximum(w, cv2.transform(d, self._c_row_dn), out=w)
        # clipped to [0, 1] (np.clip's wrappers cost more than these two)
        np.minimum(np.maximum(w, 0.0, out=w), 1.0, out=w)
        dd = None
        if self.config.bg_gate > 0.0 and not gated:
            dd = cv2.transform(cv2.multiply(d, d), SUM_CHANNELS)
            w = cv2.multiply(w, cv2.threshold(dd, self.config.bg_gate, 1.0,
                                              cv2.THRESH_BINARY)[1])
        if self._resid2 > 0.0:
            # (p - b) of a covered pixel lies in the plane of b and c; what leaves it is
            # something else (a person over a stale background): its part out of the plane,
            # (d . (b x c_hat)) / |u|, over |d|
            if dd is None:
                dd = cv2.transform(cv2.multiply(d, d), SUM_CHANNELS)
            if bx is None:
                bx = cv2.transform(b, self._cross)
            out = cv2.transform(cv2.multiply(d, bx), SUM_CHANNELS)
            w[out * out > self._resid2 * uu * dd] = 0.0
        return w
