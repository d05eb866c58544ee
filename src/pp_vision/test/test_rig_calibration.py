"""Tests of the rig calibration cores (pp_vision.calibration.rig_calibration, table_calibration)
and the rig file's calibration metadata, on boards drawn here with OpenCV and on exact projections
(the rendered end-to-end check is test/cli/test_calibrate_cli.py and `pp bench calibration`)."""

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from pp_vision.camera import CameraModel, intrinsic_matrix
from pp_vision.rig import load_rig, rig_from_dict, rig_to_dict, save_rig
from pp_vision.calibration.rig_calibration import (
    BoardSpec, calibrate_corners, calibrate_intrinsics, find_corners, parse_board)
from pp_vision.calibration.table_calibration import (
    BoardPlacement, BoardView, points_from_dict, read_points_file, rotation_error_deg,
    solve_extrinsics, stereo_check, TABLE_FEATURES)

RIGS = Path(__file__).resolve().parents[3] / 'config' / 'rigs'
BOARD = BoardSpec(13, 9, 0.06)


def _camera(width=640, height=480, f=600.0, dist=(0.0,) * 5):
    return CameraModel(name='cam', frame_id='cam_optical', width=width, height=height,
                       fps=100.0, exposure=0.002,
                       K=intrinsic_matrix(f, f * 1.002, width / 2 - 3.0, height / 2 + 2.0),
                       dist=dist, R_cam_from_table=np.eye(3), t_cam_from_table=np.zeros(3))


def _poses(cam, n, seed, board=BOARD):
    """Board poses (R, t) in the camera frame, wholly in view."""
    rng = np.random.default_rng(seed)
    obj = board.object_points()
    c = obj.mean(axis=0)
    out = []
    while len(out) < n:
        rvec = rng.normal(0.0, 0.45, 3)
        R = cv2.Rodrigues(rvec)[0]
        depth = rng.uniform(0.9, 1.4) * cam.fx * 0.9 / cam.width
        t = np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.1, 0.1), depth]) - R @ c
        pc = obj @ R.T + t
        if np.all(pc[:, 2] > 0) and cam.in_view(pc, margin=30).all() and R[2, 2] > 0.3:
            out.append((R, t))
    return out


def _project(cam, R, t, pts):
    pc = pts @ R.T + t
    return cam.normalized_to_pixels(cam.distort_normalized(pc[:, :2] / pc[:, 2:3]))


def _draw(cam, board, R, t, blur=0.0):
    """A board image by a homography (undistorted camera): 20 px per square, white margin."""
    ppm = 20.0 / board.square
    W, H = (board.cols + 2) * 20, (board.rows + 2) * 20
    tex = np.full((H, W), 220, np.uint8)
    for i in range(board.cols):
        for j in range(board.rows):
            if (i + j) % 2 == 0:
                tex[(j + 1) * 20:(j + 2) * 20, (i + 1) * 20:(i + 2) * 20] = 30
    # texture pixel (centre convention) -> board metres: corner (0, 0) at texel (40, 40)
    S = np.array([[1 / ppm, 0, -(2 * 20 - 0.5) / ppm], [0, 1 / ppm, -(2 * 20 - 0.5) / ppm],
                  [0, 0, 1]])
    Hm = cam.K @ np.column_stack([R[:, 0], R[:, 1], t]) @ S
    img = cv2.warpPerspective(tex, Hm, (cam.width, cam.height), flags=cv2.INTER_AREA,
                              borderValue=120)
    if blur:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    return img


def test_board_spec():
    b = parse_board('13x9', 0.06)
    assert b.pattern == (12, 8) and b.label == '13x9'
    obj = b.object_points()
    assert obj.shape == (96, 3)
    assert obj[1].tolist() == [0.06, 0.0, 0.0] and obj[12].tolist() == [0.0, 0.06, 0.0]
    for bad in ('13', '13x', 'ax9', '2x9'):
        with pytest.raises(ValueError, match='--board'):
            parse_board(bad, 0.06)
    with pytest.raises(ValueError, match='square'):
        parse_board('13x9', -1.0)


def test_calibrate_corners_recovers_the_camera():
    cam = _camera(1280, 1024, 1045.0, (-0.085, 0.045, 0.0004, -0.0003, 0.0))
    rng = np.random.default_rng(1)
    corners = [_project(cam, R, t, BOARD.object_points()) + rng.normal(0, 0.3, (96, 2))
               for R, t in _poses(cam, 20, seed=2)]
    rms, K, dist, std, per = calibrate_corners(corners, BOARD, (cam.width, cam.height))
    assert abs(K[0, 0] / cam.fx - 1) < 0.005 and abs(K[1, 1] / cam.fy - 1) < 0.005
    assert math.hypot(K[0, 2] - cam.cx, K[1, 2] - cam.cy) < 3.0
    assert rms == pytest.approx(0.3 * math.sqrt(2), rel=0.15)
    assert len(per) == 20 and np.all(std > 0)


