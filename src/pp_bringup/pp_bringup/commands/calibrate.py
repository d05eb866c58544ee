"""`pp calibrate intrinsics|extrinsics|stereo|import|export`: calibrate a real rig into the
rig YAML, and exchange a camera's calibration with ROS tools.

`pp calibrate intrinsics --images DIR --board 13x9 --square 0.060 --camera NAME [--rig FILE]
[--out FILE] [--json PATH]`: the camera's focal lengths, principal point and distortion from
checkerboard images (pp_vision.calibration.rig_calibration), a line per image (used, or the reason
it was rejected) and the RMS reprojection error; with `--rig` the camera's intrinsics in that
rig are replaced and the rig written to `--out` (default: back to `--rig`).

`pp calibrate extrinsics --camera NAME --rig FILE --points FILE [--images DIR --board 13x9
--square 0.060] [--out FILE] [--json PATH]`: the camera's pose in the table frame by PnP from
the table features of the points file and, with `--images`, from a board lying at the
places the file's `boards` name (pp_vision.calibration.table_calibration); then the stereo check
of every camera of the rig that the points file has points for. `pp calibrate stereo --rig FILE
--points FILE` runs the stereo check alone.

`pp calibrate import --camera-info FILE --camera NAME --rig FILE [--out FILE] [--json PATH]`:
the resolution, K and D of a ROS `camera_calibration` / `camera_info_manager` YAML file
(pp_vision.calibration.camera_info) replace those of the rig's camera, its pose kept; the rig is
written back to `--rig` or to `--out`. `pp calibrate export --rig FILE --camera NAME --out FILE`
writes the camera's calibration in that format.

Every rig written carries the calibration's date and figures as metadata and is read back
with `pp_vision.rig.load_rig`, the loader the nodes use. Format and procedure:
docs/CAMERAS.md ("Calibrating a real rig"). Bad input is one line, exit 2; a calibration
that fails its check (`--max-rms`), one line, exit 1.
"""

import dataclasses
from datetime import datetime, timezone
import math
from pathlib import Path
import sys

import numpy as np

from pp_common.cli_errors import one_line, one_line_errors


class CalibrationFailed(Exception):
    """The calibration ran but its result fails a check (exit 1)."""


def _one_line(parser):
    return one_line_errors(parser, prefix='pp')


def _common(p, board_required: bool):
    p.add_argument('--board', required=board_required, default=None, metavar='COLSxROWS',
                   help='checkerboard squares per row x per column, e.g. 13x9 (paper 000)')
    p.add_argument('--square', type=float, required=board_required, default=None,
                   metavar='M', help='square size [m], e.g. 0.060')
    p.add_argument('--out', metavar='FILE', help='rig file to write (default: --rig)')
    p.add_argument('--json', metavar='PATH', help='write the figures as JSON')


def add_calibrate_rig_parsers(calibrate_sub):
    """Add `intrinsics`, `extrinsics`, `stereo`, `import` and `export` to the subparsers of
    `pp calibrate`."""
    p = _one_line(calibrate_sub.add_parser(
        'intrinsics', help="a camera's focal lengths, principal point and distortion from "
                           'checkerboard images'))
    p.add_argument('--images', required=True, metavar='DIR', help='folder of board images')
    p.add_argument('--camera', required=True, metavar='NAME', help='camera name in the rig')
    p.add_argument('--rig', metavar='FILE', help='rig file whose camera is updated')
    p.add_argument('--max-edge-px', type=float, default=3.5, metavar='PX',
                   help='reject an image whose board edges are wider than this (blurred; '
                        'default 3.5 px)')
    p.add_argument('--min-images', type=int, default=5, metavar='N',
                   help='fewest usable images (default 5)')
    p.add_argument('--fix-k3', action='store_true', help='keep k3 = 0')
    _common(p, board_required=True)
    p = _one_line(calibrate_sub.add_parser(
        'extrinsics', help="a camera's pose in the table frame from table features (and a "
                           'board on the table), then the stereo check'))
    p.add_argument('--camera', required=True, action='append', metavar='NAME',
                   help='camera to calibrate (repeatable)')
    p.add_argument('--rig', required=True, metavar='FILE', help='rig file (intrinsics)')
    p.add_argument('--points', required=True, metavar='FILE',
                   help='image points of table features (YAML, or CSV camera,feature,u,v)')
    p.add_argument('--images', metavar='DIR',
                   help="images of the points file's boards, named after them (a sub-folder "
                        'per camera when there is one)')
    p.add_argument('--max-rms', type=float, default=2.0, metavar='PX',
                   help='refuse a pose whose RMS reprojection error is larger (default 2 px)')
    _common(p, board_required=False)
    p = _one_line(calibrate_sub.add_parser(
        'stereo', help='triangulate the known points of a points file with a calibrated '
                       'rig and report the 3D error'))
    p.add_argument('--rig', required=True, metavar='FILE', help='calibrated rig file')
    p.add_argument('--points', required=True, metavar='FILE', help='points file')
    p.add_argument('--json', metavar='PATH', help='write the figures as JSON')
    p = _one_line(calibrate_sub.add_parser(
        'import', help="a camera's resolution, K and D from a ROS calibration file "
                       '(camera_calibration / camera_info_manager YAML), pose kept'))
    p.add_argument('--camera-info', required=True, metavar='FILE',
                   help='ROS camera calibration YAML to read')
    p.add_argument('--camera', required=True, metavar='NAME', help='camera name in the rig')
    p.add_argument('--rig', required=True, metavar='FILE', help='rig file whose camera is '
                                                                'updated')
    p.add_argument('--out', metavar='FILE', help='rig file to write (default: --rig)')
    p.add_argument('--json', metavar='PATH', help='write the figures as JSON')
    p = _one_line(calibrate_sub.add_parser(
        'export', help="write a rig camera's calibration as a ROS calibration file "
                       '(camera_info_manager YAML)'))
    p.add_argument('--rig', required=True, metavar='FILE', help='rig file')
    p.add_argument('--camera', required=True, metavar='NAME', help='camera name in the rig')
    p.add_argument('--out', required=True, metavar='FILE', help='calibration YAML to write')


