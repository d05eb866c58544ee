"""Tests of the numpy camera model against OpenCV and against its own inverse."""

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from pp_vision.camera import (
    CameraModel, intrinsic_matrix, look_at, quaternion_to_rotation, rotation_to_quaternion)

DISTORTIONS = [
    (0.0, 0.0, 0.0, 0.0, 0.0),
    (-0.085, 0.045, 0.0004, -0.0003, 0.0),
    (-0.11, 0.07, 0.0002, -0.0004, -0.01),
    (0.12, -0.05, -0.001, 0.0015, 0.01),
]
#: OpenCV's rational model (k1 k2 p1 p2 k3 k4 k5 k6): mild, the large coefficients an
#: OpenCV rational calibration typically gives, a pure denominator, a barrel lens
RATIONAL = [
    (-0.1, 0.05, 0.0004, -0.0003, 0.01, 0.02, -0.01, 0.005),
    (2.07, 0.61, -0.0003, 0.0002, 0.005, 2.4, 1.2, 0.08),
    (0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0),
    (-0.18, 0.04, 0.0006, -0.0004, 0.002, 0.12, 0.01, 0.0),
]
REFERENCE = Path(__file__).parent / 'data' / 'camera_plumb_bob_reference.json'


def make_camera(dist=DISTORTIONS[1], position=(0.3, -2.5, 2.0), target=(1.4, 0.0, 0.1),
                width=1280, height=1024) -> CameraModel:
    """A 1280x1024 camera in the style of paper 000's right camera."""
    R = look_at(position, target)
    return CameraModel(
        name='cam', frame_id='cam_optical', width=width, height=height, fps=169.0,
        exposure=0.002, K=intrinsic_matrix(1043.25, 1049.55, 633.45, 562.0), dist=dist,
        R_cam_from_table=R, t_cam_from_table=-R @ np.asarray(position, float))


def table_points(n: int = 400, seed: int = 0) -> np.ndarray:
    """Random points in the table-tennis flight volume [m]."""
    rng = np.random.default_rng(seed)
    return rng.uniform([-0.2, -0.9, 0.0], [2.9, 0.9, 0.6], size=(n, 3))


@pytest.mark.parametrize('dist', DISTORTIONS + RATIONAL)
def test_project_matches_cv2(dist):
    cam = make_camera(dist)
    pts = table_points()
    rvec, _ = cv2.Rodrigues(cam.R_cam_from_table)
    ref, _ = cv2.projectPoints(pts, rvec, cam.t_cam_from_table, cam.K, np.asarray(dist))
    np.testing.assert_allclose(cam.project(pts), ref.reshape(-1, 2), atol=1e-8)


def test_project_single_point_and_behind_camera():
    cam = make_camera()
    target_uv = cam.project([1.4, 0.0, 0.1])
    assert target_uv.shape == (1, 2)
    behind = cam.center + (cam.center - np.array([1.4, 0.0, 0.1]))
    uv = cam.project(np.stack([behind, [1.4, 0.0, 0.1]]))
    assert np.all(np.isnan(uv[0])) and np.all(np.isfinite(uv[1]))
    assert cam.in_front(np.stack([behind, [1.4, 0.0, 0.1]])).tolist() == [False, True]
    assert not cam.in_view(behind)[0]


def test_look_at_axes():
    pos, tgt = np.array([0.3, -2.5, 2.0]), np.array([1.4, 0.0, 0.1])
    R = look_at(pos, tgt)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[2], (tgt - pos) / np.linalg.norm(tgt - pos))
    cam = make_camera(DISTORTIONS[0], pos, tgt)
    c, above = cam.project(np.stack([tgt, tgt + [0.0, 0.0, 0.3]]))
    np.testing.assert_allclose(c, [cam.cx, cam.cy], atol=1e-9)
    assert above[1] < c[1]          # up in the world is up in the image
    with pytest.raises(ValueError, match='up'):
        look_at([0.0, 0.0, 2.0], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match='target'):
        look_at([1.0, 0.0, 2.0], [1.0, 0.0, 2.0])


def test_center_and_quaternion_round_trip():
    cam = make_camera()
    np.testing.assert_allclose(cam.center, [0.3, -2.5, 2.0], atol=1e-12)
    q = rotation_to_quaternion(cam.R_table_from_cam)
    np.testing.assert_allclose(quaternion_to_rotation(q), cam.R_table_from_cam, atol=1e-12)
    rng = np.random.default_rng(3)
    for _ in range(20):
        R, _ = cv2.Rodrigues(rng.normal(size=3) * 2.0)
        np.testing.assert_allclose(quaternion_to_rotation(rotation_to_quaternion(R)), R,
                                   atol=1e-12)


