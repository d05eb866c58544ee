"""The demo's bookkeeping: what happened to each ball, from the messages the monitor saw.

No rclpy: the functions take message objects (or anything with the same fields) and
return plain dicts, so tests feed them hand-made messages.
"""

import math
from typing import Dict, List, Optional, Sequence

import numpy as np

from pp_common.stamps import from_time
from pp_msgs.msg import RefereeResult, StrikeGoal
from pp_common.message_types import constant_names

#: every RefereeResult OUTCOME_* code by its name in lower case (``unknown``, ``returned``, ...)
OUTCOME_NAMES = constant_names(RefereeResult, 'OUTCOME_')
#: the referee's verdicts, in the order of their codes (OUTCOME_UNKNOWN is none)
OUTCOMES = [OUTCOME_NAMES[k] for k in sorted(OUTCOME_NAMES)
            if k != RefereeResult.OUTCOME_UNKNOWN]
#: fused states and detections this long after the ball's last truth sample still count
TAIL = 0.05


def _xyz(p) -> np.ndarray:
    return np.array([p.x, p.y, p.z], dtype=float)


def truth_arrays(truth: Sequence) -> Optional[np.ndarray]:
    """(N, 4) t, x, y, z of a ball's truth messages, or None for fewer than 2."""
    if len(truth) < 2:
        return None
    return np.array([[from_time(m.header.stamp), m.position.x, m.position.y, m.position.z]
                     for m in truth])


def _last_incoming(truth, tr: np.ndarray) -> int:
    """Index of the last truth sample of the incoming flight: the incoming flight ends
    where the ball turns back toward +x (the hit), and the sample at the turn may already
    be outgoing (its velocity says so); after it the truth is the outgoing ball."""
    turn = int(np.argmin(tr[:, 1]))
    for _ in range(5):
        if turn > 0 and truth[turn].velocity_valid and truth[turn].velocity.x >= 0.0:
            turn -= 1
    return turn


def _incoming_at(truth, tr: np.ndarray, t: float) -> Optional[np.ndarray]:
    """The incoming ball's true position at ``t`` (before the robot's hit): the truth
    samples up to the hit interpolated, or, a little after the last incoming one (a ball
    hit right at its hit point turns back before a truth sample lies behind it), that
    sample moved on with its velocity (up to 10 ms); None otherwise."""
    turn = _last_incoming(truth, tr)
    ts, p = tr[: turn + 1, 0], tr[: turn + 1, 1:]
    if ts[0] <= t <= ts[-1]:
        return np.array([np.interp(t, ts, p[:, k]) for k in range(3)])
    if ts[-1] < t <= ts[-1] + 0.01:
        v = truth[turn].velocity
        return p[-1] + (t - ts[-1]) * np.array([v.x, v.y, v.z])
    return None


def ball_report(truth, fused, predictions) -> Dict[str, object]:
    """Vision and prediction figures of one ball against its truth samples."""
    out: Dict[str, object] = {'fused': len(fused), 'predictions': len(predictions)}
    tr = truth_arrays(truth)
    if tr is None:
        return out
    tt, tp = tr[:, 0], tr[:, 1:]
    inside = [m for m in fused if tt[0] <= from_time(m.header.stamp) <= tt[-1]]
    if inside:
        ft = np.array([from_time(m.header.stamp) for m in inside])
        fp = np.array([_xyz(m.position) for m in inside])
        ref = np.stack([np.interp(ft, tt, tp[:, k]) for k in range(3)], axis=1)
        out['fused_error_mm'] = float(np.median(np.linalg.norm(fp - ref, axis=1)) * 1e3)
    # the predicted hit after 10 and 30 states against the true ball at the predicted hit
    # time (pp eval-predict --hit-box's error; under the plane policy, the crossing's)
    for k in (10, 30):
        pk = [m for m in predictions if m.observations_used >= k and m.strike_valid]
        if pk:
            true = _incoming_at(truth, tr, from_time(pk[0].strike_time))
            if true is not None:
                out[f'strike_error_{k}_mm'] = float(
                    np.linalg.norm(_xyz(pk[0].strike_point) - true) * 1e3)
            out['predictor'] = pk[0].predictor
    return out


