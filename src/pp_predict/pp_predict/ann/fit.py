"""Fitting one ANN in torch: the forward pass, Levenberg-Marquardt, Adam then L-BFGS.

The nets (tanh hidden layers, linear outputs, inputs and outputs normalized to zero mean and
unit scale) are fitted to the mean-square error of the normalized outputs or, with a weight
per row, of ``weight[i] @ error[i]``; by Levenberg-Marquardt on the flattened parameters
(as in paper 000; Jacobians from ``torch.func``), or by Adam then L-BFGS for larger nets. A
held-out validation part picks the iteration kept (early stopping). The fitted net is
returned as the numpy :class:`~pp_predict.ann.model.Mlp` that inference uses.

Torch is imported when a function here runs, never at import: a robot PC runs the
predictors without it.
"""

from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from pp_predict.ann.model import Mlp
from pp_predict.ann.train_config import TrainConfig


@dataclass
class TrainProgress:
    """One progress report of a training run."""

    net: str                    #: 'net1', 'net2' or 'net'
    restart: int
    iteration: int
    max_iterations: int
    train_loss: float           #: mean-square error, normalized units
    val_loss: float
    note: str = ''


ProgressFn = Callable[[TrainProgress], None]


def import_torch():
    """The torch module; ImportError saying that training needs it."""
    try:
        import torch
    except ImportError as exc:  # pragma: no cover - torch is a training-only dependency
        raise ImportError('training the ANN predictors needs torch') from exc
    return torch


def _shapes(sizes: Sequence[int]) -> List[Tuple[int, int]]:
    return [(sizes[i], sizes[i + 1]) for i in range(len(sizes) - 1)]


def _n_params(sizes: Sequence[int]) -> int:
    return sum(a * b + b for a, b in _shapes(sizes))


def _unflatten(theta, sizes: Sequence[int]):
    layers, k = [], 0
    for a, b in _shapes(sizes):
        w = theta[k:k + a * b].reshape(a, b)
        k += a * b
        layers.append((w, theta[k:k + b]))
        k += b
    return layers


def torch_forward(theta, x, sizes: Sequence[int]):
    """The net's normalized outputs for normalized inputs `x` (N, n_in), flat parameters
    `theta` (torch tensors): tanh hidden layers, linear output layer."""
    torch = import_torch()
    layers = _unflatten(theta, sizes)
    h = x
    for w, b in layers[:-1]:
        h = torch.tanh(h @ w + b)
    w, b = layers[-1]
    return h @ w + b


def _init_theta(sizes: Sequence[int], gen):
    """Glorot-uniform weights, zero biases, from the torch generator `gen`."""
    torch = import_torch()
    parts = []
    for a, b in _shapes(sizes):
        lim = (6.0 / (a + b)) ** 0.5
        parts.append(((torch.rand(a * b, generator=gen, dtype=torch.float64) * 2 - 1) * lim))
        parts.append(torch.zeros(b, dtype=torch.float64))
    return torch.cat(parts)


def _residuals(theta, x, y, w, sizes):
    r = torch_forward(theta, x, sizes) - y
    if w is not None:
        r = (w @ r[:, :, None])[:, :, 0]
    return r


def _lm(theta, x, y, xv, yv, sizes, cfg: TrainConfig, report, w=None, wv=None):
    """Levenberg-Marquardt on the flat parameters; returns (best theta, history)."""
    torch = import_torch()
    from torch.func import jacrev, vmap

    def single(th, xi):
        return torch_forward(th, xi[None, :], sizes)[0]

    jac = vmap(jacrev(single), in_dims=(None, 0))
    n_p = theta.numel()
    eye = torch.eye(n_p, dtype=torch.float64)
    mu = cfg.mu

    def loss(th, xx, yy, ww):
        return float((_residuals(th, xx, yy, ww, sizes) ** 2).mean())

    best, best_val, fails = theta.clone(), loss(theta, xv, yv, wv), 0
    history = []
    cur = loss(theta, x, y, w)
    for it in range(1, cfg.max_iterations + 1):
        r = _residuals(theta, x, y, w, sizes).reshape(-1)
        j = jac(theta, x)
        if w is not None:
            j = w @ j
        j = j.reshape(-1, n_p)
        g = j.T @ r
        h = j.T @ j
        improved = False
        while mu <= cfg.mu_max:
            try:
                step = torch.linalg.solve(h + mu * eye, g)
            except RuntimeError:
                mu *= cfg.mu_increase
                continue
            cand = theta - step
            new = loss(cand, x, y, w)
            if new < cur:
                theta, cur, improved = cand, new, True
                mu = max(mu * cfg.mu_decrease, 1e-20)
                break
            mu *= cfg.mu_increase
        val = loss(theta, xv, yv, wv)
        history.append((cur, val))
        report(it, cur, val, f'mu {mu:.1e}')
        if val < best_val:
            best, best_val, fails = theta.clone(), val, 0
        else:
            fails += 1
        if not improved or fails >= cfg.patience:
            break
    return best, history


