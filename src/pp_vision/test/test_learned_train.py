"""Training the learned cue (torch): crops, drawn balls, targets, a short training run
exported to ONNX and read back by cv2.dnn."""

import math

import numpy as np
import pytest

from pp_vision.search import learned_train as lt
from pp_vision.search.learned_cue import FORMAT, LearnedCue, OUT_SCALE

torch = pytest.importorskip('torch')


def frame(seed):
    rng = np.random.default_rng(seed)
    return rng.integers(30, 120, (540, 960, 3)).astype(np.uint8)


def test_real_crops_put_the_ball_where_the_label_is():
    img = frame(0)
    img[300:316, 400:416] = 240         # the labelled "ball"
    crops = lt.real_crops([(img, (407.5, 307.5, 16.0, 16.0))], 40, 1, factor=4.0)
    assert crops.images.shape == (40, lt.CROP, lt.CROP, 3)
    pos = np.flatnonzero(np.isfinite(crops.centres[:, 0]))
    assert 5 < pos.size < 35
    for k in pos:
        u, v = crops.centres[k]
        iu, iv = int(round(u)), int(round(v))
        assert crops.images[k, iv, iu].mean() > 180, (k, u, v)
    for k in np.flatnonzero(np.isnan(crops.centres[:, 0])):
        assert crops.images[k].max() < 200       # no part of the bright square
    with pytest.raises(ValueError, match='no labelled frames'):
        lt.real_crops([], 3, 0)


def test_a_drawn_ball_is_centred_and_sized():
    rng = np.random.default_rng(4)
    for r in (1.5, 4.0, 9.0):
        base = np.full((96, 96, 3), 60, np.uint8)
        img, (u, v), rr = lt.paste_ball(base, rng, r)
        assert rr == r
        diff = np.abs(img.astype(int) - 60).sum(axis=2).astype(np.float64)
        gy, gx = np.mgrid[0:96, 0:96]
        cu, cv = (diff * gx).sum() / diff.sum(), (diff * gy).sum() / diff.sum()
        assert math.hypot(cu - u, cv - v) < 0.35 * r + 0.3
        assert (diff > 20).sum() >= 0.5 * math.pi * r * r


def test_targets_peak_at_the_ball_on_the_output_grid():
    crops = lt.Crops(np.zeros((2, 96, 96, 3), np.uint8),
                     np.array([[40.0, 20.0], [np.nan, np.nan]], np.float32),
                     np.array([3.0, np.nan], np.float32))
    t = lt.targets(crops)
    assert t.shape == (2, 1, 96 // OUT_SCALE, 96 // OUT_SCALE)
    iy, ix = np.unravel_index(np.argmax(t[0, 0]), t[0, 0].shape)
    assert (ix, iy) == (20, 10) and t[0, 0, iy, ix] == 1.0
    assert t[1].max() == 0.0


def test_a_short_training_exports_a_model_opencv_reads(tmp_path):
    rng = np.random.default_rng(0)
    imgs = rng.integers(40, 120, (64, 96, 96, 3)).astype(np.uint8)
    neg = lt.Crops(imgs, np.full((64, 2), np.nan, np.float32), np.full(64, np.nan, np.float32))
    crops = lt.Crops.join([neg, lt.pasted_crops(neg, 64, 1)])
    losses = []
    net = lt.train(crops, 60, 0, batch=16, progress=lambda k, loss: losses.append(loss))
    assert len(losses) == 1 and np.isfinite(losses[0])
    path = tmp_path / 'cue.onnx'
    lt.export_onnx(net, path)
    import json
    path.with_suffix('.json').write_text(json.dumps(lt.metadata(steps=60)))
    cue = LearnedCue(path)
    assert cue.meta['format'] == FORMAT
    x = crops.images[70]
    with torch.no_grad():
        ref = torch.sigmoid(net(lt.to_input(x[None]))).numpy()[0, 0]
    assert np.allclose(cue.heatmap(x), ref, atol=1e-4)


def test_hard_negatives_are_cut_where_the_network_is_wrong_and_leave_the_ball_out():
    img = frame(1)
    img[200:216, 600:616] = 240                 # the labelled ball
    box = (607.5, 207.5, 16.0, 16.0)

    def heatmap(small):
        """A network that believes in two places: the ball and a spot far from it."""
        h = np.zeros((small.shape[0] // 2, small.shape[1] // 2), np.float32)
        s = small.shape[1] / 960
        for u, v in ((607.5, 207.5), (150.0, 400.0)):
            h[int(v * s / 2), int(u * s / 2)] = 0.9
        return h
    neg = lt.hard_negatives(heatmap, [(img, box)], 30, 0)
    assert len(neg) == 30 and np.isnan(neg.centres).all()
    assert all(c.max() < 200 for c in neg.images)        # never the ball
    assert len(lt.hard_negatives(lambda s: np.zeros((s.shape[0] // 2, s.shape[1] // 2),
                                                    np.float32), [(img, box)], 10, 0)) == 0
