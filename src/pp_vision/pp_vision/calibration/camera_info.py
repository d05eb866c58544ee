"""ROS camera calibration files and CameraInfo contents for the rig's cameras (no rclpy).

A camera calibrated with ROS's ``camera_calibration`` or saved by ``camera_info_manager`` is
described by a YAML file of this form (the ``data`` lists may also be block sequences, one
number a line)::

    image_width: 1280
    image_height: 1024
    camera_name: cam_right
    camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}
    distortion_model: plumb_bob            # or rational_polynomial
    distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}
    rectification_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}
    projection_matrix: {rows: 3, cols: 4, data: [fx', 0, cx', Tx, 0, fy', cy', Ty, 0, 0, 1, 0]}

:class:`CameraInfoData` holds those fields as ``sensor_msgs/CameraInfo`` names them (K, D, R,
P, row-major). ``plumb_bob`` takes 4 or 5 coefficients (4 mean k3 = 0; D is always stored
with 5), ``rational_polynomial`` 8 (k1 k2 p1 p2 k3 k4 k5 k6), the two models
:class:`pp_vision.camera.CameraModel` implements. A camera of the rig becomes one with
:func:`from_camera`; a file's K and D go into a camera of the rig with
:func:`camera_with_info`, which keeps the camera's pose. R and P are read, checked and kept
in :class:`CameraInfoData`, but the camera model uses only K and D: pp detects in the raw
(distorted) image of each camera, so a stereo rectification (R not the identity) plays no
part.
"""

from dataclasses import dataclass, replace
import math
import os
import re
from typing import Any, Dict, Mapping, Sequence, Tuple, Union

import numpy as np
import yaml

from pp_vision.camera import CameraModel

PLUMB_BOB = 'plumb_bob'
RATIONAL_POLYNOMIAL = 'rational_polynomial'
#: distortion model -> the numbers of coefficients a file may give
DISTORTION_MODELS = {PLUMB_BOB: (4, 5), RATIONAL_POLYNOMIAL: (8,)}
#: the keys of a calibration file, in the order camera_info_manager writes them
FILE_KEYS = ('image_width', 'image_height', 'camera_name', 'camera_matrix', 'distortion_model',
             'distortion_coefficients', 'rectification_matrix', 'projection_matrix')
_REQUIRED = ('image_width', 'image_height', 'camera_matrix', 'distortion_coefficients')
_MATRIX_KEYS = ('rows', 'cols', 'data')
_IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
# a number as YAML 1.2 writers (yaml-cpp) print it, e.g. 1e-05, which PyYAML reads as text
_NUMBER_TEXT = re.compile(r'[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?')


def _floats(values: Any, n: Sequence[int], name: str) -> Tuple[float, ...]:
    """``values`` as a tuple of finite floats whose length is one of ``n``."""
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name}: expected numbers, got {values!r}') from exc
    if len(out) not in n:
        raise ValueError(f'{name}: expected {" or ".join(map(str, n))} numbers, got {len(out)}')
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f'{name}: values must be finite, got {list(out)}')
    return out


@dataclass(frozen=True)
class CameraInfoData:
    """The calibration of one camera as ``sensor_msgs/CameraInfo`` carries it.

    Attributes:
        camera_name: the camera's name ('' when the file gives none).
        width, height: image size [px].
        distortion_model: ``plumb_bob`` or ``rational_polynomial``.
        d: distortion coefficients, 5 for ``plumb_bob`` (4 given: k3 = 0 appended), 8 for
            ``rational_polynomial``.
        k: camera matrix [px], 9 numbers row-major.
        r: rectification rotation, 9 numbers row-major (identity for a monocular camera).
        p: projection matrix [px], 12 numbers row-major (3 x 4).
    """

    camera_name: str
    width: int
    height: int
    distortion_model: str
    d: tuple
    k: tuple
    r: tuple
    p: tuple

    def __post_init__(self) -> None:
        """Check the fields and store the arrays as tuples of floats."""
        if not isinstance(self.camera_name, str):
            raise ValueError(f'camera_name: expected a string, got {self.camera_name!r}')
        for key in ('width', 'height'):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val <= 0:
                raise ValueError(f'{key}: must be a positive integer, got {val!r}')
            object.__setattr__(self, key, int(val))
        if self.distortion_model not in DISTORTION_MODELS:
            raise ValueError(f'distortion_model: {self.distortion_model!r} is not supported '
                             f'({", ".join(DISTORTION_MODELS)})')
        d = _floats(self.d, DISTORTION_MODELS[self.distortion_model], 'd')
        object.__setattr__(self, 'd', d + (0.0,) * (5 - len(d)) if len(d) < 5 else d)
        for key, n in (('k', 9), ('r', 9), ('p', 12)):
            object.__setattr__(self, key, _floats(getattr(self, key), (n,), key))


