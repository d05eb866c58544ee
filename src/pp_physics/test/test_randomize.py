"""Coefficient randomization."""

import numpy as np
import pytest

from pp_physics.params import BallParams, RacketParams, TableParams
from pp_physics.randomize import (CoefficientSpread, DRAG_RANGE, FRICTION_RANGE,
                                  RACKET_RESTITUTION_REL, RACKET_SLIP_REL, RacketSpread,
                                  RESTITUTION_RANGE,
                                  sample_ball, sample_racket)


def test_draws_stay_in_ranges():
    rng = np.random.default_rng(1)
    ball, table = BallParams(), TableParams()
    draws = [sample_ball(rng, ball, table) for _ in range(2000)]
    c_d = np.array([b.drag_coefficient for b, _ in draws])
    c_m = np.array([b.magnus_coefficient for b, _ in draws])
    e = np.array([t.restitution for _, t in draws])
    mu = np.array([t.friction for _, t in draws])
    assert DRAG_RANGE == (0.29, 0.55)
    assert c_d.min() >= 0.29 and c_d.max() <= 0.55 and c_d.max() - c_d.min() > 0.2
    assert c_m.min() >= 0.80 * ball.magnus_coefficient
    assert c_m.max() <= 1.20 * ball.magnus_coefficient
    assert RESTITUTION_RANGE == (0.89, 0.99) and FRICTION_RANGE == (0.15, 0.35)
    assert e.min() >= 0.89 and e.max() <= 0.99
    assert mu.min() >= 0.15 and mu.max() <= 0.35
    # The draws fill the ranges (uniform), not just a corner.
    assert c_m.max() - c_m.min() > 0.35 * ball.magnus_coefficient
    assert mu.max() - mu.min() > 0.18
    assert e.max() - e.min() > 0.055
    # Everything else is copied.
    assert {b.mass for b, _ in draws} == {ball.mass}
    assert {t.length for _, t in draws} == {table.length}


def test_seeded_reproducible():
    a = [sample_ball(np.random.default_rng(42)) for _ in range(3)]
    b = [sample_ball(np.random.default_rng(42)) for _ in range(3)]
    assert a == b
    rng1, rng2 = np.random.default_rng(42), np.random.default_rng(42)
    assert [sample_ball(rng1) for _ in range(5)] == [sample_ball(rng2) for _ in range(5)]
    assert sample_ball(np.random.default_rng(1)) != sample_ball(np.random.default_rng(2))


def test_none_range_keeps_nominal():
    spread = CoefficientSpread(drag_rel=0.0, magnus_rel=0.0, restitution_range=None,
                               friction_range=None, drag_range=None)
    ball, table = sample_ball(np.random.default_rng(0), BallParams(), TableParams(), spread)
    assert ball == BallParams() and table == TableParams()


@pytest.mark.parametrize('kwargs, field', [
    ({'drag_rel': -0.1}, 'drag_rel'),
    ({'magnus_rel': 1.5}, 'magnus_rel'),
    ({'restitution_range': (0.95, 0.9)}, 'restitution_range'),
    ({'friction_range': (-0.1, 0.2)}, 'friction_range'),
    ({'drag_range': (0.5, 0.3)}, 'drag_range'),
])
def test_bad_spread(kwargs, field):
    with pytest.raises(ValueError, match=field):
        CoefficientSpread(**kwargs)


def test_rng_type():
    with pytest.raises(TypeError, match='rng'):
        sample_ball(np.random.RandomState(0))


def test_racket_draws_stay_around_the_nominal_and_keep_the_tie():
    rng = np.random.default_rng(3)
    nominal = RacketParams()
    draws = [sample_racket(rng, nominal) for _ in range(2000)]
    k_e = np.array([r.k_e for r in draws])
    k_v = np.array([r.k_v for r in draws])
    k_w = np.array([r.k_w for r in draws])
    lo_e, hi_e = (nominal.k_e * (1 + s * RACKET_RESTITUTION_REL) for s in (-1, 1))
    lo_v, hi_v = (nominal.k_v * (1 + s * RACKET_SLIP_REL) for s in (-1, 1))
    assert lo_e <= k_e.min() and k_e.max() <= hi_e
    assert lo_v <= k_v.min() and k_v.max() <= hi_v
    # uniform over the whole range, centred on the nominal
    assert k_e.max() - k_e.min() > 0.95 * (hi_e - lo_e)
    assert k_v.max() - k_v.min() > 0.95 * (hi_v - lo_v)
    assert abs(k_e.mean() - nominal.k_e) < 0.05 * (hi_e - lo_e)
    # k_e and k_v are drawn independently
    assert abs(np.corrcoef(k_e, k_v)[0, 1]) < 0.1
    # the rigid hollow ball's tie k_w = 3 k_v / (2 r^2) holds for every draw
    assert np.allclose(k_w, 3 * k_v / (2 * BallParams().radius ** 2))
    assert {r.radius for r in draws} == {nominal.radius}


def test_racket_draws_are_seeded_and_a_zero_spread_keeps_the_nominal():
    a = [sample_racket(np.random.default_rng(8)) for _ in range(3)]
    assert a == [sample_racket(np.random.default_rng(8)) for _ in range(3)]
    assert sample_racket(np.random.default_rng(1)) != sample_racket(np.random.default_rng(2))
    nominal = RacketParams(k_e=0.9, k_v=0.3, k_w=1000.0)
    assert sample_racket(np.random.default_rng(0), nominal, RacketSpread(0.0, 0.0)) == nominal
    # near the bound k_e stays a valid RacketParams
    high = sample_racket(np.random.default_rng(0), RacketParams(k_e=1.0), RacketSpread(0.5, 0.0))
    assert 0.5 <= high.k_e <= 1.0


@pytest.mark.parametrize('kwargs, field', [
    ({'restitution_rel': -0.1}, 'restitution_rel'),
    ({'slip_rel': 1.0}, 'slip_rel'),
])
def test_bad_racket_spread(kwargs, field):
    with pytest.raises(ValueError, match=field):
        RacketSpread(**kwargs)
    with pytest.raises(TypeError, match='rng'):
        sample_racket(np.random.RandomState(0))
