"""Pinhole camera with OpenCV distortion, in pure numpy.

Distortion is OpenCV's, applied to normalised coordinates (x, y) = (X/Z, Y/Z) before K, with
either 5 coefficients (k1, k2, p1, p2, k3; ROS's ``plumb_bob``) or 8 (k1, k2, p1, p2, k3, k4,
k5, k6; ROS's ``rational_polynomial``, OpenCV's ``CALIB_RATIONAL_MODEL``). With r2 = x^2 +
y^2 the radial factor is ``(1 + k1 r2 + k2 r2^2 + k3 r2^3) / (1 + k4 r2 + k5 r2^2 + k6 r2^3)``
(denominator 1 for 5 coefficients), and::

    xd = x * radial + 2 p1 x y + p2 (r2 + 2 x^2)
    yd = y * radial + p1 (r2 + 2 y^2) + 2 p2 x y

Frames: the world frame is ``table`` (origin at the centre of the robot's end line on the
playing surface, +x toward the opponent, +y to the robot's left, +z up). Each camera has a
REP 103 optical frame (z forward, x right, y down). Extrinsics map table points into the
optical frame: ``p_cam = R_cam_from_table @ p_table + t_cam_from_table``.

Pixel convention is OpenCV's: the centre of the top-left pixel is (0, 0), ``u`` grows to the
right and ``v`` downwards, so ``image[v, u]`` is the pixel centred at (u, v).

It is one module because the projection, both distortion models, their Jacobian and their
inverse (in array and single-point forms) share one set of coefficients and conventions and
must change together; the tests check them together against OpenCV.
"""

from dataclasses import dataclass, field, replace
import math
from typing import Sequence, Tuple

import numpy as np

from pp_physics.params import BallParams

#: Radius of a 40 mm table-tennis ball [m] (pp_physics' nominal ball).
BALL_RADIUS = BallParams().radius

_NEWTON_ITERATIONS = 20
_NEWTON_TOLERANCE = 1e-13

#: ROS CameraInfo distortion model names by number of OpenCV coefficients
DISTORTION_MODELS = {5: 'plumb_bob', 8: 'rational_polynomial'}


def _as_array(value, shape: Tuple[int, ...], name: str) -> np.ndarray:
    """Convert ``value`` to a float64 array of ``shape`` or raise ValueError naming ``name``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name}: expected numbers of shape {shape}, got {value!r}') from exc
    if arr.shape != shape:
        raise ValueError(f'{name}: expected shape {shape}, got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name}: values must be finite, got {arr.tolist()}')
    return arr


def _as_rows(points, width: int, name: str) -> np.ndarray:
    """Return ``points`` as (N, width) float64; a single (width,) row becomes (1, width)."""
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f'{name}: expected shape (N, {width}), got {np.shape(points)}')
    return arr


def look_at(position: Sequence[float], target: Sequence[float],
            up: Sequence[float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """Rotation ``R_cam_from_table`` of an optical frame at ``position`` looking at ``target``.

    The optical z axis points from ``position`` to ``target``, x points to the image right and
    y to the image bottom, with ``up`` (table frame) appearing upward in the image.

    Raises ValueError when the viewing direction is zero or parallel to ``up``.
    """
    p = _as_array(position, (3,), 'position')
    q = _as_array(target, (3,), 'target')
    u = _as_array(up, (3,), 'up')
    z = q - p
    nz = np.linalg.norm(z)
    if nz < 1e-9:
        raise ValueError('target: must differ from position')
    z /= nz
    x = np.cross(z, u)
    nx = np.linalg.norm(x)
    if nx < 1e-9:
        raise ValueError('up: must not be parallel to the viewing direction')
    x /= nx
    y = np.cross(z, x)
    return np.stack([x, y, z])


def quaternion_to_rotation(q_xyzw: Sequence[float]) -> np.ndarray:
    """Rotation matrix of a quaternion given as (x, y, z, w); it is normalised first."""
    q = _as_array(q_xyzw, (4,), 'quaternion')
    n = np.linalg.norm(q)
    if n < 1e-9:
        raise ValueError('quaternion: must have non-zero norm')
    x, y, z, w = q / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w), w >= 0, of a 3x3 rotation matrix (Shepperd's method)."""
    m = _as_array(R, (3, 3), 'rotation')
    tr = np.trace(m)
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def _distort_point(x: float, y: float, k: Tuple[float, ...], rational: bool
                   ) -> Tuple[float, float, float, float, float]:
    """The distortion of one normalised point in plain floats, and its Jacobian: ``(xd, yd,
    a, b, d)`` with a = dxd/dx, b = dxd/dy = dyd/dx, d = dyd/dy. ``k``: k1 k2 p1 p2 k3 k4 k5
    k6 (the last three used only when ``rational``). :meth:`CameraModel.distort_one` and
    the Newton steps of :meth:`CameraModel.ray_one`."""
    k1, k2, p1, p2, k3, k4, k5, k6 = k
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    dradial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
    if rational:
        den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
        radial = radial / den
        dradial = (dradial - radial * (k4 + r2 * (2.0 * k5 + 3.0 * k6 * r2))) / den
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    a = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x
    b = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
    d = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x
    return xd, yd, a, b, d


