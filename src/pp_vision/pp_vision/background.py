"""The background model of a static camera: the scene without the ball.

Pure core (numpy and OpenCV, no rclpy; colour images only). The cameras are static, so the
detector keeps a background image: the first frame it sees, except where the ball is or may
be, filled in around the ball as it moves away and refreshed there every
``bg_refresh_interval`` frames. It gates the coarse full-frame search (only what changed
against the background is searched, so static look-alikes such as orange boxes or a cable
drop out) and gives the background unmixing weight of :mod:`pp_vision.colour` its ``b``.

Two options follow a scene that does not stay put (both off by default): the *exposure
gain* of each frame against the background (auto-exposure, drifting lamps) is estimated
from a fixed sparse grid of pixels (:meth:`BackgroundModel.estimate_gain`, the median
ratio) and the background compared at that gain; and a *rolling refresh* copies a band of
rows of each frame into the background, in turn, outside the ball (people who moved, things
they uncovered). Pixels copied in are divided by the frame's gain, so the background stays
at one exposure.

What the per-frame work reads is kept ready and follows every write: the subsampled
background and state of the coarse search, the background side of the gain estimate, and
the count of unknown pixels (none: every window is known without looking).
"""

import math
from typing import Dict, Optional, Sequence, Tuple

import cv2
import numpy as np

from pp_vision.colour import SUM_CHANNELS
from pp_vision.measure import Blob, Box


