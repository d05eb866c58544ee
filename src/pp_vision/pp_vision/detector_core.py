"""The detector node's core (no rclpy): one camera's frames admitted, detected and counted.

:class:`DetectorCore` does what the detector node does with each frame, so that a test can
drive it with any frame sequence:

* **the detector for the parameters** (:func:`appearance_for`, :func:`detector_for`): the
  ``ball`` parameter empty, the tracking colour detector (pp_vision.detector.BallDetector)
  with the ``detector.*`` settings (pp_vision.detector_config.DetectorConfig); a preset
  name (white, orange) or a `pp calibrate ball` file, the cluttered-frame search
  (pp_vision.search.stream_search.StreamSearch) for that ball with the ``stream.*`` settings.
  New settings (:meth:`DetectorCore.configure`) make a new detector.
* **frame admission** (:meth:`DetectorCore.admit`, on a :class:`RawFrame`: the fields of a
  ``sensor_msgs/Image``): an image of more than ``max_image_pixels`` is refused before it
  is decoded; then it is decoded (the encodings of pp_vision.images) and checked. A mono
  frame is refused by the cluttered-frame search (it needs colour); the first frame of
  each encoding in mono gets a warning (the brightness model only); a change of encoding
  resets the detector (another camera mode, whose background is not the one it kept).
* **detection** (:meth:`DetectorCore.detect`): a frame the detector fails on (smaller
  than its coarse grid, say) is refused and the detector reset.

Every refusal is counted in ``faults`` (pp_common.faults.FaultLog, kinds
:data:`DETECTOR_FAULTS`) with its message; the node logs the throttled lines. Notes that
are no fault (the mono warning, a reset on a new encoding) go to ``on_note(level,
text)``, ``level`` a stdlib logging level (default: this module's logger).
"""

from dataclasses import dataclass
import logging
from typing import Callable, Optional, Tuple, Union

import cv2
import numpy as np

from pp_common.config import find_config_file
from pp_common.faults import FaultLog
from pp_vision.search.ball_calibration import load_config
from pp_vision.detector import BallDetector, Detection
from pp_vision.detector_config import DetectorConfig
from pp_vision.images import check_image, to_bgr
from pp_vision.search.presets import BallAppearance, PRESETS
from pp_vision.search.stream_search import StreamSearch, StreamSettings

_LOG = logging.getLogger(__name__)

#: [px] the largest image accepted by default, width x height (5120 x 5120)
MAX_IMAGE_PIXELS = 26_214_400
#: the kinds of bad input counted: a message that is no Image (the node's), an image over
#: ``max_image_pixels``, one that does not decode or is no image, a mono frame for the
#: cluttered-frame search, a frame the detector failed on
DETECTOR_FAULTS = ('malformed', 'oversized', 'bad_image', 'no_colour', 'detector_failed',
                   'camera_info_mismatch')

Detector = Union[BallDetector, StreamSearch]
Note = Callable[[int, str], None]


def _log_note(level: int, text: str) -> None:
    _LOG.log(level, text)


@dataclass(frozen=True)
class RawFrame:
    """An image as a camera sends it (the fields of ``sensor_msgs/Image``), not decoded."""

    frame_id: str           #: the camera's optical frame
    width: int              #: [px]
    height: int             #: [px]
    encoding: str           #: a ROS encoding name (pp_vision.images.ENCODINGS)
    step: int               #: bytes per row
    data: Union[bytes, bytearray, memoryview, np.ndarray]


def appearance_for(ball: str) -> Optional[BallAppearance]:
    """The ball the ``ball`` parameter names: None (empty: the tracking colour detector),
    a preset (white, orange) or the BallAppearance of a `pp calibrate ball` file (a path
    relative to config/ or absolute); ValueError names the parameter and the file."""
    if not ball:
        return None
    if ball in PRESETS:
        return PRESETS[ball]
    try:
        return load_config(find_config_file(ball))
    except (FileNotFoundError, ValueError) as exc:
        raise ValueError(f'parameter ball: {exc}') from None


def detector_for(appearance: Optional[BallAppearance], config: DetectorConfig,
                 stream: StreamSettings) -> Detector:
    """The detector core for these settings: the tracking colour detector with ``config``
    when ``appearance`` is None, else the cluttered-frame search for it with ``stream``."""
    if appearance is None:
        return BallDetector(config)
    return StreamSearch(appearance, stream)


