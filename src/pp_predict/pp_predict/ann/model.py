"""A trained ANN model of paper 000's predictors: its networks' numpy math and its file.

:class:`Mlp` is one feed-forward net (tanh hidden layers, linear output layer, inputs and
outputs normalized with the training set's means and scales, an optional fixed linear skip
term for models trained on residual targets); :class:`AnnModel` is one or two of them with
what they read (the first K observations, with or without time stamps) and what they
output (``kind`` 'dual': pre- and post-bounce coefficient sets, :mod:`pp_predict.ann.poly`;
'single': the strike-plane crossing). A model is one ``.npz`` file (arrays plus its
layout and training metadata as JSON, :mod:`pp_common.model_files`) with a readable ``.json``
copy of the metadata beside it (:func:`save_model`, :func:`load_model`).
"""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple, Union

import numpy as np

from pp_common.model_files import open_model_file, save_model_file
from pp_predict.ann.poly import BOUNCE_Z, check_degrees, DEGREES, n_coefficients

MODEL_FORMAT = 'pp-ann-model/2'
SINGLE_OUTPUTS = ('t', 'y', 'z', 'vx', 'vy', 'vz')
KINDS = ('dual', 'single')
#: [Hz] frame rate of the simulated rig the shipped models were trained on
TRAINING_RATE_HZ = 169.0