class BackgroundModel:
    """Background image and its per-pixel state (0: unknown, the ball may hide it; 1: known).

    Attributes:
        image: the background, HxWx3 BGR uint8.
        state: HxW uint8, 1 where ``image`` is known.

    Both are written by the methods only (the caches of the per-frame work follow them).
    """

    #: Pixels of the sparse grid the exposure gain is estimated on (about).
    GAIN_SAMPLES = 300
    #: Darkest background samples (summed channels [DN]) used for the gain.
    GAIN_MIN_LEVEL = 90.0
    #: Side of the tiles whose unknown pixels are counted [px].
    TILE = 32

    def __init__(self, image: np.ndarray, exclude: Sequence[Box]) -> None:
        """Take ``image`` as the background, except in the boxes ``exclude`` (plus 4 px).

        ``exclude`` is where the ball is or may be: the found ball's footprint or, when none
        was found, the candidates of the full-frame search that may be the ball.
        """
        H, W = image.shape[:2]
        self.image = image.copy()
        self.state = np.ones((H, W), np.uint8)
        T = self.TILE
        # unknown pixels per TILE x TILE tile, and in all
        self._tiles = np.zeros((-(-H // T), -(-W // T)), np.int32)
        self._unknown = 0
        for bx0, by0, bx1, by1 in exclude:
            y0, x0 = max(by0 - 4, 0), max(bx0 - 4, 0)
            self.state[y0:by1 + 4, x0:bx1 + 4] = 0
            self._count(y0, min(by1 + 4, H), x0, min(bx1 + 4, W))
        step = max(int(np.sqrt(H * W / self.GAIN_SAMPLES)), 1)
        self._step = step
        self._grid = (slice(step // 2, H, step), slice(step // 2, W, step))
        self._roll = 0
        # (factor, rows, cols) -> the subsampled image and state of the coarse search
        self._small: Dict[Tuple[int, int, int], Tuple[np.ndarray, np.ndarray]] = {}
        # the gain estimate's grid samples that qualify and their levels, None: to be read
        self._gain_ref: Optional[Tuple[np.ndarray, np.ndarray]] = None

    def _count(self, y0: int, y1: int, x0: int, x1: int) -> None:
        """Count the unknown pixels anew in the tiles over rows [y0, y1), columns [x0, x1)."""
        if y1 <= y0 or x1 <= x0:
            return
        T = self.TILE
        H, W = self.state.shape
        ty0, tx0 = y0 // T, x0 // T
        ya, xa = ty0 * T, tx0 * T
        zero = (self.state[ya:min(-(-y1 // T) * T, H), xa:min(-(-x1 // T) * T, W)] == 0)
        counts = np.add.reduceat(np.add.reduceat(zero, np.arange(0, zero.shape[0], T), axis=0,
                                                 dtype=np.int32),
                                 np.arange(0, zero.shape[1], T), axis=1)
        tiles = self._tiles[ty0:ty0 + counts.shape[0], tx0:tx0 + counts.shape[1]]
        self._unknown += int(counts.sum()) - int(tiles.sum())
        tiles[...] = counts

    def _written(self, y0: int, y1: int, x0: int, x1: int) -> None:
        """Bring the caches up to date after a write to rows [y0, y1), columns [x0, x1)."""
        if self._unknown:
            # (none unknown stays none: the writes make pixels known or restore known ones)
            self._count(y0, y1, x0, x1)
        for (f, hs, ws), (img, state) in self._small.items():
            ia, ib = -(-y0 // f), min(-(-y1 // f), hs)
            ja, jb = -(-x0 // f), min(-(-x1 // f), ws)
            if ia < ib and ja < jb:
                img[ia:ib, ja:jb] = self.image[ia * f:ib * f:f, ja * f:jb * f:f]
                state[ia:ib, ja:jb] = self.state[ia * f:ib * f:f, ja * f:jb * f:f]
        if self._gain_ref is not None:
            s, o = self._step, self._step // 2
            if (o + -(-max(y0 - o, 0) // s) * s < y1
                    and o + -(-max(x0 - o, 0) // s) * s < x1):
                self._gain_ref = None       # a grid sample was written

    def estimate_gain(self, image: np.ndarray) -> float:
        """Exposure of ``image`` over the background's: the median brightness ratio on the
        sparse grid (known, not too dark background pixels); 1 when too few qualify."""
        g = self._grid
        if self._gain_ref is None:
            ref = np.add.reduce(self.image[g], axis=2, dtype=np.float32)
            ok = (ref > self.GAIN_MIN_LEVEL) & (self.state[g] > 0)
            self._gain_ref = (ok, ref[ok])
        ok, ref = self._gain_ref
        if ref.size < 16:
            return 1.0
        ratio = np.add.reduce(image[g], axis=2, dtype=np.float32)[ok]
        ratio /= ref
        k = ratio.size // 2
        ratio.partition(k)                                  # the median, cheaper
        return float(ratio[k])

    def roll(self, image: np.ndarray, rows: int, gain: float, keep: Sequence[Box]) -> None:
        """Copy the next band of ``rows`` rows of ``image`` (at ``gain``) into the background,
        except in the boxes ``keep`` (plus 4 px: the ball, where it is or may be)."""
        H, W = image.shape[:2]
        y0 = self._roll
        y1 = min(y0 + rows, H)
        self._roll = 0 if y1 >= H else y1
        saved = []
        for bx0, by0, bx1, by1 in keep:
            ya, yb = max(by0 - 4, y0), min(by1 + 4, y1)
            if ya < yb:
                xs = slice(max(bx0 - 4, 0), bx1 + 4)
                saved.append((ya, yb, xs, self.image[ya:yb, xs].copy(),
                              self.state[ya:yb, xs].copy()))
        if gain != 1.0:
            cv2.convertScaleAbs(image[y0:y1], dst=self.image[y0:y1], alpha=1.0 / gain)
        else:
            self.image[y0:y1] = image[y0:y1]
        self.state[y0:y1] = 1
        for ya, yb, xs, img, st in saved:
            self.image[ya:yb, xs] = img
            self.state[ya:yb, xs] = st
        self._written(y0, y1, 0, W)

    def absorb(self, image: np.ndarray, box: Box, gain: float = 1.0) -> None:
        """Take the box ``box`` (plus 4 px) of ``image`` into the background (a static thing
        that was taken for the ball)."""
        H, W = image.shape[:2]
        x0, y0 = max(box[0] - 4, 0), max(box[1] - 4, 0)
        x1, y1 = min(box[2] + 4, W), min(box[3] + 4, H)
        patch = image[y0:y1, x0:x1]
        self.image[y0:y1, x0:x1] = patch if gain == 1.0 else cv2.convertScaleAbs(
            patch, alpha=1.0 / gain)
        self.state[y0:y1, x0:x1] = 1
        self._written(y0, y1, x0, x1)

    def patch(self, x0: int, y0: int, x1: int, y1: int, gain: float = 1.0) -> np.ndarray:
        """The background of the window [x0, x1) x [y0, y1) at exposure ``gain``."""
        bg = self.image[y0:y1, x0:x1]
        return bg if gain == 1.0 else cv2.convertScaleAbs(bg, alpha=gain)

    def known(self, x0: int, y0: int, x1: int, y1: int) -> bool:
        """Whether the background of the whole window [x0, x1) x [y0, y1) is known."""
        if self._unknown == 0:
            return True
        if x1 <= x0 or y1 <= y0:
            return bool(self.state[y0:y1, x0:x1].min() > 0)
        T = self.TILE
        if not cv2.countNonZero(self._tiles[y0 // T:(y1 - 1) // T + 1,
                                            x0 // T:(x1 - 1) // T + 1]):
            return True
        st = self.state[y0:y1, x0:x1]
        return cv2.countNonZero(st) == st.size

    def changed(self, small: np.ndarray, factor: int, gate: float,
                gain: float = 1.0) -> np.ndarray:
        """Mask (uint8, 255 = changed or unknown) of a frame subsampled by ``factor``.

        A sample has changed when its summed absolute difference from the background,
        subsampled the same way (nearest pixel) and taken at exposure ``gain``, exceeds
        ``gate`` [DN].
        """
        hs, ws = small.shape[:2]
        f = factor
        key = (f, hs, ws)
        if key not in self._small:
            self._small[key] = (
                cv2.resize(self.image[:hs * f, :ws * f], (ws, hs),
                           interpolation=cv2.INTER_NEAREST),
                cv2.resize(self.state[:hs * f, :ws * f], (ws, hs),
                           interpolation=cv2.INTER_NEAREST))
        bg_small, st_small = self._small[key]
        if gain != 1.0:
            bg_small = cv2.convertScaleAbs(bg_small, alpha=gain)
        if gate >= 255.0:
            changed = np.zeros((hs, ws), np.uint8)     # (the summed difference saturates)
        else:
            # the summed difference, exact in float32 (cheaper than summing uint8); an
            # integer exceeds the gate when it exceeds its floor
            diff = cv2.transform(cv2.absdiff(small, bg_small).astype(np.float32),
                                 SUM_CHANNELS)
            changed = cv2.compare(diff, float(math.floor(gate)), cv2.CMP_GT)
        if self._unknown:
            changed[st_small == 0] = 255
        return changed

    def update(self, image: np.ndarray, blob: Blob, refresh: bool, gain: float = 1.0) -> None:
        """Fill the background in around the ball ``blob`` of ``image``, outside its footprint.

        Unknown pixels near the ball are filled every frame; with ``refresh`` (every
        ``bg_refresh_interval`` frames) the whole neighbourhood is refreshed (slow scene
        changes).
        """
        H, W = image.shape[:2]
        bx0, by0, bx1, by1 = blob.window
        half = int(2.0 * blob.radius + blob.length + 8)
        x0, y0 = max(int(blob.u) - half, 0), max(int(blob.v) - half, 0)
        x1, y1 = min(int(blob.u) + half + 1, W), min(int(blob.v) + half + 1, H)
        if x1 <= x0 or y1 <= y0:
            return
        if not refresh and self.known(x0, y0, x1, y1):
            return
        state = self.state[y0:y1, x0:x1]
        free = np.ones((y1 - y0, x1 - x0), bool)
        # footprint: the blob's box plus 3 px (the weight misses the faintest blur tail)
        free[max(by0 - y0 - 3, 0):max(by1 - y0 + 3, 0),
             max(bx0 - x0 - 3, 0):max(bx1 - x0 + 3, 0)] = False
        if not refresh:
            free &= state == 0
        src = image[y0:y1, x0:x1]
        if gain != 1.0:
            src = cv2.convertScaleAbs(src, alpha=1.0 / gain)
        np.copyto(self.image[y0:y1, x0:x1], src, where=free[:, :, None])
        state[free] = 1
        self._written(y0, y1, x0, x1)
