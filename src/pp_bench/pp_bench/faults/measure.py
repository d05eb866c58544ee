"""What the fault cases (pp_bench.faults.cases) measure from the messages a probe
received, with their receive times (steady clock [s]): the 3D error of fused states, the
true ball in a camera's view, when a respawned detector counts as back to tracking, and
when a camera stream had a frame. Plain Python, no rclpy."""

from typing import Dict, List, Optional

from pp_common.stamps import from_time


def _truth_at(truth, stamps) -> List[Optional[object]]:
    """Per stamp [s], the true position (3,) of the nearest truth sample within 2 ms of
    it, else None."""
    import numpy as np
    if not truth:
        return [None] * len(stamps)
    t = np.array([from_time(m.header.stamp) for _, m in truth])
    order = np.argsort(t)
    t = t[order]
    p = np.array([[m.position.x, m.position.y, m.position.z] for _, m in truth])[order]
    out = []
    for s in stamps:
        i = int(np.clip(np.searchsorted(t, s), 1, max(len(t) - 1, 1)))
        j = i if i < len(t) and abs(t[i] - s) < abs(t[i - 1] - s) else i - 1
        out.append(p[j] if abs(t[j] - s) <= 0.002 else None)
    return out


def error_mm(states, truth) -> Optional[float]:
    """Mean 3D distance [mm] of fused states to the truth at their stamps (nearest
    truth sample within 2 ms)."""
    import numpy as np
    if not states or not truth:
        return None
    at = _truth_at(truth, [from_time(m.header.stamp) for _, m in states])
    errs = [np.linalg.norm(p - [m.position.x, m.position.y, m.position.z])
            for p, (_, m) in zip(at, states) if p is not None]
    return round(1000.0 * float(np.mean(errs)), 1) if errs else None


def ball_in_view(camera, truth, stamps) -> List[Optional[bool]]:
    """Per frame stamp, whether the true ball centre (nearest truth sample within 2 ms) is
    in the camera's image; None without a truth sample."""
    return [None if p is None else bool(camera.in_view(p[None])[0])
            for p in _truth_at(truth, stamps)]


def back_to_tracking(stream, camera, truth) -> Dict[str, Optional[float]]:
    """The respawned detector's frames [(receive time, detection)], in order: `first_in_view`,
    the receive time of its first frame with the ball in view (the truth), and `tracking`:
    its first frame if it found the ball in that first in-view frame (it was back as soon
    as it published: the ball was out of its view before), else its first found frame."""
    stamps = [from_time(m.header.stamp) for _, m in stream]
    view = ball_in_view(camera, truth, stamps)
    k = next((i for i, v in enumerate(view) if v), None)
    found = next((t for t, m in stream if m.found), None)
    if k is None:
        return {'first_in_view': None, 'tracking': found}
    first_in_view = stream[k][0]
    return {'first_in_view': first_in_view,
            'tracking': stream[0][0] if stream[k][1].found else found}


def stream_time(stamp: float, stream: List[tuple]) -> Optional[float]:
    """When a camera stream [(receive time, stamp), ...] had, or would have had, the
    frame `stamp`: the receive time of that frame, else extrapolated back at the pace
    (world time per second) of the stream's first 100 frames."""
    if not stream or stamp == float('inf'):
        return None
    for t, s in stream:
        if s == stamp:
            return t
    (t0, s0), (t1, s1) = stream[0], stream[:100][-1]
    if t1 <= t0 or s1 <= s0:
        return t0
    return t0 - (s0 - stamp) * (t1 - t0) / (s1 - s0)
