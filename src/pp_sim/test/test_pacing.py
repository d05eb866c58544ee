"""World-time pacing: real time, held back by the slowest live camera."""

import pytest

from pp_sim.pacing import Pacer


def test_real_time_without_cameras():
    p = Pacer(rate=0.5, max_lag=0.1)
    assert p.now(2.0) == pytest.approx(1.0)
    assert p.held == 0


def test_waits_for_slowest_camera_then_runs_on_without_a_jump():
    p = Pacer(rate=1.0, max_lag=0.1)
    p.observe('a', 0.95, 1.0)
    p.observe('b', 0.50, 1.0)             # b lags half a second
    assert p.now(1.0) == pytest.approx(0.6)
    assert p.held == 1
    p.observe('b', 0.98, 1.1)             # b caught up
    t = p.now(1.1)                        # at most max_lag past the slowest, no jump
    assert t == pytest.approx(0.7)
    assert p.now(1.2) == pytest.approx(0.8)


def test_a_camera_gone_quiet_stops_holding_the_world():
    p = Pacer(rate=1.0, max_lag=0.1, stale=1.0)
    p.observe('a', 0.0, 0.0)
    assert p.now(0.5) == pytest.approx(0.1)
    assert p.now(2.0) == pytest.approx(0.1 + 1.5)   # 'a' silent for 2 s: ignored


def test_time_never_goes_back_and_rate_change_is_continuous():
    p = Pacer(rate=1.0)
    assert p.now(1.0) == pytest.approx(1.0)
    p.set_rate(2.0, 1.0)
    assert p.now(1.5) == pytest.approx(2.0)
    assert p.now(1.4) == pytest.approx(2.0)


def test_bad_settings_refused():
    with pytest.raises(ValueError, match='rate'):
        Pacer(rate=0.0)
    with pytest.raises(ValueError, match='max_lag'):
        Pacer(max_lag=-1.0)


def test_world_waits_at_hold_until_the_expected_cameras_publish():
    p = Pacer(rate=1.0, max_lag=0.1, expect=2, hold=0.1)
    assert p.now(5.0) == pytest.approx(0.1) and p.waiting
    p.observe('a', 0.1, 5.0)
    assert p.now(6.0) == pytest.approx(0.1)
    p.observe('b', 0.1, 6.0)
    assert not p.waiting
    assert p.now(6.05) == pytest.approx(0.15)      # runs on from the hold, no jump


def test_a_closed_gate_holds_the_world_until_it_opens():
    p = Pacer(rate=1.0, hold=0.2)
    p.gate = False
    assert p.now(3.0) == pytest.approx(0.2) and p.waiting
    assert p.now(4.0) == pytest.approx(0.2)
    p.gate = True
    assert not p.waiting
    assert p.now(4.1) == pytest.approx(0.3)        # runs on from the hold, no jump
