"""The outgoing ball velocity that lands the return on a target (paper 003, sections 3.2, 5.2).

Paper 003 poses the return as a boundary-value problem: from the hit point p1, with the
outgoing spin w1 (constant in flight), find the outgoing velocity v1 whose flight reaches
the target p2 at the flight time T, by minimising its Eq. 8, E(v1) = |p2 - p2'(v1)|^2.
Here p2 is the target on the table with the ball centre one radius above the surface,
(x_t, y_t, r), so that reaching it is the first table contact, and p2' is the model
position at T: pp_physics' flight model (gravity, quadratic drag, Magnus; RK4 with
:func:`pp_physics.flight.rk4_step_tuple`) with the planner's nominal ball. The spin may be
given as a function of v1 (the planner passes the impact model's w1 for the racket that
makes v1). With T fixed, E = 0 is three equations in the three unknowns of v1, solved by
a quasi-Newton iteration (a finite-difference Jacobian, then Broyden updates) from the
closed form of paper 003's Eqs 4-5 (drag decoupled per axis, z under gravity only; the
sign of dx applied to v1x too). The flight is integrated in ``ceil(T / MAX_STEP)`` equal
steps: against :func:`pp_physics.simulate.simulate` (0.5 ms steps) the landing differs by
a few micrometres.

How T is chosen is not in paper 003. :func:`flight_time_for_net_height` gives the T at
which the closed-form flight crosses the net at a chosen height (the physics planner's
rule in free-speed mode); in fixed-speed mode the planner lets T float so that the racket
can produce v1 (see :mod:`pp_racket.physics_planner`).

:func:`check_return` then rejects (NoSolution) a flight that is not a return: one that
touches the table before T, does not come down at T, or crosses the net plane lower than
the net top plus the ball radius plus a margin.
"""

import math
from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence, Tuple, Union

import numpy as np

from pp_physics.flight import rk4_step_tuple
from pp_physics.geometry import on_table
from pp_physics.params import BallParams, TableParams
from pp_racket.base import NoSolution

#: Longest RK4 step of the planner's flight integration [s].
MAX_STEP = 0.05
#: Fewest RK4 steps of one flight.
MIN_STEPS = 6
#: Default clearance of the ball's underside over the net top that :func:`check_return`
#: demands [m].
NET_MARGIN = 0.02
#: Flight times the solvers consider [s]: shorter ones need unreasonable ball speeds,
#: longer ones are lobs higher than any rally stroke.
FLIGHT_TIME_RANGE = (0.12, 1.6)

_FD_STEP = 1e-5          # [m/s] finite-difference step of the Jacobian
_TOLERANCE = 1e-8        # [m] |p(T) - p2| at which the solves stop
_MAX_ITERATIONS = 25

State = Tuple[float, ...]  # (px, py, pz, vx, vy, vz, wx, wy, wz)


@dataclass(frozen=True)
class OutgoingSolution:
    """One solved return flight.

    ``velocity`` is v1 [m/s]; ``spin`` the w1 it was solved with [rad/s]; ``flight_time``
    T [s]; ``landing`` the model position at T [m] (ball centre, z = radius);
    ``residual`` |p(T) - p2| [m]; ``iterations`` the quasi-Newton steps taken;
    ``jacobian`` dp(T)/dv1 at the solution (a warm start for a nearby solve).
    """

    velocity: np.ndarray
    spin: np.ndarray
    flight_time: float
    landing: np.ndarray
    residual: float
    iterations: int
    jacobian: np.ndarray


def aim_point(target: Sequence[float], ball: BallParams) -> np.ndarray:
    """Paper 003's p2 for a landing point: the ball centre one radius above the surface."""
    return np.array([float(target[0]), float(target[1]), ball.radius])


