"""Bad input into the fusion core: each kind counted, none stops a camera or
poisons the state; good input after it is fused again."""

from pathlib import Path

import numpy as np
import pytest

from pp_common.faults import BadInput
from pp_physics.envelope import Envelope
from pp_vision.fusion import FusionCore
from pp_vision.grouping import FrameGrouper
from pp_vision.rig import load_rig

RIG = Path(__file__).resolve().parents[3] / 'config' / 'rigs' / 'paper000.yaml'
PERIOD = 1.0 / 169.0
FAR_FUTURE = float(2 ** 31 - 1)


@pytest.fixture(scope='module')
def rig():
    return load_rig(RIG)


def parabola(t):
    """A ball every camera of the rig sees (near the robot's end)."""
    t = np.asarray(t, dtype=float)[:, None]
    return np.array([1.0, 0.1, 0.3]) + np.array([-3.0, -0.3, 0.8]) * t \
        + 0.5 * np.array([0.0, 0.0, -9.81]) * t * t


def frame(core, rig, stamp, p, skip=(), change=None):
    """Every camera's detection of the ball at ``p`` at ``stamp``; ``change(name, args)``
    may replace one camera's arguments."""
    out = []
    for name, cam in rig.cameras.items():
        if name in skip:
            continue
        args = [name, stamp, bool(cam.in_view(p[None])[0]), *cam.project(p[None])[0]]
        if change is not None:
            args = change(name, args)
        try:
            out += core.add(*args)
        except BadInput:
            pass
    return out


def flight(core, rig, t0, n, **kw):
    t = t0 + np.arange(n) * PERIOD
    p = parabola(t - t0)
    states = []
    for tk, pk in zip(t, p):
        states += frame(core, rig, tk, pk, **kw)
    return t, p, states


def check(states, t, p):
    got = {round(s.stamp, 9): s for s in states}
    for tk, pk in zip(t, p):
        s = got[round(tk, 9)]
        assert np.linalg.norm(s.position - pk) < 1e-6


def test_good_input_counts_nothing(rig):
    core = FusionCore(rig)
    t, p, states = flight(core, rig, 10.0, 40)
    check(states, t, p)
    assert core.faults.total == 0, core.faults.counts


@pytest.mark.parametrize('stamp, kind', [(FAR_FUTURE, 'off_clock'), (0.0, 'out_of_order'),
                                         (10.0 + 25 * PERIOD, 'out_of_order')])
def test_one_bad_stamp_from_one_camera_costs_at_most_two_frames(rig, stamp, kind):
    core = FusionCore(rig)
    t, p, before = flight(core, rig, 10.0, 20)
    k = {'n': 0}

    def bad(name, args):
        if name == 'cam_left' and k['n'] == 0:
            k['n'] += 1
            return [name, stamp] + args[2:]
        return args
    t2, p2, after = flight(core, rig, t[-1] + PERIOD, 40, change=bad)
    assert core.faults.counts[kind] == 1
    check(after, t2, p2)                        # every instant fused (>= 2 cameras)
    assert len(after) == 40
    assert {s.trajectory_id for s in before + after} == {0}


def test_a_camera_whose_clock_stepped_back_restarts_after_one_frame(rig):
    gr = FrameGrouper(['a', 'b'], tolerance=0.001, max_delay=0.1)
    for k in range(5):
        gr.add('a', 1.0 + k * 0.01, k)
        gr.add('b', 1.0 + k * 0.01, k)
    with pytest.raises(BadInput, match='not after its previous'):
        gr.add('a', 0.5, 'x')
    gr.add('a', 0.51, 'y')                       # runs on from 0.5: a's stream restarts
    assert gr.faults.counts['out_of_order'] == 1 and gr.faults.counts['stream_restart'] == 1
    assert gr.faults.counts['late'] == 1        # 0.51 is before the fused instants


def test_a_replay_from_its_start_resets_the_clock_and_fuses_again(rig):
    core = FusionCore(rig)
    t, p, first = flight(core, rig, 10.0, 30)
    t2, p2, second = flight(core, rig, 10.0, 30)      # the same stamps again
    assert core.faults.counts['clock_reset'] == 1
    assert len(second) >= 25
    check(second[1:], t2[-len(second) + 1:-1], p2[-len(second) + 1:-1])
    assert second[-1].trajectory_id == first[-1].trajectory_id + 1


