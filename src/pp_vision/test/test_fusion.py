"""Tests of the fusion core: frame grouping, velocity fit, trajectory ids, the whole chain."""

from pathlib import Path

import numpy as np
import pytest

from pp_vision.fusion import (
    FrameGrouper, FusionCore, TrajectorySegmenter, VelocityEstimator)
from pp_vision.triangulation import TriangulationConfig

RIGS = Path(__file__).resolve().parents[3] / 'config' / 'rigs'
G = np.array([0.0, 0.0, -9.81])
PERIOD = 1.0 / 169.0


@pytest.fixture(scope='module')
def rig():
    from pp_vision.rig import load_rig
    return load_rig(RIGS / 'paper000.yaml')


def parabola(t, p0=(2.6, 0.2, 0.3), v0=(-5.0, -0.3, 0.8)):
    """Drag-free flight: position and velocity at times ``t`` (N,)."""
    t = np.asarray(t, dtype=float)[:, None]
    p = np.asarray(p0) + np.asarray(v0) * t + 0.5 * G * t * t
    return p, np.asarray(v0) + G * t


def stamps_of(groups):
    return [round(g.stamp, 9) for g in groups]


# ---------------------------------------------------------------------- grouping
def test_grouper_emits_complete_groups():
    gr = FrameGrouper(['a', 'b', 'c'], tolerance=0.001)
    assert gr.add('a', 1.0, 'a0') == []
    assert gr.add('b', 1.0002, 'b0') == []
    out = gr.add('c', 0.9998, 'c0')
    assert len(out) == 1
    assert out[0].observations == {'a': 'a0', 'b': 'b0', 'c': 'c0'}
    assert out[0].stamp == pytest.approx(1.0)
    assert gr.pending == 0


def test_grouper_tolerates_a_missing_camera():
    gr = FrameGrouper(['a', 'b', 'c'], tolerance=0.002)
    assert gr.add('a', 0.0, 1) == []
    assert gr.add('b', 0.0, 2) == []
    # c skipped the frame at 0.0; its next frame shows the first group is all there will be.
    out = gr.add('c', 0.006, 3)
    assert [sorted(g.observations) for g in out] == [['a', 'b']]
    assert gr.add('a', 0.006, 4) == []
    out = gr.add('b', 0.006, 5)
    assert [sorted(g.observations) for g in out] == [['a', 'b', 'c']]


def test_grouper_out_of_order_arrival():
    rng = np.random.default_rng(0)
    names = ['a', 'b', 'c']
    gr = FrameGrouper(names, tolerance=0.002, max_delay=1.0)
    frames = {n: [(k * PERIOD + rng.uniform(-3e-4, 3e-4), (n, k)) for k in range(30)
                  if not (n == 'b' and k % 7 == 3)] for n in names}
    # Interleave the cameras at random, each camera in its own order (b lags behind).
    queues = {n: list(f) for n, f in frames.items()}
    emitted = []
    while any(queues.values()):
        weights = np.array([len(queues[n]) * (0.3 if n == 'a' else 1.0) for n in names])
        n = names[rng.choice(3, p=weights / weights.sum())]
        stamp, det = queues[n].pop(0)
        emitted += gr.add(n, stamp, det)
    emitted += gr.flush()
    assert len(emitted) == 30
    assert stamps_of(emitted) == sorted(stamps_of(emitted))
    for k, g in enumerate(emitted):
        expected = {n for n in names if not (n == 'b' and k % 7 == 3)}
        assert set(g.observations) == expected
        assert all(det == (n, k) for n, det in g.observations.items())
    assert gr.dropped == 0


def test_grouper_stalled_camera_and_late_detection():
    gr = FrameGrouper(['a', 'b'], tolerance=0.002, max_delay=0.02)
    out = []
    for k in range(6):
        out += gr.add('a', k * 0.006, k)
    # b never reported: groups older than max_delay are let go, in order.
    assert [g.stamp for g in out] == pytest.approx([0.0, 0.006])
    assert all(set(g.observations) == {'a'} for g in out)
    # b's frame for an instant already emitted is dropped and counted.
    assert gr.add('b', 0.0001, 'late') == []
    assert gr.dropped == 1
    rest = gr.flush()
    assert [g.stamp for g in rest] == pytest.approx([0.012, 0.018, 0.024, 0.030])
    assert gr.pending == 0


def test_grouper_bad_input():
    gr = FrameGrouper(['a', 'b'], tolerance=0.002)
    with pytest.raises(ValueError, match='camera'):
        gr.add('z', 0.0, None)
    with pytest.raises(ValueError, match='stamp'):
        gr.add('a', float('nan'), None)
    gr.add('a', 1.0, None)
    with pytest.raises(ValueError, match='stamp'):
        gr.add('a', 1.0, None)
    with pytest.raises(ValueError, match='tolerance'):
        FrameGrouper(['a'], tolerance=-0.001)
    with pytest.raises(ValueError, match='camera_names'):
        FrameGrouper(['a', 'a'], tolerance=0.001)


