"""The predictor interface shared by every trajectory predictor of pp_predict.

A predictor takes the observed positions of one ball flight so far (times (K,) [s] and
positions (K, 3) [m] in the `table` frame, in time order) and predicts the rest of the
flight: sampled future points, the bounce on the robot's half, and the crossing of the
strike plane x = strike_x after that bounce, with its time and velocity.

Predictors are plain Python (no rclpy); their configuration is a dataclass; time is passed
in. A predictor may keep state between calls for speed (e.g. a filter that has already
consumed a prefix of the same flight), but `predict` must return the same result as a
fresh predictor given the same arrays; `reset()` drops any such state.
"""

import math
from dataclasses import dataclass, field
from typing import Callable, Optional, Tuple

import numpy as np

from pp_predict.observations import clean_observations


@dataclass
class FlightEvent:
    """A point of the flight: the bounce or the strike-plane crossing.

    Time [s] (same clock as the observations), ball centre [m] and, where known, velocity
    [m/s] (for a bounce the velocity just before the impact).
    """

    t: float
    point: np.ndarray
    velocity: Optional[np.ndarray] = None


@dataclass
class Prediction:
    """The predicted rest of one flight."""

    predictor: str
    t_ref: float                                 #: time of the last observation used [s]
    observations_used: int
    sample_times: np.ndarray = field(default_factory=lambda: np.zeros(0))   #: (M,) [s]
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))    #: (M, 3) [m]
    velocities: Optional[np.ndarray] = None      #: (M, 3) [m/s] or None
    bounce: Optional[FlightEvent] = None         #: bounce on the robot's half
    strike: Optional[FlightEvent] = None         #: strike-plane crossing after the bounce
    strike_covariance: Optional[np.ndarray] = None   #: (3, 3) [m^2] or None (unknown)
    #: spin at the strike (3,) [rad/s], table frame, or None (a predictor that does not
    #: estimate it); its covariance (3, 3) [rad^2/s^2] or None (unknown)
    strike_spin: Optional[np.ndarray] = None
    strike_spin_covariance: Optional[np.ndarray] = None
    #: why there is no strike when the predictor declined (e.g. inputs outside a network's
    #: training range), else None
    reason: Optional[str] = None
    #: the position covariance (3, 3) [m^2] of the predicted flight at a time [s] (same
    #: clock) after the last observation, or None where the predictor has no model of it
    #: (used by pp_predict.hit for a hit chosen in the hit volume)
    covariance_at: Optional[Callable[[float], Optional[np.ndarray]]] = None
    #: the spin (3,) [rad/s] of the predicted flight at a time [s], or None (a predictor
    #: that estimates the spin: ``physics/ekf``)
    spin_at: Optional[Callable[[float], Optional[np.ndarray]]] = None
    #: the hit policy the strike was chosen by (pp_physics.hit.POLICIES), and the
    #: predictor's probability [0, 1] that the ball enters the hit volume after its
    #: bounce (1.0 for a hit on the predicted flight; None: the plane protocol)
    hit_policy: str = 'plane'
    hit_probability: Optional[float] = None
    #: the ball will not enter the hit volume after its bounce (pp_predict.hit): the
    #: prediction's answer, not a refusal
    no_hit: bool = False


class Predictor:
    """Base class: subclasses set `name` and implement `predict`."""

    name = 'base'
    #: fewest observations the predictor accepts
    min_observations = 3
    #: [m] None: the flight is sampled to the strike plane (paper 000's protocol); else
    #: through the hit volume, until the ball is past x = end_x after its bounce (set by
    #: pp_predict.hit.HitChooser from the box)
    end_x: Optional[float] = None
    #: True: a recursive filter that keeps its state between calls and takes each new
    #: observation once (``physics/ekf``, ``physics/ekf_mm``); the node then passes it the
    #: whole flight so far instead of a sliding window of the latest states, which would
    #: restart its filter on every call once the flight is longer than the window
    recursive: bool = False

    def predict(self, t: np.ndarray, p: np.ndarray, strike_x: float = 0.4) -> Prediction:
        """Predict the rest of the flight from observations `t` (K,), `p` (K, 3)."""
        raise NotImplementedError

    def predict_with_covariance(self, t: np.ndarray, p: np.ndarray,
                                covariances: Optional[np.ndarray],
                                strike_x: float = 0.4) -> Prediction:
        """:meth:`predict`, given also each observation's position covariance.

        ``covariances``: (K, 3, 3) [m^2] aligned with `t`, an all-NaN block where unknown,
        or None (all unknown). This default ignores them; a predictor that models the
        observation noise (``physics/ekf``) uses them.
        """
        return self.predict(t, p, strike_x)

    def reset(self) -> None:
        """Forget any state kept between calls."""


def check_observations(t, p, min_observations: int) -> Tuple[np.ndarray, np.ndarray]:
    """Checked float arrays (t (K,), p (K, 3)) of every predictor's entry point:
    :func:`pp_predict.observations.clean_observations` (duplicate stamps merged, stamps
    increasing, finite); ValueError names the bad input."""
    obs = clean_observations(t, p, min_observations)
    return obs.t, obs.p


def check_strike_x(strike_x: float) -> float:
    """``strike_x`` as a finite float; ValueError names it otherwise."""
    try:
        value = float(strike_x)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'strike_x must be a number, got {strike_x!r}') from exc
    if not math.isfinite(value):
        raise ValueError(f'strike_x must be finite, got {strike_x!r}')
    return value
