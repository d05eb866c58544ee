"""The hit volume and its policies on a sampled flight (pp_physics.hit)."""

import math

import numpy as np
import pytest

from pp_physics.hit import (choose_hit, HIT, HitBox, HitPolicy, NEVER_ENTERS, played_part,
                            POLICIES, position_at, UNDETERMINED, X_RANGE)

G = 9.81
DT = 0.005


def post_bounce(x0=1.0, vx=-4.0, vy=0.2, vz=3.0, t_end=0.6, second_bounce=False):
    """Samples of a ballistic flight leaving the table at (x0, 0, 0.02) at t = 0 (the
    bounce just before), and, with ``second_bounce``, coming down and up again."""
    t = np.arange(0.0, t_end, DT)
    p = np.column_stack([x0 + vx * t, vy * t, 0.02 + vz * t - 0.5 * G * t * t])
    v = np.column_stack([vx + 0 * t, vy + 0 * t, vz - G * t])
    if second_bounce:
        down = p[:, 2] < 0.02
        p[down, 2] = 0.04 - p[down, 2]          # mirrored: up again after the contact
    return t, p, v


def test_the_default_box_is_the_workspace_box_less_the_racket_offset():
    box = HitBox()
    assert box.x_range == pytest.approx((X_RANGE[0] + 0.02, X_RANGE[1] - 0.02))
    assert box.as_list() == [-0.18, 0.78, -0.88, 0.88, 0.02, 0.78]
    assert HitBox.from_list(box.as_list()) == box
    with pytest.raises(ValueError, match='six numbers'):
        HitBox.from_list([0, 1, 2])
    with pytest.raises(ValueError, match='min < max'):
        HitBox((0.5, 0.1))
    with pytest.raises(ValueError, match="hit policy 'lob' is not one of"):
        HitPolicy('lob')
    with pytest.raises(ValueError, match='height must be a finite number'):
        HitPolicy('rising', height=math.nan)


def test_each_policy_names_its_point_on_the_flight():
    t, p, v = post_bounce()
    box = HitBox()
    # rising through 0.2 m: z = 0.02 + 3 t - g t^2 / 2 = 0.2
    tr = (3.0 - math.sqrt(9.0 - 2 * G * 0.18)) / G
    status, hit = choose_hit(t, p, v, -1e-9, box, HitPolicy('rising', height=0.2))
    assert status == HIT and hit.how == 'policy'
    assert hit.t == pytest.approx(tr, abs=1e-4) and hit.point[2] == pytest.approx(0.2)
    assert hit.velocity[2] == pytest.approx(3.0 - G * tr, abs=1e-3)
    # the plane: x = 0.4 at t = 0.15 (the box is not looked at)
    status, hit = choose_hit(t, p, v, -1e-9, box, HitPolicy('plane', plane_x=0.4))
    assert status == HIT and hit.t == pytest.approx(0.15) and hit.point[0] == pytest.approx(0.4)
    # the apex at t = 3 / g, x = 1 - 4 * 0.306 = -0.22: beyond the box, so its exit
    status, hit = choose_hit(t, p, v, -1e-9, box, HitPolicy('apex'))
    assert status == HIT and hit.how == 'exit'
    assert hit.point[0] == pytest.approx(box.x_range[0], abs=1e-6)
    # a larger box holds the apex itself
    wide = HitBox((-2.0, 1.2))
    status, hit = choose_hit(t, p, v, -1e-9, wide, HitPolicy('apex'))
    assert status == HIT and hit.how == 'policy' and hit.t == pytest.approx(3.0 / G, abs=1e-4)
    # falling through 0.2 m after the apex, in the larger box
    status, hit = choose_hit(t, p, v, -1e-9, wide, HitPolicy('falling', height=0.2))
    tf = (3.0 + math.sqrt(9.0 - 2 * G * 0.18)) / G
    assert status == HIT and hit.t == pytest.approx(tf, abs=1e-4)
    # without velocities: the segment's slope
    status, hit = choose_hit(t, p, None, -1e-9, box, HitPolicy('rising', height=0.2))
    assert hit.velocity[0] == pytest.approx(-4.0) and hit.velocity[2] == pytest.approx(
        3.0 - G * tr, abs=0.05)


def test_a_point_before_the_box_is_its_entry_and_a_low_apex_stands_for_a_height():
    t, p, v = post_bounce(x0=1.3, vz=2.0)          # enters the box at x = 0.78
    status, hit = choose_hit(t, p, v, -1e-9, HitBox(), HitPolicy('rising', height=0.05))
    assert status == HIT and hit.how == 'entry' and hit.point[0] == pytest.approx(0.78)
    t, p, v = post_bounce(vz=1.0)                  # peaks at 0.071 m, under 0.2 m
    for name in ('rising', 'falling'):
        status, hit = choose_hit(t, p, v, -1e-9, HitBox(), HitPolicy(name, height=0.2))
        assert status == HIT and hit.velocity[2] == pytest.approx(0.0, abs=0.05), name


def test_a_flight_that_never_enters_and_one_that_ends_too_early():
    t, p, v = post_bounce(vy=6.0, x0=1.6)          # out of the box sideways before it
    assert choose_hit(t, p, v, -1e-9, HitBox(), HitPolicy('rising')) == (NEVER_ENTERS, None)
    assert choose_hit(t, p, v, None, HitBox(), HitPolicy('rising')) == (NEVER_ENTERS, None)
    t, p, v = post_bounce()
    short = 8                                      # still rising under 0.2 m at its end
    assert choose_hit(t[:short], p[:short], v[:short], -1e-9, HitBox(),
                      HitPolicy('rising')) == (UNDETERMINED, None)


def test_the_played_part_ends_at_a_second_contact():
    t, p, v = post_bounce(vz=1.5, t_end=0.6, second_bounce=True)
    part = played_part(t, p, -1e-9)
    assert 0 < part.stop < len(t)
    assert p[part.stop - 1, 2] == pytest.approx(p[:part.stop, 2][-1])
    assert np.all(np.diff(p[part.stop - 1:part.stop + 2, 2]) > 0.0)  # up again after it


def test_the_earliest_reachable_point_after_t_min():
    t, p, v = post_bounce()
    status, hit = choose_hit(t, p, v, -1e-9, HitBox(), HitPolicy('rising'), t_min=0.1)
    # the ball is above 0.2 m at 0.1 s and still rising: its highest point from then on
    # is where it leaves the box, or the apex
    assert status == HIT and hit.t >= 0.1
    for name in POLICIES:
        status, hit = choose_hit(t, p, v, -1e-9, HitBox(), HitPolicy(name), t_min=0.05)
        assert status != HIT or hit.t >= 0.05 - 1e-12, name


def test_position_at_interpolates_inside_the_samples_only():
    t, p, _ = post_bounce()
    assert np.allclose(position_at(t, p, 0.0025), 0.5 * (p[0] + p[1]))
    assert position_at(t, p, -0.01) is None and position_at(t, p, t[-1] + 0.01) is None


def test_a_dip_right_after_the_bounce_is_no_second_contact():
    t, p, v = post_bounce(vz=3.0)
    p = p.copy()
    p[2, 2] = p[1, 2] - 0.001                       # noise 10 ms after the bounce
    part = played_part(t, p, -1e-9)
    assert part.stop == len(t) or t[part.stop] >= 0.05
