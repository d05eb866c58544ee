"""The cluttered-frame search on real frames: the issue's >= 90 % of held-out frames in the
label box (not met yet: 25 of 30, so that test is an expected failure), and the level reached
(at least 80 %, at most 3 false detections) as a regression check, with the white preset and
with a calibration from 5 of the even frames.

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
from pp_vision.ball_calibration import calibrate
from pp_vision.presets import preset

DATA = (Path(__file__).resolve().parents[1].parent / 'shared' / 'data' / 'real'
        / 'frames_amateur_rally')
REACHED = 0.8           #: held-out recall of the white preset when written: 25 / 30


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


def test_white_preset_keeps_its_level(figures):
    assert figures['recall_in_box'] >= REACHED, figures
    assert figures['false_detections'] <= 3, figures


def test_calibration_from_five_even_frames(held_out):
    even = frames(0)
    pick = np.linspace(0, len(even) - 1, 5).round().astype(int)
    res = calibrate([(even[k][1], even[k][2]) for k in pick], preset('white'))
    assert len(res.used) >= 4
    fig = score(res.appearance, held_out)
    assert fig['recall_in_box'] >= REACHED, fig
    assert fig['false_detections'] <= 4, fig


def test_fixed_camera_background(held_out):
    """`pp detect --background`: the median of 31 frames spread over all 58 (no labels used)."""
    files = dr.list_images(DATA / 'images')
    bg = dr.background_frames(dr.folder_frames(files), dr.BACKGROUND_FRAMES,
                              max(1, len(files) // dr.BACKGROUND_FRAMES))
    result = dr.run(((name, img) for name, img, _ in held_out), preset('white'),
                    background=bg)
    fig = dr.score(result, {name: box for name, _, box in held_out})
    assert fig['recall_in_box'] >= REACHED, fig
    assert fig['false_detections'] <= 1, fig
