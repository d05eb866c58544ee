"""Tests of the ROS calibration files (pp_vision.calibration.camera_info): a hand-written file in
the camera_calibration format, the round trip through the rig's cameras, the one-line refusal of
each bad file, and the rational model of an imported camera against OpenCV."""

import copy
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from pp_common.config import config_path
from pp_vision.calibration.camera_info import (
    camera_info_from_dict, camera_with_info, CameraInfoData, from_camera, read_camera_info_yaml,
    write_camera_info_yaml)
from pp_vision.rig import load_rig

HAND_WRITTEN = Path(__file__).parent / 'data' / 'cam_right_camera_info.yaml'
RATIONAL_D = (2.07, 0.61, -0.0003, 0.0002, 0.005, 2.4, 1.2, 0.08)


@pytest.fixture(scope='module')
def rig():
    return load_rig(config_path('rigs/paper000.yaml'))


@pytest.fixture
def hand_dict():
    return yaml.safe_load(HAND_WRITTEN.read_text())


def _assert_pose_kept(new, old):
    assert np.array_equal(new.R_cam_from_table, old.R_cam_from_table)
    assert np.array_equal(new.t_cam_from_table, old.t_cam_from_table)
    assert (new.name, new.frame_id, new.fps, new.exposure, new.pixel_noise) == (
        old.name, old.frame_id, old.fps, old.exposure, old.pixel_noise)


def test_hand_written_file_is_read_value_by_value():
    info = read_camera_info_yaml(HAND_WRITTEN)
    assert info.camera_name == 'cam_right'
    assert (info.width, info.height) == (1280, 1024)
    assert info.distortion_model == 'plumb_bob'
    assert info.k == (1046.71234, 0.0, 631.20418, 0.0, 1051.0883, 559.87021, 0.0, 0.0, 1.0)
    assert info.d == (-0.0912, 0.0518, 0.00041, -0.00035, -0.0047)
    assert info.r == (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    assert info.p == (1021.33862, 0.0, 630.1157, 0.0, 0.0, 1038.90405, 558.41876, 0.0,
                      0.0, 0.0, 1.0, 0.0)
    assert all(isinstance(v, float) for v in info.k + info.d + info.r + info.p)


def test_hand_written_file_into_a_rig_camera(rig):
    old = rig['cam_right']
    new = camera_with_info(old, read_camera_info_yaml(HAND_WRITTEN))
    assert (new.fx, new.fy, new.cx, new.cy) == (1046.71234, 1051.0883, 631.20418, 559.87021)
    assert new.dist.tolist() == [-0.0912, 0.0518, 0.00041, -0.00035, -0.0047]
    assert (new.width, new.height) == (1280, 1024)
    _assert_pose_kept(new, old)
    assert new.R_cam_from_table is not old.R_cam_from_table


def test_flow_and_block_lists_read_the_same(tmp_path, hand_dict):
    path = tmp_path / 'flow.yaml'
    path.write_text(yaml.safe_dump(hand_dict, default_flow_style=True))
    assert read_camera_info_yaml(path) == read_camera_info_yaml(HAND_WRITTEN)


@pytest.mark.parametrize('name', ['cam_right', 'cam_left', 'cam_aux'])
def test_round_trip_rig_camera_file_camera(rig, tmp_path, name):
    cam = rig[name]
    info = from_camera(cam)
    assert info.k == tuple(cam.K.reshape(-1)) and info.d == tuple(cam.dist)
    assert info.r == tuple(np.eye(3).reshape(-1))
    assert np.array_equal(np.array(info.p).reshape(3, 4), np.hstack([cam.K, np.zeros((3, 1))]))
    path = tmp_path / f'{name}.yaml'
    write_camera_info_yaml(info, path)
    again = read_camera_info_yaml(path)
    assert again == info
    other = rig['cam_left' if name != 'cam_left' else 'cam_right'].scaled(0.5)
    new = camera_with_info(other, again)
    assert np.array_equal(new.K, cam.K) and np.array_equal(new.dist, cam.dist)
    assert (new.width, new.height) == (cam.width, cam.height)
    _assert_pose_kept(new, other)


def test_written_file_has_camera_info_manager_layout(rig, tmp_path):
    path = tmp_path / 'cam.yaml'
    write_camera_info_yaml(from_camera(rig['cam_right']), path)
    text = path.read_text()
    keys = [line.split(':')[0] for line in text.splitlines() if not line.startswith(' ')]
    assert keys == ['image_width', 'image_height', 'camera_name', 'camera_matrix',
                    'distortion_model', 'distortion_coefficients', 'rectification_matrix',
                    'projection_matrix']
    assert 'camera_matrix:\n  rows: 3\n  cols: 3\n  data: [1043.25281, 0.0, 633.44849,' in text
    assert 'distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [' in text


def test_rational_camera_round_trip_and_opencv(rig, tmp_path):
    """An 8-coefficient file gives a camera that projects and undistorts as OpenCV does."""
    base = rig['cam_right']
    info = CameraInfoData(camera_name='cam_right', width=1280, height=1024,
                          distortion_model='rational_polynomial', d=RATIONAL_D, k=from_camera(
                              base).k, r=from_camera(base).r, p=from_camera(base).p)
    path = tmp_path / 'rational.yaml'
    write_camera_info_yaml(info, path)
    assert 'cols: 8' in path.read_text()
    cam = camera_with_info(base, read_camera_info_yaml(path))
    assert cam.distortion_model == 'rational_polynomial'
    assert from_camera(cam) == info
    pts = np.random.default_rng(2).uniform([-0.2, -0.9, 0.0], [2.9, 0.9, 0.6], (300, 3))
    rvec, _ = cv2.Rodrigues(cam.R_cam_from_table)
    ref, _ = cv2.projectPoints(pts, rvec, cam.t_cam_from_table, cam.K, np.array(RATIONAL_D))
    np.testing.assert_allclose(cam.project(pts), ref.reshape(-1, 2), atol=1e-8)
    uv = np.random.default_rng(3).uniform([0.0, 0.0], [1279.0, 1023.0], (300, 2))
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-14)
    ref = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, np.array(RATIONAL_D), criteria=crit)
    np.testing.assert_allclose(cam.undistort_pixels(uv), ref.reshape(-1, 2), atol=1e-9)


