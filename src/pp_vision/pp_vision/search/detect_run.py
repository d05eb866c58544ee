"""The core of ``pp detect``: the cluttered-frame search over a folder of images or a video,
detections to CSV, annotated images and a contact sheet, scoring against a labels CSV.

Pure core (numpy, OpenCV, no rclpy). Every frame is searched on its own
(:class:`pp_vision.search.candidates.BallSearch`, single-frame mode), or, for a fixed camera,
against the median of up to :data:`BACKGROUND_FRAMES` of its frames as the background. A
frame that cannot be read is reported (one line in :attr:`RunResult.errors`) and counted as
not found; the run goes on.

**Labels CSV** (the format beside the real frames): ``image, u_px, v_px, box_w_px,
box_h_px``, the centre and size of the ball's box [px]; ``image`` is the path relative to
the labels file's folder (or to the images folder), matched to a frame by that path or by
its file name. **Scoring**: a frame counts as *in box* when the detection's centre lies in
the label box; a detection outside it is a *false detection* and a miss. ``recall_in_box``
is the share of labelled frames in box, ``median_error_px`` the median distance from the
box centre over the frames in box.
"""

import csv
from dataclasses import dataclass, field
import math
from pathlib import Path
import time
from typing import Dict, Iterator, List, Optional, Sequence, Tuple, Union

import cv2
import numpy as np

from pp_vision.search.candidates import BallSearch
from pp_vision.detector import Detection
from pp_vision.search.presets import BallAppearance

#: File name endings read as images from a folder.
IMAGE_SUFFIXES = ('.jpg', '.jpeg', '.png', '.bmp', '.tif', '.tiff', '.webp')
#: Columns of the detections CSV.
CSV_COLUMNS = ('frame', 'found', 'u', 'v', 'radius', 'score')
#: Label box: (u, v, width, height) [px].
Box = Tuple[float, float, float, float]


#: Per candidate of a frame kept for the report: (u, v, radius, hand-made score, learned
#: probability (-1: not run), origin 'hand' | 'learned', final score).
Cue = Tuple[float, float, float, float, float, str, float]
#: Candidates of a frame kept for the report (the best ones).
REPORT_CANDIDATES = 10
#: File name of the per-frame report written into the annotation folder.
REPORT = 'report.csv'
#: Columns of the per-frame report.
REPORT_COLUMNS = ('frame', 'found', 'in_box', 'cue', 'score', 'hand_score', 'learned_prob',
                  'learned_ran', 'hand_in_box', 'learned_in_box', 'why')


@dataclass
class FrameResult:
    """One frame: its name, the detection, whether it was read, its best candidates."""

    frame: str
    detection: Detection
    readable: bool = True
    cues: List[Cue] = field(default_factory=list)


@dataclass
class RunResult:
    """A run over a folder or video."""

    frames: List[FrameResult] = field(default_factory=list)
    errors: List[str] = field(default_factory=list)
    seconds: float = 0.0            # time in the search, reading excluded [s]
    learned_calls: int = 0          # full-frame searches that ran the learned cue
    learned_seconds: float = 0.0    # time in the learned cue [s] (part of ``seconds``)


