"""`pp train detector`: the learned ball cue, end to end (no rclpy).

1. Training crops at the search's resolution (:mod:`pp_vision.search.learned_train`): the even
   frames of the shared real rally (their balls, and crops clear of them), balls drawn onto
   those ball-less real crops, and rendered crops of the harder scene with strong
   randomisation (:func:`pp_sim.detector_data.rendered_crops`, seed
   :data:`pp_common.seeds.DETECTOR_TRAIN`).
2. The network trained with torch in two rounds: the first on those crops; then the places
   of the even frames where it peaks outside the label box are cut out as hard negatives
   and the second round goes on with them (a lower learning rate). Exported to ONNX.
3. Validation, with the exported file through :class:`pp_vision.search.learned_cue.LearnedCue`:
   the odd real frames (the network alone: its highest peak in the label box) and rendered
   crops of seed :data:`pp_common.seeds.DETECTOR_VALIDATION` (peak within 2 px of the ball,
   and the share of ball-less crops with a peak of 0.3 or more). The odd frames are for
   validation only: nothing is trained on them.
4. ``config/models/NAME.onnx`` and ``NAME.json`` (format, data seeds and sizes, training
   settings, validation figures, time).
"""

import json
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

import cv2
import numpy as np

from pp_bringup.paths import repo_root
from pp_common import seeds
from pp_vision.search import learned_train as lt
from pp_vision.search.detect_run import read_labels
from pp_vision.images import area_shrink
from pp_vision.search.learned_cue import DEFAULT_MODEL, LearnedCue, model_paths

#: the shared real rally beside the checkout
REAL_FRAMES = ('shared', 'data', 'real', 'frames_amateur_rally')
#: crops of each kind in the training set
SIZES = {'real': 2500, 'pasted': 3000, 'rendered': 3000}
#: rendered validation crops
VALIDATION_CROPS = 600
#: Adam steps (the first round, then the second with the hard negatives) and batch
STEPS = 3000
FIRST_ROUND = 0.5
BATCH = 48
#: hard negatives mined from the even frames after the first round, and the second round's
#: learning rate
HARD_NEGATIVES = 1200
SECOND_LR = 1e-3
#: the search's resolution on the real frames (BallSearch's coarse_factor)
REAL_FACTOR = 4
#: a ball-less rendered crop whose highest peak reaches this counts as a false peak
FALSE_PEAK = 0.3

ProgressFn = Callable[[str], None]
Frame = Tuple[str, np.ndarray, Tuple[float, float, float, float]]


def real_frames_dir() -> Path:
    """The shared real rally's folder (it need not exist)."""
    return repo_root().parent.joinpath(*REAL_FRAMES)


def real_frames(parity: int, folder: Optional[Path] = None) -> List[Frame]:
    """(name, BGR image, label box) of the labelled real frames whose number has
    ``parity`` (0: even, the development half; 1: odd, validation); ValueError when the
    folder or its labels are missing."""
    folder = Path(folder) if folder is not None else real_frames_dir()
    labels = folder / 'labels.csv'
    if not labels.is_file():
        raise ValueError(f'{labels}: no such file (the shared real frames are needed)')
    out = []
    for image, box in read_labels(labels).items():
        name = Path(image).name
        digits = ''.join(ch for ch in name if ch.isdigit())
        if digits and int(digits) % 2 == parity:
            img = cv2.imread(str(folder / image), cv2.IMREAD_COLOR)
            if img is None:
                raise ValueError(f'{folder / image}: cannot be read')
            out.append((name, img, box))
    return out


def training_crops(even: List[Frame], progress: ProgressFn = print
                   ) -> Tuple[lt.Crops, Dict[str, object]]:
    """The training crops (module docstring, step 1) from the even real frames ``even``, and
    their description."""
    from pp_sim.detector_data import rendered_crops
    labelled = [(img, box) for _, img, box in even]
    t0 = time.perf_counter()
    real = lt.real_crops(labelled, SIZES['real'], seeds.DETECTOR_TRAIN, REAL_FACTOR)
    pasted = lt.pasted_crops(real, SIZES['pasted'], seeds.DETECTOR_TRAIN + 1)
    progress(f'real crops {len(real)} and pasted {len(pasted)} from {len(even)} even frames '
             f'({time.perf_counter() - t0:.0f} s)')
    t0 = time.perf_counter()
    r = rendered_crops(SIZES['rendered'], seeds.DETECTOR_TRAIN, crop=lt.CROP)
    rendered = lt.Crops(r['images'], r['centres'], r['radii'])
    progress(f'rendered crops {len(rendered)} ({time.perf_counter() - t0:.0f} s)')
    info = {'real_frames': [name for name, _, _ in even], 'sizes': dict(SIZES),
            'seed': seeds.DETECTOR_TRAIN, 'crop_px': lt.CROP,
            'positives': int(sum(np.isfinite(c.centres[:, 0]).sum()
                                 for c in (real, pasted, rendered)))}
    return lt.Crops.join([real, pasted, rendered]), info


