"""The cluttered-frame search on real frames: the >= 90 % of held-out frames in the
label box with the white preset (27 of 30 when written, so the level reached is the target),
the level of a calibration from 5 of the even frames (26 of 30: below the target), the fixed
camera's background, and the score weights refitted on the even frames giving back the
constants of pp_vision.candidates.

The 58 labelled 1920x1080 frames of an amateur rally beside the checkout
(``../shared/data/real/frames_amateur_rally/``, white ball, people, white walls; skipped when
absent). The split of docs/VISION.md ("Real frames"): settings were chosen on the even frame
numbers; the odd ones are held out. Single-frame mode (each frame searched on its own).
"""

import csv
from pathlib import Path

import cv2
import numpy as np
import pytest

from pp_vision import detect_run as dr
from pp_vision import candidates
from pp_vision.ball_calibration import calibrate, fit_score_weights
from pp_vision.presets import preset

DATA = (Path(__file__).resolve().parents[2].parent / 'shared' / 'data' / 'real'
        / 'frames_amateur_rally')
#: Held-out recall in the box when written (2026-12-15): white preset 27 / 30 (the
#: target), calibration from 5 even frames 26 / 30, white preset with --background 26 / 30.
REACHED_PRESET = 0.9
REACHED_CALIBRATION = 0.85
REACHED_BACKGROUND = 0.85


def frames(parity):
    """(name, image, box) of the frames whose number has this parity."""
    labels = DATA / 'labels.csv'
    if not labels.is_file():
        pytest.skip('the real frames are not beside the checkout (frames_amateur_rally)')
    out = []
    with open(labels, newline='') as f:
        for row in csv.DictReader(f):
            name = Path(row['image']).name
            if int(''.join(ch for ch in name if ch.isdigit())) % 2 == parity:
                box = tuple(float(row[k]) for k in ('u_px', 'v_px', 'box_w_px', 'box_h_px'))
                out.append((name, cv2.imread(str(DATA / row['image'])), box))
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


def test_white_preset_meets_the_target(figures):
    assert figures['recall_in_box'] >= REACHED_PRESET, figures
    assert figures['false_detections'] <= 2, figures


def test_calibration_from_five_even_frames(held_out):
    even = frames(0)
    pick = np.linspace(0, len(even) - 1, 5).round().astype(int)
    res = calibrate([(even[k][1], even[k][2]) for k in pick], preset('white'))
    assert len(res.used) >= 4
    fig = score(res.appearance, held_out)
    assert fig['recall_in_box'] >= REACHED_CALIBRATION, fig
    assert fig['false_detections'] <= 5, fig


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
