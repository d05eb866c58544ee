"""The `pp bag` tools on recorded sessions: info, export, compare (no node, no rclpy.init).

* :func:`info`: topics, types, counts, time span and rates of a bag;
* :func:`export`: the ball states (`ball/state`) as the project's trajectory CSV
  (`pp_common.trajectory_io`, so `pp eval-predict FILE` scores a recorded session) and the
  predictions (`ball/prediction`) as a second CSV beside it;
* :func:`compare`: two runs over the same session (e.g. two predictors on a replayed bag):
  per ball, the strike-point difference of the predictions after k observations and of the
  last one, and of the strike goals' hit points; mean / p95 / max over the balls;
* :func:`play_plan`: what `pp bag play` would publish (`--dry-run`): the topics with their
  message counts, and the ones left out with why (pp_bag.replay.play_selection).

Messages are decoded with rclpy's serializer into the real message classes; a topic
recorded with another definition of its type (a bag of another pp_msgs contract version)
is refused with a BagError naming it (pp_bag.replay.Bag.check_types), and `info` marks it.
"""

import csv
import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from pp_bag.replay import (BagError, CLOCK_TOPIC, open_bag, play_selection, PlayConfig,
                           resolve_topic, start_time)
from pp_common.stamps import from_time
from pp_msgs.msg import StrikeGoal

STATE_TOPIC = 'ball/state'
PREDICTION_TOPIC = 'ball/prediction'
GOAL_TOPIC = 'strike_goal'
KS = (10, 30)

PREDICTION_COLUMNS = ('traj_id', 'stamp', 'predictor', 'observations_used', 'strike_valid',
                      'strike_t', 'strike_x', 'strike_y', 'strike_z', 'bounce_valid',
                      'bounce_t', 'bounce_x', 'bounce_y', 'processing_time_ms',
                      'strike_spin_valid', 'strike_spin_x', 'strike_spin_y', 'strike_spin_z')


def read_messages(bag, topic: str) -> List[Tuple[int, object]]:
    """(recorded time [ns], message) of `topic` in an open bag, decoded; [] if absent."""
    from rclpy.serialization import deserialize_message
    from pp_common.message_types import import_message

    name = resolve_topic(topic, bag.topics)
    if name is None:
        return []
    bag.check_types([name])
    cls = import_message(bag.topics[name].msgtype)
    return [(t, deserialize_message(raw, cls)) for _, t, raw in bag.messages([name])]


# ============================================================================ info
def info(path) -> Dict[str, object]:
    """Topics (type, count, first/last time, rate, QoS), time span and size of a bag.

    A bag without metadata.yaml is re-indexed first (``recovered`` then holds the counts).
    """
    with open_bag(path) as bag:
        first: Dict[str, int] = {}
        last: Dict[str, int] = {}
        counts: Dict[str, int] = {}
        for topic, t, _ in bag.messages(list(bag.topics)):
            first.setdefault(topic, t)
            last[topic] = t
            counts[topic] = counts.get(topic, 0) + 1
        topics = {}
        for name, tp in sorted(bag.topics.items()):
            n = counts.get(name, 0)
            span = (last[name] - first[name]) * 1e-9 if n else 0.0
            topics[name] = {
                'type': tp.msgtype, 'count': n,
                'first_s': first[name] * 1e-9 if n else None,
                'last_s': last[name] * 1e-9 if n else None,
                'rate_hz': (n - 1) / span if n > 1 and span > 0 else None,
                'qos': {'reliable': tp.qos.reliable, 'transient_local': tp.qos.transient_local,
                        'depth': tp.qos.depth},
                'type_problem': bag.type_problem(name)}
        size = sum(f.stat().st_size for f in bag.path.iterdir() if f.is_file())
        return {'path': str(bag.path), 'start_s': bag.start_ns * 1e-9,
                'end_s': bag.end_ns * 1e-9, 'duration_s': bag.duration,
                'messages': sum(counts.values()), 'size_bytes': size,
                'recovered': bag.recovered, 'topics': topics}


def format_info(res: Dict[str, object]) -> str:
    """Markdown tables of an :func:`info` result."""
    lines = [f'bag {res["path"]}: {res["messages"]} messages over {res["duration_s"]:.3f} s, '
             f'{res["size_bytes"] / 1e6:.2f} MB'
             + (' (re-indexed: it had no metadata.yaml)' if res.get('recovered') else ''), '',
             '| topic | type | count | rate [Hz] | QoS |', '|---|---|---|---|---|']
    for name, t in res['topics'].items():
        q = t['qos']
        qos = (('reliable' if q['reliable'] else 'best effort')
               + (', transient local' if q['transient_local'] else '') + f', depth {q["depth"]}')
        rate = '-' if t['rate_hz'] is None else f'{t["rate_hz"]:.1f}'
        lines.append(f'| {name} | {t["type"]} | {t["count"]} | {rate} | {qos} |')
    problems = [t['type_problem'] for t in res['topics'].values() if t.get('type_problem')]
    return '\n'.join(lines + ([''] + problems if problems else []))