def _torch_heatmap(net):
    """The probability map of ``net`` (torch, eval mode) for one small BGR image."""
    import torch

    def heat(small):
        with torch.no_grad():
            return torch.sigmoid(net(lt.to_input(small[None]))).numpy()[0, 0]
    return heat


def validate_real(cue: LearnedCue, frames: List[Frame]) -> Dict[str, object]:
    """The network alone on full real frames: its highest peak in the label box."""
    hits, per = 0, {}
    for name, img, box in frames:
        small = area_shrink(img, REAL_FACTOR)
        inside, p = lt.peak_in_box(cue.heatmap(small), box, REAL_FACTOR)
        hits += inside
        per[name] = {'in_box': bool(inside), 'peak': round(p, 3)}
    return {'frames': len(frames), 'peak_in_box': hits,
            'share': hits / len(frames) if frames else None, 'per_frame': per}


def validate_rendered(cue: LearnedCue, n: Optional[int] = None) -> Dict[str, object]:
    """Rendered validation crops (:data:`VALIDATION_CROPS`): peak within 2 px of the
    ball; false peaks without one."""
    from pp_sim.detector_data import rendered_crops
    r = rendered_crops(VALIDATION_CROPS if n is None else n, seeds.DETECTOR_VALIDATION,
                       crop=lt.CROP)
    hit = pos = false = neg = 0
    for img, c in zip(r['images'], r['centres']):
        pk = LearnedCue.peaks(cue.heatmap(img), 1, 0.05)
        if np.isfinite(c[0]):
            pos += 1
            hit += bool(pk) and pk[0][2] >= FALSE_PEAK and \
                float(np.hypot(pk[0][0] - c[0], pk[0][1] - c[1])) <= 2.0
        else:
            neg += 1
            false += bool(pk) and pk[0][2] >= FALSE_PEAK
    return {'positives': pos, 'found_within_2px': hit, 'recall': hit / max(pos, 1),
            'negatives': neg, 'false_peaks': false, 'false_share': false / max(neg, 1)}


def train_detector(name: str = DEFAULT_MODEL, steps: int = STEPS, seed: int = 0,
                   progress: ProgressFn = print) -> Dict[str, object]:
    """Steps 1-4 of the module docstring; returns the metadata written."""
    t_start = time.perf_counter()
    even = real_frames(0)
    crops, info = training_crops(even, progress)
    first = max(1, int(round(FIRST_ROUND * steps)))
    progress(f'training {first} steps of {BATCH} crops on {len(crops)} crops')
    t0 = time.perf_counter()

    def report(k, loss):
        progress(f'  step {k}: loss {loss:.3f} ({time.perf_counter() - t0:.0f} s)')
    net = lt.train(crops, first, seed, batch=BATCH, progress=report)
    hard = lt.hard_negatives(_torch_heatmap(net), [(img, box) for _, img, box in even],
                             HARD_NEGATIVES, seeds.DETECTOR_TRAIN + 2, REAL_FACTOR)
    info['hard_negatives'] = len(hard)
    if steps > first:
        progress(f'second round: {steps - first} steps with {len(hard)} hard negatives '
                 'mined on the even frames')
        net = lt.train(lt.Crops.join([crops, hard]), steps - first, seed + 1, batch=BATCH,
                       lr=SECOND_LR, progress=report, net=net)
    train_s = time.perf_counter() - t0
    onnx, meta_path = model_paths(name)
    onnx.parent.mkdir(parents=True, exist_ok=True)
    lt.export_onnx(net, onnx)
    meta = lt.metadata(data=info, steps=steps, batch=BATCH, train_seed=seed,
                       parameters=int(sum(p.numel() for p in net.parameters())),
                       validation_seed=seeds.DETECTOR_VALIDATION, real_factor=REAL_FACTOR)
    meta_path.write_text(json.dumps(meta, indent=1))
    cue = LearnedCue(onnx)
    val_real = validate_real(cue, real_frames(1))
    progress(f'validation, odd real frames: the peak in the box in {val_real["peak_in_box"]} '
             f'of {val_real["frames"]}')
    val_rendered = validate_rendered(cue)
    progress(f'validation, rendered crops: {val_rendered["found_within_2px"]} of '
             f'{val_rendered["positives"]} balls within 2 px, false peaks in '
             f'{val_rendered["false_peaks"]} of {val_rendered["negatives"]} ball-less crops')
    meta.update(validation={'real_odd': val_real, 'rendered': val_rendered},
                train_time_s=round(train_s, 1),
                total_time_s=round(time.perf_counter() - t_start, 1))
    meta_path.write_text(json.dumps(meta, indent=1))
    return meta
