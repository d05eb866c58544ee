"""The physics planner (paper 003): plans executed in the noise-free model land on target."""

import math

import numpy as np
import pytest

from pp_physics.contacts import racket_rebound
from pp_physics.flight import acceleration
from pp_physics.params import BallParams, TableParams
from pp_physics.simulate import simulate
from pp_racket import outgoing
from pp_racket.base import NoSolution, PlannerConfig, SPEED_FIXED, SPEED_FREE, StrikeRequest
from pp_racket.physics_planner import PhysicsPlanner
from pp_racket.registry import make_planner

BALL, TABLE = BallParams(), TableParams()
STRIKE_X = 0.4      # the strike plane of papers 004 and 000

#: Serves from behind the opponent's end line: launch velocity, spin (top/back/no/side).
SERVES = {
    'topspin': ((-6.5, 0.3, 1.6), (0.0, -150.0, 0.0)),
    'backspin': ((-5.5, -0.4, 1.3), (0.0, 150.0, 0.0)),
    'nospin': ((-5.5, 0.0, 1.5), (0.0, 0.0, 0.0)),
    'sidespin': ((-5.5, 0.5, 1.2), (0.0, 0.0, 120.0)),
}


def _incoming(name: str):
    """(t, p, v, w) of a served ball where it crosses the strike plane after its bounce."""
    v, w = SERVES[name]
    traj = simulate((2.9, 0.0, 0.3), v, w, BALL, TABLE, t_max=2.0)
    bounce = traj.bounces[0]
    assert bounce.side == 'robot'
    t = _plane_crossing(traj, bounce.t, float(traj.t[-1]), 60)
    return (t,) + traj.state_at(t, BALL)


def _plane_crossing(traj, lo: float, hi: float, steps: int) -> float:
    """The time in [lo, hi] where the flight crosses x = STRIKE_X toward the robot
    (bisection, `steps` halvings; the ball beyond the plane at lo, before it at hi)."""
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if traj.state_at(mid, BALL)[0][0] > STRIKE_X:
            lo = mid
        else:
            hi = mid
    return lo


@pytest.fixture(scope='module')
def incoming():
    return {name: _incoming(name) for name in SERVES}


def _request(state, target, **kwargs) -> StrikeRequest:
    t, p, v, w = state
    return StrikeRequest(hit_point=p, ball_velocity=v, target=target, ball_spin=w, t_hit=t,
                         **kwargs)


def _execute(request: StrikeRequest, plan):
    """Where the ball lands when the plan is carried out in the noise-free world: Eq. 2
    (pp_physics.contacts) at the hit, then the event-driven simulator (0.5 ms steps)."""
    v1, w1 = racket_rebound(request.ball_velocity, request.ball_spin, plan.normal,
                            plan.racket_velocity)
    ret = simulate(request.hit_point, v1, w1, BALL, TABLE, t_max=3.0, t0=request.t_hit)
    first = ret.events[0]
    assert first.kind == 'bounce' and first.side == 'opponent', first
    return v1, first, ret


FREE_TARGETS = [(2.0, 0.0, 0.0), (2.5, -0.5, 0.0), (1.6, 0.5, 0.0)]
FIXED_TARGETS = [(2.0, 0.0, 0.0), (1.6, 0.5, 0.0)]
#: an apex limit high enough for the fixed speed's lobs: the solver tests, not the limits
LOB_APEX = 3.0


@pytest.mark.parametrize('serve', sorted(SERVES))
@pytest.mark.parametrize('target', FREE_TARGETS)
def test_free_speed_plans_land_on_target_within_a_millimetre(incoming, serve, target):
    planner = PhysicsPlanner(PlannerConfig(speed_mode=SPEED_FREE))
    request = _request(incoming[serve], target)
    plan = planner.plan(request)
    v1, landing, ret = _execute(request, plan)
    assert np.linalg.norm(landing.position[:2] - np.asarray(target[:2])) < 1e-3
    # The plan knows what it asked for: the outgoing velocity, the landing, the flight time.
    assert np.linalg.norm(v1 - plan.outgoing_velocity) < 1e-6
    assert np.linalg.norm(plan.predicted_landing[:2] - landing.position[:2]) < 1e-3
    assert plan.predicted_landing[2] == 0.0
    assert abs(plan.flight_time - (landing.t - request.t_hit)) < 1e-3
    # Free speed: the racket moves along its normal, within the speed limit.
    speed = float(np.linalg.norm(plan.racket_velocity))
    assert speed <= planner.config.max_racket_speed
    assert np.linalg.norm(np.cross(plan.racket_velocity, plan.normal)) < 1e-9 * max(speed, 1)
    # The return clears the net by the planner's margin.
    at_net = ret.p[np.argmin(np.abs(ret.p[:, 0] - TABLE.net_x))]
    assert at_net[2] > TABLE.net_height + BALL.radius + planner.net_margin - 0.005


