"""Rig calibration, step two: each camera's pose in the ``table`` frame, and the stereo check.

Paper 000 (section 2.3.1, Tables 3-4) gives each camera's extrinsics in the robot's frame.
Here (`pp calibrate extrinsics`, docs/CAMERAS.md "Calibrating a real rig"):

* Known points: the table features of :data:`TABLE_FEATURES` (pp_physics' ITTF table),
  features a points file adds (markers with measured positions), and the inner corners of a
  checkerboard lying at a known place on the table (:class:`BoardPlacement`, detected in the
  camera's image of it by `pp_vision.calibration.rig_calibration.find_corners`).
* The pose (:func:`solve_extrinsics`): PnP on all of them (``cv2.solvePnP`` SQPnP, refined
  by ``cv2.solvePnPRefineLM``) with the camera's calibrated K and distortion, and the
  reprojection error of every point. A board's corner order is ambiguous (OpenCV may start
  at either end): the order whose pose puts the camera nearer its nominal position in the
  rig file is taken.
* The stereo check (:func:`stereo_check`): every named point seen by two or more calibrated
  cameras triangulated (least squares of the rays, `pp_vision.triangulation`) and compared
  with its known position [mm]. Points listed under ``check`` in the points file are left
  out of the PnP, so their error is an independent check.

The points file (YAML, or CSV with the header ``camera,feature,u,v`` and optional
``x,y,z``) is read by :func:`read_points_file`; its format is in docs/CAMERAS.md.
A plain core (numpy, OpenCV, yaml; no rclpy).
"""

from dataclasses import dataclass, field
import csv
import math
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import cv2
import numpy as np
import yaml

from pp_physics.geometry import (
    NET_HALF_LENGTH, NET_HEIGHT, NET_X, TABLE_LENGTH, TABLE_WIDTH)
from pp_vision.camera import CameraModel
from pp_vision.triangulation import least_squares

_W2 = 0.5 * TABLE_WIDTH
#: Table features with known positions in the ``table`` frame [m] (pp_physics.geometry: the
#: ITTF table). Corners are the outer corners of the playing surface (the outer edge of the
#: 2 cm white lines); ``end_*_center`` where the centre line meets an end line; ``net_side_*``
#: where the net's plane crosses a side line on the surface; ``net_post_*_top`` the top outer
#: end of the net at a post; ``net_center_top`` the top of the net above the centre line.
TABLE_FEATURES: Dict[str, Tuple[float, float, float]] = {
    'corner_robot_right': (0.0, -_W2, 0.0),
    'corner_robot_left': (0.0, _W2, 0.0),
    'corner_opponent_right': (TABLE_LENGTH, -_W2, 0.0),
    'corner_opponent_left': (TABLE_LENGTH, _W2, 0.0),
    'end_robot_center': (0.0, 0.0, 0.0),
    'end_opponent_center': (TABLE_LENGTH, 0.0, 0.0),
    'net_side_right': (NET_X, -_W2, 0.0),
    'net_side_left': (NET_X, _W2, 0.0),
    'net_post_right_top': (NET_X, -NET_HALF_LENGTH, NET_HEIGHT),
    'net_post_left_top': (NET_X, NET_HALF_LENGTH, NET_HEIGHT),
    'net_center_top': (NET_X, 0.0, NET_HEIGHT),
}

#: fewest known points PnP is run with (4 determine the pose; 2 more check it)
MIN_TABLE_POINTS = 6

_POINTS_KEYS = {'points', 'features', 'check', 'boards'}
_BOARD_KEYS = {'origin', 'x_axis', 'y_axis'}


# ---------------------------------------------------------------------- the points file
@dataclass(frozen=True)
class BoardPlacement:
    """A checkerboard lying at a known place: its inner corner (0, 0) at ``origin`` [m] and
    its x and y axes (the board frame of `rig_calibration.BoardSpec.object_points`) along
    the unit table-frame directions ``x_axis`` and ``y_axis``."""

    name: str
    origin: Tuple[float, float, float]
    x_axis: Tuple[float, float, float]
    y_axis: Tuple[float, float, float]

    def table_points(self, board_points: np.ndarray) -> np.ndarray:
        """(N, 3) table-frame positions of the board's (N, 3) board-frame corners [m]."""
        o, x, y = (np.asarray(v, dtype=np.float64) for v in (self.origin, self.x_axis,
                                                             self.y_axis))
        return o + board_points[:, :1] * x + board_points[:, 1:2] * y


@dataclass
class PointsFile:
    """A parsed points file.

    Attributes:
        points: camera -> feature -> raw pixel (u, v) [px].
        features: feature -> table-frame position [m] (:data:`TABLE_FEATURES` and the
            file's own).
        check: features kept out of the PnP (stereo check only).
        boards: placement name -> :class:`BoardPlacement` (images named after them).
    """

    points: Dict[str, Dict[str, Tuple[float, float]]]
    features: Dict[str, Tuple[float, float, float]]
    check: List[str] = field(default_factory=list)
    boards: Dict[str, BoardPlacement] = field(default_factory=dict)