def goal_report(truth, goals, sent: Optional[Sequence[float]] = None,
                executed: Optional[int] = None) -> Dict[str, object]:
    """The executed strike goal of a ball against where the ball truly was at its hit time.

The executed goal is the one whose goal_id is `executed` (the referee names it); without
it (or when no OK goal has that id), the last OK goal sent by its deadline and its hit time
(the world's rule, pp_sim.world: an OK goal that comes later changes nothing), as far as
`sent` [s, world clock] tells; without `sent`, the last OK goal. The monitor's `sent` is
an estimate (the world receives a goal a little after it is sent), so near a deadline only
`executed` is sure.

    `strike_error_mm`: distance between the goal's hit point and the true ball position
    at the goal's hit time (the truth of the incoming flight, before the racket touches
    it), i.e. how far the racket was aimed from the ball.
    `apex_height_m`: the return's apex above the table as the ball flew it
    (:func:`return_apex`).
    `first_goal_lead_ms`: the executed goal's hit time minus when the first OK goal was
    sent: `sent` [s, the world clock] beside each goal where finite, else the goal's stamp
    (that of the prediction it was planned from, a little earlier).
    """
    ok = [g for g in goals if g.status == StrikeGoal.STATUS_OK]
    out: Dict[str, object] = {'goals': len(goals), 'ok_goals': len(ok)}
    if not ok:
        return out
    g = ok[-1]
    named = [goal for goal in ok if executed is not None and goal.goal_id == executed]
    if named:
        g = named[-1]
    elif sent is not None:
        in_time = [goal for goal, t in zip(goals, sent) if goal.status == StrikeGoal.STATUS_OK
                   and not t > min(from_time(goal.deadline), from_time(goal.hit_time))]
        g = in_time[-1] if in_time else g
    i = next(k for k, goal in enumerate(goals) if goal.status == StrikeGoal.STATUS_OK)
    t = (sent[i] if sent is not None and math.isfinite(sent[i])
         else from_time(goals[i].header.stamp))
    out['first_goal_lead_ms'] = (from_time(g.hit_time) - t) * 1e3
    tr = truth_arrays(truth)
    if tr is None:
        return out
    t_hit = from_time(g.hit_time)
    out['planner'] = g.planner
    out['hit_point'] = _xyz(g.hit_point).round(4).tolist()
    turn = _last_incoming(truth, tr)
    i = int(np.searchsorted(tr[: turn + 1, 0], t_hit, side='right')) - 1
    if 0 <= i <= turn and t_hit - tr[i, 0] <= 0.01:
        v = truth[i].velocity
        actual = tr[i, 1:] + (t_hit - tr[i, 0]) * np.array([v.x, v.y, v.z])
        out['actual_hit_point'] = actual.round(4).tolist()
        out['strike_error_mm'] = float(np.linalg.norm(_xyz(g.hit_point) - actual) * 1e3)
    apex = return_apex(truth, turn)
    if apex is not None:
        out['apex_height_m'] = apex
    return out


def return_apex(truth, turn: int) -> Optional[float]:
    """The return's apex [m], ball centre above the table surface, as it flew: the highest
    truth sample after the hit (index ``turn``, :func:`_last_incoming`) up to its first
    bounce (v_z turning from down to up); None without an outgoing flight."""
    top, falling = None, False
    for m in truth[turn + 1:]:
        if m.velocity_valid:
            if falling and m.velocity.z >= 0.0:
                break
            falling = m.velocity.z < 0.0
        top = m.position.z if top is None else max(top, m.position.z)
    return None if top is None else float(top)


def frames_seen(detections: Sequence, t0: float, t1: float) -> Dict[str, int]:
    """Frames with the ball found, per camera frame id, stamped within [t0, t1]."""
    out: Dict[str, int] = {}
    for m in detections:
        if m.found and t0 <= from_time(m.header.stamp) <= t1:
            out[m.header.frame_id] = out.get(m.header.frame_id, 0) + 1
    return out


def published_detections(detections: Sequence) -> Dict[str, int]:
    """Detections each camera published, from the span of its frame indices (one per
    frame, found or not), whether or not the monitor received them all."""
    lo: Dict[str, int] = {}
    hi: Dict[str, int] = {}
    for m in detections:
        k, i = m.header.frame_id, int(m.frame_index)
        lo[k] = min(lo.get(k, i), i)
        hi[k] = max(hi.get(k, i), i)
    return {k: hi[k] - lo[k] + 1 for k in lo}


