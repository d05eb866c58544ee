"""Sim node: the simulated world's truth, referee and clock.

Publishes
  ball/truth (pp_msgs/BallState, reliable): the true ball state at `truth_rate` (1 kHz)
  ball/truth_batch (pp_msgs/BallTruthBatch, reliable): the same samples in batches of at
    most `truth_batch`, for the camera processes (one callback per batch); a batch goes
    out early whenever a camera could wait on it (pp_sim.truth_batch)
  referee/result (pp_msgs/RefereeResult, reliable): one verdict per ball
  /clock (rosgraph_msgs/Clock): world time, when `publish_clock` is true
Subscribes
  strike_goal (pp_msgs/StrikeGoal, reliable): the robot's strike goals for the ball in play;
    each is taken at the world time it is received (deadlines, re-planning and cancels as
    in pp_sim.world), and the goal held at the hit time is executed

  ball/detections (pp_msgs/BallDetection, best effort), when `max_camera_lag` > 0: the
    cameras' frame stamps, to pace the world (pp_sim.pacing)

World time runs `rate` times as fast as the wall clock (1.0 = real time), or slower while
a camera runs more than `max_camera_lag` behind it (lockstep with the slowest camera: on a
loaded machine the world waits instead of the cameras losing the ball). Before the first
serve it also waits, with `cameras` and `clock_subscribers`, for the camera processes and for
every node on sim time to hear /clock (pp_sim.sim_settings).
"""

import time

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from pp_common.diagnostics import Report
from pp_common.faults import FaultLog
from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import declare_dataclass_parameters, descriptor, ValidatedParameters
from pp_common.ros_qos import best_effort, reliable, STREAM_QOS
from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallDetection, BallState, BallTruthBatch, RefereeResult, StrikeGoal
from pp_sim.adapters import goal_from_msg, truth_batch_to_msg, truth_to_msg, verdict_to_msg
from pp_sim.sim_settings import checked_rate, SimSettings
from pp_sim.truth_batch import TruthBatcher
from pp_sim.world import KEPT, LATE, World, WITHDRAWN


#: the truth stream's writer history: two seconds of 1 kHz truth, so that a camera process
#: that falls behind still gets every sample (a reliable keep-last writer drops what its
#: history no longer holds, whether or not the reader has it)
TRUTH_QOS = reliable(2000)
#: the cameras' truth batches: as deep, in messages (a batch holds one sample or more)
TRUTH_BATCH_QOS = reliable(2000)
#: the cameras' detections, whose stamps pace the world: best effort, a burst deep
DETECTION_QOS = best_effort(200)
#: history of the /clock publisher [messages]
CLOCK_DEPTH = 10
#: [s] between two reports of the world's pace
REPORT_PERIOD = 5.0
#: the kinds of bad input counted: a strike goal the world cannot take
SIM_FAULTS = ('bad_goal',)


