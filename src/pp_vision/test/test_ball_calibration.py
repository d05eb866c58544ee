"""The ball calibration round trip: calibrate from labelled images, save, load, detect.

The generated frames of ``test_detect_run.py`` (white balls among white and coloured
clutter; the ball's colour is not quite the white preset's): the calibration must move the
colour towards it, narrow the radius range around the balls it saw, write a file that
``load_config`` reads back to the same appearance, and the result must find the balls of
frames it did not see.
"""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from pp_vision.search.ball_calibration import (calibrate, fit_score_weights, load_config,
                                               save_config)
from pp_vision.search.candidates import BallSearch
from pp_vision.search.presets import preset

_spec = importlib.util.spec_from_file_location(
    'pp_vision_test_scenes', Path(__file__).with_name('test_detect_run.py'))
scenes = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(scenes)

CENTRES = [(400.0, 260.0, (0.0, 0.0)), (470.0, 330.0, (20.0, 8.0)),
           (520.0, 390.0, (-12.0, 16.0)), (330.0, 380.0, (0.0, 16.0)),
           (450.0, 250.0, (10.0, 0.0)), (560.0, 300.0, (0.0, 0.0))]


def labelled(k):
    u, v, st = CENTRES[k]
    return scenes.scene(k, u, v, st), (u, v, 40.0, 40.0)


@pytest.fixture(scope='module')
def calibrated():
    return calibrate([labelled(k) for k in range(4)], preset('white'))


def test_calibration_learns_this_ball(calibrated):
    res = calibrated
    app = res.appearance
    assert res.used == [0, 1, 2, 3] and res.skipped == []
    assert app.name == 'calibrated'
    # the radius range holds the balls it saw, and is narrower than the search's
    radii = [c.radius for c in res.samples]
    assert app.min_radius < min(radii) and max(radii) < app.max_radius
    # the colour moved from the preset's towards the samples'
    lab = np.array([c.lab for c in res.samples]).mean(axis=0)
    before = np.abs(np.array(preset('white').lab_mean) - lab).sum()
    after = np.abs(np.array(app.lab_mean) - lab).sum()
    assert after < before


def test_round_trip_and_detection_on_unseen_frames(calibrated, tmp_path):
    path = tmp_path / 'ball.yaml'
    save_config(path, calibrated.appearance, {'images': ['a', 'b'], 'samples': 2})
    app = load_config(path)
    assert app == calibrated.appearance
    search = BallSearch(app)
    for k in (4, 5):
        img, (u, v, _, _) = labelled(k)
        det = search.detect(img)
        assert det.found and math.hypot(det.u - u, det.v - v) < 2.0


def test_json_reads_as_well(tmp_path):
    path = tmp_path / 'ball.json'
    path.write_text('{"ball": {"name": "orange", "max_radius": 20.0}}')
    app = load_config(path)
    assert app.name == 'orange' and app.max_radius == 20.0


def test_too_few_samples():
    img, _ = labelled(0)
    with pytest.raises(ValueError, match='found inside the label box in 0 of 2'):
        calibrate([(img, (50.0, 400.0, 20.0, 20.0))] * 2, preset('white'))


@pytest.mark.parametrize('text, match', [
    ('[1, 2]', 'expected a mapping with a "ball" key'),
    ('ball: {min_radius: -1}', r'ball\.min_radius: out of range'),
    ('ball: {size: 3}', r'ball\.size: unknown key'),
    ('ball: [1', 'not a readable YAML/JSON file'),
])
def test_bad_config_files_name_file_and_key(tmp_path, text, match):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as err:
        load_config(path)
    assert 'bad.yaml' in str(err.value)


def test_missing_config_file(tmp_path):
    with pytest.raises(FileNotFoundError, match='no such config file'):
        load_config(tmp_path / 'none.yaml')


def test_score_weights_from_labelled_images():
    """The conditional logit runs on labelled images: exponents scaled to the colour's, a
    finite fit weight; images without the ball among the candidates are refused."""
    exps, fit_weight = fit_score_weights([labelled(k) for k in range(6)], preset('white'))
    assert len(exps) == 5 and exps[0] == 1.0
    assert all(math.isfinite(x) for x in exps) and math.isfinite(fit_weight)
    far = [(img, (20.0, 460.0, 10.0, 10.0)) for img, _ in (labelled(0), labelled(1))]
    with pytest.raises(ValueError, match='among the candidates of 0 of 2'):
        fit_score_weights(far, preset('white'))
