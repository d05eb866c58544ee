"""Per-camera ball detector: coarse colour search, ROI tracking and subpixel centres.

Pure core (numpy and OpenCV, no rclpy). One :class:`BallDetector` per camera is fed that
camera's frames in order and returns one :class:`Detection` per frame. This module wires
the pieces, each in its own module:

* :mod:`pp_vision.detector_config`: the settings, :class:`DetectorConfig`;
* :mod:`pp_vision.images`: decoding ``sensor_msgs/Image`` fields, the input check;
* :mod:`pp_vision.colour`: the HSV box, the coarse mask and the per-pixel ball weight
  (colour ramp or background unmixing);
* :mod:`pp_vision.background`: the background image of the static camera;
* :mod:`pp_vision.tracker`: the track, its constant-velocity prediction and its window;
* :mod:`pp_vision.measure` and :mod:`pp_vision.fits`: the blob in a window, its subpixel
  centre, radius, streak and score, and the fits of a ball cut by the image border;
* :mod:`pp_vision.naive`: paper 000's detector (section 2.3), the baseline.

Pipeline
--------
* **Full-frame search** (no track, or the track was lost): the frame is subsampled by
  ``coarse_factor`` (nearest pixel, so even a small ball keeps pure colour samples),
  thresholded in HSV and, once a background model exists, gated by the change against the
  subsampled background, so static look-alikes (orange boxes, a cable) drop out. The outer
  contours of the mask small enough to be a ball (or its blur streak) are candidates, each
  measured at full resolution in a small window, largest first; the best score wins.
* **ROI tracking**: only a window around the predicted centre is measured; a window without
  the ball is retried ``roi_retry_factor`` times larger, then the full-frame search runs.
* **Measurement in a window**: the ball weight of the window's pixels, from the background
  unmixing where the background is known, else from the colour; then the blob nearest the
  expected centre, measured and scored; ``min_score`` decides ``found``.
* **Background**: the first colour frame, except where the ball is or may be, filled in
  around the ball as it moves away and refreshed there every ``bg_refresh_interval``
  frames. Options for scenes that change (off by default): each frame's exposure gain
  against it (``bg_gain_compensation``), a rolling refresh of ``bg_roll_rows`` rows per
  search frame outside the ball, and static tracks (``static_track_frames`` frames within
  ``static_track_px``: an orange sticker found on the first frame) taken into the
  background and dropped; with ``min_motion_px``, a search candidate found where it was in
  the previous frame (that window measured there) and a track moving less than that a
  frame are slow things (a person, a fragment an arm uncovers), not a ball in flight.

Pixel convention (as :mod:`pp_vision.camera` and ``pp_sim.render``): the centre of the
top-left pixel is (0, 0), ``u`` to the right, ``v`` down.
"""

import collections
import math
import time
from dataclasses import dataclass
from typing import Deque, List, Optional, Tuple

import cv2
import numpy as np

from pp_vision.search import learned_cue
from pp_vision.background import BackgroundModel
from pp_vision.colour import ColourModel
from pp_vision.detector_config import DetectorConfig
from pp_vision.images import area_shrink, check_image
from pp_vision.measure import Blob, Box, measure_blob
from pp_vision.tracker import Track


@dataclass
class Detection:
    """Result of one frame.

    Attributes:
        found: a ball scored at least ``min_score``; the other fields are 0 otherwise.
        u, v: ball centre [px], subpixel; (0, 0) is the centre of the top-left pixel.
        radius: ball radius [px] (across the motion-blur streak).
        score: confidence in [0, 1].
        tracked: found by the ROI tracker (False: by the full-frame search).
    """

    found: bool = False
    u: float = 0.0
    v: float = 0.0
    radius: float = 0.0
    score: float = 0.0
    tracked: bool = False


#: Frames between exposure gain estimates while the ball is tracked (every search frame
#: estimates it).
GAIN_EVERY_TRACKED = 4


