"""Simulated calibration data: checkerboard images and table-feature views of a known camera.

The rig calibration (`pp_vision.calibration.rig_calibration`, `pp calibrate
intrinsics|extrinsics`) is checked against cameras whose parameters are known: this module renders
what such a camera would record.

* :class:`BoardRenderer` draws a planar checkerboard (``cols x rows`` squares of ``square``
  metres, a white margin of one square around them) at a pose in the camera's optical frame.
  Every pixel centre's ray (the camera's distortion inverted once per camera) is cut with the
  board plane; the squares are antialiased analytically over the pixel's footprint on the
  board (a box filter per board axis, so the 0.5 level of every edge lies on the true edge and
  a corner is the saddle point of the image); then a mild optics blur and sensor noise.
* :func:`board_poses` draws board poses that fill different parts of the image at different
  depths and tilts (the views a person waving a board in front of the camera records).
* :func:`table_view_points` projects the named table features
  (`pp_vision.calibration.table_calibration. TABLE_FEATURES`) through the camera with pixel noise:
  the image points a user would click in a view of the table
  (`pp_vision.calibration.table_calibration.write_points_file` writes them as a points file).

Board frame: origin at the first inner corner, x along the rows of corners (``cols - 1`` of
them), y along the columns, z into the board's back; corner (i, j) is at
``(i * square, j * square, 0)``, the order of `rig_calibration.BoardSpec.object_points`.
"""

from dataclasses import dataclass
import math
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import cv2
import numpy as np

from pp_vision.camera import CameraModel
from pp_vision.calibration.rig_calibration import BoardSpec
from pp_vision.calibration.table_calibration import TABLE_FEATURES


@dataclass(frozen=True)
class BoardPose:
    """Pose of the board in the optical frame: ``p_cam = R @ p_board + t`` [m]."""

    R: np.ndarray
    t: np.ndarray


def _triangle(x: np.ndarray, period: float) -> np.ndarray:
    """Integral of the square wave (+1 on [0, p/2), -1 on [p/2, p)): a triangle, 0..p/2."""
    half = 0.5 * period
    p = np.mod(x, period)
    return half - np.abs(p - half)


def _box_square_wave(x: np.ndarray, width: np.ndarray, period: float) -> np.ndarray:
    """The square wave box-filtered over ``width`` (per sample), values in [-1, 1]."""
    w = np.maximum(width, np.float32(1e-9))
    return (_triangle(x + 0.5 * w, period) - _triangle(x - 0.5 * w, period)) / w


