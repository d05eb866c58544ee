"""Training of the distilled cascade's outgoing-ball net (:mod:`pp_racket.distilled`) on a
teacher's plans, with torch (CPU, float64, seeded: deterministic on one machine).

Inputs and outputs are normalized with the training rows' means and standard deviations.
The loss is the weighted mean-square error of the normalized outputs (OUTPUT_WEIGHTS: the
outgoing velocity counts most; it is what the racket makes). Adam on minibatches with a
cosine learning-rate decay; the epoch kept is the one best on the validation rows (checked
every ``check_every`` epochs). :func:`fine_tune` goes on from a model with more rows (the
hard examples) at a lower rate.
"""

import math
import time
from dataclasses import asdict, dataclass
from typing import Callable, Dict, Optional, Sequence, Tuple

import numpy as np

from pp_racket import cascade_train
from pp_racket.distilled import DistilledModel, net_rows, NET_INPUTS, OUTPUTS, PLAN_INPUTS

#: loss weight of each of the net's outputs (NET_OUTPUTS: the corrections of v x, y, z and
#: of the flight time, the apex)
OUTPUT_WEIGHTS = (1.0, 1.0, 1.0, 0.25, 0.25)

ProgressFn = Callable[[str], None]


@dataclass(frozen=True)
class DistillTrainConfig:
    """The net's size and the optimizer's settings."""

    layers: Tuple[int, ...] = (48, 48)     #: tanh units per hidden layer
    epochs: int = 300
    batch: int = 256
    learning_rate: float = 3e-3
    weight_decay: float = 0.0
    check_every: int = 10
    seed: int = 0                          #: initialization and batch order


def import_torch():
    """The torch module; ImportError saying that training needs it."""
    return cascade_train.import_torch('the distilled cascade')


def _normalization(x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    mean, scale = x.mean(axis=0), x.std(axis=0)
    return mean, np.where(scale > 1e-12, scale, 1.0)


class _Net:
    """The torch twin of DistilledModel (tanh hidden layers, linear output)."""

    def __init__(self, torch, sizes: Sequence[int], gen) -> None:
        self.torch = torch
        self.params = []
        for n_in, n_out in zip(sizes, sizes[1:]):
            bound = 1.0 / math.sqrt(n_in)
            w = (torch.rand(n_in, n_out, generator=gen, dtype=torch.float64) * 2 - 1) * bound
            b = torch.zeros(n_out, dtype=torch.float64)
            self.params += [w.requires_grad_(), b.requires_grad_()]

    def __call__(self, x):
        h = x
        pairs = list(zip(self.params[0::2], self.params[1::2]))
        for w, b in pairs[:-1]:
            h = self.torch.tanh(h @ w + b)
        w, b = pairs[-1]
        return h @ w + b

    def numpy(self):
        p = [t.detach().numpy().copy() for t in self.params]
        return list(zip(p[0::2], p[1::2]))

    def load(self, weights):
        with self.torch.no_grad():
            for t, a in zip(self.params, [a for wb in weights for a in wb]):
                t.copy_(self.torch.from_numpy(np.asarray(a, dtype=float)))


def _fit(net: _Net, xn, yn, xv, yv, epochs: int, batch: int, lr: float, wd: float,
         check_every: int, gen, row_weight=None, progress: Optional[ProgressFn] = None,
         label: str = '') -> Dict[str, float]:
    torch = net.torch
    w_out = torch.tensor(OUTPUT_WEIGHTS, dtype=torch.float64)
    opt = torch.optim.Adam(net.params, lr=lr, weight_decay=wd)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, max(1, epochs))
    n = xn.shape[0]
    rw = (torch.ones(n, dtype=torch.float64) if row_weight is None
          else torch.from_numpy(np.asarray(row_weight, dtype=float)))

    def val_loss():
        with torch.no_grad():
            return float((((net(xv) - yv) ** 2) * w_out).mean())

    best, best_epoch, best_weights = val_loss(), 0, net.numpy()
    for epoch in range(1, epochs + 1):
        order = torch.randperm(n, generator=gen)
        for k in range(0, n, batch):
            idx = order[k:k + batch]
            opt.zero_grad()
            err = ((net(xn[idx]) - yn[idx]) ** 2 * w_out).mean(dim=1)
            loss = (err * rw[idx]).sum() / rw[idx].sum()
            loss.backward()
            opt.step()
        sched.step()
        if epoch % check_every == 0 or epoch == epochs:
            v = val_loss()
            if v < best:
                best, best_epoch, best_weights = v, epoch, net.numpy()
            if progress and epoch % (check_every * 10) == 0:
                progress(f'{label}epoch {epoch}/{epochs}: validation loss {v:.3e} '
                         f'(best {best:.3e} at {best_epoch})')
    net.load(best_weights)
    return {'validation_loss': best, 'best_epoch': best_epoch}


