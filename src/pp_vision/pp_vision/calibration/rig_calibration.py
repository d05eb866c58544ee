"""Rig calibration, step one: a camera's intrinsics from checkerboard images.

Paper 000 (section 2.3.1, Tables 1-4) calibrated each camera from 30 images of a 13 x 9
checkerboard of 60 mm squares. The same step for the rig YAML the vision nodes read
(`pp calibrate intrinsics`, docs/CAMERAS.md "Calibrating a real rig"; the camera's pose in
the table frame is `pp_vision.calibration.table_calibration`):

* per image, the board's inner corners by ``cv2.findChessboardCorners`` refined by
  ``cv2.cornerSubPix`` (``cv2.findChessboardCornersSB`` when that fails but a board of the
  right size is seen);
* an image is rejected, with the reason, when it cannot be read or has another size, when
  the board is not found, when a board of another size is found, when it is blurred (the
  edge width that ``cv2.estimateChessboardSharpness`` measures at the corners above
  ``max_edge_px``), or when its reprojection error after a first calibration is an outlier;
* ``cv2.calibrateCameraExtended`` (focal lengths, principal point, k1 k2 p1 p2 k3) with the
  RMS reprojection error per image and overall (OpenCV's: the root mean square of the
  corners' 2D pixel errors) and the standard deviations of fx, fy, cx, cy.

Board size convention: ``13x9`` is the number of squares (as paper 000 and a printed board
count them); OpenCV's pattern is the inner corners, ``(cols - 1) x (rows - 1)`` = 12 x 8.
A plain core (numpy, OpenCV, no rclpy); bad input raises ValueError naming what is wrong.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

#: image file name endings read from a folder of calibration images
IMAGE_SUFFIXES = ('.png', '.jpg', '.jpeg', '.bmp', '.tif', '.tiff', '.pgm', '.ppm')

#: fewest usable board images a calibration is run with
MIN_IMAGES = 5

_FIND_FLAGS = (cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
               | cv2.CALIB_CB_FAST_CHECK)
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)


# ---------------------------------------------------------------------- the board
@dataclass(frozen=True)
class BoardSpec:
    """A checkerboard: ``cols`` x ``rows`` squares of ``square`` metres."""

    cols: int
    rows: int
    square: float

    def __post_init__(self) -> None:
        """Validate: at least 3 x 3 squares, a positive square size."""
        for key in ('cols', 'rows'):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or v < 3:
                raise ValueError(f'board: {key} must be an integer >= 3 squares, got {v!r}')
        if not (isinstance(self.square, (int, float)) and self.square > 0.0
                and math.isfinite(self.square)):
            raise ValueError(f'square: must be > 0 [m], got {self.square!r}')

    @property
    def pattern(self) -> Tuple[int, int]:
        """OpenCV's pattern size: inner corners per row and per column."""
        return self.cols - 1, self.rows - 1

    @property
    def label(self) -> str:
        """``COLSxROWS`` (squares)."""
        return f'{self.cols}x{self.rows}'

    def object_points(self) -> np.ndarray:
        """(N, 3) inner corners in the board frame [m], row by row (OpenCV's order)."""
        nx, ny = self.pattern
        pts = np.zeros((nx * ny, 3))
        pts[:, 0] = np.tile(np.arange(nx), ny) * self.square
        pts[:, 1] = np.repeat(np.arange(ny), nx) * self.square
        return pts


def parse_board(text: str, square: float) -> BoardSpec:
    """``'13x9'`` (squares) and the square size [m] as a :class:`BoardSpec`."""
    parts = str(text).lower().split('x')
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise ValueError(f'--board {text!r}: expected COLSxROWS squares, e.g. 13x9')
    try:
        return BoardSpec(int(parts[0]), int(parts[1]), float(square))
    except ValueError as exc:
        raise ValueError(f'--board {text} --square {square}: {exc}') from exc


# ---------------------------------------------------------------------- one image
@dataclass
class ImageReport:
    """What became of one image: ``used`` or the reason it was rejected.

    Attributes:
        name: file name.
        used: True when its corners went into the calibration.
        reason: why it was rejected ('' when used).
        corners: (N, 2) refined corners [px] when the board was found, else None.
        edge_px: the board's edge width [px] (cv2.estimateChessboardSharpness), NaN if
            not measured.
        rms_px: reprojection RMS of its corners after calibration [px], NaN if not used.
    """

    name: str
    used: bool = False
    reason: str = ''
    corners: Optional[np.ndarray] = field(default=None, repr=False)
    edge_px: float = math.nan
    rms_px: float = math.nan

    def to_dict(self) -> dict:
        """The report of the image as plain values (for JSON)."""
        out = {'image': self.name, 'used': self.used}
        if self.reason:
            out['reason'] = self.reason
        for key in ('edge_px', 'rms_px'):
            v = getattr(self, key)
            out[key] = None if not math.isfinite(v) else round(float(v), 4)
        return out


