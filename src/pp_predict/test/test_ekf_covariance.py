"""physics/ekf with each observation's own position covariance (predict_with_covariance)."""

import math

import numpy as np
import pytest

from pp_physics.params import BallParams, TableParams
from pp_physics.simulate import simulate
from pp_predict import physics
from pp_predict.filters import EkfConfig
from pp_predict.measurement import covariance_problem, floor_covariance
from pp_predict.physics.ekf import observation_covariances

FPS = 169.0


@pytest.fixture(scope='module')
def flight():
    """A noisy serve (1 mm): times, positions, true velocities of its first 40 frames."""
    ball = BallParams()
    traj = simulate((3.0, 0.15, 0.30), (-6.5, -0.25, 1.4), (0.0, -60.0, 0.0), ball,
                    TableParams(restitution=0.93), t_max=1.2, dt=0.0005)
    t = 0.002 + np.arange(40) / FPS
    states = [traj.state_at(float(x), ball) for x in t]
    p = np.array([s[0] for s in states])
    v = np.array([s[1] for s in states])
    p = p + np.random.default_rng(3).normal(0.0, 0.001, p.shape)
    return t, p, v


def iso(k, sd):
    """(k, 3, 3) blocks sd^2 I."""
    return np.repeat((sd * sd * np.eye(3))[None], k, axis=0)


def ekf(**filter_options):
    return physics.make_ekf(filter=EkfConfig(**filter_options))


def same(a, b):
    assert np.array_equal(a.points, b.points)
    assert a.strike.t == b.strike.t and np.array_equal(a.strike.point, b.strike.point)
    assert np.array_equal(a.strike_covariance, b.strike_covariance)


def plane_sd(pred):
    """RMS [m] of the strike covariance in the plane (y, z)."""
    c = pred.strike_covariance
    return math.sqrt(c[1, 1] + c[2, 2])


# ------------------------------------------------------------ unknown = the default noise


def test_unknown_covariances_give_exactly_the_plain_prediction(flight):
    t, p, _ = flight
    k = 20
    plain = physics.make_ekf().predict(t[:k], p[:k])
    assert plain.strike is not None
    for cov in (None, np.full((k, 3, 3), np.nan), [None] * k):
        same(physics.make_ekf().predict_with_covariance(t[:k], p[:k], cov), plain)
    # a mix: the unknown blocks are the default (the first two start the filter)
    mixed = [None] * k
    mixed[5] = 4e-6 * np.eye(3)
    a = physics.make_ekf().predict_with_covariance(t[:k], p[:k], mixed)
    assert not np.array_equal(a.strike.point, plain.strike.point)


def test_every_other_predictor_ignores_covariances(flight):
    t, p, _ = flight
    for name in ('physics/paper000', 'physics/paper003'):
        a = physics.PHYSICS_PREDICTORS[name]().predict(t[:15], p[:15])
        b = physics.PHYSICS_PREDICTORS[name]().predict_with_covariance(
            t[:15], p[:15], iso(15, 0.05))
        assert np.array_equal(a.strike.point, b.strike.point)


# ------------------------------------------------------------ (a) given = default


def test_covariances_equal_to_an_isotropic_default_give_the_same_prediction(flight):
    t, p, _ = flight
    for k in (10, 30):
        plain = ekf(noise_along=0.002, noise_across=0.002).predict(t[:k], p[:k])
        given = ekf(noise_along=0.002, noise_across=0.002).predict_with_covariance(
            t[:k], p[:k], iso(k, 0.002))
        same(given, plain)


def test_covariances_like_the_anisotropic_default_give_nearly_the_same_strike(flight):
    t, p, v = flight
    c = EkfConfig()
    u = v / np.linalg.norm(v, axis=1)[:, None]
    cov = (c.noise_along ** 2 * np.einsum('ki,kj->kij', u, u)
           + c.noise_across ** 2 * (np.eye(3) - np.einsum('ki,kj->kij', u, u)))
    for k, tolerance in ((10, 0.003), (30, 0.0005)):
        plain = physics.make_ekf().predict(t[:k], p[:k])
        given = physics.make_ekf().predict_with_covariance(t[:k], p[:k], cov[:k])
        # the default takes u from the filter's velocity, these from the true one
        assert np.linalg.norm(given.strike.point - plain.strike.point) < tolerance
        assert plane_sd(given) == pytest.approx(plane_sd(plain), rel=0.05)


# ------------------------------------------------------------ (b) larger = less certain


