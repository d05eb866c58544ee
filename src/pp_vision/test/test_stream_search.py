"""The cluttered-frame search on a stream: the track's window, the running background's
motion term against a static look-alike, confirmation, and bad settings and frames."""

import math

import cv2
import numpy as np
import pytest

from pp_vision.search.candidates import BallSearch
from pp_vision.search.presets import preset
from pp_vision.search.stream_search import StreamSearch, StreamSettings

BALL = (222.0, 230.0, 236.0)


def background(seed=0):
    """A 640x480 cluttered scene (a white wall, a white line, coloured boxes), fixed."""
    rng = np.random.default_rng(seed)
    img = rng.normal(120, 10, (480, 640, 3)).clip(0, 255).astype(np.float32)
    cv2.rectangle(img, (0, 0), (220, 180), (236, 238, 240), -1)
    cv2.line(img, (0, 470), (250, 300), (240, 240, 240), 3)
    for _ in range(6):
        x, y = int(rng.integers(240, 600)), int(rng.integers(0, 120))
        cv2.rectangle(img, (x, y), (x + 40, y + 60), [float(c) for c in rng.integers(0, 255, 3)],
                      -1)
    return img


def with_ball(img, u, v, radius=11, colour=BALL, noise_seed=None):
    """``img`` with a soft-edged ball of ``colour`` at (u, v) and fresh sensor noise."""
    cover = np.zeros(img.shape[:2], np.float32)
    cv2.circle(cover, (int(round(u)), int(round(v))), radius, 1.0, -1, cv2.LINE_AA)
    cover = cv2.GaussianBlur(cover, (0, 0), 1.5)[..., None]
    out = img * (1.0 - cover) + np.array(colour, np.float32) * cover
    if noise_seed is not None:
        out = out + np.random.default_rng(noise_seed).normal(0.0, 2.0, out.shape)
    return out


def frame(img):
    return np.clip(img, 0, 255).astype(np.uint8)


def path(k):
    """The ball's centre in frame k: across the scene, 14 px a frame, falling."""
    return 300.0 + 14.0 * k, 200.0 + 6.0 * k + 0.4 * k * k


def test_window_search_finds_what_the_full_search_finds():
    img = frame(with_ball(background(), 420.3, 333.7))
    search = BallSearch(preset('white'))
    full = search.search(img)[0]
    win = search.search(img, (350, 270, 491, 401))[0]
    assert math.hypot(full.u - 420.3, full.v - 333.7) < 0.5
    assert math.hypot(win.u - full.u, win.v - full.v) < 0.3
    assert win.score == pytest.approx(full.score, abs=0.05)
    assert search.search(img, (0, 0, 5, 5)) == []          # too small to search


def test_the_stream_is_tracked():
    bg = background()
    stream = StreamSearch(preset('white'))
    dets = [stream.detect(frame(with_ball(bg, *path(k), noise_seed=k))) for k in range(14)]
    for k, d in enumerate(dets):
        u, v = path(k)
        assert d.found and math.hypot(d.u - u, d.v - v) < 1.0, k
    assert not dets[0].tracked and all(d.tracked for d in dets[1:])
    assert stream.tracking and stream.has_background


def test_a_static_look_alike_is_dropped_and_the_ball_found():
    """A white disc stuck on the scene (a ball-sized sticker) is what a single frame finds;
    once the track has stood still for static_frames, or the background has taken it in,
    it is no longer reported, and the ball is found when it comes."""
    bg = with_ball(background(), 520.0, 420.0, radius=11, colour=(226.0, 233.0, 238.0))
    stream = StreamSearch(preset('white'))
    empty = [stream.detect(frame(bg + np.random.default_rng(k).normal(0, 2.0, bg.shape)))
             for k in range(12)]
    assert empty[0].found and math.hypot(empty[0].u - 520.0, empty[0].v - 420.0) < 1.0
    settings = StreamSettings()
    assert not any(d.found for d in empty[settings.static_frames - 1:])
    dets = [stream.detect(frame(with_ball(bg, *path(k), noise_seed=100 + k)))
            for k in range(8)]
    for k, d in enumerate(dets):
        u, v = path(k)
        assert d.found and math.hypot(d.u - u, d.v - v) < 1.0, k


def test_a_new_track_is_reported_once_confirmed():
    bg = background()
    stream = StreamSearch(preset('white'), StreamSettings(confirm_frames=3))
    found = [stream.detect(frame(with_ball(bg, *path(k), noise_seed=k))).found
             for k in range(6)]
    assert found == [False, False, True, True, True, True]


def test_the_single_frame_search_without_a_background():
    bg = background()
    stream = StreamSearch(preset('white'), StreamSettings(background_frames=0))
    for k in range(10):
        d = stream.detect(frame(with_ball(bg, *path(k), noise_seed=k)))
        assert d.found
    assert not stream.has_background


@pytest.mark.parametrize('field, value', [
    ('background_frames', 2), ('background_every', 0), ('track_gate', 0.0),
    ('track_min_score', 1.0), ('max_coast', -1), ('static_px', -1.0), ('confirm_frames', 0)])
def test_bad_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=f'^{field}: out of range'):
        StreamSettings(**{field: value})


def test_mono_frames_are_refused():
    stream = StreamSearch(preset('white'))
    with pytest.raises(ValueError, match='needs colour'):
        stream.detect(np.zeros((480, 640), np.uint8))
