"""Ball calibration: learn one camera's :class:`BallAppearance` from a few labelled images,
and the config file that holds it.

Pure core (numpy, OpenCV and PyYAML, no rclpy). ``pp calibrate ball`` runs
:func:`calibrate` and :func:`save_config`; ``pp detect --config FILE`` runs
:func:`load_config`.

**Method.** In each labelled image a permissive search (:class:`pp_vision.search.candidates.
BallSearch` with the base appearance's colour spread four times wider, any radius from
``0.3`` to ``3`` times the base range and a low contrast floor) lists the candidates; the
best-scoring one whose centre lies inside the label box is that image's ball (an image
where none does is reported and skipped). From these samples:

* the colour Gaussian (Lab of the core): the posterior mean of a normal-inverse-Wishart
  prior centred on the base appearance's colour and covariance worth
  :data:`PRIOR_WEIGHT` samples (mean ``(k0 m0 + n x)/(k0 + n)``, covariance
  ``(k0 S0 + scatter + k0 n/(k0 + n) (x - m0)(x - m0)^T) / (k0 + n)``), so five samples
  move the colour model towards this camera's ball without collapsing its spread;
* the radius range: the log-radii's mean ``m`` and spread ``s`` (at least
  :data:`MIN_LOG_RADIUS_SPREAD`, the spread of a ball at one distance under varying blur),
  ``exp(m -+ 2.5 s)``: a camera sees the ball nearer and farther than in five frames;
* the coarse factor of the search: the base's, halved while the permissive search finds
  the ball in fewer than half the images (a camera that sees the ball smaller), and at
  most the smallest radius over :data:`COARSE_PER_RADIUS`;

The ball colour of the unmixing (``ball_bgr``) stays the base's: it only sets the
direction towards a bright ball; the colour Gaussian judges the colour.

**Config file** (YAML; JSON is YAML too, so a JSON file reads as well)::

    ball:                       # a BallAppearance; keys left out keep the named preset's
      name: calibrated
      ball_bgr: [224.0, 229.0, 233.0]
      lab_mean: [222.0, 128.0, 141.0]
      lab_cov: [...]            # 9 values, row-major
      min_radius: 6.5
      max_radius: 15.0
      ...
    calibration:                # what it was made from (informative, not read back)
      images: [...]
      samples: 5

A file with only ``ball: {name: orange}`` is the orange preset.

**Score weights** (:func:`fit_score_weights`, offline, not part of ``pp calibrate ball``):
the exponents of the search's score terms and the weight of its full-resolution fit
(:data:`pp_vision.search.candidates.TERM_EXPONENTS`,
:data:`~pp_vision.search.candidates.FIT_WEIGHT`) are a conditional logit: over the best candidates
of each labelled image, ``P(candidate j is the ball) = exp(s_j) / sum_k exp(s_k)`` with ``s =
sum_i w_i log(term_i) + w_fit R^2``, maximised with a ridge penalty, then scaled so that the
colour's exponent is 1. Fitted on the even frames of the real development set (docs/VISION.md);
five images are too few.
"""

from dataclasses import dataclass, replace
import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import yaml

from pp_vision.search.candidates import BallSearch, Candidate, FIT_CANDIDATES
from pp_vision.search.presets import appearance_from_dict, appearance_to_dict, BallAppearance

#: Samples' worth of the base appearance's colour covariance in the calibrated one.
PRIOR_WEIGHT = 8.0
#: Least spread of the log-radius [-]: about +-15 % of radius from blur and distance.
MIN_LOG_RADIUS_SPREAD = 0.15
#: Half-width of the radius range in log-radius spreads.
RADIUS_SPREADS = 2.5

#: Least measured radius over the coarse factor of the search (``coarse_factor`` help).
COARSE_PER_RADIUS = 1.2

#: Ridge penalty of :func:`fit_score_weights` (on the unscaled logit weights).
SCORE_RIDGE = 1.0

#: One labelled image: the BGR frame and its label box (u, v, width, height) [px].
Labelled = Tuple[np.ndarray, Tuple[float, float, float, float]]


@dataclass
class CalibrationResult:
    """The calibrated appearance and what it came from."""

    appearance: BallAppearance
    samples: List[Candidate]
    used: List[int]                 # indices of the images that gave a sample
    skipped: List[int]              # indices of the images where no candidate was in the box


def permissive(base: BallAppearance) -> BallAppearance:
    """The wide search that finds the ball candidates of the labelled images."""
    cov = tuple(16.0 * float(x) for x in base.lab_cov)
    return replace(base, lab_cov=cov, min_radius=max(0.3 * base.min_radius,
                                                     COARSE_PER_RADIUS * base.coarse_factor),
                   max_radius=3.0 * base.max_radius, min_contrast=0.5 * base.min_contrast,
                   max_streak_ratio=2.0 * base.max_streak_ratio, min_score=0.0)


def in_box(u: float, v: float, box: Sequence[float]) -> bool:
    """(u, v) inside the label box (centre u, v, width, height)."""
    bu, bv, bw, bh = box
    return abs(u - bu) <= 0.5 * bw and abs(v - bv) <= 0.5 * bh


def ball_sample(search: BallSearch, image: np.ndarray,
                box: Sequence[float]) -> Optional[Candidate]:
    """The best-scoring candidate of ``image`` inside ``box``, or None."""
    search.detect(image)
    for cand in search.candidates:
        if cand.score > 0.0 and in_box(cand.u, cand.v, box):
            return cand
    return None


