"""Tests of the simulated camera image: ball geometry, blur, visibility, determinism."""

import numpy as np
import pytest

from pp_common.config import find_config_file
from pp_sim import scene
from pp_sim.render import (
    BACKGROUND_PLAIN, exposure_positions, Renderer, RenderConfig)
from pp_vision.camera import CameraModel, intrinsic_matrix, look_at
from pp_vision.rig import load_rig

PLAIN = dict(background=BACKGROUND_PLAIN, noise_sigma=0.0, vignetting=0.0)


def side_camera(dist=(-0.1, 0.05, 0.0005, -0.0004, 0.0), width=320, height=256) -> CameraModel:
    """A small camera 2.5 m to the robot's right looking across the table."""
    pos = np.array([1.0, -2.5, 0.3])
    R = look_at(pos, [1.0, 0.0, 0.3])
    return CameraModel(name='cam', frame_id='cam_optical', width=width, height=height,
                       fps=169.0, exposure=0.004, K=intrinsic_matrix(640.0, 642.0, 161.2, 126.9),
                       dist=dist, R_cam_from_table=R, t_cam_from_table=-R @ pos)


def ball_alpha(res, renderer, colour) -> np.ndarray:
    """Per-pixel ball coverage from an unshaded render over a plain background."""
    bg = renderer.background.astype(float)
    diff = res.image.astype(float) - bg
    ref = np.asarray(colour, float) - bg[0, 0]
    return np.clip(diff @ ref / (ref @ ref), 0.0, 1.0)


def centroid(weight: np.ndarray) -> np.ndarray:
    v, u = np.indices(weight.shape)
    return np.array([np.sum(u * weight), np.sum(v * weight)]) / np.sum(weight)


def test_center_is_projection_of_mid_exposure():
    cam = side_camera()
    r = Renderer(cam, RenderConfig(**PLAIN))
    pos = exposure_positions([1.1, 0.2, 0.35], [-8.0, 1.0, 2.0], cam.exposure, 5)
    res = r.render(pos)
    np.testing.assert_allclose(res.center_uv, cam.project([1.1, 0.2, 0.35])[0], atol=1e-9)
    assert res.visible and not res.occluded
    assert res.radius_px == pytest.approx(cam.apparent_radius([1.1, 0.2, 0.35])[0])
    assert res.image.shape == (256, 320, 3) and res.image.dtype == np.uint8


@pytest.mark.parametrize('point', [(1.0, 0.0, 0.3), (1.37, 0.3, 0.42), (0.6, -0.45, 0.15),
                                   (1.5, 0.7, 0.2)])
def test_static_ball_centroid_matches_projection(point):
    cam = side_camera()
    cfg = RenderConfig(shading=False, **PLAIN)
    r = Renderer(cam, cfg)
    res = r.render(np.asarray(point))
    alpha = ball_alpha(res, r, cfg.ball_bgr)
    assert np.linalg.norm(centroid(alpha) - res.center_uv) < 0.3
    # Rendered area agrees with the camera model's apparent radius.
    assert np.sqrt(alpha.sum() / np.pi) == pytest.approx(res.radius_px, rel=0.03)


def test_shaded_ball_mask_centroid():
    cam = side_camera()
    cfg = RenderConfig(**PLAIN)
    r = Renderer(cam, cfg)
    res = r.render(np.array([1.2, 0.1, 0.25]))
    diff = np.abs(res.image.astype(int) - r.background.astype(int)).sum(axis=2)
    mask = (diff > 40).astype(float)
    assert np.linalg.norm(centroid(mask) - res.center_uv) < 0.5
    ball = res.image[diff > 40].astype(float)
    assert np.all(ball[:, 2] > ball[:, 0])            # orange: red over blue


