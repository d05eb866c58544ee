"""`pp calibrate import|export`: ROS calibration files (camera_calibration /
camera_info_manager YAML) into and out of a rig file, re-read with the nodes' loader."""

import json
from pathlib import Path
import shutil

import numpy as np
import pytest
import yaml

from pp_bringup.cli import main
from pp_common.config import config_path
from pp_vision.calibration.camera_info import read_camera_info_yaml
from pp_vision.rig import load_rig

HAND_WRITTEN = (Path(__file__).resolve().parents[2] / 'src' / 'pp_vision' / 'test' / 'data'
                / 'cam_right_camera_info.yaml')
RATIONAL_D = [-0.1, 0.05, 0.0004, -0.0003, 0.01, 0.02, -0.01, 0.005]


@pytest.fixture
def rig_file(tmp_path):
    path = tmp_path / 'rig.yaml'
    shutil.copy(config_path('rigs/paper000.yaml'), path)
    return path


def _error(capsys):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert 'Traceback' not in err
    return err


def _assert_same_pose(a, b):
    np.testing.assert_allclose(a.R_cam_from_table, b.R_cam_from_table, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(a.center, b.center, rtol=0.0, atol=1e-10)


def test_import_then_export(rig_file, tmp_path, capsys):
    before = load_rig(rig_file)
    out, js = tmp_path / 'out.yaml', tmp_path / 'import.json'
    assert main(['calibrate', 'import', '--camera-info', str(HAND_WRITTEN), '--camera',
                 'cam_right', '--rig', str(rig_file), '--out', str(out), '--json',
                 str(js)]) == 0
    cap = capsys.readouterr()
    assert cap.err == ''
    assert 'cam_right: fx 1043.2528 -> 1046.7123 px' in cap.out
    assert 'cam_right: distortion (plumb_bob) -0.085 0.045 0.0004 -0.0003 0 -> (plumb_bob) ' \
           '-0.0912 0.0518 0.00041 -0.00035 -0.0047' in cap.out
    assert f'wrote {out}' in cap.out
    assert 'resolution' not in cap.out                     # 1280x1024 in both
    rig = load_rig(out)
    cam = rig['cam_right']
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (1046.71234, 1051.0883, 631.20418, 559.87021)
    assert cam.dist.tolist() == [-0.0912, 0.0518, 0.00041, -0.00035, -0.0047]
    _assert_same_pose(cam, before['cam_right'])
    for name in ('cam_left', 'cam_aux'):
        assert np.array_equal(rig[name].K, before[name].K)
        assert np.array_equal(rig[name].dist, before[name].dist)
    meta = rig.camera_calibration['cam_right']['intrinsics']
    assert meta['source'] == 'camera_info:cam_right_camera_info.yaml' and meta['date']
    assert load_rig(rig_file).camera_calibration == {}       # --out: --rig left alone
    doc = json.loads(js.read_text())
    assert doc['camera'] == 'cam_right' and doc['resolution'] == [1280, 1024]
    assert doc['K'][0] == [1046.71234, 0.0, 631.20418]
    assert doc['distortion_model'] == 'plumb_bob' and len(doc['D']) == 5
    assert doc['rig'] == str(out)

    exported = tmp_path / 'cam_right.yaml'
    assert main(['calibrate', 'export', '--rig', str(out), '--camera', 'cam_right',
                 '--out', str(exported)]) == 0
    assert f'wrote {exported}' in capsys.readouterr().out
    info, hand = read_camera_info_yaml(exported), read_camera_info_yaml(HAND_WRITTEN)
    assert (info.camera_name, info.width, info.height, info.distortion_model) == (
        'cam_right', 1280, 1024, 'plumb_bob')
    assert info.k == hand.k and info.d == hand.d and info.r == hand.r
    assert info.p == info.k[:3] + (0.0,) + info.k[3:6] + (0.0,) + info.k[6:] + (0.0,)


def test_import_in_place_with_a_rational_model(rig_file, tmp_path, capsys):
    data = yaml.safe_load(HAND_WRITTEN.read_text())
    data.update(camera_name='cam_aux', image_width=640, image_height=512,
                distortion_model='rational_polynomial',
                distortion_coefficients={'rows': 1, 'cols': 8, 'data': RATIONAL_D})
    data['camera_matrix']['data'] = [520.0, 0, 319.5, 0, 521.0, 255.5, 0, 0, 1]
    path = tmp_path / 'aux.yaml'
    path.write_text(yaml.safe_dump(data))
    before = load_rig(rig_file)['cam_aux']
    assert main(['calibrate', 'import', '--camera-info', str(path), '--camera', 'cam_aux',
                 '--rig', str(rig_file)]) == 0
    out = capsys.readouterr().out
    assert 'cam_aux: resolution 1280x1024 -> 640x512' in out
    assert '-> (rational_polynomial) -0.1 0.05 0.0004 -0.0003 0.01 0.02 -0.01 0.005' in out
    cam = load_rig(rig_file)['cam_aux']
    assert cam.distortion_model == 'rational_polynomial'
    assert cam.dist.tolist() == RATIONAL_D and (cam.width, cam.height) == (640, 512)
    assert yaml.safe_load(rig_file.read_text())['cameras']['cam_aux']['distortion'] == \
        RATIONAL_D
    _assert_same_pose(cam, before)
    exported = tmp_path / 'again.yaml'
    assert main(['calibrate', 'export', '--rig', str(rig_file), '--camera', 'cam_aux',
                 '--out', str(exported)]) == 0
    info = read_camera_info_yaml(exported)
    assert info.distortion_model == 'rational_polynomial' and list(info.d) == RATIONAL_D


def test_other_camera_name_and_rectification_are_warnings(rig_file, tmp_path, capsys):
    data = yaml.safe_load(HAND_WRITTEN.read_text())
    data['camera_name'] = 'narrow_stereo/left'
    c, s = float(np.cos(0.02)), float(np.sin(0.02))
    data['rectification_matrix']['data'] = [c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]
    path = tmp_path / 'left.yaml'
    path.write_text(yaml.safe_dump(data))
    assert main(['calibrate', 'import', '--camera-info', str(path), '--camera', 'cam_left',
                 '--rig', str(rig_file)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2
    assert err[0] == (f'pp: warning: {path} is the calibration of camera '
                      "'narrow_stereo/left'; imported as cam_left")
    assert 'the rectification matrix is not the identity' in err[1]
    assert load_rig(rig_file)['cam_left'].fx == 1046.71234


def test_unchanged_calibration(rig_file, tmp_path, capsys):
    exported = tmp_path / 'cam_left.yaml'
    assert main(['calibrate', 'export', '--rig', str(rig_file), '--camera', 'cam_left',
                 '--out', str(exported)]) == 0
    assert main(['calibrate', 'import', '--camera-info', str(exported), '--camera', 'cam_left',
                 '--rig', str(rig_file), '--out', str(tmp_path / 'out.yaml')]) == 0
    assert 'cam_left: the file has the calibration of the rig already' in \
        capsys.readouterr().out


def _bad_file(tmp_path):
    data = yaml.safe_load(HAND_WRITTEN.read_text())
    data['camera_matrix']['data'] = data['camera_matrix']['data'][:8]
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize('args, message', [
    (['--camera', 'cam_nope'], '--camera cam_nope: not a camera of rig'),
    (['--camera-info', '{d}/nope.yaml'], 'nope.yaml: no such file'),
    (['--rig', '{d}/nope.yaml'], '--rig {d}/nope.yaml: no such file'),
    (['--camera-info', '{bad}'], '{bad}: camera_matrix.data: expected 9 numbers, got 8'),
    (['--camera-info', '{yaml}'], '{yaml}: not valid YAML: line 2, column 1: '),
    (['--camera-info', '{skew}'], '{skew}: camera_matrix.data[1]: skew 0.5 px, which the rig '
                                  'file cannot hold'),
    (['--camera-info', '{unsupported}'],
     "{unsupported}: distortion_model: 'equidistant' is not supported (plumb_bob, "
     'rational_polynomial)'),
])
def test_bad_import_is_one_line_exit_2(rig_file, tmp_path, capsys, args, message):
    (tmp_path / 'broken.yaml').write_text('image_width: [1280\n')
    data = yaml.safe_load(HAND_WRITTEN.read_text())
    data['distortion_model'] = 'equidistant'
    (tmp_path / 'equidistant.yaml').write_text(yaml.safe_dump(data))
    data = yaml.safe_load(HAND_WRITTEN.read_text())
    data['camera_matrix']['data'][1] = 0.5
    (tmp_path / 'skew.yaml').write_text(yaml.safe_dump(data))
    names = {'d': tmp_path, 'bad': _bad_file(tmp_path), 'yaml': tmp_path / 'broken.yaml',
             'unsupported': tmp_path / 'equidistant.yaml', 'skew': tmp_path / 'skew.yaml'}
    argv = {'--camera-info': str(HAND_WRITTEN), '--camera': 'cam_right', '--rig': str(rig_file),
            '--out': str(tmp_path / 'out.yaml')}
    argv.update({k: v.format(**names) for k, v in zip(args[::2], args[1::2])})
    assert main(['calibrate', 'import'] + [x for kv in argv.items() for x in kv]) == 2
    assert message.format(**names) in _error(capsys)
    assert not (tmp_path / 'out.yaml').exists()


@pytest.mark.parametrize('args, message', [
    (['--camera', 'cam_nope'], '--camera cam_nope: not a camera of rig'),
    (['--rig', '{d}/nope.yaml'], 'nope.yaml: no such file'),
    (['--out', '{d}/no/such/dir/cam.yaml'], '--out'),
])
def test_bad_export_is_one_line_exit_2(rig_file, tmp_path, capsys, args, message):
    argv = {'--rig': str(rig_file), '--camera': 'cam_right', '--out': str(tmp_path / 'c.yaml')}
    argv.update({k: v.format(d=tmp_path) for k, v in zip(args[::2], args[1::2])})
    assert main(['calibrate', 'export'] + [x for kv in argv.items() for x in kv]) == 2
    assert message.format(d=tmp_path) in _error(capsys)
    assert not (tmp_path / 'c.yaml').exists()


def test_missing_option_is_one_line_exit_2(rig_file, capsys):
    with pytest.raises(SystemExit) as exc:
        main(['calibrate', 'import', '--camera', 'cam_right', '--rig', str(rig_file)])
    assert exc.value.code == 2
    assert '--camera-info' in _error(capsys)
