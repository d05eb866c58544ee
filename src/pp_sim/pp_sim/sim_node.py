"""Sim node: the simulated world's truth, referee and clock.

Publishes
  ball/truth (pp_msgs/BallState, reliable): the true ball state at `truth_rate` (1 kHz)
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
loaded machine the world waits instead of the cameras losing the ball).
"""

import time

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from pp_common.ros_node import run_node
from pp_common.ros_params import descriptor, ValidatedParameters
from pp_common.ros_qos import best_effort, reliable, STREAM_QOS
from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallDetection, BallState, RefereeResult, StrikeGoal
from pp_physics.randomize import RacketSpread
from pp_sim.adapters import goal_from_msg, truth_to_msg, verdict_to_msg
from pp_sim.launcher import LauncherConfig, PRESETS
from pp_sim.pacing import Pacer
from pp_sim.world import LATE, World, WorldConfig, WITHDRAWN


#: the truth stream's writer history
TRUTH_QOS = reliable(2000)


class SimNode(Node):
    """Runs the World on the wall clock and publishes its truth and verdicts."""

    def __init__(self):
        super().__init__('sim')
        ro = dict(read_only=True)
        params = [
            ('seed', 0, descriptor('seed of the launcher and randomization',
                                   int_range=(0, 2**31 - 1), **ro)),
            ('rate', 1.0, descriptor('world seconds per wall second', float_range=(0.01, 10.0))),
            ('truth_rate', 1000.0, descriptor('truth samples per second [Hz]',
                                              float_range=(10.0, 10000.0), **ro)),
            ('n_balls', 0, descriptor('balls to serve, 0 = no limit', int_range=(0, 1000000),
                                      **ro)),
            ('tick', 0.002, descriptor(
                'steady-clock period of the world updates and of /clock [s]: a frame exists '
                'up to one tick after its exposure ends', float_range=(0.0005, 0.05), **ro)),
            ('pause', 0.8, descriptor('pause between balls [s]', float_range=(0.0, 60.0), **ro)),
            ('first_serve', 0.5, descriptor('world time of the first serve [s]',
                                            float_range=(0.0, 60.0), **ro)),
            ('bounces', 1, descriptor('bounces on the robot half (1 or 2)', int_range=(1, 2),
                                      **ro)),
            ('presets', list(PRESETS), descriptor(
                f'stroke presets to draw from, of {list(PRESETS)}', **ro)),
            ('randomize', True, descriptor(
                'draw per-ball drag, Magnus, restitution and friction coefficients, and the '
                'racket coefficients k_e, k_v, k_w', **ro)),
            ('racket_restitution_spread', RacketSpread().restitution_rel, descriptor(
                'relative spread of the racket restitution k_e: U(-s, s)',
                float_range=(0.0, 0.5), **ro)),
            ('racket_slip_spread', RacketSpread().slip_rel, descriptor(
                'relative spread of the racket slip coefficient k_v (k_w follows): U(-s, s)',
                float_range=(0.0, 0.5), **ro)),
            ('max_camera_lag', 0.0, descriptor(
                'world time may run at most this far ahead of the newest frame of the slowest '
                'camera [s] (0: real time regardless of the cameras)',
                float_range=(0.0, 10.0), **ro)),
            ('cameras', 0, descriptor(
                'cameras to wait for: world time stops 0.3 s before the first serve until '
                'this many publishers of camera_topic exist or cameras have published '
                '(0: no wait)', int_range=(0, 64), **ro)),
            ('camera_topic', 'ball/detections', descriptor(
                'detections of the cameras, whose stamps pace the world', **ro)),
            ('adopt_goal_ids', True, descriptor(
                'take a goal of a trajectory id first seen while a ball is in play for that '
                'ball (the vision numbers balls its own way); false: ids must match', **ro)),
            ('publish_clock', True, descriptor('publish world time on /clock', **ro)),
            ('frame_id', 'table', descriptor('world frame id', **ro)),
        ]
        for name, default, desc in params:
            self.declare_parameter(name, default, desc)

        g = self.get_parameter
        presets = tuple(g('presets').value)
        unknown = [p for p in presets if p not in PRESETS]
        if unknown or not presets:
            raise ValueError(f'parameter presets: unknown {unknown}; known: {list(PRESETS)}')
        weights = dict(zip(PRESETS, LauncherConfig().preset_weights))
        spread = RacketSpread(restitution_rel=g('racket_restitution_spread').value,
                              slip_rel=g('racket_slip_spread').value)
        launcher = LauncherConfig(presets=presets,
                                  preset_weights=tuple(weights[p] for p in presets),
                                  bounces=g('bounces').value, randomize=g('randomize').value,
                                  racket_spread=spread)
        self.config = WorldConfig(truth_rate=g('truth_rate').value, pause=g('pause').value,
                                  first_serve=g('first_serve').value,
                                  n_balls=g('n_balls').value, launcher=launcher,
                                  adopt_goal_ids=g('adopt_goal_ids').value)
        self.world = World(self.config, seed=g('seed').value)
        self.frame_id = g('frame_id').value
        # a camera silent for 3 s of wall time (gone, or starved on a loaded machine) stops
        # holding the world back
        self.pacer = Pacer(g('rate').value, g('max_camera_lag').value, stale=3.0,
                           wall0=time.monotonic(),
                           expect=g('cameras').value,
                           hold=max(0.0, g('first_serve').value - 0.3))
        self.camera_topic = g('camera_topic').value
        if self.pacer.max_lag > 0.0 or self.pacer.expect > 0:
            self.create_subscription(BallDetection, self.camera_topic,
                                     self._on_detection, best_effort(200))
        # two seconds of 1 kHz truth in the writer's history: a camera process that falls
        # behind still gets every sample (a reliable keep-last writer drops what its history
        # no longer holds, whether or not the reader has it)
        self.truth_pub = self.create_publisher(BallState, 'ball/truth', TRUTH_QOS)
        self.result_pub = self.create_publisher(RefereeResult, 'referee/result', STREAM_QOS)
        self.clock_pub = (self.create_publisher(Clock, '/clock', 10)
                          if g('publish_clock').value else None)
        self.goal_sub = self.create_subscription(StrikeGoal, 'strike_goal', self._on_goal,
                                                 STREAM_QOS)
        self.bad_goals = 0
        self.goal_results = {}
        self.timer = self.create_timer(g('tick').value, self._tick)
        self._start_wall = time.monotonic()
        self.create_timer(5.0, self._report_pace)
        ValidatedParameters(self, self._validate, self._apply)
        self.get_logger().info(f'sim world running at rate {self.pacer.rate}, truth at '
                               f'{self.config.truth_rate:.0f} Hz, seed {g("seed").value}')

    @staticmethod
    def _validate(params):
        """The new rate, if `params` sets it (rclpy has checked its range)."""
        for p in params:
            if p.name == 'rate':
                if not 0.01 <= p.value <= 10.0:
                    raise ValueError('rate must be in [0.01, 10]')
                return float(p.value)
        return None

    def _apply(self, rate):
        if rate is not None:
            self.pacer.set_rate(rate, time.monotonic())

    def _report_pace(self):
        wall = time.monotonic() - self._start_wall
        if self.pacer.waiting:
            self.get_logger().info(
                f'world time held at {self.world.t:.2f} s until {self.pacer.expect} cameras '
                f'publish on {self.get_parameter("camera_topic").value} (heard from '
                f'{len(self.pacer.lagging(time.monotonic()))})')
        elif self.pacer.held:
            self.get_logger().info(
                f'world time {self.world.t:.1f} s in {wall:.1f} s of wall time '
                f'({self.world.t / wall:.2f} x real time; the cameras held the world back '
                f'{self.pacer.held} times)')

    def _on_detection(self, msg: BallDetection):
        self.pacer.observe(msg.header.frame_id, from_time(msg.header.stamp), time.monotonic())

    def _world_now(self) -> float:
        """World time now (the world itself is advanced on the next tick)."""
        return max(self.world.t, self.pacer.now(time.monotonic()))

    def _on_goal(self, msg: StrikeGoal):
        now = self._world_now()
        try:
            goal = goal_from_msg(msg)
        except ValueError as exc:
            self.bad_goals += 1
            self.get_logger().warning(f'strike goal {msg.goal_id} for ball {msg.trajectory_id} '
                                      f'ignored: {exc} ({self.bad_goals} ignored so far)')
            return
        result = self.world.receive(goal, now)
        self.goal_results[result] = self.goal_results.get(result, 0) + 1
        logger = self.get_logger()
        log = logger.info if result in (LATE, WITHDRAWN) else logger.debug
        log(f'strike goal {goal.goal_id} ({goal.status}) for ball {goal.traj_id} at '
            f'{now:.3f} s: {result}')

    def _tick(self):
        if self.pacer.waiting and self.count_publishers(self.camera_topic) >= self.pacer.expect:
            self.pacer.expect = 0            # every camera is up: from now on, lockstep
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
        for v in verdicts:
            self.get_logger().info(f'ball {v.traj_id}: {v.outcome_name} ({v.detail})')
            self.result_pub.publish(verdict_to_msg(v, self.frame_id))
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=to_time(self.world.t)))


def main(args=None):
    run_node(SimNode, args)


if __name__ == '__main__':
    main()
