"""Single-frame ball search for cluttered real frames: candidates and their score.

Pure core (numpy and OpenCV, no rclpy). Colour alone cannot tell a white ball from a white
wall, a shirt or a sticker, so :class:`BallSearch` looks for *small things brighter than
their surroundings in the ball's colour* and scores each by what a ball is:

* **Local background**: the frame is area-averaged by ``coarse_factor`` and opened
  (grey-level erosion then dilation, per channel) with a square larger than the ball. The
  opening removes every bright structure narrower than the square (the ball, its blur
  streak, a thin line) and keeps what is wider (a wall, a shirt, the table): it is the
  background the ball was seen against.
* **Coverage** (the unmixing of :mod:`pp_vision.colour`, against that local background): a
  pixel ``p`` over background ``b`` is ``b + a (c - b)`` for ball colour ``c``, so
  ``a = (p - b).(c - b) / |c - b|^2``. A motion-blurred ball's coverage is the share of the
  exposure it covered the pixel. Pixels that differ from their background by less than
  ``pixel_gate`` (noise, compression) or mostly in another colour direction get none.
* **Candidates**: the connected parts of coverage >= :data:`CORE_COVERAGE` no larger than
  a blurred ball, each measured on its coverage (grown by a pixel for the soft edge).
* **Score** in [0, 1], a weighted product of soft terms
  (``prod(term ** e)``, exponents :data:`TERM_EXPONENTS`) and the full-resolution fit:

  - *colour*: the chi-square (3 degrees of freedom) tail probability of the Mahalanobis
    distance of the core's Lab colour from the appearance's colour Gaussian: the core's
    brightness L as seen (a lit ball or a shaded one), its chroma a, b from the ball's
    own colour unmixed from the local background (:func:`unmixed_colour`: what a red
    racket or a dark floor behind a partly covered core mixes in is taken out);
  - *size*: the radius across the streak (stadium fit of the weighted second moments,
    :func:`pp_vision.fits.streak_fit`) inside ``[min_radius, max_radius]``;
  - *roundness under blur*: the streak no longer than ``max_streak_ratio`` radii, and the
    coverage filling the fitted stadium (``min_fill``-``max_fill``): lines, corners and
    ragged texture fail one or the other;
  - *local contrast*: the RMS colour difference of the blob from its background against
    ``min_contrast``;
  - *isolation*: little coverage in a ring around the blob (``max_ring_weight``): the ball
    is a blob, not a bright patch of a larger textured area;
  - *fit* (the best :data:`FIT_CANDIDATES` by the terms above, scoring ``min_score`` at
    least): ``exp(FIT_WEIGHT (R^2 - 1))`` of a blurred ball (a disc swept along a streak,
    :func:`pp_vision.fits.streak_lm_fit`) fitted to the candidate's coverage at full
    resolution (:meth:`BallSearch.full_coverage`); the coarse 4x search cannot tell a
    ball from a bright patch cut by an edge, a corner or a cluster of its size, the fit
    can. The others score as a failed fit (``R^2 = -1``): the fit only lowers a score, so
    they could not have become the detection.

  The exponents and the fit weight are a conditional logit (which candidate of a frame is
  the ball) fitted on labelled frames
  (:func:`pp_vision.search.ball_calibration.fit_score_weights`), scaled to the colour's exponent.

The best candidate is the detection (``found`` when it scores ``min_score``); its centre is
the coverage-weighted centroid (the streak's middle, the mid-exposure centre), at full
resolution for the fitted candidates. One frame, no history: each call is independent,
unless a fixed camera's background is given (:meth:`BallSearch.set_background`, the median
of frames of the stream): then a *motion* term also asks that the candidate differ from it
(static look-alikes drop out).
"""

from dataclasses import dataclass
import math
import time
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

from pp_vision.search import learned_cue
from pp_vision.detector import Detection
from pp_vision.fits import soft, streak_fit, streak_lm_fit
from pp_vision.images import area_shrink, check_image
from pp_vision.search.presets import BallAppearance

