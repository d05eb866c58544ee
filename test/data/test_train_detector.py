"""`pp train detector` end to end on a small budget: crops from the even real frames, drawn
balls and rendered crops, two rounds of training with hard negatives mined on the even
frames, the ONNX file read back by cv2.dnn, validated on the odd frames and rendered crops,
and the metadata naming seeds, sizes and figures. (The shipped model's own run: 3,000 steps,
20 minutes; docs/VISION.md.)"""

import json

import pytest

from pp_bringup import detector_train as dt
from pp_common import seeds
from pp_vision.search.learned_cue import FORMAT, LearnedCue


def test_a_short_training_run_writes_a_validated_model(tmp_path, monkeypatch):
    if not (dt.real_frames_dir() / 'labels.csv').is_file():
        pytest.skip('the real frames are not beside the checkout (frames_amateur_rally)')
    monkeypatch.setattr(dt, 'SIZES', {'real': 120, 'pasted': 120, 'rendered': 60})
    monkeypatch.setattr(dt, 'VALIDATION_CROPS', 40)
    monkeypatch.setattr(dt, 'HARD_NEGATIVES', 50)
    lines = []
    meta = dt.train_detector(str(tmp_path / 'cue'), steps=60, progress=lines.append)
    written = json.loads((tmp_path / 'cue.json').read_text())
    assert written == json.loads(json.dumps(meta))
    assert meta['format'] == FORMAT and meta['steps'] == 60
    assert meta['data']['seed'] == seeds.DETECTOR_TRAIN
    assert meta['validation_seed'] == seeds.DETECTOR_VALIDATION
    assert 0 <= meta['data']['hard_negatives'] <= 50     # none while it peaks nowhere yet
    names = meta['data']['real_frames']
    assert len(names) >= 25 and all(int(n[6:10]) % 2 == 0 for n in names)
    real = meta['validation']['real_odd']
    assert real['frames'] >= 25 and set(real['per_frame']) == {n for n, _, _ in dt.real_frames(1)}
    assert 0 <= real['peak_in_box'] <= real['frames']
    rendered = meta['validation']['rendered']
    assert rendered['positives'] + rendered['negatives'] == 40
    assert any('second round' in ln for ln in lines)
    assert LearnedCue(tmp_path / 'cue').meta['format'] == FORMAT
