"""Where to hit the ball: the robot's hit volume and the policies that choose a hit point
on the ball's flight through it after its bounce on the robot's half.

The hit volume (:class:`HitBox`) is the box of the ball centre the robot can reach at the
hit, in the ``table`` frame (REP 103: +x toward the opponent, +y to the robot's left, +z
up; z over the playing surface). Its defaults are the racket planner's workspace box
(pp_racket.workspace.Workspace takes it from here: x in [-0.2, 0.8] m, behind the robot's
end line to 0.8 m into its half, |y| <= 0.9 m, z in [0.0, 0.8] m) less
:data:`HIT_MARGIN` (0.02 m) on every side, since that box bounds the racket centre too,
one ball radius from the ball centre: x in [-0.18, 0.78] m, |y| <= 0.88 m, z in [0.02,
0.78] m.

A flight is given as samples: times (N,) [s], ball centres (N, 3) [m] and, where known,
velocities (N, 3) [m/s], with the time of the bounce on the robot's half. Only the part
after that bounce and before the ball comes down again (a second contact: z turns up
again after the apex) is played; the samples are joined by straight lines (a predictor's
rollout every 5 ms, a camera's track every 5.6 ms). Every policy (:data:`POLICIES`)
names a point of that part:

* ``plane``: the first crossing of x = ``plane_x`` moving toward -x (paper 000's
  protocol: a fixed strike plane; the box is not looked at, as before the hit volume);
* ``rising``: the first point rising through ``height`` [m, ball centre above the
  playing surface] (the earliest point high enough for the racket to clear the table);
  the apex if the ball peaks lower;
* ``apex``: the highest point (the ball at its slowest vertically, the timing least
  critical);
* ``falling``: the first point falling through ``height`` after the apex; the apex if
  the ball peaks lower.

For the three box policies the point must lie in the box: when the ball reaches it only
after leaving the box, the hit is the last point before it leaves (the exit); when it lies
before the ball enters the box, the first point inside it (the entry). A flight whose
played part never enters the box has no hit (:data:`NEVER_ENTERS`); one whose samples end
inside the box before the policy's point is reached, or before the ball has reached the
box or passed it, is :data:`UNDETERMINED` (a recording that stops too early, or a
prediction's horizon).
"""

import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np

Range = Tuple[float, float]

#: [m] the racket planner's workspace box (pp_racket.workspace.Workspace's defaults)
X_RANGE: Range = (-0.2, 0.8)
Y_RANGE: Range = (-0.9, 0.9)
Z_RANGE: Range = (0.0, 0.8)
#: [m] the racket centre lies one ball radius from the ball centre along the face normal,
#: and the workspace box bounds both: the hit volume is the box less this on every side
HIT_MARGIN = 0.02


def inset(r: Range, margin: float = HIT_MARGIN) -> Range:
    """The range ``r`` less ``margin`` at both ends."""
    return (round(r[0] + margin, 9), round(r[1] - margin, 9))


POLICY_PLANE, POLICY_RISING, POLICY_APEX, POLICY_FALLING = 'plane', 'rising', 'apex', 'falling'
POLICIES = (POLICY_PLANE, POLICY_RISING, POLICY_APEX, POLICY_FALLING)
#: the policy of the predictor and the planner unless configured (chosen on validation
#: data: docs/PREDICTORS_PHYSICS.md, "The hit volume")
DEFAULT_POLICY = POLICY_RISING
#: [m] the plane of ``plane`` (papers 000 and 004: x = 0.40 m)
DEFAULT_PLANE_X = 0.4
#: [m] the ball centre height of ``rising`` and ``falling`` above the playing surface
DEFAULT_HEIGHT = 0.2

HIT, NEVER_ENTERS, UNDETERMINED = 'hit', 'never_enters', 'undetermined'


def _range(name: str, value) -> Range:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name} must be two numbers (min, max) [m], got {value!r}') from exc
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f'{name} must be finite with min < max, got {value!r}')
    return lo, hi


