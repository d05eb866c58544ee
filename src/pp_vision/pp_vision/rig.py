"""Camera rig: a named set of calibrated cameras with roles, loaded from one YAML format.

The same file describes a simulated rig and a calibrated real one (see docs/CAMERAS.md)::

    name: paper000
    frame_id: table            # world frame all extrinsics are given in
    aux_switch_x: 0.7          # [m] paper 000: auxiliary camera used when ball x < this
    cameras:
      cam_right:
        frame_id: cam_right_optical
        role: main             # main | auxiliary; exactly two main cameras
        side: right            # left | right | center (robot's left is +y)
        resolution: [1280, 1024]
        fps: 169.0
        exposure: 0.002        # [s]
        pixel_noise: 0.3       # [px], optional, default 0.0
        intrinsics: {fx: 1043.3, fy: 1049.5, cx: 633.4, cy: 562.0}
        distortion: [k1, k2, p1, p2, k3]   # OpenCV; 4 values mean k3 = 0; 8 values are
                                           # the rational model, k1 k2 p1 p2 k3 k4 k5 k6
        extrinsics:            # either position + look_at (+ optional up) ...
          position: [0.3, -2.5, 2.0]
          look_at: [1.4, 0.0, 0.1]
        # ... or the pose of the optical frame in the table frame (as a TF transform):
        #   rotation_xyzw: [qx, qy, qz, qw]
        #   translation: [x, y, z]
        calibration:           # optional: what `pp calibrate` measured (metadata only)
          intrinsics: {date: '2026-12-15T12:00:00Z', images: 28, rejected: 2, rms_px: 0.21,
                       max_image_rms_px: 0.3, board: 13x9, square: 0.06}
          # or, imported from a ROS calibration file by `pp calibrate import`:
          #   intrinsics: {date: ..., source: 'camera_info:cam_right.yaml'}
          extrinsics: {date: ..., points: 96, rms_px: 0.3, max_error_px: 0.9,
                       features: [corner_robot_left, ...], boards: [near]}
    calibration:               # optional, rig level: the stereo check of `pp calibrate`
      stereo: {date: ..., points: 9, cameras: [cam_right, cam_left], mean_error_mm: 2.1,
               max_error_mm: 4.0}

The ``calibration`` metadata changes no camera: it says where the numbers came from.
"""

from dataclasses import dataclass, field
import math
import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import yaml

from pp_vision.camera import (
    CameraModel, intrinsic_matrix, look_at, quaternion_to_rotation, rotation_to_quaternion)

ROLE_MAIN = 'main'
ROLE_AUXILIARY = 'auxiliary'
ROLES = (ROLE_MAIN, ROLE_AUXILIARY)
SIDE_LEFT = 'left'
SIDE_RIGHT = 'right'
SIDE_CENTER = 'center'
SIDES = (SIDE_LEFT, SIDE_RIGHT, SIDE_CENTER)

_TOP_KEYS = {'name', 'frame_id', 'aux_switch_x', 'cameras', 'calibration'}
_CAMERA_KEYS = {'frame_id', 'role', 'side', 'resolution', 'fps', 'exposure', 'pixel_noise',
                'intrinsics', 'distortion', 'extrinsics', 'calibration'}
_CAMERA_REQUIRED = _CAMERA_KEYS - {'pixel_noise', 'side', 'calibration'}
_INTRINSIC_KEYS = {'fx', 'fy', 'cx', 'cy'}
_LOOK_AT_KEYS = {'position', 'look_at', 'up'}
_POSE_KEYS = {'rotation_xyzw', 'translation'}
#: the calibration metadata: section -> field -> kind (``str``, ``int`` >= 0, ``number``
#: >= 0, ``names``: a list of strings); camera sections and the rig's own
_META_FIELDS = {
    'intrinsics': {'date': 'str', 'images': 'int', 'rejected': 'int', 'rms_px': 'number',
                   'max_image_rms_px': 'number', 'board': 'str', 'square': 'number',
                   'source': 'str'},
    'extrinsics': {'date': 'str', 'points': 'int', 'rms_px': 'number',
                   'max_error_px': 'number', 'features': 'names', 'boards': 'names'},
    'stereo': {'date': 'str', 'points': 'int', 'cameras': 'names', 'mean_error_mm': 'number',
               'max_error_mm': 'number'},
}
_CAMERA_META = ('intrinsics', 'extrinsics')
_RIG_META = ('stereo',)


