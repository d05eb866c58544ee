"""``physics/paper002``: paper 002's predictor.

Second-order fits (Eqs 18-19), spin by least squares (Eqs 17-28, :mod:`pp_predict.spin`),
the flying model of Eq 16 (spin constant in the ball frame {B}), and the linear rebound
model of Eq 29 (:mod:`pp_predict.physics.rebound_model`, fitted by
:mod:`pp_predict.physics.rebound_fit`) or, without a model, the physical rebound at nominal
e, mu. Its rollout states are :data:`BallFrameState`: the spin slots hold the {B} spin.
"""

import logging
from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

import numpy as np

from pp_physics.flight import rk4_stages
from pp_physics.params import BallParams, TableParams
from pp_predict.filters import physical_rebound
from pp_predict.physics.base import (bound_restitution, bound_spin, check_fit_config,
                                     FitRolloutPredictor, shrink_spin, state_tuple)
from pp_predict.physics.rebound_model import apply_rebound_model, validate_rebound_model
from pp_predict.physics.rollout import RolloutConfig
from pp_predict.spin import (ball_frame, estimate_spin_paper002, magnus_q,
                             Paper002SpinConfig, paper002_acceleration, poly_fit_ascending)

_LOG = logging.getLogger(__name__)

#: (px, py, pz, vx, vy, vz, w_xb, w_yb, w_zb) [m, m/s, rad/s] with the spin in paper 002's
#: ball frame {B} of the velocity (:func:`pp_predict.spin.ball_frame`); constant in flight
#: (Eq 16) while {B} turns with v. Not a ``TableState``: the spins differ by the rotation.
BallFrameState = Tuple[float, ...]


def paper002_step(ball: BallParams):
    """RK4 step of Eq 16 on a :data:`BallFrameState` (the {B} spin is constant)."""
    kd, km, g = ball.k_d, ball.k_m, ball.gravity

    def step(s: BallFrameState, h: float) -> BallFrameState:
        px, py, pz, vx, vy, vz, wx, wy, wz = s
        q1, q2 = magnus_q((wx, wy, wz))
        k = (q1, q2, kd, km, g)
        return rk4_stages(px, py, pz, vx, vy, vz, h, paper002_acceleration, k, k, k) + (
            wx, wy, wz)
    return step


@dataclass(frozen=True)
class Paper002Config:
    """Paper 002's method with the project's nominal ball constants."""

    ball: BallParams = field(default_factory=BallParams)
    #: contact coefficients of the physical rebound used without a fitted model
    table: TableParams = field(default_factory=TableParams)
    order: int = 2                      #: polynomial order (paper: 2)
    window: Optional[int] = None        #: fit the last `window` observations (None: all)
    min_post_bounce: int = 5
    spin: Paper002SpinConfig = field(default_factory=Paper002SpinConfig)
    rollout: RolloutConfig = field(default_factory=RolloutConfig)

    def __post_init__(self) -> None:
        check_fit_config(self)


class Paper002Predictor(FitRolloutPredictor):
    """``physics/paper002``: LS spin from the fit, Eq 16 flight, Eq 29 (or physical) rebound."""

    name = 'physics/paper002'
    min_observations = 4

    def __init__(self, config: Paper002Config = Paper002Config(),
                 rebound_model: Optional[Dict[str, object]] = None,
                 model_source: Optional[str] = None):
        self.config = config
        self.rebound_model = None if rebound_model is None else validate_rebound_model(
            rebound_model)
        self._step = paper002_step(config.ball)
        if self.rebound_model is None:
            self.rebound_source = (f'physical (table_rebound, e = {config.table.restitution}, '
                                   f'mu = {config.table.friction})')
            _LOG.info('physics/paper002: no rebound model given; using the physical rebound '
                      'with nominal e = %.3f, mu = %.3f', config.table.restitution,
                      config.table.friction)
        else:
            self.rebound_source = model_source or 'fitted Eq 29 model'

    def _rebound(self, s: BallFrameState) -> BallFrameState:
        v = np.array(s[3:6])
        w_b = np.array(s[6:9])
        if self.rebound_model is not None:
            v_out, w_out_b = apply_rebound_model(self.rebound_model, v, w_b)
            v_out = bound_restitution(v, v_out)
            w_out_b = bound_spin(w_out_b)
        else:
            w = ball_frame(v) @ w_b                 # {B} spin -> table frame and back
            after = physical_rebound(tuple(s[0:6]) + tuple(w.tolist()), self.config.ball,
                                     self.config.table)
            v_out = np.array(after[3:6])
            w_out_b = ball_frame(v_out).T @ np.array(after[6:9])
        return tuple(s[0:3]) + tuple(v_out.tolist()) + tuple(w_out_b.tolist())

    def estimate(self, t: np.ndarray, p: np.ndarray) -> Tuple[float, np.ndarray, np.ndarray,
                                                              np.ndarray]:
        """(t_c, position, velocity, {B} spin) of the fit of ``t``, ``p`` (Eqs 17-28)."""
        c = self.config
        tc = float(np.mean(t))
        coef = poly_fit_ascending(t, p, c.order, tc)
        w_b = shrink_spin(estimate_spin_paper002(t, coef, tc, c.ball, c.spin), t, p, coef,
                          tc, c.ball)
        return tc, coef[0].copy(), coef[1].copy(), w_b

    def fit_samples(self) -> int:
        """``order + 2``: more samples than the fit has coefficients."""
        return self.config.order + 2

    def start_state(self, t: np.ndarray, p: np.ndarray) -> Tuple[float, BallFrameState]:
        """(centroid time, :data:`BallFrameState` there) from :meth:`estimate`."""
        tc, pos, vel, w_b = self.estimate(t, p)
        return tc, state_tuple(pos, vel, w_b)
