"""Executed strikes paired with the return flights the cameras see (no rclpy).

:class:`StrikeObserver` keeps the strike goal that stands for each ball (the planner's
latest OK goal: its hit time, the racket's normal and velocity, the incoming velocity and
spin the plan assumed), collects the fused ball states (position, time), and once the
return's first states are in (``window`` after the hit, and ``latency`` for them to
arrive), fits the outgoing velocity at the hit time (:func:`fit_outgoing`) and gives the
strike to a pp_racket.racket_model.RacketModelEstimator. The incoming velocity at the hit
is fitted the same way to the last states before it (after the bounce), or, with too few
of them, taken from the plan (the prediction's, less exact: PREDICTED_VELOCITY_SD). Each
strike ends as one :class:`StrikeOutcome`: used, or refused with the reason (too few
states: a frame-dropped return; a fit or a strike the estimator refuses).

:func:`fit_outgoing` is a least-squares fit of the states in the window to the flight from
the hit, p(tau) = p0 + v tau + a tau^2 / 2 with tau = t - t_hit and the acceleration a of
the nominal flight model (gravity, drag, and the Magnus force of the spin given) at the
fit's mean velocity, iterated; v is the outgoing velocity taken back to the hit time, with
its standard deviation from the fit's residuals.
"""

import bisect
import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from pp_physics.params import BallParams, RacketParams
from pp_racket.impact import spin_after
from pp_racket.racket_model import RacketModelEstimator

#: [s] the states fitted: from this long after the hit (the contact itself, the racket in
#: the way) to this long after it (drag and spin change the flight more the longer it is)
WINDOW = (0.008, 0.10)
#: [s] the incoming states fitted: from this long before the hit (cut after the bounce when
#: it falls inside) to this long before it
WINDOW_IN = (0.10, 0.006)
#: [m/s] the incoming velocity's standard deviation per axis when too few incoming states
#: are seen and the plan's own (the prediction's, made the lead time earlier) is taken: the
#: physics/ekf prediction's error at the hit, lead 0.1 s, on the validation sessions
#: (`pp bench identification`'s seed RACKET_IDENTIFICATION_VALIDATION: 0.24 / 0.19 /
#: 0.07 m/s in x / y / z)
PREDICTED_VELOCITY_SD = 0.2
#: [m/s] the least standard deviation of a fitted velocity per axis (the fit's model
#: error: the nominal drag and the expected spin stand for the ball's own): the fits' errors
#: on the validation sessions were 0.04-0.05 m/s in x, 0.02 in y and z, where the fits
#: themselves report 0.015
MIN_FIT_VELOCITY_SD = 0.05
#: the fewest states of a fit (at 120-170 Hz the window holds 11-16)
MIN_STATES = 6
#: [s] how long after the window a strike waits for its states (their transport)
LATENCY = 0.1
#: [s] a strike with no verdict this long after its hit is dropped
MAX_AGE = 2.0
#: [m] the least residual standard deviation the fit assumes (the fusion's noise floor)
MIN_RESIDUAL_SD = 0.0005
#: [s] states older than this behind the newest are forgotten
STATE_MEMORY = 3.0


@dataclass(frozen=True)
class OutgoingFit:
    """The outgoing velocity at the hit time [m/s], its standard deviation per axis [m/s],
    the states fitted, their residual standard deviation [m] and the fitted position at
    the hit time [m]."""

    velocity: np.ndarray
    velocity_sd: float
    states: int
    residual_sd: float
    position: np.ndarray


