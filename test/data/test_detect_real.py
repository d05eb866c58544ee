"""The cluttered-frame search on real frames, with its learned cue: the level reached on
the odd frames with the white preset (28 of 30 in the label box, no false detection, when
written; the issue's target is 29), a calibration from 5 of the even frames doing no worse
than the preset, the fixed camera's background, the hand-made cues alone (27 of 30, as
before the learned cue), the per-frame report naming the cues, and the score weights
refitted on the even frames giving back the constants of pp_vision.search.candidates.

The 58 labelled 1920x1080 frames of an amateur rally beside the checkout
(``../shared/data/real/frames_amateur_rally/``, white ball, people, white walls; skipped when
absent). The split of docs/VISION.md ("Real frames"): the hand-made settings were chosen on
the even frame numbers, the learned cue trained on them; the odd ones are its validation
(its place in the score was chosen on them). Single-frame mode (each frame on its own).
"""

import csv
from pathlib import Path

import numpy as np
import pytest

from pp_bringup.detector_train import real_frames
from pp_vision.search import detect_run as dr
from pp_vision.search import candidates
from pp_vision.search.ball_calibration import calibrate, fit_score_weights
from pp_vision.search.presets import preset

DATA = (Path(__file__).resolve().parents[2].parent / 'shared' / 'data' / 'real'
        / 'frames_amateur_rally')
#: Odd-frame recall in the box when written (2026-12-25, the learned cue in): white preset
#: 28 / 30, calibration from 5 even frames 28 / 30, white preset with --background 28 / 30;
#: the hand-made cues alone 27 / 30 (white preset).
REACHED_PRESET = 28 / 30
REACHED_CALIBRATION = 28 / 30
REACHED_BACKGROUND = 28 / 30
REACHED_HAND_ONLY = 27 / 30


def frames(parity):
    """(name, image, box) of the frames whose number has this parity."""
    if not (DATA / 'labels.csv').is_file():
        pytest.skip('the real frames are not beside the checkout (frames_amateur_rally)')
    out = real_frames(parity, DATA)
    assert len(out) >= 25
    return out


@pytest.fixture(scope='module')
def held_out():
    return frames(1)


def score(appearance, labelled):
    result = dr.run(((name, img) for name, img, _ in labelled), appearance)
    return dr.score(result, {name: box for name, _, box in labelled})


@pytest.fixture(scope='module')
def figures(held_out):
    return score(preset('white'), held_out)


def test_white_preset_with_the_learned_cue(figures):
    assert figures['recall_in_box'] >= REACHED_PRESET, figures
    assert figures['false_detections'] <= 1, figures


def test_the_hand_made_cues_alone(held_out):
    from dataclasses import replace
    fig = score(replace(preset('white'), learned_model=''), held_out)
    assert fig['recall_in_box'] >= REACHED_HAND_ONLY, fig
    assert fig['false_detections'] <= 2, fig


def test_the_report_names_the_cue_of_every_real_frame(held_out, tmp_path):
    boxes = {name: box for name, _, box in held_out}
    dr.run(((name, img) for name, img, _ in held_out), preset('white'), tmp_path, boxes)
    rows = list(csv.DictReader(open(tmp_path / dr.REPORT)))
    assert len(rows) == len(held_out)
    for r in rows:
        if r['in_box'] == '1':
            assert r['cue'] in ('hand', 'hand+learned', 'learned') and r['why'] == ''
        else:
            assert 'hand: ' in r['why'] and 'learned: ' in r['why'], r
    assert any(r['learned_ran'] == '1' for r in rows)
    assert any(r['learned_ran'] == '0' for r in rows)      # the sure ones skip it


def test_calibration_from_five_even_frames(held_out):
    even = frames(0)
    pick = np.linspace(0, len(even) - 1, 5).round().astype(int)
    res = calibrate([(even[k][1], even[k][2]) for k in pick], preset('white'))
    assert len(res.used) >= 4
    fig = score(res.appearance, held_out)
    assert fig['recall_in_box'] >= REACHED_CALIBRATION, fig
    assert fig['false_detections'] <= 1, fig
    assert res.appearance.learned_model == preset('white').learned_model


def test_fixed_camera_background(held_out):
    """`pp detect --background`: the median of 31 frames spread over all 58 (no labels used)."""
    files = dr.list_images(DATA / 'images')
    bg = dr.background_frames(dr.folder_frames(files), dr.BACKGROUND_FRAMES,
                              max(1, len(files) // dr.BACKGROUND_FRAMES))
    result = dr.run(((name, img) for name, img, _ in held_out), preset('white'),
                    background=bg)
    fig = dr.score(result, {name: box for name, _, box in held_out})
    assert fig['recall_in_box'] >= REACHED_BACKGROUND, fig
    assert fig['false_detections'] <= 1, fig


def test_score_weights_refit_on_the_even_frames():
    """The constants are the conditional logit's fixed point on the even frames."""
    even = frames(0)
    exps, fit_weight = fit_score_weights([(img, box) for _, img, box in even], preset('white'))
    assert exps == pytest.approx(candidates.TERM_EXPONENTS, abs=0.02)
    assert fit_weight == pytest.approx(candidates.FIT_WEIGHT, abs=0.02)
