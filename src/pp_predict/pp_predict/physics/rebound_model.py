"""Paper 002's linear rebound model (Eq 29): its form, its use and its JSON file.

Velocities are paper 002's {R} components (X_r = -y, Y_r = x, Z_r = z of the table frame),
spins are in the ball frame {B} of the velocity just before (in) and just after (out) the
bounce::

    v_Xout = [v_Xin, w_yin, 1] b1     v_Yout = [v_Yin, w_xin, 1] b2     v_Zout = [v_Zin, 1] b3
    w_xout = [v_Yin, w_xin, 1] b4     w_yout = [v_Xin, w_yin, 1] b5     w_zout = [w_zin, 1] b6

A model is a plain dict (``b1`` .. ``b6`` and bookkeeping), stored as JSON with the format
tag ``REBOUND_MODEL_FORMAT``; :mod:`pp_predict.physics.rebound_fit` fits it on training
flights.
"""

from pathlib import Path
from typing import Dict, Optional, Tuple, Union

import numpy as np

from pp_common.config import config_path
from pp_common.model_files import read_json_model, save_json_model

REBOUND_MODEL_FORMAT = 'pp-paper002-rebound/1'
REBOUND_MODEL_FILE = 'paper002_rebound.json'
#: the outputs of Eq 29 and their regressors (paper 002's {R} velocities, {B} spins)
REBOUND_EQUATIONS = (
    ('b1', 'v_X_out', ('v_X_in', 'w_y_in', '1')),
    ('b2', 'v_Y_out', ('v_Y_in', 'w_x_in', '1')),
    ('b3', 'v_Z_out', ('v_Z_in', '1')),
    ('b4', 'w_x_out', ('v_Y_in', 'w_x_in', '1')),
    ('b5', 'w_y_out', ('v_X_in', 'w_y_in', '1')),
    ('b6', 'w_z_out', ('w_z_in', '1')),
)


def to_paper_frame(v: np.ndarray) -> np.ndarray:
    """A table-frame vector in paper 002's {R}: X_r = -y, Y_r = x, Z_r = z."""
    return np.array([-v[1], v[0], v[2]])


def from_paper_frame(v: np.ndarray) -> np.ndarray:
    """A vector of paper 002's {R} in the table frame (inverse of :func:`to_paper_frame`)."""
    return np.array([v[1], -v[0], v[2]])


def rebound_regressors(v_in: np.ndarray, w_in_b: np.ndarray) -> Dict[str, np.ndarray]:
    """The regressor rows of Eq 29 for each b_i from table-frame v and {B} spin."""
    vr = to_paper_frame(v_in)
    wx, wy, wz = (float(x) for x in w_in_b)
    return {
        'b1': np.array([vr[0], wy, 1.0]), 'b2': np.array([vr[1], wx, 1.0]),
        'b3': np.array([vr[2], 1.0]), 'b4': np.array([vr[1], wx, 1.0]),
        'b5': np.array([vr[0], wy, 1.0]), 'b6': np.array([wz, 1.0]),
    }


def apply_rebound_model(model: Dict[str, object], v_in: np.ndarray, w_in_b: np.ndarray
                        ) -> Tuple[np.ndarray, np.ndarray]:
    """Eq 29: (v_out table frame, w_out in {B} of v_out) from v_in and the {B} spin w_in."""
    x = rebound_regressors(v_in, w_in_b)
    b = {k: np.asarray(model[k], dtype=float) for k in x}
    v_out_r = np.array([x['b1'] @ b['b1'], x['b2'] @ b['b2'], x['b3'] @ b['b3']])
    w_out = np.array([x['b4'] @ b['b4'], x['b5'] @ b['b5'], x['b6'] @ b['b6']])
    return from_paper_frame(v_out_r), w_out


def validate_rebound_model(model: Dict[str, object]) -> Dict[str, object]:
    """The model if it has b1 .. b6 of the right lengths; ValueError naming the bad field."""
    if not isinstance(model, dict):
        raise ValueError(f'rebound model must be a dict, got {type(model).__name__}')
    for key, _, regs in REBOUND_EQUATIONS:
        value = model.get(key)
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f'rebound model: {key} is not a list of numbers') from exc
        if arr.shape != (len(regs),) or not np.all(np.isfinite(arr)):
            raise ValueError(f'rebound model: {key} must be {len(regs)} finite numbers, got '
                             f'{value!r}')
    return model


def default_rebound_model_path() -> Path:
    """models/paper002_rebound.json under the config directory (need not exist)."""
    return config_path(f'models/{REBOUND_MODEL_FILE}')


def save_rebound_model(model: Dict[str, object], path: Union[str, Path],
                       source: Optional[Dict[str, object]] = None) -> Path:
    """Write a rebound model as JSON (``source`` e.g. the training set's seed and n)."""
    validate_rebound_model(model)
    data = dict(model)
    if source:
        data['source'] = dict(source)
    return save_json_model(path, data)


def load_rebound_model(path: Union[str, Path]) -> Dict[str, object]:
    """Read a rebound model written by :func:`save_rebound_model`."""
    path = Path(path)
    data = read_json_model(path, 'a rebound model')
    if data.get('format') != REBOUND_MODEL_FORMAT:
        raise ValueError(f'{path}: format must be {REBOUND_MODEL_FORMAT!r}, got '
                         f'{data.get("format")!r}')
    return validate_rebound_model(data)
