"""The viz core (pp_viz.markers) and the viz node's conversions, without a ROS graph."""

import math

import numpy as np
import pytest
from visualization_msgs.msg import Marker

from pp_viz import markers as viz
from pp_viz.viz_node import (feed_goal, feed_prediction, feed_result, feed_state,
                             marker_array, marker_msg)
from pp_common.stamps import to_time
from pp_msgs.msg import BallState, PredictedTrajectory, RefereeResult, StrikeGoal
from pp_physics.params import TableParams
from pp_physics.racket_pose import (matrix_from_quaternion, racket_normal_from_quaternion,
                                    racket_quaternion)


def by_key(markers):
    return {m.key: m for m in markers}


def axis_z(q):
    """The z axis (a cylinder's axis) of an orientation (x, y, z, w)."""
    return matrix_from_quaternion(q)[:, 2]


def fresh(**kw):
    """A Visualizer whose table array has been taken."""
    core = viz.Visualizer(viz.VizConfig(**kw))
    assert core.take(0.0) is not None
    return core


def test_first_array_is_the_table_then_nothing_until_a_change():
    core = viz.Visualizer()
    first = core.take(0.0)
    keys = [m.key for m in first]
    assert keys == [('table', 0), ('table', 1), ('net', 0)]
    assert all(m.lifetime == 0.0 and m.stamp == 0.0 for m in first)     # static: forever
    assert core.take(0.1) is None and core.take(100.0) is None


def test_table_and_net_geometry():
    table = TableParams()
    m = by_key(viz.table_markers(table))
    surface, lines, net = m[('table', 0)], m[('table', 1)], m[('net', 0)]
    assert surface.kind == viz.CUBE
    assert surface.position[2] + surface.scale[2] / 2 == pytest.approx(0.0)   # top at z = 0
    assert surface.scale[:2] == pytest.approx((table.length, table.width))
    assert surface.position[0] == pytest.approx(table.length / 2)
    assert net.position[0] == pytest.approx(table.net_x)
    assert net.scale[1] == pytest.approx(2 * table.net_half_length)
    assert net.position[2] + net.scale[2] / 2 == pytest.approx(table.net_height)
    pts = np.array(lines.points)
    assert lines.kind == viz.LINE_LIST and len(pts) % 2 == 0
    assert pts[:, 0].max() == pytest.approx(table.length)
    assert np.abs(pts[:, 1]).max() == pytest.approx(table.half_width)


def test_ball_sphere_and_recent_path_of_one_second():
    core = fresh(trail_duration=1.0, max_points=1000)
    for k in range(201):                                   # 2 s at 100 Hz
        t = 0.01 * k
        core.on_state(10.0 + t, 3, t, (2.5 - 2.0 * t, 0.1, 0.3))
    m = by_key(core.take(12.0))
    ball = m[('ball', 0)]
    assert ball.kind == viz.SPHERE
    assert ball.position == pytest.approx((2.5 - 4.0, 0.1, 0.3))
    assert ball.scale == pytest.approx((0.04, 0.04, 0.04))               # 40 mm ball
    assert ball.stamp == pytest.approx(2.0) and ball.lifetime == 1.0
    trail = np.array(m[('fused_path', 0)].points)
    assert m[('fused_path', 0)].kind == viz.LINE_STRIP
    assert len(trail) == 101                               # stamps 1.00 ... 2.00
    assert trail[-1] == pytest.approx(ball.position)
    assert trail[0][0] == pytest.approx(2.5 - 2.0)


def test_long_paths_are_thinned_out_keeping_their_ends():
    core = fresh(max_points=50)
    path = np.column_stack([np.linspace(2.0, 0.0, 400), np.zeros(400), np.full(400, 0.2)])
    core.on_state(0.0, 1, 0.0, (2.0, 0.0, 0.2))
    core.on_prediction(0.0, 1, 0.0, path, None)
    points = np.array(by_key(core.take(0.0))[('predicted_path', 0)].points)
    assert len(points) == 50
    assert points[0] == pytest.approx(path[0]) and points[-1] == pytest.approx(path[-1])
    assert np.all(np.diff(points[:, 0]) < 0)              # in order
    assert viz.thin_out(path[:3], 50) == tuple(map(tuple, path[:3].tolist()))


def test_one_state_draws_no_line_strip():
    core = fresh()
    core.on_state(0.0, 1, 0.0, (1.0, 0.0, 0.2))
    keys = by_key(core.take(0.0))
    assert ('ball', 0) in keys and ('fused_path', 0) not in keys


def test_updates_coalesce_into_one_array_with_the_latest():
    core = fresh()
    for k in range(10):
        core.on_state(0.001 * k, 1, 0.001 * k, (1.0 + k, 0.0, 0.2))
    arrays = [core.take(0.01), core.take(0.01)]
    assert arrays[1] is None
    assert by_key(arrays[0])[('ball', 0)].position == (10.0, 0.0, 0.2)


