"""StrikeGoal messages into the world's goals and the referee's commands, truth messages
and truth batches both ways (no rclpy.init)."""

import math

import numpy as np
import pytest

from rclpy.serialization import deserialize_message, serialize_message

from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallTruthBatch, RefereeResult, StrikeGoal
from pp_physics.contacts import racket_normal_from_angles
from pp_physics.params import BallParams
from pp_physics.racket_pose import racket_centre, racket_quaternion
from pp_sim.adapters import (goal_from_msg, goal_to_command, GOAL_STATUS, OUTCOME_CODES,
                             truth_batch_from_msg, truth_batch_to_msg, truth_from_msg,
                             truth_to_msg, verdict_to_msg)
from pp_sim.referee import OUTCOME_NAMES, OUTCOME_NO_GOAL, OUTCOME_RETURNED, Verdict
from pp_sim.world import GOAL_CANCELLED, GOAL_OK, TruthSample

R = BallParams().radius


def strike_goal(hit=(0.4, 0.1, 0.2), normal=(0.9, 0.1, 0.3), velocity=(1.5, 0.0, 0.2),
                t_hit=3.25, deadline=3.1, status=StrikeGoal.STATUS_OK, goal_id=7):
    """A goal as a planner node builds it: racket centre and quaternion from the normal."""
    msg = StrikeGoal(trajectory_id=4, goal_id=goal_id, planner='physics', status=status,
                     strike_valid=True)
    n = np.asarray(normal) / np.linalg.norm(normal)
    centre = racket_centre(hit, n, R)
    msg.racket_pose.position.x, msg.racket_pose.position.y, msg.racket_pose.position.z = (
        float(c) for c in centre)
    o = msg.racket_pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in racket_quaternion(n))
    msg.racket_velocity.x, msg.racket_velocity.y, msg.racket_velocity.z = velocity
    msg.hit_time, msg.deadline = to_time(t_hit), to_time(deadline)
    msg.hit_point.x, msg.hit_point.y, msg.hit_point.z = hit
    msg.target_point.x, msg.target_point.y = 2.05, -0.5
    return msg


@pytest.mark.parametrize('alpha,beta', [(0.0, 0.0), (0.3, -0.4), (-0.5, 0.2)])
def test_the_command_is_the_racket_pose_of_the_goal(alpha, beta):
    n = racket_normal_from_angles(alpha, beta)
    cmd = goal_to_command(strike_goal(normal=n))
    # the ball centre the racket expects is the racket centre + r n: the planner's hit point
    assert np.allclose(cmd.hit_point, (0.4, 0.1, 0.2), atol=1e-12)
    assert np.allclose(cmd.orientation, n, atol=1e-12)
    assert cmd.racket_velocity == (1.5, 0.0, 0.2)
    assert cmd.racket_angular_velocity == (0.0, 0.0, 0.0)
    assert math.isclose(cmd.t, 3.25, abs_tol=1e-9) and cmd.target == (2.05, -0.5, 0.0)


def test_the_goal_carries_id_status_and_deadline():
    goal = goal_from_msg(strike_goal())
    assert (goal.traj_id, goal.goal_id, goal.status) == (4, 7, GOAL_OK)
    assert math.isclose(goal.deadline, 3.1, abs_tol=1e-9) and goal.command is not None
    # a cancel needs no pose: its zero quaternion is not looked at
    cancel = StrikeGoal(trajectory_id=4, goal_id=8, status=StrikeGoal.STATUS_CANCELLED,
                        reason='prediction withdrawn')
    goal = goal_from_msg(cancel)
    assert goal.status == GOAL_CANCELLED and goal.command is None
    assert goal.reason == 'prediction withdrawn'
    assert goal_from_msg(strike_goal(status=StrikeGoal.STATUS_TOO_LATE)).status == 'too_late'
    assert len(set(GOAL_STATUS.values())) == 6


def _with(msg, path, value):
    obj = msg
    *parents, last = path.split('.')
    for p in parents:
        obj = getattr(obj, p)
    setattr(obj, last, value)
    return msg


@pytest.mark.parametrize('path, value, field', [
    ('racket_pose.orientation.w', 0.5, 'racket_pose.orientation'),     # not unit length
    ('racket_pose.orientation.x', math.nan, 'racket_pose.orientation'),
    ('racket_pose.position.z', math.inf, 'racket_pose.position'),
    ('racket_velocity.x', math.nan, 'racket_velocity'),
    ('racket_angular_velocity.y', math.inf, 'racket_angular_velocity'),
    ('status', 9, 'status'),
    ('status', StrikeGoal.STATUS_UNSET, 'STATUS_UNSET'),
    ('strike_valid', False, 'strike_valid'),
])
def test_bad_goals_name_the_field(path, value, field):
    with pytest.raises(ValueError, match=field):
        goal_from_msg(_with(strike_goal(), path, value))


def test_a_zero_quaternion_and_a_deadline_after_the_hit_are_refused():
    zero = StrikeGoal(trajectory_id=0, status=StrikeGoal.STATUS_OK, strike_valid=True)
    assert zero.racket_pose.orientation.w == 1.0      # a default Pose is the identity
    zero.racket_pose.orientation.w = 0.0
    with pytest.raises(ValueError, match='racket_pose.orientation.*unit'):
        goal_to_command(zero)
    with pytest.raises(ValueError, match='deadline'):
        goal_to_command(strike_goal(deadline=3.3))
    with pytest.raises(ValueError, match='status'):
        goal_to_command(strike_goal(status=StrikeGoal.STATUS_NO_SOLUTION))