def fly(p1: Sequence[float], v1: Sequence[float], w1: Sequence[float], duration: float,
        ball: BallParams) -> List[State]:
    """Free flight states at ``n + 1`` equal steps over ``duration`` [s] (no contacts).

    ``n = max(MIN_STEPS, ceil(duration / MAX_STEP))``; the first state is the start.
    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f'duration must be a finite number > 0, got {duration!r}')
    n = max(MIN_STEPS, int(math.ceil(duration / MAX_STEP)))
    h = duration / n
    state: State = (float(p1[0]), float(p1[1]), float(p1[2]), float(v1[0]), float(v1[1]),
                    float(v1[2]), float(w1[0]), float(w1[1]), float(w1[2]))
    states = [state]
    for _ in range(n):
        state = rk4_step_tuple(state, h, ball)
        states.append(state)
    return states


def position_at(p1, v1, w1, duration: float, ball: BallParams) -> np.ndarray:
    """The model position [m] after ``duration`` [s] of free flight."""
    return np.array(fly(p1, v1, w1, duration, ball)[-1][0:3])


def seed_velocity(p1: Sequence[float], p2: Sequence[float], flight_time: float,
                  ball: BallParams) -> np.ndarray:
    """Paper 003's closed form (Eqs 4-5): v1 reaching p2 at T without spin.

    x and y under decoupled quadratic drag (x'' = -D |x'| x', D = k_d), z under gravity
    only: v1x = sgn(dx) (exp(D |dx|) - 1) / (D T), likewise v1y, v1z = g T / 2 + dz / T.
    """
    if not (math.isfinite(flight_time) and flight_time > 0.0):
        raise ValueError(f'flight_time must be a finite number > 0, got {flight_time!r}')
    d = np.asarray(p2, dtype=float) - np.asarray(p1, dtype=float)
    k = ball.k_d
    v = np.empty(3)
    for i in (0, 1):
        if k > 0.0:
            v[i] = math.copysign(math.expm1(k * abs(d[i])) / (k * flight_time), d[i])
        else:
            v[i] = d[i] / flight_time
    v[2] = 0.5 * ball.gravity * flight_time + d[2] / flight_time
    return v


def net_time_fraction(p1: Sequence[float], p2: Sequence[float], ball: BallParams,
                      table: TableParams) -> float:
    """Fraction of the flight time at which the closed-form flight p1 -> p2 crosses the
    net plane (independent of T under the decoupled drag of Eq. 4); ValueError unless
    the flight crosses it."""
    x1, x2 = float(p1[0]), float(p2[0])
    if not x1 < table.net_x < x2:
        raise ValueError(f'the flight from x = {x1:.3f} m to x = {x2:.3f} m does not cross '
                         f'the net plane x = {table.net_x:.3f} m')
    k = ball.k_d
    if k == 0.0:
        return (table.net_x - x1) / (x2 - x1)
    return math.expm1(k * (table.net_x - x1)) / math.expm1(k * (x2 - x1))


def flight_time_for_net_height(p1: Sequence[float], p2: Sequence[float], net_height: float,
                               ball: BallParams, table: TableParams) -> float:
    """The flight time T [s] at which the closed-form flight p1 -> p2 (Eqs 4-5) crosses the
    net plane with its centre at ``net_height`` [m] above the surface.

    With rho the net time fraction (:func:`net_time_fraction`) the closed-form height at
    the net is z1 (1 - rho) + rho z2 + (g / 2) rho (1 - rho) T^2, solved for T. Returns
    the lower end of FLIGHT_TIME_RANGE when the straight line already passes that high,
    and at most its upper end.
    """
    rho = net_time_fraction(p1, p2, ball, table)
    chord = float(p1[2]) * (1.0 - rho) + rho * float(p2[2])
    rise = net_height - chord
    lo, hi = FLIGHT_TIME_RANGE
    if rise <= 0.0:
        return lo
    t = math.sqrt(rise / (0.5 * ball.gravity * rho * (1.0 - rho)))
    return min(max(t, lo), hi)


SpinLike = Union[Sequence[float], Callable[[np.ndarray], np.ndarray]]


def _spin_of(spin: SpinLike, v: np.ndarray) -> np.ndarray:
    return np.asarray(spin(v) if callable(spin) else spin, dtype=float)


def _newton(residual: Callable[[np.ndarray], np.ndarray], x: np.ndarray,
            jacobian: Callable[[np.ndarray, np.ndarray], np.ndarray],
            jac0: Optional[np.ndarray], tolerance: float, what: str
            ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Quasi-Newton: a finite-difference Jacobian (or ``jac0``), Broyden's rank-one updates,
    a fresh Jacobian and then step halving whenever a step does not halve the error.

    Returns (x, residual, Jacobian, iterations); NoSolution if ``tolerance`` is not reached.
    """
    f = residual(x)
    jac = jac0 if jac0 is not None else jacobian(x, f)
    fresh = jac0 is None
    err = float(np.linalg.norm(f))
    it = 0
    while err > tolerance:
        if it >= _MAX_ITERATIONS:
            raise NoSolution(f'{what} did not converge (error {err:.2e})')
        it += 1
        try:
            step = -np.linalg.solve(jac, f)
        except np.linalg.LinAlgError:
            raise NoSolution(f'{what}: singular Jacobian') from None
        tries = 6 if fresh else 1
        for k in range(tries):
            x_new = x + step
            f_new = residual(x_new)
            err_new = float(np.linalg.norm(f_new))
            if err_new < 0.5 * err or err_new < tolerance or k == tries - 1:
                break
            step = 0.5 * step
        if not (err_new < err or err_new < tolerance):
            if fresh:
                raise NoSolution(f'{what} does not descend (error {err:.2e})')
            jac, fresh = jacobian(x, f), True
            continue
        # Broyden's rank-one update keeps the Jacobian consistent with the step taken.
        jac = jac + np.outer(f_new - f - jac @ step, step) / float(step @ step)
        fresh = False
        x, f, err = x_new, f_new, err_new
    return x, f, jac, it


