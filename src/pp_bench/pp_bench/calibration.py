"""`pp bench calibration`: the rig calibration against simulated cameras of known parameters.

For every camera of the shipped rigs (config/rigs/paper000.yaml, quad200.yaml), at full
resolution (pp_sim.calibration_views):

1. ``views`` checkerboard views (13 x 9 squares of 60 mm, paper 000's board) are rendered
   through the true camera and the corners found by the calibration's own detector
   (`pp_vision.calibration.rig_calibration.find_corners`: OpenCV's detection and sub-pixel
   refinement); four boards lying on the table (two per half) are rendered and detected the same
   way where the camera sees them whole with squares of at least 10 px (smaller ones OpenCV
   does not find reliably, and a user would not photograph).
2. Per corner-noise level, Gaussian noise of that standard deviation per coordinate is
   added to the detected corners and to the table features' true image points (the points
   a user clicks), then the intrinsics are calibrated (`calibrate_corners`) and the pose
   solved (`pp_vision.calibration.table_calibration.solve_extrinsics`, starting from a nominal pose
   10 cm and 3 degrees off the truth, as a rig file's hand-measured pose is).
3. The figures against the truth: focal length error (the worse of fx, fy) [%], principal
   point error [px], camera position error [mm], rotation error [deg], the calibration's
   RMS reprojection error [px], and the stereo error: points of the flight volume, projected
   exactly through the true cameras, triangulated with the calibrated rig from every
   camera that sees them (least squares of the rays); the camera's figure is the mean 3D
   error over the points it sees with at least one other camera [mm] (the error the
   calibration alone causes).

Level 0.0 is the detector's own error (no noise added). Seeds are fixed, so a run
reproduces its figures. Targets: focal within 0.5 %, position within 5 mm, rotation
within 0.2 deg at 0.3 px.
"""

import math
import time
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from pp_common import seeds
from pp_common.config import config_path
from pp_sim.calibration_views import (
    BoardPose, BoardRenderer, board_poses, perturbed_camera, table_view_points)
from pp_vision.camera import CameraModel
from pp_vision.rig import load_rig
from pp_vision.calibration.rig_calibration import BoardSpec, calibrate_corners, find_corners
from pp_vision.calibration.table_calibration import (
    BoardPlacement, BoardView, rotation_error_deg, solve_extrinsics, TABLE_FEATURES)
from pp_vision.triangulation import least_squares

