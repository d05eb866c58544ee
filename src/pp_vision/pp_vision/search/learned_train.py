"""Training the learned ball cue (:mod:`pp_vision.search.learned_cue`): data, network, ONNX export.

Core (numpy, OpenCV, torch; no rclpy). Only ``pp train detector`` imports it: the nodes
read the exported ONNX file with OpenCV and need no torch.

**Data**, all as crops at the search's resolution (the frame area-averaged by its
``coarse_factor``, ball radius about 1.2-10 px there):

* labelled real frames (:func:`real_crops`): the ball's crop at a random offset and scale
  (0.6-1.6 of the frame's own), and crops away from its label box as negatives;
* balls drawn onto real crops without a ball (:func:`paste_ball`): a shaded disc swept
  along a random blur streak in a random light colour (white, warm, orange, tinted), so the
  network sees the ball over every kind of real clutter;
* rendered crops of the harder scene (:func:`pp_sim.detector_data.rendered_crops`, passed
  in by the caller);
* every crop then randomised (:func:`augment`): white balance, gamma, contrast, noise,
  blur, JPEG compression, flips.

**Network** (:class:`HeatNet`, 27 k parameters): two stride-2 stages, dilated context at
a quarter resolution, upsampled and joined to the half-resolution features; one logit per
output pixel, trained with the penalty-reduced focal loss of CenterNet against a Gaussian
(sigma 1 output pixel) at the ball's centre.
"""

from dataclasses import dataclass
import math
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from pp_vision.search.learned_cue import FORMAT, OUT_SCALE

#: Side of a training crop at the search's resolution [px].
CROP = 96
#: Gaussian of the target heatmap [output px].
TARGET_SIGMA = 1.0


@dataclass
class Crops:
    """Training crops: images (N, CROP, CROP, 3) uint8 BGR, centres (N, 2) [px] (NaN: no
    ball), radii (N,) [px] (NaN: no ball)."""

    images: np.ndarray
    centres: np.ndarray
    radii: np.ndarray

    def __len__(self) -> int:
        return int(self.images.shape[0])

    @staticmethod
    def join(parts: Sequence['Crops']) -> 'Crops':
        return Crops(np.concatenate([p.images for p in parts]),
                     np.concatenate([p.centres for p in parts]).astype(np.float32),
                     np.concatenate([p.radii for p in parts]).astype(np.float32))


def _cut(img: np.ndarray, x0: int, y0: int, side: int) -> np.ndarray:
    """``img[y0:y0+side, x0:x0+side]``, reflected where it leaves the image."""
    H, W = img.shape[:2]
    pad = side
    if x0 < 0 or y0 < 0 or x0 + side > W or y0 + side > H:
        img = cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_REFLECT_101)
        x0, y0 = x0 + pad, y0 + pad
    return img[y0:y0 + side, x0:x0 + side].copy()


def real_crops(frames: Sequence[Tuple[np.ndarray, Tuple[float, float, float, float]]],
               n: int, seed: int, factor: float = 4.0, crop: int = CROP,
               positive_share: float = 0.5) -> Crops:
    """``n`` crops of labelled real frames (BGR image, label box (u, v, w, h) [px]): the ball
    at a random place in the crop, or a crop clear of the box (a negative), each frame
    shrunk by ``factor`` times a random 0.6-1.6 (area average). The ball's radius is taken
    as a third of the box's smaller side (the boxes are loose)."""
    if not frames:
        raise ValueError('real crops: no labelled frames')
    rng = np.random.default_rng(seed)
    imgs = np.empty((n, crop, crop, 3), np.uint8)
    centres = np.full((n, 2), np.nan, np.float32)
    radii = np.full(n, np.nan, np.float32)
    for k in range(n):
        img, (u, v, bw, bh) = frames[int(rng.integers(len(frames)))]
        s = factor / rng.uniform(0.6, 1.6)
        H, W = img.shape[:2]
        small = cv2.resize(img, (max(int(W / s), crop), max(int(H / s), crop)),
                           interpolation=cv2.INTER_AREA)
        sx, sy = small.shape[1] / W, small.shape[0] / H
        cu, cv_ = (u + 0.5) * sx - 0.5, (v + 0.5) * sy - 0.5
        clear = None
        if rng.uniform() >= positive_share:
            hw, hh = 0.5 * bw * sx + 2, 0.5 * bh * sy + 2
            for _ in range(50):
                x0 = int(rng.integers(0, max(small.shape[1] - crop, 1)))
                y0 = int(rng.integers(0, max(small.shape[0] - crop, 1)))
                if not (x0 - hw < cu < x0 + crop + hw and y0 - hh < cv_ < y0 + crop + hh):
                    clear = (x0, y0)
                    break
        if clear is not None:
            imgs[k] = _cut(small, clear[0], clear[1], crop)
        else:       # a positive (drawn so, or no window clear of the ball: a small frame)
            x0 = int(round(cu - rng.uniform(6, crop - 6)))
            y0 = int(round(cv_ - rng.uniform(6, crop - 6)))
            imgs[k] = _cut(small, x0, y0, crop)
            centres[k] = (cu - x0, cv_ - y0)
            radii[k] = min(bw * sx, bh * sy) / 3.0
    return Crops(imgs, centres, radii)