def test_two_camera_rig_ignores_a_far_future_stamp():
    gr = FrameGrouper(['a', 'b'], tolerance=0.001, max_delay=0.1)
    out = []
    for k in range(10):
        out += gr.add('a', FAR_FUTURE if k == 4 else 1.0 + k * 0.01, k)
        out += gr.add('b', 1.0 + k * 0.01, k)
    assert len(out) == 10 and gr.faults.counts['off_clock'] == 1
    assert [sorted(g.observations) for g in out].count(['a', 'b']) == 9


def test_unknown_camera_and_non_finite_stamp_are_refused_and_counted(rig):
    core = FusionCore(rig)
    with pytest.raises(BadInput, match='^camera') as exc:
        core.add('cam_top', 1.0, False)
    assert exc.value.kind == 'unknown_camera'
    for stamp in (float('nan'), float('inf')):
        with pytest.raises(BadInput, match='^stamp'):
            core.add('cam_left', stamp, False)
    assert core.faults.counts['unknown_camera'] == 1 and core.faults.counts['non_finite'] == 2
    t, p, states = flight(core, rig, 10.0, 20)
    check(states, t, p)


@pytest.mark.parametrize('u, kind', [(float('nan'), 'non_finite'), (1e300, 'out_of_image'),
                                     (-500.0, 'out_of_image')])
def test_bad_pixels_are_taken_as_not_found(rig, u, kind):
    core = FusionCore(rig)

    def bad(name, args):
        return args[:3] + [u, args[4]] if name == 'cam_aux' else args
    t, p, states = flight(core, rig, 10.0, 20, change=bad)
    check(states, t, p)               # fused from the two others, not waiting
    assert all(set(s.cameras) == {'cam_left', 'cam_right'} for s in states)
    assert core.faults.counts[kind] == 20 and core.faults.counts['numeric'] == 0


def test_late_detection_is_counted(rig):
    core = FusionCore(rig, max_delay=0.02)
    t, p, states = flight(core, rig, 10.0, 10, skip=('cam_aux',))
    cam = rig.cameras['cam_aux']
    assert core.add('cam_aux', t[0], True, *cam.project(p[:1])[0]) == []
    assert core.faults.counts['late'] == 1 and core.stats['late'] == 1


def test_points_outside_the_envelope_are_not_published(rig):
    core = FusionCore(rig, envelope=Envelope(z_max=0.3))
    t, p, states = flight(core, rig, 10.0, 40)
    assert states and all(s.position[2] <= 0.3 for s in states)
    assert core.faults.counts['out_of_envelope'] == int(np.sum(p[:, 2] > 0.3)) > 0


def test_velocity_above_the_speed_limit_is_left_out(rig):
    core = FusionCore(rig, envelope=Envelope(max_speed=2.5))    # the ball flies at ~3 m/s
    t, p, states = flight(core, rig, 10.0, 20)
    assert len(states) == 20 and all(s.velocity is None for s in states)
    assert core.faults.counts['too_fast'] == 20 - 3


def test_grouper_parameters_are_checked():
    with pytest.raises(ValueError, match='max_jump'):
        FrameGrouper(['a'], tolerance=0.001, max_delay=1.0, max_jump=1.0)


def test_random_detections_never_raise_more_than_bad_input_and_fusion_resumes(rig):
    rng = np.random.default_rng(13)
    core = FusionCore(rig)
    names = list(rig.names) + ['cam_top']
    extremes = [0.0, -1.0, 1e300, -1e300, float('nan'), float('inf'), FAR_FUTURE, 1e-9]
    for k in range(3000):
        stamp = rng.choice(extremes) if rng.random() < 0.3 else 10.0 + rng.normal(0, 3.0)
        u, v = rng.choice(extremes + [300.0, 600.0], size=2)
        try:
            core.add(names[rng.integers(len(names))], float(stamp), bool(rng.random() < 0.7),
                     float(u), float(v))
        except BadInput:
            pass
    assert core.grouper.pending <= 2000
    t, p, states = flight(core, rig, 1000.0, 40)
    check(states[1:], t[1:], p[1:])
