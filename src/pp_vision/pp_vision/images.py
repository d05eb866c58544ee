"""Images in and out of the detector: decoding ``sensor_msgs/Image`` fields (colour, mono and
Bayer mosaics), encoding a rendered BGR frame as a camera would send it, the input check (the
annotated debug image is pp_vision.detector_core's), and the area average by an integer
factor that the searches and the learned cue see.

Pure core (numpy and OpenCV, no rclpy). Pixel convention (as :mod:`pp_vision.camera` and
``pp_sim.render``): the centre of the top-left pixel is (0, 0), ``u`` to the right, ``v`` down.

Bayer encodings are named as in ROS (``sensor_msgs/image_encodings.hpp``): ``bayer_rggb8``
has R at pixel (0, 0), G at (1, 0) and (0, 1), B at (1, 1). OpenCV names a pattern by the
second and third pixels of its second row, so its constants are offset from ROS's:
``bayer_rggb8`` is ``cv2.COLOR_BayerBG2BGR`` (as in cv_bridge); :data:`BAYER_TO_BGR` holds
the four, checked by a mosaic-then-demosaic round trip in the tests.
"""

from typing import Union

import cv2
import numpy as np

#: ROS Bayer encodings -> the OpenCV demosaicing code (bilinear) that gives BGR.
BAYER_TO_BGR = {
    'bayer_rggb8': cv2.COLOR_BayerBG2BGR,
    'bayer_bggr8': cv2.COLOR_BayerRG2BGR,
    'bayer_gbrg8': cv2.COLOR_BayerGR2BGR,
    'bayer_grbg8': cv2.COLOR_BayerGB2BGR,
}
#: ROS Bayer encodings -> (row, column) of R and of B in the 2x2 cell (G elsewhere).
BAYER_RB = {
    'bayer_rggb8': ((0, 0), (1, 1)),
    'bayer_bggr8': ((1, 1), (0, 0)),
    'bayer_gbrg8': ((1, 0), (0, 1)),
    'bayer_grbg8': ((0, 1), (1, 0)),
}
#: ROS ``sensor_msgs/Image`` encodings :func:`to_bgr` decodes and :func:`from_bgr` makes,
#: with their channels per pixel in ``data``.
ENCODINGS = {'bgr8': 3, 'rgb8': 3, 'mono8': 1, **{name: 1 for name in BAYER_TO_BGR}}


def area_shrink(image: np.ndarray, factor: int) -> np.ndarray:
    """``image`` area-averaged by the integer ``factor`` (the rows and columns past a whole
    multiple of it dropped); ``image`` itself for a factor of 1."""
    f = int(factor)
    H, W = image.shape[:2]
    hs, ws = H // f, W // f
    small = image[:hs * f, :ws * f]
    if f > 1:
        small = cv2.resize(small, (ws, hs), interpolation=cv2.INTER_AREA)
    return small


def check_image(image: np.ndarray) -> np.ndarray:
    """``image`` itself; TypeError or ValueError (naming ``image``) unless HxWx3 or HxW uint8."""
    if not isinstance(image, np.ndarray):
        raise TypeError(f'image: expected a numpy array, got {type(image).__name__}')
    if image.dtype != np.uint8:
        raise ValueError(f'image: expected uint8, got {image.dtype}')
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)):
        raise ValueError(f'image: expected HxWx3 (BGR) or HxW (mono), got shape {image.shape}')
    if image.shape[0] < 2 or image.shape[1] < 2:
        raise ValueError(f'image: too small, got shape {image.shape}')
    return image


def to_bgr(data: Union[bytes, bytearray, memoryview, np.ndarray], width: int, height: int,
           encoding: str, step: int) -> np.ndarray:
    """Decode ``sensor_msgs/Image`` fields to a BGR (HxWx3) or mono (HxW) uint8 array.

    Supports ``bgr8``, ``rgb8`` (converted to BGR), ``mono8`` (kept 2-D: the detector's
    brightness model) and the four 8-bit Bayer mosaics (demosaiced to BGR, bilinear). Row
    padding (``step > width * channels``) is dropped. The result may share memory with
    ``data`` (read-only when ``data`` is ``bytes``).

    Raises:
        ValueError: naming the field: unsupported ``encoding``, ``width`` or ``height`` not
            positive (or odd for a Bayer mosaic), ``step`` smaller than ``width`` times the
            channels, ``data`` not ``step * height`` bytes.
    """
    if encoding not in ENCODINGS:
        raise ValueError(f'encoding: unsupported {encoding!r}; supported: {sorted(ENCODINGS)}')
    ch = ENCODINGS[encoding]
    for key, val in (('width', width), ('height', height), ('step', step)):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val <= 0:
            raise ValueError(f'{key}: expected a positive integer, got {val!r}')
    width, height, step = int(width), int(height), int(step)
    if encoding in BAYER_TO_BGR and (width % 2 or height % 2):
        raise ValueError(f'width, height: a Bayer mosaic needs even sides, got '
                         f'{width}x{height}')
    if step < width * ch:
        raise ValueError(f'step: {step} is less than width * channels = {width * ch} '
                         f'for {encoding}')
    if isinstance(data, np.ndarray):
        if data.dtype != np.uint8:
            raise ValueError(f'data: expected uint8, got {data.dtype}')
        buf = data.reshape(-1)
    else:
        try:
            buf = np.frombuffer(data, dtype=np.uint8)
        except TypeError:
            buf = np.asarray(data, dtype=np.uint8).reshape(-1)
    if buf.size != step * height:
        raise ValueError(f'data: expected step * height = {step * height} bytes, got {buf.size}')
    rows = buf.reshape(height, step)[:, :width * ch]
    if encoding in BAYER_TO_BGR:
        return cv2.cvtColor(np.ascontiguousarray(rows), BAYER_TO_BGR[encoding])
    if ch == 1:
        return np.ascontiguousarray(rows)
    img = rows.reshape(height, width, 3)
    if encoding == 'rgb8':
        return cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR)
    return np.ascontiguousarray(img)


def from_bgr(image: np.ndarray, encoding: str) -> np.ndarray:
    """``image`` (HxWx3 BGR uint8) as a camera of ``encoding`` would deliver it.

    ``bgr8``: the image; ``rgb8``: channels reversed; ``mono8``: the luminance
    (``cv2.COLOR_BGR2GRAY``, 0.299 R + 0.587 G + 0.114 B); a Bayer encoding: the HxW mosaic
    that keeps at each pixel the one channel its filter passes (even sides needed).

    Raises:
        ValueError: unsupported ``encoding`` or a Bayer image with an odd side, naming it;
            ``image`` not HxWx3 uint8.
    """
    img = check_image(image)
    if img.ndim != 3:
        raise ValueError(f'image: expected HxWx3 BGR, got shape {img.shape}')
    if encoding == 'bgr8':
        return np.ascontiguousarray(img)
    if encoding == 'rgb8':
        return np.ascontiguousarray(img[:, :, ::-1])
    if encoding == 'mono8':
        return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if encoding not in BAYER_RB:
        raise ValueError(f'encoding: unsupported {encoding!r}; supported: {sorted(ENCODINGS)}')
    H, W = img.shape[:2]
    if H % 2 or W % 2:
        raise ValueError(f'image: a Bayer mosaic needs even sides, got {W}x{H}')
    out = img[:, :, 1].copy()                     # G everywhere, then R and B in their cells
    (rr, rc), (br, bc) = BAYER_RB[encoding]
    out[rr::2, rc::2] = img[rr::2, rc::2, 2]
    out[br::2, bc::2] = img[br::2, bc::2, 0]
    return out
