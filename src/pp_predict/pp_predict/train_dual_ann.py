"""Training of the dual-ANN predictor and its single-ANN baseline (paper 000, 3.4 and 4.1).

``train_and_save`` (behind ``pp train``) reads a trajectory CSV, builds the training set
(:mod:`pp_predict.ann_training_set`: the first K observations of each flight and the
coefficients fitted to its own samples before and after its bounce), fits the nets
(:mod:`pp_predict.ann_fit`, torch) and writes the model (:mod:`pp_predict.ann_model`).

:class:`TrainConfig` holds every choice of a run: the nets' inputs and sizes, the loss (the
mean-square error of the normalized outputs, the paper's, or with ``loss='positions'`` the
mean square position error the coefficient error makes over the segment's own sample
times), ``net2_input='net1'`` (net 2 trained on net 1's outputs instead of the fitted
coefficients), ``residual`` (each net learns the residual of a ridge least-squares linear
map, kept as a fixed skip term), the optimizer and its stopping. Everything is
deterministic from the seed (numpy and torch seeded, one torch thread, float64).
``PRESETS`` holds the configurations of the shipped models.

Torch is needed for training only (it is imported when training runs); the trained model is
plain numpy (:mod:`pp_predict.dual_ann`).
"""

import dataclasses
import hashlib
import json
import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Dict, Optional, Tuple, Union

import numpy as np

from pp_common.trajectory_io import read_trajectories
from pp_predict.ann_fit import import_torch, ProgressFn, train_net, TrainProgress
from pp_predict.ann_model import AnnModel, KINDS, save_model, SINGLE_OUTPUTS
from pp_predict.ann_poly import BOUNCE_Z, check_degrees, coefficient_names, DEGREES
from pp_predict.ann_training_set import build_training_set, TrainingSet

_LOG = logging.getLogger(__name__)

OPTIMIZERS = ('lm', 'adam_lbfgs')
NET2_INPUTS = ('fit', 'net1')
LOSSES = ('coefficients', 'positions')


@dataclass
class TrainConfig:
    """Settings of one training run (the defaults: the paper's reference configuration,
    without the time stamps, as the shipped `dual_ann`)."""

    kind: str = 'dual'                      #: 'dual' (two nets) or 'single' (baseline)
    observations: int = 10                  #: K, first observations the first net reads
    with_time: bool = False                 #: time stamps among the inputs (40, else 30)
    hidden1: Tuple[int, ...] = (10,)        #: hidden layers of net 1 (or the single net)
    hidden2: Tuple[int, ...] = (20,)        #: hidden layers of net 2
    residual: bool = False                  #: nets learn the residual of a linear map
    ridge: float = 1e-6                     #: ridge of that linear map (normalized units)
    net2_input: str = 'fit'                 #: net 2 trained on 'fit' coefficients or 'net1'
    #: 'coefficients': MSE of the normalized coefficients (paper); 'positions': mean square
    #: position error over the segment's sample times that the coefficient error makes
    loss: str = 'coefficients'
    optimizer: str = 'lm'                   #: 'lm' (paper) or 'adam_lbfgs'
    max_iterations: int = 300               #: LM iterations (the paper's epochs: 10,000)
    mu: float = 1e-3                        #: LM initial damping (MATLAB trainlm's)
    mu_decrease: float = 0.1
    mu_increase: float = 10.0
    mu_max: float = 1e10
    adam_iterations: int = 2000             #: full-batch Adam steps (adam_lbfgs)
    adam_lr: float = 1e-2
    lbfgs_iterations: int = 300             #: L-BFGS steps after Adam (adam_lbfgs)
    validation_fraction: float = 0.15       #: part of the trajectories held out to stop
    patience: int = 50                      #: stop after this many iterations without a
    #: better validation loss
    restarts: int = 1                       #: initializations per net; best validation kept
    seed: int = 0
    strike_x: float = 0.4                   #: [m] strike plane of the single net's targets
    bounce_z: float = BOUNCE_Z              #: [m] bounce height used by the predictor
    min_segment: int = 5                    #: fewest samples of a fitted segment
    #: polynomial degrees (x, y, z) of the pre- and post-bounce segments (paper: 1, 1, 2)
    degrees_pre: Tuple[int, ...] = DEGREES
    degrees_post: Tuple[int, ...] = DEGREES

    def __post_init__(self) -> None:
        self.hidden1 = tuple(int(h) for h in self.hidden1)
        self.hidden2 = tuple(int(h) for h in self.hidden2)
        self.degrees_pre = check_degrees(self.degrees_pre)
        self.degrees_post = check_degrees(self.degrees_post)
        if self.kind not in KINDS:
            raise ValueError(f'kind: must be one of {KINDS}, got {self.kind!r}')
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f'optimizer: must be one of {OPTIMIZERS}, got {self.optimizer!r}')
        if self.net2_input not in NET2_INPUTS:
            raise ValueError(f'net2_input: must be one of {NET2_INPUTS}, got '
                             f'{self.net2_input!r}')
        if self.loss not in LOSSES:
            raise ValueError(f'loss: must be one of {LOSSES}, got {self.loss!r}')
        if self.observations < 3:
            raise ValueError(f'observations: must be >= 3, got {self.observations}')
        if any(h < 1 for h in self.hidden1 + self.hidden2):
            raise ValueError('hidden1, hidden2: layer sizes must be >= 1')
        if not 0.0 < self.validation_fraction < 0.5:
            raise ValueError('validation_fraction: must be in (0, 0.5)')
        if self.restarts < 1 or self.max_iterations < 1 or self.patience < 1:
            raise ValueError('restarts, max_iterations, patience: must be >= 1')
        if self.min_segment < 3:
            raise ValueError('min_segment: must be >= 3')


