"""Settings of the ball detector: :class:`DetectorConfig` and its scaling to other resolutions.

Pure core (stdlib only). Used by :class:`pp_vision.detector.BallDetector`,
:func:`pp_vision.naive.detect_naive` and, as ``detector.<field>`` ROS parameters, by the
detector node and pp_sim's camera node (:data:`pp_vision.adapters.DETECTOR_PARAM_PREFIX`).
"""

from dataclasses import dataclass, field, replace
from typing import Any, Tuple


def _field(default: Any, doc: str) -> Any:
    """A dataclass field with its description (``metadata['doc']``, for ROS parameters)."""
    return field(default=default, metadata={'doc': doc})


@dataclass(frozen=True)
class DetectorConfig:
    """Settings of :class:`BallDetector` and :func:`detect_naive`.

    Lengths are pixels of the image the detector is given; the defaults suit paper 000's
    1280x1024 cameras (ball radius about 5-13 px, streaks up to about 20 px). For other
    resolutions use :meth:`scaled` (e.g. ``DetectorConfig().scaled(0.5)`` for 640x512).
    Each field's description is in its ``metadata['doc']``.
    """

    # colour model
    hsv_lower: Tuple[int, int, int] = _field(
        (8, 100, 50), 'lower corner of the ball colour box, OpenCV HSV (H 0-179); defaults '
        'match the orange ball (H about 14) and exclude red-orange (H about 5) and skin '
        '(S below 135); hsv_lower[0] > hsv_upper[0] wraps the hue through 0')
    hsv_upper: Tuple[int, int, int] = _field(
        (24, 255, 255), 'upper corner of the ball colour box, OpenCV HSV')
    coarse_min_saturation: int = _field(
        140, 'stricter saturation floor of the coarse full-frame search')
    saturation_ramp: Tuple[int, int] = _field(
        (100, 200), 'saturation (S0, S1) of the colour weight: 0 at S0, 1 from S1 on')
    ball_bgr: Tuple[int, int, int] = _field(
        (0, 115, 250), 'ball colour [BGR]; its direction is projected out by the background '
        'unmixing')
    mono_threshold: int = _field(180, 'mono8 images: the ball is brighter than this [DN]')
    mono_ramp: int = _field(40, 'mono8 images: width of the brightness weight ramp [DN]')
    # blob model
    min_radius: float = _field(3.5, 'smallest ball radius accepted [px]')
    max_radius: float = _field(16.0, 'largest ball radius accepted [px]')
    max_streak_ratio: float = _field(
        3.5, 'longest motion-blur streak over the radius (speed x exposure / ball radius: '
        '20 m/s x 2 ms / 20 mm = 2)')
    min_fill: float = _field(0.6, 'least share of the fitted streak area the weight fills')
    max_fill: float = _field(1.25, 'most share of the fitted streak area the weight fills')
    min_score: float = _field(0.5, 'detections scoring below are reported as not found')
    radius_change: float = _field(
        0.35, 'relative radius change tolerated between tracked frames')
    # search and tracking
    coarse_factor: int = _field(
        4, 'subsampling of the full-frame search; keep min_radius above about 0.8 times it')
    max_candidates: int = _field(
        8, 'coarse components measured at full resolution per search, largest first')
    roi_size: int = _field(24, 'smallest side of the tracking window [px]')
    roi_radius_factor: float = _field(1.0, 'tracking window half-side per ball radius')
    roi_motion_factor: float = _field(
        0.25, 'tracking window half-side per pixel of predicted motion')
    roi_margin: int = _field(6, 'extra tracking window half-side [px] (prediction errors)')
    roi_unknown_motion: float = _field(
        40.0, 'motion allowed for while the velocity is unknown (one detection) [px/frame]')
    roi_retry_factor: float = _field(
        2.5, 'a tracking window without the ball is retried this many times larger')
    max_coast: int = _field(3, 'frames the track is predicted on without a detection')
    # background model (colour images)
    background: bool = _field(
        True, 'keep a background image for the unmixing weight and the coarse gate')
    bg_gate: float = _field(
        64.0, 'squared colour difference from the background under which a pixel gets no '
        'weight [DN^2]')
    bg_coarse_gate: float = _field(
        30.0, 'summed absolute difference from the background a coarse sample must exceed '
        '[DN]')
    bg_min_contrast: float = _field(
        100.0, 'floor of |u|^2, the background colour orthogonal to the ball colour [DN^2]; '
        'keeps the unmixing finite over ball-coloured or black background')
    alpha_saturation: float = _field(0.5, 'coverage at which the unmixing weight reaches 1')
    bg_refresh_interval: int = _field(
        25, 'frames between refreshes of the background around the ball (0: only fill in '
        'unknown pixels)')
    highlight_correction: bool = _field(
        True, 'also weigh the ball-colour amount (the specular highlight lowers coverage)')
    min_shading: float = _field(
        0.0, 'background unmixing: least shading L of the ball colour a covered pixel must '
        'show (a dark thing moving over a lighter background reads as coverage with L near '
        '0); 0: off')
    bg_gain_compensation: bool = _field(
        False, "estimate each frame's exposure against the background (median ratio on a "
        'sparse grid) and compare at that exposure (auto-exposure, drifting light)')
    bg_roll_rows: int = _field(
        0, 'rows of the background refreshed from each search frame (not tracking ones) in '
        'turn, outside the ball '
        '(people who moved, what they uncovered); 0: off')
    static_track_frames: int = _field(
        0, 'a track that stays within static_track_px for this many frames is a static '
        'thing: it is taken into the background and dropped; 0: off')
    static_track_px: float = _field(1.5, 'largest motion of a static track [px]')
    max_context_ratio: float = _field(
        0.0, 'a search candidate lying in a ball-coloured area (the colour mask, not gated '
        'by the background, within one candidate size around it) more than this many times '
        'its own area is dropped: part of a static object a moving one uncovered; 0: off')
    max_colour_residual: float = _field(
        0.0, 'background unmixing: a pixel whose difference from the background leaves the '
        'plane of the background and the ball colour by more than this share of it gets no '
        'weight (not the ball over that background: a person over a stale one); 0: off')
    brightness_saturation: float = _field(
        0.0, 'background unmixing: a pixel brighter than the background along the ball '
        'colour by this much [DN] gets full weight, however shaded (a white ball over a grey '
        'floor, whose colour is along the ball colour: the unmixing cannot tell coverage from '
        'shading there); 0: off')
    min_motion_px: float = _field(
        0.0, 'a fixed camera: a search candidate found within this distance [px] of where '
        'it was in the previous frame (the same window measured there), or a new track '
        'whose second detection moved less, is a static or slow thing (an uncovered '
        'fragment, a person), not a ball in flight; 0: off')
    learned_model: str = _field(
        '', 'the learned cue (pp_vision.search.learned_cue: a model name under config/models or a '
        'path) for full-frame searches with colour candidates none of which is sure; '
        'empty: off (tracking never runs it)')
    learned_factor: int = _field(
        2, 'the learned cue sees the frame area-averaged by this factor (keep the ball '
        'radius there within 1.2-10 px)')
    learned_sure: float = _field(
        0.8, 'a full-frame search whose best blob scores this is sure: no learned cue (1: '
        'never sure)')
    learned_weight: float = _field(
        0.5, 'share of the learned probability p in the score of a searched blob: '
        'score ** (1 - w) * p ** w')
    learned_min_prob: float = _field(
        0.2, 'learned peaks below this probability are not measured')
    # naive pipeline (paper 000)
    blur_ksize: int = _field(5, 'naive pipeline: Gaussian kernel side (odd)')
    morph_ksize: int = _field(3, 'naive pipeline: erosion and dilation square kernel side')

    def __post_init__(self) -> None:
        """Check ranges; ValueError names the field."""
        for key in ('hsv_lower', 'hsv_upper', 'ball_bgr'):
            val = getattr(self, key)
            top = 179 if key != 'ball_bgr' else 255
            if len(val) != 3 or not all(0 <= int(x) <= 255 for x in val) or (
                    key != 'ball_bgr' and not 0 <= int(val[0]) <= top):
                raise ValueError(f'{key}: expected three values in range, got {val!r}')
        if len(self.saturation_ramp) != 2 or not (
                0 <= self.saturation_ramp[0] < self.saturation_ramp[1] <= 255):
            raise ValueError(f'saturation_ramp: expected 0 <= S0 < S1 <= 255, got '
                             f'{self.saturation_ramp!r}')
        checks = {
            'mono_threshold': 0 <= self.mono_threshold <= 254,
            'mono_ramp': self.mono_ramp >= 1,
            'min_radius': self.min_radius > 0.0,
            'max_radius': self.max_radius > self.min_radius,
            'learned_factor': int(self.learned_factor) >= 1,
            'learned_sure': 0.0 < self.learned_sure <= 1.0,
            'learned_weight': 0.0 <= self.learned_weight <= 1.0,
            'learned_min_prob': 0.0 < self.learned_min_prob < 1.0,
            'max_streak_ratio': self.max_streak_ratio >= 0.0,
            'min_fill': 0.0 <= self.min_fill < self.max_fill,
            'min_score': 0.0 <= self.min_score < 1.0,
            'radius_change': self.radius_change > 0.0,
            'coarse_factor': int(self.coarse_factor) >= 1,
            'max_candidates': int(self.max_candidates) >= 1,
            'roi_size': int(self.roi_size) >= 8,
            'roi_radius_factor': self.roi_radius_factor >= 1.0,
            'roi_motion_factor': self.roi_motion_factor >= 0.0,
            'roi_margin': self.roi_margin >= 0,
            'roi_unknown_motion': self.roi_unknown_motion >= 0.0,
            'roi_retry_factor': self.roi_retry_factor >= 1.0,
            'max_coast': int(self.max_coast) >= 0,
            'bg_gate': self.bg_gate >= 0.0,
            'bg_coarse_gate': self.bg_coarse_gate >= 0.0,
            'bg_min_contrast': self.bg_min_contrast > 0.0,
            'alpha_saturation': 0.0 < self.alpha_saturation <= 1.0,
            'bg_refresh_interval': int(self.bg_refresh_interval) >= 0,
            'bg_roll_rows': int(self.bg_roll_rows) >= 0,
            'static_track_frames': int(self.static_track_frames) >= 0,
            'static_track_px': self.static_track_px >= 0.0,
            'max_context_ratio': self.max_context_ratio >= 0.0,
            'min_shading': 0.0 <= self.min_shading <= 1.0,
            'min_motion_px': self.min_motion_px >= 0.0,
            'brightness_saturation': self.brightness_saturation >= 0.0,
            'max_colour_residual': 0.0 <= self.max_colour_residual <= 1.0,
            'blur_ksize': int(self.blur_ksize) >= 1 and int(self.blur_ksize) % 2 == 1,
            'morph_ksize': int(self.morph_ksize) >= 1,
        }
        for key, ok in checks.items():
            if not ok:
                raise ValueError(f'{key}: out of range, got {getattr(self, key)!r}')
        if not any(self.ball_bgr):
            raise ValueError('ball_bgr: must not be black')

    def scaled(self, scale: float) -> 'DetectorConfig':
        """The same detector for images ``scale`` times the size (e.g. 0.5 for 640x512)."""
        if not scale > 0.0:
            raise ValueError(f'scale: must be > 0, got {scale!r}')
        coarse = max(1, int(round(self.coarse_factor * scale)))
        return replace(self, min_radius=self.min_radius * scale,
                       max_radius=self.max_radius * scale,
                       roi_size=max(8, int(round(self.roi_size * scale))),
                       roi_margin=int(round(self.roi_margin * scale)),
                       roi_unknown_motion=self.roi_unknown_motion * scale,
                       coarse_factor=coarse,
                       learned_factor=max(1, int(round(self.learned_factor * scale))),
                       bg_roll_rows=max(1, int(round(self.bg_roll_rows * scale)))
                       if self.bg_roll_rows else 0,
                       static_track_px=self.static_track_px * scale,
                       min_motion_px=self.min_motion_px * scale)