def list_images(folder: Union[str, Path]) -> List[Path]:
    """The image files of ``folder``, sorted by name; ValueError when there are none."""
    d = Path(folder)
    if not d.is_dir():
        raise ValueError(f'--images {d}: not a folder')
    files = sorted(p for p in d.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise ValueError(f'--images {d}: no image files ({", ".join(IMAGE_SUFFIXES)})')
    return files


def folder_frames(files: Sequence[Path]) -> Iterator[Tuple[str, Optional[np.ndarray]]]:
    """(file name, BGR image or None when unreadable) for each file."""
    for p in files:
        yield p.name, cv2.imread(str(p), cv2.IMREAD_COLOR)


def video_frames(path: Union[str, Path]) -> Iterator[Tuple[str, Optional[np.ndarray]]]:
    """(``frame_NNNNNN``, BGR image) for each frame of a video (cv2.VideoCapture)."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f'--video {p}: no such file')
    cap = cv2.VideoCapture(str(p))
    if not cap.isOpened():
        raise ValueError(f'--video {p}: cannot be opened as a video')
    k = 0
    try:
        while True:
            ok, img = cap.read()
            if not ok:
                break
            yield f'frame_{k:06d}', img
            k += 1
    finally:
        cap.release()
    if k == 0:
        raise ValueError(f'--video {p}: no frame could be read')


#: File name of the contact sheet written into the annotation folder.
CONTACT_SHEET = 'contact_sheet.png'
#: Frames on the contact sheet (the first ones of the run).
SHEET_FRAMES = 120


#: Frames whose median is a fixed camera's background (``--background``).
BACKGROUND_FRAMES = 31


def background_frames(frames: Iterator[Tuple[str, Optional[np.ndarray]]], count: int,
                      every: int = 1) -> List[np.ndarray]:
    """Every ``every``-th readable colour frame, at most ``count`` of them."""
    out: List[np.ndarray] = []
    for k, (_, img) in enumerate(frames):
        if k % every == 0 and img is not None and img.ndim == 3:
            out.append(img)
            if len(out) >= count:
                break
    return out


def run(frames: Iterator[Tuple[str, Optional[np.ndarray]]], appearance: BallAppearance,
        annotate_dir: Optional[Union[str, Path]] = None,
        boxes: Optional[Dict[str, Box]] = None,
        background: Optional[Sequence[np.ndarray]] = None) -> RunResult:
    """Search every frame.

    ``background``: frames of a fixed camera whose median is its scene without the ball
    (:meth:`pp_vision.search.candidates.BallSearch.set_background`); None: single-frame mode.

    With ``annotate_dir``: an annotated PNG per frame there (the detection, and the label box
    from ``boxes``, keyed by frame name) and :data:`CONTACT_SHEET`, the first
    :data:`SHEET_FRAMES` frames at a glance.
    """
    search = BallSearch(appearance)
    if background is not None:
        search.set_background(background)
    out = RunResult()
    thumbs: List[np.ndarray] = []
    if annotate_dir is not None:
        Path(annotate_dir).mkdir(parents=True, exist_ok=True)
    for name, img in frames:
        if img is None or img.ndim != 3 or img.dtype != np.uint8:
            out.errors.append(f'{name}: not a readable colour image, skipped')
            out.frames.append(FrameResult(name, Detection(), False))
            continue
        t0 = time.perf_counter()
        det = search.detect(img)
        out.seconds += time.perf_counter() - t0
        cues = [(c.u, c.v, c.radius, c.hand if c.hand >= 0.0 else c.score, c.learned,
                 c.origin, c.score) for c in search.candidates[:REPORT_CANDIDATES]]
        out.frames.append(FrameResult(name, det, cues=cues))
        if annotate_dir is not None:
            view = annotate(img, det, (boxes or {}).get(name))
            cv2.imwrite(str(Path(annotate_dir) / (Path(name).stem + '.png')), view)
            if len(thumbs) < SHEET_FRAMES:
                thumbs.append(_thumb(view, name))
    if thumbs:
        cv2.imwrite(str(Path(annotate_dir) / CONTACT_SHEET), contact_sheet(thumbs))
    if annotate_dir is not None:
        write_report(Path(annotate_dir) / REPORT, out, boxes or {}, appearance)
    out.learned_calls = search.learned_calls
    out.learned_seconds = search.learned_seconds
    return out


def _in(box: Optional[Box], u: float, v: float) -> bool:
    return box is not None and abs(u - box[0]) <= 0.5 * box[2] and abs(v - box[1]) <= 0.5 * box[3]


def frame_report(fr: FrameResult, box: Optional[Box],
                 appearance: BallAppearance) -> Dict[str, object]:
    """One frame's row of the report: what was found, by which cue (``hand``: the hand-made
    cues alone, the learned one not run; ``hand+learned``: a hand-made candidate with the
    learned probability weighed in; ``learned``: a learned peak no hand-made candidate
    stood for), and, for a frame not in its label box, which cue failed (``why``)."""
    d = fr.detection
    best = fr.cues[0] if fr.cues else None
    ran = any(c[4] >= 0.0 for c in fr.cues)
    hand_in = [c for c in fr.cues if c[5] == 'hand' and _in(box, c[0], c[1])]
    learned_in = [c for c in fr.cues if c[4] >= 0.05 and _in(box, c[0], c[1])]
    in_box = d.found and _in(box, d.u, d.v)
    why = ''
    if not fr.readable:
        why = 'unreadable'
    elif box is not None and not in_box:
        if hand_in:
            h = max(hand_in, key=lambda c: c[6])
            hand = f'hand: a candidate in the box scored {h[3]:.2f}'
        else:
            hand = 'hand: no candidate in the box'
        if not ran:
            learned = 'learned: not run (the hand-made cues were sure)'
        elif learned_in:
            h = max(learned_in, key=lambda c: c[4])
            learned = f'learned: {h[4]:.2f} in the box'
        else:
            learned = 'learned: no peak in the box'
        if d.found:
            lost = (f'lost to a {best[5]} candidate outside the box (score {best[6]:.2f}, '
                    f'hand {best[3]:.2f}, learned {best[4]:.2f})')
        else:
            lost = (f'nothing scored min_score {appearance.min_score:g} (learned_min_score '
                    f'{appearance.learned_min_score:g} where the learned cue weighed in)')
        why = f'{lost}; {hand}; {learned}'
    cue = ''
    if d.found and best:
        cue = best[5] if best[5] == 'learned' or not ran else 'hand+learned'
    return {'frame': fr.frame, 'found': int(d.found), 'in_box': '' if box is None
            else int(in_box), 'cue': cue,
            'score': f'{d.score:.3f}', 'hand_score': f'{best[3]:.3f}' if d.found and best
            else '', 'learned_prob': f'{best[4]:.3f}' if d.found and best else '',
            'learned_ran': int(ran), 'hand_in_box': int(bool(hand_in)),
            'learned_in_box': int(bool(learned_in)), 'why': why}


def write_report(path: Union[str, Path], result: RunResult, boxes: Dict[str, Box],
                 appearance: BallAppearance) -> None:
    """The per-frame report (:data:`REPORT_COLUMNS`), one row a frame."""
    with open(path, 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=REPORT_COLUMNS)
        w.writeheader()
        for fr in result.frames:
            w.writerow(frame_report(fr, boxes.get(fr.frame), appearance))


def _thumb(view: np.ndarray, name: str, width: int = 320) -> np.ndarray:
    h = max(1, int(round(view.shape[0] * width / view.shape[1])))
    t = cv2.resize(view, (width, h), interpolation=cv2.INTER_AREA)
    cv2.putText(t, Path(name).stem[-24:], (4, h - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                (255, 255, 255), 1)
    return t


def annotate(img: np.ndarray, det: Detection, box: Optional[Box] = None) -> np.ndarray:
    """A copy of ``img`` with the detection (green circle, score) and the label box (blue)."""
    out = img.copy()
    scale = max(1, int(round(max(img.shape[:2]) / 960)))
    if box is not None:
        u, v, w, h = box
        cv2.rectangle(out, (int(u - w / 2), int(v - h / 2)), (int(u + w / 2), int(v + h / 2)),
                      (255, 0, 0), scale)
    if det.found:
        c = (int(round(det.u)), int(round(det.v)))
        cv2.circle(out, c, max(int(round(det.radius * 1.6)), 4), (0, 255, 0), 2 * scale)
        cv2.putText(out, f'{det.score:.2f}', (c[0] + 12 * scale, c[1] - 12 * scale),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.6 * scale, (0, 255, 0), scale)
    else:
        cv2.putText(out, 'no ball', (10 * scale, 30 * scale), cv2.FONT_HERSHEY_SIMPLEX,
                    0.8 * scale, (0, 0, 255), 2 * scale)
    return out


def write_csv(path: Union[str, Path], result: RunResult) -> None:
    """The detections CSV: frame, found (0/1), u, v, radius [px], score."""
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for fr in result.frames:
            d = fr.detection
            w.writerow([fr.frame, int(d.found), f'{d.u:.2f}', f'{d.v:.2f}', f'{d.radius:.2f}',
                        f'{d.score:.3f}'])


def read_labels(path: Union[str, Path]) -> Dict[str, Box]:
    """Label boxes by image path as written in the file; ValueError names the line."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f'--labels {p}: no such file')
    need = ('image', 'u_px', 'v_px', 'box_w_px', 'box_h_px')
    out: Dict[str, Box] = {}
    with open(p, newline='') as f:
        reader = csv.DictReader(f)
        missing = [k for k in need if k not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f'{p}: missing columns {", ".join(missing)}')
        for line, row in enumerate(reader, start=2):
            try:
                box = tuple(float(row[k]) for k in need[1:])
            except (TypeError, ValueError):
                raise ValueError(f'{p}:{line}: expected numbers in {", ".join(need[1:])}') \
                    from None
            if not all(math.isfinite(x) for x in box) or box[2] <= 0 or box[3] <= 0:
                raise ValueError(f'{p}:{line}: expected finite values and a positive box')
            out[row['image'].strip()] = box     # type: ignore[assignment]
    if not out:
        raise ValueError(f'{p}: no labels')
    return out