def test_prediction_path_and_strike_point():
    core = fresh()
    core.on_state(0.0, 5, 1.0, (2.0, 0.0, 0.3))
    path = [(2.0 - 0.1 * k, 0.01 * k, 0.3 - 0.01 * k) for k in range(20)]
    core.on_prediction(0.0, 5, 1.0, path, (0.4, 0.1, 0.25))
    m = by_key(core.take(0.0))
    assert np.array(m[('predicted_path', 0)].points) == pytest.approx(np.array(path))
    assert m[('strike_point', 0)].position == (0.4, 0.1, 0.25)
    # a prediction without a strike withdraws the strike point: a DELETE, then no marker
    core.on_prediction(0.1, 5, 1.1, path, None)
    out = core.take(0.1)
    assert out[0].kind == viz.DELETE and out[0].key == ('strike_point', 0)
    assert ('strike_point', 0) not in by_key(out[1:])


def test_identity_racket_lies_with_its_axis_along_x():
    core = fresh(racket_diameter=0.15, racket_thickness=0.01)
    core.on_state(0.0, 1, 0.0, (0.5, 0.0, 0.2))
    core.on_goal(0.0, 1, 0.0, True, (0.4, 0.0, 0.2), (0.0, 0.0, 0.0, 1.0), (2.1, 0.3, 0.0),
                 (2.0, 0.25, 0.0))
    m = by_key(core.take(0.0))
    racket = m[('racket', 0)]
    assert racket.kind == viz.CYLINDER
    assert racket.scale == pytest.approx((0.15, 0.15, 0.01))          # flat 150 mm disc
    s = math.sqrt(0.5)
    assert racket.orientation == pytest.approx((0.0, s, 0.0, s))      # Ry(+90 deg)
    assert axis_z(racket.orientation) == pytest.approx([1.0, 0.0, 0.0])
    assert m[('target', 0)].position[:2] == (2.1, 0.3)
    assert m[('predicted_landing', 0)].position == (2.0, 0.25, 0.0)


@pytest.mark.parametrize('normal', [(-1.0, 0.0, 0.0), (-0.8, 0.3, 0.4), (-0.6, -0.5, -0.2)])
def test_racket_cylinder_axis_is_the_face_normal(normal):
    q = racket_quaternion(normal)
    n = racket_normal_from_quaternion(q)
    core = fresh()
    core.on_state(0.0, 1, 0.0, (0.5, 0.0, 0.2))
    core.on_goal(0.0, 1, 0.0, True, (0.4, 0.0, 0.2), q)
    racket = by_key(core.take(0.0))[('racket', 0)]
    assert axis_z(racket.orientation) == pytest.approx(n, abs=1e-9)
    assert n == pytest.approx(np.array(normal) / np.linalg.norm(normal))


def test_a_goal_that_is_not_ok_withdraws_the_racket():
    core = fresh()
    core.on_state(0.0, 1, 0.0, (0.5, 0.0, 0.2))
    core.on_goal(0.0, 1, 0.0, True, (0.4, 0.0, 0.2), (0.0, 0.0, 0.0, 1.0), None, (2.0, 0, 0))
    core.take(0.0)
    core.on_goal(0.05, 1, 0.05, False)
    out = core.take(0.05)
    deleted = {m.key for m in out if m.kind == viz.DELETE}
    assert deleted == {('racket', 0), ('predicted_landing', 0)}
    assert ('ball', 0) in by_key(out)


def test_a_new_ball_starts_with_deleteall_and_keeps_the_last_verdict():
    core = fresh()
    core.on_state(0.0, 1, 0.0, (0.5, 0.0, 0.2))
    core.on_prediction(0.0, 1, 0.0, [(0.5, 0, 0.2), (0.4, 0, 0.2)], (0.4, 0.0, 0.2))
    core.on_result(0.1, 1, 0.1, 'returned', (2.2, 0.1, 0.0), 0.123)
    core.take(0.1)
    core.on_state(0.2, 2, 0.2, (2.8, 0.0, 0.3))
    out = core.take(0.2)
    assert out[0].kind == viz.DELETE_ALL and out[0].ns == ''
    keys = by_key(out[1:])
    assert ('ball', 0) in keys and ('table', 0) in keys and ('net', 0) in keys
    assert ('predicted_path', 0) not in keys and ('strike_point', 0) not in keys
    assert keys[('landing', 0)].position == (2.2, 0.1, 0.0)
    assert keys[('landing', 0)].color == viz.OUTCOME_COLOURS['returned']
    assert keys[('verdict', 0)].text == 'ball 1: returned, 123 mm from the target'
    # a late message of the ball that ended starts nothing
    core.on_prediction(0.3, 1, 0.3, [(0.5, 0, 0.2), (0.4, 0, 0.2)], None)
    assert core.take(0.3) is None and core.dropped == 1
    assert core.trajectory_id == 2
    # ... but the same id later (fusion restarted, counting from 1 again) is a new ball
    core.on_state(1.5, 1, 1.5, (2.8, 0.0, 0.3))
    assert core.trajectory_id == 1 and core.take(1.5)[0].kind == viz.DELETE_ALL