@dataclass(frozen=True)
class HitBox:
    """The box of the ball centre at the hit [m], table frame."""

    x_range: Range = inset(X_RANGE)
    y_range: Range = inset(Y_RANGE)
    z_range: Range = inset(Z_RANGE)

    def __post_init__(self) -> None:
        for name in ('x_range', 'y_range', 'z_range'):
            object.__setattr__(self, name, _range(f'hit box {name}', getattr(self, name)))

    def contains(self, p) -> bool:
        """Whether the point ``p`` (3,) lies in the box (bounds included)."""
        return (self.x_range[0] <= p[0] <= self.x_range[1]
                and self.y_range[0] <= p[1] <= self.y_range[1]
                and self.z_range[0] <= p[2] <= self.z_range[1])

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: which of ``points`` (N, 3) lie in the box."""
        lo = np.array([self.x_range[0], self.y_range[0], self.z_range[0]])
        hi = np.array([self.x_range[1], self.y_range[1], self.z_range[1]])
        return np.all((points >= lo) & (points <= hi), axis=1)

    def as_list(self) -> list:
        """[x_min, x_max, y_min, y_max, z_min, z_max] (the message's ``hit_box``)."""
        return [*self.x_range, *self.y_range, *self.z_range]

    @classmethod
    def from_list(cls, values: Sequence[float]) -> 'HitBox':
        """The box of six numbers (x_min, x_max, y_min, y_max, z_min, z_max)."""
        v = list(values)
        if len(v) != 6:
            raise ValueError(f'a hit box is six numbers (x_min, x_max, y_min, y_max, z_min, '
                             f'z_max), got {len(v)}')
        return cls((v[0], v[1]), (v[2], v[3]), (v[4], v[5]))


@dataclass(frozen=True)
class HitPolicy:
    """Which point of the played flight to hit (see the module doc)."""

    name: str = DEFAULT_POLICY
    plane_x: float = DEFAULT_PLANE_X    #: [m] ``plane``
    height: float = DEFAULT_HEIGHT      #: [m] ``rising`` and ``falling``

    def __post_init__(self) -> None:
        check_policy(self.name)
        for name in ('plane_x', 'height'):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f'hit policy {name} must be a finite number [m], got {v!r}')
            object.__setattr__(self, name, float(v))


def check_policy(name: str) -> str:
    """``name`` if it is one of :data:`POLICIES`, else ValueError naming them."""
    if name not in POLICIES:
        raise ValueError(f'hit policy {name!r} is not one of {list(POLICIES)}')
    return name


@dataclass
class HitChoice:
    """The chosen hit: time [s], ball centre [m], velocity [m/s] (None when the flight has
    none) and where it came from: the policy's own point, or the box's entry or exit."""

    t: float
    point: np.ndarray
    velocity: Optional[np.ndarray]
    how: str = 'policy'                 #: 'policy', 'entry' or 'exit'


#: [s] a second contact comes at least this long after the bounce (a ball that leaves the
#: table at 0.25 m/s vertical is back in 50 ms): a dip of the samples sooner after it is
#: the bounce's own noise, or a mean of flights that bounce at different times
SECOND_CONTACT_AFTER = 0.05


def played_part(times: np.ndarray, points: np.ndarray, t_bounce: float) -> slice:
    """The samples after the bounce at ``t_bounce`` up to the last one before the ball
    comes down again (z turns up after falling: a second contact between two samples, at
    least :data:`SECOND_CONTACT_AFTER` after the bounce)."""
    start = int(np.searchsorted(times, t_bounce, side='right'))
    z = points[:, 2]
    stop = len(times)
    falling = False
    for i in range(start + 1, len(times)):
        if z[i] < z[i - 1]:
            falling = times[i] >= t_bounce + SECOND_CONTACT_AFTER
        elif falling and z[i] > z[i - 1]:
            stop = i            # sample i - 1 is the lowest: the next contact is near it
            break
    return slice(start, stop)


_Point = Tuple[float, np.ndarray, Optional[np.ndarray]]


