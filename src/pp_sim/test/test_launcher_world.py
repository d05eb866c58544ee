"""Launcher, data set, referee and world cores (no ROS graph)."""

import dataclasses
import json

import numpy as np
import pytest

from pp_physics.geometry import NET_X, TABLE_LENGTH
from pp_physics.params import RacketParams
from pp_common.trajectory_io import read_trajectories
from pp_sim.calibration import serve_statistics
from pp_sim.dataset import GeneratorConfig, generate
from pp_sim.flight_samples import load_meta, truth_path
from pp_sim.launcher import ballistic_velocity, Launcher, LauncherConfig, spin_vector
from pp_sim.referee import (judge_strike, OUTCOME_MISSED, OUTCOME_NO_GOAL, OUTCOME_RETURNED,
                            StrikeCommand, search_return_stroke)
from pp_sim.world import World, WorldConfig


def test_ballistic_velocity_reaches_target_without_drag():
    p0, target = np.array([3.0, 0.2, 0.3]), np.array([0.6, -0.3, 0.02])
    v0 = ballistic_velocity(p0, target, 8.0)
    assert np.isclose(np.linalg.norm(v0), 8.0)
    t = np.linalg.norm(target[:2] - p0[:2]) / np.hypot(v0[0], v0[1])
    p = p0 + v0 * t + 0.5 * np.array([0, 0, -9.81]) * t * t
    assert np.allclose(p, target, atol=1e-9)
    assert ballistic_velocity(p0, np.array([-20.0, 0, 0]), 3.0) is None


@pytest.mark.parametrize('preset,sign', [('topspin', -1), ('backspin', 1)])
def test_spin_presets_have_the_documented_axis(preset, sign):
    w = spin_vector(preset, np.array([-7.0, 0.0, 1.0]), 200.0, np.random.default_rng(0))
    # moving toward -x, topspin is along -y (Magnus force down), backspin along +y
    assert np.allclose(w, [0.0, sign * 200.0, 0.0])
    side = spin_vector('sidespin', np.array([-7.0, 0.0, 1.0]), 200.0, np.random.default_rng(0))
    assert np.allclose(np.abs(side), [0, 0, 200.0])


@pytest.mark.parametrize('bounces', [1, 2])
def test_serves_bounce_on_the_robot_half_as_configured(bounces):
    launcher = Launcher(LauncherConfig(bounces=bounces), seed=3)
    for _ in range(6):
        s = launcher.serve()
        robot = [e for e in s.trajectory.bounces if 0 <= e.position[0] < NET_X]
        assert len(robot) == bounces
        # a two-bounce ball is a short serve: its first bounce is on the server's half
        assert (s.trajectory.bounces[0].position[0] < NET_X) == (bounces == 1)
        assert not s.trajectory.events_of('net')
        assert s.p0[0] > TABLE_LENGTH and s.v0[0] < 0


def test_serve_distributions_match_the_calibration():
    stats = serve_statistics(120, seed=11)
    speed = np.array(stats['incoming speed before the bounce [m/s]'])
    assert 6.0 <= np.median(speed) <= 8.0                      # real play: 6-8
    assert 4.0 <= np.percentile(speed, 10) <= 6.0              # real play: 5
    assert 8.5 <= np.percentile(speed, 90) <= 12.0             # real play: 11
    spin = np.array(stats['spin rate [rad/s]'])
    assert 150 <= np.median(spin) <= 250 and np.max(spin) <= 450 + 1e-6
    assert 0.92 <= np.median(stats['vertical restitution at the bounce']) <= 0.945
    launcher = Launcher(seed=12)
    serves = launcher.serves(40)
    assert {s.preset for s in serves} == {'topspin', 'backspin', 'nospin', 'sidespin'}
    # per-ball coefficients differ from ball to ball
    assert len({s.ball.drag_coefficient for s in serves}) == len(serves)
    assert len({s.table.restitution for s in serves}) == len(serves)
    assert len({s.racket.k_e for s in serves}) == len(serves)
    assert len({s.racket.k_v for s in serves}) == len(serves)