def _box_interval(x: np.ndarray, width: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Share of the box [x - w/2, x + w/2] inside [lo, hi]."""
    w = np.maximum(width, 1e-9)
    return np.clip((np.minimum(x + 0.5 * w, hi) - np.maximum(x - 0.5 * w, lo)) / w, 0.0, 1.0)


class BoardRenderer:
    """Checkerboard images through one camera (see the module docstring).

    Args:
        camera: the camera with its true intrinsics and distortion (extrinsics unused).
        board: the board (squares and their size).
        white, black, background: grey levels [DN] of the paper, the squares and the wall.
        blur_sigma: optics blur [px] (Gaussian), 0 for none.
        noise_sigma: sensor noise [DN] per pixel.
    """

    def __init__(self, camera: CameraModel, board: BoardSpec, white: float = 215.0,
                 black: float = 35.0, background: float = 120.0, blur_sigma: float = 0.5,
                 noise_sigma: float = 2.0) -> None:
        """Precompute the normalised ray of every pixel centre (float64)."""
        self.camera = camera
        self.board = board
        self.white, self.black, self.background = float(white), float(black), float(background)
        self.blur_sigma = float(blur_sigma)
        self.noise_sigma = float(noise_sigma)
        u, v = np.meshgrid(np.arange(camera.width, dtype=np.float64),
                           np.arange(camera.height, dtype=np.float64))
        xy = camera.undistort_pixels(np.stack([u.ravel(), v.ravel()], axis=1))
        self._rays = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)

    def board_coordinates(self, pose: BoardPose, rows: slice = slice(None),
                          cols: slice = slice(None)
                          ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Board-plane (x, y) [m] seen by the pixel centres of the window ``rows`` x
        ``cols`` (default the whole image), and a mask of real hits."""
        R = np.asarray(pose.R, dtype=np.float64)
        t = np.asarray(pose.t, dtype=np.float64)
        shape = (self.camera.height, self.camera.width)
        rays = self._rays.reshape(shape + (3,))[rows, cols]
        n = R[:, 2]
        denom = rays @ n
        with np.errstate(divide='ignore', invalid='ignore'):
            lam = float(n @ t) / denom
        hit = np.isfinite(lam) & (lam > 0.0)
        lam = np.where(hit, lam, 0.0)
        p = rays * lam[..., None] - t
        return (p @ R[:, 0]).astype(np.float32), (p @ R[:, 1]).astype(np.float32), hit

    def _window(self, pose: BoardPose) -> Tuple[slice, slice]:
        """The pixels the board (with its margin) can cover, padded by 3 px."""
        s, b = self.board.square, self.board
        edge = np.array([[x, y, 0.0] for x in np.linspace(-2 * s, b.cols * s, 25)
                         for y in (-2 * s, b.rows * s)]
                        + [[x, y, 0.0] for y in np.linspace(-2 * s, b.rows * s, 25)
                           for x in (-2 * s, b.cols * s)])
        pc = edge @ np.asarray(pose.R).T + np.asarray(pose.t)
        if np.any(pc[:, 2] <= 0.0):
            return slice(None), slice(None)
        xy = pc[:, :2] / pc[:, 2:3]
        uv = self.camera.normalized_to_pixels(self.camera.distort_normalized(xy))
        cam = self.camera
        u0 = int(np.clip(np.floor(uv[:, 0].min()) - 3, 0, cam.width))
        u1 = int(np.clip(np.ceil(uv[:, 0].max()) + 4, 0, cam.width))
        v0 = int(np.clip(np.floor(uv[:, 1].min()) - 3, 0, cam.height))
        v1 = int(np.clip(np.ceil(uv[:, 1].max()) + 4, 0, cam.height))
        return slice(v0, v1), slice(u0, u1)

    def render(self, pose: BoardPose, rng: Optional[np.random.Generator] = None,
               extra_blur_sigma: float = 0.0) -> np.ndarray:
        """(H, W) uint8 grey image of the board at ``pose``; ``extra_blur_sigma`` [px] adds
        defocus or motion blur (a Gaussian), for the rejection tests."""
        s = np.float32(self.board.square)
        rows, cols = self._window(pose)
        xb, yb, hit = self.board_coordinates(pose, rows, cols)
        # the pixel's footprint on the board, per board axis [m]
        wx = np.abs(np.gradient(xb, axis=1)) + np.abs(np.gradient(xb, axis=0))
        wy = np.abs(np.gradient(yb, axis=1)) + np.abs(np.gradient(yb, axis=0))
        # squares span [-s, (cols - 1) s] x [-s, (rows - 1) s]; the top-left one is black
        xs, ys = xb + s, yb + s
        lx, ly = self.board.cols * s, self.board.rows * s
        cx = _box_square_wave(xs, wx, 2.0 * s)
        cy = _box_square_wave(ys, wy, 2.0 * s)
        black = 0.5 * (1.0 + cx * cy) * _box_interval(xs, wx, 0.0, lx) \
            * _box_interval(ys, wy, 0.0, ly)
        paper = _box_interval(xs, wx, -s, lx + s) * _box_interval(ys, wy, -s, ly + s)
        paper = np.where(hit, paper, 0.0)
        black = np.where(hit, black, 0.0)
        img = np.full((self.camera.height, self.camera.width), self.background, np.float32)
        img[rows, cols] = self.background * (1.0 - paper) + self.white * paper \
            - (self.white - self.black) * black
        sigma = math.hypot(self.blur_sigma, extra_blur_sigma)
        if sigma > 0.0:
            img = cv2.GaussianBlur(img, (0, 0), sigma)
        if self.noise_sigma > 0.0:
            rng = rng if rng is not None else np.random.default_rng(0)
            img = img + rng.normal(0.0, self.noise_sigma, img.shape).astype(np.float32)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    def corners(self, pose: BoardPose) -> np.ndarray:
        """(N, 2) exact pixel positions of the inner corners at ``pose``."""
        obj = self.board.object_points()
        pc = obj @ np.asarray(pose.R).T + np.asarray(pose.t)
        xy = pc[:, :2] / pc[:, 2:3]
        return self.camera.normalized_to_pixels(self.camera.distort_normalized(xy))


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` [rad] about the unit ``axis``."""
    rvec = np.asarray(axis, dtype=np.float64) * angle
    return cv2.Rodrigues(rvec)[0]


def board_poses(camera: CameraModel, board: BoardSpec, n: int, seed: int,
                depth_range: Tuple[float, float] = (0.55, 1.1), max_tilt_deg: float = 45.0,
                margin_px: float = 8.0) -> List[BoardPose]:
    """``n`` board poses wholly in view of ``camera`` (its margin included), seeded.

    The depth is drawn so that the board spans ``depth_range`` times the image width (the
    board fills about half to all of the image), the centre over the whole image, the tilt
    up to ``max_tilt_deg`` about a random axis in the board plane plus a random in-plane
    turn. Poses whose board (with its white margin) leaves the image or the distortion's
    valid zone are drawn again.
    """
    rng = np.random.default_rng(seed)
    s = board.square
    w_board = (board.cols + 2) * s
    h_board = (board.rows + 2) * s
    outline = np.array([[x, y, 0.0] for x in np.linspace(-2 * s, (board.cols) * s, 9)
                        for y in np.linspace(-2 * s, (board.rows) * s, 7)])
    centre_board = np.array([0.5 * (board.cols - 2) * s, 0.5 * (board.rows - 2) * s, 0.0])
    ident = CameraModel(name=camera.name, frame_id=camera.frame_id, width=camera.width,
                        height=camera.height, fps=camera.fps, exposure=camera.exposure,
                        K=camera.K, dist=camera.dist, R_cam_from_table=np.eye(3),
                        t_cam_from_table=np.zeros(3))
    poses: List[BoardPose] = []
    tries = 0
    while len(poses) < n:
        tries += 1
        if tries > 200 * n:
            raise ValueError(f'{camera.name}: could not place {n} board views in the image')
        span = rng.uniform(*depth_range)
        depth = camera.fx * max(w_board, h_board) / (span * camera.width)
        u = rng.uniform(0.2, 0.8) * camera.width
        v = rng.uniform(0.2, 0.8) * camera.height
        xy = camera.undistort_pixels(np.array([[u, v]]))[0]
        centre = np.array([xy[0], xy[1], 1.0]) * depth
        phi = rng.uniform(0.0, 2.0 * math.pi)
        tilt = math.radians(rng.uniform(10.0, max_tilt_deg))
        axis = np.array([math.cos(phi), math.sin(phi), 0.0])
        turn = _rotation(np.array([0.0, 0.0, 1.0]), rng.uniform(-0.5, 0.5))
        R = _rotation(axis, tilt) @ turn
        t = centre - R @ centre_board
        pose = BoardPose(R=R, t=t)
        if not ident.in_view(outline @ R.T + t, margin=margin_px).all():
            continue
        if R[2, 2] <= 0.2:                 # not seen nearly edge-on
            continue
        poses.append(pose)
    return poses


def table_view_points(camera: CameraModel, noise_px: float, rng: np.random.Generator,
                      features: Optional[Mapping[str, Sequence[float]]] = None,
                      margin_px: float = 5.0) -> Dict[str, Tuple[float, float]]:
    """Image points of the table features ``camera`` sees, with Gaussian noise [px] per
    coordinate (the points a user clicks in a view of the table)."""
    feats = dict(TABLE_FEATURES if features is None else features)
    names = list(feats)
    xyz = np.array([feats[k] for k in names], dtype=np.float64)
    seen = camera.in_view(xyz, margin=margin_px)
    uv = camera.project(xyz) + rng.normal(0.0, noise_px, (len(names), 2))
    return {names[i]: (float(uv[i, 0]), float(uv[i, 1])) for i in range(len(names)) if seen[i]}


def perturbed_camera(camera: CameraModel, rotation_deg: float, position_m: float,
                     seed: int) -> CameraModel:
    """``camera`` with its pose turned and moved by the given amounts in random directions
    (a rig file's nominal pose against the real one)."""
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    move = rng.normal(size=3)
    move *= position_m / np.linalg.norm(move)
    R_tc = _rotation(axis, math.radians(rotation_deg)) @ camera.R_table_from_cam
    return CameraModel.from_pose(
        name=camera.name, frame_id=camera.frame_id, width=camera.width, height=camera.height,
        fps=camera.fps, exposure=camera.exposure, K=camera.K, dist=camera.dist,
        R_table_from_cam=R_tc, position=camera.center + move, pixel_noise=camera.pixel_noise)
