"""A node's diagnostics content (pp_common.diagnostics) and the tree's transforms
(pp_common.tf_msgs), without a graph."""

import math

import pytest

from pp_common.diagnostics import Diagnostics, ERROR, OK, Report, WARN
from pp_common.tf_msgs import pose_transform, tf_message, Transform, transform_from_msg
from builtin_interfaces.msg import Time


def test_rates_latency_and_faults_over_each_period():
    d = Diagnostics('/fusion')
    first = d.status(10.0, Report(counts={'states': 100}, timing={'fit': (0.5, 100)}))
    assert first.level == OK and first.message == 'ok' and first.name == '/fusion'
    assert first.value('states') == '100' and first.value('states_rate_hz') is None
    assert first.value('fit_latency_ms') == '5'          # over the run so far
    second = d.status(12.0, Report(counts={'states': 400}, timing={'fit': (0.8, 400)},
                                   faults={'late': 0}))
    assert second.value('states_rate_hz') == '150.00'
    assert second.value('fit_latency_ms') == '1'          # 0.3 s over 300 fits
    assert second.value('faults') == '0' and second.level == OK
    third = d.status(13.0, Report(counts={'states': 400}, timing={'fit': (0.8, 400)},
                                  faults={'late': 2, 'numeric': 0}))
    assert third.level == WARN and 'late' in third.message and '2 bad' in third.message
    assert third.value('faults.late') == '2' and third.value('faults.numeric') is None
    assert third.value('fit_latency_ms') == 'nan'          # no fit in the period
    quiet = d.status(14.0, Report(counts={'states': 401}, faults={'late': 2}))
    assert quiet.level == OK                               # no new fault: OK again


def test_the_node_warning_and_error_come_first():
    d = Diagnostics('/detector')
    assert d.status(1.0, Report(warning='no frame')).level == WARN
    s = d.status(2.0, Report(warning='no frame', error='camera gone', faults={'x': 1}))
    assert (s.level, s.message) == (ERROR, 'camera gone')
    v = Diagnostics('/planner').status(0.0, Report(values={'on': True, 'k': 0.5,
                                                           'racket': 'k_e 0.9'}))
    assert (v.value('on'), v.value('k'), v.value('racket')) == ('true', '0.5', 'k_e 0.9')


def test_transforms_are_checked_and_round_trip_through_messages():
    t = pose_transform('table', 'robot_base', [-0.3, 0.0, 0.1, 0.0, 0.0, 0.0, 2.0])
    assert t.rotation_xyzw == (0.0, 0.0, 0.0, 1.0)          # normalised
    msg = tf_message([t], Time(sec=3, nanosec=5))
    [ts] = msg.transforms
    assert (ts.header.frame_id, ts.child_frame_id, ts.header.stamp.sec) == \
        ('table', 'robot_base', 3)
    assert transform_from_msg(ts) == t
    for bad, what in ((dict(parent=''), 'parent'), (dict(child='/x'), 'child'),
                      (dict(child='table'), 'own parent'),
                      (dict(translation=(0.0, math.nan, 0.0)), 'translation'),
                      (dict(rotation_xyzw=(0.0, 0.0, 0.0, 0.0)), 'rotation_xyzw')):
        args = dict(parent='table', child='cam', translation=(0.0, 0.0, 0.0),
                    rotation_xyzw=(0.0, 0.0, 0.0, 1.0))
        args.update(bad)
        with pytest.raises(ValueError, match=what):
            Transform(**args)
    with pytest.raises(ValueError, match='7 numbers'):
        pose_transform('table', 'b', [0.0] * 6)