#: Ball colours drawn onto crops [BGR]: white, warm white, orange, pale yellow, tinted.
PASTE_COLOURS = ((235, 238, 240), (205, 225, 240), (20, 120, 250), (170, 225, 245),
                 (225, 215, 205))


#: Share of drawn balls made faint (35-80 % of their coverage) and share partly hidden
#: behind an ellipse of skin, dark or racket colour.
FAINT_SHARE = 0.25
OCCLUDED_SHARE = 0.2
#: Colours of the occluders [BGR]: skin tones, dark cloth, a red racket.
OCCLUDER_COLOURS = ((140, 170, 215), (100, 130, 180), (40, 40, 45), (40, 40, 170))


def paste_ball(img: np.ndarray, rng: np.random.Generator, radius: Optional[float] = None,
               plain: bool = False) -> Tuple[np.ndarray, Tuple[float, float], float]:
    """``img`` with a ball drawn on it: (image, centre (u, v) [px], radius [px]).

    A disc of radius 1.2-10 px (log-uniform) swept along a streak of 0-3 radii (the
    exposure's mid point is the centre), lit from a random side (Lambert, ambient
    0.3-0.7) with a small highlight, its colour one of :data:`PASTE_COLOURS` jittered by
    up to 20 DN, drawn at 4x and area-averaged, blended over ``img`` by its coverage;
    :data:`FAINT_SHARE` of them faint, :data:`OCCLUDED_SHARE` partly hidden (neither
    with ``plain``).
    """
    H, W = img.shape[:2]
    if radius is None:
        radius = math.exp(rng.uniform(math.log(1.2), math.log(10.0)))
    r = float(radius)
    length = r * rng.uniform(0.0, 3.0) if rng.uniform() < 0.7 else 0.0
    ang = rng.uniform(0.0, math.pi)
    m = 4.0 + r + 0.5 * length
    u = rng.uniform(m, W - 1 - m) if W > 2 * m + 1 else 0.5 * (W - 1)
    v = rng.uniform(m, H - 1 - m) if H > 2 * m + 1 else 0.5 * (H - 1)
    ss = 4
    half = int(math.ceil(m))
    x0, y0 = int(u) - half, int(v) - half
    side = 2 * half + 2
    gx, gy = np.meshgrid((np.arange(side * ss) + 0.5) / ss - 0.5 + x0,
                         (np.arange(side * ss) + 0.5) / ss - 0.5 + y0)
    cover = np.zeros_like(gx)
    shade = np.zeros_like(gx)
    light = rng.normal(size=3)
    light[2] = abs(light[2]) + 0.5
    light /= np.linalg.norm(light)
    ambient = rng.uniform(0.3, 0.7)
    steps = max(int(math.ceil(length / max(0.5 * r, 0.5))) + 1, 1)
    for t in np.linspace(-0.5, 0.5, steps):
        cx, cy = u + t * length * math.cos(ang), v + t * length * math.sin(ang)
        dx, dy = (gx - cx) / r, (gy - cy) / r
        d2 = dx * dx + dy * dy
        inside = d2 < 1.0
        nz = np.sqrt(np.clip(1.0 - d2, 0.0, 1.0))
        lam = np.clip(dx * light[0] + dy * light[1] + nz * light[2], 0.0, 1.0)
        spec = np.clip(dx * light[0] + dy * light[1] + nz * light[2], 0.0, 1.0) ** 30
        cover += inside
        shade += inside * (ambient + (1.0 - ambient) * lam + 0.4 * spec)
    cover /= steps
    shade = np.where(cover > 0, shade / np.maximum(cover * steps, 1e-9), 0.0)
    cover = cv2.resize(cover.astype(np.float32), (side, side), interpolation=cv2.INTER_AREA)
    shade = cv2.resize(shade.astype(np.float32), (side, side), interpolation=cv2.INTER_AREA)
    colour = np.asarray(PASTE_COLOURS[int(rng.integers(len(PASTE_COLOURS)))], np.float32)
    colour = np.clip(colour + rng.uniform(-20, 20, 3), 0, 255)
    out = img.astype(np.float32)
    xs0, ys0 = max(x0, 0), max(y0, 0)
    xs1, ys1 = min(x0 + side, W), min(y0 + side, H)
    a = cover[ys0 - y0:ys1 - y0, xs0 - x0:xs1 - x0, None]
    sh = np.clip(shade[ys0 - y0:ys1 - y0, xs0 - x0:xs1 - x0, None]
                 / np.maximum(cover[ys0 - y0:ys1 - y0, xs0 - x0:xs1 - x0, None], 1e-6), 0, 1.4)
    ball = np.clip(colour * sh, 0, 255)
    if not plain and rng.uniform() < FAINT_SHARE:     # faint: a long exposure, haze, a smear
        a = a * rng.uniform(0.35, 0.8)
    out[ys0:ys1, xs0:xs1] = out[ys0:ys1, xs0:xs1] * (1.0 - a) + ball * a
    if not plain and rng.uniform() < OCCLUDED_SHARE:  # partly hidden: a hand, a racket
        occ = np.zeros((H, W), np.uint8)
        ang_o = rng.uniform(0.0, 2.0 * math.pi)
        d = r * rng.uniform(0.6, 1.4)
        c_o = (int(round(u + d * math.cos(ang_o))), int(round(v + d * math.sin(ang_o))))
        axes = (max(int(r * rng.uniform(0.8, 2.5)), 1), max(int(r * rng.uniform(0.8, 2.5)), 1))
        cv2.ellipse(occ, c_o, axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
        tone = np.asarray(OCCLUDER_COLOURS[int(rng.integers(len(OCCLUDER_COLOURS)))],
                          np.float32) + rng.uniform(-25, 25, 3)
        m = occ.astype(bool)
        out[m] = np.clip(tone, 0, 255)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8), (u, v), r