def test_intrinsics_from_drawn_boards_with_rejections():
    cam = _camera()
    poses = _poses(cam, 8, seed=4)
    images = [(f'v{k}.png', _draw(cam, BOARD, R, t)) for k, (R, t) in enumerate(poses)]
    images.append(('blurred.png', _draw(cam, BOARD, *poses[0], blur=3.0)))
    images.append(('blank.png', np.full((480, 640), 100, np.uint8)))
    images.append(('broken.png', None))
    images.append(('small.png', np.zeros((100, 100), np.uint8)))
    res = calibrate_intrinsics(images, BOARD)
    reasons = {r.name: r.reason for r in res.images}
    assert reasons['blurred.png'].startswith('blurred: edge width')
    assert reasons['blank.png'] == 'board not found'
    assert reasons['broken.png'] == 'not a readable image'
    assert reasons['small.png'] == 'size 100x100 differs from 640x480'
    assert len(res.used) == 8 and all(math.isfinite(r.rms_px) for r in res.used)
    assert abs(res.K[0, 0] / cam.fx - 1) < 0.005
    assert math.hypot(res.K[0, 2] - cam.cx, res.K[1, 2] - cam.cy) < 3.0
    # the corners are where the homography puts them
    R, t = poses[1]
    found = find_corners(images[1][1], BOARD.pattern)
    truth = _project(cam, R, t, BOARD.object_points())
    err = min(np.abs(found - truth).max(), np.abs(found[::-1] - truth).max())
    assert err < 0.15


def test_intrinsics_errors():
    cam = _camera()
    with pytest.raises(ValueError, match=r'0 usable board images of 2, need at least 5 '
                                         r'\(board not found: 2\)'):
        calibrate_intrinsics([('a', np.full((480, 640), 100, np.uint8))] * 2, BOARD)
    small = BoardSpec(9, 7, 0.06)
    images = [(f'v{k}', _draw(cam, small, R, t))
              for k, (R, t) in enumerate(_poses(cam, 2, seed=5, board=small))]
    with pytest.raises(ValueError, match='--board 13x9: the image shows a 9x7 board'):
        calibrate_intrinsics(images, BOARD)


@pytest.fixture(scope='module')
def rig():
    return load_rig(RIGS / 'paper000.yaml')


def test_extrinsics_exact(rig):
    cam = rig['cam_right']
    seen = cam.in_view(np.array(list(TABLE_FEATURES.values())))
    pts = {k: cam.project(np.array([v]))[0]
           for (k, v), s in zip(TABLE_FEATURES.items(), seen) if s}
    res = solve_extrinsics(cam, pts, TABLE_FEATURES)
    assert np.linalg.norm(res.position - cam.center) < 1e-6
    assert rotation_error_deg(res.R_table_from_cam, cam.R_table_from_cam) < 1e-5
    assert res.rms_px < 1e-6 and res.n_points == len(pts)
    with pytest.raises(ValueError, match='cam_right: sees 3 known table points, need at '
                                         'least 6'):
        solve_extrinsics(cam, dict(list(pts.items())[:3]), TABLE_FEATURES)
    with pytest.raises(ValueError, match="unknown feature 'sofa'"):
        solve_extrinsics(cam, {'sofa': (1.0, 2.0), **pts}, TABLE_FEATURES)


