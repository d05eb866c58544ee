"""The physics planner (paper 003, sections 3.2-3.3 and 5.2-5.3): the flight model and the
impact model, solved backwards from the target.

A plan is the outgoing-velocity solve (:mod:`pp_racket.outgoing`, Eq. 8: the v1 whose
flight from the hit point reaches the target, ball centre at z = r, at the flight time T)
with the inversion of the impact model (:mod:`pp_racket.impact`, Eq. 2) for the racket.
Both use the planner's nominal coefficients (PlannerConfig: ball, table, racket).

* The outgoing spin is the one the impact model gives for the racket that produces v1
  (Eq. 2's w1, a function of v1 through the inversion), so the solve's flight is the flight
  the planned racket starts: there is no separate spin guess to iterate.
* Free speed (V = s n): T is our rule, not paper 003's (it leaves T open): the T at which
  the closed-form flight of Eqs 4-5 crosses the net with the ball centre ``net_clearance``
  above the net top (:func:`pp_racket.outgoing.flight_time_for_net_height`); then v1 for T
  (:func:`pp_racket.outgoing.solve_outgoing`) and the exact inversion for
  (alpha, beta, s) (:func:`pp_racket.impact.invert_free`). A racket speed over
  ``max_racket_speed`` or a flight that fails the net check is tried again with longer
  flights (T x 1.25, up to four times); a flight whose apex is over
  ``PlannerConfig.max_apex_height`` is tried again with shorter ones, down towards the
  closed-form T that just clears the net by ``PlannerConfig.min_net_clearance``
  (:data:`_SHORTER`), before NoSolution.
* Fixed speed (V = PlannerConfig.fixed_racket_velocity): the face normal has two degrees of
  freedom for three velocity equations, so T is the third unknown: the impact inversion
  (:func:`pp_racket.impact.invert_fixed`) meets the tangential equations exactly and T is
  chosen so that the normal one holds too (:attr:`pp_racket.impact.FixedImpact.mismatch`
  = 0): :func:`pp_racket.outgoing.solve_outgoing_free_time`, four equations in (v1, T).
  Its roots in T are bracketed on a grid with the closed-form v1 (cheap) and tried lowest
  flight first; one whose closed-form flight would clearly fail the net check goes after
  the others (NET_PRECHECK_SLACK), a solved flight that fails it falls back to the next
  root (the lob). No root is NoSolution: the fixed racket speed cannot send this ball onto
  the target (too fast for a short target, or too slow for a far one); nor is a root
  whose flight breaks the return limits (apex over ``max_apex_height``, net clearance
  under ``min_net_clearance``): the fixed speed then has no return within them.

The incoming spin is the request's ``ball_spin`` when given, else zero, or else (with
``spin_from_acceleration``) the spin read from the request's vertical acceleration
(:func:`pp_racket.impact.incoming_spin`).

The plan's ``predicted_landing`` executes the plan in the nominal model: Eq. 2
(pp_physics.contacts.racket_rebound) on the incoming ball, then the flight to the first
contact, reported on the table surface (z = 0, like the target); ``flight_time`` is the
hit-to-contact time of that flight, ``apex_height`` its highest ball-centre height above
the table surface (:func:`pp_racket.outgoing.apex_height`): every plan keeps it at most
``PlannerConfig.max_apex_height``.
"""

import math
from typing import List, Optional, Tuple

import numpy as np

from pp_physics.contacts import racket_rebound
from pp_physics.geometry import on_table
from pp_racket import impact, outgoing
from pp_racket.base import (NoSolution, Planner, PlannerConfig, RacketPlan, SPEED_FREE,
                            StrikeRequest)