def calibrate(images: Sequence[Labelled], base: BallAppearance) -> CalibrationResult:
    """Learn the ball's colour and radius range from labelled images (module docstring).

    ValueError when fewer than two images give a sample.
    """
    factor = int(base.coarse_factor)
    while True:
        search = BallSearch(permissive(replace(base, coarse_factor=factor)), learned=False)
        samples, used, skipped = [], [], []
        for k, (img, box) in enumerate(images):
            cand = ball_sample(search, img, box)
            if cand is None:
                skipped.append(k)
            else:
                samples.append(cand)
                used.append(k)
        # a ball too small for the base's coarse search: search finer
        if 2 * len(samples) >= len(images) or factor == 1:
            break
        factor //= 2
    if len(samples) < 2:
        raise ValueError(f'calibration: the ball was found inside the label box in '
                         f'{len(samples)} of {len(images)} images; need at least 2')
    lab = np.array([c.lab for c in samples])
    n = len(samples)
    xbar = lab.mean(axis=0)
    mu0 = np.asarray(base.lab_mean, np.float64)
    k0 = PRIOR_WEIGHT
    mean = (k0 * mu0 + n * xbar) / (k0 + n)
    scatter = (lab - xbar).T @ (lab - xbar) + k0 * n / (k0 + n) * np.outer(xbar - mu0,
                                                                           xbar - mu0)
    prior = np.asarray(base.lab_cov, np.float64).reshape(3, 3)
    cov = (k0 * prior + scatter) / (k0 + n)
    cov = 0.5 * (cov + cov.T)
    logr = np.log([c.radius for c in samples])
    spread = max(float(logr.std(ddof=1)), MIN_LOG_RADIUS_SPREAD)
    lo = math.exp(float(logr.mean()) - RADIUS_SPREADS * spread)
    hi = math.exp(float(logr.mean()) + RADIUS_SPREADS * spread)
    # the coarsest search (at most the base's) that still sees the smallest ball
    factor = max(1, min(int(base.coarse_factor), int(lo / COARSE_PER_RADIUS)))
    lo = max(lo, COARSE_PER_RADIUS * factor)
    app = replace(base, name='calibrated', lab_mean=tuple(float(round(x, 2)) for x in mean),
                  lab_cov=tuple(float(round(x, 3)) for x in cov.ravel()),
                  min_radius=round(lo, 2), max_radius=round(max(hi, lo + 1.0), 2),
                  coarse_factor=factor)
    return CalibrationResult(app, samples, used, skipped)


def save_config(path: Union[str, Path], app: BallAppearance,
                info: Optional[Dict[str, Any]] = None) -> None:
    """Write the config file (module docstring) with ``app`` and the ``calibration`` info."""
    doc: Dict[str, Any] = {'ball': appearance_to_dict(app)}
    if info:
        doc['calibration'] = info
    text = ('# ball appearance for pp detect --config (pp_vision.search.ball_calibration)\n'
            + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    Path(path).write_text(text)


def load_config(path: Union[str, Path]) -> BallAppearance:
    """The :class:`BallAppearance` of a config file; ValueError names the file and key."""
    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f'{p}: no such config file') from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f'{p}: not a readable YAML/JSON file ({first})') from exc
    if not isinstance(doc, dict) or 'ball' not in doc:
        raise ValueError(f'{p}: expected a mapping with a "ball" key')
    try:
        return appearance_from_dict(doc['ball'], 'ball')
    except ValueError as exc:
        raise ValueError(f'{p}: {exc}') from exc


def _logit_features(cand: Candidate) -> List[float]:
    """log of the five score terms (floored at 1e-3) and the fit's R^2."""
    return [math.log(x + 1e-3) for x in cand.terms] + [cand.fit]


def fit_score_weights(images: Sequence[Labelled], base: BallAppearance,
                      ridge: float = SCORE_RIDGE, iterations: int = 30
                      ) -> Tuple[Tuple[float, ...], float]:
    """Score exponents and fit weight from labelled images (module docstring).

    Each image's best ``2 * FIT_CANDIDATES`` candidates (all of the best
    ``FIT_CANDIDATES`` fitted: ``min_score`` 0) are one choice set; an image with none of
    them inside its box is left out. Newton steps on the ridge-penalised conditional
    log-likelihood. Returns (the five exponents over the colour's, the fit weight over the
    colour's). ValueError when fewer than two images have the ball among the candidates.
    """
    search = BallSearch(replace(base, min_score=0.0), learned=False)
    sets = []
    for img, box in images:
        search.detect(img)
        cands = search.candidates[:2 * FIT_CANDIDATES]
        y = np.array([in_box(c.u, c.v, box) for c in cands])
        if y.any():
            sets.append((np.array([_logit_features(c) for c in cands]), int(y.argmax())))
    if len(sets) < 2:
        raise ValueError(f'score weights: the ball is among the candidates of {len(sets)} '
                         f'of {len(images)} images; need at least 2')
    w = np.zeros(6)
    for _ in range(iterations):
        grad, hess = ridge * w, ridge * np.eye(6)
        for x, j in sets:
            s = x @ w
            p = np.exp(s - s.max())
            p /= p.sum()
            mean = p @ x
            grad -= x[j] - mean
            hess += (x * p[:, None]).T @ x - np.outer(mean, mean)
        step = np.linalg.solve(hess, grad)
        w -= step
        if float(np.abs(step).max()) < 1e-8:
            break
    if w[0] <= 0.0:
        raise ValueError('score weights: the colour term does not separate the ball')
    return tuple(float(x) for x in w[:5] / w[0]), float(w[5] / w[0])
