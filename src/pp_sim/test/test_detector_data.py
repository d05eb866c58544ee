"""Rendered crops for the learned ball heatmap (pp_sim.detector_data)."""

import numpy as np
import pytest

from pp_sim import detector_data
from pp_sim.detector_data import EDGE_MARGIN, RADIUS_RANGE, rendered_crops

CROP = 64
N = 40


@pytest.fixture(scope='module')
def crops():
    return rendered_crops(N, seed=11, crop=CROP)


def _contrast(img: np.ndarray, u: float, v: float, r: float) -> float:
    """Colour difference between the disc of radius ``r`` at (u, v) and the ring around it."""
    yy, xx = np.mgrid[0:img.shape[0], 0:img.shape[1]]
    d = np.hypot(xx - u, yy - v)
    disc = d <= max(r - 0.5, 0.8)
    ring = (d > r + 1.5) & (d < r + 4.0)
    return float(np.linalg.norm(img[disc].mean(axis=0) - img[ring].mean(axis=0)))


def test_shapes_and_types(crops):
    assert crops['images'].shape == (N, CROP, CROP, 3)
    assert crops['images'].dtype == np.uint8
    assert crops['centres'].shape == (N, 2) and crops['centres'].dtype == np.float32
    assert crops['radii'].shape == (N,) and crops['radii'].dtype == np.float32
    assert len(crops['colour']) == N
    assert set(crops['colour']) <= {'white', 'orange'}


def test_positive_share_and_labels_agree(crops):
    pos = np.isfinite(crops['centres'][:, 0])
    assert np.array_equal(pos, np.isfinite(crops['centres'][:, 1]))
    assert np.array_equal(pos, np.isfinite(crops['radii']))
    assert abs(pos.mean() - 0.7) <= 0.05
    r = crops['radii'][pos]
    assert np.all(r >= RADIUS_RANGE[0] - 0.05) and np.all(r <= RADIUS_RANGE[1] + 0.05)
    # the whole disc at least EDGE_MARGIN inside the crop
    c = crops['centres'][pos]
    assert np.all(c - r[:, None] >= EDGE_MARGIN - 1e-3)
    assert np.all(c + r[:, None] <= CROP - 1 - EDGE_MARGIN + 1e-3)


def test_labelled_centre_is_on_the_ball(crops):
    # the labelled disc stands out from its ring more than the same disc moved off the ball
    rng = np.random.default_rng(0)
    pos = np.flatnonzero(np.isfinite(crops['centres'][:, 0]))
    wins = 0
    for i in pos:
        img = crops['images'][i].astype(np.float32)
        (u, v), r = crops['centres'][i], crops['radii'][i]
        here = _contrast(img, u, v, r)
        others = []
        for ang in rng.uniform(0.0, 2.0 * np.pi, size=4):
            step = (2.0 * r + 3.0) * np.array([np.cos(ang), np.sin(ang)])
            p = np.array([u, v]) + step
            if np.any(p < 0) or np.any(p > CROP - 1):
                p = np.array([u, v]) - step
            others.append(_contrast(img, p[0], p[1], r))
        wins += here > max(others)
    assert wins >= 0.85 * len(pos)


def test_same_seed_same_crops():
    a = rendered_crops(8, seed=12, crop=48, ball='white')
    b = rendered_crops(8, seed=12, crop=48, ball='white')
    assert np.array_equal(a['images'], b['images'])
    np.testing.assert_array_equal(a['centres'], b['centres'])
    np.testing.assert_array_equal(a['radii'], b['radii'])
    assert a['colour'] == b['colour'] == ['white'] * 8


def _disc_frame(height, width, u, v, r, level=60.0, ball=220.0):
    """A grey frame with an antialiased bright disc of radius ``r`` at (u, v) [px]."""
    k = 4
    yy, xx = np.mgrid[0:height * k, 0:width * k]
    inside = np.hypot((xx + 0.5) / k - 0.5 - u, (yy + 0.5) / k - 0.5 - v) <= r
    cover = inside.reshape(height, k, width, k).mean(axis=(1, 3))
    img = level + (ball - level) * cover
    return np.repeat(np.rint(img)[:, :, None], 3, axis=2).astype(np.uint8)


@pytest.mark.parametrize('shape, centre, crop', [
    ((512, 640), (301.3, 200.7), 96),      # the part under the window resized
    ((130, 150), (20.2, 30.6), 128),       # the frame smaller than the crop: reflected
])
def test_cut_puts_the_label_on_the_disc(shape, centre, crop):
    r, level = 4.0, 60.0
    img = _disc_frame(*shape, *centre, r, level)
    rng = np.random.default_rng(1)
    reach = r
    done = 0
    for _ in range(60):
        got = detector_data._cut(img, np.array(centre), r, reach, True, crop, rng)
        if got is None:
            continue
        window, c, rc = got
        assert window.shape == (crop, crop, 3)
        w = np.clip(window[:, :, 0].astype(float) - level, 0.0, None)
        yy, xx = np.mgrid[0:crop, 0:crop]
        centroid = np.array([(w * xx).sum(), (w * yy).sum()]) / w.sum()
        np.testing.assert_allclose(centroid, c, atol=0.15)
        # one disc only (no reflected copy): its area matches the labelled radius
        r_area = np.sqrt(w.sum() / (220.0 - level) / np.pi)
        assert abs(r_area - rc) <= 0.1 * rc + 0.1
        done += 1
        neg = detector_data._cut(img, np.array(centre), r, reach, False, crop, rng)
        if neg is not None:
            assert neg[0].max() <= level + 1 and np.all(np.isnan(neg[1]))
    assert done >= 30


@pytest.mark.parametrize('kwargs, match', [
    (dict(n=0), '^n:'),
    (dict(crop=31), '^crop:'),
    (dict(ball='red'), '^ball:'),
    (dict(positive_share=1.5), '^positive_share:'),
    (dict(seed=-1), '^seed:'),
])
def test_bad_arguments_are_refused(kwargs, match):
    args = dict(n=4, seed=0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        rendered_crops(**args)


def test_non_integer_count_is_refused():
    with pytest.raises(TypeError, match='^n:'):
        rendered_crops(2.5, seed=0)