def verdict_report(r) -> Dict[str, object]:
    """The referee's verdict of one ball as plain values (each point and the landing error
    only where its *_valid flag is set)."""
    out: Dict[str, object] = {'outcome': OUTCOME_NAMES.get(r.outcome, str(r.outcome)),
                              'detail': r.detail}
    if r.target_valid:          # the target of the goal executed on the ball
        out['target_point'] = [r.target_point.x, r.target_point.y]
    if r.landing_valid:
        out['landing_point'] = [r.landing_point.x, r.landing_point.y]
        if r.target_valid:
            out['landing_error_mm'] = float(r.landing_error * 1e3)
    return out


def racket_estimate(values: Dict[str, str]) -> Dict[str, float]:
    """The planner's identified racket from its DiagnosticStatus values (the numbers)."""
    keys = ('k_e', 'k_e_slope', 'k_v', 'k_w', 'k_e_sd', 'k_e_slope_sd', 'k_v_sd',
            'strikes_used', 'strikes_refused')
    out = {}
    for k in keys:
        try:
            out[k] = float(values[k])
        except (KeyError, ValueError):
            out[k] = math.nan
    out['enabled'] = values.get('enabled') == 'True'
    return out


def live_line(ball: int, b: Dict[str, object]) -> str:
    """One line per ball, printed as its verdict arrives."""
    parts = [f'ball {ball}: {b.get("outcome", "-")}']
    if 'hit_point' in b:
        hp = b['hit_point']
        act = b.get('actual_hit_point')
        parts.append(f'hit at ({hp[1]:+.3f}, {hp[2]:.3f}) m' + (
            f' vs ball at ({act[1]:+.3f}, {act[2]:.3f}) m [{b["strike_error_mm"]:.0f} mm]'
            if act is not None else ''))
    if 'landing_point' in b and 'target_point' in b:
        tp, lp = b['target_point'], b['landing_point']
        parts.append(f'target ({tp[0]:.2f}, {tp[1]:+.2f}) landed ({lp[0]:.2f}, {lp[1]:+.2f}) '
                     f'[{b["landing_error_mm"]:.0f} mm]')
    parts.append(f'{b.get("fused", 0)} states')
    est = b.get('racket_estimate')
    if est and est.get('enabled'):
        parts.append(f'racket k_e {est["k_e"]:.3f} k_v {est["k_v"]:.3f} slope '
                     f'{est["k_e_slope"]:+.4f} ({est["strikes_used"]:.0f} strikes)')
    detail = b.get('detail')
    if detail and b.get('outcome') != 'returned':
        parts.append(str(detail))
    return '  ' + '; '.join(parts)


def summary_tables(balls: Dict[int, Dict[str, object]], cameras: List[str]) -> str:
    """The per-ball table and the outcome counts, as markdown."""
    lines = ['| ball | served [m/s] | spin [rad/s] | frames with the ball (' +
             ' / '.join(c.replace('_optical', '') for c in cameras) +
             ') | fused states | 3D error [mm] | hit error 10 / 30 states [mm] | '
             'first goal lead [ms] | racket-ball [mm] | landing error [mm] | outcome |',
             '|---|---|---|---|---|---|---|---|---|---|---|']
    nan = math.nan
    for k, b in sorted(balls.items()):
        seen = b.get('frames_seen', {})
        lines.append(
            f'| {k} | {b.get("speed", nan):.1f} | {b.get("spin", nan):.0f} | '
            f'{" / ".join(str(seen.get(c, 0)) for c in cameras)} | {b.get("fused", 0)} | '
            f'{b.get("fused_error_mm", nan):.1f} | {b.get("strike_error_10_mm", nan):.0f} / '
            f'{b.get("strike_error_30_mm", nan):.0f} | '
            f'{b.get("first_goal_lead_ms", nan):.0f} | {b.get("strike_error_mm", nan):.0f} | '
            f'{b.get("landing_error_mm", nan):.0f} | {b.get("outcome", "-")} |')
    counts = outcome_counts(balls)
    lines += ['', '| outcome | balls |', '|---|---|']
    lines += [f'| {name} | {c} |' for name, c in counts.items()]
    return '\n'.join(lines)


def outcome_counts(balls: Dict[int, Dict[str, object]]) -> Dict[str, int]:
    """Balls per referee outcome."""
    return {name: sum(1 for b in balls.values() if b.get('outcome') == name)
            for name in OUTCOMES}
