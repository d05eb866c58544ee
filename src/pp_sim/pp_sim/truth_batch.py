"""The world's truth in batches for the simulated cameras: when a batch goes out (no rclpy).

The sim node publishes every 1 kHz truth sample on `ball/truth` and, for the camera
processes, the same samples grouped on `ball/truth_batch` (pp_msgs/BallTruthBatch), so
that a camera takes one callback per batch instead of one per sample. A batch that waits
too long makes a camera wait: a camera renders frame k once its clock has passed the end
of the exposure and the truth covers it (pp_sim.camera_sim), so a sample the cameras need
must be out before world time passes it. :class:`TruthBatcher` holds the samples not yet
sent and says when they go:

* a batch is full at `size` samples and goes at once;
* before a /clock publication at world time t, every sample at or before t goes (the
  clock would move the cameras' time past them: their frames would wait for the truth);
* at the end of a ball (its verdict), the rest of that ball goes;
* when the world is held for a lagging camera (pp_sim.pacing), the pending samples go:
  that camera may be waiting for them, and the world would wait for the camera;
* at shutdown, what is left goes.

With the clock on (the sim node's default) a batch therefore holds the samples of one
world tick, at most `size`: at rate 1 and a 2 ms tick two samples, more when the world
catches up after a stall or runs faster than real time, or with a longer `tick`.
"""

from dataclasses import dataclass
from typing import Iterable, List, Optional

import numpy as np

from pp_sim.world import TruthSample

#: [s] the resolution of the stamps: a sample within it of a clock is at that clock (the
#: world's sample grid and its clock are floats that may differ in the last bits)
STAMP_RESOLUTION = 1e-9


@dataclass
class TruthBatch:
    """N consecutive true ball states as flat arrays (the camera's view: no spin)."""

    t: np.ndarray          #: (N,) world time of each sample [s], non-decreasing
    traj_id: np.ndarray    #: (N,) trajectory id of each sample
    p: np.ndarray          #: (N, 3) positions [m]
    v: np.ndarray          #: (N, 3) velocities [m/s]

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        n = len(self.t)
        self.traj_id = np.asarray(self.traj_id, dtype=np.int64).reshape(-1)
        self.p = np.asarray(self.p, dtype=float)
        self.v = np.asarray(self.v, dtype=float)
        if n == 0:
            raise ValueError('sample_times: a batch holds at least one sample')
        for name, arr, shape in (('trajectory_id', self.traj_id, (n,)),
                                 ('positions', self.p, (n, 3)),
                                 ('velocities', self.v, (n, 3))):
            if arr.shape != shape:
                raise ValueError(f'{name}: {arr.size} values for {n} samples '
                                 f'(expected {int(np.prod(shape))})')
        for name, arr in (('sample_times', self.t), ('positions', self.p),
                          ('velocities', self.v)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f'{name} is not finite')
        if n > 1 and np.any(np.diff(self.t) < 0.0):
            raise ValueError('sample_times go back in time within the batch')

    def __len__(self) -> int:
        return len(self.t)


class TruthBatcher:
    """Groups the world's truth samples into batches; the rules are in the module doc."""

    def __init__(self, size: int = 10):
        if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
            raise ValueError(f'size must be an integer >= 1, got {size!r}')
        self.size = int(size)
        self._pending: List[TruthSample] = []

    @property
    def pending(self) -> int:
        """Samples held, not yet in a batch."""
        return len(self._pending)

    def add(self, samples: Iterable[TruthSample]) -> List[List[TruthSample]]:
        """Take new samples (in time order); returns the batches they filled."""
        out = []
        for s in samples:
            if self._pending and s.t < self._pending[-1].t:
                raise ValueError(f'truth time went back: {s.t} < {self._pending[-1].t}')
            self._pending.append(s)
            if len(self._pending) >= self.size:
                out.append(self._pending)
                self._pending = []
        return out

    def before_clock(self, t: float) -> List[List[TruthSample]]:
        """The batch to send before /clock says world time `t`: the pending samples at or
        before `t`, to STAMP_RESOLUTION (none when there are none)."""
        n = sum(1 for s in self._pending if s.t <= t + STAMP_RESOLUTION)
        if n == 0:
            return []
        batch, self._pending = self._pending[:n], self._pending[n:]
        return [batch]

    def tick(self, samples: Iterable[TruthSample], clock: Optional[float],
             ball_ended: bool = False, held: bool = False) -> List[List[TruthSample]]:
        """The batches of one world tick, in the order to send them: the tick's new
        `samples`, `clock` the world time its /clock will say (None: no clock published),
        `ball_ended` whether a ball got its verdict in it, `held` whether the world was
        held for a lagging camera in it (the rules of the module doc)."""
        out = self.add(samples)
        if ball_ended or held:
            out += self.flush()
        if clock is not None:
            out += self.before_clock(clock)
        return out

    def flush(self) -> List[List[TruthSample]]:
        """Every pending sample as one batch (end of a ball, the world held, shutdown)."""
        if not self._pending:
            return []
        batch, self._pending = self._pending, []
        return [batch]