def _now() -> str:
    return datetime.now(timezone.utc).strftime('%Y-%m-%dT%H:%M:%SZ')


def _load_rig(path):
    from pp_vision.rig import load_rig
    if not Path(path).is_file():
        raise FileNotFoundError(f'--rig {path}: no such file')
    return load_rig(path)


def _write_rig(rig, path) -> None:
    """Save ``rig`` and read it back with the nodes' loader."""
    from pp_vision.rig import load_rig, save_rig
    save_rig(rig, path)
    load_rig(path)
    print(f'wrote {path}')


def _check_outputs(args) -> None:
    from pp_common.jsonio import check_writable
    for option in ('out', 'json'):
        if getattr(args, option, None):
            check_writable(getattr(args, option), '--' + option)


def _camera_in(rig, name: str, option: str = '--camera'):
    if name not in rig.cameras:
        raise ValueError(f'{option} {name}: not a camera of rig {rig.name!r} (cameras: '
                         f'{", ".join(rig.cameras)}); add its entry to the rig file first')
    return rig[name]


def _r(v, digits=4):
    return None if v is None or not math.isfinite(v) else round(float(v), digits)


# ---------------------------------------------------------------------- intrinsics
def cmd_intrinsics(args) -> int:
    from pp_vision.calibration import rig_calibration as rc
    board = rc.parse_board(args.board, args.square)
    if args.max_edge_px <= 0 or args.min_images < 3:
        raise ValueError('--max-edge-px must be > 0 and --min-images >= 3')
    if args.out and not args.rig:
        raise ValueError('--out needs --rig (the rig file whose camera is updated)')
    _check_outputs(args)
    rig = _load_rig(args.rig) if args.rig else None
    if rig is not None:
        _camera_in(rig, args.camera)
    files = rc.list_images(args.images)
    res = rc.calibrate_intrinsics([(f.name, rc.read_gray(f)) for f in files], board,
                                  max_edge_px=args.max_edge_px, min_images=args.min_images,
                                  fix_k3=args.fix_k3)
    print(f'{"image":<32} {"status":<9} {"edge px":>7} {"rms px":>7}  reason')
    for r in res.images:
        edge = f'{r.edge_px:7.2f}' if math.isfinite(r.edge_px) else f'{"-":>7}'
        rms = f'{r.rms_px:7.3f}' if math.isfinite(r.rms_px) else f'{"-":>7}'
        print(f'{r.name[-32:]:<32} {"used" if r.used else "rejected":<9} {edge} {rms}  '
              f'{r.reason}')
    K, std = res.K, res.std_K
    print(f'{args.camera}: {len(res.used)} of {len(res.images)} images, RMS reprojection '
          f'error {res.rms_px:.3f} px, image {res.image_size[0]}x{res.image_size[1]}')
    print(f'  fx {K[0, 0]:.3f} +- {std[0]:.3f}  fy {K[1, 1]:.3f} +- {std[1]:.3f}  '
          f'cx {K[0, 2]:.3f} +- {std[2]:.3f}  cy {K[1, 2]:.3f} +- {std[3]:.3f} px')
    print('  distortion k1 k2 p1 p2 k3: ' + ' '.join(f'{v:.6f}' for v in res.dist))
    meta = {'date': _now(), 'images': len(res.used), 'rejected': len(res.rejected),
            'rms_px': round(res.rms_px, 4),
            'max_image_rms_px': round(max(r.rms_px for r in res.used), 4),
            'board': board.label, 'square': float(board.square)}
    out = None
    if rig is not None:
        cam = rig[args.camera]
        if (cam.width, cam.height) != res.image_size:
            print(f'{args.camera}: resolution {cam.width}x{cam.height} in the rig becomes '
                  f'{res.image_size[0]}x{res.image_size[1]}, the size of the images',
                  file=sys.stderr)
        new = dataclasses.replace(cam, width=res.image_size[0], height=res.image_size[1],
                                  K=res.K, dist=res.dist)
        out = args.out or args.rig
        _write_rig(rig.with_camera(new, {'intrinsics': meta}), out)
    if args.json:
        from pp_common.jsonio import write_json
        write_json(args.json, {
            'camera': args.camera, 'image_size': list(res.image_size),
            'intrinsics': {'fx': K[0, 0], 'fy': K[1, 1], 'cx': K[0, 2], 'cy': K[1, 2]},
            'std_px': {'fx': std[0], 'fy': std[1], 'cx': std[2], 'cy': std[3]},
            'distortion': [float(v) for v in res.dist], 'rms_px': res.rms_px,
            'images': [r.to_dict() for r in res.images], 'used': len(res.used),
            'rejected': len(res.rejected), 'rig': str(out) if out else None,
            'metadata': meta})
    return 0


