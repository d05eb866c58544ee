"""The strike-point covariance of the polynomial predictors (pp_predict.physics.uncertainty)."""

import copy
import json

import numpy as np
import pytest

from pp_physics.params import BallParams, TableParams
from pp_physics.simulate import simulate
from pp_predict import physics
from pp_predict.physics import uncertainty as unc
from pp_predict.physics.uncertainty_fit import fit_variance, nnls

FPS = 180.0
POLY = ('physics/paper000', 'physics/paper002', 'physics/paper003')


def flight(seed=0, noise=0.002, w0=(0.0, -60.0, 0.0)):
    """A simulated serve observed at FPS with isotropic noise [m]: (t, p)."""
    ball = BallParams()
    traj = simulate((3.0, 0.15, 0.30), (-6.5, -0.25, 1.4), w0, ball,
                    TableParams(restitution=0.93), t_max=1.2, dt=0.0005)
    t = np.arange(0.002, traj.t[-1], 1.0 / FPS)
    p = np.array([traj.state_at(float(x), ball)[0] for x in t])
    return t, p + np.random.default_rng(seed).normal(0.0, noise, p.shape)


@pytest.fixture(scope='module')
def shipped():
    path = unc.default_uncertainty_model_path()
    assert path.is_file(), f'{path}: the shipped strike uncertainty model is missing'
    return unc.load_uncertainty_model(path)


def test_shipped_model_covers_every_polynomial_predictor_and_records_a_validation_seed(
        shipped):
    assert set(shipped['predictors']) == set(POLY)
    seed = shipped['source']['seed']
    assert 1000 <= seed < 2000, 'fit on validation seeds only (2001, 2101 are test seeds)'
    for name in POLY:
        assert physics.PHYSICS_PREDICTORS[name]().uncertainty is not None


@pytest.mark.parametrize('name', POLY)
def test_covariance_is_a_symmetric_positive_definite_plane_covariance(name):
    t, p = flight()
    pred = physics.PHYSICS_PREDICTORS[name]()
    for k in (6, 10, 20, 30, 45):
        out = pred.predict(t[:k], p[:k], 0.4)
        assert out.strike is not None, (name, k)
        c = out.strike_covariance
        assert c.shape == (3, 3) and np.all(np.isfinite(c))
        np.testing.assert_array_equal(c, c.T)
        assert not np.any(c[0]) and not np.any(c[:, 0])      # in the plane x = strike_x
        assert np.all(np.linalg.eigvalsh(c[1:, 1:]) > 0.0)
        # a strike SD between 0.5 mm and 1 m per coordinate
        assert np.all((np.sqrt(np.diag(c)[1:]) > 5e-4) & (np.sqrt(np.diag(c)[1:]) < 1.0))


@pytest.mark.parametrize('name', POLY)
def test_covariance_shrinks_as_observations_accumulate(name):
    """Mean over noisy draws of one serve: the ellipse's area falls from 7 to 15 to 30
    observations (more samples, a longer window, a shorter extrapolation)."""
    pred = physics.PHYSICS_PREDICTORS[name]()
    area = {k: [] for k in (7, 15, 30)}
    for seed in range(5):
        t, p = flight(seed)
        for k in area:
            c = pred.predict(t[:k], p[:k], 0.4).strike_covariance
            area[k].append(np.sqrt(np.linalg.det(c[1:, 1:])))
    mean = [np.mean(area[k]) for k in (7, 15, 30)]
    assert mean[0] > mean[1] > mean[2], mean


def test_covariance_shrinks_as_the_time_to_the_strike_falls(shipped):
    """The same window, a strike predicted nearer in time: a smaller ellipse."""
    t, p = flight()
    model = unc.StrikeUncertainty(shipped['predictors']['physics/paper002'])
    f = unc.window_features(t[:20], p[:20], False)
    dets = [np.linalg.det(model.yz_covariance(f, f.t_c + dt)) for dt in (0.5, 0.3, 0.15)]
    assert dets[0] > dets[1] > dets[2] > 0.0


