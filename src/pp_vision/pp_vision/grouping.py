"""Frame grouping of the fusion core: the detections of one instant from every camera.

Paper 000 section 2.1 triggers all cameras from a master camera, so the frames of one
instant carry nearly the same stamp. :class:`FrameGrouper` collects them by stamp and emits
each group once it is complete, or complete as it will be, in stamp order.

Stamps are input like any other and can be wrong; no single camera can stop the grouping.
Each camera's stream must run forward; the grouper's time is the *rig clock*, the median of
the latest stamps of the cameras heard from recently (of the two middle ones, the later,
unless it is more than ``max_jump`` from the clock), so one camera alone cannot move it:

* a detection further than ``max_jump`` from the rig clock (far future or far past) is not
  grouped (``off_clock``); its camera's stream follows it, and restarts at its next frame on
  the clock;
* a stamp not after its camera's previous one is refused (``out_of_order``); a second one
  in a row that runs forward from the first restarts that camera's stream there
  (``stream_restart``): a camera whose clock stepped back is not blocked until it catches
  up;
* when the rig clock itself goes back by more than ``max_delay`` (most cameras restarted
  their streams: a replay from its start, a clock reset), the pending instants are dropped
  and grouping starts afresh (``clock_reset``; :attr:`FrameGrouper.resets`).

Time is always passed in (detection stamps [s]); nothing here reads a clock.
"""

from dataclasses import dataclass, field
import logging
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from pp_common.faults import FaultLog

_LOG = logging.getLogger(__name__)

#: a camera counts toward the rig clock while it has sent one of the last this many
#: detections per camera of the rig (a stopped camera's old stamp must not hold the clock)
ACTIVE_WINDOW = 64

#: at most this many instants wait at once; beyond, the oldest is emitted as it is (stamps
#: scattered by bad input must not grow the queue: 169 fps for 1 s of max_delay is ~170)
MAX_PENDING = 2000

#: the kinds of bad input the grouper counts
GROUPER_FAULTS = ('unknown_camera', 'non_finite', 'out_of_order', 'stream_restart',
                  'off_clock', 'late', 'clock_reset')


