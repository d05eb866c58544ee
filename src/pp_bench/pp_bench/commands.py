"""`pp bench WHAT`: the benchmarks' command line (a `pp.commands` entry point of pp_bench).

Every benchmark prints its tables and, with `--json PATH`, writes its figures as strict JSON.
"""

import sys

from pp_common import seeds
from pp_common.cli_errors import check_positive

#: the default of --balls: balls per detection path (e2e), balls per session
#: (identification)
E2E_BALLS = 10
IDENTIFICATION_BALLS = 200
#: the session rackets of `pp bench identification` (pp_bench.identification.PRESETS)
IDENTIFICATION_RACKETS = ('worn', 'nominal', 'out_of_model')


def check_bench_arguments(args) -> None:
    """ValueError naming the first bad `pp bench` option, before any measurement."""
    from pp_common.jsonio import check_writable
    if args.balls is None:
        args.balls = IDENTIFICATION_BALLS if args.what == 'identification' else E2E_BALLS
    for option in ('accuracy_frames', 'points', 'frames', 'n', 'balls_per_target', 'balls',
                   'reps', 'samples'):
        check_positive(getattr(args, option), '--' + option.replace('_', '-'))
    if args.minutes is not None:
        check_positive(args.minutes, '--minutes')
    if args.serves < 0:
        raise ValueError(f'--serves must be >= 0, got {args.serves}')
    if args.predictor:
        from pp_predict.registry import predictor_names
        unknown = [n for n in args.predictor if n not in predictor_names()]
        if unknown:
            raise ValueError(f'--predictor {unknown[0]!r}: unknown predictor; known: '
                             f'{", ".join(predictor_names())}')
    if args.what == 'racket':
        from pp_bench.racket import SPIN_CLASSES, VARIANTS
        unknown = [n for n in args.planner or () if n not in VARIANTS]
        if unknown:
            raise ValueError(f'--planner {unknown[0]!r}: unknown planner; known: '
                             f'{", ".join(VARIANTS)}')
        if args.balls_per_target < len(SPIN_CLASSES):
            raise ValueError(f'--balls-per-target must be >= {len(SPIN_CLASSES)} (one per '
                             f'spin class), got {args.balls_per_target}')
    if args.what == 'identification' and args.planner:
        from pp_bench.identification import PLANNERS
        if len(args.planner) > 1 or args.planner[0] not in PLANNERS:
            raise ValueError(f'--planner {args.planner!r}: identification takes one of '
                             f'{", ".join(PLANNERS)}')
    if args.what == 'graph':
        args.rates = parse_rates(args.rates)
        if args.bag is not None:
            from pathlib import Path
            if not Path(args.bag).is_dir():
                raise ValueError(f'--bag {args.bag}: no such bag directory')
    if args.set:
        from pp_bringup.launch import parse_overrides
        parse_overrides(args.set)
    if args.json:
        check_writable(args.json, '--json')


def parse_rates(text) -> tuple:
    """`--rates 169,400` as floats [Hz]; ValueError names a bad one."""
    if text is None:
        from pp_bench.graph import RATES
        return RATES
    out = []
    for part in str(text).split(','):
        try:
            rate = float(part)
        except ValueError:
            raise ValueError(f'--rates {text!r}: {part!r} is not a number') from None
        if not 1.0 <= rate <= 2000.0:
            raise ValueError(f'--rates {text!r}: {part} Hz is not within 1-2000 Hz')
        out.append(rate)
    return tuple(out)