# ============================================================================ play plan
def play_plan(path, config: PlayConfig) -> Dict[str, object]:
    """What a play of the bag `path` with `config` would publish, publishing nothing:
    ``played`` {topic: {type, count}} (the messages from ``config.start_offset`` on, one
    pass), ``left_out`` {topic: {type, count, why}}, and ``clock``: whether /clock would be
    generated at ``config.clock_rate`` (a bag that holds /clock replays its own). BagError
    as the play itself would refuse (pp_bag.replay.play_selection, the start offset, a
    type of another definition)."""
    with open_bag(path) as bag:
        played, left_out = play_selection(bag, config)
        t_start = start_time(bag, config)
        bag.check_types(played)
        if config.start_offset > 0.0:
            counts = dict.fromkeys(played, 0)
            for topic, _, _ in bag.messages(played, t_start):
                counts[topic] += 1
        else:
            counts = {n: bag.topics[n].count for n in played}
        own_clock = resolve_topic(CLOCK_TOPIC, played) is not None
        return {'path': str(bag.path), 'duration_s': bag.duration,
                'start_offset_s': config.start_offset, 'rate': config.rate,
                'include_commands': config.include_commands,
                'played': {n: {'type': bag.topics[n].msgtype, 'count': counts[n]}
                           for n in played},
                'left_out': {n: {'type': bag.topics[n].msgtype,
                                 'count': bag.topics[n].count, 'why': why}
                             for n, why in left_out.items()},
                'clock': bool(config.clock_rate > 0.0 and not own_clock)}


def format_play_plan(res: Dict[str, object]) -> str:
    """Markdown tables of a :func:`play_plan` result."""
    played = res['played']
    n = sum(t['count'] for t in played.values())
    head = (f'dry run: bag {res["path"]} ({res["duration_s"]:.3f} s) would publish {n} '
            f'messages on {len(played)} topics at rate {res["rate"]:g}'
            + (f' from {res["start_offset_s"]:g} s' if res['start_offset_s'] else '')
            + ('; /clock generated from the bag time' if res['clock'] else '')
            + '; nothing published')
    lines = [head, '', '| topic | type | messages |', '|---|---|---|']
    lines += [f'| {name} | {t["type"]} | {t["count"]} |' for name, t in played.items()]
    if res['left_out']:
        lines += ['', 'left out:', '', '| topic | type | messages | why |',
                  '|---|---|---|---|']
        lines += [f'| {name} | {t["type"]} | {t["count"]} | {t["why"]} |'
                  for name, t in res['left_out'].items()]
    return '\n'.join(lines)


# ============================================================================ export
def predictions_path(out_csv) -> Path:
    """Where :func:`export` writes the predictions beside the trajectory CSV."""
    out = Path(out_csv)
    return out.with_name(out.stem + '_predictions.csv')


def _states_by_ball(msgs) -> Dict[int, Tuple[np.ndarray, np.ndarray]]:
    """trajectory id -> (stamps (N,) [s], positions (N, 3) [m]), sorted, duplicates dropped."""
    rows: Dict[int, Dict[float, Tuple[float, float, float]]] = {}
    for _, m in msgs:
        p = m.position
        rows.setdefault(int(m.trajectory_id), {})[from_time(m.header.stamp)] = (p.x, p.y, p.z)
    out = {}
    for tid, by_t in rows.items():
        ts = sorted(by_t)
        out[tid] = (np.array(ts), np.array([by_t[t] for t in ts], dtype=float))
    return out


