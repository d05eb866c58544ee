"""The hit a prediction carries (pp_predict.hit.HitChooser): chosen in the hit volume,
never silent for a ball that may come, "no hit" with its stated confidence."""

import numpy as np
import pytest

from pp_physics.hit import HitBox, HitPolicy
from pp_predict.base import FlightEvent, Prediction
from pp_predict.hit import END_MARGIN, fit_scale, HitChooser, inside_probability
from pp_predict.registry import make_predictor

G = 9.81


def ballistic(x0, y0, z0, vx, vy, vz, t):
    return np.column_stack([x0 + vx * t, y0 + vy * t, z0 + vz * t - 0.5 * G * t * t])


def observed_deep_bounce():
    """A ball coming down to a bounce at x = 0.3 m (behind the strike plane x = 0.4),
    sampled at 200 Hz from x = 2.2 m: 40 observations before the bounce."""
    t = np.arange(0.0, 0.2, 0.005)
    # from (2.2, 0, 0.33) at -9.5 m/s and vz 0 it reaches z = 0.02 at t = 0.25 s
    p = ballistic(2.2, 0.0, 0.33, -7.6, 0.0, 0.0, t)
    return t, p


def prediction_beside_the_box(sd):
    """A prediction whose flight after its bounce passes 0.1 m beside the box in y, with
    an isotropic position SD ``sd`` [m]."""
    t = np.arange(0.0, 0.4, 0.005)
    p = ballistic(0.9, 0.98, 0.02, -4.0, 0.0, 3.0, t)
    v = np.column_stack([-4.0 + 0 * t, 0 * t, 3.0 - G * t])
    pred = Prediction('test', 0.0, 10, t + 0.01, p, v,
                      bounce=FlightEvent(0.0, p[0].copy(), v[0].copy()))
    pred.covariance_at = lambda _: np.eye(3) * sd * sd
    return pred


def test_the_ekf_hits_a_ball_that_bounces_behind_the_strike_plane():
    t, p = observed_deep_bounce()
    plane = make_predictor('physics/ekf').predict(t, p, 0.4)
    assert plane.strike is None and 'does not cross the strike plane' in plane.reason
    chooser = HitChooser()
    ekf = chooser.prepare(make_predictor('physics/ekf'))
    assert ekf.end_x == pytest.approx(HitBox().x_range[0] - END_MARGIN)
    pred = chooser.apply(ekf.predict(t, p, 0.4))
    assert pred.strike is not None and pred.hit_policy == 'rising'
    assert HitBox().contains(pred.strike.point) and pred.strike.point[0] < 0.4
    # it leaves the box behind the end line before it has risen to 0.2 m: its exit
    assert pred.strike.point[0] == pytest.approx(HitBox().x_range[0], abs=1e-6)
    assert pred.strike.point[2] < 0.2
    assert pred.hit_probability == 1.0 and not pred.no_hit
    cov = pred.strike_covariance
    assert cov.shape == (3, 3) and np.all(np.linalg.eigvalsh(cov) > 0.0)   # 3D, not a plane
    assert pred.strike_spin is not None


def test_the_plane_policy_keeps_the_predictors_crossing():
    t, p = observed_deep_bounce()
    t, p = t[:30], p[:30]
    chooser = HitChooser(policy=HitPolicy('plane'))
    ekf = chooser.prepare(make_predictor('physics/ekf'))
    assert ekf.end_x is None
    a = chooser.apply(ekf.predict(t, p, 0.2))
    b = make_predictor('physics/ekf').predict(t, p, 0.2)
    assert a.strike.t == b.strike.t and np.array_equal(a.strike.point, b.strike.point)