def _at(times, points, velocities, i: int, a: float) -> _Point:
    """The flight a fraction ``a`` of the way from sample i to sample i + 1."""
    t = float(times[i] + a * (times[i + 1] - times[i]))
    p = points[i] + a * (points[i + 1] - points[i])
    v = None
    if velocities is not None:
        v = velocities[i] + a * (velocities[i + 1] - velocities[i])
    return t, p, v


def _sample(times, points, velocities, i: int) -> _Point:
    v = None if velocities is None else velocities[i].copy()
    return float(times[i]), points[i].copy(), v


def _crossing(times, points, velocities, axis: int, level: float, direction: int,
              i0: int, i1: int):
    """The first crossing of ``level`` on ``axis`` in samples i0..i1-1 (moving
    ``direction``: +1 up, -1 down), or None."""
    q = points[:, axis]
    for i in range(i0, i1 - 1):
        a, b = q[i], q[i + 1]
        if (direction > 0 and a < level <= b) or (direction < 0 and a > level >= b):
            return _at(times, points, velocities, i, (level - a) / (b - a))
    return None


def _apex(times, points, velocities, i0: int, i1: int):
    """The highest point of samples i0..i1-1, refined by the parabola through the highest
    sample and its two neighbours; None when the highest is the last sample (still
    rising when the samples end)."""
    z = points[i0:i1, 2]
    k = i0 + int(np.argmax(z))
    if k == i1 - 1:
        return None
    if k == i0:
        return _sample(times, points, velocities, k)
    t0, t1, t2 = times[k - 1], times[k], times[k + 1]
    z0, z1, z2 = points[k - 1, 2], points[k, 2], points[k + 1, 2]
    # vertex of the parabola through the three samples
    d = (t0 - t1) * (t0 - t2) * (t1 - t2)
    a = (t2 * (z1 - z0) + t1 * (z0 - z2) + t0 * (z2 - z1)) / d if d else 0.0
    b = (t2 * t2 * (z0 - z1) + t1 * t1 * (z2 - z0) + t0 * t0 * (z1 - z2)) / d if d else 0.0
    tv = -b / (2.0 * a) if a < 0.0 else t1
    tv = min(max(tv, t0), t2)
    j = k - 1 if tv < t1 else k
    frac = (tv - times[j]) / (times[j + 1] - times[j])
    return _at(times, points, velocities, j, frac)


def _policy_point(times, points, velocities, policy: HitPolicy, i0: int, i1: int):
    """The policy's point on samples i0..i1-1, or None when the samples end first."""
    if policy.name == POLICY_PLANE:
        return _crossing(times, points, velocities, 0, policy.plane_x, -1, i0, i1)
    apex = _apex(times, points, velocities, i0, i1)
    if policy.name == POLICY_APEX:
        return apex
    if policy.name == POLICY_RISING:
        hit = _crossing(times, points, velocities, 2, policy.height, +1, i0, i1)
        if hit is not None and (apex is None or hit[0] <= apex[0]):
            return hit
        return apex
    # falling: after the apex
    if apex is None:
        return None
    if apex[1][2] <= policy.height:
        return apex
    k = int(np.searchsorted(times, apex[0], side='right'))
    start = max(i0, k - 1)
    return _crossing(times, points, velocities, 2, policy.height, -1, start, i1)


def _boundary(times, points, velocities, box: HitBox, i: int, entering: bool):
    """The box boundary between sample i and i + 1 (one outside, one inside): bisection
    on the straight line joining them."""
    lo, hi = 0.0, 1.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        inside = box.contains(points[i] + mid * (points[i + 1] - points[i]))
        if inside == entering:
            hi = mid
        else:
            lo = mid
    return _at(times, points, velocities, i, hi if entering else lo)