@pytest.mark.parametrize('name', POLY)
def test_strikes_are_unchanged_by_the_covariance(name):
    t, p = flight()
    with_cov = physics.PHYSICS_PREDICTORS[name]()
    without = physics.PHYSICS_PREDICTORS[name](uncertainty_model=False)
    assert without.uncertainty is None
    for k in (10, 25, 40):
        a, b = with_cov.predict(t[:k], p[:k], 0.4), without.predict(t[:k], p[:k], 0.4)
        assert a.strike is not None and b.strike is not None, (name, k)
        np.testing.assert_array_equal(a.strike.point, b.strike.point)
        np.testing.assert_array_equal(a.points, b.points)
        assert a.strike.t == b.strike.t
        assert b.strike_covariance is None and a.strike_covariance is not None


def test_window_features_read_the_noise_of_the_window():
    t, p = flight(noise=0.003)
    f = unc.window_features(t[:40], p[:40], False)
    assert f.n == 40 and abs(f.t_c - t[:40].mean()) < 1e-12
    assert 0.0025 < f.residual_sd < 0.0036
    clean = unc.window_features(t[:4], np.outer(t[:4] ** 2, [1.0, 2.0, 3.0]), True)
    assert clean.residual_sd == unc.MIN_RESIDUAL_SD and clean.post


def test_nnls_and_the_variance_fit_recover_known_coefficients():
    rng = np.random.default_rng(3)
    a = rng.uniform(0.0, 1.0, (200, 4))
    x = nnls(a, a @ np.array([2.0, 0.0, 0.5, 0.0]))
    np.testing.assert_allclose(x, [2.0, 0.0, 0.5, 0.0], atol=1e-9)
    assert np.all(nnls(a, -a @ np.ones(4)) == 0.0)       # the constraint holds
    # squared Gaussian errors of a known variance 1e-4 + 4e-3 T^2
    big_t = rng.uniform(0.1, 0.6, 20000)
    reg = np.stack([np.ones_like(big_t), big_t ** 2], axis=1)
    e = rng.normal(0.0, np.sqrt(reg @ [1e-4, 4e-3]))
    np.testing.assert_allclose(fit_variance(reg, e * e), [1e-4, 4e-3], rtol=0.1)


def test_registry_options_and_bad_models(shipped, tmp_path):
    own = copy.deepcopy(shipped)
    own['predictors']['physics/paper000']['pre']['kappa'] = 4.0
    t, p = flight()
    c1 = physics.make_paper000().predict(t[:10], p[:10]).strike_covariance
    c4 = physics.make_paper000(uncertainty_model=own).predict(t[:10], p[:10]).strike_covariance
    np.testing.assert_allclose(c4, 4.0 * c1 / shipped['predictors']['physics/paper000'][
        'pre']['kappa'])
    path = unc.save_uncertainty_model(own, tmp_path / 'm.json')
    assert physics.make_paper003(uncertainty_model=path).uncertainty is not None
    # a model without an entry for the predictor: no covariance
    del own['predictors']['physics/paper002']
    assert physics.make_paper002(uncertainty_model=own).uncertainty is None
    bad = copy.deepcopy(shipped)
    bad['predictors']['physics/paper003']['post']['z'] = [-1.0] * len(unc.REGRESSORS)
    with pytest.raises(ValueError, match=r'physics/paper003: post\.z'):
        unc.validate_uncertainty_model(bad)
    (tmp_path / 'bad.json').write_text(json.dumps(dict(bad, format='other')))
    with pytest.raises(ValueError, match='bad.json: .*format'):
        unc.load_uncertainty_model(tmp_path / 'bad.json')
    with pytest.raises(ValueError, match='uncertainty_model'):
        physics.make_paper000(uncertainty_model=tmp_path / 'missing.json')