def export(path, out_csv, state_topic: str = STATE_TOPIC,
           prediction_topic: str = PREDICTION_TOPIC) -> Dict[str, object]:
    """Write the ball states of a bag as a trajectory CSV and its predictions beside it.

    The trajectory CSV (`traj_id,t,x,y,z`, t = the states' header stamps [s]) is what
    `pp eval-predict` reads; the predictions go to :func:`predictions_path` (one row per
    prediction: the columns ``PREDICTION_COLUMNS``, times [s], points [m]). BagError when
    the bag has no `state_topic`.
    """
    from pp_common.trajectory_io import ObservedTrajectory, write_trajectories

    with open_bag(path) as bag:
        if resolve_topic(state_topic, bag.topics) is None:
            raise BagError(f'bag {bag.path} has no topic {state_topic!r} (topics: '
                           f'{", ".join(sorted(bag.topics))})')
        states = read_messages(bag, state_topic)
        preds = read_messages(bag, prediction_topic)
    balls = _states_by_ball(states)
    out_csv = Path(out_csv)
    write_trajectories(out_csv, [ObservedTrajectory(tid, t, p)
                                 for tid, (t, p) in sorted(balls.items())], precision=6)
    pred_csv = predictions_path(out_csv)
    with open(pred_csv, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(PREDICTION_COLUMNS)
        for _, m in preds:
            s, b, w_s = m.strike_point, m.bounce_point, m.strike_spin
            w.writerow([m.trajectory_id, f'{from_time(m.header.stamp):.7f}', m.predictor,
                        m.observations_used, int(m.strike_valid),
                        f'{from_time(m.strike_time):.7f}', f'{s.x:.6f}', f'{s.y:.6f}',
                        f'{s.z:.6f}', int(m.bounce_valid), f'{from_time(m.bounce_time):.7f}',
                        f'{b.x:.6f}', f'{b.y:.6f}', f'{m.processing_time * 1e3:.4f}',
                        int(m.strike_spin_valid), f'{w_s.x:.3f}', f'{w_s.y:.3f}',
                        f'{w_s.z:.3f}'])
    return {'bag': str(path), 'csv': str(out_csv), 'predictions_csv': str(pred_csv),
            'states': sum(len(t) for t, _ in balls.values()), 'trajectories': len(balls),
            'predictions': len(preds),
            'per_ball': {tid: len(t) for tid, (t, _) in sorted(balls.items())}}


# ============================================================================ compare
def _run(path) -> Dict[str, object]:
    """What compare needs of one bag: per ball its time span, predictions and goals."""
    with open_bag(path) as bag:
        states = read_messages(bag, STATE_TOPIC)
        preds = read_messages(bag, PREDICTION_TOPIC)
        has_goals = resolve_topic(GOAL_TOPIC, bag.topics) is not None
        goals = read_messages(bag, GOAL_TOPIC) if has_goals else []
    spans: Dict[int, List[float]] = {}
    for _, m in states + preds:
        t = from_time(m.header.stamp)
        s = spans.setdefault(int(m.trajectory_id), [t, t])
        s[0], s[1] = min(s[0], t), max(s[1], t)
    by_ball: Dict[int, list] = {}
    for _, m in preds:
        by_ball.setdefault(int(m.trajectory_id), []).append(m)
    goals_by_ball: Dict[int, list] = {}
    for _, m in goals:
        goals_by_ball.setdefault(int(m.trajectory_id), []).append(m)
    return {'spans': spans, 'predictions': by_ball, 'goals': goals_by_ball,
            'has_goals': has_goals, 'predictor': sorted({m.predictor for _, m in preds})}


def match_balls(spans_a: Dict[int, Sequence[float]], spans_b: Dict[int, Sequence[float]]
                ) -> List[Tuple[int, int, str]]:
    """(id in A, id in B, 'id' or 'time') pairs: the same trajectory id when the two
    balls' time spans overlap, else the unmatched ball of B that overlaps most in time."""
    def overlap(a, b):
        return min(a[1], b[1]) - max(a[0], b[0])

    pairs = []
    used = set()
    for ia, sa in sorted(spans_a.items()):
        if ia in spans_b and ia not in used and overlap(sa, spans_b[ia]) >= 0:
            pairs.append((ia, ia, 'id'))
            used.add(ia)
    matched_a = {p[0] for p in pairs}
    for ia, sa in sorted(spans_a.items()):
        if ia in matched_a:
            continue
        cands = [(overlap(sa, sb), ib) for ib, sb in spans_b.items()
                 if ib not in used and overlap(sa, sb) >= 0]
        if cands:
            _, ib = max(cands)
            pairs.append((ia, ib, 'time'))
            used.add(ib)
    return sorted(pairs)


def _point(p) -> np.ndarray:
    return np.array([p.x, p.y, p.z], dtype=float)


def _after(preds, k: Optional[int]):
    """The first strike-valid prediction with at least k observations (the last if None)."""
    valid = [m for m in preds if m.strike_valid]
    if k is None:
        return valid[-1] if valid else None
    return next((m for m in valid if m.observations_used >= k), None)


def _last_ok_goal(goals):
    ok = [g for g in goals if g.status == StrikeGoal.STATUS_OK]
    return ok[-1] if ok else None


def compare(bag_a, bag_b, ks: Sequence[int] = KS) -> Dict[str, object]:
    """Per-ball strike-point differences [mm] between two runs over the same session.

    For each matched ball: the predictions after k observations (``k{K}_mm``) and the last
    one (``last_mm``): the distance between the two strike points, and the strike-time
    difference [ms]; the strike goals' hit points (``goal_mm``) when both bags hold
    `strike_goal`. ``summary`` has n, mean, p95 and max of each over the balls.
    """
    a, b = _run(bag_a), _run(bag_b)
    keys = [(f'k{k}', k) for k in ks] + [('last', None)]
    per_ball = []
    for ia, ib, how in match_balls(a['spans'], b['spans']):
        pa, pb = a['predictions'].get(ia, []), b['predictions'].get(ib, [])
        row: Dict[str, object] = {'ball_a': ia, 'ball_b': ib, 'matched_by': how,
                                  'predictions_a': len(pa), 'predictions_b': len(pb)}
        for key, k in keys:
            ma, mb = _after(pa, k), _after(pb, k)
            if ma is None or mb is None:
                continue
            row[f'{key}_mm'] = float(np.linalg.norm(_point(ma.strike_point)
                                                    - _point(mb.strike_point)) * 1e3)
            row[f'{key}_dt_ms'] = (from_time(ma.strike_time) - from_time(mb.strike_time)) * 1e3
        if a['has_goals'] and b['has_goals']:
            ga = _last_ok_goal(a['goals'].get(ia, []))
            gb = _last_ok_goal(b['goals'].get(ib, []))
            if ga is not None and gb is not None:
                row['goal_mm'] = float(np.linalg.norm(_point(ga.hit_point)
                                                      - _point(gb.hit_point)) * 1e3)
        per_ball.append(row)
    summary = {}
    cols = [f'{key}_mm' for key, _ in keys] + (['goal_mm'] if a['has_goals'] and b['has_goals']
                                               else [])
    for col in cols:
        v = np.array([r[col] for r in per_ball if col in r])
        summary[col] = ({'n': int(len(v)), 'mean': float(v.mean()),
                         'p95': float(np.percentile(v, 95)), 'max': float(v.max())}
                        if len(v) else {'n': 0, 'mean': None, 'p95': None, 'max': None})
    matched_a = {r['ball_a'] for r in per_ball}
    matched_b = {r['ball_b'] for r in per_ball}
    return {'bag_a': str(bag_a), 'bag_b': str(bag_b),
            'predictor_a': a['predictor'], 'predictor_b': b['predictor'],
            'per_ball': per_ball, 'summary': summary,
            'only_in_a': sorted(set(a['spans']) - matched_a),
            'only_in_b': sorted(set(b['spans']) - matched_b)}


def _fmt(v, spec='.1f') -> str:
    return '-' if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def format_compare(res: Dict[str, object]) -> str:
    """Markdown tables of a :func:`compare` result."""
    cols = list(res['summary'])
    heads = {'last_mm': 'last [mm]', 'goal_mm': 'goal hit point [mm]'}
    title = [f'A = {res["bag_a"]} ({", ".join(res["predictor_a"]) or "no predictions"}), '
             f'B = {res["bag_b"]} ({", ".join(res["predictor_b"]) or "no predictions"}): '
             'strike-point distance A to B', '']
    lines = title + ['| ball A | ball B | matched by | predictions A | predictions B | '
                     + ' | '.join(heads.get(c, c.replace('k', 'after ', 1)
                                            .replace('_mm', ' obs. [mm]')) for c in cols)
                     + ' |', '|---' * (5 + len(cols)) + '|']
    for r in res['per_ball']:
        lines.append(f'| {r["ball_a"]} | {r["ball_b"]} | {r["matched_by"]} | '
                     f'{r["predictions_a"]} | {r["predictions_b"]} | '
                     + ' | '.join(_fmt(r.get(c), '.3f') for c in cols) + ' |')
    lines += ['', '| difference | balls | mean [mm] | p95 [mm] | max [mm] |',
              '|---|---|---|---|---|']
    for c, s in res['summary'].items():
        lines.append(f'| {c[:-3]} | {s["n"]} | {_fmt(s["mean"], ".3f")} | '
                     f'{_fmt(s["p95"], ".3f")} | {_fmt(s["max"], ".3f")} |')
    for side in ('a', 'b'):
        if res[f'only_in_{side}']:
            lines.append(f'\nballs only in {side.upper()}: {res[f"only_in_{side}"]}')
    return '\n'.join(lines)