# ---------------------------------------------------------------------- extrinsics
def _board_views(args, cam, points_file, board):
    """The board-on-table views of camera ``cam`` from ``--images``."""
    from pp_vision.calibration import rig_calibration as rc
    from pp_vision.calibration.table_calibration import BoardView
    if not args.images:
        return []
    if board is None:
        raise ValueError('--images needs --board and --square (the board on the table)')
    if not points_file.boards:
        raise ValueError(f'--points {args.points}: no `boards` placements for --images')
    folder = Path(args.images)
    if not folder.is_dir():
        raise ValueError(f'--images {args.images}: not a directory')
    if (folder / cam.name).is_dir():
        folder = folder / cam.name
    elif any(p.is_dir() for p in folder.iterdir()):
        return []                          # a sub-folder per camera, none for this one
    elif len(args.camera) > 1:
        raise ValueError(f'--images {args.images}: with several --camera, give a sub-folder '
                         'per camera (DIR/NAME/PLACEMENT.png)')
    views = []
    for f in rc.list_images(folder):
        place = points_file.boards.get(f.stem)
        if place is None:
            print(f'{cam.name}: {f.name}: names no board placement of {args.points}, '
                  'skipped', file=sys.stderr)
            continue
        gray = rc.read_gray(f)
        rep = rc.inspect_image(f.name, gray, board, max_edge_px=math.inf)
        if rep.reason:
            print(f'{cam.name}: {f.name}: {rep.reason}, skipped', file=sys.stderr)
            continue
        views.append(BoardView(place.name, place.table_points(board.object_points()),
                               rep.corners, board.pattern))
    return views


