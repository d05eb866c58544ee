"""`pp calibrate intrinsics|extrinsics|stereo` end to end on images generated at test time.

The truth is paper 000's rig at 640x512 (pp_sim.calibration_views renders through it): 12
checkerboard views of cam_right (13 x 9 squares of 60 mm), one blurred view and one without a
board; the table features' image points of three cameras with 0.15 px noise (0.3 px at the
rig's full resolution); a board lying on the table seen by cam_aux. The rig the commands
start from has cam_right's intrinsics 1.5 % and 4 px off and every pose 2 deg and 5 cm off.
Bounds: focal 0.5 % and principal point 3 px (the focal target), position 10 mm and
rotation 0.3 deg (twice the 5 mm and 0.2 deg, which `pp bench calibration` checks
with 25 views at full resolution; here 12 views at half the resolution).
"""

import json

import cv2
import numpy as np
import pytest
import yaml

from pp_bringup import cli
from pp_bringup.cli import main
from pp_sim.calibration_views import (
    BoardPose, BoardRenderer, board_poses, perturbed_camera, table_view_points)
from pp_vision.camera import intrinsic_matrix
from pp_vision.rig import load_rig, save_rig
from pp_vision.calibration.rig_calibration import BoardSpec
from pp_vision.calibration.table_calibration import (
    BoardPlacement, rotation_error_deg, TABLE_FEATURES, write_points_file)

RIG = 'paper000'
BOARD = BoardSpec(13, 9, 0.060)
NEAR = BoardPlacement('near', (0.25, -0.24, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))


def _placement_pose(cam, place):
    A = np.column_stack([place.x_axis, place.y_axis, np.cross(place.x_axis, place.y_axis)])
    return BoardPose(R=cam.R_cam_from_table @ A,
                     t=cam.R_cam_from_table @ np.asarray(place.origin) + cam.t_cam_from_table)


@pytest.fixture(scope='module')
def scene(tmp_path_factory):
    from pp_common.config import config_path
    d = tmp_path_factory.mktemp('calib')
    truth = load_rig(config_path(f'rigs/{RIG}.yaml')).scaled(0.5)
    nominal = truth
    for k, (name, cam) in enumerate(truth.cameras.items()):
        moved = perturbed_camera(cam, 2.0, 0.05, seed=k)
        if name == 'cam_right':
            K = intrinsic_matrix(cam.fx * 1.015, cam.fy * 1.015, cam.cx + 4.0, cam.cy - 3.0)
            moved = type(cam).from_pose(
                name=name, frame_id=cam.frame_id, width=cam.width, height=cam.height,
                fps=cam.fps, exposure=cam.exposure, K=K, dist=np.zeros(5),
                R_table_from_cam=moved.R_table_from_cam, position=moved.center)
        nominal = nominal.with_camera(moved)
    save_rig(nominal, d / 'nominal.yaml')
    cam = truth['cam_right']
    renderer = BoardRenderer(cam, BOARD)
    rng = np.random.default_rng(3)
    images = d / 'images'
    images.mkdir()
    poses = board_poses(cam, BOARD, 12, seed=5)
    for k, pose in enumerate(poses):
        cv2.imwrite(str(images / f'view_{k:02d}.png'), renderer.render(pose, rng))
    cv2.imwrite(str(images / 'blurred.png'), renderer.render(poses[0], rng, 3.0))
    cv2.imwrite(str(images / 'no_board.png'),
                rng.normal(120, 20, (cam.height, cam.width)).clip(0, 255).astype(np.uint8))
    boards = d / 'boards' / 'cam_aux'
    boards.mkdir(parents=True)
    aux = truth['cam_aux']
    cv2.imwrite(str(boards / 'near.png'),
                BoardRenderer(aux, BOARD).render(_placement_pose(aux, NEAR), rng))
    points = {n: table_view_points(truth[n], 0.15, rng) for n in truth.cameras}
    write_points_file(d / 'points.yaml', points, check=['net_center_top'])
    text = yaml.safe_load((d / 'points.yaml').read_text())
    text['boards'] = {'near': {'origin': list(NEAR.origin), 'x_axis': list(NEAR.x_axis),
                               'y_axis': list(NEAR.y_axis)}}
    (d / 'points.yaml').write_text(yaml.safe_dump(text))
    wrong = d / 'wrong'
    wrong.mkdir()
    small = BoardSpec(10, 7, 0.060)
    r2 = BoardRenderer(cam, small)
    for k, pose in enumerate(board_poses(cam, small, 2, seed=9)):
        cv2.imwrite(str(wrong / f'w{k}.png'), r2.render(pose, rng))
    (d / 'empty').mkdir()
    return {'dir': d, 'truth': truth, 'points': points}


