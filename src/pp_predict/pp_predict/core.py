"""The predictor node's core (no rclpy): a ball state message in, the prediction message to
publish (or none) out.

:class:`PredictorCore` does what the node does on each state, so that a test or a bench
can drive it with any sequence of states:

1. the state's fields (pp_predict.adapters.state_from_msg): a malformed one is refused
   (``malformed``); a malformed covariance keeps the state with an unknown covariance (the
   predictor's default noise; ``bad_covariance``);
2. its flight (pp_predict.flights.FlightBook, keyed by trajectory id): a state that is not
   finite, outside the envelope, too fast, out of order or too far in time is refused
   there and counted by kind; a new trajectory id starts a new flight;
3. the window to predict from: none while the flight has fewer than ``observations``
   states, stands still or is over (past the strike plane, or struck, after its bounce);
   else its last ``max_observations`` states with their covariances (a recursive
   predictor, ``Predictor.recursive``: every state of the flight, each filtered once; the
   stand-still check still reads the last ``max_observations``);
4. the prediction (``Predictor.predict_with_covariance``), numpy's floating-point
   warnings counted (``numeric``) instead of printed. Declined:

   * a ValueError of the predictor (too few or unusable observations): a failed
     prediction, counted in ``failures`` and reported through ``on_failure``; nothing
     published;
   * a Python float overflow (ArithmeticError: the filter diverged on extreme input):
     ``numeric``, nothing published;
   * a prediction carrying a number that is not finite: ``non_finite_prediction``, not
     published;
   * a prediction without a strike that says why (``Prediction.reason``, e.g. a network's
     inputs outside its training range): published without the strike, counted in
     ``declined`` and reported through ``on_decline``;
   * a "no hit" (``Prediction.no_hit``: the ball will not enter the hit volume after its
     bounce, with the stated confidence; pp_predict.hit): published without the strike,
     counted in ``no_hit``, not warned about (a ball that does not come is no fault).

5. its hit (``hit``, a pp_predict.hit.HitChooser): under a volume policy the point the
   policy chooses on the flight sampled through the hit volume, with its covariance;
   under ``plane`` the predictor's crossing of x = ``strike_x``. Under a volume policy
   a flight is over once past the box's far side (x < x_min) after its bounce.

Bad input is counted in ``faults`` (a FaultLog of ``PREDICTOR_FAULTS``; the node logs the
lines it says are due). ``predictor``, ``strike_x``, ``observations`` and
``max_observations`` may be replaced between calls (:meth:`switch` for the predictor: every
kept flight is predicted again). The processing time of each prediction comes from ``timer()``
[s, any steady clock].
"""

import time
from typing import Callable, Optional

from pp_common.faults import BadInput, FaultLog
from pp_msgs.msg import BallState, PredictedTrajectory
from pp_physics.envelope import Envelope
from pp_predict.adapters import (prediction_problem, prediction_to_msg,
                                 state_covariance_from_msg, state_from_msg)
from pp_physics.hit import HitPolicy, POLICY_PLANE
from pp_predict.base import Predictor
from pp_predict.flights import FLIGHT_FAULTS, FlightBook, MAX_STAMP_JUMP, MIN_FLIGHT_SPEED
from pp_predict.hit import HitChooser

#: the kinds of bad input the core counts: a message it cannot read, the flight book's
#: kinds, a malformed covariance (the state is kept, with the default noise), numpy
#: warnings during a prediction, a prediction that is not finite (not published)
PREDICTOR_FAULTS = ('malformed',) + FLIGHT_FAULTS + ('bad_covariance', 'numeric',
                                                     'non_finite_prediction')
#: state counts of a flight: before the first prediction, and the most passed on
OBSERVATIONS = 10
MAX_OBSERVATIONS = 80
#: [m] the strike plane x (table frame)
STRIKE_X = 0.4

Report = Callable[[str], None]


def _ignore(line: str) -> None:
    return None


