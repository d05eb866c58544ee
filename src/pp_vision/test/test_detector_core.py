"""The detector node's core without rclpy: which detector for which parameters, frame
admission (size limit, encodings, mono refused by the cluttered-frame search, reset on a new
encoding), refusals counted by kind, and the debug image."""

import logging

import cv2
import numpy as np
import pytest

from pp_vision.detector import BallDetector, Detection
from pp_vision.detector_config import DetectorConfig
from pp_vision.detector_core import (annotate, appearance_for, DETECTOR_FAULTS, DetectorCore,
                                     detector_for, MAX_IMAGE_PIXELS, RawFrame)
from pp_vision.images import from_bgr
from pp_vision.search.presets import PRESETS
from pp_vision.search.stream_search import StreamSearch, StreamSettings

BALL = (0, 115, 250)


def frame(encoding='bgr8', shape=(120, 160), u=80, v=60, frame_id='cam_optical'):
    """A grey frame with an orange ball at (u, v), as a camera of `encoding` sends it."""
    img = np.full(shape + (3,), 100, np.uint8)
    cv2.circle(img, (u, v), 6, BALL, -1, cv2.LINE_AA)
    data = from_bgr(img, encoding)
    step = data.shape[1] * (3 if data.ndim == 3 else 1)
    return RawFrame(frame_id, data.shape[1], data.shape[0], encoding, step, data.tobytes())


class Notes:
    def __init__(self):
        self.got = []

    def __call__(self, level, text):
        self.got.append((level, text))


def core(ball='', **kw):
    notes = Notes()
    return DetectorCore(DetectorConfig(), StreamSettings(), ball, on_note=notes, **kw), notes


def test_the_ball_parameter_chooses_the_detector(tmp_path):
    assert appearance_for('') is None
    assert appearance_for('white') is PRESETS['white']
    assert isinstance(detector_for(None, DetectorConfig(), StreamSettings()), BallDetector)
    assert isinstance(detector_for(PRESETS['orange'], DetectorConfig(), StreamSettings()),
                      StreamSearch)
    with pytest.raises(ValueError, match='parameter ball: .*no_such_ball.yaml'):
        appearance_for(str(tmp_path / 'no_such_ball.yaml'))
    bad = tmp_path / 'bad.yaml'
    bad.write_text('detector: {}\n')
    with pytest.raises(ValueError, match=r'parameter ball: .*expected a mapping with a "ball"'):
        appearance_for(str(bad))
    c, _ = core('white')
    assert isinstance(c.detector, StreamSearch)
    assert c.description == 'the cluttered-frame search for the white ball (white)'
    assert core()[0].description == 'the tracking colour detector'


def test_new_settings_make_a_new_detector_only_when_they_differ():
    c, _ = core()
    first = c.detector
    c.configure(DetectorConfig(), StreamSettings())
    assert c.detector is first
    c.configure(DetectorConfig(min_score=0.4), StreamSettings())
    assert c.detector is not first and c.detector.config.min_score == 0.4


def test_good_frames_are_admitted_and_detected():
    c, notes = core()
    for k, encoding in enumerate(('bgr8', 'rgb8', 'bayer_rggb8')):
        if k:
            c.reset()
        image = c.admit(frame(encoding))
        assert image is not None and image.shape == (120, 160, 3)
        det = c.detect(image, 'cam_optical')
        assert det.found and abs(det.u - 80) < 1.0 and abs(det.v - 60) < 1.0
    assert (c.frames, c.found, c.faults.total) == (3, 3, 0)
    # each change of encoding reset the detector, said at INFO
    assert [lvl for lvl, _ in notes.got] == [logging.INFO, logging.INFO]
    assert 'now in rgb8 (were bgr8): detector reset' in notes.got[0][1]


def test_an_encoding_change_resets_the_detector():
    c, _ = core()
    resets = []
    c.admit(frame('bgr8'))
    c.detector.reset = lambda: resets.append(1)
    c.admit(frame('bgr8'))
    assert not resets
    c.admit(frame('bayer_rggb8'))
    assert resets == [1]


def test_bad_frames_are_refused_and_counted_by_kind():
    c, _ = core(max_image_pixels=1000)
    assert set(c.faults.counts) == set(DETECTOR_FAULTS)
    assert c.admit(frame()) is None                                  # 160 x 120 > 1000
    assert c.faults.counts['oversized'] == 1
    line, = c.faults.due(0.0)
    assert line == ('image cam_optical rejected: width, height: 160 x 120 is more than '
                    'max_image_pixels = 1000 (oversized: 1 so far)')
    c, _ = core()
    yuv = frame()
    assert c.admit(RawFrame('cam', yuv.width, yuv.height, 'yuv422', yuv.step, yuv.data)) \
        is None
    assert c.admit(RawFrame('cam', 4, 4, 'bgr8', 12, b'\0' * 10)) is None
    odd = frame('bayer_rggb8')
    assert c.admit(RawFrame('cam', odd.width - 1, odd.height, odd.encoding, odd.step - 1,
                            b'\0' * ((odd.step - 1) * odd.height))) is None
    assert c.admit(RawFrame('cam', 1, 1, 'mono8', 1, b'\0')) is None
    assert c.faults.counts['bad_image'] == 4 and c.faults.total == 4
    assert 'too small' in c.faults.due(0.0)[0]
    assert MAX_IMAGE_PIXELS == 5120 * 5120


def test_mono_frames_get_the_brightness_model_or_are_refused_by_the_search():
    c, notes = core()
    image = c.admit(frame('mono8'))
    assert image is not None and image.ndim == 2
    c.admit(frame('mono8'))
    warnings = [t for lvl, t in notes.got if lvl == logging.WARNING]
    assert len(warnings) == 1 and 'brightness model only' in warnings[0]    # once
    s, _ = core('orange')
    assert s.admit(frame('mono8')) is None
    assert s.faults.counts['no_colour'] == 1
    assert "parameter ball = 'orange' needs colour or Bayer frames" in s.faults.due(0.0)[0]
    assert s.admit(frame('bgr8')) is not None


def test_a_frame_the_detector_fails_on_is_refused_and_the_detector_reset():
    c, _ = core()
    resets = []

    def fail(image):
        raise ValueError('image: smaller than the coarse grid')
    c.detector.detect = fail
    c.detector.reset = lambda: resets.append(1)
    assert c.detect(np.zeros((4, 4, 3), np.uint8), 'cam') is None
    assert resets == [1] and c.faults.counts['detector_failed'] == 1 and c.frames == 0
    assert 'the detector failed on it (image: smaller than the coarse grid); detector ' \
        'reset' in c.faults.due(0.0)[0]


def test_annotate_draws_on_a_copy():
    det = Detection(found=True, u=20.0, v=15.0, radius=3.0, score=0.8)
    for img in (np.zeros((40, 50, 3), np.uint8), np.zeros((40, 50), np.uint8)):
        out = annotate(img, det)
        assert out.shape == (40, 50, 3) and out.any() and not img.any()
    assert not annotate(np.zeros((40, 50, 3), np.uint8), Detection()).any()
