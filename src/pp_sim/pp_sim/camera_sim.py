"""A simulated camera: renders frames from the true ball state and runs the ball detector.

The core of `pp_sim.camera_node` (no rclpy). Truth samples (time, position, velocity) are
fed in as they arrive; frames are exposed on a fixed schedule of world time (frame k is
centred on `phase + k / fps`); a frame is rendered once the truth covers its whole
exposure (or world time has passed it with no ball in flight, which gives an empty frame),
then pp_vision's detector core runs on it, exactly as it would on a real camera's image.

Truth (1 kHz) and world time (`/clock`, one per world tick) come on two topics. When the
camera process falls behind, its executor takes one message of each ready subscription
in turn, so the clock's backlog drains faster (in world time) than the truth's and the
clock runs ahead of the truth. A frame that no truth covers yet is therefore taken as
ball-less only when the truth stream has gone quiet on the steady clock (`truth_quiet`
seconds without a sample: the flight is over, not merely queued), whatever world time
says. (A rule in world time would deadlock a world that waits for its cameras:
sim.max_camera_lag.)
"""

import collections
import itertools
import time
from dataclasses import dataclass
from typing import Deque, List, Optional

import numpy as np

from pp_sim.render import Renderer, RenderConfig, RenderResult
from pp_vision.camera import CameraModel
from pp_vision.detector import BallDetector, Detection
from pp_vision.detector_config import DetectorConfig


@dataclass
class Frame:
    """One simulated frame: its exposure stamp, the detection and the render truth."""

    index: int
    stamp: float                    #: middle of the exposure [s] (world time)
    detection: Optional[Detection]  #: None when the camera runs no detector
    truth: RenderResult
    processing_time: float          #: detector time [s] (0 without a detector)


class SimCamera:
    """Frames of one camera of the rig, rendered from the truth and run through the detector.

    `n_exposure_samples` truth positions span each exposure (the renderer resamples them
    finely for the motion blur). `keep` seconds of truth are buffered. `detector` None:
    frames are rendered only (`Frame.detection` None).
    """

    def __init__(self, camera: CameraModel, render: RenderConfig = RenderConfig(),
                 detector: Optional[DetectorConfig] = DetectorConfig(), phase: float = 0.0,
                 seed: int = 0, n_exposure_samples: int = 5, keep: float = 0.5,
                 truth_quiet: float = 0.2):
        self.renderer = Renderer(camera, render, seed=seed)
        self.camera = self.renderer.camera          # scaled as the render config asks
        self.detector = BallDetector(detector) if detector is not None else None
        self.period = 1.0 / camera.fps
        self.exposure = camera.exposure
        self.phase = phase
        self.next_index = 0
        self.n_samples = n_exposure_samples
        self.keep = keep
        self.truth_quiet = truth_quiet
        self._last_truth_wall = -float('inf')
        self._t: Deque[float] = collections.deque()
        self._p: Deque[np.ndarray] = collections.deque()
        self._v: Deque[np.ndarray] = collections.deque()
        self._ids: Deque[int] = collections.deque()
        # a ball position 10 m behind the camera: renders an empty frame
        self._no_ball = (self.camera.center - 10.0 * self.camera.R_table_from_cam[:, 2])[None]

    def frame_time(self, index: int) -> float:
        """Middle of the exposure of frame `index` [s]."""
        return self.phase + index * self.period

    def add_truth(self, t: float, traj_id: int, p, v, wall: Optional[float] = None) -> None:
        """Buffer one true ball state (in time order), received at steady time `wall`."""
        if self._t and t < self._t[-1]:
            raise ValueError(f'truth time went back: {t} < {self._t[-1]}')
        self._last_truth_wall = time.monotonic() if wall is None else wall
        self._t.append(t)
        self._p.append(np.asarray(p, dtype=float))
        self._v.append(np.asarray(v, dtype=float))
        self._ids.append(traj_id)
        # drop what the next frame no longer needs, keeping at least `keep` seconds; when
        # the camera runs slower than real time its frames lag the truth, so up to
        # 10 x `keep` seconds are held for them
        oldest = min(self.frame_time(self.next_index) - self.exposure - 0.01, t - self.keep)
        oldest = max(oldest, t - 10.0 * self.keep)
        while self._t and self._t[0] < oldest:
            for q in (self._t, self._p, self._v, self._ids):
                q.popleft()

    def skip_to(self, t: float) -> None:
        """Skip frames whose exposure ends before `t` (e.g. on start-up)."""
        self.next_index = max(self.next_index,
                              int(np.ceil((t - self.phase - self.exposure / 2) / self.period)))

    def _exposure_path(self, t0: float, t1: float) -> Optional[np.ndarray]:
        """Ball positions across [t0, t1], or None when no ball is in flight then."""
        if not self._t or self._t[-1] < t1 or self._t[0] > t0:
            return None
        ts = np.asarray(self._t)
        i0 = int(np.searchsorted(ts, t0, side='right')) - 1
        i1 = int(np.searchsorted(ts, t1, side='left'))
        if i1 >= len(ts) or ts[i1] - ts[i0] > 0.01 or self._ids[i0] != self._ids[i1]:
            return None                             # a gap: the ball is not in flight
        ps = np.asarray(list(itertools.islice(self._p, i0, i1 + 1)))
        tt = ts[i0:i1 + 1]
        taus = np.linspace(t0, t1, self.n_samples)
        return np.stack([np.interp(taus, tt, ps[:, k]) for k in range(3)], axis=1)

    def advance(self, now: float, max_frames: int = 50,
                wall: Optional[float] = None) -> List[Frame]:
        """Render and detect every frame whose exposure has ended by world time `now`.

        A frame the truth has not reached yet waits while the last truth sample arrived
        less than `truth_quiet` of steady time (`wall`, default now) ago; after that a
        frame no truth covers is ball-less.
        """
        wall = time.monotonic() if wall is None else wall
        frames = []
        while len(frames) < max_frames:
            t = self.frame_time(self.next_index)
            t0, t1 = t - self.exposure / 2, t + self.exposure / 2
            if now < t1:
                break
            # truth and clock travel on different topics: a frame past the last truth
            # sample waits for it while the truth still flows
            truth_pending = (bool(self._t) and self._t[-1] < t1
                             and wall - self._last_truth_wall < self.truth_quiet)
            if truth_pending:
                break
            path = self._exposure_path(t0, t1)
            result = self.renderer.render(path if path is not None else self._no_ball)
            det, dt = None, 0.0
            if self.detector is not None:
                t_start = time.perf_counter()
                det = self.detector.detect(result.image)
                dt = time.perf_counter() - t_start
            frames.append(Frame(self.next_index, t, det, result, dt))
            self.next_index += 1
        return frames
