"""The forward integration every physics predictor ends with: RK4 through table contacts.

From a start state the flight is integrated with fixed RK4 steps (``dt`` = 5 ms by
default, on plain float 9-tuples), a table rebound is applied where the ball centre comes
down through z = r over the playing surface, and the first bounce on the robot's half
(time, contact point, velocity just *before* the impact) and the first crossing of the
plane x = ``strike_x`` after it, moving toward -x, are reported. Contact and plane-crossing
times are refined inside the step with a cubic Hermite root and the state there is
re-integrated exactly. What the three spin slots of the state hold is up to the step and
rebound functions (the table-frame spin of :func:`standard_step`, or paper 002's ball-frame
spin).
"""

import math
from dataclasses import dataclass, field
from typing import Callable, List, Optional, Tuple

import numpy as np

from pp_physics.flight import rk4_step_tuple
from pp_physics.params import BallParams, TableParams
from pp_predict.base import FlightEvent, Prediction
from pp_predict.filters import hermite_root, on_table, TableState

#: [m] through the hit volume, a first landing up to this far behind the robot's end line
#: is flown as a bounce (its chance of being on the table is pp_predict.hit's to weigh)
END_LINE_MARGIN = 1.0

#: (px, py, pz, vx, vy, vz, s1, s2, s3): a ``TableState`` or paper 002's ``BallFrameState``;
#: the rollout reads only position and velocity, the step and rebound functions the spin
RolloutState = Tuple[float, ...]
StepFn = Callable[[RolloutState, float], RolloutState]     #: step(state, h) -> state
ReboundFn = Callable[[RolloutState], RolloutState]         #: state after a table contact


@dataclass(frozen=True)
class RolloutConfig:
    """How far and how finely a predictor integrates forward."""

    dt: float = 0.005               #: RK4 step and sample spacing [s]
    horizon: float = 1.5            #: longest prediction after the last observation [s]
    max_contacts: int = 4           #: table contacts after which the rollout stops
    #: a robot-side bounce up to this far behind the strike plane [m] is its own strike
    #: point (the crossing lies inside the contact), with the velocity after the bounce
    strike_margin: float = 0.03

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and 0.0 < self.dt <= 0.05):
            raise ValueError(f'RolloutConfig.dt must lie in (0, 0.05] s, got {self.dt!r}')
        if not (math.isfinite(self.horizon) and self.horizon > 0.0):
            raise ValueError(f'RolloutConfig.horizon must be > 0, got {self.horizon!r}')


@dataclass
class Rollout:
    """What one forward integration produced."""

    times: List[float]
    states: List[RolloutState]
    bounce: Optional[FlightEvent] = None
    strike: Optional[FlightEvent] = None
    #: (time, state just before, state just after) of each table contact
    contacts: List[Tuple[float, RolloutState, RolloutState]] = field(default_factory=list)