class DetectorCore:
    """One camera's frames through the detector (see the module doc). ``frames`` counts
    the frames detected, ``found`` those with the ball."""

    def __init__(self, config: DetectorConfig, stream: StreamSettings, ball: str = '',
                 max_image_pixels: int = MAX_IMAGE_PIXELS, on_note: Note = _log_note):
        self.ball = ball
        self.appearance = appearance_for(ball)
        self.config, self.stream = config, stream
        self.detector = detector_for(self.appearance, config, stream)
        self.max_image_pixels = int(max_image_pixels)
        self.on_note = on_note
        self.faults = FaultLog(DETECTOR_FAULTS)
        #: (width, height, frame id) of the camera's CameraInfo, when the node has one
        #: (its `camera_info_topic`): a frame of another size or camera is refused
        self.camera_info: Optional[Tuple[int, int, str]] = None
        self.frames = 0
        self.found = 0
        self._encodings = set()
        self._encoding: Optional[str] = None    # the encoding of the latest frame detected

    @property
    def description(self) -> str:
        """Which detector runs, in words."""
        if self.appearance is None:
            return 'the tracking colour detector'
        return (f'the cluttered-frame search for the {self.appearance.name} ball '
                f'({self.ball})')

    def configure(self, config: DetectorConfig, stream: StreamSettings) -> None:
        """New settings: a new detector (its track and background forgotten) if they
        differ from the present ones."""
        if (config, stream) != (self.config, self.stream):
            self.config, self.stream = config, stream
            self.detector = detector_for(self.appearance, config, stream)

    def reset(self) -> None:
        """Forget the track and the background (a video that starts again)."""
        self.detector.reset()

    def admit(self, frame: RawFrame) -> Optional[np.ndarray]:
        """The image of ``frame`` to detect in (BGR HxWx3 or mono HxW uint8), or None when
        it is refused (counted in ``faults``)."""
        where = frame.frame_id
        limit = self.max_image_pixels
        try:
            if frame.width * frame.height > limit:
                self.faults.add('oversized', f'image {where} rejected: width, height: '
                                f'{frame.width} x {frame.height} is more than '
                                f'max_image_pixels = {limit}')
                return None
        except TypeError as exc:
            self.faults.add('bad_image', f'image {where} rejected: {exc}')
            return None
        info = self.camera_info
        if info is not None and ((frame.width, frame.height) != info[:2]
                                 or (info[2] and frame.frame_id != info[2])):
            self.faults.add('camera_info_mismatch', f'image {where} rejected: '
                            f'{frame.width}x{frame.height} of {frame.frame_id!r} is not the '
                            f'{info[0]}x{info[1]} of {info[2]!r} its CameraInfo gives (another '
                            'camera mode than the calibrated one)')
            return None
        try:
            image = check_image(to_bgr(frame.data, frame.width, frame.height, frame.encoding,
                                       frame.step))
        except (TypeError, ValueError) as exc:
            self.faults.add('bad_image', f'image {where} rejected: {exc}')
            return None
        if image.ndim == 2 and self.appearance is not None:
            self.faults.add('no_colour', f'image {where} rejected: {frame.encoding} frames '
                            f'carry no colour, and parameter ball = {self.ball!r} needs '
                            f'colour or Bayer frames')
            return None
        if frame.encoding not in self._encodings:
            self._encodings.add(frame.encoding)
            if image.ndim == 2:
                c = self.config
                self.on_note(logging.WARNING, (
                    f'{frame.encoding} frames from {where}: brightness model only (ball '
                    f'brighter than detector.mono_threshold = {c.mono_threshold} DN, ramp '
                    f'{c.mono_ramp} DN; no colour, no background): send colour or Bayer '
                    f'frames unless the ball is the brightest thing in view'))
        if frame.encoding != self._encoding:
            # another encoding is another camera mode: the background and the track were
            # of the frames before (the detector resets itself on a new frame size)
            if self._encoding is not None:
                self.detector.reset()
                self.on_note(logging.INFO, f'frames from {where} now in {frame.encoding} '
                             f'(were {self._encoding}): detector reset')
            self._encoding = frame.encoding
        return image

    def detect(self, image: np.ndarray, frame_id: str) -> Optional[Detection]:
        """The detection in ``image`` (of camera frame ``frame_id``), or None when the
        detector fails on it (counted in ``faults``; the detector is reset)."""
        try:
            det = self.detector.detect(image)
        except (cv2.error, ValueError) as exc:
            self.detector.reset()
            self.faults.add('detector_failed', (
                f'image {frame_id} rejected: {image.shape[1]}x{image.shape[0]} frame: the '
                f'detector failed on it ({str(exc).strip()[-120:]}); detector reset'))
            return None
        self.frames += 1
        self.found += bool(det.found)
        return det


def annotate(image: np.ndarray, det: Detection) -> np.ndarray:
    """A BGR copy of ``image`` (BGR or mono) with the detection ``det`` drawn on it (the
    node's debug image)."""
    out = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image.copy()
    if det.found:
        c = (int(round(det.u)), int(round(det.v)))
        cv2.circle(out, c, max(3, int(round(det.radius * 2))), (0, 255, 0), 1)
        cv2.putText(out, f'{det.score:.2f}{" T" if det.tracked else ""}', (c[0] + 8, c[1] - 8),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 255, 0), 1)
    return out