def test_generate_is_deterministic_and_documented(tmp_path):
    cfg = GeneratorConfig(n=4, seed=5)
    a, b = tmp_path / 'a.csv', tmp_path / 'b.csv'
    generate(cfg, a)
    generate(cfg, b)
    assert a.read_bytes() == b.read_bytes()
    trajs = read_trajectories(a)
    assert [t.traj_id for t in trajs] == [0, 1, 2, 3]
    meta = load_meta(a)
    truth = np.load(truth_path(a))
    for tr, m in zip(trajs, meta['trajectories']):
        dt = np.diff(tr.t)
        assert np.allclose(dt, 1 / 169.0, atol=1e-6)       # one row per camera frame
        assert tr.p[:, 0].min() >= -0.2 - 0.01
        assert m['bounces'][0]['side'] == 'robot'
        sel = truth['traj_id'] == tr.traj_id
        # observations are the truth plus millimetre noise
        true_p = np.stack([np.interp(tr.t, truth['t'][sel], truth['p'][sel][:, k])
                           for k in range(3)], axis=1)
        err = np.linalg.norm(tr.p - true_p, axis=1)
        assert 0.001 < np.sqrt(np.mean(err ** 2)) < 0.006
        # the strike crossing in the meta lies on the plane, after the bounce
        if m['strike'] is None:     # bounced behind the plane, or never reached it
            assert m['bounces'][0]['point'][0] < 0.4 or not np.any(
                (true_p[:, 0] < 0.4) & (tr.t > m['bounces'][0]['t']))
            continue
        assert abs(m['strike']['point'][0] - 0.4) < 1e-6
        assert m['strike']['t'] > m['bounces'][0]['t']
    json.dumps(meta)


def test_referee_hit_miss_and_return():
    s = Launcher(LauncherConfig(presets=('nospin',), preset_weights=(1.0,)), seed=2).serve()
    tr = s.trajectory
    good = search_return_stroke(tr, s.ball, s.table)
    assert good is not None
    verdict, ret = judge_strike(tr, good, s.ball, s.table, RacketParams())
    assert verdict.hit and verdict.hit_distance < 1e-9
    assert ret is not None and ret.t[0] == good.t and ret.p[-1][0] > NET_X
    assert verdict.outcome == OUTCOME_RETURNED, verdict.detail
    assert verdict.landed_on_opponent_half and verdict.cleared_net
    assert NET_X < verdict.landing_point[0] < TABLE_LENGTH
    assert verdict.landing_error == pytest.approx(
        np.linalg.norm(verdict.landing_point[:2] - [2.1, 0.0]))
    far = dataclasses.replace(good, hit_point=tuple(np.add(good.hit_point, [0, 0.2, 0])))
    verdict, ret = judge_strike(tr, far, s.ball, s.table, RacketParams())
    assert verdict.outcome == OUTCOME_MISSED and not verdict.hit and ret is None
    assert abs(verdict.hit_distance - 0.2) < 1e-9


def test_world_serves_judges_and_applies_strikes():
    nospin = LauncherConfig(presets=('nospin',), preset_weights=(1.0,))
    cfg = WorldConfig(n_balls=2, launcher=nospin)
    world = World(cfg, seed=4)
    ids_seen = set()
    commanded = False
    t = 0.0
    while not world.done and t < 20.0:
        t += 0.01
        samples, _ = world.advance(t)
        ids_seen |= {s.traj_id for s in samples}
        b = world.ball
        if b is not None and b.traj_id == 1 and not commanded and b.flight.bounces:
            cmd = search_return_stroke(b.flight, b.serve.ball, b.serve.table, b.serve.racket,
                                       t_after=world.t)
            assert cmd is not None
            commanded = world.command(1, cmd)
    assert world.done and ids_seen == {0, 1} and commanded
    v0, v1 = world.verdicts
    assert v0.traj_id == 0 and v0.outcome == OUTCOME_NO_GOAL
    assert v1.traj_id == 1 and v1.hit and v1.outcome == OUTCOME_RETURNED, v1.detail


def test_world_truth_is_on_a_fixed_grid_and_time_cannot_go_back():
    world = World(WorldConfig(n_balls=1), seed=0)
    samples, _ = world.advance(1.0)
    t = np.array([s.t for s in samples])
    assert len(t) > 100 and np.allclose(np.diff(t), 0.001)
    with pytest.raises(ValueError, match='cannot go back'):
        world.advance(0.5)
    assert not world.command(0, StrikeCommand(0.2, (0, 0, 0), (1, 0, 0), (0, 0, 0)))
