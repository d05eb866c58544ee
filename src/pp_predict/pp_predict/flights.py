"""The predictor node's bookkeeping of ball flights: observations by trajectory id.

A :class:`FlightBook` keeps the states of the last few flights in arrival order (each with
its position covariance, None where unknown), refuses a state that is not newer than its
flight's last one, and says for each new state what to predict from: nothing while the
flight has too few states or is over (past the strike plane after its bounce), else its
most recent states. No rclpy: the node converts the messages and calls it.
"""

from collections import OrderedDict
from dataclasses import dataclass, field
from typing import List, Optional, Tuple

import numpy as np

from pp_physics.geometry import BOUNCE_Z_PASSED

#: flights kept at once (the oldest is dropped): more than the balls in play at one time, so
#: that a flight is not dropped while its states still arrive
MAX_FLIGHTS = 8
#: [m] a flight is over once a state (after its bounce) lies this far behind the strike
#: plane: clearly past it, so the states around the crossing, noisy in x, still get
#: predictions
PAST_STRIKE_MARGIN = 0.05
#: [m] a flight is over once, after its bounce, the ball is this far back toward the
#: opponent from the nearest it came to the robot: it was struck (the world keeps the
#: trajectory id for the return), and a strike-plane crossing no longer means anything; 10
#: times the 3-5 mm noise of a fused state, so noise alone never ends a flight
TURNED_BACK_MARGIN = 0.05


#: the covariance block of a state whose covariance is unknown
_UNKNOWN = np.full((3, 3), np.nan)


@dataclass
class Flight:
    """The observations of one trajectory id so far."""

    t: List[float] = field(default_factory=list)            #: [s], increasing
    p: List[np.ndarray] = field(default_factory=list)       #: (3,) each [m]
    #: (3, 3) position covariance of each state [m^2], None where unknown
    cov: List[Optional[np.ndarray]] = field(default_factory=list)
    done: bool = False                                      #: no more predictions
    min_z: float = float('inf')                             #: lowest z so far [m]
    min_x: float = float('inf')                             #: nearest to the robot [m]

    def __len__(self) -> int:
        return len(self.t)


class FlightBook:
    """The last ``max_flights`` flights by trajectory id (see the module doc)."""

    def __init__(self, max_flights: int = MAX_FLIGHTS):
        if max_flights < 1:
            raise ValueError(f'max_flights must be >= 1, got {max_flights!r}')
        self.max_flights = max_flights
        self.flights: 'OrderedDict[int, Flight]' = OrderedDict()

    def __len__(self) -> int:
        return len(self.flights)

    def get(self, traj_id: int) -> Optional[Flight]:
        """The flight of ``traj_id``, or None."""
        return self.flights.get(traj_id)

    def add(self, traj_id: int, t: float, p: np.ndarray,
            covariance: Optional[np.ndarray] = None) -> Flight:
        """Add a state (time [s], position (3,) [m], its position covariance (3, 3) [m^2]
        or None if unknown) to its flight, created if new.

        A new flight drops the oldest beyond ``max_flights``. A state not newer than the
        flight's last one raises ValueError (and changes nothing).
        """
        f = self.flights.get(traj_id)
        if f is None:
            f = self.flights[traj_id] = Flight()
            while len(self.flights) > self.max_flights:
                self.flights.popitem(last=False)
        if f.t and t <= f.t[-1]:
            raise ValueError(f'ball state of flight {traj_id} at {t:.4f} s is not newer than '
                             'the last one')
        f.t.append(t)
        f.p.append(p)
        f.cov.append(None if covariance is None else np.asarray(covariance, dtype=float))
        f.min_z = min(f.min_z, p[2])
        f.min_x = min(f.min_x, p[0])
        return f

    def window(self, traj_id: int, strike_x: float, observations: int,
               max_observations: int, with_covariances: bool = False
               ) -> Optional[Tuple[np.ndarray, ...]]:
        """What to predict from now: the last ``max_observations`` (t (K,), p (K, 3)), and
        with ``with_covariances`` their covariances (K, 3, 3) [m^2] as a third item, an
        all-NaN block where unknown (what ``Predictor.predict_with_covariance`` takes).

        None while the flight has fewer than ``observations`` states, and once it is over:
        it has been below ``BOUNCE_Z_PASSED`` (it bounced) and its latest state lies
        ``PAST_STRIKE_MARGIN`` behind the plane x = ``strike_x``, or ``TURNED_BACK_MARGIN``
        back toward the opponent (it was struck); that marks it done.
        """
        f = self.flights.get(traj_id)
        if f is None or f.done or len(f.t) < observations:
            return None
        x = f.p[-1][0]
        if f.min_z < BOUNCE_Z_PASSED and (x < strike_x - PAST_STRIKE_MARGIN
                                          or x > f.min_x + TURNED_BACK_MARGIN):
            f.done = True                 # past the strike plane, or struck, after the bounce
            return None
        k = max_observations
        if not with_covariances:
            return np.asarray(f.t[-k:]), np.asarray(f.p[-k:])
        cov = np.array([_UNKNOWN if c is None else c for c in f.cov[-k:]])
        return np.asarray(f.t[-k:]), np.asarray(f.p[-k:]), cov

    def restart(self) -> None:
        """Predict every kept flight again (e.g. with a new predictor)."""
        for f in self.flights.values():
            f.done = False