#: Default height of the ball centre over the net top for the free-speed rule [m].
NET_CLEARANCE = 0.20
#: The closed-form net height of a fixed-speed root is within -0.06 .. +0.04 m of the
#: solved flight's for the low roots (measured over launcher serves); a root more than
#: this below the net check is solved only after the others [m].
NET_PRECHECK_SLACK = 0.08
#: Flight-time grid that brackets the fixed-speed roots (points).
_GRID_POINTS = 40
_LONGER = (1.0, 1.25, 1.25 ** 2, 1.25 ** 3, 1.25 ** 4)
#: Free speed, after an apex over the bound: flight times between the rule's T and the
#: closed-form T that just clears the net, as fractions of the way (geometric) [-].
_SHORTER = (0.25, 0.5, 0.75, 0.9)


class _ApexTooHigh(NoSolution):
    """The flight's apex is over PlannerConfig.max_apex_height (longer flights are higher)."""


class PhysicsPlanner(Planner):
    """Paper 003's planner: Eq. 8 for the outgoing velocity, Eq. 2 inverted for the racket.

    Args:
        config: the robot and the nominal coefficients.
        net_clearance: free speed: the flight time is the one whose closed-form flight
            crosses the net with its centre this high above the net top [m].
        net_margin: every plan's flight must cross the net with the ball's underside at
            least this high above the net top [m] (:func:`pp_racket.outgoing.check_return`);
            default ``config.min_net_clearance``.
        spin_from_acceleration: without ``request.ball_spin``, estimate the incoming spin
            from ``request.ball_acceleration_z`` instead of assuming none.
    """

    name = 'physics'

    def __init__(self, config: PlannerConfig = PlannerConfig(),
                 net_clearance: float = NET_CLEARANCE, net_margin: Optional[float] = None,
                 spin_from_acceleration: bool = False) -> None:
        if net_margin is None:
            net_margin = config.min_net_clearance
        for key, value in (('net_clearance', net_clearance), ('net_margin', net_margin)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{key}: must be a finite number >= 0, got {value!r}')
        self.config = config
        self.net_clearance = float(net_clearance)
        self.net_margin = float(net_margin)
        self.spin_from_acceleration = bool(spin_from_acceleration)

    def plan(self, request: StrikeRequest) -> RacketPlan:
        """The racket at the hit for ``request`` (see the module docstring).

        Raises:
            NoSolution: the target is not on the opponent's half, the hit point is not on
                the robot's side of the net or is inside the table, or no racket state
                within the limits returns the ball onto the target over the net.
        """
        cfg = self.config
        p1 = request.hit_point
        target = request.target
        table = cfg.table
        if not (target[0] > table.net_x and on_table(target[0], target[1], table)):
            raise NoSolution(f'target ({target[0]:.2f}, {target[1]:.2f}) m is not on the '
                             f'opponent half (x in ({table.net_x:.2f}, {table.length:.2f}], '
                             f'|y| <= {table.half_width:.4f})')
        if not p1[0] < table.net_x:
            raise NoSolution(f'hit point x {p1[0]:.2f} m is not on the robot side of the net')
        if p1[2] < cfg.ball.radius and on_table(p1[0], p1[1], table):
            raise NoSolution(f'hit point z {p1[2]:.3f} m is inside the table (the ball centre '
                             f'is at least {cfg.ball.radius:.3f} m above it)')
        w0 = impact.incoming_spin(request, cfg.ball, self.spin_from_acceleration)
        if cfg.speed_mode == SPEED_FREE:
            return self._plan_free(request, w0)
        return self._plan_fixed(request, w0)

    # -- free speed ----------------------------------------------------------------------

    def _plan_free(self, request: StrikeRequest, w0: np.ndarray):
        cfg = self.config
        p1, v0 = request.hit_point, request.ball_velocity
        p2 = outgoing.aim_point(request.target, cfg.ball)
        t_rule = outgoing.flight_time_for_net_height(
            p1, p2, cfg.table.net_height + self.net_clearance, cfg.ball, cfg.table)
        reasons: List[str] = []
        lo, hi = outgoing.FLIGHT_TIME_RANGE
        times = [t_rule * f for f in _LONGER if t_rule * f <= hi]
        apex_failed = False
        while times:
            t = times.pop(0)
            try:
                imp, shot = self._free_at(p1, v0, w0, request.target, t)
                if abs(imp.speed) <= cfg.max_racket_speed:
                    return self._checked_plan(request, w0, imp.normal, imp.racket_velocity,
                                              shot)
            except _ApexTooHigh as exc:
                reasons.append(f'T {t:.2f} s: {exc}')
                if not apex_failed:     # longer flights rise higher: try shorter ones
                    apex_failed = True
                    t_low = outgoing.flight_time_for_net_height(
                        p1, p2, cfg.table.net_height + cfg.ball.radius + self.net_margin,
                        cfg.ball, cfg.table)
                    times = [t * (t_low / t) ** f for f in _SHORTER if t_low < t]
                continue
            except NoSolution as exc:
                reasons.append(f'T {t:.2f} s: {exc}')
                continue
            reasons.append(f'T {t:.2f} s: racket speed {abs(imp.speed):.2f} m/s over the '
                           f'limit {cfg.max_racket_speed:.2f} m/s')
        raise NoSolution('free speed: no return within the limits (' + '; '.join(reasons)
                         + ')')

    def _free_at(self, p1, v0, w0, target, t: float):
        """Eq. 8 at flight time t with the outgoing spin of the free-speed inversion."""
        cfg = self.config

        def spin(v1: np.ndarray) -> np.ndarray:
            imp = impact.invert_free(v0, w0, v1, cfg.racket, cfg.ball)
            return self._spin_after(v0, w0, imp.normal, imp.racket_velocity)

        shot = outgoing.solve_outgoing(p1, target, spin, t, cfg.ball)
        return impact.invert_free(v0, w0, shot.velocity, cfg.racket, cfg.ball), shot

    # -- fixed speed ---------------------------------------------------------------------

    def _plan_fixed(self, request: StrikeRequest, w0: np.ndarray):
        cfg = self.config
        vel = cfg.fixed_racket_velocity
        reasons: List[str] = []
        roots = self._bracket_roots(request, w0, vel)
        if not roots:
            raise NoSolution(f'fixed speed: the racket at {cfg.racket_speed:.2f} m/s cannot '
                             f'send this ball onto the target for any flight time in '
                             f'{outgoing.FLIGHT_TIME_RANGE} s')
        for t_seed in self._by_net_precheck(request, roots):
            try:
                normal, shot = self._fixed_root(request, w0, vel, t_seed)
                return self._checked_plan(request, w0, normal, vel, shot)
            except NoSolution as exc:
                reasons.append(f'T near {t_seed:.2f} s: {exc}')
        raise NoSolution('fixed speed: no return over the net within the return limits ('
                         + '; '.join(reasons) + ')')

    def _bracket_roots(self, request: StrikeRequest, w0: np.ndarray,
                       vel: np.ndarray) -> List[float]:
        """Flight times where the closed-form mismatch changes sign (linear interpolation
        on the grid), lowest first."""
        cfg = self.config
        p1 = request.hit_point
        p2 = outgoing.aim_point(request.target, cfg.ball)
        ts = np.linspace(*outgoing.FLIGHT_TIME_RANGE, _GRID_POINTS)
        seed = outgoing.seed_velocity(p1, p2, 1.0, cfg.ball)     # v1(T) = (a/T, b/T, ...)
        v1s = np.empty((len(ts), 3))
        v1s[:, 0:2] = seed[0:2] / ts[:, None]
        v1s[:, 2] = 0.5 * cfg.ball.gravity * ts + (p2[2] - p1[2]) / ts
        c = impact.fixed_mismatch(request.ball_velocity, w0, v1s, vel, cfg.racket, cfg.ball)
        flips = np.nonzero(np.sign(c[:-1]) * np.sign(c[1:]) <= 0.0)[0]
        return [float(ts[i] - c[i] * (ts[i + 1] - ts[i]) / (c[i + 1] - c[i]))
                if c[i + 1] != c[i] else float(ts[i]) for i in flips]

    def _by_net_precheck(self, request: StrikeRequest, roots: List[float]) -> List[float]:
        """The roots whose closed-form flight clears the net (within NET_PRECHECK_SLACK)
        first, the others after them (each still gets the exact check)."""
        cfg = self.config
        p1 = request.hit_point
        p2 = outgoing.aim_point(request.target, cfg.ball)
        rho = outgoing.net_time_fraction(p1, p2, cfg.ball, cfg.table)
        need = cfg.table.net_height + cfg.ball.radius + self.net_margin
        chord = p1[2] * (1.0 - rho) + rho * p2[2]

        def clears(t: float) -> bool:
            height = chord + 0.5 * cfg.ball.gravity * rho * (1.0 - rho) * t * t
            return height + NET_PRECHECK_SLACK >= need

        return [t for t in roots if clears(t)] + [t for t in roots if not clears(t)]

    def _fixed_root(self, request: StrikeRequest, w0: np.ndarray, vel: np.ndarray,
                    t_seed: float) -> Tuple[np.ndarray, outgoing.OutgoingSolution]:
        """Eq. 8 with the flight time free and the fixed-speed mismatch as fourth equation."""
        cfg = self.config
        v0 = request.ball_velocity

        def spin(v1: np.ndarray) -> np.ndarray:
            imp = impact.invert_fixed(v0, w0, v1, vel, cfg.racket, cfg.ball)
            return self._spin_after(v0, w0, imp.normal, vel)

        def mismatch(v1: np.ndarray) -> float:
            return impact.invert_fixed(v0, w0, v1, vel, cfg.racket, cfg.ball).mismatch

        shot = outgoing.solve_outgoing_free_time(request.hit_point, request.target, spin,
                                                 mismatch, t_seed, cfg.ball)
        return impact.invert_fixed(v0, w0, shot.velocity, vel, cfg.racket,
                                   cfg.ball).normal, shot

    # -- shared --------------------------------------------------------------------------

    def _spin_after(self, v0, w0, normal, vel) -> np.ndarray:
        """Eq. 2's outgoing spin for the racket state (the spin the return flies with)."""
        return impact.spin_after(v0, w0, normal, vel, self.config.racket, self.config.ball)

    def _checked_plan(self, request: StrikeRequest, w0, normal, vel,
                      shot: outgoing.OutgoingSolution) -> RacketPlan:
        """The plan executed in the nominal model (Eq. 2, then the flight over the solved
        flight time), checked to be a return (:func:`pp_racket.outgoing.check_return`)
        within the apex limit, with its landing on the table surface (z = 0), its
        hit-to-contact time and its apex."""
        cfg = self.config
        v1, w1 = racket_rebound(request.ball_velocity, w0, normal, vel, cfg.racket, cfg.ball)
        states = outgoing.fly(request.hit_point, v1, w1, shot.flight_time, cfg.ball)
        outgoing.check_return(states, shot.flight_time, cfg.ball, cfg.table, self.net_margin)
        apex = outgoing.apex_height(states, shot.flight_time)
        if apex > cfg.max_apex_height:
            raise _ApexTooHigh(f'the return rises to {apex:.3f} m, over the apex limit '
                               f'{cfg.max_apex_height:.3f} m')
        end = states[-1]
        dt = -(end[2] - cfg.ball.radius) / end[5]    # to z = r: nanoseconds off at most
        landing = np.array([end[0] + end[3] * dt, end[1] + end[4] * dt, 0.0])
        return RacketPlan(normal=normal, racket_velocity=vel, outgoing_velocity=shot.velocity,
                          predicted_landing=landing, flight_time=shot.flight_time + dt,
                          apex_height=apex)


def make(config: PlannerConfig) -> PhysicsPlanner:
    """The registry's constructor: a PhysicsPlanner with the default rule parameters."""
    return PhysicsPlanner(config)