def _numbers(value, n: int, where: str) -> Tuple[float, ...]:
    """``n`` finite numbers, else ValueError naming ``where``."""
    if not isinstance(value, (list, tuple)) or len(value) != n or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in value):
        raise ValueError(f'{where}: expected {n} finite numbers, got {value!r}')
    return tuple(float(v) for v in value)


def _unit(value, where: str) -> Tuple[float, float, float]:
    """A table-frame direction, normalised."""
    v = np.array(_numbers(value, 3, where))
    n = np.linalg.norm(v)
    if n < 1e-9:
        raise ValueError(f'{where}: must be a non-zero direction')
    return tuple(float(c) for c in v / n)


def points_from_dict(data, where: str) -> PointsFile:
    """Validate a parsed YAML points file (format in docs/CAMERAS.md)."""
    if not isinstance(data, Mapping):
        raise ValueError(f'{where}: expected a mapping with `points`')
    unknown = sorted(set(map(str, data)) - _POINTS_KEYS)
    if unknown:
        raise ValueError(f'{where}: {unknown[0]}: unknown key (allowed: '
                         f'{", ".join(sorted(_POINTS_KEYS))})')
    features = dict(TABLE_FEATURES)
    for name, xyz in (data.get('features') or {}).items():
        features[str(name)] = _numbers(xyz, 3, f'{where}: features.{name}')
    boards = {}
    for name, entry in (data.get('boards') or {}).items():
        at = f'{where}: boards.{name}'
        if not isinstance(entry, Mapping) or set(entry) != _BOARD_KEYS:
            raise ValueError(f'{at}: expected origin, x_axis and y_axis')
        x, y = _unit(entry['x_axis'], f'{at}.x_axis'), _unit(entry['y_axis'], f'{at}.y_axis')
        if abs(float(np.dot(x, y))) > 1e-3:
            raise ValueError(f'{at}: x_axis and y_axis must be perpendicular')
        boards[str(name)] = BoardPlacement(str(name), _numbers(entry['origin'], 3,
                                                               f'{at}.origin'), x, y)
    pts = data.get('points') or {}
    if not isinstance(pts, Mapping):
        raise ValueError(f'{where}: points: expected camera -> feature -> [u, v]')
    points: Dict[str, Dict[str, Tuple[float, float]]] = {}
    for cam, entries in pts.items():
        if not isinstance(entries, Mapping):
            raise ValueError(f'{where}: points.{cam}: expected feature -> [u, v]')
        points[str(cam)] = {}
        for feat, uv in entries.items():
            if str(feat) not in features:
                raise ValueError(f'{where}: points.{cam}.{feat}: unknown feature (known: '
                                 f'{", ".join(sorted(features))}; add it under features)')
            points[str(cam)][str(feat)] = _numbers(uv, 2, f'{where}: points.{cam}.{feat}')
    check = data.get('check') or []
    if not isinstance(check, list) or not all(str(c) in features for c in check):
        raise ValueError(f'{where}: check: expected a list of known features, got {check!r}')
    return PointsFile(points=points, features=features, check=[str(c) for c in check],
                      boards=boards)


def _points_from_csv(path: Path) -> dict:
    """A CSV points file as the YAML mapping (`camera,feature,u,v[,x,y,z]`)."""
    data: dict = {'points': {}, 'features': {}}
    with open(path, newline='', encoding='utf-8') as f:
        reader = csv.DictReader(f)
        need = {'camera', 'feature', 'u', 'v'}
        if not reader.fieldnames or not need <= set(reader.fieldnames):
            raise ValueError(f'{path}: expected the header camera,feature,u,v[,x,y,z]')
        for k, row in enumerate(reader, start=2):
            try:
                uv = [float(row['u']), float(row['v'])]
                xyz = [row.get(c) for c in ('x', 'y', 'z')]
                if all(c not in (None, '') for c in xyz):
                    data['features'][row['feature']] = [float(c) for c in xyz]
            except ValueError as exc:
                raise ValueError(f'{path}: line {k}: {exc}') from exc
            data['points'].setdefault(row['camera'], {})[row['feature']] = uv
    return data