def from_camera(cam: CameraModel) -> CameraInfoData:
    """The CameraInfo of a rig camera: its resolution, K and D (5 coefficients for
    ``plumb_bob``, 8 for ``rational_polynomial``), R the identity and P = [K | 0].

    The camera is monocular, so its P is its unrectified K: image_proc's rectification then
    produces an undistorted image with the same focal lengths and principal point as the raw
    one (its pixels whose source lies outside the raw image are left black), and a pixel of
    that image maps to a ray exactly as ``K^-1`` says.
    """
    K = [float(v) for v in cam.K.reshape(-1)]
    P = (K[0], K[1], K[2], 0.0, K[3], K[4], K[5], 0.0, K[6], K[7], K[8], 0.0)
    return CameraInfoData(camera_name=cam.name, width=cam.width, height=cam.height,
                          distortion_model=cam.distortion_model,
                          d=tuple(float(v) for v in cam.dist), k=tuple(K), r=_IDENTITY, p=P)


def camera_with_info(cam: CameraModel, data: CameraInfoData) -> CameraModel:
    """``cam`` with its resolution, K and D replaced from ``data``; its name, frame id, pose,
    fps, exposure and pixel noise kept. R and P of ``data`` are not used."""
    return replace(cam, width=data.width, height=data.height,
                   K=np.array(data.k, dtype=np.float64).reshape(3, 3),
                   dist=np.array(data.d, dtype=np.float64),
                   R_cam_from_table=cam.R_cam_from_table.copy(),
                   t_cam_from_table=cam.t_cam_from_table.copy())


#: the default CameraInfo topic of a rig camera (``{camera}``: its name in the rig)
CAMERA_INFO_TOPIC = '{camera}/camera_info'


def camera_info_topics(pattern: str, names: Sequence[str]) -> Dict[str, str]:
    """Camera name -> its CameraInfo topic by ``pattern`` (the nodes' parameter
    ``camera_info_topic``); ValueError when the pattern has no ``{camera}`` or another
    field."""
    if '{camera}' not in pattern:
        raise ValueError(f'parameter camera_info_topic: {pattern!r} has no {{camera}}')
    try:
        return {name: pattern.format(camera=name) for name in names}
    except (KeyError, IndexError, ValueError) as exc:
        raise ValueError(f'parameter camera_info_topic: {pattern!r} is no pattern of '
                         f'{{camera}} alone ({type(exc).__name__}: {exc})') from exc