def augment(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A randomised copy: white balance (gains 0.8-1.2), gamma 0.7-1.4, contrast and
    brightness, noise (0-6 DN), blur (sigma 0-1, half the time), JPEG (quality 35-95, half
    the time)."""
    x = img.astype(np.float32) / 255.0
    x = x * rng.uniform(0.8, 1.2, 3).astype(np.float32)
    x = np.clip(x, 0.0, 1.0) ** rng.uniform(0.7, 1.4)
    x = (x - 0.5) * rng.uniform(0.7, 1.3) + 0.5 + rng.uniform(-0.1, 0.1)
    x = x * 255.0 + rng.normal(0.0, rng.uniform(0.0, 6.0), x.shape).astype(np.float32)
    out = np.clip(x + 0.5, 0, 255).astype(np.uint8)
    if rng.uniform() < 0.5:
        out = cv2.GaussianBlur(out, (0, 0), rng.uniform(0.3, 1.0))
    if rng.uniform() < 0.5:
        ok, buf = cv2.imencode('.jpg', out, [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(35, 96))])
        out = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    return out


def pasted_crops(negatives: Crops, n: int, seed: int) -> Crops:
    """``n`` crops: a random crop of ``negatives`` (no ball) with a ball drawn on it."""
    rng = np.random.default_rng(seed)
    empty = np.flatnonzero(np.isnan(negatives.centres[:, 0]))
    if empty.size == 0:
        raise ValueError('pasted crops: no crop without a ball to draw on')
    side = negatives.images.shape[1]
    imgs = np.empty((n, side, side, 3), np.uint8)
    centres = np.empty((n, 2), np.float32)
    radii = np.empty(n, np.float32)
    for k in range(n):
        base = negatives.images[int(empty[rng.integers(empty.size)])]
        imgs[k], centres[k], radii[k] = paste_ball(base, rng)
    return Crops(imgs, centres, radii)


def hard_negatives(heatmap: Callable[[np.ndarray], np.ndarray],
                   frames: Sequence[Tuple[np.ndarray, Tuple[float, float, float, float]]],
                   n: int, seed: int, factor: float = 4.0, crop: int = CROP,
                   min_prob: float = 0.2) -> Crops:
    """``n`` ball-less crops around the places of labelled frames where ``heatmap`` (a
    network so far) peaks at ``min_prob`` or more outside the label box, each frame seen
    at 0.75, 1 and 1.33 times ``factor``'s resolution, the peak at a random place in the
    crop: what the network takes for a ball and is not."""
    from pp_vision.search.learned_cue import LearnedCue
    rng = np.random.default_rng(seed)
    spots = []
    for img, (u, v, bw, bh) in frames:
        H, W = img.shape[:2]
        for scale in (0.75, 1.0, 1.33):
            s = factor / scale
            small = cv2.resize(img, (int(W / s) // 4 * 4, int(H / s) // 4 * 4),
                               interpolation=cv2.INTER_AREA)
            sx, sy = small.shape[1] / W, small.shape[0] / H
            cu, cv_ = (u + 0.5) * sx - 0.5, (v + 0.5) * sy - 0.5
            hw, hh = 0.5 * bw * sx + 3, 0.5 * bh * sy + 3
            for pu, pv, _ in LearnedCue.peaks(heatmap(small), 8, min_prob):
                if abs(pu - cu) > hw or abs(pv - cv_) > hh:
                    spots.append((small, pu, pv, cu, cv_, hw, hh))
    imgs = []
    for _ in range(n if spots else 0):
        small, pu, pv, cu, cv_, hw, hh = spots[int(rng.integers(len(spots)))]
        for _ in range(20):         # a placement that leaves the ball out of the crop
            x0 = int(round(pu - rng.uniform(8, crop - 8)))
            y0 = int(round(pv - rng.uniform(8, crop - 8)))
            if not (x0 - hw < cu < x0 + crop + hw and y0 - hh < cv_ < y0 + crop + hh):
                imgs.append(_cut(small, x0, y0, crop))
                break
    m = len(imgs)
    return Crops(np.array(imgs, np.uint8).reshape(m, crop, crop, 3),
                 np.full((m, 2), np.nan, np.float32), np.full(m, np.nan, np.float32))


def targets(crops: Crops) -> np.ndarray:
    """The target heatmaps (N, 1, side/2, side/2): a Gaussian at each ball's centre."""
    n, side = len(crops), crops.images.shape[1]
    hs = side // OUT_SCALE
    g = np.arange(hs, dtype=np.float32)
    out = np.zeros((n, 1, hs, hs), np.float32)
    for k in range(n):
        u, v = crops.centres[k]
        if np.isnan(u):
            continue
        cu, cv_ = u / OUT_SCALE, v / OUT_SCALE
        out[k, 0] = np.exp(-((g[None, :] - cu) ** 2 + (g[:, None] - cv_) ** 2)
                           / (2.0 * TARGET_SIGMA ** 2))
        iy, ix = int(round(cv_)), int(round(cu))
        if 0 <= iy < hs and 0 <= ix < hs:
            out[k, 0, iy, ix] = 1.0
    return out


def build_net(channels: Tuple[int, int, int] = (16, 16, 32)):
    """The heatmap network (module docstring), a torch module."""
    import torch
    from torch import nn

    def cbr(i, o, stride=1, dil=1):
        return nn.Sequential(nn.Conv2d(i, o, 3, stride, padding=dil, dilation=dil, bias=False),
                             nn.BatchNorm2d(o), nn.ReLU(inplace=True))

    a, b, c = channels

    class HeatNet(nn.Module):
        def __init__(self):
            super().__init__()
            self.e1, self.e2 = cbr(3, a, 2), cbr(a, b)
            self.e3, self.e4, self.e5 = cbr(b, c, 2), cbr(c, c, 1, 2), cbr(c, c, 1, 4)
            self.up = nn.Upsample(scale_factor=2, mode='bilinear', align_corners=False)
            self.h1 = nn.Sequential(nn.Conv2d(b + c, 16, 1, bias=False), nn.BatchNorm2d(16),
                                    nn.ReLU(inplace=True))
            self.h2 = nn.Conv2d(16, 1, 3, padding=1)

        def forward(self, x):
            x = self.e2(self.e1(x))
            y = self.e5(self.e4(self.e3(x)))
            return self.h2(self.h1(torch.cat([x, self.up(y)], 1)))

    net = HeatNet()
    with torch.no_grad():
        net.h2.bias.fill_(-4.0)         # a rare positive: start near probability 0.02
    return net


def focal_loss(logits, target):
    """CenterNet's penalty-reduced focal loss (alpha 2, beta 4), per ball."""
    import torch
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    pos = target.eq(1.0).float()
    neg = 1.0 - pos
    pos_loss = torch.log(p) * (1 - p) ** 2 * pos
    neg_loss = torch.log(1 - p) * p ** 2 * (1 - target) ** 4 * neg
    n = pos.sum().clamp(min=1.0)
    return -(pos_loss.sum() + neg_loss.sum()) / n


def to_input(images: np.ndarray):
    """uint8 (N, H, W, 3) BGR -> the network's float input (N, 3, H, W) in [-0.5, 0.5]."""
    import torch
    x = torch.from_numpy(images).float().permute(0, 3, 1, 2)
    return x / 255.0 - 0.5


def train(crops: Crops, steps: int, seed: int, batch: int = 48, lr: float = 3e-3,
          progress: Optional[Callable[[int, float], None]] = None,
          augment_every: bool = True, net=None):
    """Train :func:`build_net` on ``crops`` (each drawn crop augmented and flipped at
    random) for ``steps`` Adam steps (one-cycle learning rate), from ``net`` if given (a
    second round) else a new one; returns the network in eval mode. ``progress(step,
    loss)`` is called every 50 steps."""
    import torch
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = build_net() if net is None else net
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps,
                                                pct_start=0.1)
    side = crops.images.shape[1]
    net.train()
    running = None
    for step in range(1, steps + 1):
        idx = rng.integers(len(crops), size=batch)
        imgs = crops.images[idx]
        centres = crops.centres[idx].copy()
        if augment_every:
            imgs = np.stack([augment(im, rng) for im in imgs])
        flip = rng.uniform(size=batch) < 0.5
        imgs[flip] = imgs[flip, :, ::-1]
        centres[flip, 0] = side - 1 - centres[flip, 0]
        tgt = targets(Crops(imgs, centres, crops.radii[idx]))
        loss = focal_loss(net(to_input(np.ascontiguousarray(imgs))),
                          torch.from_numpy(np.ascontiguousarray(tgt)))
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        value = loss.item()
        running = value if running is None else 0.95 * running + 0.05 * value
        if progress is not None and step % 50 == 0:
            progress(step, running)
    net.eval()
    return net