def test_truth_round_trip_and_bad_truth_named():
    sample = TruthSample(t=12.345, traj_id=3, p=np.array([0.5, -0.2, 0.3]),
                         v=np.array([-5.0, 0.1, 1.0]), w=np.array([0.0, 150.0, 0.0]))
    back = truth_from_msg(truth_to_msg(sample, 'table'))
    assert back.traj_id == 3 and abs(back.t - 12.345) < 1e-9
    for a, b in ((back.p, sample.p), (back.v, sample.v), (back.w, sample.w)):
        np.testing.assert_array_equal(a, b)
    msg = truth_to_msg(sample, 'table')
    msg.spin_valid = False
    np.testing.assert_array_equal(truth_from_msg(msg).w, np.zeros(3))
    msg.position.y = math.nan
    with pytest.raises(ValueError, match='position is not finite'):
        truth_from_msg(msg)
    msg = truth_to_msg(sample, 'table')
    msg.velocity.z = math.inf
    with pytest.raises(ValueError, match='velocity is not finite'):
        truth_from_msg(msg)


def flight(n=10, t0=12.3456789, traj_id=3):
    return [TruthSample(t=t0 + 0.001 * i, traj_id=traj_id + i // 7,
                        p=np.array([0.5 - 0.005 * i, -0.2, 0.3 + 1e-4 * i * i]),
                        v=np.array([-5.0, 0.1, 0.2 * i]), w=np.array([0.0, 150.0, 0.0]))
            for i in range(n)]


def test_a_truth_batch_round_trips_through_its_bytes_as_the_per_sample_states_do():
    samples = flight()
    msg = truth_batch_to_msg(samples, 'table')
    assert msg.header.frame_id == 'table'
    assert msg.header.stamp == to_time(samples[-1].t)        # the last sample's instant
    back = truth_batch_from_msg(deserialize_message(serialize_message(msg), BallTruthBatch))
    # every sample as the camera read it from its own BallState before: the stamp to the
    # nanosecond, position and velocity exactly
    singles = [truth_from_msg(truth_to_msg(s, 'table')) for s in samples]
    np.testing.assert_array_equal(back.t, [s.t for s in singles])
    np.testing.assert_array_equal(back.traj_id, [s.traj_id for s in samples])
    assert list(back.traj_id) == [3] * 7 + [4] * 3
    np.testing.assert_array_equal(back.p, [s.p for s in singles])
    np.testing.assert_array_equal(back.v, [s.v for s in singles])
    assert from_time(msg.header.stamp) == back.t[-1]


def test_a_malformed_truth_batch_is_refused_by_field():
    def bad(**fields):
        msg = truth_batch_to_msg(flight(4), 'table')
        for k, v in fields.items():
            setattr(msg, k, v)
        return msg
    cases = [
        (BallTruthBatch(), 'at least one'),
        (bad(positions=[0.0] * 11), r'positions: 11 values for 4 samples \(expected 12\)'),
        (bad(velocities=[0.0] * 3), 'velocities: 3 values for 4 samples'),
        (bad(trajectory_id=[1, 1]), 'trajectory_id: 2 values for 4 samples'),
        (bad(positions=[0.0] * 5 + [math.nan] + [0.0] * 6), 'positions is not finite'),
        (bad(sample_times=[1.0, 1.001, math.inf, 1.003]), 'sample_times is not finite'),
        (bad(sample_times=[1.0, 1.002, 1.001, 1.003]), 'back in time'),
    ]
    for msg, match in cases:
        with pytest.raises(ValueError, match=match):
            truth_batch_from_msg(msg)
    with pytest.raises(ValueError, match='at least one'):
        truth_batch_to_msg([], 'table')


def test_a_default_goal_is_never_executed():
    with pytest.raises(ValueError, match='STATUS_UNSET'):
        goal_from_msg(StrikeGoal())


def test_outcomes_map_by_name_onto_the_referee_result_constants():
    names = {n[len('OUTCOME_'):].lower(): getattr(RefereeResult, n)
             for n in dir(RefereeResult) if n.startswith('OUTCOME_')}
    assert names.pop('unknown') == 0 == RefereeResult().outcome
    assert {OUTCOME_NAMES[c]: m for c, m in OUTCOME_CODES.items()} == names


def test_a_verdict_s_unknown_numbers_go_out_as_unset_fields():
    returned = Verdict(OUTCOME_RETURNED, 'landed', 5.0, hit=True, hit_distance=0.01,
                       landing_point=np.array([2.0, 0.1, 0.0]),
                       target=np.array([2.1, 0.0, 0.0]), landing_error=0.14, traj_id=3,
                       goal_id=7)
    msg = verdict_to_msg(returned, 'table')
    assert msg.outcome == RefereeResult.OUTCOME_RETURNED and msg.trajectory_id == 3
    assert msg.goal_valid and msg.goal_id == 7
    assert msg.hit_distance_valid and msg.landing_valid and msg.target_valid
    assert (msg.hit_distance, msg.landing_error, msg.target_point.x) == (0.01, 0.14, 2.1)
    none = verdict_to_msg(Verdict(OUTCOME_NO_GOAL, 'no goal', 6.0, traj_id=4), 'table')
    assert none.outcome == RefereeResult.OUTCOME_NO_GOAL
    assert not (none.hit_distance_valid or none.landing_valid or none.target_valid
                or none.goal_valid)
    assert (none.hit_distance, none.landing_error) == (0.0, 0.0)     # never NaN
