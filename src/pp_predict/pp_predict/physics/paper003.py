"""``physics/paper003``: paper 003, section 5.1.

The spin minimising Eq 7 over the recent observations (:func:`pp_predict.spin.
estimate_spin_paper003`, started from the spin that explains the fit's curvature), then the
full model (drag, Magnus, ``table_rebound`` at the library's nominal e, mu).
"""

import math
from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

from pp_physics.params import BallParams, TableParams
from pp_predict.filters import physical_rebound, TableState
from pp_predict.physics.base import (check_fit_config, FitRolloutPredictor, shrink_spin,
                                     state_tuple)
from pp_predict.physics.rollout import RolloutConfig, standard_step
from pp_predict.spin import (estimate_spin_paper003, Paper003SpinConfig, poly_fit_ascending,
                             poly_position_ascending, poly_velocity_ascending)


def curvature_spin(v: np.ndarray, a: np.ndarray, ball: BallParams) -> np.ndarray:
    """Spin across the flight that explains acceleration ``a`` at velocity ``v`` [rad/s].

    The Magnus part a_M = a - g + k_d |v| v = k_m w x v gives w = v x a_M / (k_m |v|^2)
    for the component of w perpendicular to v (the start of paper 003's minimisation).
    """
    v = np.asarray(v, dtype=float)
    speed2 = float(v @ v)
    if ball.k_m <= 0.0 or speed2 <= 0.0:
        return np.zeros(3)
    a_m = np.asarray(a, dtype=float) + ball.k_d * math.sqrt(speed2) * v
    a_m[2] += ball.gravity
    return np.cross(v, a_m) / (ball.k_m * speed2)


@dataclass(frozen=True)
class Paper003Config:
    """Paper 003's spin estimate (Eq 7) and the full flight and rebound model."""

    ball: BallParams = field(default_factory=BallParams)
    table: TableParams = field(default_factory=TableParams)  #: nominal e, mu of the bounce
    order: int = 2                      #: polynomial giving the start states of Eq 7
    window: Optional[int] = 30          #: N, the recent observations of Eq 7
    min_post_bounce: int = 5
    spin: Paper003SpinConfig = field(default_factory=Paper003SpinConfig)
    rollout: RolloutConfig = field(default_factory=RolloutConfig)

    def __post_init__(self) -> None:
        check_fit_config(self)


class Paper003Predictor(FitRolloutPredictor):
    """``physics/paper003``: spin minimising Eq 7, then drag + Magnus + table_rebound."""

    name = 'physics/paper003'
    min_observations = 4

    def __init__(self, config: Paper003Config = Paper003Config()):
        self.config = config
        self._step = standard_step(config.ball)

    def _rebound(self, s: TableState) -> TableState:
        return physical_rebound(s, self.config.ball, self.config.table)

    def estimate(self, t: np.ndarray, p: np.ndarray) -> Tuple[float, np.ndarray, np.ndarray,
                                                              np.ndarray]:
        """(t_c, position, velocity, table-frame spin) from the window ``t``, ``p``."""
        c = self.config
        tc = float(np.mean(t))
        coef = poly_fit_ascending(t, p, c.order, tc)
        starts_p = poly_position_ascending(coef, t - tc)
        starts_v = poly_velocity_ascending(coef, t - tc)
        w0 = curvature_spin(coef[1], 2.0 * coef[2], c.ball) if c.order >= 2 else None
        w, _ = estimate_spin_paper003(t, p, starts_p, starts_v, c.ball, c.spin, w0)
        w = shrink_spin(w, t, p, coef, tc, c.ball)
        return tc, coef[0].copy(), coef[1].copy(), w

    def fit_samples(self) -> int:
        """``order + 2``: more samples than the fit has coefficients."""
        return self.config.order + 2

    def start_state(self, t: np.ndarray, p: np.ndarray) -> Tuple[float, TableState]:
        """(centroid time, :data:`~pp_predict.filters.TableState` there) from :meth:`estimate`."""
        tc, pos, vel, w = self.estimate(t, p)
        return tc, state_tuple(pos, vel, w)