def cmd_extrinsics(args) -> int:
    from pp_vision.calibration import rig_calibration as rc
    from pp_vision.calibration import table_calibration as tc
    board = None
    if args.board or args.square is not None:
        if not (args.board and args.square is not None):
            raise ValueError('--board and --square go together')
        board = rc.parse_board(args.board, args.square)
    if not args.max_rms > 0:
        raise ValueError(f'--max-rms must be > 0 px, got {args.max_rms}')
    _check_outputs(args)
    rig = _load_rig(args.rig)
    for name in args.camera:
        _camera_in(rig, name)
    pf = tc.read_points_file(args.points)
    use = {k: v for k, v in pf.features.items() if k not in set(pf.check)}
    report = {'cameras': {}}
    for name in args.camera:
        cam = rig[name]
        pts = {k: v for k, v in pf.points.get(name, {}).items() if k in use}
        views = _board_views(args, cam, pf, board)
        res = tc.solve_extrinsics(cam, pts, use, views, nominal_center=cam.center)
        boards = f'{len(views)} board' + ('' if len(views) == 1 else 's')
        print(f'{name}: {res.n_points} points ({len(pts)} features, {boards}), RMS '
              f'reprojection error {res.rms_px:.3f} px')
        for feat, e in sorted(res.residuals_px.items(), key=lambda kv: -kv[1]):
            print(f'  {feat:<24} {e:7.3f} px')
        for bname, e in res.boards_rms_px.items():
            print(f'  board {bname:<18} {e:7.3f} px RMS')
        p = res.position
        moved = float(np.linalg.norm(p - cam.center)) * 1000.0
        turned = tc.rotation_error_deg(res.R_table_from_cam, cam.R_table_from_cam)
        print(f'  position ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m; {moved:.1f} mm and '
              f'{turned:.2f} deg from the pose in the rig file')
        if res.rms_px > args.max_rms:
            worst = max(res.residuals_px.items(), key=lambda kv: kv[1], default=('-', 0.0))
            raise CalibrationFailed(
                f'{name}: RMS reprojection error {res.rms_px:.2f} px > --max-rms '
                f'{args.max_rms:g} px (worst feature {worst[0]}: {worst[1]:.1f} px); check '
                'the points file; nothing written')
        new = type(cam).from_pose(
            name=cam.name, frame_id=cam.frame_id, width=cam.width, height=cam.height,
            fps=cam.fps, exposure=cam.exposure, K=cam.K, dist=cam.dist,
            R_table_from_cam=res.R_table_from_cam, position=res.position,
            pixel_noise=cam.pixel_noise)
        meta = {'date': _now(), 'points': res.n_points, 'rms_px': round(res.rms_px, 4),
                'max_error_px': round(res.max_error_px, 4), 'features': sorted(pts),
                'boards': [v.name for v in views]}
        rig = rig.with_camera(new, {'extrinsics': meta})
        report['cameras'][name] = {
            'position': [float(v) for v in p], 'rms_px': res.rms_px,
            'residuals_px': res.residuals_px, 'boards_rms_px': res.boards_rms_px,
            'moved_mm': moved, 'turned_deg': turned, 'metadata': meta}
    check = _stereo(rig, pf)
    if check is not None:
        rig = dataclasses.replace(rig, calibration={**rig.calibration,
                                                    'stereo': check[1]})
        report['stereo'] = check[0]
    out = args.out or args.rig
    _write_rig(rig, out)
    report['rig'] = str(out)
    if args.json:
        from pp_common.jsonio import write_json
        write_json(args.json, report)
    return 0


def _stereo(rig, pf):
    """Print the stereo check; (report, metadata) or None when no point has two cameras."""
    from pp_vision.calibration.table_calibration import stereo_check
    check = stereo_check(rig.cameras, pf.points, pf.features)
    if not check.errors_mm:
        print('stereo check: no known point is seen by two cameras of the points file')
        return None
    print(f'stereo check: {len(check.errors_mm)} points, 3D error mean {check.mean_mm:.1f} '
          f'mm, max {check.max_mm:.1f} mm')
    for feat, e in sorted(check.errors_mm.items(), key=lambda kv: -kv[1]):
        tag = ' (check point)' if feat in pf.check else ''
        print(f'  {feat:<24} {e:7.1f} mm  {"+".join(check.cameras[feat])}{tag}')
    cams = sorted({c for cs in check.cameras.values() for c in cs})
    nominal = [c for c in cams if 'extrinsics' not in rig.camera_calibration.get(c, {})]
    if nominal:
        print(f'  ({", ".join(nominal)}: pose of the rig file, not calibrated by pp calibrate '
              'extrinsics)')
    meta = {'date': _now(), 'points': len(check.errors_mm), 'cameras': cams,
            'mean_error_mm': round(check.mean_mm, 3), 'max_error_mm': round(check.max_mm, 3)}
    report = {'errors_mm': check.errors_mm, 'cameras': check.cameras,
              'mean_error_mm': check.mean_mm, 'max_error_mm': check.max_mm,
              'check_points': list(pf.check)}
    return report, meta


def cmd_stereo(args) -> int:
    from pp_vision.calibration import table_calibration as tc
    _check_outputs(args)
    rig = _load_rig(args.rig)
    pf = tc.read_points_file(args.points)
    check = _stereo(rig, pf)
    if check is None:
        raise ValueError(f'--points {args.points}: no known point is seen by two cameras of '
                         f'rig {rig.name!r}')
    if args.json:
        from pp_common.jsonio import write_json
        write_json(args.json, check[0])
    return 0


