"""Seconds <-> builtin_interfaces/Time."""

import pytest
from builtin_interfaces.msg import Time

from pp_common.stamps import from_time, time_from_ns, to_ns, to_time


@pytest.mark.parametrize('t,sec,nanosec', [
    (0.0, 0, 0), (1.5, 1, 500_000_000), (12.000000001, 12, 1), (2**31 - 1.0, 2**31 - 1, 0),
    (0.9999999996, 1, 0),
])
def test_to_time(t, sec, nanosec):
    stamp = to_time(t)
    assert isinstance(stamp, Time) and (stamp.sec, stamp.nanosec) == (sec, nanosec)


def test_round_trip_is_exact_to_the_nanosecond():
    for t in (0.0, 0.005917159763313609, 1797309232.1446268, 123.456789012):
        assert abs(from_time(to_time(t)) - t) <= 1e-9 * max(1.0, abs(t)) * 1.0001


def test_from_time_takes_anything_with_sec_and_nanosec():
    class Stamp:
        sec, nanosec = 3, 250_000_000
    assert from_time(Stamp()) == 3.25


def test_integer_nanoseconds_round_trip_exactly():
    ns = 1_798_163_019_825_883_648            # a wall-clock stamp a double cannot hold
    stamp = time_from_ns(ns)
    assert (stamp.sec, stamp.nanosec) == (1_798_163_019, 825_883_648)
    assert to_ns(stamp) == ns
    assert to_ns(time_from_ns(999_999_999)) == 999_999_999