@pytest.mark.parametrize('flip', ['none', 'reversed', 'mirrored'])
def test_board_corner_order_resolved(rig, flip):
    cam = rig['cam_aux']
    place = BoardPlacement('near', (0.25, -0.24, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    table_pts = place.table_points(BOARD.object_points())
    grid = cam.project(table_pts).reshape(8, 12, 2)
    grid = {'none': grid, 'reversed': grid[::-1, ::-1], 'mirrored': grid[:, ::-1]}[flip]
    view = BoardView('near', table_pts, grid.reshape(-1, 2), BOARD.pattern)
    res = solve_extrinsics(cam, {}, TABLE_FEATURES, [view],
                           nominal_center=cam.center + [0.1, -0.05, 0.05])
    assert np.linalg.norm(res.position - cam.center) < 1e-6
    assert res.boards_rms_px['near'] < 1e-6 and res.n_points == 96


def test_stereo_check_exact(rig):
    pts = {}
    for n, cam in rig.cameras.items():
        xyz = np.array(list(TABLE_FEATURES.values()))
        seen = cam.in_view(xyz)
        pts[n] = {k: tuple(cam.project(np.array([v]))[0])
                  for (k, v), s in zip(TABLE_FEATURES.items(), seen) if s}
    check = stereo_check(rig.cameras, pts, TABLE_FEATURES)
    assert len(check.errors_mm) == len(TABLE_FEATURES)
    assert check.max_mm < 1e-6
    assert sorted(check.cameras['end_robot_center']) == ['cam_aux', 'cam_left', 'cam_right']


def test_points_file_formats(tmp_path):
    y = tmp_path / 'p.yaml'
    y.write_text(yaml.safe_dump({
        'points': {'cam_left': {'corner_robot_left': [10.0, 20.0], 'marker': [1, 2]}},
        'features': {'marker': [0.5, 0.1, 0.0]}, 'check': ['marker'],
        'boards': {'near': {'origin': [0.25, -0.24, 0.0], 'x_axis': [2.0, 0.0, 0.0],
                            'y_axis': [0.0, 1.0, 0.0]}}}))
    pf = read_points_file(y)
    assert pf.points['cam_left']['marker'] == (1.0, 2.0)
    assert pf.features['marker'] == (0.5, 0.1, 0.0) and pf.check == ['marker']
    assert pf.boards['near'].x_axis == (1.0, 0.0, 0.0)           # normalised
    c = tmp_path / 'p.csv'
    c.write_text('camera,feature,u,v,x,y,z\ncam_left,corner_robot_left,10,20,,,\n'
                 'cam_left,marker,1,2,0.5,0.1,0.0\n')
    pc = read_points_file(c)
    assert pc.points == pf.points and pc.features['marker'] == (0.5, 0.1, 0.0)
    bad = [({'points': {'cam': {'nope': [1, 2]}}}, 'points.cam.nope: unknown feature'),
           ({'points': {'cam': {'corner_robot_left': [1]}}}, 'expected 2 finite numbers'),
           ({'pointz': {}}, 'pointz: unknown key'),
           ({'boards': {'b': {'origin': [0, 0, 0], 'x_axis': [1, 0, 0],
                              'y_axis': [1, 0, 0]}}}, 'must be perpendicular'),
           ({'check': ['nope']}, 'check: expected a list of known features')]
    for data, message in bad:
        with pytest.raises(ValueError, match=message):
            points_from_dict(data, 'p.yaml')
    with pytest.raises(FileNotFoundError, match='no such file'):
        read_points_file(tmp_path / 'none.yaml')


def test_rig_calibration_metadata_round_trip(rig, tmp_path):
    meta = {'intrinsics': {'date': '2026-12-15T12:00:00Z', 'images': 28, 'rejected': 2,
                           'rms_px': 0.21, 'max_image_rms_px': 0.3, 'board': '13x9',
                           'square': 0.06},
            'extrinsics': {'date': '2026-12-15T12:10:00Z', 'points': 107, 'rms_px': 0.3,
                           'max_error_px': 0.9, 'features': ['corner_robot_left'],
                           'boards': ['near']}}
    new = rig.with_camera(rig['cam_left'], meta)
    path = tmp_path / 'rig.yaml'
    save_rig(new, path)
    back = load_rig(path)
    assert back.camera_calibration == {'cam_left': meta}
    assert np.allclose(back['cam_left'].project(np.array([[1.0, 0.2, 0.1]])),
                       rig['cam_left'].project(np.array([[1.0, 0.2, 0.1]])))
    data = rig_to_dict(back)
    data['calibration'] = {'stereo': {'date': 'x', 'points': 9, 'cameras': ['cam_left'],
                                      'mean_error_mm': 2.0, 'max_error_mm': 4.0}}
    assert rig_from_dict(data).calibration['stereo']['points'] == 9
    assert 'calibration' not in rig_to_dict(rig)['cameras']['cam_left']   # none: none written
    for where, bad, message in [
            ('camera', {'intrinsics': {'rms_px': -1.0}}, 'intrinsics.rms_px: must be >= 0'),
            ('camera', {'intrinsics': {'colour': 1}}, 'intrinsics.colour: unknown field'),
            ('camera', {'stereo': {}}, 'calibration.stereo: unknown field'),
            ('camera', {'extrinsics': {'points': 1.5}}, 'expected an integer >= 0'),
            ('rig', {'stereo': {'cameras': 'cam_left'}}, 'expected a list of names')]:
        d = rig_to_dict(rig)
        if where == 'camera':
            d['cameras']['cam_left']['calibration'] = bad
        else:
            d['calibration'] = bad
        with pytest.raises(ValueError, match=message):
            rig_from_dict(d)
    stranger = CameraModel(name='cam_x', frame_id='x', width=10, height=10, fps=1.0,
                           exposure=0.1, K=np.eye(3), dist=np.zeros(5),
                           R_cam_from_table=np.eye(3), t_cam_from_table=np.zeros(3))
    with pytest.raises(ValueError, match='cameras.cam_x: not in the rig'):
        rig.with_camera(stranger)
