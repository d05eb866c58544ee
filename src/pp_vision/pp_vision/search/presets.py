"""Ball appearance as configuration: :class:`BallAppearance` and the white and orange presets.

Pure core (stdlib only). A :class:`BallAppearance` is everything the cluttered-frame search
(:mod:`pp_vision.search.candidates`) needs to know about one camera's ball: its colour (the colour
the background unmixing mixes towards, and a Gaussian in CIE Lab of the colour of the
blob's core, as OpenCV's 8-bit Lab: L, a, b in 0-255, a = b = 128 neutral), the radius
range the search measures on that camera, and the limits of the shape and contrast terms
of the score. The presets are starting points for any camera; ``pp calibrate ball``
(:mod:`pp_vision.search.ball_calibration`) learns the colour and the radius range of one camera
from a few labelled images.

Radii here are the ones the search measures: from the second moments of the ball's
coverage across its blur streak, on the full-resolution image [px]; a motion-blurred ball
with soft edges measures somewhat smaller than its outline.
"""

from dataclasses import asdict, dataclass, field, fields, replace
import math
from typing import Any, Dict, Mapping, Tuple

from pp_vision.detector_config import DetectorConfig


def _field(default: Any, doc: str) -> Any:
    return field(default=default, metadata={'doc': doc})


@dataclass(frozen=True)
class BallAppearance:
    """What the ball looks like on one camera, for
    :class:`pp_vision.search.candidates.BallSearch`."""

    name: str = _field('white', 'where it comes from: a preset name or "calibrated"')
    ball_bgr: Tuple[float, float, float] = _field(
        (225.0, 232.0, 238.0), 'the lit ball colour [BGR, DN] the unmixing mixes towards')
    lab_mean: Tuple[float, float, float] = _field(
        (221.9, 128.4, 138.1), 'mean colour of the blob core (L as seen, a and b unmixed '
        'from the local background), OpenCV 8-bit Lab')
    lab_cov: Tuple[float, ...] = _field(
        (52.0, 0.0, 0.0, 0.0, 18.0, 0.0, 0.0, 0.0, 351.0),
        'covariance of the core colour (row-major 3x3, Lab DN^2)')
    min_radius: float = _field(7.0, 'smallest ball radius the search accepts [px]')
    max_radius: float = _field(13.0, 'largest ball radius the search accepts [px]')
    radius_margin: float = _field(
        0.25, 'the radius term falls to 0 this share of the range outside it')
    max_streak_ratio: float = _field(
        5.0, 'longest motion-blur streak over the measured radius')
    min_fill: float = _field(0.4, 'least mean coverage of the fitted streak (stadium)')
    max_fill: float = _field(1.05, 'most mean coverage of the fitted streak')
    min_contrast: float = _field(
        60.0, 'RMS colour difference of the blob from its local background below which '
        'the contrast term falls off [DN]')
    max_ring_weight: float = _field(
        0.2, 'mean coverage in the ring around the blob above which the isolation term '
        'falls off (a blob that is part of a larger bright area)')
    pixel_gate: float = _field(
        15.0, 'RMS per channel a pixel must differ from its local background to get '
        'coverage [DN] (sensor noise, compression)')
    coarse_factor: int = _field(
        4, 'downsampling of the search (area average); keep min_radius above about '
        '1.2 times it')
    min_score: float = _field(0.15, 'detections scoring below are reported as not found')
    learned_model: str = _field(
        'ball_heatmap', 'the learned cue (pp_vision.search.learned_cue): a model name under '
        'config/models or a path; empty: hand-made cues only')
    learned_sure: float = _field(
        0.6, 'a full-frame search whose best hand-made score reaches this, with the next '
        'below half of it, is sure: the learned cue is not run (1: never sure)')
    learned_weight: float = _field(
        0.5, 'share of the learned probability in the score of a candidate: score = '
        'max(hand, learned_floor) ** (1 - w) * learned ** w')
    learned_min_score: float = _field(
        0.35, 'detections whose score the learned cue weighed in need this score (the '
        'product is on another scale than the hand-made score, which needs min_score)')
    learned_floor: float = _field(
        0.2, 'least hand-made score in that product: a ball the hand-made cues score low '
        '(or have no candidate for) is carried by the learned cue alone')

    def __post_init__(self) -> None:
        """Check ranges; ValueError names the field."""
        for key in ('ball_bgr', 'lab_mean'):
            val = getattr(self, key)
            if len(val) != 3 or not all(0.0 <= float(x) <= 255.0 for x in val):
                raise ValueError(f'{key}: expected three values in 0-255, got {val!r}')
        cov = self.lab_cov
        if len(cov) != 9 or not all(math.isfinite(float(x)) for x in cov):
            raise ValueError(f'lab_cov: expected 9 finite values (row-major 3x3), got {cov!r}')
        if not _positive_definite(cov):
            raise ValueError('lab_cov: must be symmetric positive definite')
        checks = {
            'min_radius': self.min_radius > 0.0,
            'max_radius': self.max_radius > self.min_radius,
            'radius_margin': self.radius_margin > 0.0,
            'max_streak_ratio': self.max_streak_ratio > 0.0,
            'min_fill': 0.0 < self.min_fill < self.max_fill,
            'min_contrast': self.min_contrast > 0.0,
            'max_ring_weight': 0.0 < self.max_ring_weight < 1.0,
            'pixel_gate': self.pixel_gate >= 0.0,
            'coarse_factor': int(self.coarse_factor) >= 1,
            'min_score': 0.0 <= self.min_score < 1.0,
            'learned_sure': 0.0 < self.learned_sure <= 1.0,
            'learned_weight': 0.0 <= self.learned_weight <= 1.0,
            'learned_floor': 0.0 <= self.learned_floor <= 1.0,
            'learned_min_score': 0.0 <= self.learned_min_score < 1.0,
        }
        for key, ok in checks.items():
            if not ok:
                raise ValueError(f'{key}: out of range, got {getattr(self, key)!r}')