class BallDetector:
    """Stateful per-camera detector; see the module docstring.

    Feed it the frames of one camera in order. It keeps the track (last two detections) and,
    for colour images, a background image; :meth:`reset` forgets both (call it when the camera
    or its settings change; a change of image size resets by itself).
    """

    def __init__(self, config: DetectorConfig = DetectorConfig()) -> None:
        """Prepare constants from ``config``."""
        self.config = config
        self._colour = ColourModel(config)
        self._coarse = int(config.coarse_factor)
        self._track = Track()
        self._background: Optional[BackgroundModel] = None
        self.learned = learned_cue.load(config.learned_model)
        #: full-frame searches, those that ran the learned cue and the time in it [s]
        self.searches = 0
        self.learned_calls = 0
        self.learned_seconds = 0.0
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, keep_background: bool = False) -> None:
        """Forget the track and, unless ``keep_background``, the background model."""
        self._track.reset()
        self._path: Deque[Tuple[float, float]] = collections.deque(
            maxlen=max(int(self.config.static_track_frames), 1))
        self._gain = 1.0
        self._prev: Optional[np.ndarray] = None     # the previous frame (min_motion_px)
        self._last: Optional[np.ndarray] = None     # the same, while a frame is detected
        if keep_background and self._background is not None:
            return
        self._shape: Optional[Tuple[int, ...]] = None
        self._frame = 0
        self._background = None
        # boxes of the last full-frame search that may be the ball
        self._candidates: List[Box] = []

    # ------------------------------------------------------------------ public
    def detect(self, image: np.ndarray) -> Detection:
        """Detect the ball in the next frame (HxWx3 BGR uint8 or HxW mono8)."""
        img = check_image(image)
        if img.shape != self._shape:
            self.reset()
            self._shape = img.shape
        prev = self._prev
        if prev is not None and np.may_share_memory(prev, img):
            prev = None         # the caller reuses its buffer: the previous frame is gone
        self._prev = img if self.config.min_motion_px > 0.0 else None
        self._last = prev
        return self._detect(img)

    def _detect(self, img: np.ndarray) -> Detection:
        """:meth:`detect` once the image is checked."""
        self._frame += 1
        c = self.config
        bg = self._background
        if bg is not None and c.bg_gain_compensation and (
                not self._track.active or self._frame % GAIN_EVERY_TRACKED == 0):
            # while tracking, the window's unmixing can do with a gain a few frames old
            self._gain = bg.estimate_gain(img)
        blob = None
        tracked = False
        if self._track.active:
            blob = self._track_step(img)
            tracked = blob is not None
        if blob is None:
            blob = self._search(img)
        found = blob is not None and blob.score >= self.config.min_score
        if self._background is None and self.config.background and img.ndim == 3:
            # this frame is the background, except where the ball is or may be
            self._background = BackgroundModel(img, [blob.window] if found
                                               else self._candidates)
        if self._background is not None and c.bg_roll_rows > 0 and not tracked:
            # on search frames only (tracking stays cheap); the ball's window is kept out,
            # unless its background is unknown (a look-alike found on the first frame and
            # tracked would keep it unknown for ever)
            keep = [blob.window] if found and self._background.known(*blob.window) else []
            self._background.roll(img, int(c.bg_roll_rows), self._gain, keep)
        if found and (c.static_track_frames > 0 and self._static(blob)
                      or tracked and self._slow(blob)):
            self._background.absorb(img, blob.window, self._gain)
            self._track.reset()
            self._path.clear()
            found = False
        if not found:
            self._track.miss(self.config.max_coast)
            if not self._track.active:
                self._path.clear()
            return Detection()
        self._track.hit(self._frame, blob, tracked)
        if self._background is not None:
            every = self.config.bg_refresh_interval
            self._background.update(img, blob, every > 0 and self._frame % every == 0,
                                    self._gain)
        return Detection(found=True, u=blob.u, v=blob.v, radius=blob.radius, score=blob.score,
                         tracked=tracked)

    def _slow(self, blob: Blob) -> bool:
        """Whether the tracked ``blob`` moved less than ``min_motion_px`` a frame since the
        track's last detection (a ball in flight moves more)."""
        m = self.config.min_motion_px
        if m <= 0.0 or not self._track.points or self._background is None:
            return False
        f, u, v, _, _ = self._track.points[-1]
        return math.hypot(blob.u - u, blob.v - v) < m * max(self._frame - f, 1)

    def _moved(self, blob: Blob, cu: float, cv: float, half: float) -> bool:
        """Whether the search candidate ``blob`` (measured in the window of half-side
        ``half`` around (cu, cv)) was not where it is in the previous frame: that window of
        the previous frame holds no blob, or one further than ``min_motion_px`` away."""
        prev = self._last
        if prev is None or self.config.min_motion_px <= 0.0:
            return True
        old = self._measure(prev, cu, cv, half, None)
        return old is None or old.score <= 0.0 or math.hypot(
            old.u - blob.u, old.v - blob.v) >= self.config.min_motion_px

    def _static(self, blob: Blob) -> bool:
        """Whether the track, with ``blob``, has stayed put for ``static_track_frames``."""
        self._path.append((blob.u, blob.v))
        if self._background is None or len(self._path) < self._path.maxlen:
            return False
        u, v = blob.u, blob.v
        lim = self.config.static_track_px
        for pu, pv in self._path:
            if not math.hypot(pu - u, pv - v) <= lim:
                return False
        return True

    # ------------------------------------------------------------------ tracking
    def _track_step(self, img: np.ndarray) -> Optional[Blob]:
        """Measure the ball in a window around the prediction; None when it is not there."""
        c = self.config
        pu, pv, half, prior = self._track.window(self._frame, c)
        for _ in range(2):
            blob = self._measure(img, pu, pv, half, prior)
            if blob is not None and blob.score >= c.min_score:
                return blob
            half *= c.roi_retry_factor
        return None

    # ------------------------------------------------------------------ search
    def _search(self, img: np.ndarray) -> Optional[Blob]:
        """Full-frame search: coarse colour components, measured at full resolution."""
        c = self.config
        f = self._coarse
        self.searches += 1
        H, W = img.shape[:2]
        hs, ws = H // f, W // f
        small = cv2.resize(img[:hs * f, :ws * f], (ws, hs), interpolation=cv2.INTER_NEAREST)
        if img.ndim == 3 and self._background is not None:
            # only what changed against the background (or where it is unknown)
            changed = self._background.changed(small, f, c.bg_coarse_gate, self._gain)
            if c.max_context_ratio > 0.0:
                colour_mask = self._colour.coarse_mask(small)
                mask = cv2.bitwise_and(colour_mask, changed)
            else:
                # the colour of the changed samples only (a few per cent of the frame)
                mask = self._colour.coarse_mask_where(small, changed)
                colour_mask = mask
        else:
            mask = colour_mask = self._colour.coarse_mask(small)
        self._candidates = []
        # components by their outer contours (much cheaper than labelling with statistics)
        contours = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)[0]
        if not contours:
            return None
        # a streak spans at most 2 r + ratio r
        max_side = c.max_radius * (2.0 + c.max_streak_ratio) / f + 2.0
        cands = []
        for cnt in contours:
            x, y, w, h = cv2.boundingRect(cnt)
            if w <= max_side and h <= max_side and not (
                    c.max_context_ratio > 0.0 and mask is not colour_mask
                    and self._in_context(colour_mask, x, y, w, h)):
                cands.append((w * h, x, y, w, h))
        cands.sort(reverse=True)
        # candidates that may be the ball (the background is unknown there if none is found)
        self._candidates = [(x * f, y * f, (x + w) * f, (y + h) * f) for _, x, y, w, h in cands]
        best = None
        for j, (_, x, y, w, h) in enumerate(cands[:c.max_candidates]):
            cu = (x + 0.5 * w) * f - 0.5
            cv = (y + 0.5 * h) * f - 0.5
            half = 0.5 * max(w, h) * f + 0.5 * c.max_radius + f + 4
            blob = self._measure(img, cu, cv, half, None)
            if blob is None or blob.score <= 0.0:
                self._candidates[j] = None      # measured and not ball-like at all
            elif (best is None or blob.score > best.score) and not self._moved(
                    blob, cu, cv, half):
                pass                            # there in the previous frame too: static
            elif best is None or blob.score > best.score:
                best = blob
                if blob.score >= 1.0:
                    break           # nothing can score higher
        self._candidates = [box for box in self._candidates if box is not None]
        if self.learned is not None and (best is None or best.score < c.learned_sure
                                         or c.learned_sure >= 1.0):
            best = self._weigh_learned(img, best)
        return best

    def _weigh_learned(self, img: np.ndarray, best: Optional[Blob]) -> Optional[Blob]:
        """The full-frame search's ``best`` blob (or None) against the learned cue's peaks.

        The network sees the frame area-averaged by ``learned_factor``; each of its 3
        highest peaks of ``learned_min_prob`` or more is measured at full resolution like a
        search candidate; every blob (``best`` too) then scores ``score ** (1 - w) * p **
        w``, ``p`` the probability at its centre (within its radius), and the best wins.
        """
        c = self.config
        f = int(c.learned_factor)
        t0 = time.perf_counter()
        small = area_shrink(img, f)
        if small.ndim == 2:
            small = cv2.cvtColor(small, cv2.COLOR_GRAY2BGR)
        heat = self.learned.heatmap(small)
        self.learned_calls += 1
        blobs = [] if best is None else [best]
        half = c.max_radius * (1.0 + 0.5 * c.max_streak_ratio) + 4.0
        for pu, pv, _ in self.learned.peaks(heat, 3, c.learned_min_prob):
            u, v = (pu + 0.5) * f - 0.5, (pv + 0.5) * f - 0.5
            if any(math.hypot(b.u - u, b.v - v) <= b.radius + f for b in blobs):
                continue
            blob = self._measure(img, u, v, half, None)
            if blob is not None and blob.score > 0.0 and self._moved(blob, u, v, half):
                blobs.append(blob)
        w = c.learned_weight
        out = None
        for b in blobs:
            p = self.learned.prob_at(heat, (b.u + 0.5) / f - 0.5, (b.v + 0.5) / f - 0.5,
                                     max(b.radius / f, 1.0))
            b.score = b.score ** (1.0 - w) * p ** w
            if out is None or b.score > out.score:
                out = b
        self.learned_seconds += time.perf_counter() - t0
        return out

    def _in_context(self, colour_mask: np.ndarray, x: int, y: int, w: int, h: int) -> bool:
        """Whether the coarse candidate (x, y, w, h) lies in a larger ball-coloured area: the
        colour mask within its size (at least a largest ball's diameter) around it."""
        hs, ws = colour_mask.shape
        m = max(w, h, int(np.ceil(2.0 * self.config.max_radius / self._coarse)))
        ring = colour_mask[max(y - m, 0):min(y + h + m, hs), max(x - m, 0):min(x + w + m, ws)]
        return cv2.countNonZero(ring) > self.config.max_context_ratio * w * h

    # ------------------------------------------------------------------ measurement
    def _measure(self, img: np.ndarray, cu: float, cv: float, half: float,
                 prior: Optional[Tuple[float, float]]) -> Optional[Blob]:
        """Measure the blob nearest (cu, cv) in the window of half-side ``half``.

        ``prior``: (radius, streak length) expected from the track.
        """
        H, W = img.shape[:2]
        x0 = max(int(cu - half), 0)
        y0 = max(int(cv - half), 0)
        x1 = min(int(cu + half) + 2, W)
        y1 = min(int(cv + half) + 2, H)
        if x1 - x0 < 3 or y1 - y0 < 3:
            return None
        w = self._weights(img, x0, y0, x1, y1)
        return measure_blob(w, (x0, y0, x1, y1), (W, H), cu, cv, prior, self._track.template,
                            self.config)

    def _weights(self, img: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
        """Ball weight in [0, 1] (float32) of the window (:mod:`pp_vision.colour`)."""
        patch = img[y0:y1, x0:x1]
        if patch.ndim == 2:
            return self._colour.mono_weights(patch)
        bg = self._background
        if bg is not None and bg.known(x0, y0, x1, y1):
            return self._colour.unmixing_weights(patch, bg.patch(x0, y0, x1, y1, self._gain))
        # no background known (here): the colour weight, for the whole window (mixing the two
        # would make the blob's edges inconsistent)
        return self._colour.colour_weights(patch)