@pytest.mark.parametrize('dist', DISTORTIONS + RATIONAL)
def test_undistort_matches_cv2(dist):
    cam = make_camera(dist)
    rng = np.random.default_rng(1)
    uv = rng.uniform([0.0, 0.0], [cam.width - 1, cam.height - 1], size=(300, 2))
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-14)
    ref = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, np.asarray(dist), criteria=crit)
    np.testing.assert_allclose(cam.undistort_pixels(uv), ref.reshape(-1, 2), atol=1e-9)
    ref_px = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, np.asarray(dist), P=cam.K,
                                 criteria=crit)
    np.testing.assert_allclose(cam.undistort_pixels(uv, normalized=False),
                               ref_px.reshape(-1, 2), atol=1e-6)


@pytest.mark.parametrize('dist', DISTORTIONS + RATIONAL)
def test_undistort_round_trip(dist):
    cam = make_camera(dist)
    pts = table_points()
    pc = cam.to_camera(pts)
    xy = cam.undistort_pixels(cam.project(pts))
    np.testing.assert_allclose(xy, pc[:, :2] / pc[:, 2:], atol=1e-11)
    uv = cam.project(pts)
    np.testing.assert_allclose(cam.normalized_to_pixels(cam.distort_normalized(xy)), uv,
                               atol=1e-8)


@pytest.mark.parametrize('dist', DISTORTIONS + RATIONAL)
def test_ray_passes_through_point(dist):
    cam = make_camera(dist)
    pts = table_points()
    origin, dirs = cam.ray(cam.project(pts))
    np.testing.assert_allclose(origin, cam.center)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-12)
    v = pts - origin
    miss = np.linalg.norm(v - np.sum(v * dirs, axis=1, keepdims=True) * dirs, axis=1)
    assert miss.max() < 1e-6
    assert np.all(np.sum(v * dirs, axis=1) > 0.0)


def _silhouette_radius(cam: CameraModel, point: np.ndarray, radius: float) -> float:
    """Equal-area radius [px] of the projected tangent cone of a sphere, by polygon area."""
    c = point - cam.center
    d = np.linalg.norm(c)
    axis = c / d
    e1 = np.cross(axis, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    alpha = np.arcsin(radius / d)
    phi = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    rays = (np.cos(alpha) * axis[None, :] + np.sin(alpha) * (
        np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2))
    uv = cam.project(cam.center + rays)
    x, y = uv[:, 0], uv[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))
    return float(np.sqrt(area / np.pi))


@pytest.mark.parametrize('point', [(1.4, 0.0, 0.1), (-0.2, 0.9, 0.6), (2.9, -0.9, 0.0),
                                   (0.2, -0.5, 0.3)])
def test_apparent_radius_matches_silhouette(point):
    cam = make_camera(DISTORTIONS[2])
    p = np.asarray(point, float)
    r = cam.apparent_radius(p)[0]
    assert r == pytest.approx(_silhouette_radius(cam, p, 0.02), rel=0.01)
    assert cam.apparent_radius(p, radius=0.04)[0] == pytest.approx(2 * r, rel=0.01)


def test_scaled_camera_projects_consistently():
    cam = make_camera()
    half = cam.scaled(0.5)
    assert (half.width, half.height) == (640, 512)
    pts = table_points(50)
    np.testing.assert_allclose(half.project(pts), (cam.project(pts) + 0.5) * 0.5 - 0.5,
                               atol=1e-9)
    np.testing.assert_allclose(half.center, cam.center)


@pytest.mark.parametrize('field,value,match', [
    ('width', 0, 'width'),
    ('fps', -1.0, 'fps'),
    ('exposure', 0.01, 'exposure'),
    ('K', np.eye(2), 'K'),
    ('dist', [0.0, 0.0, 0.0], 'dist'),
    ('dist', [0.0] * 6, 'dist: expected 5'),
    ('dist', [0.0, 0.0, 0.0, 0.0, 0.0, math.inf, 0.0, 0.0], 'dist'),
    ('R_cam_from_table', np.diag([1.0, 1.0, -1.0]), 'R_cam_from_table'),
    ('t_cam_from_table', [0.0, np.nan, 0.0], 't_cam_from_table'),
    ('pixel_noise', -0.1, 'pixel_noise'),
    ('frame_id', '', 'frame_id'),
])
def test_validation_names_field(field, value, match):
    kwargs = dict(name='cam', frame_id='cam_optical', width=640, height=480, fps=169.0,
                  exposure=0.002, K=intrinsic_matrix(500.0, 500.0, 319.5, 239.5),
                  dist=[0.0] * 5, R_cam_from_table=np.eye(3), t_cam_from_table=[0.0, 0.0, 1.0])
    kwargs[field] = value
    with pytest.raises(ValueError, match=match):
        CameraModel(**kwargs)