def test_goal_of_a_ball_not_seen_starts_nothing():
    core = fresh()
    core.on_goal(0.0, 7, 0.0, True, (0.4, 0.0, 0.2), (0.0, 0.0, 0.0, 1.0))
    assert core.take(0.0) is None and core.dropped == 1


def test_stale_markers_leave_the_scene_after_their_lifetime():
    core = fresh(lifetime=0.5, result_lifetime=2.0)
    core.on_state(0.0, 1, 0.0, (0.5, 0.0, 0.2))
    core.on_result(0.0, 1, 0.0, 'net')
    first = by_key(core.take(0.0))
    assert first[('ball', 0)].lifetime == 0.5 and first[('verdict', 0)].lifetime == 2.0
    assert ('landing', 0) not in first                  # no landing: none drawn
    assert core.take(0.4) is None
    out = core.take(0.6)
    assert [m.key for m in out if m.kind == viz.DELETE] == [('ball', 0)]
    assert ('verdict', 0) in by_key(out)
    out = core.take(2.5)
    assert [m.key for m in out if m.kind == viz.DELETE] == [('verdict', 0)]
    assert [m.key for m in out if m.kind != viz.DELETE] == [('table', 0), ('table', 1),
                                                            ('net', 0)]


@pytest.mark.parametrize('field, value', [('rate', 0.0), ('lifetime', -1.0),
                                          ('line_width', math.nan), ('frame_id', ''),
                                          ('max_points', 1), ('max_points', 2.5)])
def test_config_refuses_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        viz.VizConfig(**{field: value})


def test_bad_input_is_refused_naming_it():
    core = fresh()
    with pytest.raises(ValueError, match='position'):
        core.on_state(0.0, 1, 0.0, (1.0, math.nan, 0.0))
    with pytest.raises(ValueError, match='points'):
        core.on_prediction(0.0, 1, 0.0, [(1.0, 2.0)], None)
    core.on_state(0.0, 1, 0.0, (1.0, 0.0, 0.2))
    with pytest.raises(ValueError, match='unit length'):
        core.on_goal(0.0, 1, 0.0, True, (0.4, 0.0, 0.2), (0.0, 0.0, 0.0, 0.0))


# -- the node's conversions ------------------------------------------------------------------

def test_marker_messages_carry_frame_type_action_and_lifetime():
    spec = viz.MarkerSpec('ball', 0, viz.SPHERE, stamp=12.25, position=(1.0, 2.0, 3.0),
                          scale=(0.04, 0.04, 0.04), color=(1.0, 0.5, 0.0, 1.0), lifetime=1.5)
    m = marker_msg(spec, 'table')
    assert m.header.frame_id == 'table' and m.header.stamp == to_time(12.25)
    assert (m.ns, m.id, m.type, m.action) == ('ball', 0, Marker.SPHERE, Marker.ADD)
    assert (m.pose.position.x, m.pose.position.y, m.pose.position.z) == (1.0, 2.0, 3.0)
    assert (m.lifetime.sec, m.lifetime.nanosec) == (1, 500_000_000)
    assert m.color.a == 1.0 and m.scale.x == pytest.approx(0.04)
    strip = marker_msg(viz.MarkerSpec('p', 1, viz.LINE_STRIP, points=((0, 0, 0), (1, 2, 3))),
                       'table')
    assert strip.type == Marker.LINE_STRIP and [p.z for p in strip.points] == [0.0, 3.0]
    arr = marker_array([viz.MarkerSpec('', 0, viz.DELETE_ALL),
                        viz.MarkerSpec('racket', 0, viz.DELETE)], 'world')
    assert [m.action for m in arr.markers] == [Marker.DELETEALL, Marker.DELETE]
    assert all(m.header.frame_id == 'world' for m in arr.markers)