def _corner_window(corners: np.ndarray, pattern: Tuple[int, int]) -> int:
    """Half size of cornerSubPix's window: a third of the smallest corner spacing, 2-11 px."""
    grid = corners.reshape(pattern[1], pattern[0], 2)
    dx = np.linalg.norm(np.diff(grid, axis=1), axis=2).min()
    dy = np.linalg.norm(np.diff(grid, axis=0), axis=2).min()
    return int(np.clip(math.floor(min(dx, dy) / 3.0), 2, 11))


def find_corners(gray: np.ndarray, pattern: Tuple[int, int]) -> Optional[np.ndarray]:
    """(N, 2) inner corners of a ``pattern`` board in ``gray`` (cv2.findChessboardCorners,
    refined by cv2.cornerSubPix), or None."""
    found, corners = cv2.findChessboardCorners(gray, pattern, flags=_FIND_FLAGS)
    if not found:
        return None
    win = _corner_window(corners.reshape(-1, 2), pattern)
    corners = cv2.cornerSubPix(gray, corners.astype(np.float32), (win, win), (-1, -1),
                               _SUBPIX_CRITERIA)
    return corners.reshape(-1, 2).astype(np.float64)


def find_corners_sb(gray: np.ndarray, pattern: Tuple[int, int]) -> Optional[np.ndarray]:
    """(N, 2) inner corners by cv2.findChessboardCornersSB (sub-pixel by itself), or None."""
    found, corners = cv2.findChessboardCornersSB(gray, pattern,
                                                 flags=cv2.CALIB_CB_NORMALIZE_IMAGE)
    return corners.reshape(-1, 2).astype(np.float64) if found else None


def probe_board_size(gray: np.ndarray) -> Optional[Tuple[int, int]]:
    """Squares (cols, rows) of whatever checkerboard ``gray`` shows, or None.

    ``cv2.findChessboardCornersSB`` with ``CALIB_CB_LARGER`` grows a 3 x 3 corner seed to the
    whole board; the size of the corner grid it returns is the board's.
    """
    flags = cv2.CALIB_CB_LARGER | cv2.CALIB_CB_NORMALIZE_IMAGE
    try:
        found, corners, meta = cv2.findChessboardCornersSBWithMeta(gray, (3, 3), flags)
    except cv2.error:
        return None
    if not found or meta is None:
        return None
    rows, cols = meta.shape[:2]
    if rows * cols != corners.reshape(-1, 2).shape[0]:
        return None
    return int(cols) + 1, int(rows) + 1


def edge_width(gray: np.ndarray, pattern: Tuple[int, int], corners: np.ndarray) -> float:
    """Mean edge width [px] of the board's squares (cv2.estimateChessboardSharpness): about
    1.5-2.5 px in focus, larger when blurred."""
    try:
        res = cv2.estimateChessboardSharpness(gray, pattern,
                                              corners.reshape(-1, 1, 2).astype(np.float32))
    except cv2.error:
        return math.nan
    value = res[0][0] if isinstance(res, tuple) else res[0]
    return float(value)


def inspect_image(name: str, gray: Optional[np.ndarray], board: BoardSpec,
                  max_edge_px: float) -> ImageReport:
    """Find and check the board in one image (not yet calibrated)."""
    rep = ImageReport(name=name)
    if gray is None:
        rep.reason = 'not a readable image'
        return rep
    corners = find_corners(gray, board.pattern)
    if corners is None:
        size = probe_board_size(gray)
        if size in ((board.cols, board.rows), (board.rows, board.cols)):
            corners = find_corners_sb(gray, board.pattern)
        elif size is not None:
            if (size[0] >= size[1]) != (board.cols >= board.rows):
                size = (size[1], size[0])         # in the order the user counts
            rep.reason = (f'board size mismatch: the image shows a {size[0]}x{size[1]} '
                          f'board, not {board.label}')
            return rep
    if corners is None:
        rep.reason = 'board not found'
        return rep
    rep.corners = corners
    rep.edge_px = edge_width(gray, board.pattern, corners)
    if math.isfinite(rep.edge_px) and rep.edge_px > max_edge_px:
        rep.reason = f'blurred: edge width {rep.edge_px:.1f} px > {max_edge_px:g} px'
    return rep


# ---------------------------------------------------------------------- intrinsics
@dataclass
class IntrinsicsResult:
    """A camera's intrinsics from board images.

    Attributes:
        K: 3x3 camera matrix [px]; dist: (k1, k2, p1, p2, k3).
        image_size: (width, height) [px].
        rms_px: overall RMS reprojection error [px] (OpenCV's).
        std_K: standard deviations of (fx, fy, cx, cy) [px] (calibrateCameraExtended).
        images: one :class:`ImageReport` per image, in input order.
    """

    K: np.ndarray
    dist: np.ndarray
    image_size: Tuple[int, int]
    rms_px: float
    std_K: np.ndarray
    images: List[ImageReport]

    @property
    def used(self) -> List[ImageReport]:
        """The reports of the images that went into the calibration."""
        return [r for r in self.images if r.used]

    @property
    def rejected(self) -> List[ImageReport]:
        """The reports of the rejected images."""
        return [r for r in self.images if not r.used]