# ---------------------------------------------------------------------- velocity
def test_velocity_of_a_parabola():
    t = 0.3 + np.arange(25) * PERIOD
    p, v = parabola(t - 0.3)
    est = VelocityEstimator(window=7, order=2)
    for k in range(len(t)):
        out = est.update(t[k], p[k])
        if k < 3:
            assert out is None
        else:
            np.testing.assert_allclose(out, v[k], atol=1e-9)
    assert est.restarts == 0
    assert est.n_points == 7
    est.reset()
    assert est.n_points == 0 and est.update(t[0], p[0]) is None


def test_velocity_of_a_noisy_parabola():
    rng = np.random.default_rng(1)
    t = np.arange(40) * PERIOD
    p, v = parabola(t)
    est = VelocityEstimator(window=15)
    out = [est.update(t[k], p[k] + rng.normal(0, 0.001, 3)) for k in range(len(t))]
    errs = [o - v[k] for k, o in enumerate(out) if k >= 14]
    assert est.restarts == 0
    # 1 mm noise, 15 points over 83 ms: end-point velocity within ~0.2 m/s.
    assert np.sqrt(np.mean(np.square(errs))) < 0.2


def bouncing(t, t_b=0.08, restitution=0.9):
    """Ball falling onto the table (centre at z = 0.02 at t_b), then rising again."""
    v_in = np.array([3.0, 0.2, -2.0])
    p_b = np.array([0.5, 0.0, 0.02])
    pos, vel = [], []
    for tk in t:
        if tk < t_b:
            v0 = v_in - G * t_b               # velocity at t = 0
            p0 = p_b - v0 * t_b - 0.5 * G * t_b ** 2
            pk, vk = p0 + v0 * tk + 0.5 * G * tk ** 2, v0 + G * tk
        else:
            v_out = np.array([2.7, 0.18, 2.0 * restitution])
            dt = tk - t_b
            pk, vk = p_b + v_out * dt + 0.5 * G * dt ** 2, v_out + G * dt
        pos.append(pk)
        vel.append(vk)
    return np.array(pos), np.array(vel)


@pytest.mark.parametrize('phase', np.linspace(0.0, 1.0, 7, endpoint=False))
def test_velocity_restarts_at_a_bounce(phase):
    t_b = 0.08
    t = (phase + np.arange(30)) * PERIOD
    p, v = bouncing(t, t_b)
    est = VelocityEstimator()
    first_after = int(np.argmax(t >= t_b))
    for k in range(len(t)):
        out = est.update(t[k], p[k])
        if k >= first_after and k < first_after + 3:
            assert out is None, k         # restarted from the first point after the bounce
        elif out is not None:
            # Never straddles: every estimate is exact for its own flight.
            np.testing.assert_allclose(out, v[k], atol=1e-8)
    assert est.restarts == 1
    assert out[2] > 0.0


@pytest.mark.parametrize('offset, inexact', [(0.3, 0), (0.9, 1)])
def test_velocity_restarts_at_a_stroke(offset, inexact):
    t = np.arange(30) * PERIOD
    t_h = (14.0 + offset) * PERIOD
    p_h = np.array([0.4, 0.1, 0.25])
    v_in, v_out = np.array([-5.0, 0.1, -0.5]), np.array([7.0, -0.4, 1.5])
    est = VelocityEstimator()
    wrong = 0
    for tk in t:
        v0 = v_in if tk < t_h else v_out
        pk = p_h + v0 * (tk - t_h) + 0.5 * G * (tk - t_h) ** 2
        out = est.update(tk, pk)
        if out is not None:
            wrong += not np.allclose(out, v0 + G * (tk - t_h), rtol=0.0, atol=1e-8)
    assert est.restarts == 1
    # A stroke 1 ms before a frame moves that point by < 1.5 cm: only that estimate mixes.
    assert wrong == inexact


def test_no_bounce_restarts_for_a_ball_lying_on_the_table():
    rng = np.random.default_rng(8)
    est = VelocityEstimator()
    for k in range(60):
        out = est.update(k * PERIOD, [1.0, 0.0, 0.02] + rng.normal(0, 0.001, 3))
    assert est.restarts == 0 and np.linalg.norm(out) < 0.5


def test_velocity_estimator_bad_input():
    with pytest.raises(ValueError, match='window'):
        VelocityEstimator(window=3, order=2)
    with pytest.raises(ValueError, match='order'):
        VelocityEstimator(order=0)
    est = VelocityEstimator()
    est.update(0.0, [0, 0, 0.3])
    with pytest.raises(ValueError, match='t'):
        est.update(0.0, [0, 0, 0.3])
    with pytest.raises(ValueError, match='p'):
        est.update(0.01, [0, np.inf, 0.3])


