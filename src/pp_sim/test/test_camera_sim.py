"""The simulated camera's truth: batches in, each frame's exposure path read from the few
samples around its exposure (pp_sim.camera_sim.TruthBuffer), frames rendered as from
the same truth one sample at a time."""

import numpy as np
import pytest

from pp_common.config import config_path
from pp_sim.camera_sim import SimCamera, TruthBuffer
from pp_sim.render import RenderConfig
from pp_sim.truth_batch import TruthBatch
from pp_vision.detector_config import DetectorConfig
from pp_vision.rig import load_rig

T0 = 2.0                                        # first sample of ball 0 [s]
P0, V = np.array([1.2, 0.1, 0.25]), np.array([-6.0, 0.0, 0.5])   # in front of cam_left


def flight(n0=120, gap=0.05, n1=80):
    """Two straight flights at 1 kHz with a gap between: (t, traj_id, p, v) arrays."""
    t = np.concatenate([T0 + 0.001 * np.arange(n0),
                        T0 + 0.001 * (n0 - 1) + gap + 0.001 * np.arange(n1)])
    ids = np.repeat([0, 1], [n0, n1])
    tau = np.where(ids == 0, t - T0, t - t[n0])
    p = P0 + V * tau[:, None]
    v = np.tile(V, (len(t), 1))
    return t, ids, p, v


def batches(size, n0=120, gap=0.05, n1=80):
    t, ids, p, v = flight(n0, gap, n1)
    return [TruthBatch(t[k:k + size], ids[k:k + size], p[k:k + size], v[k:k + size])
            for k in range(0, len(t), size)]


def reference_path(ts, ids, ps, t0, t1, n=5):
    """The exposure path as read from the whole history (every sample held as a list)."""
    ts = np.asarray(ts)
    if not len(ts) or ts[-1] < t1 or ts[0] > t0:
        return None
    i0 = int(np.searchsorted(ts, t0, side='right')) - 1
    i1 = int(np.searchsorted(ts, t1, side='left'))
    if i1 >= len(ts) or ts[i1] - ts[i0] > 0.01 or ids[i0] != ids[i1]:
        return None
    pp = np.asarray(ps[i0:i1 + 1])
    taus = np.linspace(t0, t1, n)
    return np.stack([np.interp(taus, ts[i0:i1 + 1], pp[:, k]) for k in range(3)], axis=1)


@pytest.fixture(scope='module')
def cam_model():
    return load_rig(str(config_path('rigs/paper000.yaml'))).cameras['cam_left']


def camera(cam_model):
    return SimCamera(cam_model, RenderConfig(scale=0.25), DetectorConfig().scaled(0.25),
                     seed=4)


@pytest.mark.parametrize('capacity,size', [(4, 1), (4, 7), (1024, 10), (16, 33)])
def test_the_window_is_the_history_s_exposure_path_read_from_a_view(capacity, size):
    buf = TruthBuffer(capacity)
    t, ids, p, _ = flight()
    for b in batches(size):
        buf.append(b)
    rng = np.random.default_rng(0)
    starts = np.concatenate([rng.uniform(t[0] - 0.01, t[-1] + 0.01, 400),
                             t[::17], t[::13] - 0.0005])   # on and between the samples
    covered = 0
    for t0 in starts:
        t1 = t0 + 0.002
        ref = reference_path(t, ids, p, t0, t1)
        window = buf.window(t0, t1)
        if ref is None:
            assert window is None, (t0, t1)
            continue
        tt, ps = window
        assert not tt.flags.owndata and not ps.flags.owndata    # views, no copy
        assert len(tt) <= 4                                      # 2 ms at 1 kHz: 3-4 samples
        taus = np.linspace(t0, t1, 5)
        path = np.stack([np.interp(taus, tt, ps[:, k]) for k in range(3)], axis=1)
        np.testing.assert_array_equal(path, ref)
        covered += 1
    assert covered > 250


def test_old_samples_are_dropped_from_the_front():
    buf = TruthBuffer(8)
    for b in batches(5):
        buf.append(b)
    n = len(buf)
    buf.drop_before(T0 + 0.1005)
    assert buf.first == pytest.approx(T0 + 0.101) and len(buf) == n - 101
    assert buf.window(T0 + 0.05, T0 + 0.052) is None          # no longer held
    assert buf.window(T0 + 0.105, T0 + 0.107) is not None


def test_a_batch_back_in_time_is_refused_and_nothing_kept(cam_model):
    cam = camera(cam_model)
    first, second = batches(10)[:2]
    cam.add_truth_batch(second, wall=0.0)
    n = len(cam.truth)
    with pytest.raises(ValueError, match='truth time went back'):
        cam.add_truth_batch(first, wall=0.0)
    assert len(cam.truth) == n and cam.truth.last == second.t[-1]


def render_all(cam, feeds, end):
    """Frames of `cam`: empty ones up to the flight, each feed then the frames it makes,
    then world time to `end` once the truth has gone quiet."""
    cam.skip_to(T0 - 0.5)
    frames = cam.advance(T0 - 0.01, wall=0.0)
    for b in feeds:
        cam.add_truth_batch(b, wall=0.0)
        frames += cam.advance(float(b.t[-1]), wall=0.0)
    while True:
        more = cam.advance(end, wall=10.0)
        if not more:
            return frames
        frames += more


@pytest.mark.parametrize('size', [3, 10])
def test_frames_from_batches_are_the_frames_from_single_samples(cam_model, size):
    """The camera fed one sample at a time (one callback each) and fed in batches renders
    the same frames, pixel for pixel, and detects the same."""
    end = T0 + 0.4
    one = render_all(camera(cam_model), batches(1), end)
    many = render_all(camera(cam_model), batches(size), end)
    assert [f.index for f in many] == [f.index for f in one]
    assert sum(f.truth.visible for f in one) > 20           # both balls in view
    assert sum(bool(f.detection.found) for f in one) > 20
    for a, b in zip(one, many):
        assert a.stamp == b.stamp and a.truth.visible == b.truth.visible
        np.testing.assert_array_equal(a.truth.image, b.truth.image)
        da, db = a.detection, b.detection
        assert (da.found, da.u, da.v, da.radius) == (db.found, db.u, db.v, db.radius)