@pytest.mark.parametrize('speed', [3.0, 8.0, 15.0])
def test_blur_streak_matches_speed_times_exposure(speed):
    cam = side_camera()
    cfg = RenderConfig(shading=False, **PLAIN)
    r = Renderer(cam, cfg)
    p = np.array([1.0, 0.0, 0.3])
    depth = cam.to_camera(p)[0, 2]
    expected = cam.fx * speed * cam.exposure / depth
    res = r.render(exposure_positions(p, [speed, 0.0, 0.0], cam.exposure, 2))
    assert res.blur_px == pytest.approx(expected, rel=0.02)
    # A box of length L convolved with a disc: var_u = r^2 / 4 + L^2 / 12.
    alpha = ball_alpha(res, r, cfg.ball_bgr)
    u = np.indices(alpha.shape)[1]
    mu = np.sum(u * alpha) / alpha.sum()
    var = np.sum((u - mu) ** 2 * alpha) / alpha.sum()
    length = np.sqrt(12.0 * (var - res.radius_px ** 2 / 4.0))
    assert length == pytest.approx(expected, rel=0.05, abs=0.3)
    # The streak keeps the ball's total coverage.
    assert np.sqrt(alpha.sum() / np.pi) == pytest.approx(res.radius_px, rel=0.03)


def test_invisible_behind_camera_and_outside_image():
    cam = side_camera()
    r = Renderer(cam, RenderConfig(**PLAIN))
    behind = r.render(np.array([1.0, -3.0, 0.3]))
    assert not behind.visible and np.all(np.isnan(behind.center_uv))
    assert np.array_equal(behind.image, r.background)
    outside = r.render(np.array([3.5, 0.0, 0.3]))
    assert not outside.visible and outside.center_uv[0] > cam.width
    assert np.array_equal(outside.image, r.background)
    # Half out of the image: drawn where it overlaps, but the centre is outside.
    uv_edge = cam.project([1.0, 0.0, 0.3])[0]
    _, d = cam.ray([[-1.0, uv_edge[1]]])
    edge = cam.center + 2.5 * d[0]
    res = r.render(edge)
    assert not res.visible and not np.array_equal(res.image, r.background)


def test_occluded_under_table_and_dimmed_behind_net():
    pos = np.array([0.3, -1.5, 0.45])
    R = look_at(pos, [1.6, 0.0, 0.05])
    cam = CameraModel(name='c', frame_id='c_optical', width=320, height=256, fps=169.0,
                      exposure=0.002, K=intrinsic_matrix(300.0, 300.0, 159.5, 127.5),
                      dist=[0.0] * 5, R_cam_from_table=R, t_cam_from_table=-R @ pos)
    r = Renderer(cam, RenderConfig(**PLAIN))
    under = r.render(np.array([1.0, 0.0, -0.1]))
    assert under.occluded and not under.visible
    assert np.array_equal(under.image, r.background)
    behind_net = r.render(np.array([1.55, 0.0, 0.04]))
    free = Renderer(cam, RenderConfig(occlusion=False, **PLAIN)).render(
        np.array([1.55, 0.0, 0.04]))
    assert behind_net.visible and not behind_net.occluded
    d_net = np.abs(behind_net.image.astype(int) - r.background).sum()
    d_free = np.abs(free.image.astype(int) - r.background).sum()
    assert d_net == pytest.approx(0.55 * d_free, rel=0.1)


def test_deterministic_with_seed():
    cam = side_camera()
    cfg = RenderConfig(background=BACKGROUND_PLAIN, noise_sigma=3.0)
    pos = exposure_positions([1.0, 0.1, 0.3], [-5.0, 0.0, 1.0], cam.exposure, 2)
    a = [Renderer(cam, cfg, seed=4).render(pos).image for _ in range(1)]
    ra, rb, rc = Renderer(cam, cfg, seed=4), Renderer(cam, cfg, seed=4), Renderer(cam, cfg, 5)
    for _ in range(3):
        ia, ib, ic = ra.render(pos).image, rb.render(pos).image, rc.render(pos).image
        assert np.array_equal(ia, ib)
        assert not np.array_equal(ia, ic)
    assert np.array_equal(a[0], Renderer(cam, cfg, seed=4).render(pos).image)
    noise = ra.render(np.array([1.0, -3.0, 0.3])).image.astype(float) - ra.background
    assert np.std(noise) == pytest.approx(3.0, rel=0.1)


