"""Seconds <-> builtin_interfaces/Time, the one conversion (no rclpy)."""

from builtin_interfaces.msg import Time

_NS = 1_000_000_000


def to_time(t: float) -> Time:
    """Seconds to builtin_interfaces/Time (rounded to the nanosecond)."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // _NS, nanosec=ns % _NS)


def to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time (or anything with sec and nanosec) as integer nanoseconds:
    exact, unlike seconds as a double (0.24 us at a wall-clock time)."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def time_from_ns(ns: int) -> Time:
    """Integer nanoseconds to builtin_interfaces/Time (exact)."""
    sec, nanosec = divmod(int(ns), _NS)
    return Time(sec=sec, nanosec=nanosec)


def from_time(stamp: Time) -> float:
    """builtin_interfaces/Time (or anything with sec and nanosec) to seconds."""
    return (stamp.sec * _NS + stamp.nanosec) * 1e-9
