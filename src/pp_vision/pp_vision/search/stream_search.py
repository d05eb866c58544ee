"""The cluttered-frame search on one camera's stream: :class:`StreamSearch`.

Pure core (numpy and OpenCV, no rclpy). :class:`pp_vision.search.candidates.BallSearch` judges one
frame on its own (the ball's colour, size, roundness under blur, local contrast, isolation
and a full-resolution fit). A fixed camera's stream adds two cues it cannot have alone:

* **Motion against the background**: every other frame of the first ones, then every
  ``background_every``-th frame (at the search's coarse resolution) goes into a ring of
  ``background_frames``; their per-pixel median is
  the scene without the ball (a moving ball is in few of them), refreshed as the ring
  turns over, so slow changes (light, a chair moved) are followed. With it every candidate
  also needs to differ from that background (the *motion* term of
  :meth:`BallSearch.set_background`): a white wall, a shirt hanging still or a sticker
  drop out. The first frames, before :data:`MIN_BACKGROUND` samples exist, are searched
  on their own (single-frame mode), as ``pp detect`` does; from the fifth frame on, the
  motion term is used.
* **Temporal consistency with the track**: once found, the ball is predicted at constant
  velocity from its last two detections and only a window around the prediction is
  searched (large enough for the local background's opening). Each candidate there scores
  ``score * exp(-d^2 / (2 s^2))``, ``d`` its distance from the prediction and ``s =
  track_gate * (radius + predicted motion)``; the best is the ball when its own score is
  at least ``track_min_score`` (a ball already tracked needs less evidence than one found
  from nothing). After ``max_coast`` frames without it the whole frame is searched again.
  A track whose centre stays within ``static_px`` over ``static_frames`` frames is not a
  ball in play (a white cup, a lamp's glint): it is dropped and the full search runs.
  ``confirm_frames`` > 1 reports a new track only once it has been tracked that many
  frames (fewer false detections, the first frames of each flight lost); 1 reports the
  first frame, as a single frame must.

Detections are :class:`pp_vision.detector.Detection`, as the tracking detector's.
"""

import collections
from dataclasses import dataclass, field
import math
from typing import Any, Deque, List, Optional, Tuple

import numpy as np

from pp_vision.search.candidates import BallSearch, Candidate, OPENING_PER_RADIUS
from pp_vision.detector import Detection
from pp_vision.images import check_image
from pp_vision.search.presets import BallAppearance

#: Background samples needed before the motion term is used.
MIN_BACKGROUND = 3


def _field(default: Any, doc: str) -> Any:
    return field(default=default, metadata={'doc': doc})


@dataclass(frozen=True)
class StreamSettings:
    """Settings of :class:`StreamSearch` (module docstring); ``stream.<field>`` parameters
    of the detector node."""

    background_frames: int = _field(
        15, 'frames in the running median background (0: no background, every frame '
        'searched on its own)')
    background_every: int = _field(
        8, 'frames between two background samples')
    track_gate: float = _field(
        2.0, 'prediction gate: a tracked candidate scores exp(-d^2 / 2 s^2), s = '
        'track_gate * (radius + predicted motion) [1]')
    track_min_score: float = _field(
        0.05, 'least own score of a candidate near the prediction to continue the track')
    max_coast: int = _field(
        2, 'frames without the ball before the whole frame is searched again')
    static_frames: int = _field(
        4, 'a track that stays within static_px for this many frames is dropped (0: off)')
    static_px: float = _field(
        3.0, 'largest motion of a dropped static track over static_frames [px]')
    confirm_frames: int = _field(
        1, 'frames a new track must be followed before it is reported (1: at once)')

    def __post_init__(self) -> None:
        """Check ranges; ValueError names the field."""
        checks = {
            'background_frames': self.background_frames == 0
            or MIN_BACKGROUND <= self.background_frames <= 101,
            'background_every': 1 <= self.background_every <= 1000,
            'track_gate': self.track_gate > 0.0,
            'track_min_score': 0.0 <= self.track_min_score < 1.0,
            'max_coast': 0 <= self.max_coast <= 100,
            'static_frames': 0 <= self.static_frames <= 1000,
            'static_px': self.static_px >= 0.0,
            'confirm_frames': 1 <= self.confirm_frames <= 100,
        }
        for key, ok in checks.items():
            if not ok:
                raise ValueError(f'{key}: out of range, got {getattr(self, key)!r}')