@pytest.mark.parametrize('serve', sorted(SERVES))
@pytest.mark.parametrize('target', FIXED_TARGETS)
def test_fixed_speed_plans_land_on_target_within_a_millimetre(incoming, serve, target):
    config = PlannerConfig(speed_mode=SPEED_FIXED, max_apex_height=LOB_APEX)
    request = _request(incoming[serve], target)
    plan = PhysicsPlanner(config).plan(request)
    assert np.allclose(plan.racket_velocity, config.fixed_racket_velocity)
    v1, landing, _ = _execute(request, plan)
    assert np.linalg.norm(landing.position[:2] - np.asarray(target[:2])) < 1e-3
    assert np.linalg.norm(v1 - plan.outgoing_velocity) < 1e-6


def test_fixed_speed_solves_other_racket_speeds_and_directions(incoming):
    config = PlannerConfig(speed_mode=SPEED_FIXED, racket_speed=2.0,
                           swing_direction=(1.0, 0.3, 0.5))
    request = _request(incoming['nospin'], (2.3, -0.3, 0.0))
    plan = PhysicsPlanner(config).plan(request)
    assert np.allclose(plan.racket_velocity, config.fixed_racket_velocity)
    _, landing, _ = _execute(request, plan)
    assert np.linalg.norm(landing.position[:2] - request.target[:2]) < 1e-3


def test_the_registry_builds_the_physics_planner():
    planner = make_planner('physics', PlannerConfig(speed_mode=SPEED_FREE))
    assert isinstance(planner, PhysicsPlanner) and planner.name == 'physics'
    assert planner.parameter_count() == 0


@pytest.mark.parametrize('target', [(1.0, 0.0, 0.0),       # the robot's own half
                                    (10.0, 0.0, 0.0),      # 10 m away
                                    (2.0, 1.5, 0.0)])      # beside the table
@pytest.mark.parametrize('mode', [SPEED_FREE, SPEED_FIXED])
def test_unreachable_targets_have_no_solution(incoming, target, mode):
    with pytest.raises(NoSolution, match='not on the opponent half'):
        PhysicsPlanner(PlannerConfig(speed_mode=mode)).plan(_request(incoming['nospin'],
                                                                     target))


def test_a_fixed_speed_too_slow_for_the_far_corner_has_no_solution(incoming):
    # The slow backspin ball cannot be sent 2.1 m by a racket at 1.5 m/s; free speed can.
    request = _request(incoming['backspin'], (2.5, -0.5, 0.0))
    with pytest.raises(NoSolution, match='cannot send this ball'):
        PhysicsPlanner(PlannerConfig(speed_mode=SPEED_FIXED)).plan(request)
    PhysicsPlanner(PlannerConfig(speed_mode=SPEED_FREE)).plan(request)


def test_a_racket_speed_limit_too_low_has_no_solution(incoming):
    config = PlannerConfig(speed_mode=SPEED_FREE, racket_speed=0.1, max_racket_speed=0.1)
    with pytest.raises(NoSolution, match='racket speed'):
        PhysicsPlanner(config).plan(_request(incoming['topspin'], (2.5, -0.5, 0.0)))


def test_a_hit_point_beyond_the_net_has_no_solution(incoming):
    t, p, v, w = incoming['nospin']
    request = _request((t, np.array([1.5, 0.0, 0.3]), v, w), (2.2, 0.0, 0.0))
    with pytest.raises(NoSolution, match='robot side'):
        PhysicsPlanner().plan(request)