def _intrinsics(scene, out, *extra):
    d = scene['dir']
    return main(['calibrate', 'intrinsics', '--images', str(d / 'images'), '--board', '13x9',
                 '--square', '0.060', '--camera', 'cam_right', '--rig', str(d / 'nominal.yaml'),
                 '--out', str(out), *extra])


def test_intrinsics_then_extrinsics(scene, capsys):
    d, truth = scene['dir'], scene['truth']
    step1, js1 = d / 'step1.yaml', d / 'intrinsics.json'
    assert _intrinsics(scene, step1, '--json', str(js1)) == 0
    out = capsys.readouterr().out
    assert 'cam_right: 12 of 14 images' in out and f'wrote {step1}' in out
    report = json.loads(js1.read_text())
    reasons = {r['image']: r.get('reason', '') for r in report['images']}
    assert reasons['blurred.png'].startswith('blurred: edge width')
    assert reasons['no_board.png'] == 'board not found'
    assert all(r['used'] for r in report['images'] if r['image'].startswith('view_'))
    assert report['rms_px'] < 0.2
    rig1 = load_rig(step1)
    cam, true = rig1['cam_right'], truth['cam_right']
    assert abs(cam.fx / true.fx - 1) < 0.005 and abs(cam.fy / true.fy - 1) < 0.005
    assert np.hypot(cam.cx - true.cx, cam.cy - true.cy) < 3.0
    meta = rig1.camera_calibration['cam_right']['intrinsics']
    assert meta['images'] == 12 and meta['rejected'] == 2 and meta['board'] == '13x9'
    assert meta['rms_px'] == pytest.approx(report['rms_px'], abs=1e-3)

    step2, js2 = d / 'step2.yaml', d / 'extrinsics.json'
    rc = main(['calibrate', 'extrinsics', '--camera', 'cam_right', '--camera', 'cam_left',
               '--camera', 'cam_aux', '--rig', str(step1), '--points', str(d / 'points.yaml'),
               '--images', str(d / 'boards'), '--board', '13x9', '--square', '0.06',
               '--out', str(step2), '--json', str(js2)])
    assert rc == 0
    out = capsys.readouterr().out
    assert 'stereo check:' in out and '(check point)' in out
    rig2 = load_rig(step2)
    for name in ('cam_right', 'cam_left', 'cam_aux'):
        got, true = rig2[name], truth[name]
        assert np.linalg.norm(got.center - true.center) < 0.010, name
        assert rotation_error_deg(got.R_table_from_cam, true.R_table_from_cam) < 0.3, name
        ext = rig2.camera_calibration[name]['extrinsics']
        assert ext['points'] >= 6 and ext['rms_px'] < 0.5
        assert 'net_center_top' not in ext['features']          # a check point
    assert rig2.camera_calibration['cam_aux']['extrinsics']['boards'] == ['near']
    assert rig2.camera_calibration['cam_right']['intrinsics']['images'] == 12   # kept
    stereo = rig2.calibration['stereo']
    assert stereo['points'] >= 5 and stereo['mean_error_mm'] < 10.0
    report = json.loads(js2.read_text())
    assert report['stereo']['errors_mm']['net_center_top'] < 15.0
    assert report['cameras']['cam_aux']['boards_rms_px']['near'] < 0.5

    js3 = d / 'stereo.json'
    assert main(['calibrate', 'stereo', '--rig', str(step2), '--points',
                 str(d / 'points.yaml'), '--json', str(js3)]) == 0
    assert json.loads(js3.read_text())['mean_error_mm'] == pytest.approx(
        stereo['mean_error_mm'], abs=1e-2)


