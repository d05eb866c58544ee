"""Multi-camera triangulation of the ball centre, in pure numpy.

Paper 000 (Lin, Yu, Huang, Sensors 2020) sections 2.1-2.4 triangulates the ball from two
cameras by the midpoint of the common perpendicular of the two skew rays (its Equations 1-12)
and, to keep the error down at the robot's end of the table, pairs one main camera with an
auxiliary camera there (ball x < 700 mm). This module has that estimator (:func:`midpoint`),
the N-ray least-squares point (:func:`least_squares`) and :class:`Triangulator`, which turns
raw (distorted) pixel detections of a :class:`~pp_vision.rig.Rig` into a 3D point with a
first-order covariance, rejecting a camera whose detection disagrees with the others.

All positions are in the rig's world frame (``table``) [m]; pixels follow OpenCV.
"""

from dataclasses import dataclass
import itertools
import logging
import math
from typing import Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from pp_vision.camera import CameraModel
from pp_vision.rig import Rig

_LOG = logging.getLogger(__name__)

METHODS = ('lsq', 'midpoint', 'paper000')

#: Rays closer to parallel than this (sine of the angle between them) cannot be triangulated.
MIN_SINE = 1e-6


def _vec3(value, name: str) -> np.ndarray:
    """``value`` as a finite float64 (3,) array, else ValueError naming ``name``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name}: expected 3 numbers, got {value!r}') from exc
    if arr.shape != (3,):
        raise ValueError(f'{name}: expected shape (3,), got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name}: values must be finite, got {arr.tolist()}')
    return arr


def midpoint(o1: Sequence[float], d1: Sequence[float], o2: Sequence[float],
             d2: Sequence[float]) -> Tuple[np.ndarray, float]:
    """Midpoint of the common perpendicular of two rays, paper 000 Equations (5)-(12).

    The rays are ``o1 + a d1`` and ``o2 + b d2`` (directions need not be unit). With
    ``q = d1 x d2`` (Eq. 7) the closest points satisfy ``o1 + a d1 + c q/|q| = o2 + b d2``
    (Eqs. 8-9), a 3x3 linear system ``[d1, -d2, q/|q|] (a, b, c) = o2 - o1`` (Eq. 10); the
    point is ``o1 + a d1 + c q / (2 |q|)`` (Eq. 11). The paper solves it in the left camera's
    frame and maps the result to the world (Eqs. 1-2, 12); the system is the same in any
    rigid frame, so it is solved here directly in the world frame.

    Returns the midpoint (3,) and the gap ``|c|``, the length of the common perpendicular [m].
    Raises ValueError for a zero direction or rays closer to parallel than ``MIN_SINE``.
    """
    o1, d1 = _vec3(o1, 'o1'), _vec3(d1, 'd1')
    o2, d2 = _vec3(o2, 'o2'), _vec3(d2, 'd2')
    n1, n2 = np.linalg.norm(d1), np.linalg.norm(d2)
    if n1 == 0.0:
        raise ValueError('d1: direction must be non-zero')
    if n2 == 0.0:
        raise ValueError('d2: direction must be non-zero')
    q = np.cross(d1, d2)
    nq = np.linalg.norm(q)
    if nq < MIN_SINE * n1 * n2:
        raise ValueError(f'd2: rays are (nearly) parallel, sin(angle) = {nq / (n1 * n2):.3g}')
    q_unit = q / nq
    A = np.column_stack([d1, -d2, q_unit])
    a, _, c = np.linalg.solve(A, o2 - o1)
    return o1 + a * d1 + 0.5 * c * q_unit, float(abs(c))


def least_squares(origins: np.ndarray, dirs: np.ndarray,
                  weights: Optional[Sequence[float]] = None) -> np.ndarray:
    """Point minimising the weighted sum of squared perpendicular distances to N rays.

    ``origins`` (N, 3) and ``dirs`` (N, 3) (any non-zero length) define the rays, ``weights``
    (N,) >= 0 (default all 1). Solves ``sum w_i (I - u_i u_i^T) (p - o_i) = 0`` with
    ``u_i = d_i / |d_i|``. For two rays and equal weights this is :func:`midpoint`.

    Raises ValueError for fewer than two rays with weight, bad shapes, non-finite values or
    rays (nearly) all parallel.
    """
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(dirs, dtype=np.float64)
    if o.ndim != 2 or o.shape[1] != 3:
        raise ValueError(f'origins: expected shape (N, 3), got {o.shape}')
    if d.shape != o.shape:
        raise ValueError(f'dirs: expected shape {o.shape}, got {d.shape}')
    if not (np.all(np.isfinite(o)) and np.all(np.isfinite(d))):
        raise ValueError('origins, dirs: values must be finite')
    norms = np.linalg.norm(d, axis=1)
    if np.any(norms == 0.0):
        raise ValueError(f'dirs: row {int(np.argmin(norms))} is zero')
    u = d / norms[:, None]
    if weights is None:
        w = np.ones(o.shape[0])
    else:
        w = np.asarray(weights, dtype=np.float64).reshape(-1)
        if w.shape != (o.shape[0],):
            raise ValueError(f'weights: expected shape ({o.shape[0]},), got {w.shape}')
        if not np.all(np.isfinite(w)) or np.any(w < 0.0):
            raise ValueError(f'weights: must be finite and >= 0, got {w.tolist()}')
    if np.count_nonzero(w) < 2:
        raise ValueError('origins: need at least two rays with non-zero weight')
    proj = np.eye(3)[None, :, :] - u[:, :, None] * u[:, None, :]
    A = np.einsum('n,nij->ij', w, proj)
    b = np.einsum('n,nij,nj->i', w, proj, o)
    eig = np.linalg.eigvalsh(A)
    # Two unit rays at an angle t give eigenvalues 1 - cos t ~ t^2 / 2, 1 and 1 + cos t.
    if eig[0] <= 0.5 * MIN_SINE ** 2 * eig[-1]:
        raise ValueError('dirs: rays are (nearly) parallel, the point is not determined')
    return np.linalg.solve(A, b)


def projection_jacobian(camera: CameraModel, point: Sequence[float]
                        ) -> Tuple[np.ndarray, np.ndarray, float]:
    """Raw (distorted) pixel of a table-frame point and its derivative.

    Returns ``uv`` (2,) [px], the Jacobian ``d uv / d point`` (2, 3) [px/m] and the depth
    along the optical axis [m]; ``uv`` and the Jacobian are NaN when the depth is <= 0.
    """
    p = _vec3(point, 'point')
    R = camera.R_cam_from_table
    pc = R @ p + camera.t_cam_from_table
    z = pc[2]
    if not z > 0.0:
        return np.full(2, np.nan), np.full((2, 3), np.nan), float(z)
    x, y = pc[0] / z, pc[1] / z
    xd, yd, a, b, d = camera.distort_one(x, y)
    K = camera.K
    uv = np.array([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]])
    d_xy_d_pc = np.array([[1.0 / z, 0.0, -x / z], [0.0, 1.0 / z, -y / z]])
    d_uv_d_xy = K[:2, :2] @ np.array([[a, b], [b, d]])
    return uv, d_uv_d_xy @ d_xy_d_pc @ R, float(z)


@dataclass(frozen=True)
class TriangulationConfig:
    """How :class:`Triangulator` fuses the detections of one instant.

    Attributes:
        method: ``lsq``: maximum-likelihood point of every accepted camera (weighted ray least
            squares and one Gauss-Newton step on the pixel residuals); ``midpoint``: paper
            000's midpoint of the main pair (of the first two accepted cameras in rig order
            when a main camera is missing); ``paper000``: paper 000's rule, the main pair
            while the ball's x >= the rig's ``aux_switch_x``, nearer the robot the main camera
            on the ball's side with the auxiliary camera, then their midpoint.
        pixel_sigma: standard deviation of the detected centre [px], for the covariance and
            the ray weights.
        gate_px: largest accepted RMS reprojection error [px]; above it the camera whose
            removal lowers the error most is rejected and the point solved again.
        min_cameras: fewest cameras a point may be triangulated from (>= 2).
    """

    method: str = 'lsq'
    pixel_sigma: float = 0.3
    gate_px: float = 3.0
    min_cameras: int = 2

    def __post_init__(self) -> None:
        """Validate the fields."""
        if self.method not in METHODS:
            raise ValueError(f'method: must be one of {METHODS}, got {self.method!r}')
        for key in ('pixel_sigma', 'gate_px'):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, float)) \
                    or not math.isfinite(val) or not val > 0.0:
                raise ValueError(f'{key}: must be a positive number, got {val!r}')
        if isinstance(self.min_cameras, bool) or not isinstance(self.min_cameras, int) \
                or self.min_cameras < 2:
            raise ValueError(f'min_cameras: must be an integer >= 2, got {self.min_cameras!r}')


@dataclass(frozen=True, eq=False)
class FusedPoint:
    """One triangulated ball centre.

    Attributes:
        position: (3,) table frame [m].
        covariance: (3, 3) [m^2], first order, from ``pixel_sigma`` on the raw pixels of
            ``cameras`` through their projection Jacobians: ``(sum J^T J / sigma^2)^-1``.
        cameras: cameras the point was computed from, in rig order.
        rejected: cameras whose detection was dropped by the reprojection gate.
        reprojection_error: RMS over ``cameras`` of the pixel residual length [px].
    """

    position: np.ndarray
    covariance: np.ndarray
    cameras: Tuple[str, ...]
    rejected: Tuple[str, ...]
    reprojection_error: float


class _Solution(NamedTuple):
    """A point with its residuals over a camera subset."""

    position: np.ndarray
    rms: float
    information: np.ndarray     # sum J^T J [px^2/m^2]


class Triangulator:
    """Triangulates raw pixel detections from the cameras of a rig.

    ``triangulate`` undistorts each detection through its camera model, solves for the
    maximum-likelihood point of all cameras, and while its RMS reprojection error exceeds
    ``gate_px`` drops the camera whose removal lowers that error most, as long as at least
    ``min_cameras`` remain (so one bad detection among three cannot pull the point). The
    accepted cameras then give the point by the configured ``method``.
    """

    def __init__(self, rig: Rig, config: Optional[TriangulationConfig] = None) -> None:
        """Use the cameras of ``rig`` with ``config`` (default :class:`TriangulationConfig`)."""
        if not isinstance(rig, Rig):
            raise TypeError(f'rig: expected Rig, got {type(rig).__name__}')
        self.rig = rig
        self.config = TriangulationConfig() if config is None else config
        if not isinstance(self.config, TriangulationConfig):
            raise TypeError(f'config: expected TriangulationConfig, got '
                            f'{type(self.config).__name__}')
        self._order = {n: i for i, n in enumerate(rig.names)}
        self._focal = {n: math.sqrt(c.fx * c.fy) for n, c in rig.cameras.items()}

    # ------------------------------------------------------------------ input
    def _check(self, observations: Mapping[str, Tuple[float, float]]) -> Dict[str, np.ndarray]:
        """Validated observations as name -> (2,) pixel array, in rig order."""
        if not isinstance(observations, Mapping):
            raise ValueError(f'observations: expected a mapping camera -> (u, v), got '
                             f'{type(observations).__name__}')
        out = {}
        for name, uv in observations.items():
            if name not in self._order:
                raise ValueError(f'observations.{name}: unknown camera (rig has '
                                 f'{self.rig.names})')
            try:
                arr = np.asarray(uv, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ValueError(f'observations.{name}: expected (u, v), got {uv!r}') from exc
            if arr.shape != (2,) or not np.all(np.isfinite(arr)):
                raise ValueError(f'observations.{name}: expected two finite pixel '
                                 f'coordinates, got {uv!r}')
            out[name] = arr
        return {n: out[n] for n in sorted(out, key=self._order.__getitem__)}

    # ------------------------------------------------------------------ solving
    def _evaluate(self, p: np.ndarray, names: Sequence[str],
                  uv: Mapping[str, np.ndarray]) -> Tuple[float, np.ndarray, np.ndarray]:
        """RMS reprojection error [px], information ``sum J^T J`` and ``sum J^T r`` at ``p``.

        The error is infinite when ``p`` is behind one of the cameras.
        """
        info = np.zeros((3, 3))
        grad = np.zeros(3)
        sq = 0.0
        for n in names:
            proj, J, depth = projection_jacobian(self.rig.cameras[n], p)
            if not depth > 1e-6:
                return math.inf, info, grad
            r = uv[n] - proj
            sq += float(r @ r)
            info += J.T @ J
            grad += J.T @ r
        return math.sqrt(sq / len(names)), info, grad

    def _solve(self, names: Sequence[str], uv: Mapping[str, np.ndarray],
               rays: Mapping[str, Tuple[np.ndarray, np.ndarray]]) -> Optional[_Solution]:
        """Maximum-likelihood point of the cameras ``names``, None if degenerate."""
        origins = np.array([rays[n][0] for n in names])
        dirs = np.array([rays[n][1] for n in names])
        try:
            p = least_squares(origins, dirs)
            # Weight each ray by its inverse lateral variance (range * sigma / f)^2; the sigma
            # is common to all cameras and drops out.
            ranges = np.maximum(np.linalg.norm(p - origins, axis=1), 1e-3)
            focal = np.array([self._focal[n] for n in names])
            p = least_squares(origins, dirs, (focal / ranges) ** 2)
        except ValueError:
            return None
        rms, info, grad = self._evaluate(p, names, uv)
        if math.isfinite(rms):
            try:
                step = np.linalg.solve(info, grad)
            except np.linalg.LinAlgError:
                step = None
            if step is not None:
                p2 = p + step
                rms2, info2, _ = self._evaluate(p2, names, uv)
                if rms2 <= rms:
                    p, rms, info = p2, rms2, info2
        return _Solution(p, rms, info)

    def _pair_solution(self, pair: Sequence[str], uv: Mapping[str, np.ndarray],
                       rays: Mapping[str, Tuple[np.ndarray, np.ndarray]]
                       ) -> Optional[_Solution]:
        """Paper 000's midpoint of the two cameras ``pair``, None if degenerate."""
        (o1, d1), (o2, d2) = rays[pair[0]], rays[pair[1]]
        try:
            p, _ = midpoint(o1, d1, o2, d2)
        except ValueError:
            return None
        rms, info, _ = self._evaluate(p, pair, uv)
        return _Solution(p, rms, info)

    def _choose_pair(self, position: np.ndarray, accepted: Sequence[str]) -> Tuple[str, str]:
        """Camera pair of the configured two-camera method among the ``accepted`` ones."""
        rig = self.rig
        wanted: List[Tuple[str, str]] = []
        if self.config.method == 'paper000':
            wanted.append(rig.select_cameras(position))
        wanted.append(rig.main)
        wanted.extend(itertools.combinations(accepted, 2))
        for pair in wanted:
            if pair[0] in accepted and pair[1] in accepted:
                return tuple(sorted(pair, key=self._order.__getitem__))
        raise AssertionError('accepted: fewer than two cameras')   # pragma: no cover

    def triangulate(self, observations: Mapping[str, Tuple[float, float]]
                    ) -> Optional[FusedPoint]:
        """Fuse one instant's detections, ``observations`` camera name -> raw (u, v) [px].

        Returns None when fewer than ``min_cameras`` cameras are given, or no subset of at
        least ``min_cameras`` of them agrees within ``gate_px``. Raises ValueError naming the
        camera for an unknown name or a non-finite pixel.
        """
        uv = self._check(observations)
        if len(uv) < self.config.min_cameras:
            return None
        rays = {n: self.rig.cameras[n].ray_one(float(pix[0]), float(pix[1]))
                for n, pix in uv.items()}
        return self._fuse(uv, rays)

    def triangulate_batch(self, pixels: Mapping[str, np.ndarray]) -> List[Optional[FusedPoint]]:
        """:meth:`triangulate` for N instants at once, undistorting each camera in one call.

        ``pixels`` maps camera names to (N, 2) raw pixels [px], a NaN row where that camera
        has no detection. Returns N results (None where no point could be fused).
        """
        if not isinstance(pixels, Mapping) or not pixels:
            raise ValueError('pixels: expected a non-empty mapping camera -> (N, 2) pixels')
        arrays = {}
        for name, uv in pixels.items():
            if name not in self._order:
                raise ValueError(f'pixels.{name}: unknown camera (rig has {self.rig.names})')
            arr = np.asarray(uv, dtype=np.float64)
            if arr.ndim != 2 or arr.shape[1] != 2:
                raise ValueError(f'pixels.{name}: expected shape (N, 2), got {arr.shape}')
            arrays[name] = arr
        sizes = {a.shape[0] for a in arrays.values()}
        if len(sizes) != 1:
            raise ValueError(f'pixels: all cameras need the same number of rows, got {sizes}')
        n_rows = sizes.pop()
        names = sorted(arrays, key=self._order.__getitem__)
        valid = {n: np.all(np.isfinite(arrays[n]), axis=1) for n in names}
        dirs = {}
        for n in names:
            d = np.full((n_rows, 3), np.nan)
            if np.any(valid[n]):
                _, d[valid[n]] = self.rig.cameras[n].ray(arrays[n][valid[n]])
            dirs[n] = d
        centers = {n: self.rig.cameras[n].center for n in names}
        out: List[Optional[FusedPoint]] = []
        for i in range(n_rows):
            here = [n for n in names if valid[n][i]]
            if len(here) < self.config.min_cameras:
                out.append(None)
                continue
            out.append(self._fuse({n: arrays[n][i] for n in here},
                                  {n: (centers[n], dirs[n][i]) for n in here}))
        return out

    def _fuse(self, uv: Mapping[str, np.ndarray],
              rays: Mapping[str, Tuple[np.ndarray, np.ndarray]]) -> Optional[FusedPoint]:
        """Gate and solve validated observations ``uv`` (rig order) with their ``rays``."""
        cfg = self.config
        accepted = list(uv)
        rejected: List[str] = []
        sol = self._solve(accepted, uv, rays)
        while sol is None or not sol.rms <= cfg.gate_px:
            if len(accepted) - 1 < cfg.min_cameras:
                _LOG.debug('no consistent camera subset: %s (RMS %s px)', accepted,
                           None if sol is None else f'{sol.rms:.2f}')
                return None
            best = None
            for drop in accepted:
                sub = [n for n in accepted if n != drop]
                s = self._solve(sub, uv, rays)
                if s is not None and (best is None or s.rms < best[1].rms):
                    best = (drop, s)
            if best is None:
                return None
            _LOG.debug('rejected %s (RMS %.2f -> %.2f px)', best[0],
                       math.inf if sol is None else sol.rms, best[1].rms)
            rejected.append(best[0])
            accepted.remove(best[0])
            sol = best[1]
        used: Tuple[str, ...] = tuple(accepted)
        if cfg.method != 'lsq':
            used = self._choose_pair(sol.position, accepted)
            pair_sol = self._pair_solution(used, uv, rays)
            if pair_sol is None:
                return None
            sol = pair_sol
        try:
            cov = np.linalg.inv(sol.information) * cfg.pixel_sigma ** 2
        except np.linalg.LinAlgError:
            return None
        cov = 0.5 * (cov + cov.T)
        return FusedPoint(position=sol.position, covariance=cov, cameras=used,
                          rejected=tuple(sorted(rejected, key=self._order.__getitem__)),
                          reprojection_error=float(sol.rms))