# ---------------------------------------------------------------------- ROS files
def _changes(old, new) -> list:
    """Lines naming each calibration value that differs between cameras ``old`` and
    ``new``."""
    lines = []
    if (old.width, old.height) != (new.width, new.height):
        lines.append(f'resolution {old.width}x{old.height} -> {new.width}x{new.height}')
    for key in ('fx', 'fy', 'cx', 'cy'):
        a, b = getattr(old, key), getattr(new, key)
        if a != b:
            lines.append(f'{key} {a:.4f} -> {b:.4f} px')
    if old.dist.shape != new.dist.shape or np.any(old.dist != new.dist):
        lines.append(f'distortion ({old.distortion_model}) '
                     + ' '.join(f'{v:.6g}' for v in old.dist)
                     + f' -> ({new.distortion_model}) ' + ' '.join(f'{v:.6g}' for v in new.dist))
    return lines


def cmd_import(args) -> int:
    from pp_vision.calibration.camera_info import camera_with_info, read_camera_info_yaml
    _check_outputs(args)
    rig = _load_rig(args.rig)
    cam = _camera_in(rig, args.camera)
    if not Path(args.camera_info).is_file():
        raise FileNotFoundError(f'--camera-info {args.camera_info}: no such file')
    info = read_camera_info_yaml(args.camera_info)
    if info.k[1] != 0.0:
        raise ValueError(f'{args.camera_info}: camera_matrix.data[1]: skew {info.k[1]!r} px, '
                         'which the rig file cannot hold (intrinsics: fx, fy, cx, cy)')
    if info.camera_name and info.camera_name != args.camera:
        print(f'pp: warning: {args.camera_info} is the calibration of camera '
              f'{info.camera_name!r}; imported as {args.camera}', file=sys.stderr)
    if np.abs(np.array(info.r) - np.eye(3).reshape(-1)).max() > 1e-9:
        print(f'pp: warning: {args.camera_info}: the rectification matrix is not the '
              'identity (a stereo rectification); the rig keeps K and D only', file=sys.stderr)
    new = camera_with_info(cam, info)
    changes = _changes(cam, new)
    for line in changes:
        print(f'{args.camera}: {line}')
    if not changes:
        print(f'{args.camera}: the file has the calibration of the rig already')
    source = f'camera_info:{Path(args.camera_info).name}'
    out = args.out or args.rig
    _write_rig(rig.with_camera(new, {'intrinsics': {'date': _now(), 'source': source}}), out)
    if args.json:
        from pp_common.jsonio import write_json
        write_json(args.json, {
            'camera': args.camera, 'camera_name_in_file': info.camera_name,
            'resolution': [new.width, new.height], 'K': new.K.tolist(),
            'distortion_model': new.distortion_model,
            'D': [float(v) for v in new.dist], 'changed': changes, 'source': source,
            'rig': str(out)})
    return 0


def cmd_export(args) -> int:
    from pp_vision.calibration.camera_info import from_camera, write_camera_info_yaml
    _check_outputs(args)
    rig = _load_rig(args.rig)
    info = from_camera(_camera_in(rig, args.camera))
    write_camera_info_yaml(info, args.out)
    print(f'{args.camera}: {info.width}x{info.height}, {info.distortion_model} with '
          f'{len(info.d)} coefficients; wrote {args.out}')
    return 0


COMMANDS = {'intrinsics': cmd_intrinsics, 'extrinsics': cmd_extrinsics, 'stereo': cmd_stereo,
            'import': cmd_import, 'export': cmd_export}


def cmd_calibrate_rig(args) -> int:
    """Run `pp calibrate intrinsics|extrinsics|stereo|import|export` (exit 1: a failed
    check)."""
    try:
        return COMMANDS[args.calibrate_command](args)
    except CalibrationFailed as exc:
        print(f'pp: error: {one_line(exc)}', file=sys.stderr)
        return 1


def add_calibrate_parser(sub):
    """Add `calibrate` (ball, intrinsics, extrinsics, stereo, import, export) to the `pp`
    subparsers."""
    from pp_bringup.commands.detect import add_calibrate_ball_parser
    calibrate = sub.add_parser('calibrate', help='calibration tools')
    calsub = calibrate.add_subparsers(dest='calibrate_command', metavar='WHAT', required=True)
    add_calibrate_ball_parser(calsub)
    add_calibrate_rig_parsers(calsub)
    for name in COMMANDS:
        calsub.choices[name].set_defaults(handler=cmd_calibrate_rig)
    return calibrate
