"""The sim node's settings as plain data: the world and the pacer they make, the checks."""

import dataclasses

import pytest

from pp_physics.randomize import RacketSpread
from pp_sim.launcher import LauncherConfig, PRESETS
from pp_sim.sim_settings import (CAMERA_HOLD_LEAD, CAMERA_STALE, checked_rate, RATE_RANGE,
                                 SimSettings)
from pp_sim.world import WorldConfig


def test_the_defaults_make_the_default_world_but_for_goal_ids():
    s = SimSettings()
    assert s.world_config() == dataclasses.replace(WorldConfig(), adopt_goal_ids=True)
    assert s.world_config().launcher == LauncherConfig()


def test_presets_take_their_default_weights():
    s = SimSettings(presets=('nospin', 'topspin'), bounces=2, randomize=False,
                    racket_restitution_spread=0.1, racket_slip_spread=0.2, n_balls=5)
    w = dict(zip(PRESETS, LauncherConfig().preset_weights))
    launcher = s.world_config().launcher
    assert launcher.presets == ('nospin', 'topspin')
    assert launcher.preset_weights == (w['nospin'], w['topspin'])
    assert (launcher.bounces, launcher.randomize) == (2, False)
    assert launcher.racket_spread == RacketSpread(restitution_rel=0.1, slip_rel=0.2)
    assert s.world_config().n_balls == 5


@pytest.mark.parametrize('presets', [('lob',), ()])
def test_unknown_or_no_presets_are_refused(presets):
    with pytest.raises(ValueError, match='presets: unknown'):
        SimSettings(presets=presets)


def test_the_pacer_holds_before_the_first_serve_until_the_cameras_are_up():
    pacer = SimSettings(rate=2.0, max_camera_lag=0.5, cameras=3, first_serve=1.0).pacer(10.0)
    assert (pacer.rate, pacer.max_lag, pacer.expect) == (2.0, 0.5, 3)
    assert pacer.stale == CAMERA_STALE and pacer.hold == pytest.approx(1.0 - CAMERA_HOLD_LEAD)
    assert pacer.now(20.0) == pytest.approx(1.0 - CAMERA_HOLD_LEAD)      # held
    assert SimSettings(first_serve=0.1).pacer(0.0).hold == 0.0


def test_rates_outside_the_range_are_refused():
    lo, hi = RATE_RANGE
    assert checked_rate(lo) == lo and checked_rate(2) == 2.0
    with pytest.raises(ValueError, match=r'rate must be in \[0.01, 10\]'):
        checked_rate(hi * 2)


def test_every_setting_names_its_parameter_with_a_description():
    for f in dataclasses.fields(SimSettings):
        assert f.metadata['doc'], f.name
        assert f.metadata['read_only'] == (f.name != 'rate'), f.name