class PredictorCore:
    """Ball states to predictions (see the module doc)."""

    def __init__(self, predictor: Predictor, strike_x: float = STRIKE_X,
                 observations: int = OBSERVATIONS, max_observations: int = MAX_OBSERVATIONS,
                 envelope: Optional[Envelope] = None, max_jump: float = MAX_STAMP_JUMP,
                 min_speed: float = MIN_FLIGHT_SPEED, on_failure: Report = _ignore,
                 on_decline: Report = _ignore, timer: Callable[[], float] = time.perf_counter,
                 hit: Optional[HitChooser] = None):
        """``envelope``, ``max_jump`` [s], ``min_speed`` [m/s]: the flight book's checks
        (pp_predict.flights.FlightBook). ``on_failure``, ``on_decline``: where the warning
        line of a failed and of a declined prediction goes (with the running count).
        ``hit``: how the hit is chosen (pp_predict.hit.HitChooser; None: the strike plane
        x = ``strike_x``, paper 000's protocol)."""
        self.hit = hit if hit is not None else HitChooser(policy=HitPolicy(POLICY_PLANE))
        self.predictor = self.hit.prepare(predictor)
        self.faults = FaultLog(PREDICTOR_FAULTS)
        self.flights = FlightBook(envelope=envelope, max_jump=max_jump, min_speed=min_speed,
                                  faults=self.faults)
        self.strike_x = float(strike_x)
        self.observations = int(observations)
        self.max_observations = int(max_observations)
        self.on_failure, self.on_decline, self.timer = on_failure, on_decline, timer
        self.received = 0           #: states (and unreadable messages) seen
        self.failures = 0           #: predictions the predictor refused (ValueError)
        self.declined = 0           #: predictions published without a strike, with a reason
        self.no_hit = 0             #: predictions saying the ball will not enter the volume
        self.skipped = 0            #: states taken without a prediction (predict false)
        self.published = 0          #: predictions returned to publish
        self.predict_seconds = 0.0  #: time in the predictor of those [s]

    def switch(self, predictor: Predictor) -> None:
        """Use ``predictor`` from now on; every kept flight is predicted again."""
        self.predictor = self.hit.prepare(predictor)
        self.flights.restart()

    def set_hit(self, hit: HitChooser) -> None:
        """Choose the hit by ``hit`` from now on (the predictor samples its flight for it)."""
        self.hit = hit
        self.hit.prepare(self.predictor)

    def on_malformed(self, topic: str, exc: Exception) -> None:
        """Count a message on ``topic`` that could not be read as a BallState."""
        self.received += 1
        self.faults.add('malformed', f'a message on {topic} is no BallState: {exc}')

    def on_state(self, msg: BallState, predict: bool = True) -> Optional[PredictedTrajectory]:
        """The prediction to publish for a ball state, stamped like it, or None.
        ``predict`` false: the state goes into its flight and nothing is predicted (a node
        behind its queue catching up, ``skipped``)."""
        self.received += 1
        try:
            traj_id, t, p, velocity = state_from_msg(msg)
        except ValueError as exc:
            self.faults.add('malformed', f'ball state of flight {msg.trajectory_id} '
                            f'rejected: {exc}')
            return None
        try:
            cov = state_covariance_from_msg(msg)
        except ValueError as exc:
            cov = None
            self.faults.add('bad_covariance', f'ball state of flight {traj_id}: {exc}; '
                            'default noise used')
        try:
            self.flights.add(traj_id, t, p, cov, velocity)
        except BadInput:
            return None                             # counted by the flight book
        if not predict:
            self.skipped += 1
            return None
        strike_x = self.strike_x
        # the flight is over past the strike plane, or under a volume policy past the box
        done_x = strike_x if self.hit.end_x is None else self.hit.box.x_range[0]
        window = self.flights.window(traj_id, done_x, self.observations,
                                     self.max_observations, with_covariances=True,
                                     whole=self.predictor.recursive)
        if window is None:
            return None
        t_arr, p_arr, cov_arr = window
        t0 = self.timer()
        try:
            with self.faults.numeric(f'prediction of flight {traj_id}'):
                pred = self.predictor.predict_with_covariance(t_arr, p_arr, cov_arr,
                                                              strike_x)
        except ValueError as exc:
            self.failures += 1
            self.on_failure(f'prediction of flight {traj_id} failed: {exc} '
                            f'({self.failures} so far)')
            return None
        except ArithmeticError as exc:
            # Python float arithmetic overflowed: the filter diverged on extreme input
            self.faults.add('numeric', f'prediction of flight {traj_id} failed: {exc!r}; '
                            'not published')
            return None
        pred = self.hit.apply(pred)
        processing_time = self.timer() - t0
        problem = prediction_problem(pred)
        if problem is not None:
            self.faults.add('non_finite_prediction', f'prediction of flight {traj_id} by '
                            f'{pred.predictor}: {problem}; not published')
            return None
        if pred.strike is None and pred.no_hit:
            self.no_hit += 1            # the ball will not come: said in the message
        elif pred.strike is None and pred.reason:
            self.declined += 1
            why = pred.reason
            if not why.startswith(pred.predictor):
                why = f'{pred.predictor}: {why}'
            self.on_decline(f'no strike for flight {traj_id}, published without: {why} '
                            f'({self.declined} so far)')
        self.published += 1
        self.predict_seconds += processing_time
        return prediction_to_msg(pred, msg.header, traj_id, strike_x, processing_time,
                                 self.hit)

    def report(self) -> Optional[str]:
        """The periodic summary line, or None while nothing went wrong."""
        if self.faults.total or self.failures or self.declined:
            no_hit = f', no hit {self.no_hit}' if self.no_hit else ''
            skipped = f', skipped behind its queue {self.skipped}' if self.skipped else ''
            return (f'received {self.received} states, bad input {self.faults.counts}, '
                    f'failed predictions {self.failures}, declined {self.declined}{no_hit}'
                    f'{skipped}')
        return None
