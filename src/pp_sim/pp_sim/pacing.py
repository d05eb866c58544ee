"""World-time pacing of the simulated world: real time, or slower when a camera lags.

The world runs `rate` times as fast as the steady clock. Its cameras render and detect in
other processes; on a loaded machine they can fall behind the world, and a camera whose
frames run seconds behind loses the truth it renders from and sees no ball. With
`max_lag` > 0 the world waits for its slowest live camera (lockstep, as simulators do):
world time never runs more than `max_lag` ahead of the newest frame stamp of any camera
heard from in the last `stale` seconds of steady time. A camera that stops publishing
stops holding the world back after `stale`. With `expect` = N, world time waits at `hold`
until N cameras have published or the caller sets `expect` to 0 (the sim node does once N
camera processes are up: a camera skips the frames before its first message, so one
that starts after the hold would wait for the world forever); without it a camera
process that starts late would join with the world seconds ahead and miss the first
ball. While `gate` is False (the sim node opens it once its /clock has reached every node on
sim time) world time waits at `hold` too.
"""

from typing import Dict, Tuple


class Pacer:
    """Maps steady time to world time; no rclpy."""

    def __init__(self, rate: float = 1.0, max_lag: float = 0.0, stale: float = 1.0,
                 world0: float = 0.0, wall0: float = 0.0, expect: int = 0,
                 hold: float = 0.1):
        if rate <= 0.0:
            raise ValueError(f'rate must be > 0, got {rate}')
        if max_lag < 0.0:
            raise ValueError(f'max_lag must be >= 0, got {max_lag}')
        self.rate = rate
        self.max_lag = max_lag
        self.stale = stale
        self._world0 = world0
        self._wall0 = wall0
        self._sources: Dict[str, Tuple[float, float]] = {}   # name -> (stamp, wall)
        self.held = 0           #: times the world waited for a camera
        self.expect = expect
        self.hold = hold
        self.gate = True        #: False: world time waits at `hold` (see the module doc)
        self.last = world0

    def observe(self, source: str, stamp: float, wall: float) -> None:
        """A camera `source` published a frame stamped `stamp` (world time) at `wall`."""
        old = self._sources.get(source)
        if old is None or stamp >= old[0]:
            self._sources[source] = (stamp, wall)

    @property
    def waiting(self) -> bool:
        """Whether world time waits for cameras that have not published yet."""
        return len(self._sources) < self.expect or not self.gate

    def lagging(self, wall: float) -> Dict[str, float]:
        """Newest frame stamp of each live camera."""
        return {k: s for k, (s, w) in self._sources.items() if wall - w <= self.stale}

    def set_rate(self, rate: float, wall: float) -> None:
        """Change the rate from now on, without a jump of world time."""
        if rate <= 0.0:
            raise ValueError(f'rate must be > 0, got {rate}')
        self._world0, self._wall0, self.rate = self.last, wall, rate

    def now(self, wall: float) -> float:
        """World time at steady time `wall` (never earlier than the last answer)."""
        t = self._world0 + (wall - self._wall0) * self.rate
        if self.waiting and t > self.hold:
            t = max(self.hold, self.last)
            self._world0, self._wall0 = t, wall
        elif self.max_lag > 0.0:
            live = self.lagging(wall)
            if live:
                limit = min(live.values()) + self.max_lag
                if t > limit:
                    self.held += 1
                    t = max(limit, self.last)
                    # re-anchor: once the cameras catch up, time runs on from here
                    self._world0, self._wall0 = t, wall
        self.last = max(self.last, t)
        return self.last