# (at 10 observations the strike covariance is mostly the spin prior's, and the strike
# itself moves with the noise assumed: no order to test there)
@pytest.mark.parametrize('k', [20, 30])
def test_larger_covariance_gives_a_larger_strike_covariance(flight, k):
    t, p, _ = flight
    sds = []
    for scale in (1.0, 10.0, 100.0):
        pred = physics.make_ekf().predict_with_covariance(t[:k], p[:k],
                                                          scale * iso(k, 0.002))
        assert pred.strike is not None
        c = pred.strike_covariance
        assert np.all(np.linalg.eigvalsh(c) > -1e-12)
        sds.append(np.sqrt(np.diag(c)[1:]))
    assert np.all(sds[0] < sds[1]) and np.all(sds[1] < sds[2])
    # (the spin and drag priors carry part of the strike covariance, so 10x the noise
    # variance is well under 10x the strike variance: 1.37x the sd at 30 observations)
    assert np.linalg.norm(sds[1]) > 1.3 * np.linalg.norm(sds[0])


def test_larger_covariance_pulls_the_filter_less_toward_an_observation(flight):
    t, p, _ = flight
    k = 25
    jump = np.array([0.0, 0.01, 0.0])            # the last observation 10 mm to the left
    q = p[:k].copy()
    q[-1] += jump
    pulls = []
    for sd in (0.001, 0.003, 0.01):              # the last observation's noise
        cov = iso(k, 0.002)
        cov[-1] = sd * sd * np.eye(3)
        base = physics.make_ekf().filter_state(t[:k], p[:k], cov).x[0:3]
        moved = physics.make_ekf().filter_state(t[:k], q, cov).x[0:3]
        pulls.append(float((moved - base) @ jump) / float(jump @ jump))
    assert 1.0 > pulls[0] > pulls[1] > pulls[2] > 0.0
    assert pulls[2] < 0.2 * pulls[0]
    # the whole flight noisier: the filter follows the observations less (a smoother path)
    rms = []
    for sd in (0.001, 0.01):
        f = physics.make_ekf()
        resid = [np.linalg.norm(f.filter_state(t[:j], p[:j], iso(j, sd)).x[0:3] - p[j - 1])
                 for j in range(5, k)]
        rms.append(math.sqrt(np.mean(np.square(resid))))
    assert rms[1] > 1.1 * rms[0]


def test_a_too_confident_covariance_is_floored_at_min_noise(flight):
    t, p, _ = flight
    k = 20
    tiny = physics.make_ekf().predict_with_covariance(t[:k], p[:k], iso(k, 1e-7))
    floor = physics.make_ekf().predict_with_covariance(
        t[:k], p[:k], iso(k, EkfConfig().min_noise))
    assert np.allclose(tiny.strike.point, floor.strike.point, atol=1e-9)
    assert np.allclose(tiny.strike_covariance, floor.strike_covariance, rtol=1e-6)
    # a lower floor lets the tiny covariance through: another strike
    low = ekf(min_noise=1e-7).predict_with_covariance(t[:k], p[:k], iso(k, 1e-7))
    assert np.linalg.norm(low.strike.point - floor.strike.point) > 1e-5
    with pytest.raises(ValueError, match='min_noise'):
        EkfConfig(min_noise=-1.0)


def test_floor_covariance_raises_only_the_small_eigenvalues():
    rot = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]
    cov = rot @ np.diag([1e-8, 4e-6, 9e-6]) @ rot.T
    out = floor_covariance(cov, 0.0005)
    assert np.allclose(np.linalg.eigvalsh(out), [2.5e-7, 4e-6, 9e-6])
    assert np.allclose(out @ rot[:, 2], 9e-6 * rot[:, 2])         # same axes
    assert floor_covariance(cov, 1e-5) is cov                       # nothing below: as is
    assert np.allclose(floor_covariance(np.zeros((3, 3)), 0.001), 1e-6 * np.eye(3))
    # batched: each block on its own, the ones above the floor exactly as they were
    stack = np.stack([cov, 4e-6 * np.eye(3), np.zeros((3, 3))])
    out = floor_covariance(stack, 0.0005)
    assert np.allclose(out[0], floor_covariance(cov, 0.0005))
    assert np.array_equal(out[1], stack[1]) and np.allclose(out[2], 2.5e-7 * np.eye(3))


# ------------------------------------------------------------ (c) malformed covariances


def bad(kind):
    c = 4e-6 * np.eye(3)
    if kind == 'inf':
        c[1, 1] = np.inf
    elif kind == 'partly NaN':
        c[0, 2] = np.nan
    elif kind == 'asymmetric':
        c[0, 1] = 1e-6
    elif kind == 'negative':
        c[2, 2] = -1e-6
    elif kind == 'indefinite':
        c[0, 1] = c[1, 0] = 8e-6          # |c_xy| > sqrt(c_xx c_yy)
    return c


