"""`pp bench auth`: what signing and verifying a strike goal cost (pp_racket.goal_auth).

A realistic goal (a STATUS_OK pp_msgs/StrikeGoal as the planner publishes it: every field
given, a reason and planner name of realistic length; pp_bench.msgs.Filler) is signed
``reps`` times one at a time after ``warmup`` untimed signings (GoalSigner.sign: counter,
key id, canonical encoding, HMAC-SHA256, the signature set on the message), and ``reps``
signed goals are verified in counter order (GoalVerifier.verify: encoding, HMAC, constant-
time compare, freshness, counter), each timed alone with ``time.perf_counter_ns``; the
encoding alone (goal_digest_input) is timed the same way. Figures: median and p99 [ms]
and goals per second (one over the mean). The planner's budget: signing at most
:data:`SIGN_TARGET_MS` per goal.
"""

import statistics
import time
from typing import Callable, Dict, List

#: [ms] the most signing may cost per goal (the planner's budget)
SIGN_TARGET_MS = 0.05
#: the key of the bench (fixed: the figures do not depend on it)
KEY = bytes(range(32))


def realistic_goal():
    """A filled STATUS_OK StrikeGoal, unsigned, stamped 1.7e9 s."""
    from pp_bench.msgs import Filler
    from pp_msgs.msg import StrikeGoal
    g = Filler(seed=3).message(StrikeGoal)
    g.status, g.strike_valid, g.predicted_landing_valid = StrikeGoal.STATUS_OK, True, True
    g.reason, g.auth_counter, g.key_id, g.signature = '', 0, '', b''
    g.header.stamp.sec, g.header.stamp.nanosec = 1_700_000_000, 0
    return g


def _timed(fn: Callable[[int], object], reps: int, warmup: int) -> Dict[str, float]:
    for k in range(warmup):
        fn(k)
    ns: List[int] = []
    clock = time.perf_counter_ns
    for k in range(reps):
        t0 = clock()
        fn(k)
        ns.append(clock() - t0)
    from pp_bench.msgs import percentile
    ms = [v * 1e-6 for v in ns]
    mean = statistics.fmean(ms)
    return {'median_ms': statistics.median(ms), 'p99_ms': percentile(ms, 0.99),
            'mean_ms': mean,
            'goals_per_s': 1e3 / mean if mean > 0 else float('inf'), 'n': reps}


def bench_auth(reps: int = 2000, warmup: int = 200) -> Dict[str, object]:
    """The per-goal cost of the encoding, of signing and of verifying (see the module doc);
    ``ok``: signing's median within SIGN_TARGET_MS and every verified goal accepted."""
    import copy
    from pp_racket.goal_auth import goal_digest_input, GoalSigner, GoalVerifier

    goal = realistic_goal()
    signer = GoalSigner(KEY, start=1)
    rows = {'encode': _timed(lambda k: goal_digest_input(goal), reps, warmup),
            'sign': _timed(lambda k: signer.sign(goal), reps, warmup)}
    signed = [signer.sign(copy.deepcopy(goal)) for _ in range(warmup + reps)]
    verifier = GoalVerifier(KEY, max_age_s=1.0)
    now = 1_700_000_000.1
    verdicts = [verifier.verify(g, now)[0] for g in signed[:warmup]]     # untimed
    rest = signed[warmup:]
    rows['verify'] = _timed(lambda k: verdicts.append(verifier.verify(rest[k], now)[0]),
                            reps, 0)
    from rclpy.serialization import serialize_message
    return {'rows': rows, 'reps': reps, 'warmup': warmup,
            'goal_bytes': len(goal_digest_input(goal)),
            'cdr_bytes': len(serialize_message(signed[-1])),
            'sign_target_ms': SIGN_TARGET_MS, 'all_verified': all(verdicts),
            'ok': rows['sign']['median_ms'] <= SIGN_TARGET_MS and all(verdicts)}


def format_auth(res: Dict[str, object]) -> str:
    """The markdown table of a :func:`bench_auth` result."""
    lines = [f'strike goal authentication, one goal at a time ({res["reps"]} timed after '
             f'{res["warmup"]} untimed; encoding {res["goal_bytes"]} bytes, the signed goal '
             f'{res["cdr_bytes"]} bytes of CDR):', '',
             '| step | median [ms] | p99 [ms] | goals/s |', '|---|---|---|---|']
    names = {'encode': 'canonical encoding (goal_digest_input)',
             'sign': 'sign (GoalSigner.sign)', 'verify': 'verify (GoalVerifier.verify)'}
    for key, name in names.items():
        r = res['rows'][key]
        lines.append(f'| {name} | {r["median_ms"]:.4f} | {r["p99_ms"]:.4f} | '
                     f'{r["goals_per_s"]:.0f} |')
    sign = res['rows']['sign']['median_ms']
    met = 'met' if sign <= res['sign_target_ms'] else 'MISSED'
    lines += ['', f'signing {sign:.4f} ms per goal (median) against the target '
                  f'{res["sign_target_ms"]} ms: {met}; every verified goal accepted: '
                  f'{res["all_verified"]}']
    return '\n'.join(lines)
