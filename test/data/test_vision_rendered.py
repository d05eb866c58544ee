"""The ball detector core on frames rendered by pp_sim (scene, clutter, motion blur, noise).

A root test because it needs pp_sim, which depends on pp_vision (a pp_vision test importing
pp_sim would be a cycle under colcon).
"""

import numpy as np
import pytest

from pp_sim.render import exposure_positions, Renderer, RenderConfig
from pp_vision.camera import CameraModel, intrinsic_matrix, look_at
from pp_vision.detector import BallDetector


def small_camera() -> CameraModel:
    """A 400x300 camera 2.5 m to the robot's right of the table, paper 000's focal length."""
    pos = np.array([1.2, -2.3, 1.2])
    R = look_at(pos, [1.0, 0.0, 0.15])
    return CameraModel(name='cam', frame_id='cam_optical', width=400, height=300, fps=169.0,
                       exposure=0.002, K=intrinsic_matrix(1045.0, 1049.0, 199.6, 150.3),
                       dist=(-0.08, 0.04, 0.0004, -0.0003, 0.0), R_cam_from_table=R,
                       t_cam_from_table=-R @ pos)


def test_rendered_frames_centre_within_half_a_pixel():
    cam = small_camera()
    renderer = Renderer(cam, RenderConfig(), seed=3)          # scene, clutter, noise
    det = BallDetector()
    # the camera sees the scene before the serve: no ball 10 m behind it
    empty = renderer.render(cam.center - 10.0 * cam.R_table_from_cam[:, 2])
    assert not empty.visible and not det.detect(empty.image).found
    p0, vel = np.array([1.38, -0.35, 0.2]), np.array([-6.0, 1.2, -1.0])
    n_found = 0
    for k in range(10):
        p = p0 + vel * k / cam.fps
        res = renderer.render(exposure_positions(p, vel, cam.exposure, 5))
        d = det.detect(res.image)
        if not res.visible:
            continue
        assert d.found, k
        n_found += 1
        assert np.hypot(d.u - res.center_uv[0], d.v - res.center_uv[1]) < 0.2, (k, d)
        assert d.radius == pytest.approx(res.radius_px, rel=0.15)
    assert n_found >= 6
