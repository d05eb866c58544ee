"""Training of the dual-ANN predictor and its single-ANN baseline (paper 000, 3.4 and 4.1).

``train_and_save`` (behind ``pp train``) reads a trajectory CSV, builds the training set
(:mod:`pp_predict.ann.training_set`: the first K observations of each flight and the
coefficients fitted to its own samples before and after its bounce), fits the nets
(:mod:`pp_predict.ann.fit`, torch) and writes the model (:mod:`pp_predict.ann.model`). A run's
settings are a :class:`~pp_predict.ann.train_config.TrainConfig` (the shipped models':
``PRESETS`` there). Everything is deterministic from the seed (numpy and torch seeded, one
torch thread, float64).

Torch is needed for training only (it is imported when training runs); the trained model is
plain numpy (:mod:`pp_predict.ann.predictor`).
"""

import dataclasses
import hashlib
import json
import logging
import time
from dataclasses import asdict
from pathlib import Path
from typing import Dict, Optional, Tuple, Union

import numpy as np

from pp_common.trajectory_io import read_trajectories
from pp_predict.ann.fit import import_torch, ProgressFn, train_net, TrainProgress
from pp_predict.ann.model import AnnModel, save_model, SINGLE_OUTPUTS
from pp_predict.ann.poly import coefficient_names
from pp_predict.ann.train_config import TrainConfig
from pp_predict.ann.training_set import build_training_set, TrainingSet

_LOG = logging.getLogger(__name__)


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
    from pp_predict.ann.predictor import AnnPredictor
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