class StreamSearch:
    """The ball of ``appearance`` in one fixed camera's frames, fed in order."""

    def __init__(self, appearance: BallAppearance,
                 settings: StreamSettings = StreamSettings()) -> None:
        """Prepare the search; no frame seen yet."""
        self.appearance = appearance
        self.settings = settings
        self.search = BallSearch(appearance)
        f = int(appearance.coarse_factor)
        # the local background needs context about the opening's square on each side
        self._reach = (math.ceil(OPENING_PER_RADIUS * appearance.max_radius / f) + 3) * f
        self.reset()

    def reset(self) -> None:
        """Forget the track and the background (another camera or scene)."""
        self._shape: Optional[Tuple[int, ...]] = None
        self._frame = 0
        self._ring: Deque[np.ndarray] = collections.deque(
            maxlen=max(self.settings.background_frames, 1))
        self._since_median = 0
        self._last_sample = 0
        self.search.set_shrunk_background(None)
        # dropped static tracks (u, v, frame), left out of the full search until the
        # background has had time to take them in
        self._spots: List[Tuple[float, float, int]] = []
        self._spot_life = max(self.settings.background_frames, 1) * \
            self.settings.background_every
        self._reset_track()

    def _reset_track(self) -> None:
        self._points: List[Tuple[int, float, float, float]] = []    # frame, u, v, radius
        self._missed = 0
        self._followed = 0
        self._path: Deque[Tuple[float, float]] = collections.deque(
            maxlen=max(self.settings.static_frames, 1))

    @property
    def tracking(self) -> bool:
        """Whether a track is followed."""
        return bool(self._points)

    @property
    def has_background(self) -> bool:
        """Whether the motion term is in use."""
        return len(self._ring) >= MIN_BACKGROUND and self.settings.background_frames > 0

    # ------------------------------------------------------------------ public
    def detect(self, image: np.ndarray) -> Detection:
        """The ball in the next BGR frame of the stream."""
        img = check_image(image)
        if img.ndim != 3:
            raise ValueError('image: the ball appearance search needs colour (BGR) frames')
        if img.shape != self._shape:
            self.reset()
            self._shape = img.shape
        self._frame += 1
        self._sample_background(img)
        cand, tracked = None, False
        if self._points:
            cand = self._track_step(img)
            if cand is _COAST:
                return Detection()
            tracked = cand is not None
        if cand is None:
            self._reset_track()
            cand = self._full_search(img)
        if cand is None:
            return Detection()
        if self._hit(cand):
            return Detection()          # a static track, dropped
        if self._followed < self.settings.confirm_frames:
            return Detection()
        return Detection(found=True, u=cand.u, v=cand.v, radius=cand.radius,
                         score=cand.score, tracked=tracked)

    def _full_search(self, img: np.ndarray) -> Optional[Candidate]:
        """The best candidate of the whole frame away from the dropped static tracks."""
        s = self.settings
        self._spots = [sp for sp in self._spots if self._frame - sp[2] <= self._spot_life]
        for c in self.search.full_search(img):
            if not self.search.passes(c):
                break
            if not any(math.hypot(c.u - u, c.v - v) <= s.static_px + c.radius
                       for u, v, _ in self._spots):
                return c
        return None

    # ------------------------------------------------------------------ background
    def _sample_background(self, img: np.ndarray) -> None:
        s = self.settings
        # the first samples every other frame (the motion term from the 5th frame on),
        # then every background_every-th
        every = 2 if len(self._ring) < MIN_BACKGROUND else s.background_every
        if s.background_frames <= 0 or (self._frame - 1 - self._last_sample) % every:
            return
        self._last_sample = self._frame - 1
        self._ring.append(self.search.shrink(img))
        self._since_median += 1
        n = len(self._ring)
        # a new median while the ring fills, then each time a third of it turned over
        if n >= MIN_BACKGROUND and (n < s.background_frames
                                    or self._since_median * 3 >= s.background_frames):
            self.search.set_shrunk_background(np.median(np.stack(self._ring), axis=0))
            self._since_median = 0

    # ------------------------------------------------------------------ track
    def _predict(self) -> Tuple[float, float, float]:
        """Predicted centre in this frame and the predicted motion [px] (-1: unknown)."""
        f1, u1, v1, _ = self._points[-1]
        if len(self._points) < 2:
            return u1, v1, -1.0
        f0, u0, v0, _ = self._points[-2]
        k = (self._frame - f1) / (f1 - f0)
        du, dv = k * (u1 - u0), k * (v1 - v0)
        return u1 + du, v1 + dv, math.hypot(du, dv)

    def _track_step(self, img: np.ndarray) -> Optional[Candidate]:
        """The candidate continuing the track in a window around the prediction."""
        s = self.settings
        pu, pv, motion = self._predict()
        radius = self._points[-1][3]
        # an unknown velocity: allow for a fast ball's motion (the largest streak)
        move = motion if motion >= 0.0 else self.appearance.max_streak_ratio * radius
        half = self._reach + move * (1 + self._missed) + 2.0 * radius
        cands = self.search.search(img, (int(pu - half), int(pv - half),
                                         int(pu + half) + 1, int(pv + half) + 1))
        sigma = s.track_gate * (radius + move * (1 + self._missed))
        best, best_w = None, 0.0
        for c in cands:
            if c.score < s.track_min_score:
                continue
            w = c.score * math.exp(-0.5 * ((c.u - pu) ** 2 + (c.v - pv) ** 2) / sigma ** 2)
            if w > best_w:
                best, best_w = c, w
        if best is None:
            self._missed += 1
            if self._missed > s.max_coast:
                return None
            # coast: the track stands, this frame has no ball
            return _COAST
        return best

    def _hit(self, cand: Candidate) -> bool:
        """Take ``cand`` into the track; True when the track is static and dropped."""
        if cand is _COAST:
            return False
        self._points = (self._points + [(self._frame, cand.u, cand.v, cand.radius)])[-2:]
        self._missed = 0
        self._followed += 1
        s = self.settings
        if s.static_frames > 0:
            self._path.append((cand.u, cand.v))
            if len(self._path) >= s.static_frames:
                p = np.asarray(self._path)
                if float(np.max(np.hypot(*(p - p[-1]).T))) <= s.static_px:
                    self._spots.append((cand.u, cand.v, self._frame))
                    self._reset_track()
                    return True
        return False


#: The track's placeholder for a frame it coasts through.
_COAST = Candidate(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                   (0.0, 0.0, 0.0, 0.0, 0.0), 0.0)