def test_messages_feed_the_scene():
    core = fresh()
    state = BallState(trajectory_id=4)
    state.header.frame_id = 'table'
    state.header.stamp = to_time(3.0)
    state.position.x, state.position.y, state.position.z = 1.5, -0.2, 0.3
    feed_state(core, 0.0, state)
    pred = PredictedTrajectory(trajectory_id=4, strike_valid=True)
    pred.positions = [c for k in range(5) for c in (1.5 - 0.1 * k, -0.2, 0.3)]
    pred.strike_point.x, pred.strike_point.y, pred.strike_point.z = 0.4, -0.2, 0.22
    feed_prediction(core, 0.0, pred)
    goal = StrikeGoal(trajectory_id=4, status=StrikeGoal.STATUS_OK, strike_valid=True)
    q = racket_quaternion((-1.0, 0.2, 0.3))
    o = goal.racket_pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in q)
    goal.racket_pose.position.x = 0.38
    goal.target_point.x, goal.target_point.y = 2.1, 0.3
    goal.predicted_landing_point.x = 2.0        # not predicted_landing_valid: not shown
    feed_goal(core, 0.0, goal)
    result = RefereeResult(trajectory_id=4, outcome=RefereeResult.OUTCOME_OUT,
                           landing_valid=True, target_valid=True, landing_error=0.5)
    result.landing_point.x = 2.9
    feed_result(core, 0.0, result)
    m = by_key(core.take(0.0))
    assert m[('ball', 0)].position == (1.5, -0.2, 0.3) and m[('ball', 0)].stamp == 3.0
    assert len(m[('predicted_path', 0)].points) == 5
    assert m[('strike_point', 0)].position == (0.4, -0.2, 0.22)
    assert axis_z(m[('racket', 0)].orientation) == pytest.approx(
        racket_normal_from_quaternion(q))
    assert m[('target', 0)].position[:2] == (2.1, 0.3)
    assert ('predicted_landing', 0) not in m
    assert m[('landing', 0)].color == viz.OUTCOME_COLOURS['out']
    assert m[('verdict', 0)].text.startswith('ball 4: out, 500 mm')


def test_a_rejected_replan_keeps_the_racket_and_a_cancel_withdraws_it():
    core = fresh()
    state = BallState(trajectory_id=6)
    state.header.stamp = to_time(1.0)
    feed_state(core, 0.0, state)
    goal = StrikeGoal(trajectory_id=6, status=StrikeGoal.STATUS_OK, strike_valid=True)
    goal.racket_pose.orientation.w = 1.0
    goal.racket_pose.position.x = 0.38
    goal.target_point.x = 2.1
    feed_goal(core, 0.0, goal)
    assert ('racket', 0) in by_key(core.take(0.0))
    rejected = StrikeGoal(trajectory_id=6, status=StrikeGoal.STATUS_NO_SOLUTION,
                          strike_valid=True, reason='no return over the net')
    rejected.racket_pose.orientation.w = 1.0
    rejected.target_point.x = 2.5
    feed_goal(core, 0.05, rejected)
    out = core.take(0.05) or []
    assert not [m for m in out if m.kind == viz.DELETE]
    assert all(m.position[0] == 2.1 for m in out if m.key == ('target', 0))
    cancel = StrikeGoal(trajectory_id=6, status=StrikeGoal.STATUS_CANCELLED,
                        reason='ball lost')
    feed_goal(core, 0.06, cancel)
    deleted = {m.key for m in core.take(0.06) if m.kind == viz.DELETE}
    assert ('racket', 0) in deleted


def test_unset_fields_are_read_from_their_valid_flags():
    core = fresh()
    state = BallState(trajectory_id=5)
    state.header.stamp = to_time(1.0)
    feed_state(core, 0.0, state)
    goal = StrikeGoal(trajectory_id=5, status=StrikeGoal.STATUS_OK)
    goal.racket_pose.orientation.w = 1.0
    goal.target_point.x = 2.1                     # strike_valid false: no target
    goal.predicted_landing_point.x = 2.2          # predicted_landing_valid false
    feed_goal(core, 0.0, goal)
    m = by_key(core.take(0.0))
    assert ('target', 0) not in m and ('predicted_landing', 0) not in m
    goal.strike_valid = goal.predicted_landing_valid = True
    goal.target_point.x = goal.predicted_landing_point.x = 0.0   # the origin is a point
    feed_goal(core, 0.0, goal)
    m = by_key(core.take(0.0))
    assert m[('target', 0)].position[0] == 0.0 and ('predicted_landing', 0) in m
    result = RefereeResult(trajectory_id=5, outcome=RefereeResult.OUTCOME_RETURNED,
                           landing_valid=True, landing_error=0.25)   # no target_valid
    feed_result(core, 0.0, result)
    assert by_key(core.take(0.0))[('verdict', 0)].text == 'ball 5: returned'


def test_a_prediction_whose_positions_are_not_3n_values_is_refused():
    pred = PredictedTrajectory(trajectory_id=1, positions=[1.0, 2.0, 3.0, 4.0])
    with pytest.raises(ValueError, match='positions must hold 3 N values'):
        feed_prediction(fresh(), 0.0, pred)