_K3 = np.ones((3, 3), np.uint8)
_GROW = np.ones((5, 5), np.uint8)      # the fitted component grown by 2 px (soft edge)
#: Side of the opening's square over the largest measured radius: 3.4 measured diameters
#: (the soft, blurred edge of a ball reaches well beyond its measured radius; chosen on the
#: even frames of the real development set, docs/VISION.md).
OPENING_PER_RADIUS = 6.8
#: Coverage of a candidate's core: a higher level than the blob's half-coverage keeps a
#: faint bridge (a table line or edge the ball touches, an arm) out of the ball's component
#: (chosen on the even frames of the real development set: 0.5 -> 0.7, docs/VISION.md).
CORE_COVERAGE = 0.7
#: The best few candidates (by the coarse score) re-measured at full resolution.
FIT_CANDIDATES = 5
#: Exponents of the score terms (colour, size, shape, contrast, ring) and the weight of the
#: full-resolution fit's R^2, ``score = prod(term ** e) * exp(FIT_WEIGHT * (R^2 - 1))``: a
#: conditional logit (which candidate of a frame is the ball) fitted on the even frames of
#: the real development set, scaled to the colour's exponent
#: (:func:`pp_vision.search.ball_calibration.fit_score_weights`, docs/VISION.md).
TERM_EXPONENTS = (1.0, 0.54, 0.19, 0.04, 1.21)
FIT_WEIGHT = 0.88
#: Coverage level of the fitted component at full resolution: the ball's outline is its
#: half-coverage contour; a lower level joins it to a light textured floor around it
#: (0.3 -> 0.5 chosen on the even frames, docs/VISION.md).
FIT_LEVEL = 0.5


@dataclass
class Candidate:
    """A candidate of one frame, with its score terms (radii and lengths in full pixels)."""

    u: float
    v: float
    radius: float
    length: float
    fill: float
    contrast: float
    ring: float
    lab: Tuple[float, float, float]
    bgr: Tuple[float, float, float]     # mean colour of the core [BGR, DN]
    terms: Tuple[float, float, float, float, float]    # colour, size, shape, contrast, ring
    score: float
    fit: float = -1.0       # R^2 of the full-resolution blurred-ball fit (-1: not fitted)
    hand: float = -1.0      # the hand-made score before the learned cue weighed in
    learned: float = -1.0   # the learned cue's probability here (-1: the cue did not run)
    origin: str = 'hand'    # 'hand': a hand-made candidate; 'learned': a learned peak


def chi2_3_tail(d2: float) -> float:
    """P(X > d2) for X chi-square with 3 degrees of freedom."""
    d2 = max(float(d2), 0.0)
    x = math.sqrt(d2)
    return math.erfc(x / math.sqrt(2.0)) + math.sqrt(2.0 / math.pi) * x * math.exp(-0.5 * d2)


def unmixed_colour(pixels: np.ndarray, bg: np.ndarray, cover: np.ndarray) -> np.ndarray:
    """The ball's own colour [BGR] from pixels ``b + a (c - b)`` of coverage ``a``.

    Each pixel gives ``b + (p - b) / a``; weighted by ``a``, their mean is
    ``(sum a b + sum (p - b)) / sum a``, clipped to 0-255. The part of the background that
    a partly covered or shaded core mixes in (a red racket, a dark floor) is taken out.
    """
    b = bg.astype(np.float64)
    a = cover.astype(np.float64)
    est = (a @ b + pixels.sum(axis=0) - b.sum(axis=0)) / max(float(a.sum()), 1e-9)
    return np.clip(est, 0.0, 255.0)