def export_onnx(net, path) -> None:
    """Write ``net`` as ONNX (input ``x`` 1x3xHxW, dynamic H and W; output ``heat``)."""
    import torch
    dummy = torch.zeros(1, 3, 96, 128)
    torch.onnx.export(net, dummy, str(path), input_names=['x'], output_names=['heat'],
                      opset_version=17, dynamic_axes={'x': {2: 'h', 3: 'w'},
                                                      'heat': {2: 'h', 3: 'w'}},
                      dynamo=False)


def metadata(**fields) -> Dict[str, object]:
    """The model's JSON metadata: :data:`FORMAT` and ``fields``."""
    return {'format': FORMAT, 'input': 'BGR area-averaged to the search resolution, '
            '/255 - 0.5, sides multiples of 4', 'output': 'logits at half resolution, '
            'output (i, j) on input (2 i, 2 j)', **fields}


def peak_in_box(heat: np.ndarray, box: Tuple[float, float, float, float], scale: float,
                min_prob: float = 0.05) -> Tuple[bool, float]:
    """Whether the highest peak of ``heat`` (from :class:`pp_vision.search.learned_cue.LearnedCue`)
    falls in a label box (u, v, w, h) of the full frame, the input having been shrunk by
    ``scale``; and that peak's probability."""
    from pp_vision.search.learned_cue import LearnedCue
    pk = LearnedCue.peaks(heat, 1, min_prob)
    if not pk:
        return False, 0.0
    u, v, p = pk[0]
    fu, fv = (u + 0.5) * scale - 0.5, (v + 0.5) * scale - 0.5
    inside = abs(fu - box[0]) <= 0.5 * box[2] and abs(fv - box[1]) <= 0.5 * box[3]
    return inside, p


__all__: List[str] = ['Crops', 'real_crops', 'paste_ball', 'augment', 'pasted_crops',
                      'hard_negatives', 'targets', 'build_net', 'focal_loss', 'train',
                      'export_onnx', 'metadata', 'peak_in_box']