def test_ray_one_is_ray_for_one_pixel():
    """The fusion's single-pixel back-projection (plain floats) gives ray's numbers."""
    from pp_common.config import config_path
    from pp_vision.rig import load_rig
    rng = np.random.default_rng(4)
    for cam in load_rig(config_path('rigs/paper000.yaml')).cameras.values():
        uv = rng.uniform([0.0, 0.0], [cam.width, cam.height], (200, 2))
        center, dirs = cam.ray(uv)
        for (u, v), d in zip(uv, dirs):
            c1, d1 = cam.ray_one(float(u), float(v))
            assert np.allclose(c1, center, rtol=0.0, atol=1e-12)
            assert np.allclose(d1, d, rtol=0.0, atol=1e-12)
            assert abs(np.linalg.norm(d1) - 1.0) < 1e-12


def test_distortion_model_names():
    assert make_camera(DISTORTIONS[1]).distortion_model == 'plumb_bob'
    assert make_camera(RATIONAL[0]).distortion_model == 'rational_polynomial'
    assert make_camera(RATIONAL[0]).scaled(0.5).dist.tolist() == list(RATIONAL[0])


@pytest.mark.parametrize('dist', DISTORTIONS + RATIONAL)
def test_distortion_jacobian_matches_differences(dist):
    cam = make_camera(dist)
    pc = cam.to_camera(table_points(100))
    xy = pc[:, :2] / pc[:, 2:]
    a, b, c, d = cam._distortion_jacobian(xy)
    h = 1e-6
    dx = (cam.distort_normalized(xy + [h, 0.0]) - cam.distort_normalized(xy - [h, 0.0])) / (2 * h)
    dy = (cam.distort_normalized(xy + [0.0, h]) - cam.distort_normalized(xy - [0.0, h])) / (2 * h)
    np.testing.assert_allclose(np.stack([a, c], axis=1), dx, atol=1e-8)
    np.testing.assert_allclose(np.stack([b, d], axis=1), dy, atol=1e-8)
    one = np.array([cam.distort_one(float(x), float(y)) for x, y in xy])
    np.testing.assert_allclose(one[:, :2], cam.distort_normalized(xy), rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(one[:, 2:], np.stack([a, b, d], axis=1), rtol=0.0, atol=1e-14)


@pytest.mark.parametrize('dist', RATIONAL)
def test_rational_ray_one_and_apparent_radius(dist):
    cam = make_camera(dist)
    rng = np.random.default_rng(5)
    uv = rng.uniform([0.0, 0.0], [cam.width, cam.height], (100, 2))
    _, dirs = cam.ray(uv)
    for (u, v), d in zip(uv, dirs):
        assert np.allclose(cam.ray_one(float(u), float(v))[1], d, rtol=0.0, atol=1e-12)
    p = np.array([1.4, 0.0, 0.1])
    assert cam.apparent_radius(p)[0] == pytest.approx(_silhouette_radius(cam, p, 0.02),
                                                      rel=0.01)


def test_rational_monotonic_limit():
    """The valid zone ends where the radius stops growing or the denominator reaches 0."""
    assert make_camera(RATIONAL[0])._r2_max == math.inf
    folding = make_camera((0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0))   # r / (1 + 0.5 r^2)
    assert folding._r2_max == pytest.approx(2.0, abs=0.01)
    pole = make_camera((0.0, 0.0, 0.0, 0.0, 0.0, -0.5, 0.0, 0.0))     # r / (1 - 0.5 r^2)
    assert pole._r2_max == pytest.approx(2.0, abs=0.01)
    far = np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]])                 # r2 = 0 and 4
    cam = CameraModel(name='c', frame_id='c_optical', width=10000, height=10000, fps=100.0,
                      exposure=0.001, K=intrinsic_matrix(100.0, 100.0, 4999.5, 4999.5),
                      dist=pole.dist, R_cam_from_table=np.eye(3), t_cam_from_table=np.zeros(3))
    assert cam.in_view(far).tolist() == [True, False]


def test_plumb_bob_numbers_are_unchanged():
    """The 5-coefficient model reproduces its reference numbers bit for bit."""
    doc = json.loads(REFERENCE.read_text())
    for ref in doc['cameras']:
        cam = CameraModel(name='cam', frame_id='cam_optical', width=1280, height=1024,
                          fps=169.0, exposure=0.002, K=ref['K'], dist=ref['dist'],
                          R_cam_from_table=ref['R_cam_from_table'],
                          t_cam_from_table=ref['t_cam_from_table'])
        pts, uv = np.array(ref['points']), np.array(ref['pixels'])
        assert cam.distortion_model == 'plumb_bob'
        assert cam._r2_max == (math.inf if ref['r2_max'] is None else ref['r2_max'])
        assert np.array_equal(cam.project(pts), ref['project'])
        assert np.array_equal(cam.undistort_pixels(uv), ref['undistort_pixels'])
        assert np.array_equal([cam.ray_one(float(u), float(v))[1] for u, v in uv[:6]],
                              ref['ray_one'])
        assert np.array_equal(cam.apparent_radius(pts), ref['apparent_radius'])
        assert np.array_equal(cam._distortion_jacobian(cam.undistort_pixels(uv)),
                              ref['jacobian'])
        assert np.array_equal(cam.scaled(0.5).project(pts), ref['scaled_project'])