def train(train_x: np.ndarray, train_y: np.ndarray, val_x: np.ndarray, val_y: np.ndarray,
          config: DistillTrainConfig = DistillTrainConfig(),
          metadata: Optional[Dict[str, object]] = None,
          progress: Optional[ProgressFn] = None) -> DistilledModel:
    """The net fitted to the plans (train_x: rows of PLAN_INPUTS, the request's and the
    racket's numbers; train_y: of OUTPUTS; the net's own rows from
    pp_racket.distilled.net_rows), the epoch kept chosen on (val_x, val_y)."""
    torch = import_torch()
    torch.set_num_threads(1)
    if train_x.shape[1] != len(PLAN_INPUTS) or train_y.shape[1] != len(OUTPUTS):
        raise ValueError(f'rows must be {len(PLAN_INPUTS)} inputs -> {len(OUTPUTS)} outputs')
    train_x, train_y = net_rows(train_x, train_y)
    val_x, val_y = net_rows(val_x, val_y)
    gen = torch.Generator().manual_seed(config.seed)
    x_mean, x_scale = _normalization(train_x)
    y_mean, y_scale = _normalization(train_y)
    t0 = time.perf_counter()

    def t(a, mean, scale):
        return torch.from_numpy((a - mean) / scale)

    net = _Net(torch, (len(NET_INPUTS), *config.layers, len(OUTPUTS)), gen)
    fit = _fit(net, t(train_x, x_mean, x_scale), t(train_y, y_mean, y_scale),
               t(val_x, x_mean, x_scale), t(val_y, y_mean, y_scale), config.epochs,
               config.batch, config.learning_rate, config.weight_decay, config.check_every,
               gen, progress=progress)
    meta = dict(metadata or {}, train=dict(asdict(config), **fit,
                                           rows=int(len(train_x)),
                                           training_time_s=round(time.perf_counter() - t0, 1)))
    return DistilledModel(net.numpy(), x_mean, x_scale, y_mean, y_scale, meta)


def fine_tune(model: DistilledModel, train_x: np.ndarray, train_y: np.ndarray,
              val_x: np.ndarray, val_y: np.ndarray, row_weight: Optional[np.ndarray] = None,
              epochs: int = 150, learning_rate: float = 1e-3, seed: int = 1,
              config: DistillTrainConfig = DistillTrainConfig(),
              progress: Optional[ProgressFn] = None) -> DistilledModel:
    """`model` trained on from its weights with the rows given (as :func:`train` takes
    them; its normalization kept)."""
    torch = import_torch()
    torch.set_num_threads(1)
    train_x, train_y = net_rows(train_x, train_y)
    val_x, val_y = net_rows(val_x, val_y)
    gen = torch.Generator().manual_seed(seed)
    net = _Net(torch, (len(NET_INPUTS), *[w.shape[1] for w, _ in model.weights[:-1]],
                       len(OUTPUTS)), gen)
    net.load(model.weights)

    def t(a, mean, scale):
        return torch.from_numpy((a - mean) / scale)

    t0 = time.perf_counter()
    fit = _fit(net, t(train_x, model.x_mean, model.x_scale),
               t(train_y, model.y_mean, model.y_scale), t(val_x, model.x_mean, model.x_scale),
               t(val_y, model.y_mean, model.y_scale), epochs, config.batch, learning_rate,
               config.weight_decay, config.check_every, gen, row_weight, progress,
               'fine-tune: ')
    meta = dict(model.metadata, fine_tune=dict(fit, epochs=epochs, learning_rate=learning_rate,
                                               rows=int(len(train_x)),
                                               time_s=round(time.perf_counter() - t0, 1)))
    return DistilledModel(net.numpy(), model.x_mean, model.x_scale, model.y_mean,
                          model.y_scale, meta)
