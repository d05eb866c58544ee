"""Predictor node: ball states in, predicted trajectories out.

Subscribes `state_topic` (pp_msgs/BallState), collects each flight by its trajectory id,
predicts as soon as `observations` states of it have arrived and again on every new
state, until the ball is past the hit volume; publishes `prediction_topic`
(pp_msgs/PredictedTrajectory, stamped like the latest state used, with the hit).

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
(`pp_predict.core.PREDICTOR_FAULTS`) is warned about, throttled per kind with its running
count; the counts are in the report every 5 s.

With `max_queue_lag` > 0, a state that waited in the node's queue longer than that (from
the middleware receiving it to its callback) joins its flight without a prediction: a node
that fell behind (a long step, a busy machine) catches up on the newest states instead of
predicting every stale one; the count is in the report (`skipped behind its queue`). Off
by default: a replay faster than real time (`pp bag play --rate`, a test's burst) would
skip most states.

`predictor` picks the predictor by name (see pp_predict.registry) and may change at run
time: the node switches without restarting; an unknown name is refused with the list of
known ones and the old predictor stays. `strike_x`, `observations` and `max_observations`
may change at run time too.

The hit (pp_predict.hit): `hit_policy` (pp_physics.hit.POLICIES, default `rising`)
chooses it on the flight sampled through the hit volume `hit_box` (read-only, the
planner's workspace box), `hit_height` is the height of `rising` and `falling`, and a
prediction says "no hit" (no strike, `hit_probability` below 1 - `no_hit_confidence`)
only for a ball that will not enter the volume after its bounce; `plane` is paper 000's
strike plane x = `strike_x`. All but the box may change at run time.

All of this is pp_predict.core.PredictorCore (no rclpy); the node declares the parameters,
subscribes and publishes, passes each message to the core and logs what it reports.
"""

import time

from rclpy.node import Node

from pp_common.diagnostics import Report
from pp_common.ros_checked import checked_subscription
from pp_common.ros_node import declare_executor, run_node, start_up_checks
from pp_common.ros_params import declare_dataclass_parameters, descriptor, ValidatedParameters
from pp_common.ros_qos import STREAM_QOS
from pp_msgs.msg import BallState, PredictedTrajectory
from pp_physics.envelope import Envelope, ENVELOPE_PARAMETERS
from pp_physics.geometry import NET_X
from pp_physics.hit import DEFAULT_HEIGHT, DEFAULT_POLICY, HitBox, HitPolicy, POLICIES
from pp_predict.core import MAX_OBSERVATIONS, OBSERVATIONS, PredictorCore, STRIKE_X
from pp_predict.flights import MAX_STAMP_JUMP, MIN_FLIGHT_SPEED
from pp_predict.hit import HitChooser, NO_HIT_CONFIDENCE
from pp_predict.registry import make_predictor, predictor_names

#: the parameters the core reads on every state, which may change at run time
_CORE_PARAMS = ('strike_x', 'observations', 'max_observations')
#: [s] default of `max_queue_lag`: off (a replay faster than real time, a test's burst,
#: would otherwise skip most states; docs/BENCHMARKS.md, "The graph alone", measures 0.03)
MAX_QUEUE_LAG = 0.0
#: the parameters of the hit choice, which may change at run time
_HIT_PARAMS = ('hit_policy', 'hit_height', 'no_hit_confidence', 'strike_x')