RIGS = ('paper000', 'quad200')
NOISE_LEVELS = (0.0, 0.1, 0.3, 0.5)
HEADLINE = 0.3
BOARD = BoardSpec(13, 9, 0.060)
#: boards lying on the table, two per half (right and left), x along the table
PLACEMENTS = tuple(BoardPlacement(name, (x, y, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
                   for name, x, y in (('near_right', 0.30, -0.70), ('near_left', 0.30, 0.18),
                                      ('far_right', 1.66, -0.70), ('far_left', 1.66, 0.18)))
TARGETS = {'focal_error_pct': 0.5, 'position_error_mm': 5.0, 'rotation_error_deg': 0.2}
#: smallest board square [px] a board on the table is photographed at (smaller: skipped)
MIN_SQUARE_PX = 10.0
FIGURES = ('focal_error_pct', 'principal_point_error_px', 'position_error_mm',
           'rotation_error_deg', 'rms_px', 'stereo_error_mm')


def _grid() -> np.ndarray:
    """Test points over the flight volume x in [-0.2, 2.9], |y| <= 0.9, z in [0, 0.6] m."""
    axes = [np.linspace(-0.2, 2.9, 8), np.linspace(-0.9, 0.9, 5), np.linspace(0.0, 0.6, 3)]
    return np.array(np.meshgrid(*axes, indexing='ij')).reshape(3, -1).T


def _aligned_error(found: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Corner errors [px] in whichever of the two grid orders matches."""
    a = np.linalg.norm(found - truth, axis=1)
    b = np.linalg.norm(found[::-1] - truth, axis=1)
    return a if a.mean() <= b.mean() else b


def _with_intrinsics(cam: CameraModel, K: np.ndarray, dist: np.ndarray) -> CameraModel:
    return CameraModel(name=cam.name, frame_id=cam.frame_id, width=cam.width,
                       height=cam.height, fps=cam.fps, exposure=cam.exposure, K=K, dist=dist,
                       R_cam_from_table=np.eye(3), t_cam_from_table=np.zeros(3))


def _placement_pose(cam: CameraModel, place: BoardPlacement) -> BoardPose:
    A = np.column_stack([place.x_axis, place.y_axis, np.cross(place.x_axis, place.y_axis)])
    return BoardPose(R=cam.R_cam_from_table @ A,
                     t=cam.R_cam_from_table @ np.asarray(place.origin) + cam.t_cam_from_table)


def render_camera(cam: CameraModel, views: int, seed: int) -> dict:
    """Rendered and detected board corners of one camera: the views and the table boards."""
    renderer = BoardRenderer(cam, BOARD)
    rng = np.random.default_rng(seed)
    corners, errors = [], []
    for pose in board_poses(cam, BOARD, views, seed=seed):
        img = renderer.render(pose, rng)
        found = find_corners(img, BOARD.pattern)
        if found is not None:
            corners.append(found)
            errors.append(_aligned_error(found, renderer.corners(pose)))
    table = []
    obj = BOARD.object_points()
    for place in PLACEMENTS:
        pts = place.table_points(obj)
        if not cam.in_view(pts, margin=10.0).all():
            continue
        grid = cam.project(pts).reshape(BOARD.pattern[1], BOARD.pattern[0], 2)
        side = min(np.linalg.norm(np.diff(grid, axis=0), axis=2).min(),
                   np.linalg.norm(np.diff(grid, axis=1), axis=2).min())
        if side < MIN_SQUARE_PX:
            continue
        found = find_corners(renderer.render(_placement_pose(cam, place), rng), BOARD.pattern)
        if found is not None:
            table.append((place, pts, found))
    err = np.concatenate(errors) if errors else np.array([np.nan])
    return {'corners': corners, 'table': table, 'views_found': len(corners),
            'corner_error_rms_px': float(np.sqrt(np.mean(err ** 2))),
            'table_boards': [p.name for p, _, _ in table]}


def calibrate_camera(cam: CameraModel, data: dict, noise: float, seed: int) -> dict:
    """One camera at one noise level: the calibrated camera and its errors."""
    rng = np.random.default_rng(seed)
    noisy = [c + rng.normal(0.0, noise, c.shape) for c in data['corners']]
    rms, K, dist, _, _ = calibrate_corners(noisy, BOARD, (cam.width, cam.height))
    cal = _with_intrinsics(cam, K, dist)
    pts = table_view_points(cam, noise, rng)
    views = [BoardView(p.name, tp, c + rng.normal(0.0, noise, c.shape), BOARD.pattern)
             for p, tp, c in data['table']]
    nominal = perturbed_camera(cam, 3.0, 0.10, seed)
    ext = solve_extrinsics(cal, pts, TABLE_FEATURES, views, nominal_center=nominal.center)
    calibrated = CameraModel.from_pose(
        name=cam.name, frame_id=cam.frame_id, width=cam.width, height=cam.height,
        fps=cam.fps, exposure=cam.exposure, K=K, dist=dist,
        R_table_from_cam=ext.R_table_from_cam, position=ext.position)
    return {'camera': calibrated, 'figures': {
        'focal_error_pct': 100.0 * max(abs(K[0, 0] / cam.fx - 1.0), abs(K[1, 1] / cam.fy - 1.0)),
        'principal_point_error_px': float(math.hypot(K[0, 2] - cam.cx, K[1, 2] - cam.cy)),
        'position_error_mm': float(np.linalg.norm(ext.position - cam.center) * 1000.0),
        'rotation_error_deg': rotation_error_deg(ext.R_table_from_cam, cam.R_table_from_cam),
        'rms_px': rms, 'extrinsics_rms_px': ext.rms_px, 'table_points': ext.n_points}}


def stereo_errors(truth: Dict[str, CameraModel], calibrated: Dict[str, CameraModel]
                  ) -> Dict[str, float]:
    """Per camera: mean 3D error [mm] of the flight-volume points it sees with another
    camera, each triangulated from all cameras that see it (exact pixels, calibrated rig)."""
    pts = _grid()
    names = list(truth)
    seen = {n: truth[n].in_view(pts, margin=5.0) for n in names}
    err = np.full(len(pts), np.nan)
    for i, p in enumerate(pts):
        cams = [n for n in names if seen[n][i]]
        if len(cams) < 2:
            continue
        origins, dirs = [], []
        for n in cams:
            o, d = calibrated[n].ray(truth[n].project(p[None, :]))
            origins.append(o)
            dirs.append(d[0])
        err[i] = np.linalg.norm(least_squares(np.array(origins), np.array(dirs)) - p) * 1e3
    out = {}
    for n in names:
        mask = seen[n] & np.isfinite(err)
        out[n] = float(np.mean(err[mask])) if mask.any() else math.nan
    return out


def bench_calibration(rigs: Sequence[str] = RIGS, views: int = 30,
                      noise_levels: Sequence[float] = NOISE_LEVELS,
                      seed: int = seeds.CALIBRATION_BENCH,
                      draws: int = 10,
                      progress: Optional[Callable[[str], None]] = print) -> dict:
    """The simulated check over every camera of ``rigs`` (see the module docstring).

    At the headline noise level the calibration is also repeated over ``draws`` further
    noise draws (same rendered views): the worst figure of each camera over them is
    ``headline_draws``, so that a target met by one lucky draw shows.
    """
    levels: Dict[str, Dict[str, dict]] = {f'{s:g}': {} for s in noise_levels}
    spread: Dict[str, Dict[str, float]] = {}
    detection: Dict[str, dict] = {}
    t0 = time.perf_counter()
    for k, rig_name in enumerate(rigs):
        rig = load_rig(config_path(f'rigs/{rig_name}.yaml'))
        data = {}
        for j, (name, cam) in enumerate(rig.cameras.items()):
            data[name] = render_camera(cam, views, seed + 100 * k + j)
            d = data[name]
            detection[f'{rig_name}/{name}'] = {
                'views_found': d['views_found'], 'views': views,
                'corner_error_rms_px': d['corner_error_rms_px'],
                'table_boards': d['table_boards']}
            if progress:
                progress(f'{rig_name}/{name}: {d["views_found"]} of {views} views found, '
                         f'corner error {d["corner_error_rms_px"]:.3f} px RMS, boards on the '
                         f'table: {", ".join(d["table_boards"]) or "none"} '
                         f'({time.perf_counter() - t0:.0f} s)')
        for s in noise_levels:
            cal = {n: calibrate_camera(rig[n], data[n], s, seed + 7 * k + j + int(s * 1000))
                   for j, n in enumerate(rig.cameras)}
            stereo = stereo_errors(rig.cameras, {n: c['camera'] for n, c in cal.items()})
            for n, c in cal.items():
                levels[f'{s:g}'][f'{rig_name}/{n}'] = dict(c['figures'],
                                                           stereo_error_mm=stereo[n])
        for r in range(draws):
            cal = {n: calibrate_camera(rig[n], data[n], HEADLINE, 10_000 + 97 * r + 7 * k + j)
                   for j, n in enumerate(rig.cameras)}
            stereo = stereo_errors(rig.cameras, {n: c['camera'] for n, c in cal.items()})
            for n, c in cal.items():
                worst = spread.setdefault(f'{rig_name}/{n}', {})
                for key, v in dict(c['figures'], stereo_error_mm=stereo[n]).items():
                    if key in FIGURES:
                        worst[key] = max(worst.get(key, 0.0), v)
        if progress and draws:
            progress(f'{rig_name}: calibrated at {len(noise_levels)} noise levels and '
                     f'{draws} more draws at {HEADLINE} px ({time.perf_counter() - t0:.0f} s)')
    head = levels.get(f'{HEADLINE:g}', {})
    met = {key: all(f[key] <= lim for f in head.values()) for key, lim in TARGETS.items()}
    met_draws = {key: all(f[key] <= lim for f in spread.values())
                 for key, lim in TARGETS.items()} if spread else {}
    return {'cameras': {n: {k: f[k] for k in FIGURES} for n, f in head.items()},
            'noise_levels': {s: {'cameras': cams} for s, cams in levels.items()},
            'detection': detection, 'board': {'squares': BOARD.label, 'square_m': BOARD.square},
            'views': views, 'seed': seed, 'headline_noise_px': HEADLINE,
            'targets': TARGETS, 'targets_met': met,
            'headline_draws': {'draws': draws, 'worst': spread,
                               'targets_met': met_draws},
            'elapsed_s': round(time.perf_counter() - t0, 1)}


def format_calibration(res: dict) -> str:
    """The benchmark's tables: the headline level, then the worst camera per level."""
    lines = [f'rig calibration, simulated: {res["views"]} board views per camera '
             f'({res["board"]["squares"]} squares of {res["board"]["square_m"] * 1000:g} mm), '
             f'table features and boards on the table, corner noise '
             f'{res["headline_noise_px"]} px',
             f'{"camera":<24} {"focal %":>8} {"pp px":>6} {"pos mm":>7} {"rot deg":>8} '
             f'{"rms px":>7} {"stereo mm":>9} det px']
    for n, f in res['cameras'].items():
        det = res['detection'].get(n, {}).get('corner_error_rms_px', math.nan)
        lines.append(f'{n:<24} {f["focal_error_pct"]:8.3f} {f["principal_point_error_px"]:6.2f} '
                     f'{f["position_error_mm"]:7.2f} {f["rotation_error_deg"]:8.3f} '
                     f'{f["rms_px"]:7.3f} {f["stereo_error_mm"]:9.2f} {det:7.3f}')
    lines += ['', 'worst camera per corner-noise level (0: the detector alone):',
              f'{"noise px":>8} {"focal %":>8} {"pp px":>6} {"pos mm":>7} {"rot deg":>8} '
              f'{"rms px":>7} {"stereo mm":>9}']
    for s, lev in res['noise_levels'].items():
        cams: List[dict] = list(lev['cameras'].values())
        worst = {k: max(c[k] for c in cams) for k in FIGURES}
        lines.append(f'{s:>8} {worst["focal_error_pct"]:8.3f} '
                     f'{worst["principal_point_error_px"]:6.2f} '
                     f'{worst["position_error_mm"]:7.2f} {worst["rotation_error_deg"]:8.3f} '
                     f'{worst["rms_px"]:7.3f} {worst["stereo_error_mm"]:9.2f}')
    hd = res.get('headline_draws', {})
    if hd.get('worst'):
        header = lines[1][:-len(' det px')]
        lines += ['', f'worst of {hd["draws"]} more noise draws at '
                      f'{res["headline_noise_px"]} px, per camera:', header]
        for n, f in hd['worst'].items():
            lines.append(f'{n:<24} {f["focal_error_pct"]:8.3f} '
                         f'{f["principal_point_error_px"]:6.2f} {f["position_error_mm"]:7.2f} '
                         f'{f["rotation_error_deg"]:8.3f} {f["rms_px"]:7.3f} '
                         f'{f["stereo_error_mm"]:9.2f}')
    for title, met in (('the headline draw', res['targets_met']),
                       ('every draw', hd.get('targets_met') or {})):
        if met:
            lines.append(f'targets at {res["headline_noise_px"]} px (focal <= 0.5 %, position '
                         f'<= 5 mm, rotation <= 0.2 deg), {title}: '
                         + ', '.join(f'{k} {"met" if v else "MISSED"}' for k, v in met.items()))
    return '\n'.join(lines)
