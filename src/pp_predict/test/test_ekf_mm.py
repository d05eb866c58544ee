"""physics/ekf_mm: the EKF over spin classes (pp_predict.physics.ekf_mm)."""

import numpy as np
import pytest

from pp_physics.hit import HitBox
from pp_physics.params import BallParams
from pp_physics.simulate import simulate
from pp_predict.hit import HitChooser
from pp_predict.physics.ekf_mm import (combine_classes, fit_spin_classes, MultiModelConfig,
                                       MultiModelEkfPredictor, spin_classes, SpinClass)
from pp_predict.registry import make_predictor, predictor_names


def flight(w):
    """A served ball with spin ``w`` [rad/s], sampled at 200 Hz without noise."""
    ball = BallParams(drag_coefficient=0.42)
    traj = simulate(np.array([2.9, 0.0, 0.3]), np.array([-6.5, 0.0, 1.6]), np.asarray(w),
                    ball=ball, t_max=1.0)
    t = np.arange(0.0, 0.4, 0.005)
    p = np.array([traj.state_at(ti, ball)[0] for ti in t])
    return t, p


def test_the_classes_are_learned_per_preset_in_the_flights_frame():
    meta = [{'preset': 'topspin', 'v0': [-5.0, 0.0, 1.0], 'w0': [0.0, -200.0, 0.0]},
            {'preset': 'topspin', 'v0': [-5.0, 0.0, 1.0], 'w0': [0.0, -300.0, 0.0]},
            {'preset': 'sidespin', 'v0': [-5.0, 0.0, 1.0], 'w0': [0.0, 0.0, 150.0]},
            {'preset': 'sidespin', 'v0': [-5.0, 0.0, 1.0], 'w0': [0.0, 0.0, -100.0]}]
    model = fit_spin_classes(meta)
    by = {c.name: c for c in spin_classes(model)}
    # flying toward -x: the topspin axis z x d is -y, so -200 about y is +200 topspin
    assert by['topspin'].topspin_mean == pytest.approx(250.0)
    assert by['topspin'].topspin_sd == pytest.approx(50.0) and by['topspin'].share == 0.5
    assert by['sidespin_left'].sidespin_mean == 150.0
    assert by['sidespin_right'].sidespin_mean == -100.0
    both = combine_classes(model, [dict(model['classes'][0], name='real_x', share=1.0)], 0.5)
    assert sum(c['share'] for c in both['classes']) == pytest.approx(1.0)
    with pytest.raises(ValueError, match='format'):
        spin_classes({'classes': []})
    with pytest.raises(ValueError, match='at least one spin class'):
        MultiModelConfig(())


def test_the_likeliest_class_wins_and_its_spread_widens_the_hit():
    classes = (SpinClass('topspin', 0.5, 250.0, 30.0, 0.0, 30.0),
               SpinClass('backspin', 0.5, -250.0, 30.0, 0.0, 30.0))
    mm = MultiModelEkfPredictor(MultiModelConfig(classes))
    t, p = flight([0.0, -250.0, 0.0])          # topspin toward -x
    pred = mm.predict(t[:30], p[:30])
    assert mm.weights[0] > 0.9 and pred.predictor == 'physics/ekf_mm'
    chooser = HitChooser()
    mm.reset()
    hit = chooser.apply(chooser.prepare(mm).predict(t[:12], p[:12]))
    assert hit.strike is not None and HitBox().contains(hit.strike.point)
    assert np.all(np.linalg.eigvalsh(hit.strike_covariance) > 0.0)


def test_the_shipped_classes_make_the_registered_predictor():
    assert 'physics/ekf_mm' in predictor_names()
    mm = make_predictor('physics/ekf_mm')
    names = {c.name for c in mm.config.classes}
    assert {'topspin', 'backspin', 'nospin'} <= names and len(mm.members) == len(names)
    t, p = flight([0.0, 0.0, 0.0])
    assert mm.predict(t[:10], p[:10]).predictor == 'physics/ekf_mm'


def test_the_mean_flight_is_played_from_the_latest_bounce():
    # the classes' flights averaged on the chosen one's times: the played part after the
    # (latest) bounce is not cut short, so the rising hit lies at its height
    chooser = HitChooser()
    t, p = flight([0.0, -250.0, 0.0])
    for k in (15, 20, 30):
        mm = chooser.prepare(make_predictor('physics/ekf_mm'))
        hit = chooser.apply(mm.predict(t[:k], p[:k]))
        assert hit.strike is not None and hit.strike.point[2] == pytest.approx(0.2, abs=1e-6)