def read_points_file(path) -> PointsFile:
    """Read a points file, YAML (``.yaml``/``.yml``) or CSV (``.csv``)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f'--points {path}: no such file')
    if p.suffix.lower() == '.csv':
        return points_from_dict(_points_from_csv(p), str(path))
    try:
        data = yaml.safe_load(p.read_text(encoding='utf-8'))
    except yaml.YAMLError as exc:
        raise ValueError(f'{path}: not valid YAML: {exc}') from exc
    return points_from_dict(data, str(path))


def write_points_file(path, points: Mapping[str, Mapping[str, Sequence[float]]],
                      features: Optional[Mapping[str, Sequence[float]]] = None,
                      check: Sequence[str] = ()) -> None:
    """Write a points file (format in docs/CAMERAS.md): per camera, feature -> [u, v]."""
    data: dict = {'points': {cam: {k: [round(float(u), 4), round(float(v), 4)]
                                   for k, (u, v) in pts.items()}
                             for cam, pts in points.items()}}
    if features:
        data['features'] = {k: [float(c) for c in xyz] for k, xyz in features.items()}
    if check:
        data['check'] = list(check)
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump(data, f, sort_keys=False, default_flow_style=None)


# ---------------------------------------------------------------------- the pose
@dataclass
class ExtrinsicsResult:
    """A camera's pose in the table frame.

    Attributes:
        R_table_from_cam: orientation of the optical frame in ``table``.
        position: camera centre in ``table`` [m].
        rms_px: RMS reprojection error over all points [px].
        residuals_px: feature -> reprojection error [px] (table and file features).
        boards_rms_px: board placement -> RMS reprojection error of its corners [px].
        board_points: board corners among the points.
    """

    R_table_from_cam: np.ndarray
    position: np.ndarray
    rms_px: float
    residuals_px: Dict[str, float]
    boards_rms_px: Dict[str, float] = field(default_factory=dict)
    board_points: int = 0

    @property
    def max_error_px(self) -> float:
        """Largest reprojection error of a named feature [px] (0 without features)."""
        return max(self.residuals_px.values(), default=0.0)

    @property
    def n_points(self) -> int:
        """Points the pose was solved from."""
        return len(self.residuals_px) + self.board_points


def _pnp(camera: CameraModel, obj: np.ndarray, img: np.ndarray
         ) -> Tuple[np.ndarray, np.ndarray]:
    """(R_cam_from_table, t_cam_from_table) by SQPnP refined by Levenberg-Marquardt."""
    ok, rvec, tvec = cv2.solvePnP(obj, img, camera.K, camera.dist, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        raise ValueError(f'{camera.name}: PnP found no pose for the {len(obj)} points')
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, camera.K, camera.dist, rvec, tvec,
                                      (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT,
                                       200, 1e-14))
    return cv2.Rodrigues(rvec)[0], np.asarray(tvec, dtype=np.float64).reshape(3)


@dataclass(frozen=True)
class BoardView:
    """A board lying at a known place seen by one camera: its ``name`` (the placement),
    (N, 3) ``table_points`` [m] in the board's corner order, (N, 2) detected ``corners`` [px]
    and OpenCV's ``pattern`` (inner corners per row, per column)."""

    name: str
    table_points: np.ndarray
    corners: np.ndarray
    pattern: Tuple[int, int]


def _orient_board(camera: CameraModel, view: BoardView,
                  nominal_center: Optional[np.ndarray]) -> np.ndarray:
    """The view's corners in the order of its table points.

    OpenCV may start the corner grid at any end, and a board seen from its other face
    mirrors it; of the four orders the ones a pose fits (RMS within twice the best) are
    kept, and of those the one whose pose puts the camera nearest ``nominal_center`` (the
    best fit without one).
    """
    nx, ny = view.pattern
    grid = np.asarray(view.corners, dtype=np.float64).reshape(ny, nx, 2)
    cands = [grid, grid[::-1, ::-1], grid[:, ::-1], grid[::-1, :]]
    fits = []
    for g in cands:
        c = g.reshape(-1, 2)
        try:
            R, t = _pnp(camera, view.table_points, c)
        except (ValueError, cv2.error):
            continue
        if np.any((view.table_points @ R.T + t)[:, 2] <= 0.0):
            continue
        proj = cv2.projectPoints(view.table_points, cv2.Rodrigues(R)[0], t, camera.K,
                                 camera.dist)[0].reshape(-1, 2)
        rms = float(np.sqrt(np.mean(np.sum((proj - c) ** 2, axis=1))))
        fits.append((rms, c, -R.T @ t))
    if not fits:
        raise ValueError(f'{camera.name}: board {view.name}: no pose fits its corners')
    best = min(f[0] for f in fits)
    good = [f for f in fits if f[0] <= 2.0 * best + 1e-9]
    if nominal_center is None:
        return min(good, key=lambda f: f[0])[1]
    return min(good, key=lambda f: float(np.linalg.norm(f[2] - nominal_center)))[1]