def finite(value: Any, name: str) -> float:
    """``value`` as a finite float, else ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value):
        raise ValueError(f'{name}: expected a finite number, got {value!r}')
    return float(value)


@dataclass
class Group:
    """Detections of one instant.

    Attributes:
        stamp: mean of the member stamps [s].
        observations: camera name -> the detection passed to :meth:`FrameGrouper.add`.
        stamps: camera name -> that detection's stamp [s].
    """

    stamp: float
    observations: Dict[str, Any] = field(default_factory=dict)
    stamps: Dict[str, float] = field(default_factory=dict)

    def _add(self, camera: str, stamp: float, detection: Any) -> None:
        """Add one member and update the mean stamp."""
        self.observations[camera] = detection
        self.stamps[camera] = stamp
        self.stamp = float(np.mean(list(self.stamps.values())))


class FrameGrouper:
    """Groups per-camera detections of the same instant by stamp.

    A detection joins the pending group whose stamp is nearest within ``tolerance`` and that
    has nothing from its camera yet, else it opens a new group. The oldest pending group is
    emitted once every camera has reported for it, or every missing camera has already
    reported a later frame (stamp beyond the group's by more than ``tolerance``; each camera's
    detections arrive in stamp order, cameras may interleave in any order) or is off the
    clock, or the rig clock is more than ``max_delay`` past it (a camera that stopped).
    Groups come out in stamp order; a detection older than an emitted group is dropped and
    counted (``late``). Bad stamps: see the module doc.
    """

    def __init__(self, camera_names: Sequence[str], tolerance: float,
                 max_delay: float = 0.1, max_jump: float = 5.0,
                 faults: Optional[FaultLog] = None) -> None:
        """Group detections of ``camera_names`` whose stamps agree within ``tolerance`` [s].

        Use a tolerance below half a frame period; 0 groups equal stamps only
        (hardware-triggered cameras). ``max_delay`` [s, stamp time]: a group is emitted at the
        latest when the rig clock is this much past it. ``max_jump`` [s]: a detection further
        than this from the rig clock is off the clock (must exceed ``max_delay``).
        ``faults``: where bad input is counted (a new FaultLog if None).
        """
        names = list(camera_names)
        if not names or not all(isinstance(n, str) and n for n in names):
            raise ValueError(f'camera_names: expected non-empty strings, got {camera_names!r}')
        if len(set(names)) != len(names):
            raise ValueError(f'camera_names: names must be unique, got {names}')
        self.camera_names: Tuple[str, ...] = tuple(names)
        self.tolerance = finite(tolerance, 'tolerance')
        if self.tolerance < 0.0:
            raise ValueError(f'tolerance: must be >= 0, got {tolerance!r}')
        self.max_delay = finite(max_delay, 'max_delay')
        if not self.max_delay > 0.0:
            raise ValueError(f'max_delay: must be > 0, got {max_delay!r}')
        self.max_jump = finite(max_jump, 'max_jump')
        if not self.max_jump > self.max_delay:
            raise ValueError(f'max_jump: must be > max_delay = {self.max_delay}, got '
                             f'{max_jump!r}')
        self.faults = faults if faults is not None else FaultLog(GROUPER_FAULTS)
        self._pending: List[Group] = []
        self._last: Dict[str, float] = {}
        self._off: Dict[str, bool] = {}            # camera's latest detection off the clock
        self._refused: Dict[str, float] = {}       # camera's latest out-of-order stamp
        self._heard: Dict[str, int] = {}           # detection count at its latest
        self._count = 0
        self._clock = -math.inf
        self._emitted = -math.inf
        #: Detections dropped because their instant had already been emitted.
        self.dropped = 0
        #: Times the rig clock went back and grouping started afresh.
        self.resets = 0

    @property
    def pending(self) -> int:
        """Number of groups waiting for more cameras."""
        return len(self._pending)

    @property
    def clock(self) -> float:
        """The rig clock [s] (-inf before the first detection)."""
        return self._clock

    def add(self, camera: str, stamp: float, detection: Any) -> List[Group]:
        """Add one camera's detection at ``stamp`` [s]; returns the groups now complete.

        Raises BadInput (a ValueError) for an unknown camera, a non-finite stamp, or a stamp
        not after that camera's previous one (see the module doc for when that restarts the
        camera's stream instead).
        """
        if camera not in self.camera_names:
            raise self.faults.refuse('unknown_camera', f'camera: unknown camera {camera!r} '
                                     f'(known: {list(self.camera_names)})')
        try:
            t = finite(stamp, 'stamp')
        except ValueError as exc:
            raise self.faults.refuse('non_finite', str(exc)) from exc
        self._stream(camera, t)
        self._count += 1
        self._heard[camera] = self._count
        self._last[camera] = t
        self._update_clock()
        if abs(t - self._clock) > self.max_jump:
            self._off[camera] = True
            self.faults.add('off_clock', f'stamp: {t:.9g} s from {camera} is '
                            f'{t - self._clock:+.6g} s from the rig clock {self._clock:.9g} s '
                            f'(max_jump {self.max_jump:g} s); not fused')
            return self._emit_ready()
        self._off[camera] = False
        if t <= self._emitted + self.tolerance:
            self.dropped += 1
            self.faults.add('late', f'stamp: {t:.9g} s from {camera} arrived after its '
                            f'instant was fused (latest fused {self._emitted:.9g} s)')
            return self._emit_ready()
        best = None
        for g in self._pending:
            if camera not in g.observations and abs(g.stamp - t) <= self.tolerance:
                if best is None or abs(g.stamp - t) < abs(best.stamp - t):
                    best = g
        if best is None:
            best = Group(stamp=t)
            self._pending.append(best)
        best._add(camera, t, detection)
        self._pending.sort(key=lambda g: g.stamp)
        return self._emit_ready()

    def _stream(self, camera: str, t: float) -> None:
        """Check that ``t`` continues ``camera``'s stream, or restart the stream there."""
        last = self._last.get(camera)
        if last is None or t > last:
            self._refused.pop(camera, None)
            return
        on_clock = abs(t - self._clock) <= self.max_jump
        refused = self._refused.pop(camera, None)
        if self._off.get(camera) and on_clock:
            return                      # back on the clock after a stamp off it
        if refused is not None and t > refused:
            self.faults.add('stream_restart', f'stamp: {camera} went back from {last:.9g} s '
                            f'to {refused:.9g} s and on to {t:.9g} s; its stream restarts')
            return
        self._refused[camera] = t
        raise self.faults.refuse('out_of_order', f'stamp: {t:.9g} s from {camera} is not '
                                 f'after its previous stamp {last:.9g} s')

    def _update_clock(self) -> None:
        """Move the rig clock to the median of the active cameras' latest stamps."""
        window = ACTIVE_WINDOW * len(self.camera_names)
        stamps = sorted(t for n, t in self._last.items()
                        if self._count - self._heard[n] < window)
        k = len(stamps)
        new = stamps[k // 2]
        if k % 2 == 0 and abs(new - self._clock) > self.max_jump:
            new = stamps[k // 2 - 1]
        if new < self._clock - self.max_delay:
            self.resets += 1
            self.faults.add('clock_reset', f'stamp: the rig clock went back from '
                            f'{self._clock:.9g} s to {new:.9g} s; '
                            f'{len(self._pending)} pending instants dropped')
            self._pending = []
            self._emitted = -math.inf
            self._clock = new
        elif new > self._clock:
            self._clock = new

    def _ready(self, g: Group) -> bool:
        """Whether no camera will add to ``g`` any more."""
        if self._clock - g.stamp > self.max_delay:
            return True
        for n in self.camera_names:
            if n not in g.observations and not self._off.get(n) and \
                    not self._last.get(n, -math.inf) > g.stamp + self.tolerance:
                return False
        return True

    def _emit_ready(self) -> List[Group]:
        """Pop the ready groups from the head of the queue."""
        out = []
        while self._pending and (len(self._pending) > MAX_PENDING
                                 or self._ready(self._pending[0])):
            g = self._pending.pop(0)
            self._emitted = max(self._emitted, g.stamp)
            out.append(g)
        return out

    def flush(self) -> List[Group]:
        """Emit every pending group, complete or not, in stamp order."""
        out = self._pending
        self._pending = []
        if out:
            self._emitted = max(self._emitted, out[-1].stamp)
        return out