def test_without_spin_the_plan_assumes_none_or_reads_the_vertical_acceleration():
    t, p, v, w = 0.5, np.array([0.4, 0.1, 0.2]), np.array([-4.5, 0.3, 1.0]), np.array(
        [0.0, -120.0, 0.0])
    a_z = float(acceleration(v, w, BALL)[2])
    target = (2.2, 0.2, 0.0)
    known = PhysicsPlanner(PlannerConfig(speed_mode=SPEED_FREE)).plan(_request(
        (t, p, v, w), target))
    blind = StrikeRequest(hit_point=p, ball_velocity=v, target=target, t_hit=t,
                          ball_acceleration_z=a_z)
    read = PhysicsPlanner(PlannerConfig(speed_mode=SPEED_FREE),
                          spin_from_acceleration=True).plan(blind)
    assumed_none = PhysicsPlanner(PlannerConfig(speed_mode=SPEED_FREE)).plan(blind)
    # This topspin ball spins about y only: a_z gives it back, and with it the same plan.
    assert np.allclose(read.normal, known.normal, atol=1e-6)
    assert np.allclose(read.racket_velocity, known.racket_velocity, atol=1e-5)
    assert math.degrees(math.acos(min(1.0, float(assumed_none.normal @ known.normal)))) > 1.0


def test_outgoing_solve_meets_eq8_and_the_seed_is_close():
    p1, target, w1 = np.array([0.4, 0.1, 0.25]), (2.1, -0.3, 0.0), np.array([0, 60.0, 0])
    shot = outgoing.solve_outgoing(p1, target, w1, 0.45, BALL)
    assert shot.residual < 1e-7
    ret = simulate(p1, shot.velocity, w1, BALL, TABLE, t_max=2.0)
    assert np.linalg.norm(ret.bounces[0].position[:2] - np.asarray(target[:2])) < 1e-4
    assert abs(ret.bounces[0].t - 0.45) < 1e-4
    seed = outgoing.seed_velocity(p1, outgoing.aim_point(target, BALL), 0.45, BALL)
    assert np.linalg.norm(seed - shot.velocity) < 0.25 * np.linalg.norm(shot.velocity)


def test_the_net_check_rejects_a_flight_into_the_net():
    p1 = np.array([0.4, 0.0, 0.12])
    shot = outgoing.solve_outgoing(p1, (1.6, 0.0, 0.0), np.zeros(3), 0.15, BALL)
    states = outgoing.fly(p1, shot.velocity, shot.spin, shot.flight_time, BALL)
    with pytest.raises(NoSolution, match='net'):
        outgoing.check_return(states, shot.flight_time, BALL, TABLE)


@pytest.mark.parametrize('kwargs,field', [(dict(net_clearance=-0.1), 'net_clearance'),
                                          (dict(net_margin=float('nan')), 'net_margin')])
def test_bad_planner_parameters_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        PhysicsPlanner(PlannerConfig(), **kwargs)


def test_bad_flight_times_name_the_field():
    with pytest.raises(ValueError, match='flight_time'):
        outgoing.seed_velocity((0.4, 0.0, 0.2), (2.0, 0.0, 0.02), 0.0, BALL)
    with pytest.raises(ValueError, match='duration'):
        outgoing.fly((0.4, 0.0, 0.2), (4.0, 0.0, 1.0), (0.0, 0.0, 0.0), -1.0, BALL)


# -- the return limits: apex and net clearance ----------------------------------------------

