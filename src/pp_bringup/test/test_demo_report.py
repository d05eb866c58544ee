"""The demo report's return apex: the outgoing flight's top, up to its first bounce."""

import math

from pp_bringup.demo_report import goal_report, return_apex, truth_arrays
from pp_common.stamps import to_time
from pp_msgs.msg import BallState, StrikeGoal


def _state(t, p, v):
    m = BallState(velocity_valid=True)
    m.header.stamp = to_time(t)
    m.position.x, m.position.y, m.position.z = p
    m.velocity.x, m.velocity.y, m.velocity.z = v
    return m


def _rally():
    """Incoming to x = 0.4 at t = 0.3 s, hit there at z = 0.2 m, a return that peaks at
    0.45 m, bounces at t = 0.9 s and then (a made-up second arc) climbs to 0.6 m."""
    out = []
    for k in range(31):
        t = 0.01 * k
        out.append(_state(t, (1.6 - 4.0 * t, 0.0, 0.2), (-4.0, 0.0, 0.0)))
    for k in range(1, 61):                      # the return: z = 0.2 + 2.21 s - 4.905 s^2
        s = 0.01 * k
        z = 0.2 + 2.215 * s - 4.905 * s * s
        out.append(_state(0.3 + s, (0.4 + 4.0 * s, 0.0, max(z, 0.02)),
                          (4.0, 0.0, 2.215 - 9.81 * s if z > 0.02 else 3.0)))
    for k in range(1, 30):
        out.append(_state(0.9 + 0.01 * k, (2.8, 0.0, 0.02 + 0.02 * k), (4.0, 0.0, 2.0)))
    return out


def test_the_return_apex_is_the_top_of_the_outgoing_flight_before_its_bounce():
    truth = _rally()
    apex = return_apex(truth, 30)
    assert math.isclose(apex, 0.2 + 2.215 ** 2 / (2 * 9.81), abs_tol=2e-3)
    assert return_apex(truth[:31], 30) is None          # no outgoing flight yet
    goal = StrikeGoal(status=StrikeGoal.STATUS_OK)
    goal.hit_time = to_time(0.3)
    goal.hit_point.x, goal.hit_point.z = 0.4, 0.2
    assert truth_arrays(truth) is not None
    report = goal_report(truth, [goal])
    assert math.isclose(report['apex_height_m'], apex)