# ---------------------------------------------------------------------- reading
def _number(value: Any, where: str) -> float:
    """A finite float from a YAML number (or a number printed as YAML 1.2 does)."""
    if isinstance(value, str) and _NUMBER_TEXT.fullmatch(value.strip()):
        value = float(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        raise ValueError(f'{where}: expected a finite number, got {value!r}')
    return float(value)


def _positive_int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ValueError(f'{where}: expected a positive integer, got {value!r}')
    return value


def _check_keys(entry: Mapping[str, Any], prefix: str, allowed: Sequence[str],
                required: Sequence[str]) -> None:
    """ValueError naming the first key of ``entry`` not in ``allowed`` or the first of
    ``required`` missing, after ``prefix`` (``camera_matrix.``)."""
    unknown = sorted(set(map(str, entry)) - set(allowed))
    if unknown:
        raise ValueError(f'{prefix}{unknown[0]}: unknown key (allowed: {", ".join(allowed)})')
    for key in required:
        if key not in entry:
            raise ValueError(f'{prefix}{key}: missing')


def _matrix(data: Mapping[str, Any], key: str, shape: Tuple[int, int]) -> Tuple[float, ...]:
    """The ``data`` numbers of matrix ``key`` ({rows, cols, data}), checked against
    ``shape`` (cols 0: any number of columns, one row)."""
    entry = data[key]
    if not isinstance(entry, Mapping):
        raise ValueError(f'{key}: expected a mapping of rows, cols and data, got '
                         f'{type(entry).__name__}')
    _check_keys(entry, f'{key}.', _MATRIX_KEYS, _MATRIX_KEYS)
    rows = _positive_int(entry['rows'], f'{key}.rows')
    cols = _positive_int(entry['cols'], f'{key}.cols')
    if rows != shape[0]:
        raise ValueError(f'{key}.rows: expected {shape[0]}, got {rows}')
    if shape[1] and cols != shape[1]:
        raise ValueError(f'{key}.cols: expected {shape[1]}, got {cols}')
    values = entry['data']
    if not isinstance(values, list):
        raise ValueError(f'{key}.data: expected a list of numbers, got {values!r}')
    if len(values) != rows * cols:
        shown = f'{rows * cols} numbers' if shape[1] else f'{cols} numbers (cols: {cols})'
        raise ValueError(f'{key}.data: expected {shown}, got {len(values)}')
    return tuple(_number(v, f'{key}.data[{i}]') for i, v in enumerate(values))


def _expect(values: Sequence[float], key: str, index: int, want: float, form: str) -> None:
    if values[index] != want:
        raise ValueError(f'{key}.data[{index}]: expected {want:g} ({form}), got '
                         f'{values[index]!r}')


def _fields(data: Any) -> CameraInfoData:
    """Parse the mapping of a calibration file; ValueError naming the key."""
    if data is None:
        raise ValueError('empty file: expected the keys of a camera calibration file '
                         f'({", ".join(_REQUIRED)}, ...)')
    if not isinstance(data, Mapping):
        raise ValueError(f'expected a mapping of camera calibration keys, got '
                         f'{type(data).__name__}')
    _check_keys(data, '', FILE_KEYS, _REQUIRED)
    width = _positive_int(data['image_width'], 'image_width')
    height = _positive_int(data['image_height'], 'image_height')
    name = data.get('camera_name')
    if name is None:
        name = ''
    elif not isinstance(name, str):
        raise ValueError(f'camera_name: expected a string, got {name!r}')
    model = data.get('distortion_model', PLUMB_BOB)    # as camera_calibration_parsers assume
    if model not in DISTORTION_MODELS:
        raise ValueError(f'distortion_model: {model!r} is not supported '
                         f'({", ".join(DISTORTION_MODELS)})')
    K = _matrix(data, 'camera_matrix', (3, 3))
    form = 'K is [fx, s, cx, 0, fy, cy, 0, 0, 1]'
    for i, want in ((3, 0.0), (6, 0.0), (7, 0.0), (8, 1.0)):
        _expect(K, 'camera_matrix', i, want, form)
    for i, what in ((0, 'fx'), (4, 'fy')):
        if not K[i] > 0.0:
            raise ValueError(f'camera_matrix.data[{i}]: the focal length {what} must be > 0, '
                             f'got {K[i]!r}')
    D = _matrix(data, 'distortion_coefficients', (1, 0))
    allowed = DISTORTION_MODELS[model]
    if len(D) not in allowed:
        raise ValueError(f'distortion_coefficients.data: {model} takes '
                         f'{" or ".join(map(str, allowed))} numbers, got {len(D)}')
    R = _IDENTITY
    if 'rectification_matrix' in data:
        R = _matrix(data, 'rectification_matrix', (3, 3))
        Rm = np.array(R).reshape(3, 3)
        if not np.allclose(Rm @ Rm.T, np.eye(3), atol=1e-4) or np.linalg.det(Rm) <= 0.0:
            raise ValueError(f'rectification_matrix.data: not a rotation matrix, got {list(R)}')
    P = K[:3] + (0.0,) + K[3:6] + (0.0,) + K[6:] + (0.0,)
    if 'projection_matrix' in data:
        P = _matrix(data, 'projection_matrix', (3, 4))
        form = "P is [fx', s, cx', Tx, 0, fy', cy', Ty, 0, 0, 1, 0]"
        for i, want in ((4, 0.0), (8, 0.0), (9, 0.0), (10, 1.0), (11, 0.0)):
            _expect(P, 'projection_matrix', i, want, form)
        for i, what in ((0, "fx'"), (5, "fy'")):
            if not P[i] > 0.0:
                raise ValueError(f'projection_matrix.data[{i}]: the focal length {what} must '
                                 f'be > 0, got {P[i]!r}')
    return CameraInfoData(camera_name=name, width=width, height=height,
                          distortion_model=model, d=D, k=K, r=R, p=P)


def camera_info_from_dict(data: Any, where: str = '') -> CameraInfoData:
    """Parse the YAML mapping of a calibration file (format in the module docstring).

    Required keys: ``image_width``, ``image_height``, ``camera_matrix``,
    ``distortion_coefficients``; ``camera_name`` may be absent (''), ``distortion_model``
    too (``plumb_bob``, as camera_calibration_parsers assume), and so may
    ``rectification_matrix`` (identity) and ``projection_matrix`` ([K | 0]). Every key given
    is checked; a bad one raises ValueError with one line naming it (prefixed ``where: ``
    when ``where`` is given), e.g. ``camera_matrix.data: expected 9 numbers, got 8``.
    """
    try:
        return _fields(data)
    except ValueError as exc:
        if where:
            raise ValueError(f'{where}: {exc}') from exc
        raise


def read_camera_info_yaml(path: Union[str, 'os.PathLike[str]']) -> CameraInfoData:
    """Read and check a ``camera_calibration`` / ``camera_info_manager`` YAML file.

    Raises FileNotFoundError for a missing file, ValueError naming the file and the key for
    a bad one (not valid YAML, a missing or malformed key).
    """
    with open(os.fspath(path), 'r', encoding='utf-8') as f:
        try:
            data = yaml.safe_load(f)
        except yaml.YAMLError as exc:
            raise ValueError(f'{path}: not valid YAML: {exc}') from exc
    return camera_info_from_dict(data, where=str(path))


# ---------------------------------------------------------------------- writing
def camera_info_to_dict(data: CameraInfoData) -> dict:
    """The file's mapping, keys in camera_info_manager's order."""
    def matrix(rows: int, values: Sequence[float]) -> dict:
        return {'rows': rows, 'cols': len(values) // rows, 'data': [float(v) for v in values]}
    return {
        'image_width': data.width,
        'image_height': data.height,
        'camera_name': data.camera_name,
        'camera_matrix': matrix(3, data.k),
        'distortion_model': data.distortion_model,
        'distortion_coefficients': matrix(1, data.d),
        'rectification_matrix': matrix(3, data.r),
        'projection_matrix': matrix(3, data.p),
    }


def write_camera_info_yaml(data: CameraInfoData, path: Union[str, 'os.PathLike[str]']) -> None:
    """Write ``data`` as a calibration file in camera_info_manager's layout (each matrix a
    block of rows, cols and a flow list of data), readable by ROS and by
    :func:`read_camera_info_yaml`."""
    with open(os.fspath(path), 'w', encoding='utf-8') as f:
        yaml.safe_dump(camera_info_to_dict(data), f, sort_keys=False, default_flow_style=None,
                       width=4096)
