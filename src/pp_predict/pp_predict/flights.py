"""The predictor node's bookkeeping of ball flights: observations by trajectory id.

A :class:`FlightBook` keeps the states of the last few flights in arrival order (each with
its position covariance, None where unknown) and says for each new state what to predict
from: nothing while the flight has too few states, is over (past the strike plane after its
bounce) or stands still, else its most recent states. No rclpy: the node converts the
messages and calls it.

Bad states never poison a flight. Refused (:class:`~pp_common.faults.BadInput`, counted in
``FlightBook.faults`` by kind): a non-finite time or position (``non_finite``), a position
outside the envelope or a velocity above its speed limit (``out_of_envelope``,
``too_fast``; pp_physics.envelope), and a state that does not continue its flight: not
newer than the flight's last (``out_of_order``), more than ``max_jump`` from it in time (far
future or past, ``stamp_jump``), or further from it than the speed limit allows
(``too_fast``). Such a state is remembered: when the next one continues *it* instead of the
flight, the flight restarts from the two (``flight_restart``), so a sender whose clock or
position jumped is followed after one state, and a lone bad state costs nothing.
"""

from collections import OrderedDict
from dataclasses import dataclass, field
from typing import List, Optional, Tuple

import numpy as np

from pp_common.faults import FaultLog
from pp_physics.envelope import Envelope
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


#: [s] a state further in time than this from its flight's last one does not continue it
#: (the fusion node starts a new trajectory id after 0.15 s without a state)
MAX_STAMP_JUMP = 1.0
#: [m/s] a window of states whose spread is below this speed over its span stands still: a
#: ball lying on the table or in a hand, no flight to predict
MIN_FLIGHT_SPEED = 0.5
#: [m] allowance for position noise in the speed check between two states (a fused state's
#: noise is 3-5 mm; close stamps must not turn it into a speed)
POSITION_SLACK = 0.05
#: the kinds of bad input the flight book counts (FlightBook.faults)
FLIGHT_FAULTS = ('non_finite', 'out_of_envelope', 'too_fast', 'out_of_order', 'stamp_jump',
                 'flight_restart', 'standing_still')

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
    #: the latest refused state (t, p, covariance) that did not continue the flight
    refused: Optional[Tuple[float, np.ndarray, Optional[np.ndarray]]] = None

    def append(self, t: float, p: np.ndarray, covariance: Optional[np.ndarray]) -> None:
        """Add a state that continues the flight."""
        self.t.append(t)
        self.p.append(p)
        self.cov.append(covariance)
        self.min_z = min(self.min_z, p[2])
        self.min_x = min(self.min_x, p[0])
        self.refused = None

    def __len__(self) -> int:
        return len(self.t)