def _adam_lbfgs(theta, x, y, xv, yv, sizes, cfg: TrainConfig, report, w=None, wv=None):
    """Full-batch Adam, then L-BFGS; returns (best theta by validation, history)."""
    torch = import_torch()
    theta = theta.clone().requires_grad_(True)

    def loss(th, xx, yy, ww):
        return (_residuals(th, xx, yy, ww, sizes) ** 2).mean()

    with torch.no_grad():
        best, best_val = theta.detach().clone(), float(loss(theta, xv, yv, wv))
    fails, history = 0, []
    total = cfg.adam_iterations + cfg.lbfgs_iterations
    opt = torch.optim.Adam([theta], lr=cfg.adam_lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, max(cfg.adam_iterations, 1))

    def track(it, tr):
        nonlocal best, best_val, fails
        with torch.no_grad():
            val = float(loss(theta, xv, yv, wv))
        history.append((tr, val))
        if val < best_val:
            best, best_val, fails = theta.detach().clone(), val, 0
        else:
            fails += 1
        if it % 50 == 0 or it == total:
            report(it, tr, val, '')

    for it in range(1, cfg.adam_iterations + 1):
        opt.zero_grad()
        lo = loss(theta, x, y, w)
        lo.backward()
        opt.step()
        sched.step()
        track(it, float(lo.detach()))
    if cfg.lbfgs_iterations > 0:
        opt = torch.optim.LBFGS([theta], lr=1.0, max_iter=1, history_size=50,
                                line_search_fn='strong_wolfe')
        fails = 0

        def closure():
            opt.zero_grad()
            lo = loss(theta, x, y, w)
            lo.backward()
            return lo

        for it in range(cfg.adam_iterations + 1, total + 1):
            lo = opt.step(closure)
            track(it, float(lo.detach()))
            if fails >= cfg.patience:
                break
    return best, history


def _normalizer(a: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Mean and scale of each column; a column that (nearly) does not vary, like time
    stamps at a fixed frame rate, gets a scale of at least 1e-3 of its mean (1 if zero),
    so that its rounding noise is not blown up into a feature."""
    mean = a.mean(axis=0)
    scale = np.maximum(a.std(axis=0), 1e-3 * np.abs(mean))
    return mean, np.where(scale > 0.0, scale, 1.0)


def train_net(x: np.ndarray, y: np.ndarray, train_idx: np.ndarray, val_idx: np.ndarray,
              hidden: Sequence[int], cfg: TrainConfig, seed: int, name: str = 'net',
              progress: Optional[ProgressFn] = None,
              weight: Optional[np.ndarray] = None) -> Tuple[Mlp, Dict[str, object]]:
    """Fit one net to map `x` (n, n_in) to `y` (n, n_out); rows `train_idx` are fitted,
    rows `val_idx` pick the iteration kept. With `weight` (n, n_out, n_out) the loss is the
    mean square of ``weight[i] @ error[i]`` (errors in physical units), else of the
    normalized errors. Returns the numpy net and its training record."""
    torch = import_torch()
    x_mean, x_scale = _normalizer(x[train_idx])
    y_mean, y_scale = _normalizer(y[train_idx])
    xn = (x - x_mean) / x_scale
    yn = (y - y_mean) / y_scale
    skip = None
    if cfg.residual:
        a = xn[train_idx]
        skip = np.linalg.solve(a.T @ a + cfg.ridge * len(a) * np.eye(a.shape[1]),
                               a.T @ yn[train_idx])
        yn = yn - xn @ skip
    sizes = [x.shape[1]] + list(hidden) + [y.shape[1]]
    wt = wv = None
    if weight is not None:
        w = weight * y_scale[None, None, :]
        # unit loss for the constant (mean, or linear-map) prediction on the training rows
        r0 = (w[train_idx] @ yn[train_idx][:, :, None])[:, :, 0]
        w = w / np.sqrt(np.mean(r0 ** 2))
        wt = torch.as_tensor(w[train_idx], dtype=torch.float64)
        wv = torch.as_tensor(w[val_idx], dtype=torch.float64)
    xt = torch.as_tensor(xn[train_idx], dtype=torch.float64)
    yt = torch.as_tensor(yn[train_idx], dtype=torch.float64)
    xv = torch.as_tensor(xn[val_idx], dtype=torch.float64)
    yv = torch.as_tensor(yn[val_idx], dtype=torch.float64)
    best = None
    runs = []
    for restart in range(cfg.restarts):
        gen = torch.Generator().manual_seed(int(seed) * 1000 + restart)
        theta0 = _init_theta(sizes, gen)

        def report(it, tr, val, note, restart=restart):
            if progress is not None:
                max_it = cfg.max_iterations if cfg.optimizer == 'lm' else \
                    cfg.adam_iterations + cfg.lbfgs_iterations
                progress(TrainProgress(name, restart, it, max_it, tr, val, note))

        fit = _lm if cfg.optimizer == 'lm' else _adam_lbfgs
        theta, history = fit(theta0, xt, yt, xv, yv, sizes, cfg, report, wt, wv)
        with torch.no_grad():
            val = float((_residuals(theta, xv, yv, wv, sizes) ** 2).mean())
            tr = float((_residuals(theta, xt, yt, wt, sizes) ** 2).mean())
        runs.append({'restart': restart, 'iterations': len(history), 'train_loss': tr,
                     'val_loss': val, 'history': [[float(a), float(b)] for a, b in history]})
        if best is None or val < best[1]:
            best = (theta, val, restart)
    theta = best[0].detach().numpy().copy()
    layers = _unflatten(theta, sizes)
    net = Mlp([w.copy() for w, _ in layers], [b.copy() for _, b in layers],
              x_mean, x_scale, y_mean, y_scale, skip)
    record = {'sizes': sizes, 'parameters': _n_params(sizes), 'residual': cfg.residual,
              'best_restart': best[2], 'runs': runs}
    return net, record