class PredictorNode(Node):
    """Runs the selected predictor on each flight as its states arrive
    (pp_predict.core.PredictorCore)."""

    def __init__(self):
        super().__init__('predictor')
        with start_up_checks(self):
            ro = dict(read_only=True)
            self.declare_parameter('predictor', 'physics/ekf', descriptor(
                f'predictor name, one of {predictor_names()}'))
            self.declare_parameter('strike_x', STRIKE_X, descriptor(
                'strike plane x [m] (table frame)', float_range=(-0.5, NET_X)))
            self.declare_parameter('observations', OBSERVATIONS, descriptor(
                'states of a flight before its first prediction', int_range=(3, 200)))
            self.declare_parameter('max_observations', MAX_OBSERVATIONS, descriptor(
                'most recent states passed to a window predictor (the networks, the fits); '
                'a recursive filter (physics/ekf, physics/ekf_mm) takes every state of the '
                'flight once; both read it for the stand-still check', int_range=(3, 1000)))
            self.declare_parameter('hit_policy', DEFAULT_POLICY, descriptor(
                f'how the hit is chosen on the flight through the hit volume, one of '
                f'{list(POLICIES)} (pp_physics.hit; plane: the crossing of x = strike_x)'))
            self.declare_parameter('hit_height', DEFAULT_HEIGHT, descriptor(
                'ball centre height above the playing surface of the rising and falling '
                'policies [m]', float_range=(0.02, 1.0)))
            self.declare_parameter('hit_box', HitBox().as_list(), descriptor(
                'hit volume of the ball centre (x_min, x_max, y_min, y_max, z_min, z_max) '
                '[m], table frame (the workspace box of the planner)', **ro))
            self.declare_parameter('no_hit_confidence', NO_HIT_CONFIDENCE, descriptor(
                'a prediction says "no hit" only when the chance that the ball enters the '
                'hit volume after its bounce is below 1 minus this', float_range=(0.5, 0.999)))
            self.declare_parameter('state_topic', 'ball/state', descriptor(
                'BallState input', **ro))
            self.declare_parameter('prediction_topic', 'ball/prediction', descriptor(
                'PredictedTrajectory output', **ro))
            self.declare_parameter('max_stamp_jump', MAX_STAMP_JUMP, descriptor(
                'a state further in time than this from the last state of its flight does not '
                'continue it (refused; the flight restarts if the next state continues it) [s]',
                float_range=(0.01, 3600.0), **ro))
            self.declare_parameter('max_queue_lag', MAX_QUEUE_LAG, descriptor(
                "a state that waited longer than this in the node's queue (from the "
                'middleware receiving it to its callback) joins its flight without a '
                'prediction, so that a node behind its queue catches up on the newest '
                'states instead of predicting every stale one [s] (0: predict every state)',
                float_range=(0.0, 10.0)))
            self.declare_parameter('min_flight_speed', MIN_FLIGHT_SPEED, descriptor(
                'a flight whose latest states spread less than this speed over their span '
                'stands still and gets no prediction [m/s] (0: never)',
                float_range=(0.0, 10.0), **ro))
            envelope = declare_dataclass_parameters(
                self, Envelope, 'envelope.', read_only=True,
                ranges={name: bounds for name, _, bounds in ENVELOPE_PARAMETERS},
                docs={name: f'{text}; a state outside is refused'
                      for name, text, _ in ENVELOPE_PARAMETERS})
            name = self.get_parameter('predictor').value
            g = self.get_parameter
            predictor = make_predictor(name)
            self.hit_box = HitBox.from_list(g('hit_box').value)
            hit = self._chooser({p: g(p).value for p in _HIT_PARAMS})
        self.core = PredictorCore(
            predictor, g('strike_x').value, g('observations').value,
            g('max_observations').value, envelope, g('max_stamp_jump').value,
            g('min_flight_speed').value, on_failure=self._warn_failure,
            on_decline=self._warn_decline, hit=hit)
        self.pub = self.create_publisher(PredictedTrajectory, g('prediction_topic').value,
                                         STREAM_QOS)
        # the message info (the queue lag) cannot come through an EventsExecutor
        self.info = declare_executor(self) == 'single'
        self.max_queue_lag = self._queue_lag(g('max_queue_lag').value)
        self.sub = checked_subscription(self, BallState, g('state_topic').value,
                                        self._on_state, STREAM_QOS, self._on_malformed,
                                        with_info=self.info)
        ValidatedParameters(self, self._validate, self._apply)
        self.create_timer(5.0, self._report)
        self.get_logger().info(f'predictor {name}: {self.sub.topic_name} -> '
                               f'{self.pub.topic_name}, hit policy {hit.policy.name}')

    def _queue_lag(self, value) -> float:
        """``max_queue_lag`` [s], checked: ValueError for a lag under the events executor,
        which passes no message info to measure it by."""
        if value > 0.0 and not self.info:
            raise ValueError(f'parameter max_queue_lag: {value:g} s needs the message info, '
                             'which the events executor does not pass: 0 with executor '
                             'events')
        return float(value)

    def _chooser(self, values) -> HitChooser:
        """The hit choice of parameter values (ValueError names a bad one)."""
        policy = HitPolicy(values['hit_policy'], plane_x=float(values['strike_x']),
                           height=float(values['hit_height']))
        return HitChooser(self.hit_box, policy, float(values['no_hit_confidence']))

    def _validate(self, params):
        """What the update changes: the core's settings, and (name, predictor) for a new
        `predictor` (ValueError if unknown), a new hit choice for a hit parameter."""
        change = {}
        for p in params:
            if p.name == 'predictor':
                change['predictor'] = p.value, make_predictor(p.value)
            elif p.name == 'max_queue_lag':
                change[p.name] = self._queue_lag(p.value)
            elif p.name in _CORE_PARAMS:
                change[p.name] = p.value
        if any(p.name in _HIT_PARAMS for p in params):
            values = {k: self.get_parameter(k).value for k in _HIT_PARAMS}
            values.update({p.name: p.value for p in params if p.name in _HIT_PARAMS})
            change['hit'] = self._chooser(values)
        return change

    def _apply(self, change):
        if 'max_queue_lag' in change:
            self.max_queue_lag = change['max_queue_lag']
        for key in _CORE_PARAMS:
            if key in change:
                setattr(self.core, key, change[key])
        if 'hit' in change:
            self.core.set_hit(change['hit'])
        if 'predictor' in change:
            name, predictor = change['predictor']
            self.core.switch(predictor)
            self.get_logger().info(f'switched to predictor {name}')

    def _warn_failure(self, line: str):
        self.get_logger().warning(line, throttle_duration_sec=1.0)

    def _warn_decline(self, line: str):
        self.get_logger().warning(line, throttle_duration_sec=1.0)

    def diagnostics(self) -> Report:
        """The node's 1 Hz diagnostics (pp_common.ros_diagnostics)."""
        c = self.core
        return Report(counts={'states': c.received, 'predictions': c.published,
                              'failed': c.failures, 'declined': c.declined,
                              'no_hit': c.no_hit, 'skipped': c.skipped},
                      faults=c.faults.counts,
                      timing={'predict': (c.predict_seconds, c.published)},
                      values={'predictor': self.get_parameter('predictor').value})

    def _report(self):
        line = self.core.report()
        if line is not None:
            self.get_logger().info(line)

    def _log_faults(self):
        self.core.faults.warn_due(self.get_logger())

    def _on_malformed(self, exc: Exception):
        self.core.on_malformed(self.sub.topic_name, exc)
        self._log_faults()

    def _on_state(self, msg: BallState, info=None):
        lag = (time.time_ns() - info['received_timestamp']) * 1e-9 if info else 0.0
        out = self.core.on_state(msg, predict=not (0.0 < self.max_queue_lag < lag))
        if out is not None:
            self.pub.publish(out)
        self._log_faults()


def main(args=None):
    run_node(PredictorNode, args)


if __name__ == '__main__':
    main()
