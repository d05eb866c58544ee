"""Predictor node: ball states in, predicted trajectories out.

Subscribes `state_topic` (pp_msgs/BallState), collects each flight by its trajectory id,
predicts as soon as `observations` states of it have arrived and again on every new
state, until the ball is past the strike plane; publishes `prediction_topic`
(pp_msgs/PredictedTrajectory, stamped like the latest state used, with the strike-plane
crossing).

Each state's `position_covariance` goes with it to the predictor
(`Predictor.predict_with_covariance`: `physics/ekf` uses it as the measurement noise, the
others ignore it); all zeros means unknown (the predictor's default noise). A malformed
covariance (not finite, not symmetric, not positive semi-definite) is counted and warned
about (throttled, naming the problem); the state is kept with an unknown covariance. A
prediction without a strike that says why (`Prediction.reason`, e.g. a network's inputs
outside its training range) is still published (without strike) and warned about, with a
running count.

Bad states never poison a flight (pp_predict.flights.FlightBook): a state that is not
finite, lies outside the envelope (`envelope.*`), is too fast, out of order or more than
`max_stamp_jump` from its flight's last state is refused, and a flight whose sender really
jumped restarts after one state; a flight standing still (`min_flight_speed`) gets no
prediction. numpy's floating-point warnings during a prediction are counted instead of
printed (a Python float overflow in it too, as ``numeric``: no prediction), and a
prediction that is not finite is not published. Each kind
(`PREDICTOR_FAULTS`) is warned about, throttled per kind with its running count; the
counts are in the report every 5 s.

`predictor` picks the predictor by name (see pp_predict.registry) and may change at run
time: the node switches without restarting; an unknown name is refused with the list of
known ones and the old predictor stays.
"""

import time

from rclpy.node import Node

from pp_common.faults import BadInput, FaultLog
from pp_common.ros_checked import checked_subscription
from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import descriptor, ValidatedParameters
from pp_common.ros_qos import STREAM_QOS
from pp_msgs.msg import BallState, PredictedTrajectory
from pp_physics.envelope import Envelope, ENVELOPE_PARAMETERS
from pp_physics.geometry import NET_X
from pp_predict.adapters import (prediction_problem, prediction_to_msg,
                                 state_covariance_from_msg, state_from_msg)
from pp_predict.flights import FLIGHT_FAULTS, FlightBook, MAX_STAMP_JUMP, MIN_FLIGHT_SPEED
from pp_predict.registry import make_predictor, predictor_names

#: the kinds of bad input the node counts: a message it cannot read, the flight book's
#: kinds, a malformed covariance (the state is kept, with the default noise), numpy
#: warnings during a prediction, a prediction that is not finite (not published)
PREDICTOR_FAULTS = ('malformed',) + FLIGHT_FAULTS + ('bad_covariance', 'numeric',
                                                     'non_finite_prediction')