def _positive_definite(cov: Tuple[float, ...]) -> bool:
    """A symmetric 3x3 (row-major) with positive leading minors."""
    m = [[float(cov[3 * i + j]) for j in range(3)] for i in range(3)]
    if any(abs(m[i][j] - m[j][i]) > 1e-6 * (1.0 + abs(m[i][j])) for i in range(3)
           for j in range(3)):
        return False
    d1 = m[0][0]
    d2 = m[0][0] * m[1][1] - m[0][1] * m[1][0]
    d3 = (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
          - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
          + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))
    return d1 > 0.0 and d2 > 0.0 and d3 > 0.0


#: The presets. White: a lit white (slightly warm) ball, the common colour: the colour is
#: the mean and twice the spread of the ball cores of the even frames of the real
#: development set (L as seen, a and b unmixed from the background), the radius range
#: 7-13 px suits a 1920x1080 camera a few metres from the table (docs/VISION.md, "Real
#: frames"); calibrate for another camera. Orange: paper 000's orange ball (DetectorConfig's
#: ``ball_bgr``, Lab about (163, 175, 200) lit, darker when shaded), the same ranges, without
#: the learned cue: the network finds balls of any light colour (a white ball would pass
#: for the orange one), and it was validated on white real balls only.
PRESETS: Dict[str, BallAppearance] = {
    'white': BallAppearance(),
    'orange': BallAppearance(
        name='orange', ball_bgr=(0.0, 115.0, 250.0), lab_mean=(155.0, 170.0, 192.0),
        lab_cov=(400.0, 0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 144.0), learned_model=''),
}


def preset(name: str) -> BallAppearance:
    """The preset ``name``; ValueError lists the known ones."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f'preset {name!r}: unknown, expected one of '
                         f'{", ".join(sorted(PRESETS))}') from None


def detector_config(name: str) -> DetectorConfig:
    """The tracking detector's settings (:class:`DetectorConfig`) for a preset's ball.

    Orange is the default configuration. White is an HSV box of bright, unsaturated pixels
    with the white ball colour for the background unmixing (the detector node's colour
    fallback weighs by saturation, so for a white ball it relies on the background model).
    """
    preset(name)
    if name == 'orange':
        return DetectorConfig()
    return DetectorConfig(hsv_lower=(0, 0, 180), hsv_upper=(179, 60, 255),
                          coarse_min_saturation=0, saturation_ramp=(0, 1),
                          ball_bgr=(225, 232, 238))


def appearance_to_dict(app: BallAppearance) -> Dict[str, Any]:
    """Plain types (lists for tuples), for a YAML or JSON file."""
    out = asdict(app)
    for key, val in out.items():
        if isinstance(val, tuple):
            out[key] = [float(x) for x in val]
    return out


def appearance_from_dict(data: Mapping[str, Any], where: str = 'ball') -> BallAppearance:
    """A :class:`BallAppearance` from a mapping; missing keys keep the preset named by
    ``name`` (default white); ValueError names the key (``where`` prefixes it)."""
    if not isinstance(data, Mapping):
        raise ValueError(f'{where}: expected a mapping, got {type(data).__name__}')
    known = {f.name: f for f in fields(BallAppearance)}
    for key in data:
        if key not in known:
            raise ValueError(f'{where}.{key}: unknown key (known: {", ".join(known)})')
    base = PRESETS.get(str(data.get('name', 'white')), PRESETS['white'])
    values: Dict[str, Any] = {}
    for key, val in data.items():
        default = getattr(base, key)
        try:
            if isinstance(default, tuple):
                values[key] = tuple(float(x) for x in val)
            elif isinstance(default, str):
                values[key] = str(val)
            elif isinstance(default, int):
                if float(val) != int(val):
                    raise ValueError
                values[key] = int(val)
            else:
                values[key] = float(val)
        except (TypeError, ValueError):
            raise ValueError(f'{where}.{key}: expected {type(default).__name__}, '
                             f'got {val!r}') from None
    try:
        return replace(base, **values)
    except ValueError as exc:
        raise ValueError(f'{where}.{exc}') from exc