def match_labels(labels: Dict[str, Box], names: Sequence[str]) -> Tuple[Dict[str, Box], List[str]]:
    """Labels keyed by frame name (matched by file name), and the label entries naming no frame."""
    have = set(names)
    matched: Dict[str, Box] = {}
    unmatched = []
    for key, box in labels.items():
        name = Path(key).name
        if name in have:
            matched[name] = box
        else:
            unmatched.append(key)
    return matched, unmatched


def score(result: RunResult, labels: Dict[str, Box]) -> Dict[str, object]:
    """The figures of a run against labels keyed by frame name (module docstring)."""
    found = sum(1 for fr in result.frames if fr.detection.found)
    inbox = 0
    false = 0
    errors = []
    scored = 0
    for fr in result.frames:
        box = labels.get(fr.frame)
        if box is None:
            continue
        scored += 1
        d = fr.detection
        if not d.found:
            continue
        if abs(d.u - box[0]) <= 0.5 * box[2] and abs(d.v - box[1]) <= 0.5 * box[3]:
            inbox += 1
            errors.append(math.hypot(d.u - box[0], d.v - box[1]))
        else:
            false += 1
    return {
        'frames': len(result.frames),
        'found': found,
        'labelled': scored,
        'in_box': inbox,
        'recall_in_box': inbox / scored if scored else None,
        'median_error_px': float(np.median(errors)) if errors else None,
        'false_detections': false,
        'unreadable': sum(1 for fr in result.frames if not fr.readable),
    }


def contact_sheet(images: Sequence[np.ndarray], columns: int = 6,
                  width: int = 320) -> np.ndarray:
    """The images side by side, each ``width`` pixels wide, ``columns`` a row."""
    if not images:
        raise ValueError('contact sheet: no images')
    tiles = []
    for img in images:
        h = max(1, int(round(img.shape[0] * width / img.shape[1])))
        tiles.append(cv2.resize(img, (width, h), interpolation=cv2.INTER_AREA))
    th = max(t.shape[0] for t in tiles)
    tiles = [np.pad(t, ((0, th - t.shape[0]), (0, 0), (0, 0))) for t in tiles]
    while len(tiles) % columns:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.hstack(tiles[i:i + columns]) for i in range(0, len(tiles), columns)]
    return np.vstack(rows)