def _generated_requests(n: int, seed: int):
    """n (incoming ball at the strike plane, target) pairs: launcher-like serves of every
    spin over the opponent half, targets anywhere on the robot's landing area."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        v = (rng.uniform(-7.0, -4.5), rng.uniform(-0.6, 0.6), rng.uniform(0.8, 1.9))
        w = rng.uniform(-180.0, 180.0, 3) * np.array([0.3, 1.0, 0.6])
        traj = simulate((2.9, rng.uniform(-0.3, 0.3), 0.3), v, w, BALL, TABLE, t_max=2.0)
        if not traj.bounces or traj.bounces[0].side != 'robot':
            continue
        lo, hi = traj.bounces[0].t, float(traj.t[-1])
        if traj.state_at(hi, BALL)[0][0] > STRIKE_X:
            continue
        lo = _plane_crossing(traj, lo, hi, 50)
        target = (rng.uniform(TABLE.net_x + 0.15, TABLE.length - 0.05),
                  rng.uniform(-TABLE.half_width + 0.05, TABLE.half_width - 0.05), 0.0)
        out.append(((lo,) + traj.state_at(lo, BALL), target))
    return out


def _flown_apex_and_net_height(request: StrikeRequest, plan):
    """The executed return (Eq. 2, then the 0.5 ms simulator up to its first contact):
    its highest centre height and its centre height at the net plane [m]."""
    v1, first, ret = _execute(request, plan)
    before = ret.t <= first.t
    at_net = ret.p[np.argmin(np.abs(ret.p[:, 0] - TABLE.net_x))]
    return float(ret.p[before, 2].max()), float(at_net[2])


def _plans_within_the_limits(planner, n: int, seed: int, refusals) -> int:
    """Plans `planner` makes for n generated requests, each one's planned and flown apex
    within the limit and its flight over the net by the clearance; a refusal must name one
    of `refusals`. Returns how many it planned."""
    config = planner.config
    planned = 0
    for state, target in _generated_requests(n, seed=seed):
        request = _request(state, target)
        try:
            plan = planner.plan(request)
        except NoSolution as exc:
            assert any(r in str(exc) for r in refusals), str(exc)
            continue
        planned += 1
        assert plan.apex_height <= config.max_apex_height
        apex, net_z = _flown_apex_and_net_height(request, plan)
        assert apex <= config.max_apex_height + 1e-3      # the planned flight is the flown one
        assert net_z >= TABLE.net_height + BALL.radius + config.min_net_clearance - 1e-3
    return planned


@pytest.mark.parametrize('apex_limit', [0.5, 0.4])
def test_free_speed_returns_stay_under_the_apex_limit_and_clear_the_net(apex_limit):
    planner = PhysicsPlanner(PlannerConfig(speed_mode=SPEED_FREE, max_apex_height=apex_limit))
    planned = _plans_within_the_limits(planner, 60, 2212, ['limit'])
    assert planned >= 55          # the limit shapes the return; it rarely forbids one


def test_the_apex_limit_lowers_the_free_speed_flight_it_would_break(incoming):
    request = _request(incoming['backspin'], (2.6, 0.5, 0.0))
    high = PhysicsPlanner(PlannerConfig(speed_mode=SPEED_FREE, max_apex_height=LOB_APEX))
    free_apex = high.plan(request).apex_height
    bound = 0.5 * (free_apex + request.hit_point[2] + 0.15)
    low = PhysicsPlanner(PlannerConfig(speed_mode=SPEED_FREE, max_apex_height=bound))
    plan = low.plan(request)
    assert plan.apex_height <= bound < free_apex
    assert plan.flight_time < high.plan(request).flight_time


def test_fixed_speed_refuses_a_return_over_the_apex_limit(incoming):
    request = _request(incoming['nospin'], (2.0, 0.0, 0.0))
    lob = PhysicsPlanner(PlannerConfig(speed_mode=SPEED_FIXED, max_apex_height=LOB_APEX))
    apex = lob.plan(request).apex_height
    limited = PhysicsPlanner(PlannerConfig(speed_mode=SPEED_FIXED,
                                           max_apex_height=apex - 0.01))
    with pytest.raises(NoSolution, match='within the return limits'):
        limited.plan(request)


def test_fixed_speed_plans_never_break_the_return_limits():
    planner = PhysicsPlanner(PlannerConfig(speed_mode=SPEED_FIXED))
    planned = _plans_within_the_limits(planner, 30, 2213, ['no return', 'cannot send'])
    assert planned >= 3           # some drives are within reach of the fixed speed


def test_the_apex_is_the_top_of_the_sampled_flight():
    p1, v1, w1 = (0.4, 0.0, 0.2), (4.0, 0.0, 2.0), (0.0, 0.0, 0.0)
    states = outgoing.fly(p1, v1, w1, 0.5, BALL)
    dense = max(outgoing.fly(p1, v1, w1, t, BALL)[-1][2] for t in np.linspace(0.01, 0.5, 500))
    assert abs(outgoing.apex_height(states, 0.5) - dense) < 2e-4
    assert outgoing.apex_height(states, 0.5) >= max(s[2] for s in states)


@pytest.mark.parametrize('kwargs,field', [(dict(max_apex_height=-0.1), 'max_apex_height'),
                                          (dict(min_net_clearance=math.nan),
                                           'min_net_clearance')])
def test_bad_return_limits_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        PlannerConfig(**kwargs)
