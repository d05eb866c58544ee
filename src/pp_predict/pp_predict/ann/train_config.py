"""The settings of an ANN training run (:class:`TrainConfig`) and those of the shipped models
(``PRESETS``).

:class:`TrainConfig` holds every choice of a run: the nets' inputs and sizes, the loss (the
mean-square error of the normalized outputs, the paper's, or with ``loss='positions'`` the
mean square position error the coefficient error makes over the segment's own sample
times), ``net2_input='net1'`` (net 2 trained on net 1's outputs instead of the fitted
coefficients), ``residual`` (each net learns the residual of a ridge least-squares linear
map, kept as a fixed skip term), the optimizer and its stopping. Plain data, no torch: the
fit (:mod:`pp_predict.ann.fit`) and the training run (:mod:`pp_predict.ann.train`) both
read it.
"""

from dataclasses import dataclass
from typing import Dict, Tuple

from pp_predict.ann.model import KINDS
from pp_predict.ann.poly import BOUNCE_Z, check_degrees, DEGREES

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
