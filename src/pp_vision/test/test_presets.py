"""Ball appearance presets and their dictionary form (the config file's ``ball`` mapping)."""

from dataclasses import replace

import pytest

from pp_vision.detector_config import DetectorConfig
from pp_vision.search.presets import (appearance_from_dict, appearance_to_dict, BallAppearance,
                                      detector_config, preset, PRESETS)


def test_presets_are_valid_and_named():
    assert set(PRESETS) == {'white', 'orange'}
    for name, app in PRESETS.items():
        assert app.name == name
        assert app.min_radius < app.max_radius
    # the orange preset's unmixing colour is the tracking detector's
    assert PRESETS['orange'].ball_bgr == tuple(float(x) for x in DetectorConfig().ball_bgr)


def test_unknown_preset_names_the_known_ones():
    with pytest.raises(ValueError, match='orange, white'):
        preset('green')


def test_detector_configs():
    assert detector_config('orange') == DetectorConfig()
    white = detector_config('white')
    assert white.hsv_upper[1] <= 60 and white.hsv_lower[2] >= 180


@pytest.mark.parametrize('name', sorted(PRESETS))
def test_dict_round_trip(name):
    app = replace(preset(name), min_radius=5.5, coarse_factor=2)
    assert appearance_from_dict(appearance_to_dict(app)) == app


def test_missing_keys_keep_the_named_preset():
    app = appearance_from_dict({'name': 'orange', 'max_radius': 20.0})
    assert app == replace(PRESETS['orange'], max_radius=20.0)


@pytest.mark.parametrize('data, match', [
    ({'colour': 1}, r'ball\.colour: unknown key'),
    ({'min_radius': 'big'}, r'ball\.min_radius: expected float'),
    ({'coarse_factor': 2.5}, r'ball\.coarse_factor: expected int'),
    ({'min_radius': 20.0}, r'ball\.max_radius: out of range'),
    ({'lab_cov': [1, 0, 0, 0, -1, 0, 0, 0, 1]}, 'positive definite'),
    ({'ball_bgr': [1, 2]}, 'ball_bgr'),
])
def test_bad_values_name_the_key(data, match):
    with pytest.raises(ValueError, match=match):
        appearance_from_dict(data)


def test_not_a_mapping():
    with pytest.raises(ValueError, match='expected a mapping'):
        appearance_from_dict([1, 2])


def test_field_checks():
    with pytest.raises(ValueError, match='min_fill'):
        BallAppearance(min_fill=2.0)
