"""Training of paper 004's cascade (section 2.2): each Part on its own truth, in torch.

The Parts (:mod:`pp_racket.cascade`) are fitted one by one on a strike data set
(:mod:`pp_racket.strike_data`), each with the truth of the data set as its inputs and
targets, as paper 004 trains them:

* Part 1: (dx0, dy0, dz0, V_in, a_iz) -> t0;
* Part 2: the recurrent net from the true dz0, t0 and a_iz to the true dz_1..dz_9, run
  free (each step reads its own previous output, as at inference), the loss over all steps;
* Part 3: (true dz_9, t0 / 10) -> the true V_oz;
* Part 4: (V_in, V_out, a_iz) -> the racket's angles (and speed), with V_out's horizontal
  part from Eq. 1 and the true t0 (the drag bias of Eq. 1 is then the same in training and
  at inference) and the true V_oz.

The loss is the mean-square error of the normalized outputs (inputs and outputs scaled to
zero mean and unit standard deviation of the training set) plus ``weight_decay`` times the
squared weights. Full-batch Adam with the validation loss checked every ``eval_every``
epochs (the epoch kept is the best on validation), then L-BFGS from there (kept when it
improves the validation loss). Every learning rate and weight decay of the grid and every
restart is tried; the best on the validation set is kept, per Part. The validation set
comes from another generator seed than the training set; the test seed is left to the
benchmark. float64, one torch thread, seeded: deterministic.

Torch is imported when training runs, never at import: the planner is plain numpy.
"""

import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from pp_racket.base import PlannerConfig, SPEED_FIXED, SPEED_FREE
from pp_racket.cascade import CascadeModel, CascadePlanner, Dense, HIDDEN, Recurrent, save_model
from pp_racket.strike_data import (ablation_report, check_bits, DataLike, describe,
                                   part1_inputs, part4_inputs, racket_targets, reverse_times,
                                   report_landing, REVERSE_STEPS, speed_setting, StrikeDataset,
                                   truth_v_out)

_LOG = logging.getLogger(__name__)

ProgressFn = Callable[[str], None]
#: paper 004's ablation, Part 1..4 (1 = network, 0 = truth)
ABLATION = ('0001', '0011', '0111', '1111')


@dataclass(frozen=True)
class CascadeTrainConfig:
    """Settings of one cascade training run (the grid is searched on validation)."""

    hidden: Tuple[int, int, int, int] = HIDDEN      #: paper 004 Table II
    epochs: int = 2500                              #: full-batch Adam epochs per try
    learning_rates: Tuple[float, ...] = (3e-3, 1e-2)
    weight_decays: Tuple[float, ...] = (0.0, 1e-4)  #: on the normalized-unit weights
    restarts: int = 1                               #: initializations per grid point
    lbfgs_iterations: int = 200                     #: after Adam (0: none)
    eval_every: int = 25                            #: validation check period [epochs]
    seed: int = 0
    #: Part bits whose executed landing error on validation goes in the metadata
    landing_ablation: Tuple[str, ...] = ABLATION
    #: our deviation: Parts 1 and 4 also read the incoming spin (pp_racket.cascade)
    spin_input: bool = False

    def __post_init__(self) -> None:
        if len(self.hidden) != 4 or any(int(h) < 1 for h in self.hidden):
            raise ValueError(f'hidden: four sizes >= 1, got {self.hidden!r}')
        if self.epochs < 1 or self.restarts < 1 or self.eval_every < 1:
            raise ValueError('epochs, restarts, eval_every: must be >= 1')
        if self.lbfgs_iterations < 0:
            raise ValueError('lbfgs_iterations: must be >= 0')
        if not self.learning_rates or any(lr <= 0.0 for lr in self.learning_rates):
            raise ValueError('learning_rates: at least one, each > 0')
        if not self.weight_decays or any(wd < 0.0 for wd in self.weight_decays):
            raise ValueError('weight_decays: at least one, each >= 0')
        for bits in self.landing_ablation:
            check_bits(bits, 4)


def import_torch(what: str = 'the cascade'):
    """The torch module; ImportError saying that training `what` needs it."""
    try:
        import torch
    except ImportError as exc:  # pragma: no cover - torch is a training-only dependency
        raise ImportError(f'training {what} needs torch (pip install torch)') from exc
    return torch


