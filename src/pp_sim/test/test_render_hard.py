"""The harder rendered scene: white ball, moving people, gloss, exposure changes, JPEG."""

import dataclasses

import numpy as np
import pytest

from pp_common.config import config_path
from pp_sim import distractors, scene
from pp_sim.render import BALL_WHITE_BGR, hard_scene, no_ball_path, RenderConfig, Renderer
from pp_vision.rig import load_rig

SCALE = 0.25            # 320x256: fast enough for every case below


@pytest.fixture(scope='module')
def cam():
    return load_rig(str(config_path('rigs/paper000.yaml')))['cam_left']


def _quiet(**kw):
    """The harder scene without noise, compression and exposure changes (exact comparisons)."""
    base = dict(scale=SCALE, noise_sigma=0.0, jpeg_quality=0, gain_drift=0.0, gain_step=0.0)
    base.update(kw)
    return hard_scene('white', **base)


def test_options_are_off_by_default():
    cfg = RenderConfig()
    assert cfg.people == () and cfg.extra_objects == () and cfg.table_gloss == 0.0
    assert cfg.jpeg_quality == 0 and cfg.gain_drift == 0.0 and cfg.gain_step == 0.0
    assert scene.SceneConfig().table_gloss == 0.0 and scene.SceneConfig().extra_objects == ()


def test_hard_scene_settings_and_errors():
    white = hard_scene('white')
    assert white.ball_bgr == BALL_WHITE_BGR and white.people == distractors.HARD_PEOPLE
    assert white.extra_objects == scene.HARD_OBJECTS and white.jpeg_quality > 0
    assert hard_scene('orange').ball_bgr == RenderConfig().ball_bgr
    with pytest.raises(ValueError, match='ball'):
        hard_scene('purple')
    for key, bad in (('jpeg_quality', 101), ('table_gloss', 1.5), ('gain_step', -0.1),
                     ('gain_drift_period', 0.0)):
        with pytest.raises(ValueError, match=key):
            RenderConfig(**{key: bad})


def test_people_move_and_only_they_change(cam):
    r = Renderer(cam, _quiet(), seed=0)
    a = r.render(no_ball_path(r.camera), t=0.0).image.astype(int)
    b = r.render(no_ball_path(r.camera), t=0.4).image.astype(int)
    still = Renderer(cam, _quiet(people=()), seed=0).render(no_ball_path(r.camera)).image
    changed = np.any(a != b, axis=2)
    assert changed.sum() > 200                      # arms, rackets, walking people
    # every change is where a person is in one of the two frames
    person = np.any(a != still, axis=2) | np.any(b != still, axis=2)
    assert not np.any(changed & ~person)


def test_people_are_hidden_behind_nearer_scenery(cam):
    r = Renderer(cam, _quiet(), seed=0)
    far = distractors.Person(x=3.6, y=0.0, height=1.75)
    img = r.background.copy()
    distractors.draw_people(img, r.camera, [far], 0.0, r.vignette, r._depth)
    drawn = np.any(img != r.background, axis=2)
    img2 = r.background.copy()
    distractors.draw_people(img2, r.camera, [far], 0.0, r.vignette, None)
    drawn_no_depth = np.any(img2 != r.background, axis=2)
    assert drawn.sum() > 50
    assert drawn.sum() < drawn_no_depth.sum()       # the table hides the legs
    assert not np.any(drawn & ~drawn_no_depth)


def test_table_gloss_brightens_only_the_table(cam):
    matte = Renderer(cam, _quiet(people=(), table_gloss=0.0), seed=0).background.astype(int)
    gloss = Renderer(cam, _quiet(people=()), seed=0).background.astype(int)
    d = (gloss - matte).sum(axis=2)
    assert d.min() >= 0 and d.max() > 60            # lamp reflections on the playing surface
    assert (d > 0).mean() < 0.3


def test_exposure_follows_the_gain(cam):
    cfg = _quiet(people=(), gain_drift=0.04, gain_step=0.06)
    r = Renderer(cam, cfg, seed=3)
    ref = Renderer(cam, _quiet(people=()), seed=3).render(no_ball_path(r.camera)).image
    gains = []
    for t in (0.1, 1.0, 1.6, 3.2, 4.7):
        res = r.render(no_ball_path(r.camera), t=t)
        assert res.info['gain'] == pytest.approx(r.gain(t))
        mid = (ref > 30) & (ref < 200)
        ratio = np.median(res.image[mid].astype(float) / ref[mid])
        assert ratio == pytest.approx(r.gain(t), abs=0.01)
        gains.append(r.gain(t))
    assert max(gains) - min(gains) > 0.02           # it does change over the sequence
    assert all(0.9 < g < 1.11 for g in gains)


def test_jpeg_compression_is_lossy_but_close(cam):
    raw = Renderer(cam, _quiet(people=()), seed=0).render(np.array([1.5, 0.1, 0.3])).image
    jpg = Renderer(cam, _quiet(people=(), jpeg_quality=85), seed=0).render(
        np.array([1.5, 0.1, 0.3])).image
    diff = np.abs(raw.astype(int) - jpg.astype(int))
    assert diff.max() > 0 and diff.mean() < 3.0


def test_white_ball_is_white(cam):
    r = Renderer(cam, dataclasses.replace(_quiet(people=()), scale=0.5), seed=0)
    res = r.render(np.array([1.5, 0.1, 0.3]))
    u, v = (int(round(x)) for x in res.center_uv)
    b, g, rr = (int(x) for x in res.image[v, u])
    assert min(b, g, rr) > 140 and max(b, g, rr) - min(b, g, rr) < 40
