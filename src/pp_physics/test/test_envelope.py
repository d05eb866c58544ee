"""pp_physics.envelope: the box and speed limit every stage checks its input against."""

import math

import pytest

from pp_physics.envelope import Envelope, ENVELOPE_PARAMETERS


def test_defaults_hold_real_play_and_refuse_the_impossible():
    env = Envelope()
    for p in ((0.0, 0.0, 0.02), (2.74, 0.76, 0.3), (-3.0, 2.0, 2.5), (1.0, 0.0, -0.74)):
        assert env.position_problem(p) is None
    for p in ((1e300, 0.0, 0.3), (1.0, 0.0, -5.0), (1.0, -5.0, 0.3), (math.nan, 0.0, 0.0)):
        assert 'outside the envelope' in env.position_problem(p)
    assert env.speed_problem((-30.0, 2.0, 5.0)) is None
    assert 'above the limit 40' in env.speed_problem((0.0, 45.0, 0.0))
    assert env.speed_problem((1e300, 1e300, 0.0)) is not None
    assert env.speed_problem((math.nan, 0.0, 0.0)) is not None


@pytest.mark.parametrize('kwargs, field', [(dict(x_min=7.0, x_max=6.0), 'x_min'),
                                           (dict(max_speed=0.0), 'max_speed'),
                                           (dict(z_min=math.inf), 'z_min')])
def test_bad_envelopes_are_refused(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Envelope(**kwargs)


def test_every_field_has_a_parameter_whose_range_holds_its_default():
    names = [name for name, _, _ in ENVELOPE_PARAMETERS]
    assert sorted(names) == sorted(Envelope.__dataclass_fields__)
    for name, _, (low, high) in ENVELOPE_PARAMETERS:
        assert low <= getattr(Envelope(), name) <= high