def _norm(x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    x = np.asarray(x, dtype=float)
    mean = x.mean(axis=0)
    scale = x.std(axis=0)
    return mean, np.where(scale > 1e-12, scale, 1.0)


# ---- the Parts' data -----------------------------------------------------------------------

def part_data(ds: StrikeDataset, spin_input: bool = False
              ) -> Dict[str, Tuple[np.ndarray, np.ndarray]]:
    """(inputs, targets) of every Part from the truth of `ds`; Part 2's inputs are
    (dz0, t0, a_iz) and its targets dz_1..dz_9; with `spin_input` Parts 1 and 4 also read
    the incoming spin."""
    a_z = ds.a_in[:, 2]
    t0 = ds.flight_time
    x1 = part1_inputs(ds.hit, ds.landing, ds.v_in, a_z)
    x4 = part4_inputs(ds.v_in, truth_v_out(ds), a_z)
    if spin_input:
        x1, x4 = np.column_stack([x1, ds.w_in]), np.column_stack([x4, ds.w_in])
    return {
        'part1': (x1, t0[:, None]),
        'part2': (np.column_stack([ds.dz_reverse[:, 0], t0, a_z]), ds.dz_reverse[:, 1:]),
        'part3': (np.column_stack([ds.dz_reverse[:, -1], t0 / REVERSE_STEPS]),
                  ds.v_out[:, 2:3]),
        'part4': (x4, racket_targets(ds)),
    }


def _part2_norm(ds: StrikeDataset) -> Tuple[np.ndarray, np.ndarray]:
    """Normalization of Part 2's (dz, t, a_iz) over every step of the training set."""
    dz_m, dz_s = _norm(ds.dz_reverse.reshape(-1))
    t_m, t_s = _norm(reverse_times(ds.flight_time).reshape(-1))
    a_m, a_s = _norm(ds.a_in[:, 2])
    return np.array([dz_m, t_m, a_m]), np.array([dz_s, t_s, a_s])


# ---- torch nets ----------------------------------------------------------------------------

def _uniform(torch, gen, shape, fan_in: int):
    bound = 1.0 / np.sqrt(fan_in)
    return ((torch.rand(shape, generator=gen, dtype=torch.float64) * 2.0 - 1.0)
            * bound).requires_grad_(True)


def _dense_init(torch, gen, n_in: int, hidden: int, n_out: int):
    return [_uniform(torch, gen, (n_in, hidden), n_in), _uniform(torch, gen, (hidden,), n_in),
            _uniform(torch, gen, (hidden, n_out), hidden),
            _uniform(torch, gen, (n_out,), hidden)]


def _dense_forward(torch, params, xn):
    w1, b1, w2, b2 = params
    return torch.tanh(xn @ w1 + b1) @ w2 + b2


def _rnn_init(torch, gen, hidden: int):
    return [_uniform(torch, gen, (3, hidden), 3), _uniform(torch, gen, (hidden, hidden), hidden),
            _uniform(torch, gen, (hidden,), hidden), _uniform(torch, gen, (hidden, 1), hidden),
            _uniform(torch, gen, (1,), hidden)]


def rnn_forward(torch, params, dz0n, tn, an):
    """Part 2's normalized outputs (N, 9) from normalized dz0 (N,), times (N, 10) and a_iz
    (N,): each step reads the previous output (free running). Steps 2..9 run with the
    fed-back output folded into the state matrix, as :class:`~pp_racket.cascade.Recurrent`
    does."""
    wx, wh, b, wo, bo = params
    # step T reads the time t_{T-1}: column T - 1 of tn
    drive = tn[:, :REVERSE_STEPS - 1, None] * wx[1] + (an[:, None] * wx[2] + b)[:, None, :]
    state = torch.relu(dz0n[:, None] * wx[0] + drive[:, 0])
    folded = wh + wo @ wx[:1]
    drive = drive + bo * wx[0]
    states = [state]
    for step in range(2, REVERSE_STEPS):
        state = torch.relu(state @ folded + drive[:, step - 1])
        states.append(state)
    return (torch.stack(states, dim=1) @ wo)[..., 0] + bo


# ---- fitting -------------------------------------------------------------------------------

def _fit(torch, init: Callable[[object], List], loss_of: Callable[[List, str], object],
         weights: Sequence[int], cfg: CascadeTrainConfig, seed: int, label: str,
         progress: Optional[ProgressFn]) -> Tuple[List[np.ndarray], Dict[str, object]]:
    """Every (learning rate, weight decay, restart); the parameters best on validation.

    `loss_of(params, split)` is the normalized MSE on 'train' or 'validation'; the
    parameters at the indices `weights` are weights (decayed), the others biases."""
    best: Tuple[float, Optional[List[np.ndarray]], Dict[str, object]] = (np.inf, None, {})
    tries = 0
    for lr in cfg.learning_rates:
        for wd in cfg.weight_decays:
            for restart in range(cfg.restarts):
                gen = torch.Generator().manual_seed(seed * 1000 + tries)
                tries += 1
                params = init(gen)

                def objective():
                    loss = loss_of(params, 'train')
                    if wd > 0.0:
                        loss = loss + wd * sum((params[i] ** 2).sum() for i in weights)
                    return loss

                def val_loss() -> float:
                    with torch.no_grad():
                        return float(loss_of(params, 'validation'))

                opt = torch.optim.Adam(params, lr=lr)
                kept = (val_loss(), [p.detach().clone() for p in params], 0)
                for epoch in range(1, cfg.epochs + 1):
                    opt.zero_grad()
                    objective().backward()
                    opt.step()
                    if epoch % cfg.eval_every == 0 or epoch == cfg.epochs:
                        v = val_loss()
                        if v < kept[0]:
                            kept = (v, [p.detach().clone() for p in params], epoch)
                    if progress and epoch % 1000 == 0:
                        progress(f'{label} lr {lr:g} wd {wd:g} restart {restart}: epoch '
                                 f'{epoch}/{cfg.epochs} validation {kept[0]:.3e}')
                with torch.no_grad():
                    for p, q in zip(params, kept[1]):
                        p.copy_(q)
                polished = False
                if cfg.lbfgs_iterations:
                    lbfgs = torch.optim.LBFGS(params, max_iter=cfg.lbfgs_iterations,
                                              line_search_fn='strong_wolfe')

                    def closure():
                        lbfgs.zero_grad()
                        loss = objective()
                        loss.backward()
                        return loss
                    lbfgs.step(closure)
                    v = val_loss()
                    if np.isfinite(v) and v < kept[0]:
                        kept = (v, [p.detach().clone() for p in params], kept[2])
                        polished = True
                with torch.no_grad():
                    train_loss = float(loss_of(kept[1], 'train'))
                record = {'learning_rate': lr, 'weight_decay': wd, 'restart': restart,
                          'adam_epoch_kept': kept[2], 'lbfgs_kept': polished,
                          'train_loss': train_loss, 'validation_loss': kept[0]}
                if progress:
                    progress(f'{label} lr {lr:g} wd {wd:g} restart {restart}: train '
                             f'{train_loss:.3e} validation {kept[0]:.3e}')
                if kept[0] < best[0]:
                    best = (kept[0], [p.detach().numpy().copy() for p in kept[1]], record)
    if best[1] is None:
        raise RuntimeError(f'{label}: no finite validation loss in {tries} tries')
    return best[1], dict(best[2], tries=tries)


def _fit_dense(torch, name: str, train: Tuple[np.ndarray, np.ndarray],
               val: Tuple[np.ndarray, np.ndarray], hidden: int, cfg: CascadeTrainConfig,
               seed: int, progress) -> Tuple[Dense, Dict[str, object]]:
    x_mean, x_scale = _norm(train[0])
    y_mean, y_scale = _norm(train[1])
    sets = {split: (torch.tensor((x - x_mean) / x_scale), torch.tensor((y - y_mean) / y_scale))
            for split, (x, y) in (('train', train), ('validation', val))}

    def loss_of(params, split):
        x, y = sets[split]
        return ((_dense_forward(torch, params, x) - y) ** 2).mean()

    n_in, n_out = train[0].shape[1], train[1].shape[1]
    params, record = _fit(torch, lambda g: _dense_init(torch, g, n_in, hidden, n_out), loss_of,
                          (0, 2), cfg, seed, name, progress)
    w1, b1, w2, b2 = params
    return Dense(w1, b1, w2, b2, x_mean, x_scale, y_mean, y_scale), record


def _fit_recurrent(torch, train_ds: StrikeDataset, val_ds: StrikeDataset, hidden: int,
                   cfg: CascadeTrainConfig, seed: int, progress
                   ) -> Tuple[Recurrent, Dict[str, object]]:
    x_mean, x_scale = _part2_norm(train_ds)

    def tensors(ds):
        dz = (ds.dz_reverse - x_mean[0]) / x_scale[0]
        tn = (reverse_times(ds.flight_time) - x_mean[1]) / x_scale[1]
        an = (ds.a_in[:, 2] - x_mean[2]) / x_scale[2]
        return (torch.tensor(dz[:, 0]), torch.tensor(tn), torch.tensor(an),
                torch.tensor(dz[:, 1:]))
    sets = {'train': tensors(train_ds), 'validation': tensors(val_ds)}

    def loss_of(params, split):
        dz0, tn, an, target = sets[split]
        return ((rnn_forward(torch, params, dz0, tn, an) - target) ** 2).mean()

    params, record = _fit(torch, lambda g: _rnn_init(torch, g, hidden), loss_of, (0, 1, 3), cfg,
                          seed, 'part2', progress)
    wx, wh, b, wo, bo = params
    return Recurrent(wx, wh, b, wo, bo, x_mean, x_scale), record


# ---- validation figures --------------------------------------------------------------------

def part_errors(model: CascadeModel, ds: StrikeDataset) -> Dict[str, float]:
    """RMS error of each Part on `ds` with the truth as its inputs, in physical units."""
    data = part_data(ds, model.inputs == 'spin')
    x1, y1 = data['part1']
    dz = model.part2.run(ds.dz_reverse[:, 0], ds.flight_time, ds.a_in[:, 2])
    x3, y3 = data['part3']
    x4, y4 = data['part4']
    e4 = model.part4(x4) - y4
    out = {
        'part1_t0_rms_ms': float(np.sqrt(np.mean((model.part1(x1) - y1) ** 2)) * 1e3),
        'part2_dz_rms_mm': float(np.sqrt(np.mean((dz[:, 1:] - ds.dz_reverse[:, 1:]) ** 2))
                                 * 1e3),
        'part2_dz9_rms_mm': float(np.sqrt(np.mean((dz[:, -1] - ds.dz_reverse[:, -1]) ** 2))
                                  * 1e3),
        'part3_voz_rms_m_s': float(np.sqrt(np.mean((model.part3(x3) - y3) ** 2))),
        'part4_alpha_rms_deg': float(np.degrees(np.sqrt(np.mean(e4[:, 0] ** 2)))),
        'part4_beta_rms_deg': float(np.degrees(np.sqrt(np.mean(e4[:, 1] ** 2)))),
    }
    if e4.shape[1] == 3:
        out['part4_speed_rms_m_s'] = float(np.sqrt(np.mean(e4[:, 2] ** 2)))
    return out


def landing_ablation(model: CascadeModel, ds: StrikeDataset,
                     ablation: Sequence[str] = ABLATION) -> Dict[str, Dict[str, object]]:
    """Executed landing error on `ds` per Part bits (each sample aimed at its own landing,
    its ball hit with the nominal racket, as the data was made): mean/SD/p95 [mm] of the
    balls that landed on the opponent's half and the share that did."""
    planner = CascadePlanner(model, _config_of(model.metadata))
    return ablation_report(planner, ds, ablation)


def _config_of(meta: Dict[str, object]) -> PlannerConfig:
    if meta['speed_mode'] == SPEED_FREE:
        return PlannerConfig(speed_mode=SPEED_FREE)
    return PlannerConfig(speed_mode=SPEED_FIXED, racket_speed=float(meta['racket_speed']),
                         swing_direction=tuple(meta['swing_direction']))


# ---- the whole run -------------------------------------------------------------------------

def train(train_ds: StrikeDataset, val_ds: StrikeDataset,
          cfg: Optional[CascadeTrainConfig] = None,
          progress: Optional[ProgressFn] = None) -> Tuple[CascadeModel, Dict[str, object]]:
    """Fit the four Parts on `train_ds`, every choice made on `val_ds`."""
    cfg = cfg or CascadeTrainConfig()
    torch = import_torch()
    setting = speed_setting(train_ds)
    if speed_setting(val_ds) != setting:
        raise ValueError(f'validation: made with {speed_setting(val_ds)}, the training set '
                         f'with {setting}')
    if train_ds.seed >= 0 and train_ds.seed == val_ds.seed:
        raise ValueError(f'validation: seed {val_ds.seed} is the training seed; the sets '
                         'must come from disjoint seeds')
    if len(train_ds) < 8 or len(val_ds) < 2:
        raise ValueError(f'train/validation: need >= 8 and >= 2 samples, got '
                         f'{len(train_ds)} and {len(val_ds)}')
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    t_start = time.perf_counter()
    try:
        tr, va = part_data(train_ds, cfg.spin_input), part_data(val_ds, cfg.spin_input)
        h1, h2, h3, h4 = (int(h) for h in cfg.hidden)
        records = {}
        part1, records['part1'] = _fit_dense(torch, 'part1', tr['part1'], va['part1'], h1, cfg,
                                             cfg.seed + 1, progress)
        part2, records['part2'] = _fit_recurrent(torch, train_ds, val_ds, h2, cfg,
                                                 cfg.seed + 2, progress)
        part3, records['part3'] = _fit_dense(torch, 'part3', tr['part3'], va['part3'], h3, cfg,
                                             cfg.seed + 3, progress)
        part4, records['part4'] = _fit_dense(torch, 'part4', tr['part4'], va['part4'], h4, cfg,
                                             cfg.seed + 4, progress)
    finally:
        torch.set_num_threads(threads)
    elapsed = time.perf_counter() - t_start
    meta: Dict[str, object] = dict(setting)
    meta.update({
        'inputs': 'spin' if cfg.spin_input else 'paper',
        'method': 'paper 004 cascade (section 2.2, Table II sizes)',
        'landing_convention': 'dz0 runs from the hit point (ball centre) to the ball centre '
                              'at the landing: target z + ball radius',
        'part4_v_out': 'Eq. 1 horizontal from the true t0, true V_oz',
        'config': asdict(cfg), 'training_time_s': round(elapsed, 2), 'parts': records,
        'torch_version': torch.__version__,
    })
    model = CascadeModel(part1, part2, part3, part4, meta)
    meta['parameters'] = model.n_parameters
    meta['validation_part_errors'] = part_errors(model, val_ds)
    meta['train_part_errors'] = part_errors(model, train_ds)
    return model, meta


def train_and_save(out_path: Union[str, Path], train_data: DataLike, validation_data: DataLike,
                   config: Optional[CascadeTrainConfig] = None,
                   progress: Optional[ProgressFn] = None,
                   test_seed: Optional[int] = None) -> Dict[str, object]:
    """Train on `train_data`, choose on `validation_data` (strike data files or sets), write
    the model to `out_path` (.npz, with .json metadata beside) and return the metadata
    (data seeds and sizes, validation error per Part and executed landing error per
    ablation, training time, parameter count). `test_seed` is only recorded (the seed the
    benchmark tests with)."""
    cfg = config or CascadeTrainConfig()
    train_ds, train_desc = describe(train_data)
    val_ds, val_desc = describe(validation_data)
    model, meta = train(train_ds, val_ds, cfg, progress)
    meta['data'] = {'train': train_desc, 'validation': val_desc, 'test_seed': test_seed,
                    'generator': train_ds.metadata.get('generator'),
                    'generator_config': train_ds.metadata.get('config')}
    if cfg.landing_ablation:
        t0 = time.perf_counter()
        meta['validation_landing'] = landing_ablation(model, val_ds, cfg.landing_ablation)
        meta['validation_landing_time_s'] = round(time.perf_counter() - t0, 2)
        report_landing(progress, meta['validation_landing'])
    model.metadata = meta
    save_model(model, out_path)
    return meta