def test_plumb_bob_camera_unchanged_through_a_file(rig, tmp_path):
    """A 5-coefficient camera read back from its file projects bit for bit as before."""
    cam = rig['cam_left']
    path = tmp_path / 'cam.yaml'
    write_camera_info_yaml(from_camera(cam), path)
    again = camera_with_info(cam, read_camera_info_yaml(path))
    pts = np.random.default_rng(4).uniform([-0.2, -0.9, 0.0], [2.9, 0.9, 0.6], (200, 3))
    assert again.distortion_model == 'plumb_bob'
    assert np.array_equal(again.project(pts), cam.project(pts))


def test_optional_keys_and_four_coefficients(hand_dict):
    for key in ('camera_name', 'distortion_model', 'rectification_matrix',
                'projection_matrix'):
        del hand_dict[key]
    hand_dict['distortion_coefficients'] = {'rows': 1, 'cols': 4,
                                            'data': [-0.1, 0.05, 0.001, 0.002]}
    info = camera_info_from_dict(hand_dict)
    assert info.camera_name == '' and info.distortion_model == 'plumb_bob'
    assert info.d == (-0.1, 0.05, 0.001, 0.002, 0.0)
    assert info.r == (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    assert info.p == info.k[:3] + (0.0,) + info.k[3:6] + (0.0,) + info.k[6:] + (0.0,)


def test_stereo_rectification_is_kept(hand_dict):
    c, s = np.cos(0.01), np.sin(0.01)
    hand_dict['rectification_matrix']['data'] = [c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c]
    hand_dict['projection_matrix']['data'][3] = -64.5          # Tx = -fx' * baseline
    info = camera_info_from_dict(hand_dict)
    assert info.r[2] == s and info.p[3] == -64.5


def _set(key, value, index=None):
    """A change of the hand-written file: ``key`` (``a.b`` for a nested one) set to
    ``value``, or item ``index`` of its list; ``value`` None deletes it."""
    def change(d):
        *path, last = key.split('.')
        for k in path:
            d = d[k]
        if index is not None:
            d[last][index] = value
        elif value is None:
            del d[last]
        else:
            d[last] = value
    return change


BAD = [
    (_set('image_width', None), 'image_width: missing'),
    (_set('image_width', 0), 'image_width: expected a positive integer, got 0'),
    (_set('image_height', '1024'), "image_height: expected a positive integer, got '1024'"),
    (_set('camera_matrix', None), 'camera_matrix: missing'),
    (_set('camera_name', 12), 'camera_name: expected a string, got 12'),
    (_set('distortion_model', 'equidistant'),
     "distortion_model: 'equidistant' is not supported (plumb_bob, rational_polynomial)"),
    (_set('distortion_coefficient', [0.0]), 'distortion_coefficient: unknown key (allowed: '),
    (_set('camera_matrix.data', [1000.0, 0, 640, 0, 1000, 512, 0, 0]),
     'camera_matrix.data: expected 9 numbers, got 8'),
    (_set('camera_matrix.rows', 4), 'camera_matrix.rows: expected 3, got 4'),
    (_set('camera_matrix.cols', None), 'camera_matrix.cols: missing'),
    (_set('camera_matrix.size', 9), 'camera_matrix.size: unknown key (allowed: rows, cols, '),
    (_set('camera_matrix', [1000.0, 0, 640, 0, 1000, 512, 0, 0, 1]),
     'camera_matrix: expected a mapping of rows, cols and data, got list'),
    (_set('camera_matrix.data', 0.0, 8), 'camera_matrix.data[8]: expected 1 (K is [fx, s, '),
    (_set('camera_matrix.data', 3.0, 3), 'camera_matrix.data[3]: expected 0 (K is [fx, s, '),
    (_set('camera_matrix.data', 0.0, 0),
     'camera_matrix.data[0]: the focal length fx must be > 0, got 0.0'),
    (_set('camera_matrix.data', -5.0, 4),
     'camera_matrix.data[4]: the focal length fy must be > 0, got -5.0'),
    (_set('camera_matrix.data', float('nan'), 2),
     'camera_matrix.data[2]: expected a finite number, got nan'),
    (_set('camera_matrix.data', 'abc', 5),
     "camera_matrix.data[5]: expected a finite number, got 'abc'"),
    (_set('distortion_coefficients.data', [-0.09, 0.05, 0.0, 0.0]),
     'distortion_coefficients.data: expected 5 numbers (cols: 5), got 4'),
    (_set('distortion_coefficients.rows', 2), 'distortion_coefficients.rows: expected 1, got 2'),
    (_set('distortion_coefficients', {'rows': 1, 'cols': 8, 'data': [0.0] * 8}),
     'distortion_coefficients.data: plumb_bob takes 4 or 5 numbers, got 8'),
    (_set('distortion_model', 'rational_polynomial'),
     'distortion_coefficients.data: rational_polynomial takes 8 numbers, got 5'),
    (_set('distortion_coefficients.data', float('inf'), 1),
     'distortion_coefficients.data[1]: expected a finite number, got inf'),
    (_set('rectification_matrix.data', 2.0, 0),
     'rectification_matrix.data: not a rotation matrix'),
    (_set('rectification_matrix.data', [1, 0, 0, 0, 1, 0]),
     'rectification_matrix.data: expected 9 numbers, got 6'),
    (_set('projection_matrix.cols', 3), 'projection_matrix.cols: expected 4, got 3'),
    (_set('projection_matrix.data', 0.0, 10),
     "projection_matrix.data[10]: expected 1 (P is [fx', s, cx', Tx, "),
    (_set('projection_matrix.data', 0.0, 5),
     "projection_matrix.data[5]: the focal length fy' must be > 0, got 0.0"),
]


@pytest.mark.parametrize('change, message', BAD, ids=[m.split(':')[0] for _, m in BAD])
def test_bad_file_is_refused_in_one_line_naming_the_key(tmp_path, hand_dict, change, message):
    data = copy.deepcopy(hand_dict)
    change(data)
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError) as exc:
        read_camera_info_yaml(path)
    text = str(exc.value)
    assert len(text.splitlines()) == 1, text
    assert text.startswith(f'{path}: {message}'), text
    with pytest.raises(ValueError) as exc:
        camera_info_from_dict(data)
    assert str(exc.value).startswith(message), exc.value