def test_scaled_rendering_and_out_buffer():
    cam = side_camera(width=640, height=512)
    r = Renderer(cam, RenderConfig(scale=0.5, **PLAIN))
    assert r.background.shape == (256, 320, 3)
    out = np.zeros_like(r.background)
    res = r.render(np.array([1.0, 0.2, 0.3]), out=out)
    assert res.image is out
    np.testing.assert_allclose(res.center_uv,
                               (cam.project([1.0, 0.2, 0.3])[0] + 0.5) * 0.5 - 0.5, atol=1e-9)


def test_scene_background_draws_table_where_geometry_says():
    rig = load_rig(find_config_file('rigs/paper000.yaml'))
    cam = rig['cam_aux']
    r = Renderer(cam, RenderConfig(scale=0.25, noise_sigma=0.0))
    bg = r.background.astype(int)
    small = r.camera
    # Inside the robot's half (away from lines): table blue; on the floor beside it: not.
    u, v = np.rint(small.project([[0.4, 0.35, 0.0], [0.4, -1.4, -0.76]])).astype(int)
    assert bg[u[1], u[0], 0] > bg[u[1], u[0], 2] + 40
    assert not bg[v[1], v[0], 0] > bg[v[1], v[0], 2] + 40
    # The white side line is bright along its length.
    line = small.project([[x, scene.TABLE_HALF_WIDTH - 0.01, 0.0] for x in (0.3, 0.6, 0.9)])
    for uu, vv in np.rint(line).astype(int):
        assert bg[vv - 1:vv + 2, uu - 1:uu + 2].sum(axis=2).max() > 400
    res = r.render(np.array([0.4, 0.35, 0.2]))
    assert res.visible


def test_config_validation_names_field():
    with pytest.raises(ValueError, match='noise_sigma'):
        RenderConfig(noise_sigma=-1.0)
    with pytest.raises(ValueError, match='ball_bgr'):
        RenderConfig(ball_bgr=(0, 0, 300))
    with pytest.raises(ValueError, match='background'):
        RenderConfig(background='sky')
    with pytest.raises(ValueError, match='positions_over_exposure'):
        Renderer(side_camera(), RenderConfig(**PLAIN)).render(np.zeros((2, 2)))


def test_balls_that_cover_no_pixel_are_culled_without_changing_any_image(monkeypatch):
    """A ball near the camera plane and off to the side projects far outside the image
    with an enormous bound (seconds a frame to draw, seen in the load run); the cull by
    angle skips it. Every image, in view, at the edges, near the camera or off to the side,
    is the same as without the cull."""
    cam = side_camera()
    r = Renderer(cam, RenderConfig(**PLAIN))
    near_plane = cam.center + np.array([0.5, 0.05, 0.0])      # 0.05 m in front, 84 deg off
    c = cam.to_camera(near_plane[None])
    assert c[0, 2] > 0.02 and not r._may_cover(c, 0.02)[0]
    rng = np.random.default_rng(3)
    border = np.concatenate([np.stack([rng.uniform(0, cam.width, 20),
                                       rng.choice([-0.5, cam.height - 0.5], 20)], axis=1),
                             np.stack([rng.choice([-0.5, cam.width - 0.5], 20),
                                       rng.uniform(0, cam.height, 20)], axis=1)])
    _, rays = cam.ray(border)
    edges = (cam.center + rng.uniform(0.3, 3.0, (40, 1)) * rays
             + rng.uniform(-0.03, 0.03, (40, 3)))                          # at the edges
    starts = np.concatenate([
        cam.center + rng.uniform([-1.0, 0.03, -1.0], [1.0, 0.3, 1.0], (40, 3)),   # close
        rng.uniform([0.0, -1.5, 0.0], [2.5, 1.0, 1.0], (40, 3)),                  # in view
        edges])
    velocities = rng.uniform(-15.0, 15.0, (len(starts), 3))
    paths = [exposure_positions(p, v, cam.exposure, 5) for p, v in zip(starts, velocities)]
    culled = [r.render(p).image for p in paths]
    monkeypatch.setattr(Renderer, '_may_cover', lambda self, c, rad: np.ones(len(c), bool))
    uncut = [Renderer(cam, RenderConfig(**PLAIN)).render(p).image for p in paths]
    assert sum(not np.array_equal(a, r.background) for a in uncut) >= 30
    assert all(np.array_equal(a, b) for a, b in zip(culled, uncut))