def solve_outgoing(p1: Sequence[float], target: Sequence[float], spin: SpinLike,
                   flight_time: float, ball: BallParams,
                   guess: Optional[Sequence[float]] = None,
                   jacobian: Optional[np.ndarray] = None,
                   tolerance: float = _TOLERANCE) -> OutgoingSolution:
    """v1 minimising paper 003's Eq. 8 for the flight time T (``flight_time``).

    Args:
        p1: hit point (ball centre) [m].
        target: landing point [m] (its z is ignored: the aim is z = ball radius).
        spin: outgoing spin w1 [rad/s], or a function of v1 giving it (the impact model's
            spin for the racket that produces v1: flight and impact then agree).
        flight_time: T [s].
        ball: the nominal ball of the planner.
        guess: starting v1 [m/s]; default the closed form :func:`seed_velocity`.
        jacobian: starting dp(T)/dv1 (e.g. from a nearby solve); default finite differences.
        tolerance: |p(T) - p2| [m] at which to stop.

    Raises:
        NoSolution: if the iteration does not reach ``tolerance``.
    """
    p1 = np.asarray(p1, dtype=float)
    p2 = aim_point(target, ball)

    def residual(v: np.ndarray) -> np.ndarray:
        return position_at(p1, v, _spin_of(spin, v), flight_time, ball) - p2

    def fd_jacobian(v: np.ndarray, f: np.ndarray) -> np.ndarray:
        jac = np.empty((3, 3))
        for j in range(3):
            dv = v.copy()
            dv[j] += _FD_STEP
            jac[:, j] = (residual(dv) - f) / _FD_STEP
        return jac

    v0 = (seed_velocity(p1, p2, flight_time, ball) if guess is None
          else np.array(guess, dtype=float))
    v, f, jac, it = _newton(residual, v0, fd_jacobian, jacobian, tolerance,
                            f'outgoing-velocity solve at T = {flight_time:.3f} s')
    return OutgoingSolution(velocity=v, spin=_spin_of(spin, v), flight_time=float(flight_time),
                            landing=f + p2, residual=float(np.linalg.norm(f)), iterations=it,
                            jacobian=jac)