def split_indices(n: int, validation_fraction: float, seed: int) -> Tuple[np.ndarray, ...]:
    """Deterministic (train, validation) row indices of `n` rows."""
    rng = np.random.default_rng(seed)
    perm = rng.permutation(n)
    n_val = max(1, int(round(n * validation_fraction)))
    return np.sort(perm[n_val:]), np.sort(perm[:n_val])


def train(data: TrainingSet, cfg: TrainConfig,
          progress: Optional[ProgressFn] = None) -> Tuple[AnnModel, Dict[str, object]]:
    """Train a dual (or single) ANN model on `data`; returns (model, metadata)."""
    torch = import_torch()
    if len(data) < 10:
        raise ValueError(f'data: need at least 10 usable trajectories, got {len(data)}')
    if data.inputs.shape[1] != 4 * cfg.observations:
        raise ValueError(f'data: built for {data.inputs.shape[1] // 4} observations, the '
                         f'config asks for {cfg.observations}')
    if (data.degrees_pre, data.degrees_post) != (cfg.degrees_pre, cfg.degrees_post):
        raise ValueError(f'data: built for degrees {data.degrees_pre}, {data.degrees_post}, '
                         f'the config asks for {cfg.degrees_pre}, {cfg.degrees_post}')
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed % 2 ** 32)
    t_start = time.perf_counter()
    try:
        tr_idx, val_idx = split_indices(len(data), cfg.validation_fraction, cfg.seed)
        x = data.net_inputs(cfg.with_time)
        records = {}
        if cfg.kind == 'dual':
            pos = cfg.loss == 'positions'
            net1, records['net1'] = train_net(x, data.pre, tr_idx, val_idx, cfg.hidden1, cfg,
                                              cfg.seed, 'net1', progress,
                                              data.pre_weight if pos else None)
            x2 = data.pre if cfg.net2_input == 'fit' else net1(x)
            net2, records['net2'] = train_net(x2, data.post, tr_idx, val_idx, cfg.hidden2,
                                              cfg, cfg.seed + 1, 'net2', progress,
                                              data.post_weight if pos else None)
            nets = [net1, net2]
        else:
            net, records['net'] = train_net(x, data.strike, tr_idx, val_idx, cfg.hidden1, cfg,
                                            cfg.seed, 'net', progress)
            nets = [net]
    finally:
        torch.set_num_threads(threads)
    elapsed = time.perf_counter() - t_start
    meta = {
        'kind': cfg.kind,
        'inputs': x.shape[1],
        'observations': cfg.observations,
        'with_time': cfg.with_time,
        'sizes': [n.sizes for n in nets],
        'parameters': sum(n.n_parameters for n in nets),
        'outputs': [coefficient_names(cfg.degrees_pre), coefficient_names(cfg.degrees_post)]
        if cfg.kind == 'dual' else [list(SINGLE_OUTPUTS)],
        'config': _config_dict(cfg),
        'n_trajectories': len(data),
        'n_train': int(len(tr_idx)),
        'n_validation': int(len(val_idx)),
        'skipped': dict(data.skipped),
        'training_time_s': round(elapsed, 3),
        'nets': records,
        'torch_version': torch.__version__,
    }
    model = AnnModel(cfg.kind, nets, cfg.observations, cfg.with_time, cfg.strike_x,
                     cfg.bounce_z, meta, cfg.degrees_pre, cfg.degrees_post)
    return model, meta