def choose_hit(times, points, velocities, t_bounce: Optional[float], box: HitBox,
               policy: HitPolicy, t_min: Optional[float] = None
               ) -> Tuple[str, Optional[HitChoice]]:
    """(:data:`HIT`, the hit) of a sampled flight under ``policy``, else
    (:data:`NEVER_ENTERS` or :data:`UNDETERMINED`, None); see the module doc.

    ``times`` (N,) [s], ``points`` (N, 3) [m], ``velocities`` (N, 3) [m/s] or None;
    ``t_bounce``: the bounce on the robot's half (None: no bounce, never enters);
    ``t_min`` [s]: the earliest time the robot can hit (its lead time from now): the
    flight before it is not played, so that the policy's point, or the entry into the
    box, is the earliest reachable one."""
    if t_bounce is None or len(times) == 0:
        return NEVER_ENTERS, None
    times = np.asarray(times, dtype=float)
    points = np.asarray(points, dtype=float)
    if velocities is not None:
        velocities = np.asarray(velocities, dtype=float)
        if velocities.shape != points.shape:
            velocities = None
    part = played_part(times, points, float(t_bounce))
    i0, i1 = part.start, part.stop
    if t_min is not None:
        i0 = max(i0, int(np.searchsorted(times, t_min, side='left')))
    if i1 - i0 < 2:
        return UNDETERMINED, None
    if policy.name == POLICY_PLANE:
        hit = _policy_point(times, points, velocities, policy, i0, i1)
        if hit is None:
            # still short of the plane when the samples end, or past it without a crossing
            return (UNDETERMINED if points[i1 - 1, 0] > policy.plane_x and i1 == len(times)
                    else NEVER_ENTERS), None
        return HIT, _choice(hit, velocities is None, times, points, 'policy')
    inside = box.inside(points[i0:i1])
    if not inside.any():
        last, before = points[i1 - 1], points[i1 - 2]
        if (i1 == len(times) and box.x_range[1] < last[0] < before[0]
                and box.y_range[0] <= last[1] <= box.y_range[1] and last[2] >= box.z_range[0]):
            return UNDETERMINED, None     # the samples end on the way to the box: it may come
        return NEVER_ENTERS, None
    # the first run of samples inside the box, and the times it enters and leaves
    first = i0 + int(np.argmax(inside))
    last = first
    while last + 1 < i1 and inside[last + 1 - i0]:
        last += 1
    entry = (_sample(times, points, velocities, first) if first == i0
             else _boundary(times, points, velocities, box, first - 1, True))
    exit_ = (None if last == i1 - 1
             else _boundary(times, points, velocities, box, last, False))
    hit = _policy_point(times, points, velocities, policy, i0, i1)
    nov = velocities is None
    if hit is None:
        # the samples end before the policy's point: inside the box, undetermined; after
        # leaving it, the exit
        if exit_ is None:
            return UNDETERMINED, None
        return HIT, _choice(exit_, nov, times, points, 'exit')
    if hit[0] < entry[0]:
        return HIT, _choice(entry, nov, times, points, 'entry')
    if exit_ is None or hit[0] <= exit_[0]:
        # on the straight line between samples inside the (convex) box: inside it
        return HIT, _choice(hit, nov, times, points, 'policy')
    return HIT, _choice(exit_, nov, times, points, 'exit')


def _choice(hit, no_velocities: bool, times, points, how: str) -> HitChoice:
    t, p, v = hit
    if no_velocities:
        v = velocity_at(times, points, t)
    return HitChoice(float(t), np.asarray(p, dtype=float), v, how)


def velocity_at(times: np.ndarray, points: np.ndarray, t: float) -> Optional[np.ndarray]:
    """The velocity [m/s] of sampled points at ``t``: the slope of the segment holding
    it (None with fewer than two samples)."""
    if len(times) < 2:
        return None
    i = int(np.clip(np.searchsorted(times, t, side='right') - 1, 0, len(times) - 2))
    dt = times[i + 1] - times[i]
    return None if not dt > 0.0 else (points[i + 1] - points[i]) / dt


def position_at(times: np.ndarray, points: np.ndarray, t: float) -> Optional[np.ndarray]:
    """The sampled flight at ``t`` [s] (linear between samples), None outside them."""
    if len(times) == 0 or t < times[0] or t > times[-1]:
        return None
    return np.array([np.interp(t, times, points[:, k]) for k in range(3)])