# ---------------------------------------------------------------------- segmentation
def test_segmenter_new_id_after_a_gap_or_a_jump():
    seg = TrajectorySegmenter(gap=0.15, jump=0.5)
    t = np.arange(20) * PERIOD
    p, _ = parabola(t)
    ids = [seg.update(tk, pk) for tk, pk in zip(t, p)]
    assert ids == [0] * 20
    t2 = t[-1] + 0.2 + t                      # 0.2 s without points
    p2, _ = parabola(t2 - t2[0])
    assert [seg.update(tk, pk) for tk, pk in zip(t2[:5], p2[:5])] == [1] * 5
    # A point 1 m away from where the ball should be: another ball.
    assert seg.update(t2[5], p2[5] + [0.0, 1.0, 0.0]) == 2


def test_segmenter_return_and_opponent_stroke():
    rng = np.random.default_rng(2)
    seg = TrajectorySegmenter()
    t = np.arange(0, 1.2, PERIOD)
    # In: 2.7 -> 0.3 m at -6 m/s; robot's stroke at 0.4 s; out at +6 m/s to 2.7 m (0.8 s);
    # opponent's stroke at 0.8 s: in again.
    x = np.where(t < 0.4, 2.7 - 6.0 * t,
                 np.where(t < 0.8, 0.3 + 6.0 * (t - 0.4), 2.7 - 6.0 * (t - 0.8)))
    p = np.stack([x, 0.1 * np.ones_like(t), 0.2 * np.ones_like(t)], axis=1)
    p += rng.normal(0, 0.002, p.shape)
    ids = np.array([seg.update(tk, pk) for tk, pk in zip(t, p)])
    assert np.all(ids[t < 0.8] == 0)            # the robot's return keeps the id
    assert np.all(ids[t > 0.8 + 3 * PERIOD] == 1)
    assert np.all(np.diff(ids) >= 0)


# ---------------------------------------------------------------------- fusion core
def feed(core, rig, t, p, rng, skip=()):
    """Send every camera's detection per frame, cameras interleaved out of order."""
    msgs = []
    for k, (tk, pk) in enumerate(zip(t, p)):
        for name, cam in rig.cameras.items():
            if (name, k) in skip:
                continue
            seen = cam.in_view(pk[None])[0]
            uv = cam.project(pk[None])[0]
            msgs.append((tk + rng.uniform(0.0, 0.004), name, tk, bool(seen), *uv))
    msgs.sort()                                 # arrival time: per camera in stamp order
    out = []
    for _, name, stamp, found, u, v in msgs:
        out += core.add(name, stamp, found, u, v)
    return out + core.flush()


def test_fusion_core_end_to_end(rig):
    rng = np.random.default_rng(3)
    core = FusionCore(rig)
    t = 10.0 + np.arange(48) * PERIOD
    p, v = parabola(t - 10.0)
    # cam_left misses a far frame (one camera left: no point), cam_aux a near one.
    skip = {('cam_left', 5), ('cam_aux', 46)}
    states = feed(core, rig, t, p, rng, skip)
    assert len(states) == len(t) - 1
    assert [s.stamp for s in states] == pytest.approx(list(np.delete(t, 5)))
    for k, s in zip(np.delete(np.arange(len(t)), 5), states):
        assert s.trajectory_id == 0
        assert np.linalg.norm(s.position - p[k]) < 1e-6
        assert s.covariance.shape == (3, 3)
        assert s.reprojection_error < 1e-6
        if s.velocity is not None:
            np.testing.assert_allclose(s.velocity, v[k], atol=1e-5)
    assert sum(s.velocity is None for s in states) == 3
    assert states[-2].cameras == ('cam_right', 'cam_left')
    assert states[-1].cameras == ('cam_right', 'cam_left', 'cam_aux')
    assert core.stats['fused'] == len(t) - 1 and core.stats['groups'] == len(t)


def test_fusion_core_uses_paper000_rule(rig):
    rng = np.random.default_rng(4)
    core = FusionCore(rig, TriangulationConfig(method='paper000'), tolerance=0.001)
    t = np.arange(48) * PERIOD
    p, _ = parabola(t)
    states = feed(core, rig, t, p, rng)
    for s, pk in zip(states, p):
        assert s.cameras == (('cam_right', 'cam_left') if pk[0] >= 0.7 else
                             ('cam_left', 'cam_aux'))


@pytest.mark.parametrize('args, field', [
    (('cam_top', 0.0, True, 1.0, 2.0), 'camera'),
    (('cam_left', float('inf'), True, 1.0, 2.0), 'stamp'),
    (('cam_left', 0.0, 'yes', 1.0, 2.0), 'found'),
])
def test_fusion_core_bad_input(rig, args, field):
    core = FusionCore(rig)
    with pytest.raises(ValueError, match=f'^{field}'):
        core.add(*args)


def test_fusion_core_not_found_is_fine(rig):
    core = FusionCore(rig)
    out = []
    for k in range(5):
        for name in rig.names:
            out += core.add(name, k * PERIOD, False)
    assert out == [] and core.stats['groups'] == 5 and core.stats['fused'] == 0