def cmd_bench(args):
    check_bench_arguments(args)
    if args.what == 'reliability':
        from pp_bench.reliability import cmd_bench_reliability
        return cmd_bench_reliability(args)
    results = {}
    if args.what == 'sim':
        from pp_bench.sim import bench_launcher, bench_render, format_sim_tables
        results['render'] = bench_render(frames=args.frames)
        results['launcher'] = bench_launcher()
        print(format_sim_tables(results['render'], results['launcher']))
    if args.what == 'vision':
        from pp_bench.triangulation import (bench_triangulation,
                                            format_triangulation_table)
        from pp_bench.vision import bench_scenes
        results.update(bench_scenes(args.scene, frames=args.frames,
                                    accuracy_frames=args.accuracy_frames,
                                    clutter=not args.no_clutter))
        print()
        tri = bench_triangulation(n_points=args.points)
        print(format_triangulation_table(tri))
        results['triangulation'] = tri
    if args.what == 'racket':
        from pp_bench.racket import bench_racket, DEFAULT_FEEDS, format_racket_tables
        res = bench_racket(balls_per_target=args.balls_per_target, layout=args.layout,
                           names=args.planner or None, feeds=args.feed or DEFAULT_FEEDS,
                           ablation=not args.no_ablation, serves=args.serves,
                           progress=lambda m: print(f'  {m}', file=sys.stderr, flush=True))
        results.update(res)
        print(format_racket_tables(res))
    if args.what == 'e2e':
        from pp_bench.e2e import bench_e2e, format_e2e, PATHS
        res = bench_e2e(balls=args.balls, paths=args.path or list(PATHS), sets=args.set,
                        log_dir=args.log_dir)
        results.update(res)
        print(format_e2e(res))
    if args.what == 'msgs':
        from pp_bench.msgs import bench_msgs, format_msgs
        results.update(bench_msgs(reps=args.reps, samples=args.samples))
        print(format_msgs(results))
    if args.what == 'auth':
        from pp_bench.auth import bench_auth, format_auth
        results.update(bench_auth(reps=args.reps))
        print(format_auth(results))
    if args.what == 'calibration':
        from pp_bench.calibration import bench_calibration, format_calibration
        results.update(bench_calibration())
        print(format_calibration(results))
    if args.what == 'graph':
        from pp_bench.graph import bench_graph, format_graph
        res = bench_graph(rates=args.rates, bag=args.bag, log_dir=args.log_dir, sets=args.set,
                          progress=lambda m: print(f'  {m}', file=sys.stderr, flush=True),
                          images=not args.no_images)
        results.update(res)
        print(format_graph(res))
    if args.what == 'identification':
        from pp_bench.identification import bench_identification, format_identification
        res = bench_identification(n_balls=args.balls,
                                   presets=args.racket or IDENTIFICATION_RACKETS,
                                   fit=not args.no_fit_check,
                                   planner=(args.planner or ['physics'])[0],
                                   progress=lambda m: print(f'  {m}', file=sys.stderr,
                                                            flush=True))
        results.update(res)
        print(format_identification(res))
    if args.what == 'hit':
        from pp_bench.hit import bench_hit, format_hit
        res = bench_hit(n=args.n, names=args.predictor or None,
                        progress=lambda m: print(f'  {m}', file=sys.stderr, flush=True))
        results['hit'] = res
        print(format_hit(res))
    if args.what == 'predict':
        from pp_bench.predict import bench_predict, format_comparison, format_table
        res = bench_predict(n_test=args.n, names=args.predictor or None,
                            lead_times=(0.15, 0.2),
                            out_of_model_seed=None if args.no_out_of_model
                            else seeds.PREDICT_TEST_OUT_OF_MODEL)
        results['predict'] = res
        for k, table in res['by_observations'].items():
            print(format_table(table, f'{res["n_test"]} held-out simulated trajectories '
                                      f'(seed {res["test_seed"]}), {k} observations:'))
            print()
        for k, table in res.get('by_lead_time', {}).items():
            print(format_table(table, f'{res["n_test"]} held-out simulated trajectories '
                                      f'(seed {res["test_seed"]}), lead time {k} ms:'))
            print()
        if 'out_of_model' in res:
            for group in ('by_observations', 'by_lead_time'):
                for k in res.get(group, {}):
                    print(format_comparison(res, group, k))
                    print()
    if args.json:
        from pp_common.jsonio import write_json
        write_json(args.json, results)           # inf and nan as null: strict JSON
    return 0


