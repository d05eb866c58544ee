"""The learned ball cue: the shipped ONNX model read with cv2.dnn (no torch), its peaks, its
place in the cluttered-frame search, and its training code (torch) end to end on a few
steps."""

from dataclasses import replace
import json
import math

import cv2
import numpy as np
import pytest

from pp_vision.search import learned_cue
from pp_vision.search.candidates import BallSearch
from pp_vision.search.learned_cue import FORMAT, LearnedCue, model_paths
from pp_vision.search.presets import preset


def clutter(seed, h=270, w=480):
    """A textured indoor-like frame without a ball (smooth grey-green blobs, dark lines)."""
    rng = np.random.default_rng(seed)
    base = rng.uniform(40, 160, (h // 16 + 1, w // 16 + 1, 3)).astype(np.float32)
    img = cv2.resize(base, (w, h), interpolation=cv2.INTER_CUBIC)
    for _ in range(12):
        p0 = tuple(int(x) for x in rng.integers(0, [w, h]))
        p1 = tuple(int(x) for x in rng.integers(0, [w, h]))
        cv2.line(img, p0, p1, tuple(float(x) for x in rng.uniform(0, 90, 3)), 2)
    return np.clip(img + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8)


def test_the_shipped_model_reads_with_opencv_and_names_its_training():
    cue = LearnedCue()
    assert cue.meta['format'] == FORMAT
    names = cue.meta['data']['real_frames']
    assert names and all(int(''.join(ch for ch in n if ch.isdigit())) % 2 == 0 for n in names)
    heat = cue.heatmap(clutter(0, 135, 241))        # odd sides: padded inside
    assert heat.shape == (68, 121) and heat.dtype == np.float32
    assert 0.0 <= heat.min() and heat.max() <= 1.0
    assert cue.calls == 1 and cue.seconds > 0.0


def test_peaks_are_subpixel_and_in_input_pixels():
    heat = np.zeros((40, 60), np.float32)
    gy, gx = np.mgrid[0:40, 0:60]
    heat += 0.9 * np.exp(-((gx - 20.4) ** 2 + (gy - 10.0) ** 2) / 2.0)
    heat += 0.3 * np.exp(-((gx - 50.0) ** 2 + (gy - 30.0) ** 2) / 2.0)
    pk = LearnedCue.peaks(heat, 5, 0.05)
    assert len(pk) == 2 and pk[0][2] > pk[1][2]
    assert abs(pk[0][0] - 2 * 20.4) < 0.6 and abs(pk[0][1] - 20.0) < 0.3
    assert LearnedCue.peaks(heat, 5, 0.95) == []
    assert LearnedCue.prob_at(heat, 100.0, 60.0, 3.0) == pytest.approx(0.3, abs=0.01)
    assert LearnedCue.prob_at(heat, 10.0, 70.0, 2.0) < 0.01


def plain(seed, h=270, w=480):
    """A grey noisy frame with a few dark lines and a darker patch (no ball)."""
    rng = np.random.default_rng(seed)
    img = np.clip(rng.normal(95, 6, (h, w, 3)), 0, 255).astype(np.uint8)
    cv2.rectangle(img, (20, 20), (150, 120), (60, 70, 65), -1)
    for _ in range(4):
        p0 = tuple(int(x) for x in rng.integers(0, [w, h]))
        p1 = tuple(int(x) for x in rng.integers(0, [w, h]))
        cv2.line(img, p0, p1, (40, 40, 40), 2)
    return img


@pytest.mark.parametrize('radius', [2.0, 4.0, 8.0])
def test_the_shipped_network_finds_a_drawn_ball(radius):
    from pp_vision.search.learned_train import paste_ball
    cue = LearnedCue()
    hits = 0
    for seed in range(8):
        img, (u, v), _ = paste_ball(plain(seed), np.random.default_rng(seed), radius,
                                    plain=True)
        pk = cue.peaks(cue.heatmap(img), 1, 0.05)
        hits += bool(pk) and pk[0][2] > 0.3 and \
            math.hypot(pk[0][0] - u, pk[0][1] - v) <= 2.0 + 0.3 * radius
    assert hits >= 7, hits
    # and nothing much where there is no ball
    assert max(float(cue.heatmap(plain(seed)).max()) for seed in range(4)) < 0.3


def test_a_missing_or_foreign_model_is_one_clear_line(tmp_path):
    with pytest.raises(ValueError, match='no such file') as exc:
        LearnedCue(tmp_path / 'nothing')
    assert '\n' not in str(exc.value)
    onnx, meta = model_paths(tmp_path / 'm.onnx')
    onnx.write_bytes(b'not a model')
    meta.write_text(json.dumps({'format': 'other/1'}))
    with pytest.raises(ValueError, match='expected format'):
        LearnedCue(onnx)
    meta.write_text('{')
    with pytest.raises(ValueError, match='not JSON'):
        LearnedCue(onnx)
    meta.write_text(json.dumps({'format': FORMAT}))
    with pytest.raises(ValueError, match='OpenCV cannot read it') as exc:
        LearnedCue(onnx)
    assert '\n' not in str(exc.value)
    with pytest.raises(ValueError, match='no such file'):
        BallSearch(replace(preset('white'), learned_model=str(tmp_path / 'nothing')))


def test_the_search_runs_the_cue_only_where_the_hand_made_cues_are_unsure():
    img = cv2.resize(plain(3), (1920, 1080), interpolation=cv2.INTER_LINEAR)
    u, v = 1000.0, 600.0
    cv2.circle(img, (int(u), int(v)), 10, (228, 234, 238), -1, cv2.LINE_AA)
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    # a clear white ball of radius 10 px on a plain floor: the hand-made cues are sure
    sure = BallSearch(preset('white'))
    det = sure.detect(img)
    assert det.found and math.hypot(det.u - u, det.v - v) < 2.0
    assert sure.sure(sure.candidates)
    assert sure.learned_calls == 0 and sure.full_searches == 1
    # the same frame with a demanding sureness: the cue runs and its probability is kept
    unsure = BallSearch(replace(preset('white'), learned_sure=1.0))
    det = unsure.detect(img)
    assert unsure.learned_calls == 1 and unsure.learned_seconds > 0.0
    assert det.found and math.hypot(det.u - u, det.v - v) < 2.0
    best = unsure.candidates[0]
    assert best.learned > 0.3 and best.hand > 0.0 and unsure.passes(best)
    # left out: no run, hand-made scores only
    off = BallSearch(replace(preset('white'), learned_sure=1.0), learned=False)
    off.detect(img)
    assert off.learned is None and off.learned_calls == 0
    assert all(c.learned == -1.0 for c in off.candidates)
    # the orange preset has no learned cue (it would take any light ball for its own)
    assert BallSearch(preset('orange')).learned is None


def test_the_learned_cue_loads_once_per_process():
    assert learned_cue.load() is learned_cue.load()
    assert learned_cue.load('') is None


def test_the_tracking_detector_runs_the_cue_on_searches_never_while_tracking():
    from pp_vision.detector import BallDetector
    from pp_vision.detector_config import DetectorConfig
    cfg = DetectorConfig(learned_model='ball_heatmap', learned_sure=1.0)
    det = BallDetector(cfg)
    assert det.learned is not None
    rng = np.random.default_rng(2)
    base = np.clip(rng.normal(110, 4, (512, 640, 3)), 0, 255).astype(np.uint8)
    det.detect(base)                    # the background frame: searched, nothing found
    tracked = 0
    for k in range(8):
        img = base.copy()
        cv2.circle(img, (200 + 12 * k, 250 + 3 * k), 8, (0, 115, 250), -1, cv2.LINE_AA)
        d = det.detect(img)
        assert d.found and math.hypot(d.u - (200 + 12 * k), d.v - (250 + 3 * k)) < 1.0
        tracked += d.tracked
    assert tracked >= 6
    # searched: the background frame (no colour candidate: no cue) and the untracked
    # ones; the tracked ones never
    assert det.searches == 1 + 8 - tracked
    assert 1 <= det.learned_calls <= det.searches - 1
    assert BallDetector(DetectorConfig()).learned is None      # off by default
    with pytest.raises(ValueError, match='learned_weight'):
        DetectorConfig(learned_weight=1.5)