class BallSearch:
    """Full single-frame search for the ball of ``appearance`` (module docstring)."""

    def __init__(self, appearance: BallAppearance, learned: bool = True) -> None:
        """Prepare constants from ``appearance``; ``learned=False`` leaves its learned cue
        out (ValueError, one line, when its model cannot be read)."""
        self.appearance = a = appearance
        self.learned = learned_cue.load(a.learned_model) if learned else None
        #: the learned cue's runs and time in them [s], and the full-frame searches
        self.learned_calls = 0
        self.learned_seconds = 0.0
        self.full_searches = 0
        self._f = int(a.coarse_factor)
        self._c = np.asarray(a.ball_bgr, np.float32)
        self._mu = np.asarray(a.lab_mean, np.float64)
        self._icov = np.linalg.inv(np.asarray(a.lab_cov, np.float64).reshape(3, 3))
        # the opening's square: wider than a ball across its streak, in coarse pixels
        side = int(math.ceil(OPENING_PER_RADIUS * a.max_radius / self._f)) + 3
        self._kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (side | 1, side | 1))
        # largest box of a candidate in coarse pixels (a streak spans 2 r + ratio r)
        self._max_side = (2.0 * 1.6 + a.max_streak_ratio) * a.max_radius / self._f + 2.0
        self.candidates: List[Candidate] = []
        self._static: Optional[np.ndarray] = None

    def shrink(self, img: np.ndarray) -> np.ndarray:
        """The frame area-averaged by ``coarse_factor`` (the search's resolution)."""
        return area_shrink(img, self._f)

    def set_background(self, frames: Optional[Sequence[np.ndarray]]) -> None:
        """A fixed camera's scene without the ball: the per-pixel median of ``frames``.

        With it, each candidate also needs *motion*: its core must differ from that
        background by at least half its contrast against the local background (the
        ball, which moves, does; a static look-alike does not). ``None`` forgets it.
        """
        if frames is None:
            self._static = None
            return
        if len(frames) < 3:
            raise ValueError(f'background: need at least 3 frames, got {len(frames)}')
        small = [self.shrink(check_image(f)) for f in frames]
        if any(s.shape != small[0].shape or s.ndim != 3 for s in small):
            raise ValueError('background: frames differ in size or are not colour')
        self.set_shrunk_background(np.median(np.stack(small), axis=0))

    def set_shrunk_background(self, static: Optional[np.ndarray]) -> None:
        """The fixed camera's background already at the search's resolution (a median of
        :meth:`shrink` frames); ``None`` forgets it."""
        self._static = None if static is None else np.asarray(static, np.float32)

    def detect(self, image: np.ndarray) -> Detection:
        """Search one BGR frame; the candidates stay in :attr:`candidates`, best first."""
        img = check_image(image)
        if img.ndim != 3:
            raise ValueError('image: the cluttered-frame search needs a colour (BGR) image')
        self.candidates = self.full_search(img)
        if not self.candidates:
            return Detection()
        best = self.candidates[0]
        if not self.passes(best):
            return Detection()
        return Detection(found=True, u=best.u, v=best.v, radius=best.radius,
                         score=best.score)

    def full_search(self, img: np.ndarray) -> List[Candidate]:
        """Every candidate of the whole frame, best first: the hand-made cues, then, unless
        they are sure (:meth:`sure`), the learned cue (:meth:`weigh_learned`)."""
        self.full_searches += 1
        cands = self.search(img)
        if self.learned is not None and not self.sure(cands):
            cands = self.weigh_learned(img, cands)
        return cands

    def passes(self, cand: Candidate) -> bool:
        """Whether ``cand`` scores enough to be the detection: ``min_score``, or
        ``learned_min_score`` where the learned cue weighed in."""
        a = self.appearance
        return cand.score >= (a.learned_min_score if cand.learned >= 0.0 else a.min_score)

    def sure(self, cands: Sequence[Candidate]) -> bool:
        """Whether the hand-made cues are sure of the best of ``cands`` (best first): it
        scores ``learned_sure`` or more and the next less than half of it (never with
        ``learned_sure`` 1)."""
        a = self.appearance
        return bool(cands) and a.learned_sure < 1.0 and cands[0].score >= a.learned_sure and (
            len(cands) < 2 or cands[1].score < 0.5 * cands[0].score)

    def weigh_learned(self, img: np.ndarray, cands: List[Candidate]) -> List[Candidate]:
        """``cands`` of the last full-frame :meth:`search` of ``img`` with the learned cue
        weighed in, best first.

        The network runs on the search's small frame. Each candidate's score becomes
        ``hand ** (1 - w) * p ** w`` (``w`` = ``learned_weight``, ``p`` the highest
        probability within its radius; ``hand`` at least ``learned_floor``, so that the
        network can carry a ball the hand-made cues score low); each of the network's 5
        highest peaks (probability 0.05 or more) that no candidate stands for becomes one
        of hand-made score 0 (its centre from the full-resolution fit where it finds a
        blob), weighed the same way.
        """
        a, f = self.appearance, self._f
        small, bg = self._last_small, self._last_bg
        t0 = time.perf_counter()
        heat = self.learned.heatmap(small)
        self.learned_calls += 1
        self.learned_seconds += time.perf_counter() - t0
        w = a.learned_weight
        out = list(cands)
        for cand in out:
            su, sv = (cand.u + 0.5) / f - 0.5, (cand.v + 0.5) / f - 0.5
            cand.learned = learned_cue.LearnedCue.prob_at(heat, su, sv,
                                                          max(cand.radius / f, 1.0))
        for pu, pv, p in learned_cue.LearnedCue.peaks(heat, 5, 0.05):
            fu, fv = (pu + 0.5) * f - 0.5, (pv + 0.5) * f - 0.5
            if any(math.hypot(c.u - fu, c.v - fv) <= max(c.radius, 2.0 * f) for c in out):
                continue
            r = 0.5 * (a.min_radius + a.max_radius)
            cand = Candidate(fu, fv, r, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                             (0.0, 0.0, 0.0, 0.0, 0.0), 0.0, learned=p, origin='learned')
            self._refine(img, bg, cand)         # its centre from the blob there, if any
            out.append(cand)
        floor = a.learned_floor
        for cand in out:
            cand.hand = cand.score
            cand.score = max(cand.score, floor) ** (1.0 - w) * max(cand.learned, 0.0) ** w
        out.sort(key=lambda cd: -cd.score)
        return out

    def coverage(self, img: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(small frame, coverage, squared difference from the local background), coarse."""
        small, _, w, dd = self._coverage(img)
        return small, w, dd

    def _coverage(self, img: np.ndarray
                  ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(small frame, local background, coverage, squared difference), coarse."""
        small = self.shrink(img)
        bg = cv2.morphologyEx(small, cv2.MORPH_OPEN, self._kernel).astype(np.float32)
        d = small.astype(np.float32) - bg
        cb = self._c - bg
        dd = (d * d).sum(axis=2)
        # |c - b|^2 floored: over a background of the ball's colour the coverage is unknown
        nn = np.maximum((cb * cb).sum(axis=2), 900.0)
        a = (d * cb).sum(axis=2) / nn
        along = a * a * (cb * cb).sum(axis=2)
        ok = (dd > 3.0 * self.appearance.pixel_gate ** 2) & (dd - along < 0.25 * dd)
        w = np.where(ok, np.clip(a, 0.0, 1.0), 0.0).astype(np.float32)
        return small, bg, w, dd

    def search(self, img: np.ndarray,
               window: Optional[Tuple[int, int, int, int]] = None) -> List[Candidate]:
        """Every candidate of a BGR frame, scored, best first.

        ``window`` (x0, y0, x1, y1) [px]: search only that part of the frame (the track's
        window; the corner is moved down to whole coarse pixels so the background lines
        up), candidates in frame pixels.
        """
        static = self._static
        whole = (img.shape[0] // self._f, img.shape[1] // self._f)
        if static is not None and static.shape[:2] != whole:
            static = None           # another camera or size: no background
        x0 = y0 = 0
        if window is not None:
            f = self._f
            x0, y0 = max(int(window[0]) // f * f, 0), max(int(window[1]) // f * f, 0)
            x1, y1 = min(int(window[2]), img.shape[1]), min(int(window[3]), img.shape[0])
            if x1 - x0 < 3 * f or y1 - y0 < 3 * f:
                return []
            img = img[y0:y1, x0:x1]
            if static is not None:
                static = static[y0 // f:y0 // f + (y1 - y0) // f,
                                x0 // f:x0 // f + (x1 - x0) // f]
        out = self._search(img, static)
        for cand in out:
            cand.u += x0
            cand.v += y0
        return out

    def _search(self, img: np.ndarray, static: Optional[np.ndarray]) -> List[Candidate]:
        """:meth:`search` on ``img`` with the background ``static`` (or None) lined up."""
        small, bg, w, dd = self._coverage(img)
        self._last_small, self._last_bg = small, bg
        core = (w >= CORE_COVERAGE).view(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(core, connectivity=8)
        out = []
        hs, ws = w.shape
        for j in range(1, n):
            x, y, bw, bh, area = (int(s) for s in stats[j])
            if area < 3 or bw > self._max_side or bh > self._max_side:
                continue
            x0, y0 = max(x - 4, 0), max(y - 4, 0)
            x1, y1 = min(x + bw + 4, ws), min(y + bh + 4, hs)
            cand = self._measure(small[y0:y1, x0:x1], bg[y0:y1, x0:x1], w[y0:y1, x0:x1],
                                 dd[y0:y1, x0:x1], labels[y0:y1, x0:x1] == j, x0, y0,
                                 None if static is None else static[y0:y1, x0:x1])
            if cand is not None:
                out.append(cand)
        out.sort(key=lambda cd: -cd.score)
        # the fit only lowers a score: one already below min_score cannot become the
        # detection and is scored as a failed fit without fitting it
        floor = self.appearance.min_score
        for k, cand in enumerate(out):
            if k < FIT_CANDIDATES and cand.score >= floor:
                self._refine(img, bg, cand)
            cand.score *= math.exp(FIT_WEIGHT * (cand.fit - 1.0))
        out.sort(key=lambda cd: -cd.score)
        return out

    def full_coverage(self, img: np.ndarray, bg: np.ndarray, u: float, v: float,
                      half: float) -> Tuple[np.ndarray, int, int]:
        """Coverage at full resolution in a window of ``half`` px around (u, v).

        The coarse local background ``bg`` is interpolated to the full pixels; the same
        unmixing and gates as :meth:`coverage`. Returns (coverage, x0, y0), the window's
        top-left pixel.
        """
        f = self._f
        H, W = img.shape[:2]
        x0, y0 = max(int(u - half), 0), max(int(v - half), 0)
        x1, y1 = min(int(u + half) + 1, W), min(int(v + half) + 1, H)
        p = img[y0:y1, x0:x1].astype(np.float32)
        # coarse pixel i is centred on full pixel f i + (f - 1) / 2
        mx, my = np.meshgrid((np.arange(x0, x1, dtype=np.float32) - 0.5 * (f - 1)) / f,
                             (np.arange(y0, y1, dtype=np.float32) - 0.5 * (f - 1)) / f)
        b = cv2.remap(bg, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        d = p - b
        cb = self._c - b
        dd = (d * d).sum(axis=2)
        cc = (cb * cb).sum(axis=2)
        a = (d * cb).sum(axis=2) / np.maximum(cc, 900.0)
        ok = (dd > 3.0 * self.appearance.pixel_gate ** 2) & (dd - a * a * cc < 0.25 * dd)
        return np.where(ok, np.clip(a, 0.0, 1.0), 0.0).astype(np.float32), x0, y0

    def _refine(self, img: np.ndarray, bg: np.ndarray, cand: Candidate) -> None:
        """Fit a blurred ball to the candidate at full resolution: ``cand.fit`` (R^2) and
        its centre (the full-resolution coverage centroid).

        The component of full-resolution coverage >= :data:`FIT_LEVEL` nearest the
        candidate's centre (grown by 2 px for the soft edge; other things in the window
        are left out) is fitted by :func:`pp_vision.fits.streak_lm_fit` (a disc swept
        along a streak); ``R^2 = 1 - residual / variance`` of the coverage over the window,
        -1 at worst. A ball fits well; a bright patch cut by a straight edge, a corner, a
        ragged texture or a cluster fits badly.
        """
        w, x0, y0 = self.full_coverage(img, bg, cand.u, cand.v,
                                       cand.radius + 0.5 * cand.length + 5.0)
        n, labels = cv2.connectedComponents((w >= FIT_LEVEL).view(np.uint8), connectivity=8)
        if n < 2:
            return
        ys, xs = np.nonzero(labels)
        k = int(np.argmin((xs + x0 - cand.u) ** 2 + (ys + y0 - cand.v) ** 2))
        keep = cv2.dilate((labels == labels[ys[k], xs[k]]).view(np.uint8),
                          _GROW).astype(bool)
        wk = np.where(keep, w, 0.0).astype(np.float32)
        m = cv2.moments(wk)
        var = float(wk.var())
        if m['m00'] < 1.0 or var <= 0.0:
            return
        cu, cv = m['m10'] / m['m00'], m['m01'] / m['m00']
        rms = streak_lm_fit(wk, 0, 0, cu, cv, cand.radius, 1.0)[4]
        cand.fit = max(1.0 - rms * rms / var, -1.0)
        cand.u, cand.v = cu + x0, cv + y0

    def _measure(self, small: np.ndarray, bg: np.ndarray, w: np.ndarray, dd: np.ndarray,
                 mask: np.ndarray, x0: int, y0: int, static: Optional[np.ndarray] = None
                 ) -> Optional[Candidate]:
        """Measure and score one component (``mask``) of a coarse window at (x0, y0)."""
        a = self.appearance
        f = self._f
        blob = cv2.dilate(mask.view(np.uint8), _K3).astype(bool)
        sub = np.where(blob, w, 0.0).astype(np.float32)
        m = cv2.moments(sub)
        m00 = m['m00']
        if m00 <= 1.0:
            return None
        a20, a02, a11 = m['mu20'] / m00, m['mu02'] / m00, m['mu11'] / m00
        mean = 0.5 * (a20 + a02)
        dev = math.sqrt(0.25 * (a20 - a02) ** 2 + a11 * a11)
        r, ln = streak_fit(m00, max(mean - dev, 1e-6), mean + dev)
        fill = m00 / (math.pi * r * r + 2.0 * r * ln)
        contrast = math.sqrt(float(dd[blob].mean()) / 3.0)
        rest = ~blob
        ring = float(w[rest].mean()) if rest.any() else 0.0
        core = sub >= CORE_COVERAGE
        pix = small[core].astype(np.float64)
        bgr = pix.mean(axis=0)
        own = unmixed_colour(pix, bg[core], sub[core])
        lab = cv2.cvtColor(np.uint8(np.clip(np.stack([bgr, own]) + 0.5, 0, 255)).reshape(
            1, 2, 3), cv2.COLOR_BGR2LAB).reshape(2, 3).astype(np.float64)
        # brightness of the core as seen (lit or shaded), chroma of the ball's own colour
        lab = np.array([lab[0, 0], lab[1, 1], lab[1, 2]])
        dx = lab - self._mu
        colour = chi2_3_tail(float(dx @ self._icov @ dx))
        r_full, ln_full = r * f, ln * f
        span = a.max_radius - a.min_radius
        size = soft(r_full, a.min_radius, a.max_radius, a.radius_margin * span)
        shape = soft(ln / r, 0.0, a.max_streak_ratio, 1.0)
        shape *= soft(fill, a.min_fill, a.max_fill, 0.1)
        con = min(1.0, contrast / a.min_contrast) ** 2
        iso = soft(ring, 0.0, a.max_ring_weight, a.max_ring_weight)
        terms = (colour, size, shape, con, iso)
        score = math.prod(t ** e for t, e in zip(terms, TERM_EXPONENTS))
        if static is not None:
            change = small[core].astype(np.float32) - static[core]
            moved = math.sqrt(float((change * change).mean()) / 3.0)
            score *= min(1.0, moved / (0.5 * contrast)) ** 2
        # centre of a coarse pixel (i, j) is full pixel f i + (f - 1) / 2
        u = (x0 + m['m10'] / m00) * f + 0.5 * (f - 1)
        v = (y0 + m['m01'] / m00) * f + 0.5 * (f - 1)
        return Candidate(u, v, r_full, ln_full, fill, contrast, ring,
                         (float(lab[0]), float(lab[1]), float(lab[2])),
                         (float(bgr[0]), float(bgr[1]), float(bgr[2])),
                         terms, score)