@dataclass
class Mlp:
    """A feed-forward net: tanh hidden layers, a linear output layer, normalized in and out.

    ``y = (mlp(xn) + xn @ skip) * y_scale + y_mean`` with ``xn = (x - x_mean) / x_scale``;
    weights are ``(n_in, n_out)`` per layer; ``skip`` is None or ``(n_in, n_out)``.
    """

    weights: List[np.ndarray]
    biases: List[np.ndarray]
    x_mean: np.ndarray
    x_scale: np.ndarray
    y_mean: np.ndarray
    y_scale: np.ndarray
    skip: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        self.weights = [np.ascontiguousarray(w, dtype=float) for w in self.weights]
        self.biases = [np.asarray(b, dtype=float) for b in self.biases]
        for name in ('x_mean', 'x_scale', 'y_mean', 'y_scale'):
            setattr(self, name, np.asarray(getattr(self, name), dtype=float))
        if not self.weights or len(self.weights) != len(self.biases):
            raise ValueError('mlp: need as many bias vectors as weight matrices (at least 1)')
        n = self.weights[0].shape[0]
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            if w.ndim != 2 or w.shape[0] != n or b.shape != (w.shape[1],):
                raise ValueError(f'mlp: layer {i} has weights {w.shape} and bias {b.shape}, '
                                 f'expected ({n}, m) and (m,)')
            n = w.shape[1]
        if self.x_mean.shape != (self.n_in,) or self.x_scale.shape != (self.n_in,):
            raise ValueError(f'mlp: x_mean and x_scale must be ({self.n_in},)')
        if self.y_mean.shape != (self.n_out,) or self.y_scale.shape != (self.n_out,):
            raise ValueError(f'mlp: y_mean and y_scale must be ({self.n_out},)')
        if self.skip is not None:
            self.skip = np.asarray(self.skip, dtype=float)
            if self.skip.shape != (self.n_in, self.n_out):
                raise ValueError(f'mlp: skip must be ({self.n_in}, {self.n_out}), got '
                                 f'{self.skip.shape}')
        # the fast path folds the normalizations into the first and last layers
        ws, bs = list(self.weights), list(self.biases)
        ws[0] = self.weights[0] / self.x_scale[:, None]
        bs[0] = self.biases[0] - (self.x_mean / self.x_scale) @ self.weights[0]
        ws[-1] = ws[-1] * self.y_scale
        bs[-1] = bs[-1] * self.y_scale + self.y_mean
        self._skip = None
        if self.skip is not None:
            self._skip = self.skip / self.x_scale[:, None] * self.y_scale
            bs[-1] = bs[-1] - (self.x_mean / self.x_scale) @ self.skip * self.y_scale
        self._hidden = list(zip(ws[:-1], bs[:-1]))
        self._out = (ws[-1], bs[-1])

    @property
    def n_in(self) -> int:
        """Number of inputs."""
        return self.weights[0].shape[0]

    @property
    def n_out(self) -> int:
        """Number of outputs."""
        return self.weights[-1].shape[1]

    @property
    def sizes(self) -> List[int]:
        """Layer sizes, inputs first: e.g. [40, 10, 7]."""
        return [self.n_in] + [w.shape[1] for w in self.weights]

    @property
    def n_parameters(self) -> int:
        """Number of trained parameters (weights and biases; the fixed skip not counted)."""
        return int(sum(w.size + b.size for w, b in zip(self.weights, self.biases)))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Outputs for inputs ``x`` (n_in,) or (N, n_in) in physical units."""
        h = x
        for w, b in self._hidden:
            h = np.tanh(h @ w + b)
        y = h @ self._out[0] + self._out[1]
        if self._skip is not None:
            y = y + x @ self._skip
        return y


@dataclass
class AnnModel:
    """A trained model: ``kind`` 'dual' (nets [net1, net2]) or 'single' (nets [net])."""

    kind: str
    nets: List[Mlp]
    observations: int = 10          #: K, observations the first net reads
    with_time: bool = True          #: inputs include the relative time stamps (4 K, else 3 K)
    strike_x: float = 0.4           #: [m] strike plane of a single net's outputs
    bounce_z: float = BOUNCE_Z      #: [m] ball centre height at the bounce
    metadata: Dict[str, object] = field(default_factory=dict)
    degrees_pre: Tuple[int, ...] = DEGREES      #: polynomial degrees (x, y, z) before the
    degrees_post: Tuple[int, ...] = DEGREES     #: bounce and after it

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f'model: kind must be one of {KINDS}, got {self.kind!r}')
        if self.observations < 3:
            raise ValueError(f'model: observations must be >= 3, got {self.observations}')
        self.degrees_pre = check_degrees(self.degrees_pre)
        self.degrees_post = check_degrees(self.degrees_post)
        n_in = self.observations * (4 if self.with_time else 3)
        n1, n2 = n_coefficients(self.degrees_pre), n_coefficients(self.degrees_post)
        want = [(n_in, n1), (n1, n2)] if self.kind == 'dual' else [(n_in, len(SINGLE_OUTPUTS))]
        got = [(net.n_in, net.n_out) for net in self.nets]
        if got != want:
            raise ValueError(f'model: nets of a {self.kind} model with {n_in} inputs must '
                             f'have (inputs, outputs) {want}, got {got}')

    @property
    def rate_hz(self) -> float:
        """Frame rate [Hz] of the observations the model was trained on: the training
        set's ``observation.fps`` in the metadata, else the simulated rig's 169 Hz."""
        data = self.metadata.get('data')
        try:
            fps = float(data['generator']['observation']['fps'])   # type: ignore[index]
        except (KeyError, TypeError, ValueError):
            return TRAINING_RATE_HZ
        return fps if fps > 0.0 else TRAINING_RATE_HZ

    @property
    def n_inputs(self) -> int:
        """Inputs of the first net (30 or 40 for K = 10)."""
        return self.nets[0].n_in


def input_features(t: np.ndarray, p: np.ndarray, observations: int,
                   with_time: bool) -> np.ndarray:
    """The first net's inputs: the first K positions, each followed by its time since the
    first observation when `with_time` (paper 000 Eq. 22: [P_i, t_i], i = 1..K)."""
    p = p[:observations]
    if not with_time:
        return p.reshape(-1)
    out = np.empty((observations, 4))
    out[:, :3] = p
    out[:, 3] = t[:observations] - t[0]
    return out.reshape(-1)


def save_model(model: AnnModel, path: Union[str, Path]) -> Path:
    """Write `model` to `path` (.npz, :func:`pp_common.model_files.save_model_file`) and its
    metadata to the .json beside; returns the path."""
    layout = {
        'kind': model.kind, 'observations': model.observations,
        'with_time': model.with_time, 'strike_x': model.strike_x,
        'bounce_z': model.bounce_z, 'n_nets': len(model.nets),
        'degrees_pre': list(model.degrees_pre), 'degrees_post': list(model.degrees_post),
        'layers': [len(net.weights) for net in model.nets],
        'skip': [net.skip is not None for net in model.nets],
        'sizes': [net.sizes for net in model.nets],
    }
    arrays = {}
    for i, net in enumerate(model.nets):
        for j, (w, b) in enumerate(zip(net.weights, net.biases)):
            arrays[f'net{i}_w{j}'] = w
            arrays[f'net{i}_b{j}'] = b
        for name in ('x_mean', 'x_scale', 'y_mean', 'y_scale'):
            arrays[f'net{i}_{name}'] = getattr(net, name)
        if net.skip is not None:
            arrays[f'net{i}_skip'] = net.skip
    return save_model_file(path, arrays, dict(layout, metadata=dict(model.metadata)),
                           MODEL_FORMAT)


def load_model(path: Union[str, Path]) -> AnnModel:
    """Read a model written by :func:`save_model`; ValueError names the file and a bad or
    missing field."""
    with open_model_file(path, MODEL_FORMAT) as (data, meta):
        nets = []
        for i in range(int(meta['n_nets'])):
            n = int(meta['layers'][i])
            nets.append(Mlp(
                [data[f'net{i}_w{j}'] for j in range(n)],
                [data[f'net{i}_b{j}'] for j in range(n)],
                data[f'net{i}_x_mean'], data[f'net{i}_x_scale'],
                data[f'net{i}_y_mean'], data[f'net{i}_y_scale'],
                data[f'net{i}_skip'] if meta['skip'][i] else None))
        return AnnModel(meta['kind'], nets, int(meta['observations']),
                        bool(meta['with_time']), float(meta['strike_x']),
                        float(meta['bounce_z']), meta['metadata'],
                        tuple(meta['degrees_pre']), tuple(meta['degrees_post']))