def fit_outgoing(times: Sequence[float], positions: Sequence[Sequence[float]], t_hit: float,
                 ball: BallParams = BallParams(), spin: Optional[Sequence[float]] = None,
                 iterations: int = 3) -> OutgoingFit:
    """The outgoing velocity at ``t_hit`` fitted to the states (times [s], positions (N, 3)
    [m]) of the return (module doc). ValueError when fewer than 3 states or they span no
    time."""
    t = np.asarray(times, dtype=float) - float(t_hit)
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    if len(t) < 3 or len(t) != len(p) or not np.ptp(t) > 0.0:
        raise ValueError(f'{len(t)} states spanning {np.ptp(t) if len(t) else 0.0:.3f} s: '
                         'too few to fit')
    w = np.zeros(3) if spin is None else np.asarray(spin, dtype=float)
    x = np.stack([np.ones_like(t), t], axis=1)
    xtx_inv = np.linalg.inv(x.T @ x)
    solve = xtx_inv @ x.T
    acc = np.array([0.0, 0.0, -ball.gravity])
    half = 0.5 * t * t
    t_mean = float(t.mean())
    for _ in range(max(1, iterations)):
        coef = solve @ (p - half[:, None] * acc[None, :])       # rows: p0, v
        v_mid = coef[1] + acc * t_mean
        speed = float(np.linalg.norm(v_mid))
        acc = (np.array([0.0, 0.0, -ball.gravity]) - ball.k_d * speed * v_mid
               + ball.k_m * np.cross(w, v_mid))
    coef = solve @ (p - half[:, None] * acc[None, :])
    resid = p - x @ coef - half[:, None] * acc[None, :]
    dof = max(1, 3 * (len(t) - 2))
    sd = max(MIN_RESIDUAL_SD, math.sqrt(float(np.sum(resid * resid)) / dof))
    return OutgoingFit(coef[1].copy(), sd * math.sqrt(float(xtx_inv[1, 1])), len(t), sd,
                       coef[0].copy())


@dataclass(frozen=True)
class Strike:
    """A goal sent to the robot: what the estimator needs of it (table frame, SI)."""

    trajectory_id: int
    goal_id: int
    t_hit: float
    normal: np.ndarray
    racket_velocity: np.ndarray
    ball_velocity_in: np.ndarray
    ball_spin_in: Optional[np.ndarray] = None
    #: the spin the plan expects the return to fly with (the fit's Magnus), if known
    spin_out: Optional[np.ndarray] = None


def strike_of_plan(trajectory_id: int, goal_id: int, request, plan,
                   racket: RacketParams = RacketParams(),
                   ball: BallParams = BallParams()) -> Strike:
    """The Strike of a plan (pp_racket.base.RacketPlan) for a request (StrikeRequest):
    the return's expected spin is the impact model's for `racket` (the planner's)."""
    w0 = request.ball_spin
    spin = spin_after(request.ball_velocity, np.zeros(3) if w0 is None else w0, plan.normal,
                      plan.racket_velocity, racket, ball)
    return Strike(int(trajectory_id), int(goal_id), float(request.t_hit),
                  np.array(plan.normal, dtype=float), np.array(plan.racket_velocity, dtype=float),
                  np.array(request.ball_velocity, dtype=float),
                  None if w0 is None else np.array(w0, dtype=float), spin)


def incoming_window(times: Sequence[float], positions: Sequence[Sequence[float]]) -> int:
    """The index of the first state after the bounce among incoming states in time order
    (0 when none is seen): the lowest state, when the ball falls before it and rises after
    it."""
    if len(times) < 3:
        return 0
    z = np.asarray(positions, dtype=float).reshape(-1, 3)[:, 2]
    k = int(np.argmin(z))
    return k + 1 if 0 < k < len(z) - 1 else 0


@dataclass
class StrikeOutcome:
    """What came of one strike."""

    strike: Strike
    used: bool
    reason: str
    fit: Optional[OutgoingFit] = None
    #: the incoming states' fit (None: the plan's incoming velocity was taken)
    fit_in: Optional[OutgoingFit] = None