def solve_extrinsics(camera: CameraModel, image_points: Mapping[str, Sequence[float]],
                     features: Mapping[str, Sequence[float]],
                     board_views: Sequence[BoardView] = (),
                     nominal_center: Optional[Sequence[float]] = None,
                     min_points: int = MIN_TABLE_POINTS) -> ExtrinsicsResult:
    """Pose of ``camera`` (its K and distortion) from known points.

    ``image_points``: feature -> raw (distorted) pixel (u, v); ``features``: feature ->
    table-frame position [m]; ``board_views``: boards lying at known places;
    ``nominal_center``: the camera's position in the rig file [m],
    used to order a board's corners. Raises ValueError naming the camera when a feature is
    unknown, fewer than ``min_points`` points are given, or the pose puts points behind it.
    """
    unknown = sorted(set(image_points) - set(features))
    if unknown:
        raise ValueError(f'{camera.name}: unknown feature {unknown[0]!r} (known: '
                         f'{", ".join(sorted(features))})')
    names = sorted(image_points)
    nominal = None if nominal_center is None else np.asarray(nominal_center, dtype=float)
    objs = [np.array([features[n] for n in names], dtype=np.float64).reshape(-1, 3)]
    imgs = [np.array([image_points[n] for n in names], dtype=np.float64).reshape(-1, 2)]
    boards = []
    for view in board_views:
        corners = _orient_board(camera, view, nominal)
        objs.append(np.asarray(view.table_points, dtype=np.float64))
        imgs.append(corners)
        boards.append((view.name, len(corners)))
    obj, img = np.concatenate(objs), np.concatenate(imgs)
    if len(obj) < min_points:
        raise ValueError(f'{camera.name}: sees {len(obj)} known table points, need at least '
                         f'{min_points} (add the features it sees to the points file, or a '
                         'board on the table)')
    R_ct, t_ct = _pnp(camera, obj, img)
    if np.any((obj @ R_ct.T + t_ct)[:, 2] <= 0.0):
        raise ValueError(f'{camera.name}: the pose puts table points behind the camera; '
                         'check the points file')
    rvec = cv2.Rodrigues(R_ct)[0]
    proj = cv2.projectPoints(obj, rvec, t_ct, camera.K, camera.dist)[0].reshape(-1, 2)
    err = np.linalg.norm(proj - img, axis=1)
    res = ExtrinsicsResult(R_table_from_cam=R_ct.T, position=-R_ct.T @ t_ct,
                           rms_px=float(np.sqrt(np.mean(err ** 2))),
                           residuals_px={n: float(e) for n, e in zip(names, err)})
    k = len(names)
    for bname, n in boards:
        res.boards_rms_px[bname] = float(np.sqrt(np.mean(err[k:k + n] ** 2)))
        k += n
    res.board_points = k - len(names)
    return res


def rotation_error_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle [deg] of the rotation between two orientations."""
    c = (np.trace(np.asarray(R_a) @ np.asarray(R_b).T) - 1.0) / 2.0
    return math.degrees(math.acos(float(np.clip(c, -1.0, 1.0))))


# ---------------------------------------------------------------------- stereo check
@dataclass
class StereoCheck:
    """Known points triangulated from the calibrated cameras that see them.

    Attributes:
        errors_mm: feature -> 3D error [mm] of its triangulated position.
        cameras: feature -> the cameras it was triangulated from.
    """

    errors_mm: Dict[str, float]
    cameras: Dict[str, List[str]]

    @property
    def mean_mm(self) -> float:
        """Mean 3D error [mm] (NaN without points)."""
        return float(np.mean(list(self.errors_mm.values()))) if self.errors_mm else math.nan

    @property
    def max_mm(self) -> float:
        """Largest 3D error [mm] (NaN without points)."""
        return float(max(self.errors_mm.values())) if self.errors_mm else math.nan


def stereo_check(cameras: Mapping[str, CameraModel],
                 points: Mapping[str, Mapping[str, Sequence[float]]],
                 features: Mapping[str, Sequence[float]]) -> StereoCheck:
    """Triangulate every feature that two or more of ``cameras`` see in ``points``
    (camera -> feature -> raw pixel) and compare with its position in ``features`` [m]."""
    seen: Dict[str, List[str]] = {}
    for cam_name, pts in points.items():
        if cam_name in cameras:
            for feat in pts:
                if feat in features:
                    seen.setdefault(feat, []).append(cam_name)
    errors, used = {}, {}
    for feat, cams in sorted(seen.items()):
        if len(cams) < 2:
            continue
        origins, dirs = [], []
        for c in cams:
            o, d = cameras[c].ray(np.asarray(points[c][feat], dtype=np.float64))
            origins.append(o)
            dirs.append(d[0])
        p = least_squares(np.array(origins), np.array(dirs))
        errors[feat] = float(np.linalg.norm(p - np.asarray(features[feat])) * 1000.0)
        used[feat] = list(cams)
    return StereoCheck(errors_mm=errors, cameras=used)
