"""The learned ball cue: a small heatmap network run with OpenCV's ``cv2.dnn``.

Pure core (numpy and OpenCV, no rclpy, no torch). The network (trained with torch by
:mod:`pp_vision.search.learned_train`, ``pp train detector``, exported to ONNX) takes a frame
already area-averaged to the search's resolution (:meth:`pp_vision.search.candidates.BallSearch.
shrink`, ``coarse_factor`` 4 on a 1920x1080 camera) and gives, at half that resolution, the
probability that each pixel is a ball's centre. It is one more cue of the cluttered-frame
search, not a replacement: the search runs it only where the hand-made cues are unsure
(:class:`pp_vision.search.candidates.BallSearch`), its peaks are measured at full resolution like
any candidate, and the probability at a candidate weighs into that candidate's score.

**Model file**: ``NAME.onnx`` (input ``x``: 1x3xHxW float32, BGR scaled to [-0.5, 0.5],
H and W multiples of 4; output: 1x1x(H/2)x(W/2) logits; output pixel (i, j) is centred on
input pixel (2 i, 2 j)) beside ``NAME.json``: its metadata (format :data:`FORMAT`, the
data seeds, sizes and validation figures of its training).

Pixel convention: the centre of the top-left pixel is (0, 0), ``u`` right, ``v`` down.
"""

import json
import math
from pathlib import Path
import time
from typing import Dict, List, Optional, Tuple, Union

import cv2
import numpy as np

from pp_common.config import config_path

#: The model format this module reads.
FORMAT = 'pp-ball-heatmap/1'
#: The shipped model: ``config/models/ball_heatmap.onnx`` and its ``.json``.
DEFAULT_MODEL = 'ball_heatmap'
#: Input sides are padded (reflected) up to a multiple of this.
STRIDE = 4
#: Output resolution over input resolution.
OUT_SCALE = 2


def model_paths(model: Union[str, Path]) -> Tuple[Path, Path]:
    """(onnx, json) of a model name under ``config/models`` or a path (with or without the
    ``.onnx`` suffix)."""
    p = Path(model)
    if p.suffix == '.onnx':
        p = p.with_suffix('')
    if not p.is_absolute() and len(p.parts) == 1:
        p = config_path(Path('models') / p)
    return p.with_suffix('.onnx'), p.with_suffix('.json')


class LearnedCue:
    """The heatmap network of one model file; see the module docstring.

    ``calls`` and ``seconds`` count the network's runs and their time (the cost the
    benchmarks report).
    """

    def __init__(self, model: Union[str, Path] = DEFAULT_MODEL) -> None:
        """Load ``model``; ValueError (one line naming the file) when it is missing or not a
        model of :data:`FORMAT`."""
        onnx, meta_path = model_paths(model)
        if not onnx.is_file() or not meta_path.is_file():
            raise ValueError(f'learned model {onnx}: no such file (or its .json is missing); '
                             'pp train detector writes it')
        try:
            meta = json.loads(meta_path.read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f'learned model {meta_path}: not JSON ({exc})') from None
        if not isinstance(meta, dict) or meta.get('format') != FORMAT:
            raise ValueError(f'learned model {meta_path}: expected format {FORMAT!r}, got '
                             f'{meta.get("format") if isinstance(meta, dict) else meta!r}')
        try:
            self._net = cv2.dnn.readNetFromONNX(str(onnx))
        except cv2.error as exc:
            raise ValueError(f'learned model {onnx}: OpenCV cannot read it '
                             f'({str(exc).strip().splitlines()[-1]})') from None
        self.path = onnx
        self.meta: Dict[str, object] = meta
        self.calls = 0
        self.seconds = 0.0

    def heatmap(self, small: np.ndarray) -> np.ndarray:
        """Ball-centre probability of ``small`` (HxWx3 BGR uint8, the search's resolution)
        at half its resolution: ((H + 1) // 2, (W + 1) // 2) float32 in [0, 1]."""
        if small.ndim != 3 or small.shape[2] != 3:
            raise ValueError(f'learned cue: expected an HxWx3 BGR image, got {small.shape}')
        t0 = time.perf_counter()
        H, W = small.shape[:2]
        ph, pw = -H % STRIDE, -W % STRIDE
        img = small
        if ph or pw:
            img = cv2.copyMakeBorder(small, 0, ph, 0, pw, cv2.BORDER_REFLECT_101)
        blob = cv2.dnn.blobFromImage(img, 1.0 / 255.0, mean=(127.5, 127.5, 127.5))
        self._net.setInput(blob)
        logits = self._net.forward()[0, 0]
        heat = 1.0 / (1.0 + np.exp(-np.clip(logits, -30.0, 30.0)))
        heat = heat[:(H + 1) // 2, :(W + 1) // 2].astype(np.float32)
        self.calls += 1
        self.seconds += time.perf_counter() - t0
        return heat

    @staticmethod
    def peaks(heat: np.ndarray, count: int = 5, min_prob: float = 0.05
              ) -> List[Tuple[float, float, float]]:
        """The ``count`` highest local maxima of ``heat`` at ``min_prob`` or more, as
        (u, v, probability) in the pixels of the network's input (subpixel: the
        probability-weighted centroid of the 3x3 around each maximum)."""
        peak = (heat >= cv2.dilate(heat, np.ones((3, 3), np.uint8))) & (heat >= min_prob)
        ys, xs = np.nonzero(peak)
        if ys.size == 0:
            return []
        order = np.argsort(-heat[ys, xs])[:count]
        H, W = heat.shape
        out = []
        for k in order:
            y, x = int(ys[k]), int(xs[k])
            y0, y1, x0, x1 = max(y - 1, 0), min(y + 2, H), max(x - 1, 0), min(x + 2, W)
            w = heat[y0:y1, x0:x1].astype(np.float64)
            gy, gx = np.mgrid[y0:y1, x0:x1]
            s = float(w.sum())
            cy, cx = float((w * gy).sum()) / s, float((w * gx).sum()) / s
            out.append((OUT_SCALE * cx, OUT_SCALE * cy, float(heat[y, x])))
        return out

    @staticmethod
    def prob_at(heat: np.ndarray, u: float, v: float, reach: float) -> float:
        """The highest probability of ``heat`` within ``reach`` input pixels of (u, v) (input
        pixels, as :meth:`peaks`)."""
        H, W = heat.shape
        r = max(reach / OUT_SCALE, 1.0)
        cx, cy = u / OUT_SCALE, v / OUT_SCALE
        x0, x1 = max(int(math.floor(cx - r)), 0), min(int(math.ceil(cx + r)) + 1, W)
        y0, y1 = max(int(math.floor(cy - r)), 0), min(int(math.ceil(cy + r)) + 1, H)
        if x1 <= x0 or y1 <= y0:
            return 0.0
        return float(heat[y0:y1, x0:x1].max())


_CACHE: Dict[str, LearnedCue] = {}


def load(model: Optional[Union[str, Path]] = DEFAULT_MODEL) -> Optional[LearnedCue]:
    """The cue of ``model`` (None or '' for none); one network per process and file."""
    if not model:
        return None
    key = str(model_paths(model)[0])
    if key not in _CACHE:
        _CACHE[key] = LearnedCue(model)
    return _CACHE[key]