@dataclass
class StrikeObserver:
    """Strikes and fused states in, estimator updates out (module doc)."""

    estimator: RacketModelEstimator
    ball: BallParams = field(default_factory=BallParams)
    window: Tuple[float, float] = WINDOW
    min_states: int = MIN_STATES
    latency: float = LATENCY

    def __post_init__(self) -> None:
        lo, hi = self.window
        if not 0.0 <= lo < hi:
            raise ValueError(f'window must be (start, end) with 0 <= start < end, got '
                             f'{self.window!r}')
        if self.min_states < 3:
            raise ValueError(f'min_states must be >= 3, got {self.min_states}')
        self._pending: Dict[int, Strike] = {}
        self._t: List[float] = []
        self._p: List[Tuple[float, float, float]] = []
        self.outcomes = 0

    @property
    def pending(self) -> int:
        """Strikes waiting for their return."""
        return len(self._pending)

    def on_goal(self, strike: Strike) -> None:
        """The goal that now stands for its ball (a re-plan replaces the one before)."""
        self._pending[int(strike.trajectory_id)] = strike

    def on_cancel(self, trajectory_id: int) -> None:
        """The ball's goal was withdrawn: no strike to observe."""
        self._pending.pop(int(trajectory_id), None)

    def on_state(self, t: float, position: Sequence[float]) -> None:
        """A fused ball position [m] at time t [s] (any ball; kept in time order)."""
        t = float(t)
        item = (float(position[0]), float(position[1]), float(position[2]))
        if not (math.isfinite(t) and all(math.isfinite(v) for v in item)):
            return
        if not self._t or t >= self._t[-1]:
            self._t.append(t)
            self._p.append(item)
        else:
            k = bisect.bisect_right(self._t, t)
            self._t.insert(k, t)
            self._p.insert(k, item)
        if self._t[0] < self._t[-1] - STATE_MEMORY:
            k = bisect.bisect_left(self._t, self._t[-1] - STATE_MEMORY)
            del self._t[:k], self._p[:k]

    def poll(self, now: float) -> List[StrikeOutcome]:
        """The strikes whose return window (and latency) has passed by ``now`` [s]."""
        out = []
        lo, hi = self.window
        for tid, strike in list(self._pending.items()):
            if now < strike.t_hit + hi + self.latency:
                continue
            del self._pending[tid]
            if now > strike.t_hit + MAX_AGE:
                out.append(StrikeOutcome(strike, False, 'no return states in time'))
                continue
            a = bisect.bisect_left(self._t, strike.t_hit + lo)
            b = bisect.bisect_right(self._t, strike.t_hit + hi)
            n = b - a
            if n < self.min_states:
                out.append(StrikeOutcome(strike, False, f'{n} return states in the window '
                                         f'(at least {self.min_states}): dropped frames, or '
                                         'no return'))
                continue
            try:
                fit = fit_outgoing(self._t[a:b], self._p[a:b], strike.t_hit, self.ball,
                                   strike.spin_out)
            except ValueError as exc:
                out.append(StrikeOutcome(strike, False, f'fit: {exc}'))
                continue
            v_in, sd_in, fit_in = self._incoming(strike)
            used = self.estimator.observe(v_in, strike.ball_spin_in, strike.normal,
                                          strike.racket_velocity, fit.velocity,
                                          velocity_out_sd=max(MIN_FIT_VELOCITY_SD,
                                                              fit.velocity_sd),
                                          velocity_in_sd=sd_in)
            out.append(StrikeOutcome(strike, used, self.estimator.last_reason, fit, fit_in))
        self.outcomes += len(out)
        return out

    def _incoming(self, strike: Strike):
        """(incoming velocity at the hit, its SD, the fit or None): the fit of the states
        before the hit after the bounce (WINDOW_IN), else the plan's own."""
        early, late = WINDOW_IN
        a = bisect.bisect_left(self._t, strike.t_hit - early)
        b = bisect.bisect_right(self._t, strike.t_hit - late)
        a += incoming_window(self._t[a:b], self._p[a:b])
        if b - a >= self.min_states:
            try:
                fit = fit_outgoing(self._t[a:b], self._p[a:b], strike.t_hit, self.ball,
                                   strike.ball_spin_in)
                # a flight that reaches the table before the hit bounced after its last
                # state seen: its fit is not the ball at the hit
                if fit.position[2] >= self.ball.radius:
                    return fit.velocity, max(MIN_FIT_VELOCITY_SD, fit.velocity_sd), fit
            except ValueError:
                pass
        return strike.ball_velocity_in, PREDICTED_VELOCITY_SD, None
