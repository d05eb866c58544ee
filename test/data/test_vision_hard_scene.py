"""The detector's options for a changing scene, and the vision benchmark on the harder scene."""

import cv2
import numpy as np
import pytest

from pp_bench.vision import bench_detector_accuracy, format_detector_tables
from pp_bench.vision_scenes import HARD_SCENE_DETECTOR, scene_settings
from pp_vision.background import BackgroundModel
from pp_vision.detector import BallDetector
from pp_vision.detector_config import DetectorConfig
from pp_vision.search.ball_calibration import calibrate
from pp_vision.search.presets import preset

ORANGE = (0, 115, 250)


def _frame(balls=(), gain=1.0, size=(240, 320), seed=0):
    """A textured grey frame with orange discs at ``balls`` ((u, v) pairs), at ``gain``."""
    rng = np.random.default_rng(seed)
    img = np.clip(110 + 40 * rng.random((size[0] // 8, size[1] // 8, 3)), 0, 255)
    img = cv2.resize(img.astype(np.uint8), (size[1], size[0]), interpolation=cv2.INTER_LINEAR)
    for u, v in balls:
        cv2.circle(img, (int(u * 16), int(v * 16)), 7 * 16, ORANGE, -1, cv2.LINE_AA, 4)
    return cv2.convertScaleAbs(img, alpha=gain)


def test_new_options_are_off_by_default():
    c = DetectorConfig()
    assert not c.bg_gain_compensation and c.bg_roll_rows == 0
    assert c.static_track_frames == 0 and c.max_context_ratio == 0.0 and c.min_shading == 0.0
    assert c.min_motion_px == 0.0 and c.max_colour_residual == 0.0
    assert c.brightness_saturation == 0.0
    assert DetectorConfig(bg_roll_rows=16).scaled(0.5).bg_roll_rows == 8
    assert DetectorConfig(min_motion_px=3.0).scaled(0.5).min_motion_px == 1.5
    for key, bad in (('bg_roll_rows', -1), ('static_track_frames', -2),
                     ('max_context_ratio', -1.0), ('min_shading', 1.5),
                     ('min_motion_px', -1.0), ('max_colour_residual', 1.5),
                     ('brightness_saturation', -5.0)):
        with pytest.raises(ValueError, match=key):
            DetectorConfig(**{key: bad})


@pytest.mark.parametrize('gain', [0.9, 1.0, 1.07])
def test_gain_is_estimated_against_the_background(gain):
    bg = BackgroundModel(_frame(), [])
    assert bg.estimate_gain(_frame(gain=gain)) == pytest.approx(gain, abs=0.01)


def test_exposure_step_does_not_make_the_whole_frame_changed():
    cfg = DetectorConfig(bg_gain_compensation=True)
    det = BallDetector(cfg)
    det.detect(_frame())
    small = cv2.resize(_frame(gain=1.08), (80, 60), interpolation=cv2.INTER_NEAREST)
    bg = det._background
    plain = bg.changed(small, 4, cfg.bg_coarse_gate)
    compensated = bg.changed(small, 4, cfg.bg_coarse_gate, bg.estimate_gain(_frame(gain=1.08)))
    assert np.mean(plain > 0) > 0.5 and np.mean(compensated > 0) < 0.02


def test_static_look_alike_is_dropped_and_a_moving_ball_kept():
    cfg = DetectorConfig(static_track_frames=4, bg_roll_rows=16)
    det = BallDetector(cfg)
    found = [det.detect(_frame([(100, 100)])).found for _ in range(12)]
    assert found[0] and not any(found[4:])          # taken into the background
    det = BallDetector(cfg)
    hits = [det.detect(_frame([(60 + 12 * k, 100)])) for k in range(12)]
    assert all(h.found for h in hits[1:])
    assert abs(hits[-1].u - (60 + 12 * 11)) < 0.5


def test_rolling_refresh_takes_in_what_a_moving_thing_uncovered():
    cfg = DetectorConfig(bg_roll_rows=40)
    det = BallDetector(cfg)
    first = _frame()
    cv2.rectangle(first, (200, 20), (300, 200), (30, 30, 30), -1)     # a person, then gone
    det.detect(first)
    for _ in range(7):
        det.detect(_frame())
    assert np.abs(det._background.image.astype(int) - _frame().astype(int)).max() <= 1


def test_dark_occluder_gets_no_weight_with_min_shading():
    from pp_vision.colour import ColourModel
    bg = _frame()
    dark = bg.copy()
    dark[100:140, 100:140] = (bg[100:140, 100:140] * 0.4).astype(np.uint8)
    ball = _frame([(60, 60)])
    for shading, dark_weight in ((0.0, 1.0), (0.3, 0.0)):
        colour = ColourModel(DetectorConfig(min_shading=shading))
        w = colour.unmixing_weights(dark, bg)
        assert w[100:140, 100:140].mean() == pytest.approx(dark_weight, abs=0.1)
        assert colour.unmixing_weights(ball, bg)[60, 60] == pytest.approx(1.0)


def test_colour_residual_takes_out_what_is_not_the_ball_over_its_background():
    from pp_vision.colour import ColourModel
    bg = _frame()
    person = bg.copy()
    person[100:140, 100:140] = (40, 160, 60)            # a green shirt over the stale bg
    ball = _frame([(60, 60)])
    for residual in (0.0, 0.4):
        colour = ColourModel(DetectorConfig(max_colour_residual=residual))
        shirt = colour.unmixing_weights(person, bg)[110:130, 110:130].mean()
        assert shirt > 0.5 if residual == 0.0 else shirt < 0.05
        wb = colour.unmixing_weights(ball, bg)
        assert wb[56:65, 56:65].min() == pytest.approx(1.0, abs=0.02)     # the ball stays


def test_brightness_saturation_weighs_a_shaded_white_ball_over_grey():
    from pp_vision.colour import ColourModel
    bg = np.full((40, 40, 3), 80, np.uint8)             # grey floor, along the white colour
    img = bg.copy()
    img[10:30, 10:30] = 110                             # the ball's shaded side: +30 DN
    white = dict(ball_bgr=(225, 232, 238), hsv_lower=(0, 0, 180), hsv_upper=(179, 60, 255))
    plain = ColourModel(DetectorConfig(**white)).unmixing_weights(img, bg)
    full = ColourModel(DetectorConfig(**white, brightness_saturation=25.0)).unmixing_weights(
        img, bg)
    assert plain[20, 20] < 0.5 and full[20, 20] == pytest.approx(1.0)
    assert full[0, 0] == 0.0


def test_slow_candidates_and_tracks_are_dropped_with_min_motion():
    cfg = DetectorConfig(min_motion_px=3.0)
    creeping = [_frame([(100 + 0.5 * k, 100)]) for k in range(8)]     # 0.5 px a frame
    det = BallDetector(cfg)
    found = [det.detect(f).found for f in creeping]
    assert found[0] and not any(found[1:])          # the second frame shows it is slow
    det = BallDetector(DetectorConfig())                # off: found in every frame
    assert all(det.detect(f).found for f in creeping)
    det = BallDetector(cfg)
    flying = [det.detect(_frame([(60 + 6 * k, 100 + 2 * k)])) for k in range(12)]
    assert all(h.found for h in flying)
    assert abs(flying[-1].u - (60 + 6 * 11)) < 0.5


def test_min_motion_without_a_previous_frame_when_the_buffer_is_reused():
    cfg = DetectorConfig(min_motion_px=3.0)
    det = BallDetector(cfg)
    buf = _frame([(100, 100)])
    det.detect(buf)
    assert det._prev is buf and det._last is None
    det.detect(buf)                                     # the same buffer: no motion test
    assert det._last is None


def test_scene_settings():
    render, det = scene_settings('hard', 'white')
    assert render.people and render.jpeg_quality > 0
    assert det.hsv_upper[1] <= 60                   # the white preset
    assert all(getattr(det, k) == v for k, v in HARD_SCENE_DETECTOR.items())
    assert det.brightness_saturation > 0.0
    assert scene_settings('hard', 'orange')[1].brightness_saturation == 0.0
    render, det = scene_settings()
    assert det == DetectorConfig() and not render.people
    with pytest.raises(ValueError, match='scene'):
        scene_settings('harder')
    with pytest.raises(ValueError, match='ball'):
        scene_settings('hard', 'blue')


@pytest.mark.parametrize('ball', ['white', 'orange'])
def test_bench_on_the_hard_scene(ball):
    # `extra` methods (the stream search's row) see the frames ours sees: a copy of ours
    # scores the same
    _, config = scene_settings('hard', ball, 0.5)
    acc = bench_detector_accuracy(frames=160, seed=3, resolution_scale=0.5, scene='hard',
                                  ball=ball, extra={'copy': lambda n: BallDetector(config)})
    assert acc['scene'] == 'hard' and acc['ball'] == ball
    assert list(acc['methods']) == ['ours', 'copy']
    assert acc['methods']['copy'] == acc['methods']['ours']
    ours = acc['methods']['ours']
    assert ours['visible'] > 80
    assert ours['recall'] > 0.9 and ours['err_rms'] < 1.0
    speed = {'frames': 0, 'resolution': '-', 'tracked_share': 0.0, 'methods': {}}
    assert 'hard scene' in format_detector_tables(speed, acc)


def test_the_stream_search_is_calibrated_per_camera_from_another_seed():
    from pp_bench.vision_search import (_TimedSearch, calibration_frames,
                                        CALIBRATION_FRAMES, METHOD, search_methods,
                                        search_speed, TIMES)
    assert list(search_methods('white', 3)) == [METHOD]
    frames = calibration_frames('cam_left', 'white', 503, stride=2)
    assert len(frames) == CALIBRATION_FRAMES
    assert all(img.shape == (1024, 1280, 3) and box[2] > 8.0 for img, box in frames)
    search = _TimedSearch('cam_left', calibrate(frames, preset('white')).appearance)
    assert search.appearance.name == 'calibrated'
    assert search.appearance.coarse_factor < preset('white').coarse_factor
    # a single frame may take a white thing of the scene for the ball; by the fifth frame
    # the running background's motion term keeps the static ones out
    dets = [search.detect(img) for img, _ in frames]
    u, v = frames[-1][1][:2]
    assert search.has_background
    assert dets[-1].found and abs(dets[-1].u - u) < 4.0 and abs(dets[-1].v - v) < 4.0
    assert len(TIMES['cam_left']) == 5 and search_speed()['frames'] == 5


def test_the_learned_cue_is_timed_and_runs_on_the_hard_scene_searches_only():
    from pp_bench.vision import bench_learned_cue, format_learned_cue, learned_method
    cost = bench_learned_cue(reps=3)
    assert set(cost['sizes']) == {'480x270', '640x512'}
    assert all(0.0 < m['p50_ms'] <= m['p99_ms'] for m in cost['sizes'].values())
    assert cost['parameters'] > 1000 and '640x512' in format_learned_cue(cost)
    made = []

    def make(camera):
        made.append(learned_method('white')(camera))
        return made[-1]
    acc = bench_detector_accuracy(frames=120, seed=3, scene='hard', ball='white',
                                  extra={'learned': make})
    assert acc['methods']['learned']['visible'] == acc['methods']['ours']['visible']
    assert sum(d.learned_calls for d in made) > 0
    assert sum(d.learned_calls for d in made) <= sum(d.searches for d in made)