def _config_dict(cfg: TrainConfig) -> Dict[str, object]:
    d = asdict(cfg)
    d['hidden1'] = list(cfg.hidden1)
    d['hidden2'] = list(cfg.hidden2)
    d['degrees_pre'] = list(cfg.degrees_pre)
    d['degrees_post'] = list(cfg.degrees_post)
    return d


#: the configurations of the shipped models (config/models/<name>.npz), seed 0
PRESETS: Dict[str, TrainConfig] = {
    'dual_ann': TrainConfig(),
    'single_ann': TrainConfig(kind='single', with_time=True),
    'dual_ann_tuned': TrainConfig(loss='positions', net2_input='net1'),
    'dual_ann_k20': TrainConfig(observations=20, loss='positions', net2_input='net1',
                                degrees_pre=(2, 2, 2)),
    'dual_ann_k30': TrainConfig(observations=30, loss='positions', net2_input='net1',
                                degrees_pre=(2, 2, 2)),
}


def print_progress(p: TrainProgress) -> None:
    """A progress callback that prints one line per report (for the `pp train` CLI)."""
    if p.iteration == 1 or p.iteration % 10 == 0:
        print(f'{p.net} restart {p.restart} iteration {p.iteration}/{p.max_iterations}: '
              f'train {p.train_loss:.3e} validation {p.val_loss:.3e} {p.note}'.rstrip(),
              flush=True)


def train_and_save(train_csv: Union[str, Path], out_path: Union[str, Path],
                   seed: Optional[int] = None, config: Optional[TrainConfig] = None,
                   progress: Optional[ProgressFn] = None,
                   validation_csv: Optional[Union[str, Path]] = None) -> Dict[str, object]:
    """Train on the trajectory file `train_csv`, write the model to `out_path` (.npz, with
    .json metadata beside) and return the metadata. `seed` overrides `config.seed`. With
    `validation_csv` (flights of another seed, the set every choice is made on) the model's
    figures there are recorded as ``metadata['evaluation']`` (:func:`validation_figures`)."""
    cfg = config or TrainConfig()
    if seed is not None:
        cfg = dataclasses.replace(cfg, seed=int(seed))
    train_csv = Path(train_csv)
    trajectories = read_trajectories(train_csv)
    data = build_training_set(trajectories, cfg.observations, cfg.strike_x, cfg.min_segment,
                              cfg.degrees_pre, cfg.degrees_post)
    _LOG.info('%s: %d trajectories, %d usable', train_csv, len(trajectories), len(data))
    model, meta = train(data, cfg, progress)
    meta['data'] = data_description(train_csv, len(trajectories))
    model.metadata = meta
    if validation_csv is not None:
        meta['evaluation'] = validation_figures(model, validation_csv, Path(out_path).stem)
    save_model(model, out_path)
    return meta


def validation_figures(model: AnnModel, validation_csv: Union[str, Path],
                       name: Optional[str] = None) -> Dict[str, object]:
    """`pp_predict.evaluate.evaluate` of `model` on the flights of `validation_csv` from
    the model's own number of observations, with the file's description
    (``validation_data``: name, sha256, generator settings)."""
    from pp_predict.dual_ann import AnnPredictor
    from pp_predict.evaluate import evaluate
    validation_csv = Path(validation_csv)
    flights = read_trajectories(validation_csv)
    figures = evaluate(AnnPredictor(model, name=name), flights,
                       observations=model.observations, strike_x=model.strike_x)
    figures['validation_data'] = data_description(validation_csv, len(flights))
    return figures


def data_description(path: Union[str, Path], n: int) -> Dict[str, object]:
    """Where the training data came from: the file, its digest, the generator's seed."""
    path = Path(path)
    desc: Dict[str, object] = {'file': path.name, 'trajectories': n,
                               'sha256': hashlib.sha256(path.read_bytes()).hexdigest()}
    side = path.with_name(path.stem + '.meta.json')
    if side.exists():
        try:
            gen = json.loads(side.read_text())
            keys = ('format', 'n', 'seed', 'strike_x', 'observation')
            desc['generator'] = {k: gen.get(k) for k in keys}
        except (OSError, ValueError):
            pass
    return desc