@dataclass(eq=False)
class CameraModel:
    """One calibrated camera: intrinsics, OpenCV distortion, extrinsics and timing.

    Attributes:
        name: camera name in the rig (e.g. ``cam_left``).
        frame_id: optical frame id (e.g. ``cam_left_optical``).
        width, height: image size [px].
        fps: frame rate [Hz].
        exposure: exposure time [s], at most one frame period.
        K: 3x3 camera matrix [px].
        dist: OpenCV distortion coefficients, (k1, k2, p1, p2, k3) or the rational model's
            (k1, k2, p1, p2, k3, k4, k5, k6).
        R_cam_from_table: 3x3 rotation, table frame to optical frame.
        t_cam_from_table: (3,) translation [m], table frame to optical frame.
        pixel_noise: standard deviation of detection noise [px] for detection-level simulation.
    """

    name: str
    frame_id: str
    width: int
    height: int
    fps: float
    exposure: float
    K: np.ndarray
    dist: np.ndarray
    R_cam_from_table: np.ndarray
    t_cam_from_table: np.ndarray
    pixel_noise: float = 0.0
    _r2_max: float = field(init=False, repr=False, default=math.inf)

    def __post_init__(self) -> None:
        """Validate the fields, convert arrays to float64, find the distortion's valid range."""
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f'name: must be a non-empty string, got {self.name!r}')
        if not isinstance(self.frame_id, str) or not self.frame_id:
            raise ValueError(f'frame_id: must be a non-empty string, got {self.frame_id!r}')
        for key in ('width', 'height'):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val <= 0:
                raise ValueError(f'{key}: must be a positive integer, got {val!r}')
            setattr(self, key, int(val))
        for key in ('fps', 'exposure'):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not val > 0.0 \
                    or not math.isfinite(val):
                raise ValueError(f'{key}: must be a positive number, got {val!r}')
            setattr(self, key, float(val))
        if self.exposure > 1.0 / self.fps + 1e-12:
            raise ValueError(
                f'exposure: {self.exposure} s is longer than the frame period 1/fps = '
                f'{1.0 / self.fps:.6f} s')
        if isinstance(self.pixel_noise, bool) or not isinstance(self.pixel_noise, (int, float)) \
                or not self.pixel_noise >= 0.0:
            raise ValueError(f'pixel_noise: must be a number >= 0, got {self.pixel_noise!r}')
        self.pixel_noise = float(self.pixel_noise)
        self.K = _as_array(self.K, (3, 3), 'K')
        if self.K[0, 0] <= 0 or self.K[1, 1] <= 0:
            raise ValueError(f'K: focal lengths must be positive, got {self.K[0, 0]}, '
                             f'{self.K[1, 1]}')
        if not np.allclose(self.K[2], [0.0, 0.0, 1.0]) or self.K[1, 0] != 0.0:
            raise ValueError(f'K: expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got '
                             f'{self.K.tolist()}')
        n_dist = np.size(self.dist) if np.ndim(self.dist) == 1 else -1
        if n_dist not in DISTORTION_MODELS:
            raise ValueError(f'dist: expected 5 (k1 k2 p1 p2 k3) or 8 (k1 k2 p1 p2 k3 k4 k5 '
                             f'k6) coefficients, got shape {np.shape(self.dist)}')
        self.dist = _as_array(self.dist, (n_dist,), 'dist')
        self.R_cam_from_table = _as_array(self.R_cam_from_table, (3, 3), 'R_cam_from_table')
        R = self.R_cam_from_table
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0.0:
            raise ValueError('R_cam_from_table: must be a proper rotation matrix')
        self.t_cam_from_table = _as_array(self.t_cam_from_table, (3,), 't_cam_from_table')
        self._r2_max = self._monotonic_r2_limit()

    # ------------------------------------------------------------------ geometry helpers
    def _monotonic_r2_limit(self) -> float:
        """Largest squared normalised radius up to which radial distortion stays monotonic
        (for the rational model also: its denominator stays positive)."""
        k1, k2, _, _, k3 = self.dist[:5]
        r = np.linspace(0.0, 4.0, 4001)
        r2 = r * r
        if self.dist.size == 5:
            deriv = 1 + 3 * k1 * r2 + 5 * k2 * r2 ** 2 + 7 * k3 * r2 ** 3
            bad = np.nonzero(deriv <= 0.0)[0]
        else:
            k4, k5, k6 = self.dist[5:]
            den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
            with np.errstate(divide='ignore', invalid='ignore'):
                radial, dradial = self._radial(r2)
                deriv = radial + 2.0 * r2 * dradial      # d(r * radial) / dr
            bad = np.nonzero((den <= 0.0) | ~(deriv > 0.0))[0]
        if bad.size == 0:
            return math.inf
        return float(r2[max(bad[0] - 1, 0)])

    @property
    def distortion_model(self) -> str:
        """ROS name of the distortion model: ``plumb_bob`` (5 coefficients) or
        ``rational_polynomial`` (8)."""
        return DISTORTION_MODELS[self.dist.size]

    @property
    def fx(self) -> float:
        """Focal length along u [px]."""
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        """Focal length along v [px]."""
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        """Principal point u [px]."""
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        """Principal point v [px]."""
        return float(self.K[1, 2])

    @property
    def R_table_from_cam(self) -> np.ndarray:
        """Orientation of the optical frame in the table frame (3x3)."""
        return self.R_cam_from_table.T

    @property
    def center(self) -> np.ndarray:
        """Camera (optical centre) position in the table frame [m], shape (3,)."""
        return -self.R_cam_from_table.T @ self.t_cam_from_table

    def to_camera(self, points_table: np.ndarray) -> np.ndarray:
        """Transform (N, 3) table-frame points [m] into the optical frame [m]."""
        p = _as_rows(points_table, 3, 'points_table')
        return p @ self.R_cam_from_table.T + self.t_cam_from_table

    def in_front(self, points_table: np.ndarray, min_depth: float = 1e-6) -> np.ndarray:
        """(N,) bool: optical-frame depth z is larger than ``min_depth`` [m]."""
        return self.to_camera(points_table)[:, 2] > min_depth

    # ------------------------------------------------------------------ distortion
    def _radial(self, r2):
        """The radial factor at squared radius ``r2`` and its derivative d radial / d r2."""
        k1, k2, _, _, k3 = self.dist[:5]
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dradial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
        if self.dist.size == 8:
            k4, k5, k6 = self.dist[5:]
            den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
            dden = k4 + r2 * (2.0 * k5 + 3.0 * k6 * r2)
            radial = radial / den
            dradial = (dradial - radial * dden) / den
        return radial, dradial

    def distort_normalized(self, xy: np.ndarray) -> np.ndarray:
        """Apply the OpenCV distortion to (N, 2) ideal normalised coordinates."""
        xy = _as_rows(xy, 2, 'xy')
        p1, p2 = self.dist[2:4]
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial, _ = self._radial(r2)
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        return np.stack([xd, yd], axis=1)

    def _distortion_jacobian(self, xy: np.ndarray) -> Tuple[np.ndarray, ...]:
        """Partial derivatives (a, b, c, d) = (dxd/dx, dxd/dy, dyd/dx, dyd/dy), each (N,)."""
        p1, p2 = self.dist[2:4]
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial, dradial = self._radial(r2)
        a = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x
        b = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
        d = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x
        return a, b, b, d

    def distort_one(self, x: float, y: float) -> Tuple[float, float, float, float, float]:
        """:meth:`distort_normalized` and its Jacobian at one point (x, y) in scalars.

        Returns ``(xd, yd, a, b, d)``: the distorted coordinates and dxd/dx, dxd/dy (=
        dyd/dx) and dyd/dy, without the per-call cost of numpy arrays.
        """
        return _distort_point(x, y, *self._coefficients())

    def _coefficients(self) -> Tuple[Tuple[float, ...], bool]:
        """The 8 coefficients as floats (k4 = k5 = k6 = 0 for plumb_bob) and whether the
        model is the rational one."""
        k = [float(c) for c in self.dist]
        rational = len(k) == 8
        return tuple(k if rational else k + [0.0, 0.0, 0.0]), rational

    def undistort_normalized(self, xy_distorted: np.ndarray) -> np.ndarray:
        """Invert :meth:`distort_normalized` for (N, 2) points (Newton's method)."""
        target = _as_rows(xy_distorted, 2, 'xy_distorted')
        if not np.any(self.dist):
            return target.copy()
        k1, k2, p1, p2, k3 = self.dist[:5]
        k4, k5, k6 = self.dist[5:] if self.dist.size == 8 else (0.0, 0.0, 0.0)
        # OpenCV's fixed-point step as the starting guess, then Newton on the 2x2 system.
        x = target.copy()
        for _ in range(3):
            r2 = np.sum(x * x, axis=1)
            icdist = 1.0 / (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3)))
            if self.dist.size == 8:
                icdist = icdist * (1.0 + r2 * (k4 + r2 * (k5 + r2 * k6)))
            dx = 2.0 * p1 * x[:, 0] * x[:, 1] + p2 * (r2 + 2.0 * x[:, 0] ** 2)
            dy = p1 * (r2 + 2.0 * x[:, 1] ** 2) + 2.0 * p2 * x[:, 0] * x[:, 1]
            x = np.stack([(target[:, 0] - dx) * icdist, (target[:, 1] - dy) * icdist], axis=1)
        for _ in range(_NEWTON_ITERATIONS):
            res = target - self.distort_normalized(x)
            if np.max(np.abs(res), initial=0.0) < _NEWTON_TOLERANCE:
                break
            a, b, c, d = self._distortion_jacobian(x)
            det = a * d - b * c
            det = np.where(np.abs(det) < 1e-12, 1e-12, det)
            x = x + np.stack([(d * res[:, 0] - b * res[:, 1]) / det,
                              (a * res[:, 1] - c * res[:, 0]) / det], axis=1)
        return x

    # ------------------------------------------------------------------ projection
    def normalized_to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """Map (N, 2) distorted normalised coordinates through K to pixels."""
        xy = _as_rows(xy, 2, 'xy')
        K = self.K
        u = K[0, 0] * xy[:, 0] + K[0, 1] * xy[:, 1] + K[0, 2]
        v = K[1, 1] * xy[:, 1] + K[1, 2]
        return np.stack([u, v], axis=1)

    def pixels_to_normalized(self, uv: np.ndarray) -> np.ndarray:
        """Map (N, 2) pixels through K^-1 to distorted normalised coordinates."""
        uv = _as_rows(uv, 2, 'uv')
        K = self.K
        y = (uv[:, 1] - K[1, 2]) / K[1, 1]
        x = (uv[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
        return np.stack([x, y], axis=1)

    def project(self, points_table: np.ndarray) -> np.ndarray:
        """Project (N, 3) table-frame points [m] to (N, 2) distorted pixels.

        Points not in front of the camera (depth <= 0) give NaN rows; cv2.projectPoints would
        return mirrored values for them instead.
        """
        pc = self.to_camera(points_table)
        z = pc[:, 2]
        front = z > 0.0
        xy = np.zeros((pc.shape[0], 2))
        xy[front] = pc[front, :2] / z[front, None]
        uv = self.normalized_to_pixels(self.distort_normalized(xy))
        uv[~front] = np.nan
        return uv

    def in_image(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: pixel lies inside the image shrunk by ``margin`` [px] (NaN is outside)."""
        uv = _as_rows(uv, 2, 'uv')
        with np.errstate(invalid='ignore'):
            return ((uv[:, 0] >= -0.5 + margin) & (uv[:, 0] < self.width - 0.5 - margin)
                    & (uv[:, 1] >= -0.5 + margin) & (uv[:, 1] < self.height - 0.5 - margin))

    def in_view(self, points_table: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: point is in front, inside the distortion's valid zone and in the image."""
        pc = self.to_camera(points_table)
        ok = pc[:, 2] > 1e-6
        with np.errstate(divide='ignore', invalid='ignore'):
            r2 = (pc[:, 0] ** 2 + pc[:, 1] ** 2) / pc[:, 2] ** 2
        ok &= r2 < self._r2_max
        return ok & self.in_image(self.project(points_table), margin)

    def undistort_pixels(self, uv: np.ndarray, normalized: bool = True) -> np.ndarray:
        """Remove distortion from (N, 2) pixels.

        Returns ideal normalised coordinates (x/z, y/z) when ``normalized`` is True, as
        cv2.undistortPoints without P does, else ideal pixels ``K @ (x, y, 1)`` (P = K).
        """
        xy = self.undistort_normalized(self.pixels_to_normalized(uv))
        return xy if normalized else self.normalized_to_pixels(xy)

    def ray(self, uv: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Back-project (N, 2) pixels to rays in the table frame.

        Returns the camera centre (3,) [m] and (N, 3) unit directions.
        """
        xy = self.undistort_pixels(uv, normalized=True)
        d = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return self.center, d @ self.R_cam_from_table

    def ray_one(self, u: float, v: float) -> Tuple[np.ndarray, np.ndarray]:
        """:meth:`ray` of one pixel (u, v) in plain floats: the camera centre (3,) [m] and
        the unit direction (3,), the same numbers as ``ray`` (to rounding) at a tenth of
        its cost (numpy's per-call overhead dominates a single point; the fusion node
        back-projects one detection per camera and instant)."""
        K = self.K
        fx, skew, cx, fy, cy = (float(K[0, 0]), float(K[0, 1]), float(K[0, 2]),
                                float(K[1, 1]), float(K[1, 2]))
        ty = (v - cy) / fy
        tx = (u - cx - skew * ty) / fx
        x, y = tx, ty
        coefficients, rational = self._coefficients()
        k1, k2, p1, p2, k3, k4, k5, k6 = coefficients
        if any(coefficients):
            for _ in range(3):          # OpenCV's fixed-point start, as undistort_normalized
                r2 = x * x + y * y
                icdist = 1.0 / (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3)))
                if rational:
                    icdist = icdist * (1.0 + r2 * (k4 + r2 * (k5 + r2 * k6)))
                dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x ** 2)
                dy = p1 * (r2 + 2.0 * y ** 2) + 2.0 * p2 * x * y
                x, y = (tx - dx) * icdist, (ty - dy) * icdist
            for _ in range(_NEWTON_ITERATIONS):
                xd, yd, a, b, d = _distort_point(x, y, coefficients, rational)
                rx, ry = tx - xd, ty - yd
                if max(abs(rx), abs(ry)) < _NEWTON_TOLERANCE:
                    break
                det = a * d - b * b
                if abs(det) < 1e-12:
                    det = 1e-12
                x, y = x + (d * rx - b * ry) / det, y + (a * ry - b * rx) / det
        n = math.sqrt(x * x + y * y + 1.0)
        dxn, dyn, dzn = x / n, y / n, 1.0 / n
        R = self.R_cam_from_table.tolist()
        direction = np.array([dxn * R[0][j] + dyn * R[1][j] + dzn * R[2][j] for j in range(3)])
        return self.center, direction

    def apparent_radius(self, points_table: np.ndarray,
                        radius: float = BALL_RADIUS) -> np.ndarray:
        """Equal-area radius [px] of the image of a sphere of ``radius`` [m] at each point.

        Accounts for the off-axis stretching of the projected ellipse and the local scale of the
        distortion; NaN for spheres that are not fully in front of the camera.
        """
        pc = self.to_camera(points_table)
        z = pc[:, 2]
        d = np.linalg.norm(pc, axis=1)
        out = np.full(z.shape, np.nan)
        ok = (z > 0.0) & (d > radius)
        if not np.any(ok):
            return out
        zo, do = z[ok], d[ok]
        tan_alpha = radius / np.sqrt(do * do - radius * radius)
        base = tan_alpha * (do / zo) ** 1.5
        xy = pc[ok, :2] / zo[:, None]
        a, b, c, dd = self._distortion_jacobian(xy)
        scale = np.sqrt(np.abs(a * dd - b * c) * self.K[0, 0] * self.K[1, 1])
        out[ok] = base * scale
        return out

    # ------------------------------------------------------------------ variants
    def scaled(self, scale: float) -> 'CameraModel':
        """The same camera at ``scale`` times the resolution (K scaled about pixel corners)."""
        if not scale > 0.0:
            raise ValueError(f'scale: must be positive, got {scale!r}')
        width = int(round(self.width * scale))
        height = int(round(self.height * scale))
        sx, sy = width / self.width, height / self.height
        K = self.K.copy()
        K[0, 0] *= sx
        K[0, 1] *= sx
        K[1, 1] *= sy
        K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
        K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
        return replace(self, width=width, height=height, K=K, dist=self.dist.copy(),
                       R_cam_from_table=self.R_cam_from_table.copy(),
                       t_cam_from_table=self.t_cam_from_table.copy(),
                       pixel_noise=self.pixel_noise * math.sqrt(sx * sy))

    @classmethod
    def from_pose(cls, name: str, frame_id: str, width: int, height: int, fps: float,
                  exposure: float, K: np.ndarray, dist: Sequence[float],
                  R_table_from_cam: np.ndarray, position: Sequence[float],
                  pixel_noise: float = 0.0) -> 'CameraModel':
        """Build a camera from its pose in the table frame (optical-frame rotation, position)."""
        R_tc = _as_array(R_table_from_cam, (3, 3), 'R_table_from_cam')
        p = _as_array(position, (3,), 'position')
        return cls(name=name, frame_id=frame_id, width=width, height=height, fps=fps,
                   exposure=exposure, K=K, dist=dist, R_cam_from_table=R_tc.T,
                   t_cam_from_table=-R_tc.T @ p, pixel_noise=pixel_noise)


def intrinsic_matrix(fx: float, fy: float, cx: float, cy: float,
                     skew: float = 0.0) -> np.ndarray:
    """3x3 camera matrix from focal lengths, principal point and skew [px]."""
    return np.array([[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
