"""`pp eval-predict FILE ...`: predictors scored on a trajectory CSV, split from
:mod:`pp_bringup.cli`, which wires it in with :func:`add_eval_parser` and
:func:`cmd_eval_predict`.

Every argument and the file are checked before any flight is scored (ValueError: one line,
exit 2): the predictors, the protocol (``--observations`` at least the named predictors'
minimum), the ``--json`` path, and a file with no trajectory of 3 samples. After scoring,
a run in which no flight could be scored, or every prediction failed, ends in one line
with the reason, exit 1 (the table and ``--json`` are still written); a predictor's failed
predictions and duplicate stamps are one note each on stderr.

Two scorings: the strike plane (``--strike-x``, paper 000's protocol, the default) or, with
``--hit-box``, the hit volume (:mod:`pp_predict.evaluate_hit`: each prediction's hit chosen
in the box by ``--hit-policy``, scored in 3D against the recorded flight, with the hit and
false-hit rates); the two are mutually exclusive.
"""

import sys


def add_eval_parser(subparsers) -> None:
    """The ``eval-predict`` command on the ``pp`` subparsers."""
    ev = subparsers.add_parser('eval-predict', help='score predictors on a trajectory CSV')
    ev.set_defaults(handler=cmd_eval_predict)
    ev.add_argument('file', help='trajectory CSV (traj_id,t,x,y,z; table frame)')
    ev.add_argument('--predictor', action='append', help='predictor name (repeatable)')
    ev.add_argument('--all', action='store_true', help='every predictor (the default)')
    ev.add_argument('--strike-x', type=float, default=None,
                    help='strike plane x [m] (default 0.4; the plane protocol)')
    ev.add_argument('--hit-box', metavar='XMIN,XMAX,ZMIN,ZMAX', nargs='?', const='default',
                    help='protocol: score the hit in this box [m] (y: the default range); '
                         "alone or 'default': the default hit volume (the workspace box "
                         'less 0.02 m each side); a negative XMIN as --hit-box=-0.2,0.8,0,0.8')
    ev.add_argument('--hit-policy', metavar='NAME',
                    help='the hit policy in --hit-box (plane, rising, apex, falling; '
                         'default rising)')
    ev.add_argument('--observations', type=int, default=None,
                    help='protocol: the first K observations (default 10)')
    ev.add_argument('--lead-time', type=float, default=None, metavar='S',
                    help='protocol: every observation up to S [s] before the reference '
                         'strike')
    ev.add_argument('--json', metavar='PATH', help='write the figures as JSON')


def cmd_eval_predict(args):
    from pp_bench.predict import (check_eval_arguments, check_hit_arguments, eval_document,
                                  eval_file, format_table, hit_title, protocol_title,
                                  read_trajectory_file, stamp_report)
    from pp_common.jsonio import write_json
    from pp_predict.evaluate import MIN_OBSERVATIONS
    # every argument and the file are checked before it is scored (ValueError: one line,
    # exit 2)
    strike_x = 0.4 if args.strike_x is None else args.strike_x
    names, k, lead = check_eval_arguments(args.predictor, args.all, args.observations,
                                          args.lead_time, strike_x, args.json)
    box, policy = check_hit_arguments(args.hit_box, args.hit_policy,
                                      args.strike_x is not None)
    if box is not None:
        strike_x = policy.plane_x if policy.name == 'plane' else None
    if k is not None:
        check_observations_for(names, k)
    trajectories = read_trajectory_file(args.file)
    longest = max(trajectories, key=len)
    if len(longest) < MIN_OBSERVATIONS:
        raise ValueError(f'{args.file}: no trajectory has {MIN_OBSERVATIONS} samples or more '
                         f'(the longest, trajectory {longest.traj_id}, has {len(longest)}); '
                         'nothing to score')
    stamps = stamp_report(trajectories)
    res = eval_file(args.file, names, k, strike_x, lead, trajectories=trajectories,
                    hit_box=box, hit_policy=policy)
    where = (hit_title(box, policy) if box is not None
             else f'strike plane x = {strike_x} m')
    print(format_table(res, f'{args.file}: {protocol_title(k, lead)}, {where}',
                       hit=box is not None))
    if args.json:
        write_json(args.json, eval_document(res, args.file, strike_x, k, lead, stamps,
                                            hit_box=box, hit_policy=policy))
    dup = ''
    if stamps['duplicate_stamps']:
        dup = (f'duplicate stamps in trajectories {", ".join(stamps["duplicate_stamps"])}; '
               'passed to the predictors as recorded')
    failure = eval_failure(res, len(trajectories), strike_x, hit=box is not None)
    if failure:                 # nothing scored, or every prediction failed: one line, 1
        print(f'pp eval-predict: error: {args.file}: {failure}' + (f' ({dup})' if dup else ''),
              file=sys.stderr)
        return 1
    if dup:
        print(f'pp eval-predict: note: {args.file}: {dup}', file=sys.stderr)
    for name, r in res.items():
        if r['failed_predictions']:
            print(f'pp eval-predict: note: {name}: {r["failed_predictions"]} of {r["n"]} '
                  f'predictions failed (commonest: {_why(r)})', file=sys.stderr)
    return 0


def check_observations_for(names, observations: int) -> None:
    """ValueError unless every named predictor accepts ``observations`` inputs."""
    from pp_predict.registry import make_predictor
    need = {n: int(getattr(make_predictor(n), 'min_observations', 0)) for n in names}
    short = [f'{n} needs at least {m}' for n, m in need.items() if m > observations]
    if short:
        raise ValueError(f'--observations {observations}: {", ".join(short)} (choose the '
                         'predictors with --predictor)')


def _why(r) -> str:
    """The commonest reason of one predictor's failed predictions."""
    return next(iter(r['failure_messages']), '') or ', '.join(
        f'{kind} {n}' for kind, n in r['failure_detail'].items() if n)


def eval_failure(res, n_trajectories: int, strike_x: float, hit: bool = False) -> str:
    """Why `pp eval-predict` fails on figures ``res`` (by predictor), '' if it does not:
    no flight scored by any predictor, or every prediction of every predictor failed.
    ``hit``: the hit-volume protocol, where the balls that never enter the box are scored
    too (for false hits)."""
    def scored(r):
        return r['n'] + (r.get('n_never_enters', 0) if hit else 0)

    def failed(r):
        return r['failed_predictions'] + (r.get('never_enters_failed', 0) if hit else 0)

    if not any(scored(r) for r in res.values()):
        first = next(iter(res.values()))
        detail = ', '.join(f'{why} {n}' for why, n in first['skipped_detail'].items() if n)
        need = ('a recording that shows its hit in the box, or that it never enters the box, '
                'and enough observations before its bounce' if hit else
                f"a bounce on the robot's half, a crossing of x = {strike_x} m after it and "
                'enough observations before the bounce')
        return (f'no flight could be scored of {n_trajectories} (skipped: {detail}); a flight '
                f'needs {need}')
    if all(failed(r) == scored(r) for r in res.values()):
        total = sum(scored(r) for r in res.values())
        worst = max(res.values(), key=scored)
        return (f'every prediction failed ({total} of {total}, {len(res)} predictors); '
                f'commonest reason ({worst["predictor"]}): {_why(worst)}')
    return ''