class SimNode(Node):
    """Runs the World on the wall clock and publishes its truth and verdicts."""

    def __init__(self):
        super().__init__('sim')
        with start_up_checks(self):
            self._start()
        self.get_logger().info(f'sim world running at rate {self.pacer.rate}, truth at '
                               f'{self.config.truth_rate:.0f} Hz, seed {self.settings.seed}')
        self.get_logger().info(f'strike goals on {self.goal_sub.topic_name} are executed '
                               'unauthenticated: the simulated world checks no signature '
                               '(a robot driver sits behind pp_racket.guard_node, '
                               'docs/NETWORK.md)')

    def _start(self):
        """Parameters (pp_sim.sim_settings), the world, its pacer, publishers."""
        ro = dict(read_only=True)
        self.settings = declare_dataclass_parameters(self, SimSettings, '')
        self.declare_parameter('camera_topic', 'ball/detections', descriptor(
            'detections of the cameras, whose stamps pace the world', **ro))
        self.declare_parameter('publish_clock', True, descriptor(
            'publish world time on /clock', **ro))
        self.declare_parameter('frame_id', 'table', descriptor('world frame id', **ro))
        g = self.get_parameter
        self.config = self.settings.world_config()
        self.world = World(self.config, seed=self.settings.seed)
        self.frame_id = g('frame_id').value
        self.pacer = self.settings.pacer(wall0=time.monotonic())
        self.camera_topic = g('camera_topic').value
        if self.pacer.max_lag > 0.0 or self.pacer.expect > 0:
            self.create_subscription(BallDetection, self.camera_topic,
                                     self._on_detection, DETECTION_QOS)
        self.truth_pub = self.create_publisher(BallState, 'ball/truth', TRUTH_QOS)
        self.batcher = TruthBatcher(self.settings.truth_batch)
        self.batch_pub = self.create_publisher(BallTruthBatch, 'ball/truth_batch',
                                               TRUTH_BATCH_QOS)
        self.result_pub = self.create_publisher(RefereeResult, 'referee/result', STREAM_QOS)
        self.clock_pub = (self.create_publisher(Clock, '/clock', CLOCK_DEPTH)
                          if g('publish_clock').value else None)
        self.pacer.gate = self.clock_pub is None or self.settings.clock_subscribers == 0
        self.goal_sub = self.create_subscription(StrikeGoal, 'strike_goal', self._on_goal,
                                                 STREAM_QOS)
        self.faults = FaultLog(SIM_FAULTS)
        self.goal_results = {}
        self.timer = self.create_timer(self.settings.tick, self._tick)
        self._start_wall = time.monotonic()
        self.create_timer(REPORT_PERIOD, self._report_pace)
        ValidatedParameters(self, self._validate, self._apply)

    @staticmethod
    def _validate(params):
        """The new rate, if `params` sets it (rclpy has checked its range)."""
        for p in params:
            if p.name == 'rate':
                return checked_rate(p.value)
        return None

    def _apply(self, rate):
        if rate is not None:
            self.pacer.set_rate(rate, time.monotonic())

    def _report_pace(self):
        wall = time.monotonic() - self._start_wall
        if self.pacer.waiting:
            self.get_logger().info(
                f'world time held at {self.world.t:.2f} s until {self.pacer.expect} cameras '
                f'publish on {self.camera_topic} (heard from '
                f'{len(self.pacer.lagging(time.monotonic()))}) and /clock reaches '
                f'{self.settings.clock_subscribers} subscriptions (has '
                f'{self.clock_pub.get_subscription_count() if self.clock_pub else 0})')
        elif self.pacer.held:
            self.get_logger().info(
                f'world time {self.world.t:.1f} s in {wall:.1f} s of wall time '
                f'({self.world.t / wall:.2f} x real time; the cameras held the world back '
                f'{self.pacer.held} times)')
        if self.faults.total:
            self.get_logger().info(f'bad input {self.faults.counts}')
        self.faults.warn_due(self.get_logger())

    def _on_detection(self, msg: BallDetection):
        self.pacer.observe(msg.header.frame_id, from_time(msg.header.stamp), time.monotonic())

    def _world_now(self) -> float:
        """World time now (the world itself is advanced on the next tick)."""
        return max(self.world.t, self.pacer.now(time.monotonic()))

    def diagnostics(self) -> Report:
        """The node's 1 Hz diagnostics (pp_common.ros_diagnostics): world_time's rate is
        the real-time factor."""
        waiting = (f'world time held until {self.pacer.expect} cameras publish'
                   if self.pacer.waiting else '')
        return Report(counts={'world_time': round(self.world.t, 6),
                              'balls': self.world.served, 'held': self.pacer.held,
                              **{f'goals_{k}': n for k, n in self.goal_results.items()}},
                      faults=self.faults.counts, warning=waiting)

    def _on_goal(self, msg: StrikeGoal):
        now = self._world_now()
        try:
            goal = goal_from_msg(msg)
        except ValueError as exc:
            self.faults.add('bad_goal', f'strike goal {msg.goal_id} for ball '
                            f'{msg.trajectory_id} ignored: {exc}')
            self.faults.warn_due(self.get_logger())
            return
        result = self.world.receive(goal, now)
        self.goal_results[result] = self.goal_results.get(result, 0) + 1
        logger = self.get_logger()
        log = logger.info if result in (KEPT, LATE, WITHDRAWN) else logger.debug
        log(f'strike goal {goal.goal_id} ({goal.status}) for ball {goal.traj_id} at '
            f'{now:.3f} s: {result}')

    def _tick(self):
        if self.pacer.waiting and self.count_publishers(self.camera_topic) >= self.pacer.expect:
            self.pacer.expect = 0            # every camera is up: from now on, lockstep
        if not self.pacer.gate and (self.clock_pub.get_subscription_count()
                                    >= self.settings.clock_subscribers):
            self.pacer.gate = True           # every node on sim time hears the world's clock
        held = self.pacer.held
        target = self.pacer.now(time.monotonic())
        served = self.world.served
        samples, verdicts = self.world.advance(max(target, self.world.t))
        if self.world.served != served and self.world.ball is not None:
            info = self.world.serve_info()
            self.get_logger().info(f'ball {info["traj_id"]} served at {self.world.t:.2f} s: '
                                   f'{info["preset"]}, {info["speed"]:.1f} m/s, '
                                   f'{info["spin_rate"]:.0f} rad/s')
        for s in samples:
            self.truth_pub.publish(truth_to_msg(s, self.frame_id))
        self._publish_batches(self.batcher.tick(
            samples, self.world.t if self.clock_pub is not None else None,
            ball_ended=bool(verdicts), held=self.pacer.held != held))
        for v in verdicts:
            self.get_logger().info(f'ball {v.traj_id}: {v.outcome_name} ({v.detail})')
            self.result_pub.publish(verdict_to_msg(v, self.frame_id))
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=to_time(self.world.t)))

    def _publish_batches(self, batches):
        for batch in batches:
            self.batch_pub.publish(truth_batch_to_msg(batch, self.frame_id))

    def destroy_node(self):
        """Send the truth samples still held in a batch, then destroy the node."""
        batcher = getattr(self, 'batcher', None)     # None: the node failed to start
        try:
            self._publish_batches(batcher.flush() if batcher else [])
        except RuntimeError as exc:     # rclpy shut down already (an external shutdown)
            self.get_logger().debug(f'the last truth batch was not sent: {exc}')
        return super().destroy_node()


def main(args=None):
    run_node(SimNode, args)


if __name__ == '__main__':
    main()
