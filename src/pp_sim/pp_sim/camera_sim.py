"""A simulated camera: renders frames from the true ball state and runs the ball detector.

The core of `pp_sim.camera_node` (no rclpy). Truth samples (time, position, velocity) are
fed in as they arrive; frames are exposed on a fixed schedule of world time (frame k is
centred on `phase + k / fps`); a frame is rendered once the truth covers its whole
exposure (or world time has passed it with no ball in flight, which gives an empty frame),
then pp_vision's detector core runs on it, exactly as it would on a real camera's image.

The truth comes in batches of consecutive samples (`add_truth_batch`: the sim node's
`ball/truth_batch`, pp_sim.truth_batch) and is held in a :class:`TruthBuffer`: flat numpy
arrays, oldest samples dropped from the front, so that a frame's exposure path is read
from a view of the few samples around its exposure (`TruthBuffer.window`), never a copy of
the whole history.

Truth (1 kHz) and world time (`/clock`, one per world tick) come on two topics. When the
camera process falls behind, its executor takes one message of each ready subscription
in turn, so the clock's backlog drains faster (in world time) than the truth's and the
clock runs ahead of the truth. A frame that no truth covers yet is therefore taken as
ball-less only when the truth stream has gone quiet on the steady clock (`truth_quiet`
seconds without a sample: the flight is over, not merely queued), whatever world time
says. (A rule in world time would deadlock a world that waits for its cameras:
sim.max_camera_lag.)
"""

import time
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from pp_sim.render import no_ball_path, Renderer, RenderConfig, RenderResult
from pp_sim.truth_batch import TruthBatch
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


#: [s] the largest spacing of truth samples within one flight (a larger gap: no ball)
MAX_SAMPLE_GAP = 0.01


class TruthBuffer:
    """True ball states in time order, in flat arrays that grow at the back and are
    dropped from the front (a ring that compacts in place when its end is reached)."""

    def __init__(self, capacity: int = 1024):
        self._t = np.empty(capacity)
        self._ids = np.empty(capacity, dtype=np.int64)
        self._p = np.empty((capacity, 3))
        self._v = np.empty((capacity, 3))
        self._lo = self._hi = 0

    def __len__(self) -> int:
        return self._hi - self._lo

    @property
    def first(self) -> float:
        """Time of the oldest sample held [s] (the buffer must not be empty)."""
        return float(self._t[self._lo])

    @property
    def last(self) -> float:
        """Time of the newest sample held [s] (the buffer must not be empty)."""
        return float(self._t[self._hi - 1])

    def append(self, batch: TruthBatch) -> None:
        """Add a batch after the samples held; ValueError if it starts before the newest."""
        if len(self) and batch.t[0] < self.last:
            raise ValueError(f'truth time went back: {float(batch.t[0])} < {self.last}')
        n = len(batch)
        if self._hi + n > len(self._t):
            self._make_room(n)
        sl = slice(self._hi, self._hi + n)
        self._t[sl], self._ids[sl], self._p[sl], self._v[sl] = (batch.t, batch.traj_id,
                                                                batch.p, batch.v)
        self._hi += n

    def _make_room(self, n: int) -> None:
        """Move the samples held to the front; grow the arrays if they still do not fit."""
        live = len(self)
        cap = len(self._t)
        while live + n > cap:
            cap *= 2
        if cap != len(self._t):
            arrays = [np.empty((cap,) + a.shape[1:], dtype=a.dtype)
                      for a in (self._t, self._ids, self._p, self._v)]
        else:
            arrays = [self._t, self._ids, self._p, self._v]
        for new, old in zip(arrays, (self._t, self._ids, self._p, self._v)):
            new[:live] = old[self._lo:self._hi]
        self._t, self._ids, self._p, self._v = arrays
        self._lo, self._hi = 0, live

    def drop_before(self, oldest: float) -> None:
        """Forget the samples before `oldest` [s]."""
        self._lo += int(np.searchsorted(self._t[self._lo:self._hi], oldest, side='left'))

    def window(self, t0: float, t1: float) -> Optional[Tuple[np.ndarray, np.ndarray]]:
        """Times and positions of the samples that span [t0, t1]: from the last sample at
        or before `t0` to the first at or after `t1`, as views into the buffer; None when
        the samples held do not cover it, or a gap or a change of ball lies within."""
        lo, hi = self._lo, self._hi
        if hi == lo or self._t[hi - 1] < t1 or self._t[lo] > t0:
            return None
        ts = self._t[lo:hi]
        i0 = int(np.searchsorted(ts, t0, side='right')) - 1
        i1 = int(np.searchsorted(ts, t1, side='left'))
        if (i1 >= len(ts) or ts[i1] - ts[i0] > MAX_SAMPLE_GAP
                or self._ids[lo + i0] != self._ids[lo + i1]):
            return None                             # a gap: the ball is not in flight
        return ts[i0:i1 + 1], self._p[lo + i0:lo + i1 + 1]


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
        self.truth = TruthBuffer()
        self._no_ball = no_ball_path(self.camera)

    def frame_time(self, index: int) -> float:
        """Middle of the exposure of frame `index` [s]."""
        return self.phase + index * self.period

    def add_truth(self, t: float, traj_id: int, p, v, wall: Optional[float] = None) -> None:
        """Buffer one true ball state (in time order), received at steady time `wall`."""
        self.add_truth_batch(TruthBatch(t=[t], traj_id=[traj_id], p=np.reshape(p, (1, 3)),
                                        v=np.reshape(v, (1, 3))), wall)

    def add_truth_batch(self, batch: TruthBatch, wall: Optional[float] = None) -> None:
        """Buffer consecutive true ball states (after those held; ValueError, and nothing
        kept, if the batch starts before the newest), received at steady time `wall`."""
        self.truth.append(batch)
        self._last_truth_wall = time.monotonic() if wall is None else wall
        # drop what the next frame no longer needs, keeping at least `keep` seconds; when
        # the camera runs slower than real time its frames lag the truth, so up to
        # 10 x `keep` seconds are held for them
        t = self.truth.last
        oldest = min(self.frame_time(self.next_index) - self.exposure - 0.01, t - self.keep)
        self.truth.drop_before(max(oldest, t - 10.0 * self.keep))

    def skip_to(self, t: float) -> None:
        """Skip frames whose exposure ends before `t` (e.g. on start-up)."""
        self.next_index = max(self.next_index,
                              int(np.ceil((t - self.phase - self.exposure / 2) / self.period)))

    def _exposure_path(self, t0: float, t1: float) -> Optional[np.ndarray]:
        """Ball positions across [t0, t1], or None when no ball is in flight then."""
        window = self.truth.window(t0, t1)
        if window is None:
            return None
        tt, ps = window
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
            truth_pending = (len(self.truth) > 0 and self.truth.last < t1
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