def add_bench_parser(sub):
    """Add `bench` to the `pp` command line's subparsers."""
    bench = sub.add_parser('bench', help='benchmarks (print tables; --json writes figures)')
    bench.add_argument('what', choices=['sim', 'vision', 'predict', 'hit', 'racket',
                                        'identification', 'e2e', 'graph', 'calibration',
                                        'reliability', 'msgs', 'auth'],
                       help='what to measure')
    bench.add_argument('--accuracy-frames', type=int, default=5000,
                       help='rendered frames for the detector accuracy (vision)')
    bench.add_argument('--no-clutter', action='store_true',
                       help='detector accuracy on the scene without distractors (vision)')
    bench.add_argument('--scene', default='default', choices=['default', 'hard', 'both'],
                       help='vision: the default scene, the harder one (white and orange '
                            'ball) or both')
    bench.add_argument('--points', type=int, default=20000,
                       help='points for the triangulation error (vision)')
    bench.add_argument('--frames', type=int, default=300, help='frames per measurement')
    bench.add_argument('--n', type=int, default=300,
                       help='test trajectories (predict, hit)')
    bench.add_argument('--predictor', action='append', help='only these (repeatable)')
    bench.add_argument('--no-out-of-model', action='store_true',
                       help='predict: skip the out-of-model set (seed 2101)')
    bench.add_argument('--planner', action='append',
                       help='only these planners (racket); the planner (identification: '
                            'physics or cascade, default physics)')
    bench.add_argument('--layout', default='grid9', choices=['grid9', 'grid6'],
                       help="targets (racket): paper 004's 3x3 grid or its 6-target layout")
    bench.add_argument('--balls-per-target', type=int, default=100,
                       help='incoming balls per target, a quarter per spin class (racket)')
    bench.add_argument('--feed', action='append',
                       choices=['true', 'predicted', 'predicted_plane', 'true_nominal_racket',
                                'predicted_spin_estimate'],
                       help='incoming states: the truth at the hit, or the predictor (its '
                            'spin at the strike when it gives one, its hit the default '
                            'choice in the hit volume; predicted_plane: at the strike plane); '
                            'true_nominal_racket: '
                            'the truth, racket as the planners assume; '
                            'predicted_spin_estimate: the predictor, the spin always the one '
                            'its velocities imply (default: all but that one)')
    bench.add_argument('--serves', type=int, default=400,
                       help='racket: serves counted for the playable balls (0: none)')
    bench.add_argument('--no-ablation', action='store_true',
                       help="skip paper 004's ablation and own protocol on the strike test set "
                            '(racket)')
    bench.add_argument('--balls', type=int, default=None,
                       help=f'balls per path (e2e, default {E2E_BALLS}); balls per session '
                            f'(identification, default {IDENTIFICATION_BALLS})')
    bench.add_argument('--racket', action='append', choices=IDENTIFICATION_RACKETS,
                       help='identification: only these session rackets (repeatable; '
                            'default all)')
    bench.add_argument('--no-fit-check', action='store_true',
                       help='identification: skip the return-flight fit on simulated and '
                            'real flights')
    bench.add_argument('--path', action='append', choices=['in_camera', 'images'],
                       help='only these detection paths (e2e; repeatable)')
    bench.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                       help='override a node parameter of the graph (e2e, graph)')
    bench.add_argument('--log-dir', default=None,
                       help='node logs (e2e, graph; default: a temp dir)')
    bench.add_argument('--bag', default=None,
                       help='graph: the bag whose ball/detections are replayed (default: a '
                            'simulated session recorded once per rate into build/data)')
    bench.add_argument('--rates', default=None,
                       help='graph: camera rates of the rows [Hz], comma-separated '
                            '(default 169,400)')
    bench.add_argument('--no-images', action='store_true',
                       help='graph: leave out the images row (bayer frames into the '
                            'detector nodes)')
    bench.add_argument('--reps', type=int, default=2000,
                       help='msgs: timed serialize + deserialize round trips per message; '
                            'auth: timed goals per step')
    bench.add_argument('--samples', type=int, default=120,
                       help='msgs: samples of the predicted trajectory')
    bench.add_argument('--json', metavar='PATH', help='write the figures as JSON')
    bench.add_argument('--quick', action='store_true', help='reliability: about 2 minutes')
    bench.add_argument('--minutes', type=float, default=None,
                       help='reliability: simulated minutes of the load run (default 10, '
                            '--quick 0.25)')
    bench.set_defaults(handler=cmd_bench)
    return bench