class PredictorNode(Node):
    """Runs the selected predictor on each flight as its states arrive."""

    def __init__(self):
        super().__init__('predictor')
        with start_up_checks(self):
            ro = dict(read_only=True)
            self.declare_parameter('predictor', 'physics/ekf', descriptor(
                f'predictor name, one of {predictor_names()}'))
            self.declare_parameter('strike_x', 0.4, descriptor(
                'strike plane x [m] (table frame)', float_range=(-0.5, NET_X)))
            self.declare_parameter('observations', 10, descriptor(
                'states of a flight before its first prediction', int_range=(3, 200)))
            self.declare_parameter('max_observations', 80, descriptor(
                'most recent states passed to the predictor', int_range=(3, 1000)))
            self.declare_parameter('state_topic', 'ball/state', descriptor(
                'BallState input', **ro))
            self.declare_parameter('prediction_topic', 'ball/prediction', descriptor(
                'PredictedTrajectory output', **ro))
            self.declare_parameter('max_stamp_jump', MAX_STAMP_JUMP, descriptor(
                'a state further in time than this from the last state of its flight does not '
                'continue it (refused; the flight restarts if the next state continues it) [s]',
                float_range=(0.01, 3600.0), **ro))
            self.declare_parameter('min_flight_speed', MIN_FLIGHT_SPEED, descriptor(
                'a flight whose latest states spread less than this speed over their span '
                'stands still and gets no prediction [m/s] (0: never)',
                float_range=(0.0, 10.0), **ro))
            for key, text, bounds in ENVELOPE_PARAMETERS:
                self.declare_parameter(f'envelope.{key}', getattr(Envelope(), key), descriptor(
                    f'{text}; a state outside is refused', float_range=bounds, **ro))
            name = self.get_parameter('predictor').value
            g = self.get_parameter
            self.predictor = make_predictor(name)
            envelope = Envelope(**{key: g(f'envelope.{key}').value
                                   for key, _, _ in ENVELOPE_PARAMETERS})
        self.faults = FaultLog(PREDICTOR_FAULTS)
        self.flights = FlightBook(envelope=envelope, max_jump=g('max_stamp_jump').value,
                                  min_speed=g('min_flight_speed').value, faults=self.faults)
        self.failures = 0
        self.declined = 0
        self.received = 0
        self.pub = self.create_publisher(PredictedTrajectory, g('prediction_topic').value,
                                         STREAM_QOS)
        self.sub = checked_subscription(self, BallState, g('state_topic').value,
                                        self._on_state, STREAM_QOS, self._on_malformed)
        ValidatedParameters(self, self._validate, self._apply)
        self.create_timer(5.0, self._report)
        self.get_logger().info(f'predictor {name}: {self.sub.topic_name} -> '
                               f'{self.pub.topic_name}')

    @staticmethod
    def _validate(params):
        """(name, predictor) for a new `predictor`, else None; ValueError if unknown."""
        for p in params:
            if p.name == 'predictor':
                return p.value, make_predictor(p.value)
        return None

    def _apply(self, change):
        if change is None:
            return
        name, self.predictor = change
        self.flights.restart()
        self.get_logger().info(f'switched to predictor {name}')

    def _report(self):
        if self.faults.total or self.failures or self.declined:
            self.get_logger().info(f'received {self.received} states, bad input '
                                   f'{self.faults.counts}, failed predictions '
                                   f'{self.failures}, declined {self.declined}')

    def _on_malformed(self, exc: Exception):
        self.received += 1
        self.faults.add('malformed', f'a message on {self.sub.topic_name} is no BallState: '
                        f'{exc}')
        for line in self.faults.due(time.monotonic()):
            self.get_logger().warning(line)

    def _on_state(self, msg: BallState):
        self.received += 1
        self._predict(msg)
        for line in self.faults.due(time.monotonic()):
            self.get_logger().warning(line)

    def _predict(self, msg: BallState):
        try:
            traj_id, t, p, velocity = state_from_msg(msg)
        except ValueError as exc:
            self.faults.add('malformed', f'ball state of flight {msg.trajectory_id} '
                            f'rejected: {exc}')
            return
        try:
            cov = state_covariance_from_msg(msg)
        except ValueError as exc:
            cov = None
            self.faults.add('bad_covariance', f'ball state of flight {traj_id}: {exc}; '
                            'default noise used')
        try:
            self.flights.add(traj_id, t, p, cov, velocity)
        except BadInput:
            return                                  # counted by the flight book
        g = self.get_parameter
        strike_x = g('strike_x').value
        window = self.flights.window(traj_id, strike_x, g('observations').value,
                                     g('max_observations').value, with_covariances=True)
        if window is None:
            return
        t_arr, p_arr, cov_arr = window
        t0 = time.perf_counter()
        try:
            with self.faults.numeric(f'prediction of flight {traj_id}'):
                pred = self.predictor.predict_with_covariance(t_arr, p_arr, cov_arr,
                                                              strike_x)
        except ValueError as exc:
            self.failures += 1
            self.get_logger().warning(f'prediction of flight {traj_id} failed: {exc} '
                                      f'({self.failures} so far)', throttle_duration_sec=1.0)
            return
        except ArithmeticError as exc:
            # Python float arithmetic overflowed: the filter diverged on extreme input
            self.faults.add('numeric', f'prediction of flight {traj_id} failed: {exc!r}; '
                            'not published')
            return
        latency = time.perf_counter() - t0
        problem = prediction_problem(pred)
        if problem is not None:
            self.faults.add('non_finite_prediction', f'prediction of flight {traj_id} by '
                            f'{pred.predictor}: {problem}; not published')
            return
        if pred.strike is None and pred.reason:
            self.declined += 1
            why = pred.reason
            if not why.startswith(pred.predictor):
                why = f'{pred.predictor}: {why}'
            self.get_logger().warning(
                f'no strike for flight {traj_id}, published without: {why} '
                f'({self.declined} so far)', throttle_duration_sec=1.0)
        self.pub.publish(prediction_to_msg(pred, msg.header, traj_id, strike_x, latency))


def main(args=None):
    run_node(PredictorNode, args)


if __name__ == '__main__':
    main()
