"""Incoming balls for racket planning: launcher serves taken where they cross a hit plane,
the planner's request from their truth or from a predictor's output as the planner node
makes it, and the referee's verdict on a plan (no rclpy).

`pp bench racket` scores the planners on them, and `pp train cascade` draws the distilled
cascade's teacher data from them (pp_bringup.distill_data).
"""

from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from std_msgs.msg import Header

from pp_common.stamps import to_time
from pp_physics.flight import acceleration
from pp_physics.params import BallParams, RacketParams
from pp_physics.randomize import CoefficientSpread
from pp_physics.simulate import Trajectory
from pp_physics.hit import choose_hit, HIT, HitBox, HitChoice, HitPolicy, POLICY_PLANE
from pp_predict.adapters import prediction_to_msg
from pp_predict.hit import HitChooser
from pp_racket.adapters import planner_hit, SPIN_AUTO, strike_request
from pp_racket.base import StrikeRequest
from pp_sim.dataset import ObservationConfig, observe
from pp_sim.flight_samples import strike_crossing
from pp_sim.launcher import Launcher, LauncherConfig, Serve
from pp_sim.referee import judge_strike, StrikeCommand

STRIKE_X = 0.4                      #: [m] paper 004's hit plane (X = 400 mm)
SPIN_CLASSES = ('topspin', 'backspin', 'nospin', 'sidespin')


@dataclass
class IncomingBall:
    """One served ball and its true state where it crosses the hit plane."""

    serve: Serve
    spin_class: str
    t_hit: float
    p: np.ndarray
    v: np.ndarray
    w: np.ndarray
    a_z: float

    @property
    def trajectory(self) -> Trajectory:
        return self.serve.trajectory


def incoming_balls(n_per_class: int, seed: int, strike_x=STRIKE_X,
                   spread: Optional[CoefficientSpread] = None) -> List[IncomingBall]:
    """`n_per_class` balls of each spin class (launcher serves, seed ``seed * 10 + k`` for
    class k) that cross the hit plane after their bounce. `strike_x`: the plane [m], or a
    callable (numpy Generator -> x) that draws one per ball; `spread`: the launcher's
    coefficient spreads (default: the calibrated ones, pp_physics.randomize)."""
    out = []
    for k, cls in enumerate(SPIN_CLASSES):
        launcher = Launcher(LauncherConfig(presets=(cls,), preset_weights=(1.0,),
                                           **({'spread': spread} if spread else {})),
                            seed=seed * 10 + k)
        draw = np.random.default_rng([seed, k, 7])
        got = 0
        failed = 0
        while got < n_per_class:
            try:
                serve = launcher.serve()
            except RuntimeError:        # a draw with no valid serve: the next one
                failed += 1
                if failed > 10:
                    raise
                continue
            x = float(strike_x(draw)) if callable(strike_x) else float(strike_x)
            c = strike_crossing(serve.trajectory, x)
            if c is None:
                continue
            t = float(c['t'])
            p, v, w = serve.trajectory.state_at(t, serve.ball)
            a_z = float(acceleration(v, w, serve.ball)[2])
            out.append(IncomingBall(serve, cls, t, p, v, w, a_z))
            got += 1
    return out


def true_request(ball: IncomingBall, target) -> StrikeRequest:
    """The planner's request from the truth at the hit."""
    return StrikeRequest(hit_point=ball.p, ball_velocity=ball.v, target=target,
                         ball_acceleration_z=ball.a_z, ball_spin=ball.w, t_hit=ball.t_hit)


def truth_hit(trajectory: Trajectory, box: HitBox, policy: HitPolicy) -> Optional[HitChoice]:
    """The hit of a simulated flight under ``policy`` in ``box`` (pp_physics.hit, on its
    dense samples after its bounce on the robot's half), or None (it never enters)."""
    bounce = next((e for e in trajectory.bounces if e.side == 'robot'), None)
    if bounce is None:
        return None
    status, hit = choose_hit(trajectory.t, trajectory.p, trajectory.v, bounce.t - 1e-9, box,
                             policy)
    return hit if status == HIT else None


def predict_hit(predictor, times: np.ndarray, points: np.ndarray,
                chooser: Optional[HitChooser] = None):
    """The prediction the predictor node would publish from these observations, with
    its hit chosen by ``chooser`` (None: the strike plane x = STRIKE_X, paper 000's), or
    None when the predictor refuses them."""
    chooser = chooser or HitChooser(policy=HitPolicy(POLICY_PLANE, plane_x=STRIKE_X))
    chooser.prepare(predictor)
    try:
        return chooser.apply(predictor.predict(times, points, STRIKE_X))
    except ValueError:
        return None


def predicted_request(ball: IncomingBall, target, predictor, lead_time: float,
                      rng: np.random.Generator, spin_source: str = SPIN_AUTO,
                      chooser: Optional[HitChooser] = None
                      ) -> Tuple[Optional[StrikeRequest], str]:
    """(the planner's request from the predictor's output when the goal must be sent, the
    spin source it used: pp_racket.adapters.SPIN_USED, '' without a request). The
    observations end ``lead_time`` before the ball's hit-plane crossing; ``chooser``: how
    the prediction's hit is chosen (None: the plane; the planner takes the prediction's
    hit, as the node does when its policy is the predictor's)."""
    times, pts = observe(ball.trajectory, ObservationConfig(), rng)
    keep = times <= ball.t_hit - lead_time
    if keep.sum() < 10:
        return None, ''
    pred = predict_hit(predictor, times[keep], pts[keep], chooser)
    if pred is None:
        return None, ''
    # the planner node's own path: the prediction as the message it would publish (its
    # strike_spin included), the request as the node's adapter makes it
    return node_request(pred, target, lead_time, spin_source, chooser)


def node_request(pred, target, lead_time: float, spin_source: str = SPIN_AUTO,
                 chooser: Optional[HitChooser] = None) -> Tuple[Optional[StrikeRequest], str]:
    """(request, spin used) the planner node makes of a prediction for a ball's first
    goal at the prediction's time: the message the predictor node publishes, the hit the
    planner chooses (the prediction's, unless it lies within ``lead_time`` of now: then
    the earliest reachable point of the same policy), the request as its adapter makes
    it."""
    header = Header()
    header.stamp = to_time(float(pred.t_ref))
    msg = prediction_to_msg(pred, header, 0, STRIKE_X, 0.0, chooser)
    try:
        own = None
        if chooser is not None and chooser.policy.name != POLICY_PLANE:
            own = planner_hit(msg, chooser.box, chooser.policy, float(pred.t_ref) + lead_time)
        req, used = strike_request(msg, target, spin_source=spin_source, hit=own)
    except ValueError:
        return None, ''
    return req, (used if req is not None else '')


def execute(ball: IncomingBall, request: StrikeRequest, plan, target,
            racket: RacketParams, return_ball: Optional[BallParams] = None):
    """The referee's verdict on the plan, executed at the request's hit time and point;
    the return flies with the ball's own coefficients, or with `return_ball`'s."""
    cmd = StrikeCommand(t=request.t_hit, hit_point=tuple(request.hit_point),
                        orientation=tuple(plan.normal),
                        racket_velocity=tuple(plan.racket_velocity), target=tuple(target))
    verdict, _ = judge_strike(ball.trajectory, cmd, return_ball or ball.serve.ball,
                              ball.serve.table, racket)
    return verdict