@dataclass(eq=False)
class Rig:
    """Cameras of one rig and the role of each, as paper 000's camera-selection rule needs.

    Attributes:
        cameras: camera name -> model, in file order.
        roles: camera name -> ``main`` or ``auxiliary``; exactly two cameras are ``main``.
        sides: camera name -> ``left``/``right``/``center`` side of the table (robot's view);
            the two main cameras are one ``left`` and one ``right``.
        name: rig name.
        frame_id: world frame of the extrinsics (``table``).
        aux_switch_x: [m] paper 000 uses an auxiliary camera when the ball's x is below this.
        calibration: the rig's calibration metadata (``stereo``), empty when none.
        camera_calibration: camera name -> its calibration metadata (``intrinsics``,
            ``extrinsics``); cameras without any are absent.
    """

    cameras: Dict[str, CameraModel]
    roles: Dict[str, str]
    sides: Dict[str, str] = field(default_factory=dict)
    name: str = 'rig'
    frame_id: str = 'table'
    aux_switch_x: float = 0.7
    calibration: Dict[str, Any] = field(default_factory=dict)
    camera_calibration: Dict[str, Dict[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Check that roles and sides cover the cameras and the main pair is left/right."""
        if not self.cameras:
            raise ValueError('cameras: a rig needs at least two cameras')
        for cam_name, cam in self.cameras.items():
            if not isinstance(cam, CameraModel):
                raise TypeError(f'cameras.{cam_name}: expected CameraModel, got {type(cam)}')
            if cam.name != cam_name:
                raise ValueError(f'cameras.{cam_name}: camera is named {cam.name!r}')
            if cam_name not in self.roles:
                raise ValueError(f'cameras.{cam_name}.role: missing')
            if self.roles[cam_name] not in ROLES:
                raise ValueError(f'cameras.{cam_name}.role: must be one of {ROLES}, '
                                 f'got {self.roles[cam_name]!r}')
            self.sides.setdefault(cam_name, SIDE_CENTER)
            if self.sides[cam_name] not in SIDES:
                raise ValueError(f'cameras.{cam_name}.side: must be one of {SIDES}, '
                                 f'got {self.sides[cam_name]!r}')
        extra = sorted((set(self.roles) | set(self.sides) | set(self.camera_calibration))
                       - set(self.cameras))
        if extra:
            raise ValueError(f'roles: names without a camera: {extra}')
        mains = self.main
        if len(mains) != 2:
            raise ValueError(f'cameras.*.role: exactly two cameras must be {ROLE_MAIN!r}, '
                             f'got {list(mains)}')
        if {self.sides[n] for n in mains} != {SIDE_LEFT, SIDE_RIGHT}:
            raise ValueError(f'cameras.{mains[0]}.side: the main pair must be one '
                             f'{SIDE_LEFT!r} and one {SIDE_RIGHT!r} camera')
        ids = [c.frame_id for c in self.cameras.values()]
        if len(set(ids)) != len(ids):
            raise ValueError(f'cameras.*.frame_id: frame ids must be unique, got {ids}')

    @property
    def names(self) -> List[str]:
        """Camera names in file order."""
        return list(self.cameras)

    @property
    def main(self) -> Tuple[str, ...]:
        """Names of the main cameras (two after validation), in file order."""
        return tuple(n for n in self.cameras if self.roles.get(n) == ROLE_MAIN)

    @property
    def auxiliary(self) -> Tuple[str, ...]:
        """Names of the auxiliary cameras, in file order."""
        return tuple(n for n in self.cameras if self.roles.get(n) == ROLE_AUXILIARY)

    def main_on_side(self, side: str) -> str:
        """The main camera on ``side`` (``left`` or ``right``)."""
        for n in self.main:
            if self.sides[n] == side:
                return n
        raise ValueError(f'side: no main camera on side {side!r}')

    def __getitem__(self, name: str) -> CameraModel:
        """Camera model by name."""
        return self.cameras[name]

    def select_cameras(self, position: Sequence[float],
                       aux_switch_x: Optional[float] = None) -> Tuple[str, str]:
        """Camera pair for a ball at ``position`` (table frame), after paper 000 section 2.1.

        With the ball at x >= ``aux_switch_x`` (default: the rig's) the two main cameras are
        used; closer to the robot the main camera on the ball's side of the table (y > 0 is
        the robot's left) is paired with an auxiliary camera, preferring one on the same side,
        then a centre one. Rigs without an auxiliary camera always give the main pair.
        """
        p = np.asarray(position, dtype=np.float64).reshape(-1)
        if p.shape[0] < 2:
            raise ValueError('position: expected at least (x, y)')
        switch = self.aux_switch_x if aux_switch_x is None else float(aux_switch_x)
        aux = self.auxiliary
        if p[0] >= switch or not aux:
            return self.main[0], self.main[1]
        side = SIDE_LEFT if p[1] > 0.0 else SIDE_RIGHT
        main = self.main_on_side(side)
        for wanted in (side, SIDE_CENTER):
            for n in aux:
                if self.sides[n] == wanted:
                    return main, n
        return main, aux[0]

    def with_camera(self, camera: CameraModel,
                    calibration: Optional[Mapping[str, Mapping[str, Any]]] = None) -> 'Rig':
        """The rig with ``camera`` replacing the camera of its name, and the ``calibration``
        sections (``intrinsics``, ``extrinsics``) replacing that camera's."""
        if camera.name not in self.cameras:
            raise ValueError(f'cameras.{camera.name}: not in the rig (cameras: '
                             f'{", ".join(self.cameras)})')
        metas = {n: dict(m) for n, m in self.camera_calibration.items()}
        if calibration:
            metas.setdefault(camera.name, {}).update({k: dict(v)
                                                      for k, v in calibration.items()})
        return Rig(cameras={**self.cameras, camera.name: camera}, roles=dict(self.roles),
                   sides=dict(self.sides), name=self.name, frame_id=self.frame_id,
                   aux_switch_x=self.aux_switch_x, calibration=dict(self.calibration),
                   camera_calibration=metas)

    def scaled(self, scale: float) -> 'Rig':
        """The rig with every camera at ``scale`` times its resolution."""
        return Rig(cameras={n: c.scaled(scale) for n, c in self.cameras.items()},
                   roles=dict(self.roles), sides=dict(self.sides), name=self.name,
                   frame_id=self.frame_id, aux_switch_x=self.aux_switch_x,
                   calibration=dict(self.calibration),
                   camera_calibration=dict(self.camera_calibration))


# ---------------------------------------------------------------------- parsing helpers
def _check_keys(data: Any, where: str, allowed: set, required: set) -> Mapping[str, Any]:
    """Check ``data`` is a mapping with only ``allowed`` keys and all ``required`` ones."""
    if not isinstance(data, Mapping):
        raise ValueError(f'{where}: expected a mapping, got {type(data).__name__}')
    unknown = sorted(set(map(str, data)) - allowed)
    if unknown:
        raise ValueError(f'{where}.{unknown[0]}: unknown field (allowed: {sorted(allowed)})')
    missing = sorted(required - set(data))
    if missing:
        raise ValueError(f'{where}.{missing[0]}: missing required field')
    return data


def _number(value: Any, where: str, positive: bool = False, non_negative: bool = False) -> float:
    """A finite float, optionally > 0 or >= 0, else ValueError naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        raise ValueError(f'{where}: expected a finite number, got {value!r}')
    if positive and not value > 0:
        raise ValueError(f'{where}: must be > 0, got {value!r}')
    if non_negative and not value >= 0:
        raise ValueError(f'{where}: must be >= 0, got {value!r}')
    return float(value)


def _vector(value: Any, n: Sequence[int], where: str) -> List[float]:
    """A list of finite floats whose length is one of ``n``."""
    if not isinstance(value, (list, tuple)) or len(value) not in n:
        lengths = ' or '.join(str(k) for k in n)
        raise ValueError(f'{where}: expected a list of {lengths} numbers, got {value!r}')
    return [_number(v, f'{where}[{i}]') for i, v in enumerate(value)]


def _calibration_from_dict(data: Any, where: str, sections: Sequence[str]
                           ) -> Dict[str, Dict[str, Any]]:
    """Parse calibration metadata (``_META_FIELDS``): plain values, checked by kind."""
    data = _check_keys(data, where, set(sections), set())
    out: Dict[str, Dict[str, Any]] = {}
    for sec, entry in data.items():
        kinds = _META_FIELDS[sec]
        entry = _check_keys(entry, f'{where}.{sec}', set(kinds), set())
        vals: Dict[str, Any] = {}
        for key, value in entry.items():
            at, kind = f'{where}.{sec}.{key}', kinds[key]
            if kind == 'str':
                if not isinstance(value, str):
                    raise ValueError(f'{at}: expected a string, got {value!r}')
            elif kind == 'int':
                if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                    raise ValueError(f'{at}: expected an integer >= 0, got {value!r}')
            elif kind == 'number':
                value = _number(value, at, non_negative=True)
            elif not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise ValueError(f'{at}: expected a list of names, got {value!r}')
            vals[key] = list(value) if kind == 'names' else value
        out[sec] = vals
    return out


def _camera_from_dict(name: str, data: Any) -> Tuple[CameraModel, str, str]:
    """Parse one camera entry; returns (model, role, side)."""
    where = f'cameras.{name}'
    data = _check_keys(data, where, _CAMERA_KEYS, _CAMERA_REQUIRED)
    frame_id = data['frame_id']
    if not isinstance(frame_id, str) or not frame_id:
        raise ValueError(f'{where}.frame_id: expected a non-empty string, got {frame_id!r}')
    role = data['role']
    if role not in ROLES:
        raise ValueError(f'{where}.role: must be one of {ROLES}, got {role!r}')
    side = data.get('side', SIDE_CENTER)
    if side not in SIDES:
        raise ValueError(f'{where}.side: must be one of {SIDES}, got {side!r}')
    res = data['resolution']
    if not isinstance(res, (list, tuple)) or len(res) != 2 or not all(
            isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in res):
        raise ValueError(f'{where}.resolution: expected [width, height] positive integers, '
                         f'got {res!r}')
    fps = _number(data['fps'], f'{where}.fps', positive=True)
    exposure = _number(data['exposure'], f'{where}.exposure', positive=True)
    if exposure > 1.0 / fps + 1e-12:
        raise ValueError(f'{where}.exposure: {exposure} s is longer than the frame period '
                         f'{1.0 / fps:.6f} s')
    noise = _number(data.get('pixel_noise', 0.0), f'{where}.pixel_noise', non_negative=True)
    intr = _check_keys(data['intrinsics'], f'{where}.intrinsics', _INTRINSIC_KEYS,
                       _INTRINSIC_KEYS)
    fx = _number(intr['fx'], f'{where}.intrinsics.fx', positive=True)
    fy = _number(intr['fy'], f'{where}.intrinsics.fy', positive=True)
    cx = _number(intr['cx'], f'{where}.intrinsics.cx')
    cy = _number(intr['cy'], f'{where}.intrinsics.cy')
    dist = _vector(data['distortion'], (4, 5, 8), f'{where}.distortion')
    if len(dist) == 4:
        dist.append(0.0)
    R_tc, position = _extrinsics_from_dict(data['extrinsics'], f'{where}.extrinsics')
    try:
        cam = CameraModel.from_pose(
            name=name, frame_id=frame_id, width=res[0], height=res[1], fps=fps,
            exposure=exposure, K=intrinsic_matrix(fx, fy, cx, cy), dist=dist,
            R_table_from_cam=R_tc, position=position, pixel_noise=noise)
    except ValueError as exc:
        raise ValueError(f'{where}: {exc}') from exc
    return cam, role, side


def _extrinsics_from_dict(data: Any, where: str) -> Tuple[np.ndarray, np.ndarray]:
    """Parse either form of extrinsics; returns (R_table_from_cam, position)."""
    if not isinstance(data, Mapping):
        raise ValueError(f'{where}: expected a mapping, got {type(data).__name__}')
    keys = set(data)
    if keys & _LOOK_AT_KEYS and keys & _POSE_KEYS:
        raise ValueError(f'{where}: give either position/look_at or rotation_xyzw/translation,'
                         ' not both')
    if keys & _POSE_KEYS:
        _check_keys(data, where, _POSE_KEYS, _POSE_KEYS)
        q = _vector(data['rotation_xyzw'], (4,), f'{where}.rotation_xyzw')
        if np.linalg.norm(q) < 1e-6:
            raise ValueError(f'{where}.rotation_xyzw: quaternion must have non-zero norm')
        t = _vector(data['translation'], (3,), f'{where}.translation')
        return quaternion_to_rotation(q), np.array(t)
    _check_keys(data, where, _LOOK_AT_KEYS, {'position', 'look_at'})
    p = _vector(data['position'], (3,), f'{where}.position')
    q = _vector(data['look_at'], (3,), f'{where}.look_at')
    up = _vector(data.get('up', [0.0, 0.0, 1.0]), (3,), f'{where}.up')
    try:
        R = look_at(p, q, up)
    except ValueError as exc:
        raise ValueError(f'{where}.look_at: {exc}') from exc
    return R.T, np.array(p)


def rig_from_dict(data: Any) -> Rig:
    """Build and validate a :class:`Rig` from the parsed YAML mapping."""
    data = _check_keys(data, 'rig', _TOP_KEYS, {'cameras'})
    name = data.get('name', 'rig')
    if not isinstance(name, str):
        raise ValueError(f'name: expected a string, got {name!r}')
    frame_id = data.get('frame_id', 'table')
    if not isinstance(frame_id, str) or not frame_id:
        raise ValueError(f'frame_id: expected a non-empty string, got {frame_id!r}')
    switch = _number(data.get('aux_switch_x', 0.7), 'aux_switch_x')
    cams = data['cameras']
    if not isinstance(cams, Mapping) or len(cams) < 2:
        raise ValueError('cameras: expected a mapping of at least two cameras')
    cameras, roles, sides, metas = {}, {}, {}, {}
    for cam_name, entry in cams.items():
        if not isinstance(cam_name, str) or not cam_name:
            raise ValueError(f'cameras: camera names must be strings, got {cam_name!r}')
        cameras[cam_name], roles[cam_name], sides[cam_name] = _camera_from_dict(cam_name, entry)
        if isinstance(entry, Mapping) and entry.get('calibration') is not None:
            metas[cam_name] = _calibration_from_dict(
                entry['calibration'], f'cameras.{cam_name}.calibration', _CAMERA_META)
    meta = {}
    if data.get('calibration') is not None:
        meta = _calibration_from_dict(data['calibration'], 'calibration', _RIG_META)
    return Rig(cameras=cameras, roles=roles, sides=sides, name=name, frame_id=frame_id,
               aux_switch_x=switch, calibration=meta, camera_calibration=metas)


def load_rig(path: Union[str, 'os.PathLike[str]']) -> Rig:
    """Load and validate a rig YAML file (format in the module docstring)."""
    with open(os.fspath(path), 'r', encoding='utf-8') as f:
        try:
            data = yaml.safe_load(f)
        except yaml.YAMLError as exc:
            raise ValueError(f'{path}: not valid YAML: {exc}') from exc
    try:
        return rig_from_dict(data)
    except ValueError as exc:
        raise ValueError(f'{path}: {exc}') from exc


def _floats(values: np.ndarray, digits: int = 12) -> List[float]:
    """Plain rounded floats for YAML."""
    return [round(float(v), digits) for v in np.asarray(values).reshape(-1)]


def camera_to_dict(cam: CameraModel, role: str, side: str,
                   calibration: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """One camera entry in the canonical form (pose as rotation_xyzw + translation, the
    distortion's 5 or 8 coefficients), with its ``calibration`` metadata when given."""
    out = {
        'frame_id': cam.frame_id,
        'role': role,
        'side': side,
        'resolution': [cam.width, cam.height],
        'fps': float(cam.fps),
        'exposure': float(cam.exposure),
        'pixel_noise': float(cam.pixel_noise),
        'intrinsics': {'fx': float(cam.fx), 'fy': float(cam.fy),
                       'cx': float(cam.cx), 'cy': float(cam.cy)},
        'distortion': _floats(cam.dist),
        'extrinsics': {'rotation_xyzw': _floats(rotation_to_quaternion(cam.R_table_from_cam)),
                       'translation': _floats(cam.center)},
    }
    if calibration:
        out['calibration'] = {k: dict(v) for k, v in calibration.items()}
    return out


def rig_to_dict(rig: Rig) -> Dict[str, Any]:
    """The rig as a YAML-ready mapping; :func:`rig_from_dict` reads it back."""
    out = {
        'name': rig.name,
        'frame_id': rig.frame_id,
        'aux_switch_x': float(rig.aux_switch_x),
        'cameras': {n: camera_to_dict(c, rig.roles[n], rig.sides[n],
                                      rig.camera_calibration.get(n))
                    for n, c in rig.cameras.items()},
    }
    if rig.calibration:
        out['calibration'] = {k: dict(v) for k, v in rig.calibration.items()}
    return out


def save_rig(rig: Rig, path: Union[str, 'os.PathLike[str]']) -> None:
    """Write ``rig`` to ``path`` as YAML in the canonical (quaternion) form."""
    with open(os.fspath(path), 'w', encoding='utf-8') as f:
        yaml.safe_dump(rig_to_dict(rig), f, sort_keys=False, default_flow_style=None)