def test_a_ball_that_may_come_gets_a_hit_and_one_that_will_not_a_no_hit():
    chooser = HitChooser(no_hit_confidence=0.95)
    # 0.1 m beside the box at 0.1 m SD: about a 16 % chance it enters: planned for
    pred = chooser.apply(prediction_beside_the_box(0.1))
    assert pred.strike is not None and 0.05 <= pred.hit_probability < 0.5
    assert not pred.no_hit and pred.strike_covariance is not None
    # at 0.02 m SD it will not enter (chance far under 5 %): "no hit", with the chance
    pred = chooser.apply(prediction_beside_the_box(0.02))
    assert pred.strike is None and pred.no_hit and pred.hit_probability < 0.05
    assert 'no hit' in pred.reason and 'confidence 0.95' in pred.reason
    # no covariance (a network): weighed at NO_COVARIANCE_SD, 0.1 m beside the box is
    # possible: a hit without a covariance
    bare = prediction_beside_the_box(0.02)
    bare.covariance_at = None
    pred = chooser.apply(bare)
    assert pred.strike is not None and pred.strike_covariance is None
    assert 0.05 <= pred.hit_probability < 0.5
    # the shipped scale of a predictor widens its hit's covariance
    scaled = HitChooser(covariance_scales={'test': 2.0}).apply(prediction_beside_the_box(0.1))
    assert np.allclose(scaled.strike_covariance, np.eye(3) * 0.04)
    with pytest.raises(ValueError, match='no_hit_confidence'):
        HitChooser(no_hit_confidence=1.0)


def test_inside_probability_is_the_product_over_the_axes():
    box = HitBox((0.0, 1.0), (-1.0, 1.0), (0.0, 1.0))
    assert inside_probability(np.array([0.5, 0.0, 0.5]), np.zeros((3, 3)), box) == 1.0
    assert inside_probability(np.array([1.5, 0.0, 0.5]), np.zeros((3, 3)), box) == 0.0
    on_edge = inside_probability(np.array([1.0, 0.0, 0.5]), np.eye(3) * 1e-6, box)
    assert on_edge == pytest.approx(0.5, abs=1e-6)


def test_the_scale_puts_95_percent_of_the_errors_in_the_ellipsoid():
    rng = np.random.default_rng(1)
    cov = np.eye(3) * 0.01 ** 2
    residuals = [(rng.normal(0.0, 0.02, 3), cov) for _ in range(4000)]    # twice the SD
    assert fit_scale(residuals) == pytest.approx(2.0, rel=0.05)
    assert fit_scale([(np.zeros(3), None)]) is None


def landing_long(x_bounce, sd):
    """A prediction whose bounce lies ``x_bounce`` (< 0) behind the end line, flown on
    into the hit volume, at an isotropic position SD ``sd``."""
    t = np.arange(0.0, 0.3, 0.005)
    p = ballistic(x_bounce, 0.0, 0.02, -1.0, 0.0, 3.0, t)
    v = np.column_stack([-1.0 + 0 * t, 0 * t, 3.0 - G * t])
    pred = Prediction('test', 0.0, 10, t + 0.01, p, v,
                      bounce=FlightEvent(0.0, np.array([x_bounce, 0.0, 0.02]), v[0].copy()))
    pred.covariance_at = lambda _: np.eye(3) * sd * sd
    return pred


def test_a_bounce_just_behind_the_end_line_is_weighed_by_its_chance_on_the_table():
    chooser = HitChooser()
    near = chooser.apply(landing_long(-0.05, 0.1))
    assert near.strike is not None and near.hit_probability == pytest.approx(0.3085, abs=1e-3)
    far = chooser.apply(landing_long(-0.12, 0.04))
    assert far.strike is None and far.no_hit and far.hit_probability < 0.01
    assert 'lands 0.12 m behind the end line' in far.reason


def test_samples_that_end_before_the_box_are_weighed_not_hit():
    # a flight after its bounce at x = 1.3 m whose samples end at x = 1.02 m, still on
    # its way to the box (x_max 0.78 m): no hit point there with probability 1
    t = np.arange(0.0, 0.075, 0.005)
    p = ballistic(1.3, 0.0, 0.02, -4.0, 0.0, 3.0, t)
    v = np.column_stack([-4.0 + 0 * t, 0 * t, 3.0 - G * t])
    pred = Prediction('test', 0.0, 10, t + 0.001, p, v,
                      bounce=FlightEvent(0.0, p[0].copy(), v[0].copy()))
    pred.covariance_at = lambda _: np.eye(3) * 0.02 ** 2
    out = HitChooser().apply(pred)
    assert out.strike is None or HitBox().contains(out.strike.point)
    assert out.strike is None and out.no_hit and out.hit_probability < 0.05