def _error(capsys):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_empty_folder(scene, capsys):
    d = scene['dir']
    assert main(['calibrate', 'intrinsics', '--images', str(d / 'empty'), '--board', '13x9',
                 '--square', '0.06', '--camera', 'cam_right']) == 2
    assert f'--images {d / "empty"}: no images' in _error(capsys)


def test_no_usable_images(scene, capsys, tmp_path):
    cv2.imwrite(str(tmp_path / 'a.png'), np.full((64, 64), 128, np.uint8))
    assert main(['calibrate', 'intrinsics', '--images', str(tmp_path), '--board', '13x9',
                 '--square', '0.06', '--camera', 'cam_right']) == 2
    assert '0 usable board images of 1, need at least 5 (board not found: 1)' in _error(capsys)


def test_wrong_board_size(scene, capsys):
    d = scene['dir']
    assert main(['calibrate', 'intrinsics', '--images', str(d / 'wrong'), '--board', '13x9',
                 '--square', '0.06', '--camera', 'cam_right']) == 2
    assert '--board 13x9: the image shows a 10x7 board, not 13x9' in _error(capsys)


def test_too_few_table_points(scene, capsys, tmp_path):
    pts = dict(list(scene['points']['cam_right'].items())[:3])
    write_points_file(tmp_path / 'few.yaml', {'cam_right': pts})
    assert main(['calibrate', 'extrinsics', '--camera', 'cam_right', '--rig',
                 str(scene['dir'] / 'nominal.yaml'), '--points', str(tmp_path / 'few.yaml'),
                 '--out', str(tmp_path / 'rig.yaml')]) == 2
    assert 'cam_right: sees 3 known table points, need at least 6' in _error(capsys)
    assert not (tmp_path / 'rig.yaml').exists()


def test_bad_points_fail_the_check(scene, capsys, tmp_path):
    pts = dict(scene['points']['cam_right'])
    a, b = 'corner_robot_right', 'corner_opponent_left'
    pts[a], pts[b] = pts[b], pts[a]                       # two clicks swapped
    path = tmp_path / 'swapped.csv'
    path.write_text('camera,feature,u,v\n' + ''.join(
        f'cam_right,{k},{u},{v}\n' for k, (u, v) in pts.items()))
    assert main(['calibrate', 'extrinsics', '--camera', 'cam_right', '--rig',
                 str(scene['dir'] / 'nominal.yaml'), '--points', str(path),
                 '--out', str(tmp_path / 'rig.yaml')]) == 1
    assert '--max-rms 2 px' in _error(capsys)
    assert not (tmp_path / 'rig.yaml').exists()


@pytest.mark.parametrize('args, message', [
    (['--camera', 'cam_nope'], '--camera cam_nope: not a camera of rig'),
    (['--camera', 'cam_right', '--points', '{d}/nope.yaml'], 'nope.yaml: no such file'),
])
def test_bad_extrinsics_arguments(scene, capsys, args, message):
    d = scene['dir']
    argv = ['calibrate', 'extrinsics', '--rig', str(d / 'nominal.yaml')]
    if '--points' not in args:
        argv += ['--points', str(d / 'points.yaml')]
    assert main(argv + [a.format(d=d) for a in args]) == 2
    assert message in _error(capsys)


def test_unknown_feature(scene, capsys, tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('points:\n  cam_right:\n    corner_kitchen: [1.0, 2.0]\n')
    assert main(['calibrate', 'stereo', '--rig', str(scene['dir'] / 'nominal.yaml'),
                 '--points', str(path)]) == 2
    assert 'points.cam_right.corner_kitchen: unknown feature' in _error(capsys)


def test_the_pp_command_line_routes_to_it(scene, capsys):
    """`pp calibrate intrinsics|extrinsics|stereo` through pp_bringup.cli (the hook)."""
    d = scene['dir']
    assert cli.main(['calibrate', 'intrinsics', '--images', str(d / 'empty'), '--board',
                     '13x9', '--square', '0.06', '--camera', 'cam_right']) == 2
    assert 'no images' in _error(capsys)
    assert cli.main(['calibrate', 'stereo', '--rig', str(d / 'nominal.yaml'), '--points',
                     str(d / 'points.yaml')]) == 0
    assert 'stereo check:' in capsys.readouterr().out
    assert set(TABLE_FEATURES) >= set(scene['points']['cam_right'])