@pytest.mark.parametrize('kind,reason', [
    ('inf', 'index 4 is not finite'), ('partly NaN', 'index 4 is not finite'),
    ('asymmetric', 'index 4 is not symmetric'),
    ('negative', 'index 4 is not positive semi-definite'),
    ('indefinite', 'index 4 is not positive semi-definite')])
def test_malformed_covariances_are_refused_naming_index_and_problem(flight, kind, reason):
    t, p, _ = flight
    cov = iso(12, 0.002)
    cov[4] = bad(kind)
    with pytest.raises(ValueError, match=f'covariances: {reason}'):
        physics.make_ekf().predict_with_covariance(t[:12], p[:12], cov)
    assert covariance_problem(bad(kind)).startswith(reason.split(' is ')[1])


def test_covariances_of_the_wrong_shape_are_refused(flight):
    t, p, _ = flight
    for cov in (iso(11, 0.002), np.zeros((12, 3))):
        with pytest.raises(ValueError, match=r'covariances: need one \(3, 3\) block'):
            physics.make_ekf().predict_with_covariance(t[:12], p[:12], cov)


def test_covariance_problem_accepts_symmetric_positive_semi_definite_within_rounding():
    assert covariance_problem(1e-6 * np.outer([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])) is None
    assert covariance_problem(np.diag([4e-6, 1e-6, -1e-18])) is None       # rounding
    assert covariance_problem(np.zeros((3, 3))) is None
    assert 'not 3 x 3' in covariance_problem(np.eye(2))


# ------------------------------------------------------------ reuse and duplicate stamps


def test_incremental_calls_with_covariances_equal_fresh_calls(flight):
    t, p, _ = flight
    cov = iso(40, 0.002) * np.linspace(1.0, 3.0, 40)[:, None, None]
    inc = physics.make_ekf()
    for k in range(10, 40, 3):
        same(inc.predict_with_covariance(t[:k], p[:k], cov[:k]),
             physics.make_ekf().predict_with_covariance(t[:k], p[:k], cov[:k]))
    # the same observations with other covariances (or none) restart the filter
    other = cov[:30].copy()
    other[3] *= 2.0
    same(inc.predict_with_covariance(t[:30], p[:30], other),
         physics.make_ekf().predict_with_covariance(t[:30], p[:30], other))
    same(inc.predict(t[:30], p[:30]), physics.make_ekf().predict(t[:30], p[:30]))


def test_duplicate_stamps_merge_their_covariances_by_the_mean(flight):
    t, p, _ = flight
    td = np.insert(t[:12], 6, t[5])             # frame 5 reported twice
    pd = np.insert(p[:12], 6, p[5], axis=0)
    cov = iso(13, 0.002)
    cov[6] = 9e-6 * np.eye(3)
    merged = observation_covariances(cov, td, 12)
    assert merged.shape == (12, 3, 3)
    assert np.allclose(merged[5], 0.5 * (4e-6 + 9e-6) * np.eye(3))
    assert np.array_equal(merged[6:], cov[7:])
    cov[5] = np.nan                              # one unknown: the other one's
    assert np.array_equal(observation_covariances(cov, td, 12)[5], cov[6])
    cov[6] = np.nan                              # both unknown: unknown
    assert np.isnan(observation_covariances(cov, td, 12)[5]).all()
    pred = physics.make_ekf().predict_with_covariance(td, pd, cov)
    assert pred.observations_used == 12


def test_the_carried_covariance_is_the_same_whatever_was_asked_before(flight):
    """The prediction's covariance questions share one carrier (the hit's, the strike
    plane's): each answer equals a fresh carrier's, in any order, across the bounce."""
    t, p, _ = flight
    pred = ekf().predict(t[:20], p[:20])
    assert pred.strike is not None and pred.bounce is not None
    times = [pred.strike.t, pred.t_ref + 0.01, float(pred.bounce.t) + 1e-4,
             float(pred.bounce.t) - 1e-4, pred.strike.t - 0.05]
    asked = [pred.covariance_at(x) for x in times]
    for x, cov in zip(times, asked):
        alone = ekf().predict(t[:20], p[:20]).covariance_at(x)
        assert np.array_equal(cov, alone)
    # the bounce adds its noise: the spread just after it exceeds the spread just before
    assert np.trace(asked[2]) > np.trace(asked[3])