@pytest.mark.parametrize('text, message', [
    ('image_width: [1280\n', 'not valid YAML'),
    ('', 'empty file: expected the keys of a camera calibration file'),
    ('- 1280\n- 1024\n', 'expected a mapping of camera calibration keys, got list'),
])
def test_not_a_calibration_file(tmp_path, text, message):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as exc:
        read_camera_info_yaml(path)
    assert str(exc.value).startswith(f'{path}: ')


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_camera_info_yaml(tmp_path / 'nope.yaml')


@pytest.mark.parametrize('field, value, message', [
    ('distortion_model', 'fisheye', "distortion_model: 'fisheye' is not supported"),
    ('d', (0.0,) * 6, 'd: expected 4 or 5 numbers, got 6'),
    ('k', (1.0,) * 8, 'k: expected 9 numbers, got 8'),
    ('p', (1.0,) * 12 + (float('nan'),), 'p: expected 12 numbers, got 13'),
    ('r', (float('nan'),) * 9, 'r: values must be finite'),
    ('width', 0, 'width: must be a positive integer'),
    ('camera_name', None, 'camera_name: expected a string'),
])
def test_camera_info_data_checks_its_fields(rig, field, value, message):
    fields = dict(vars(from_camera(rig['cam_right'])))
    fields[field] = value
    with pytest.raises(ValueError) as exc:
        CameraInfoData(**fields)
    assert str(exc.value).startswith(message), exc.value


def test_camera_info_topics_by_pattern():
    from pp_vision.calibration.camera_info import CAMERA_INFO_TOPIC, camera_info_topics
    assert camera_info_topics(CAMERA_INFO_TOPIC, ['cam_left', 'cam_right']) == {
        'cam_left': 'cam_left/camera_info', 'cam_right': 'cam_right/camera_info'}
    assert camera_info_topics('/rig/{camera}/info', ['a']) == {'a': '/rig/a/info'}
    with pytest.raises(ValueError, match=r"camera_info_topic: 'info' has no \{camera\}"):
        camera_info_topics('info', ['a'])
    with pytest.raises(ValueError, match=r"camera_info_topic: '\{camera\}/\{x\}' is no "
                                         r'pattern of \{camera\} alone'):
        camera_info_topics('{camera}/{x}', ['a'])
