"""The arithmetic of the fault cases (pp_bench.faults.measure): when a respawned detector
counts as back to tracking, from its frames and the true ball."""

from types import SimpleNamespace

import numpy as np

from pp_bench.faults.measure import back_to_tracking, ball_in_view, error_mm
from pp_common.config import config_path
from pp_common.stamps import to_time
from pp_vision.rig import load_rig

CAM = load_rig(str(config_path('rigs/paper000.yaml')))['cam_aux']


def msg(stamp, position=None, found=None):
    m = SimpleNamespace(header=SimpleNamespace(stamp=to_time(stamp)))
    if position is not None:
        m.position = SimpleNamespace(x=position[0], y=position[1], z=position[2])
    if found is not None:
        m.found = found
    return m


def in_and_out():
    """A point the camera sees and one behind it."""
    inside = np.array([0.5, 0.0, 0.3])          # cam_aux looks down at the robot side
    outside = CAM.center - 2.0 * (inside - CAM.center)
    assert CAM.in_view(inside[None])[0] and not CAM.in_view(outside[None])[0]
    return inside, outside


def test_the_ball_in_view_at_each_frame_from_the_truth():
    inside, outside = in_and_out()
    truth = [(0.0, msg(1.000, outside)), (0.0, msg(1.001, inside))]
    assert ball_in_view(CAM, truth, [1.0, 1.0012, 1.5]) == [False, True, None]
    assert ball_in_view(CAM, [], [1.0]) == [None]


def test_the_error_of_fused_states_against_the_nearest_truth():
    truth = [(0.0, msg(1.002, [1.0, 0.0, 0.3])), (0.0, msg(1.000, [0.0, 0.0, 0.3]))]
    states = [(0.0, msg(1.0005, [0.003, 0.004, 0.3])),    # 5 mm off the 1.000 sample
              (0.0, msg(1.0018, [1.0, 0.0, 0.301])),      # 1 mm off the 1.002 sample
              (0.0, msg(1.5, [9.0, 9.0, 9.0]))]           # no truth within 2 ms
    assert error_mm(states, truth) == 3.0
    assert error_mm(states[2:], truth) is None and error_mm(states, []) is None
    # a single truth sample
    assert error_mm(states[:1], truth[1:]) == 5.0


def test_back_at_its_first_frame_when_it_finds_the_ball_once_in_view():
    inside, outside = in_and_out()
    truth = [(0.0, msg(1.000, outside)), (0.0, msg(1.010, outside)),
             (0.0, msg(1.020, inside)), (0.0, msg(1.030, inside))]
    stream = [(5.0, msg(1.000, found=False)), (5.1, msg(1.010, found=False)),
              (5.2, msg(1.020, found=True)), (5.3, msg(1.030, found=True))]
    assert back_to_tracking(stream, CAM, truth) == {'first_in_view': 5.2, 'tracking': 5.0}
    # it missed the ball in view at first: back only at its first found frame
    stream[2] = (5.2, msg(1.020, found=False))
    assert back_to_tracking(stream, CAM, truth) == {'first_in_view': 5.2, 'tracking': 5.3}
    # never in view: its first found frame, if any
    far = [(0.0, msg(s, outside)) for s in (1.0, 1.01, 1.02, 1.03)]
    assert back_to_tracking(stream, CAM, far) == {'first_in_view': None, 'tracking': 5.3}