def rollout(state: RolloutState, t0: float, t_ref: float, strike_x: float, step: StepFn,
            rebound: ReboundFn, table: TableParams = TableParams(), radius: float = 0.02,
            config: RolloutConfig = RolloutConfig(), bounced: bool = False,
            end_x: Optional[float] = None) -> Rollout:
    """Integrate a 9-tuple state from ``t0`` with table contacts until past the strike plane
    (``end_x`` None), or through the hit volume: until the ball, after its robot-side
    bounce, is past x = ``end_x`` or comes down on the table again.

    Args:
        state: (px, py, pz, vx, vy, vz, s1, s2, s3) at ``t0``; the last three are whatever
            ``step`` and ``rebound`` read as spin.
        t0: time of ``state`` [s].
        t_ref: samples are kept from this time on (the last observation) [s].
        strike_x: x of the strike plane [m].
        step: one integration step ``step(state, h)``.
        rebound: the state just after a contact from the state just before it.
        table: geometry (the contact counts where the centre is over the playing surface).
        radius: ball radius [m] (contact at z = radius).
        config: step, horizon and contact limit.
        bounced: the robot-side bounce has already happened (strike search active).
        end_x: [m] sample the flight after the bounce until x < ``end_x`` (the hit volume's
            far side, pp_physics.hit), the strike-plane crossing found on the way.
    """
    r = radius
    t, s = float(t0), tuple(state)
    out = Rollout([], [])
    if t >= t_ref:
        out.times.append(t)
        out.states.append(s)
    t_end = max(t, t_ref) + config.horizon
    robot_bounced = bounced
    while t < t_end:
        h = config.dt
        if t < t_ref:
            h = min(h, t_ref - t)
        new = step(s, h)
        if s[2] >= r > new[2]:
            tau = hermite_root(s[2], s[5], new[2], new[5], h, r)
            sc = step(s, tau) if tau > 0.0 else s
            # through the hit volume, a first landing just behind the robot's end line is
            # a bounce the flight's uncertainty may put on the table (pp_predict.hit
            # weighs it): flown as one
            beyond = (end_x is not None and not robot_bounced
                      and -END_LINE_MARGIN <= sc[0] < 0.0 and abs(sc[1]) <= table.half_width)
            if sc[5] < 0.0 and (on_table(sc[0], sc[1], table) or beyond):
                if end_x is not None and robot_bounced:
                    break       # down on the table again: the played flight is over
                after = rebound(sc)
                t = t + tau
                out.contacts.append((t, sc, after))
                if not robot_bounced and sc[0] < table.net_x:
                    out.bounce = FlightEvent(t, np.array(sc[0:3]), np.array(sc[3:6]))
                    robot_bounced = True
                    if strike_x - config.strike_margin < sc[0] < strike_x:
                        out.strike = FlightEvent(t, np.array(sc[0:3]), np.array(after[3:6]))
                s = after
                if t >= t_ref:
                    out.times.append(t)
                    out.states.append(s)
                if out.strike is not None and end_x is None:
                    s = step(s, config.dt)
                    out.times.append(t + config.dt)
                    out.states.append(s)
                    break
                if len(out.contacts) >= config.max_contacts:
                    break
                continue
        if robot_bounced and out.strike is None and s[0] >= strike_x > new[0]:
            tau = hermite_root(s[0], s[3], new[0], new[3], h, strike_x)
            sc = step(s, tau) if tau > 0.0 else s
            out.strike = FlightEvent(t + tau, np.array(sc[0:3]), np.array(sc[3:6]))
            t, s = t + h, new
            out.times.append(t)
            out.states.append(s)
            if end_x is None:
                break
            continue
        t, s = t + h, new
        if t >= t_ref - 1e-12:
            out.times.append(t)
            out.states.append(s)
        if s[2] < -r or s[3] >= 0.0:
            break            # under the table plane, or moving away
        if s[0] < (strike_x - 1.0 if end_x is None else min(end_x, strike_x - 1e-9)) and (
                end_x is None or robot_bounced):
            break            # well past the plane, or through the hit volume
    return out


def prediction_from_rollout(name: str, t_ref: float, used: int, ro: Rollout,
                            bounce: Optional[FlightEvent] = None) -> Prediction:
    """The :class:`~pp_predict.base.Prediction` of a rollout.

    ``bounce``, when given (a bounce already observed), replaces the rollout's.
    """
    if ro.states:
        arr = np.array(ro.states)
        times = np.array(ro.times)
        points, velocities = arr[:, 0:3].copy(), arr[:, 3:6].copy()
    else:
        times, points, velocities = np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
    bounce = bounce if bounce is not None else ro.bounce
    reason = None
    if ro.strike is None:
        if bounce is None:
            reason = f"{name}: the predicted flight has no bounce on the robot's half"
        else:
            reason = (f'{name}: the predicted flight does not cross the strike plane after '
                      f'its bounce at x = {float(bounce.point[0]):.3f} m')
    return Prediction(predictor=name, t_ref=float(t_ref), observations_used=int(used),
                      sample_times=times, points=points, velocities=velocities,
                      bounce=bounce, strike=ro.strike, reason=reason)


def standard_step(ball: BallParams, k_d: Optional[float] = None
                  ) -> Callable[[TableState, float], TableState]:
    """RK4 step of the project's flight model (spin constant in the table frame); ``k_d``
    [1/m] overrides the ball's drag constant (a filter's estimate)."""
    def step(s: TableState, h: float) -> TableState:
        return rk4_step_tuple(s, h, ball, k_d)
    return step