class FlightBook:
    """The last ``max_flights`` flights by trajectory id (see the module doc)."""

    def __init__(self, max_flights: int = MAX_FLIGHTS, envelope: Optional[Envelope] = None,
                 max_jump: float = MAX_STAMP_JUMP, min_speed: float = MIN_FLIGHT_SPEED,
                 faults: Optional[FaultLog] = None):
        """Keep ``max_flights`` flights; states must lie in ``envelope`` (default
        Envelope()) and continue their flight within ``max_jump`` [s]; a window spreading
        less than ``min_speed`` [m/s] over its span stands still (0: never). ``faults``:
        where bad input is counted (a new FaultLog of ``FLIGHT_FAULTS`` if None)."""
        if max_flights < 1:
            raise ValueError(f'max_flights must be >= 1, got {max_flights!r}')
        if not max_jump > 0.0:
            raise ValueError(f'max_jump must be > 0, got {max_jump!r}')
        if not min_speed >= 0.0:
            raise ValueError(f'min_speed must be >= 0, got {min_speed!r}')
        self.max_flights = max_flights
        self.envelope = envelope if envelope is not None else Envelope()
        self.max_jump = float(max_jump)
        self.min_speed = float(min_speed)
        self.flights: 'OrderedDict[int, Flight]' = OrderedDict()
        self.faults = faults if faults is not None else FaultLog(FLIGHT_FAULTS)

    def __len__(self) -> int:
        return len(self.flights)

    def get(self, traj_id: int) -> Optional[Flight]:
        """The flight of ``traj_id``, or None."""
        return self.flights.get(traj_id)

    def _break(self, traj_id: int, t0: float, p0: np.ndarray, t: float, p: np.ndarray
               ) -> Optional[Tuple[str, str]]:
        """(kind, message) if the state (t, p) does not continue the state (t0, p0)."""
        dt = t - t0
        what = f'ball state of flight {traj_id} at {t:.4f} s'
        if abs(dt) > self.max_jump:
            return 'stamp_jump', (f'{what} is {dt:+.6g} s from the last one ({t0:.4f} s; '
                                  f'max_stamp_jump {self.max_jump:g} s)')
        if dt <= 0.0:
            return 'out_of_order', f'{what} is not newer than the last one ({t0:.4f} s)'
        step = float(np.linalg.norm(p - p0))
        if step > self.envelope.max_speed * dt + POSITION_SLACK:
            return 'too_fast', (f'{what} is {step:.4g} m from the last one in {dt:.4g} s '
                                f'(speed limit {self.envelope.max_speed:g} m/s)')
        return None

    def add(self, traj_id: int, t: float, p: np.ndarray,
            covariance: Optional[np.ndarray] = None,
            velocity: Optional[np.ndarray] = None) -> Flight:
        """Add a state (time [s], position (3,) [m], its position covariance (3, 3) [m^2]
        or None if unknown, its velocity (3,) [m/s] or None if unknown) to its flight,
        created if new.

        A new flight drops the oldest beyond ``max_flights``. A bad state (see the module
        doc) raises BadInput, a ValueError, and changes nothing but the memory of it.
        """
        f = self.faults
        p = np.asarray(p, dtype=float)
        if not (np.isfinite(t) and p.shape == (3,) and np.all(np.isfinite(p))):
            raise f.refuse('non_finite', f'ball state of flight {traj_id}: time {t!r} or '
                           f'position {p.tolist()} is not finite')
        problem = self.envelope.position_problem(p)
        if problem is None and velocity is not None:
            problem = self.envelope.speed_problem(velocity)
            if problem is not None:
                raise f.refuse('too_fast', f'ball state of flight {traj_id}: velocity {problem}')
        if problem is not None:
            raise f.refuse('out_of_envelope', f'ball state of flight {traj_id}: {problem}')
        cov = None if covariance is None else np.asarray(covariance, dtype=float)
        flight = self.flights.get(traj_id)
        if flight is None:
            flight = self.flights[traj_id] = Flight()
            while len(self.flights) > self.max_flights:
                self.flights.popitem(last=False)
        elif flight.t:
            broken = self._break(traj_id, flight.t[-1], flight.p[-1], t, p)
            if broken is not None:
                refused, flight.refused = flight.refused, (t, p, cov)
                if refused is None or self._break(traj_id, refused[0], refused[1], t, p):
                    raise f.refuse(*broken)
                f.add('flight_restart', f'{broken[1]}, but continues the state refused before '
                      f'it: flight {traj_id} restarts from the two')
                flight = self.flights[traj_id] = Flight()
                flight.append(*refused)
        flight.append(t, p, cov)
        return flight

    def window(self, traj_id: int, strike_x: float, observations: int,
               max_observations: int, with_covariances: bool = False,
               whole: bool = False) -> Optional[Tuple[np.ndarray, ...]]:
        """What to predict from now: the last ``max_observations`` (t (K,), p (K, 3)), or
        with ``whole`` every state of the flight (for a recursive filter, which takes each
        state once), and with ``with_covariances`` their covariances (K, 3, 3) [m^2] as a
        third item, an all-NaN block where unknown (what
        ``Predictor.predict_with_covariance`` takes).

        None while the flight has fewer than ``observations`` states, while the window
        stands still (its states spread less than ``min_speed`` times its span: counted as
        ``standing_still``), and once it is over: it has been below ``BOUNCE_Z_PASSED`` (it
        bounced) and its latest state lies ``PAST_STRIKE_MARGIN`` behind the plane x =
        ``strike_x``, or ``TURNED_BACK_MARGIN`` back toward the opponent (it was struck);
        that marks it done.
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
        t_all = np.asarray(f.t if whole else f.t[-k:])
        p_all = np.asarray(f.p if whole else f.p[-k:])
        t, p = t_all[-k:], p_all[-k:]           # the stand-still check's window
        spread = float(np.max(np.linalg.norm(p - p[0], axis=1)))
        if spread < self.min_speed * (t[-1] - t[0]):
            self.faults.add('standing_still', f'flight {traj_id}: its last {len(t)} states '
                            f'spread {spread:.3g} m over {t[-1] - t[0]:.3g} s (below '
                            f'{self.min_speed:g} m/s); no prediction')
            return None
        if whole:
            k, t, p = len(f.t), t_all, p_all
        if not with_covariances:
            return t, p
        cov = np.array([_UNKNOWN if c is None else c for c in f.cov[-k:]])
        return t, p, cov

    def restart(self) -> None:
        """Predict every kept flight again (e.g. with a new predictor)."""
        for f in self.flights.values():
            f.done = False
