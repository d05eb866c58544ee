"""Tests of the ball detector core: decoding, synthetic balls, tracking, the naive baseline.

The test on frames rendered by pp_sim is test/data/test_vision_rendered.py (pp_sim depends on
pp_vision, so pp_vision's own tests do not import it)."""

import array

import cv2
import numpy as np
import pytest

from pp_vision.detector import BallDetector, Detection
from pp_vision.detector_config import DetectorConfig
from pp_vision.images import to_bgr
from pp_vision.measure import UNTRACKED_CUT_SCORE
from pp_vision.naive import detect_naive

BALL = (0, 115, 250)
GREY = (92, 96, 104)
TABLE = (105, 52, 14)


def ball_image(centres, radius=7.0, shape=(240, 320), bg=GREY, colour=BALL, streak=0.0,
               direction=(1.0, 0.0), noise=2.0, seed=0, ss=8):
    """A frame with antialiased balls (supersampled coverage), optionally motion-blurred.

    ``centres``: list of (u, v) mid-exposure centres [px]; the streak has length ``streak``
    along ``direction``.
    """
    h, w = shape
    img = np.empty((h, w, 3), np.float64)
    img[:] = bg
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    n_sub = max(1, int(np.ceil(streak)) * 2)
    offs = ((np.arange(n_sub) + 0.5) / n_sub - 0.5) * streak if streak > 0 else np.zeros(1)
    for cu, cv in centres:
        reach = radius + streak / 2 + 2
        u0, u1 = max(int(cu - reach), 0), min(int(cu + reach) + 2, w)
        v0, v1 = max(int(cv - reach), 0), min(int(cv + reach) + 2, h)
        if u1 <= u0 or v1 <= v0:
            continue
        sub = (np.arange(ss) + 0.5) / ss - 0.5
        ys = (np.arange(v0, v1)[:, None] + sub[None, :]).reshape(-1)
        xs = (np.arange(u0, u1)[:, None] + sub[None, :]).reshape(-1)
        cov = np.zeros((ys.size, xs.size))
        for o in offs:
            px, py = cu + o * d[0], cv + o * d[1]
            cov += ((xs[None, :] - px) ** 2 + (ys[:, None] - py) ** 2 <= radius ** 2)
        cov /= len(offs)
        a = cov.reshape(v1 - v0, ss, u1 - u0, ss).mean(axis=(1, 3))[:, :, None]
        img[v0:v1, u0:u1] = img[v0:v1, u0:u1] * (1 - a) + np.asarray(colour, float) * a
    if noise > 0:
        img += np.random.default_rng(seed).normal(0.0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


# ---------------------------------------------------------------------- to_bgr
def test_to_bgr_encodings():
    rng = np.random.default_rng(1)
    bgr = rng.integers(0, 256, (4, 5, 3), dtype=np.uint8)
    out = to_bgr(bgr.tobytes(), 5, 4, 'bgr8', 15)
    np.testing.assert_array_equal(out, bgr)
    out = to_bgr(bgr[:, :, ::-1].tobytes(), 5, 4, 'rgb8', 15)
    np.testing.assert_array_equal(out, bgr)
    mono = bgr[:, :, 0].copy()
    out = to_bgr(mono.tobytes(), 5, 4, 'mono8', 5)
    assert out.shape == (4, 5) and out.dtype == np.uint8
    np.testing.assert_array_equal(out, mono)
    # row padding is dropped; numpy and bytearray data are accepted
    padded = np.zeros((4, 16), np.uint8)
    padded[:, :15] = bgr.reshape(4, 15)
    out = to_bgr(padded.reshape(-1), 5, 4, 'bgr8', 16)
    np.testing.assert_array_equal(out, bgr)
    assert out.flags['C_CONTIGUOUS']
    np.testing.assert_array_equal(to_bgr(bytearray(mono.tobytes()), 5, 4, 'mono8', 5), mono)
    np.testing.assert_array_equal(to_bgr(array.array('B', mono.tobytes()), 5, 4, 'mono8', 5),
                                  mono)


@pytest.mark.parametrize('kwargs, field', [
    (dict(encoding='bgra8'), 'encoding'),
    (dict(encoding='16UC1'), 'encoding'),
    (dict(data=b'\0' * 59), 'data'),
    (dict(data=b'\0' * 61), 'data'),
    (dict(step=14), 'step'),
    (dict(width=0), 'width'),
    (dict(height=-1), 'height'),
    (dict(data=np.zeros(60, np.uint16)), 'data'),
])
def test_to_bgr_errors_name_the_field(kwargs, field):
    args = dict(data=b'\0' * 60, width=5, height=4, encoding='bgr8', step=15)
    args.update(kwargs)
    with pytest.raises(ValueError, match=f'^{field}'):
        to_bgr(**args)


# ---------------------------------------------------------------------- config
def test_config_validation_and_scaling():
    with pytest.raises(ValueError, match='max_radius'):
        DetectorConfig(min_radius=5.0, max_radius=4.0)
    with pytest.raises(ValueError, match='hsv_lower'):
        DetectorConfig(hsv_lower=(8, 100))
    with pytest.raises(ValueError, match='blur_ksize'):
        DetectorConfig(blur_ksize=4)
    half = DetectorConfig().scaled(0.5)
    assert half.min_radius == pytest.approx(DetectorConfig().min_radius / 2)
    assert half.coarse_factor == 2
    with pytest.raises(ValueError, match='image'):
        BallDetector().detect(np.zeros((10, 10, 4), np.uint8))


# ---------------------------------------------------------------------- synthetic balls
@pytest.mark.parametrize('bg', [GREY, TABLE])
@pytest.mark.parametrize('centre', [(100.3, 60.7), (211.75, 150.2)])
def test_synthetic_disc_centre_and_radius(bg, centre):
    det = BallDetector()
    # first frame: full-frame search with the colour weight (no background model yet)
    d = det.detect(ball_image([centre], bg=bg))
    assert d.found and not d.tracked
    assert np.hypot(d.u - centre[0], d.v - centre[1]) < 0.1
    assert d.radius == pytest.approx(7.0, rel=0.05)
    assert 0.5 <= d.score <= 1.0
    # next frames: tracked, with the background unmixing
    for k in range(1, 4):
        c = (centre[0] + 6.0 * k, centre[1] - 3.5 * k)
        d = det.detect(ball_image([c], bg=bg, seed=k))
        assert d.found and d.tracked
        assert np.hypot(d.u - c[0], d.v - c[1]) < 0.1
        assert d.radius == pytest.approx(7.0, rel=0.05)


def test_pixel_centre_convention():
    img = ball_image([(10.0, 20.0)], radius=5.0, shape=(40, 40), noise=0.0)
    d = BallDetector().detect(img)
    assert d.found
    assert d.u == pytest.approx(10.0, abs=0.02) and d.v == pytest.approx(20.0, abs=0.02)


def test_motion_blurred_streak_centre():
    det = BallDetector()
    for k in range(4):
        c = (80.0 + 15.0 * k, 100.0 + 4.0 * k)
        d = det.detect(ball_image([c], streak=12.0, direction=(15.0, 4.0), seed=k))
        assert d.found
        assert np.hypot(d.u - c[0], d.v - c[1]) < 0.15
        assert d.radius == pytest.approx(7.0, rel=0.1)


def test_empty_frames_find_nothing():
    det = BallDetector()
    for k in range(3):
        assert det.detect(ball_image([], seed=k)) == Detection()
    assert not det.detect(np.full((240, 320), 30, np.uint8)).found


def test_non_round_distractors_rejected():
    img = ball_image([])
    cv2.rectangle(img, (20, 30), (80, 33), BALL, -1)        # a thin bar (a cable)
    cv2.rectangle(img, (150, 100), (230, 180), BALL, -1)    # a box
    cv2.rectangle(img, (250, 20), (262, 60), BALL, -1)      # a post, 13 x 41
    det = BallDetector()
    assert not det.detect(img).found
    # with a ball beside them, the ball is the one found
    img2 = ball_image([(120.4, 200.6)])
    mask = np.any(img != ball_image([]), axis=2)
    img2[mask] = img[mask]
    d = BallDetector().detect(img2)
    assert d.found and np.hypot(d.u - 120.4, d.v - 200.6) < 0.1


def test_ball_next_to_same_coloured_box_once_background_is_known():
    def frame(c, k):
        img = ball_image([c] if c else [], seed=k)
        cv2.rectangle(img, (150, 100), (230, 180), (20, 120, 245), -1)
        if c:
            ball = ball_image([c], bg=(20, 120, 245), noise=0.0)
            near = np.hypot(*np.meshgrid(np.arange(320) - c[0], np.arange(240) - c[1])) < 10
            img[near] = np.where(img[near] == (20, 120, 245), ball[near], img[near])
        return img
    det = BallDetector()
    path = [(60.0 + 10.0 * k, 140.0) for k in range(9)]      # ends touching the box
    for k, c in enumerate(path):
        d = det.detect(frame(c, k))
        assert d.found, k
        assert np.hypot(d.u - c[0], d.v - c[1]) < 0.25, (k, d)


def test_roi_tracking_follows_and_reacquires():
    det = BallDetector()
    path = [(40.0 + 9.0 * k, 50.0 + 4.0 * k + 0.25 * k * k) for k in range(12)]
    for k, c in enumerate(path):
        d = det.detect(ball_image([c], seed=k))
        assert d.found and d.tracked == (k > 0)
        assert np.hypot(d.u - c[0], d.v - c[1]) < 0.1
    for k in range(5):                                      # lost
        assert not det.detect(ball_image([], seed=20 + k)).found
    d = det.detect(ball_image([(250.0, 60.0)], seed=30))     # elsewhere: full-frame search
    assert d.found and not d.tracked
    assert np.hypot(d.u - 250.0, d.v - 60.0) < 0.1
    d = det.detect(ball_image([(242.0, 66.0)], seed=31))
    assert d.found and d.tracked


def test_reset_forgets_the_track_and_optionally_the_background():
    det = BallDetector()
    for k in range(3):
        assert det.detect(ball_image([(60.0 + 8.0 * k, 80.0)], seed=k)).tracked == (k > 0)
    det.reset(keep_background=True)
    d = det.detect(ball_image([(84.0, 80.0)], seed=3))
    assert d.found and not d.tracked
    det.reset()
    d = det.detect(ball_image([(92.0, 80.0)], seed=4))
    assert d.found and not d.tracked and abs(d.u - 92.0) < 0.1


def test_scaled_config_for_half_resolution():
    img = ball_image([(101.2, 77.6)], radius=2.6, shape=(256, 320))
    assert not BallDetector().detect(img).found              # below the 1280x1024 min_radius
    det = BallDetector(DetectorConfig().scaled(0.5))
    d = det.detect(img)
    assert d.found and np.hypot(d.u - 101.2, d.v - 77.6) < 0.15
    d = det.detect(ball_image([(106.0, 80.1)], radius=2.6, shape=(256, 320), seed=1))
    assert d.found and d.tracked and np.hypot(d.u - 106.0, d.v - 80.1) < 0.15


def test_ball_leaving_the_image_is_followed_past_the_border():
    det = BallDetector()
    for k in range(8):
        c = (260.0 + 8.0 * k, 120.0)                          # the last ones are cut
        d = det.detect(ball_image([c], seed=k))
        assert d.found, k
        assert np.hypot(d.u - c[0], d.v - c[1]) < 0.3, (k, d)


def test_ball_entering_at_the_border_is_found_with_a_lower_score():
    det = BallDetector()
    assert not det.detect(ball_image([], seed=9)).found      # the scene, before the ball
    for k, c in enumerate([(150.0, 2.5), (147.0, 14.0)]):
        d = det.detect(ball_image([c], streak=6.0, direction=(-3.0, 11.5), seed=k))
        assert d.found
        assert np.hypot(d.u - c[0], d.v - c[1]) < (1.5 if k == 0 else 0.15), (k, d)
        assert (d.score <= UNTRACKED_CUT_SCORE) == (k == 0)


def test_mono_images():
    img = ball_image([(70.3, 90.6)], bg=(40, 40, 40), colour=(230, 230, 230))[:, :, 0].copy()
    d = BallDetector().detect(img)
    assert d.found and np.hypot(d.u - 70.3, d.v - 90.6) < 0.1
    assert detect_naive(img).found


# ---------------------------------------------------------------------- per-frame shortcuts
def _scene_patch(shape, seed, gain=1.0):
    """A noisy textured background, the same frame with two balls and a dark smear, at
    ``gain``: (frame, background)."""
    rng = np.random.default_rng(seed)
    h, w = shape
    bg = cv2.resize((110 + 60 * rng.random((h // 6 + 1, w // 6 + 1, 3))).astype(np.uint8),
                    (w, h), interpolation=cv2.INTER_LINEAR)
    img = bg.astype(np.float64) * gain + rng.normal(0.0, 3.0, bg.shape)
    img = np.clip(img, 0, 255).astype(np.uint8)
    for k in range(2):
        cv2.circle(img, (int(rng.uniform(0, w)), int(rng.uniform(0, h))), 9,
                   BALL if k else (225, 232, 238), -1, cv2.LINE_AA)
    cv2.line(img, (0, 0), (w - 1, h - 1), (30, 30, 30), 5)
    return img, bg


@pytest.mark.parametrize('options', [
    {}, dict(min_shading=0.3, max_colour_residual=0.4),
    dict(min_shading=0.3, max_colour_residual=0.4, brightness_saturation=40.0,
         ball_bgr=(225, 232, 238)),
    dict(highlight_correction=False, max_colour_residual=0.4)])
def test_windows_unmixed_on_their_changed_pixels_only_get_the_same_weights(options,
                                                                           monkeypatch):
    from pp_vision import colour
    cm = colour.ColourModel(DetectorConfig(**options))
    monkeypatch.setattr(colour, 'GATED_PIXELS', 1)        # every window, small ones too
    for k, shape in enumerate([(3, 3), (5, 7), (38, 38), (65, 67), (37, 200), (3, 1500)]):
        img, bg = _scene_patch(shape, k)
        gbg = cv2.convertScaleAbs(bg, alpha=1.04)
        for patch, back in ((img, bg), (img[:, 1:], bg[:, :-1]), (img, gbg)):
            whole = cm._unmix(patch, back)          # every pixel, as for a small window
            assert np.array_equal(cm.unmixing_weights(patch, back), whole)
    # nothing past the gate: no weight at all
    assert not cm.unmixing_weights(bg, bg).any()


def test_coarse_colour_mask_of_the_changed_samples_only():
    from pp_vision.colour import ColourModel
    rng = np.random.default_rng(3)
    for cfg in (DetectorConfig(), DetectorConfig(hsv_lower=(170, 80, 80),
                                                 hsv_upper=(10, 255, 255))):
        cm = ColourModel(cfg)
        small = cv2.GaussianBlur(rng.integers(0, 256, (60, 80, 3), np.uint8), (5, 5), 1.5)
        for share in (0.0, 0.02, 0.5, 1.0):
            where = ((rng.random((60, 80)) < share) * 255).astype(np.uint8)
            assert np.array_equal(cm.coarse_mask_where(small, where),
                                  cv2.bitwise_and(cm.coarse_mask(small), where))


def test_background_caches_follow_every_write():
    from pp_vision.background import BackgroundModel
    from pp_vision.colour import SUM_CHANNELS
    from pp_vision.measure import Blob

    def changed(bg, small, f, gate, gain):
        # the definition: the background subsampled now, compared at the gain
        hs, ws = small.shape[:2]
        ref = cv2.resize(bg.image[:hs * f, :ws * f], (ws, hs), interpolation=cv2.INTER_NEAREST)
        st = cv2.resize(bg.state[:hs * f, :ws * f], (ws, hs), interpolation=cv2.INTER_NEAREST)
        if gain != 1.0:
            ref = cv2.convertScaleAbs(ref, alpha=gain)
        out = cv2.compare(cv2.transform(cv2.absdiff(small, ref), SUM_CHANNELS), gate,
                          cv2.CMP_GT)
        out[st == 0] = 255
        return out

    def gain_of(bg, image):
        g = bg._grid
        cur = image[g].sum(axis=2, dtype=np.float32)
        ref = bg.image[g].sum(axis=2, dtype=np.float32)
        ok = (ref > bg.GAIN_MIN_LEVEL) & (bg.state[g] > 0)
        if np.count_nonzero(ok) < 16:
            return 1.0
        ratio = cur[ok] / ref[ok]
        return float(np.partition(ratio, ratio.size // 2)[ratio.size // 2])

    rng = np.random.default_rng(4)
    first, _ = _scene_patch((240, 320), 0)
    bg = BackgroundModel(first, [(100, 60, 140, 90), (0, 200, 30, 240), (290, 0, 320, 20)])
    for step in range(40):
        frame, _ = _scene_patch((240, 320), step + 1, gain=rng.uniform(0.95, 1.05))
        gain = bg.estimate_gain(frame)
        assert gain == gain_of(bg, frame)
        for f in (2, 4):
            small = cv2.resize(frame[:240 // f * f, :320 // f * f], (320 // f, 240 // f),
                               interpolation=cv2.INTER_NEAREST)
            for gate in (30.0, 29.9999999, 30.5, 255.0, 300.0):
                assert np.array_equal(bg.changed(small, f, gate, gain),
                                      changed(bg, small, f, gate, gain))
        for _ in range(5):
            x0, y0 = int(rng.integers(0, 300)), int(rng.integers(0, 220))
            x1, y1 = x0 + int(rng.integers(1, 60)), y0 + int(rng.integers(1, 60))
            assert bg.known(x0, y0, x1, y1) == bool(bg.state[y0:y1, x0:x1].min() > 0)
        assert bg._unknown == np.count_nonzero(bg.state == 0)
        u, v = rng.uniform(0, 320), rng.uniform(0, 240)
        box = (int(u) - 8, int(v) - 8, int(u) + 9, int(v) + 9)
        kind = step % 3
        if kind == 0:
            bg.roll(frame, 16, gain, [box])
        elif kind == 1:
            bg.update(frame, Blob(u, v, 7.0, 3.0, 1.0, box, np.zeros((1, 1), np.float32),
                                  False), step % 6 == 1, gain)
        else:
            bg.absorb(frame, box, gain)
    assert bg._unknown == np.count_nonzero(bg.state == 0)


# ---------------------------------------------------------------------- naive pipeline
@pytest.mark.parametrize('roi', [None, (50, 40, 200, 150)])
def test_naive_matches_its_definition(roi):
    cfg = DetectorConfig()
    img = ball_image([(100.3, 80.7), (160.0, 120.0)])
    cv2.rectangle(img, (0, 200), (30, 239), BALL, -1)
    x, y = (0, 0) if roi is None else roi[:2]
    sub = img if roi is None else img[y:y + roi[3], x:x + roi[2]]
    mask = cv2.inRange(cv2.cvtColor(cv2.GaussianBlur(sub, (5, 5), 0), cv2.COLOR_BGR2HSV),
                       cfg.hsv_lower, cfg.hsv_upper)
    k = np.ones((3, 3), np.uint8)
    mask = cv2.dilate(cv2.erode(mask, k), k)
    vs, us = np.nonzero(mask)
    d = detect_naive(img, cfg, roi)
    assert d.found and not d.tracked
    assert d.u == pytest.approx(x + us.mean(), abs=1e-9)
    assert d.v == pytest.approx(y + vs.mean(), abs=1e-9)
    assert d.radius == pytest.approx(np.sqrt(us.size / np.pi))
    assert not detect_naive(ball_image([])).found
    assert not detect_naive(img, cfg, (400, 400, 20, 20)).found