def solve_outgoing_free_time(p1: Sequence[float], target: Sequence[float], spin: SpinLike,
                             constraint: Callable[[np.ndarray], float], flight_time: float,
                             ball: BallParams, guess: Optional[Sequence[float]] = None,
                             tolerance: float = _TOLERANCE) -> OutgoingSolution:
    """Eq. 8 with the flight time free and one more equation on v1: the (v1, T) with
    p(T) = p2 and ``constraint(v1) = 0`` (e.g. v1 producible by a racket of fixed speed).

    Four equations, four unknowns, the same quasi-Newton as :func:`solve_outgoing`
    (dp/dT is the velocity at T); ``flight_time`` and ``guess`` start it. ``tolerance``
    applies to the stacked residual [m and the constraint's unit].
    """
    p1 = np.asarray(p1, dtype=float)
    p2 = aim_point(target, ball)

    last = {'x': None, 'end': None}

    def flight(x: np.ndarray) -> State:
        if last['x'] is not None and np.array_equal(x, last['x']):
            return last['end']
        if not x[3] > 0.0:
            raise NoSolution(f'the flight time went negative ({x[3]:.3f} s)')
        end = fly(p1, x[0:3], _spin_of(spin, x[0:3]), float(x[3]), ball)[-1]
        last.update(x=x.copy(), end=end)
        return end

    def residual(x: np.ndarray) -> np.ndarray:
        end = flight(x)
        return np.array([end[0] - p2[0], end[1] - p2[1], end[2] - p2[2],
                         constraint(x[0:3])])

    def fd_jacobian(x: np.ndarray, f: np.ndarray) -> np.ndarray:
        jac = np.empty((4, 4))
        end = flight(x)
        jac[:, 3] = (end[3], end[4], end[5], 0.0)
        for j in range(3):
            dx = x.copy()
            dx[j] += _FD_STEP
            jac[:, j] = (residual(dx) - f) / _FD_STEP
        return jac

    x0 = np.empty(4)
    x0[0:3] = (seed_velocity(p1, p2, flight_time, ball) if guess is None
               else np.asarray(guess, dtype=float))
    x0[3] = flight_time
    x, f, jac, it = _newton(residual, x0, fd_jacobian, None, tolerance,
                            'outgoing-velocity solve with free flight time')
    v = x[0:3]
    return OutgoingSolution(velocity=v.copy(), spin=_spin_of(spin, v), flight_time=float(x[3]),
                            landing=f[0:3] + p2, residual=float(np.linalg.norm(f[0:3])),
                            iterations=it, jacobian=jac[0:3, 0:3])


def _hermite(a: State, b: State, h: float, s: float, i: int) -> float:
    """Cubic Hermite interpolation of coordinate ``i`` between two states, fraction s."""
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * a[i] + (s3 - 2 * s2 + s) * h * a[i + 3]
            + (-2 * s3 + 3 * s2) * b[i] + (s3 - s2) * h * b[i + 3])


def net_crossing(states: Sequence[State], duration: float,
                 table: TableParams) -> Optional[Tuple[float, float]]:
    """(y, z) [m] where the sampled flight first crosses the net plane, else None."""
    h = duration / (len(states) - 1)
    for a, b in zip(states[:-1], states[1:]):
        da, db = a[0] - table.net_x, b[0] - table.net_x
        if da < 0.0 <= db:
            lo, hi = 0.0, 1.0      # bisection on the cubic in x (monotone in a step)
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if _hermite(a, b, h, mid, 0) < table.net_x:
                    lo = mid
                else:
                    hi = mid
            s = 0.5 * (lo + hi)
            return _hermite(a, b, h, s, 1), _hermite(a, b, h, s, 2)
    return None


def apex_height(states: Sequence[State], duration: float) -> float:
    """The highest ball-centre height [m] of a flight of ``duration`` [s] sampled by
    :func:`fly`: the largest sample, or inside the step where v_z changes sign the top of
    the parabola through it (v_z linear over the step)."""
    h = duration / (len(states) - 1)
    top = max(s[2] for s in states)
    for a, b in zip(states[:-1], states[1:]):
        if a[5] > 0.0 >= b[5]:
            tau = h * a[5] / (a[5] - b[5])
            top = max(top, a[2] + 0.5 * a[5] * tau)
    return top


def check_return(states: Sequence[State], duration: float, ball: BallParams,
                 table: TableParams, margin: float = NET_MARGIN) -> float:
    """Reject (NoSolution) a flight that is no return; else the height of the ball centre
    where it crosses the net plane [m].

    ``states`` is a flight of ``duration`` [s] sampled by :func:`fly` that should end on
    the target. It must come down at its end (v_z < 0), stay above the table (centre above
    z = r over the table) before it, and cross the net plane with its centre at least
    ``net_height + r + margin`` high where the net is (|y| <= net half length).
    """
    r = ball.radius
    if not states[-1][5] < 0.0:
        raise NoSolution(f'the return does not come down onto the target (v_z = '
                         f'{states[-1][5]:.2f} m/s at the landing)')
    for s in states[1:-1]:
        if s[2] < r and on_table(s[0], s[1], table):
            raise NoSolution(f'the return touches the table at x = {s[0]:.2f} m, '
                             f'y = {s[1]:.2f} m before the target')
    crossing = net_crossing(states, duration, table)
    if crossing is None:
        raise NoSolution('the return does not cross the net plane')
    y, z = crossing
    need = table.net_height + r + margin
    if abs(y) <= table.net_half_length and z < need:
        raise NoSolution(f'the return crosses the net at z = {z:.3f} m, below the net top '
                         f'plus ball radius and margin ({need:.3f} m)')
    return z