def calibrate_corners(corners: Sequence[np.ndarray], board: BoardSpec,
                      image_size: Tuple[int, int], fix_k3: bool = False
                      ) -> Tuple[float, np.ndarray, np.ndarray, np.ndarray, List[float]]:
    """cv2.calibrateCameraExtended on corner sets; returns (rms, K, dist (5,), std of
    (fx, fy, cx, cy), per-image RMS [px])."""
    obj = board.object_points().astype(np.float32)
    objs = [obj] * len(corners)
    imgs = [np.asarray(c, dtype=np.float32).reshape(-1, 1, 2) for c in corners]
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms, K, dist, rvecs, tvecs, std_in, _, per_view = cv2.calibrateCameraExtended(
        objs, imgs, tuple(int(v) for v in image_size), None, None, flags=flags,
        criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12))
    dist = np.asarray(dist, dtype=np.float64).reshape(-1)[:5]
    dist = np.concatenate([dist, np.zeros(5 - dist.size)])
    per = [float(v) for v in np.asarray(per_view).reshape(-1)]
    return float(rms), np.asarray(K, dtype=np.float64), dist, \
        np.asarray(std_in, dtype=np.float64).reshape(-1)[:4], per


def calibrate_intrinsics(images: Sequence[Tuple[str, Optional[np.ndarray]]],
                         board: BoardSpec, max_edge_px: float = 3.5,
                         outlier_factor: float = 3.0, outlier_min_px: float = 0.5,
                         min_images: int = MIN_IMAGES, fix_k3: bool = False
                         ) -> IntrinsicsResult:
    """Calibrate one camera from ``images`` (name, grey image or None if unreadable).

    Images whose size differs from the first readable one are rejected. After a first
    calibration an image whose RMS exceeds ``outlier_factor`` times the median and
    ``outlier_min_px`` is rejected and the camera calibrated again without it.

    Raises ValueError when a board of another size is what the images show, or fewer than
    ``min_images`` images are usable (the message gives the reasons).
    """
    reports: List[ImageReport] = []
    size: Optional[Tuple[int, int]] = None
    for name, gray in images:
        if gray is not None and gray.ndim == 3:
            gray = cv2.cvtColor(gray, cv2.COLOR_BGR2GRAY)
        if gray is not None:
            this = (int(gray.shape[1]), int(gray.shape[0]))
            if size is None:
                size = this
            elif this != size:
                reports.append(ImageReport(name=name, reason=f'size {this[0]}x{this[1]} '
                                           f'differs from {size[0]}x{size[1]}'))
                continue
        reports.append(inspect_image(name, gray, board, max_edge_px))
    ok = [r for r in reports if not r.reason]
    mismatch = [r for r in reports if r.reason.startswith('board size mismatch')]
    if mismatch and len(mismatch) >= len(ok):
        raise ValueError(f'--board {board.label}: {mismatch[0].reason.split(": ", 1)[1]} '
                         f'({len(mismatch)} of {len(reports)} images; board sizes count '
                         f'squares)')
    if len(ok) < min_images:
        raise ValueError(_too_few_images(reports, min_images))
    for r in ok:
        r.used = True
    rms, K, dist, std, per = calibrate_corners([r.corners for r in ok], board, size, fix_k3)
    med = float(np.median(per))
    outliers = [r for r, e in zip(ok, per)
                if e > outlier_factor * med and e > outlier_min_px]
    if outliers and len(ok) - len(outliers) >= min_images:
        for r, e in zip(ok, per):
            if r in outliers:
                r.used = False
                r.reason = (f'reprojection error {e:.2f} px > {outlier_factor:g} x the '
                            f'median {med:.2f} px')
        ok = [r for r in ok if r.used]
        rms, K, dist, std, per = calibrate_corners([r.corners for r in ok], board, size,
                                                   fix_k3)
    for r, e in zip(ok, per):
        r.rms_px = e
    return IntrinsicsResult(K=K, dist=dist, image_size=size, rms_px=rms, std_K=std,
                            images=reports)


def _too_few_images(reports: Sequence[ImageReport], min_images: int) -> str:
    """The one-line error of a folder without enough usable images."""
    ok = sum(1 for r in reports if not r.reason)
    counts: Dict[str, int] = {}
    for r in reports:
        if r.reason:
            key = r.reason.split(':')[0]
            counts[key] = counts.get(key, 0) + 1
    why = ', '.join(f'{k}: {n}' for k, n in counts.items())
    return (f'{ok} usable board images of {len(reports)}, need at least {min_images}'
            + (f' ({why})' if why else ''))


def list_images(folder) -> List[Path]:
    """Image files in ``folder`` (by name ending, sorted); ValueError when none."""
    path = Path(folder)
    if not path.is_dir():
        raise ValueError(f'--images {folder}: not a directory')
    files = sorted(p for p in path.iterdir()
                   if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise ValueError(f'--images {folder}: no images ({", ".join(IMAGE_SUFFIXES)})')
    return files


def read_gray(path) -> Optional[np.ndarray]:
    """The image at ``path`` as 8-bit grey, or None when OpenCV cannot read it."""
    return cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
