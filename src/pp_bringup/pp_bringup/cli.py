"""The `pp` command line: `./pp COMMAND ...` (the root script sets up the workspace first).

Commands:
  test                  run every test (extra arguments go to pytest)
  launch GRAPH.yaml     start a node graph (config/graphs/) until Ctrl-C or SIGTERM
  demo                  run the simulated table-tennis graph and report each ball
  bench sim             speed of the simulated world
  bench vision          detector speed and accuracy, triangulation error
  bench predict         every predictor on held-out simulated trajectories, in and out
                        of model
  bench racket          every racket planner on paper 004's landing protocol
  bench e2e             the closed loop through DDS: latency from exposure to strike goal
  bench calibration     the rig calibration against simulated cameras of known parameters
  bench reliability     a fuzz per node, the planner's safety property, bad command lines
  train dual-ann        train the dual network predictor (writes config/models/)
  train uncertainty     fit the strike covariance of papers 000/002/003 on validation flights
  train cascade         train the racket planner's cascade network (also cascade-free,
                        cascade-spin, lwr, lwr-free)
  eval-predict FILE     score predictors on a trajectory CSV
  detect --images DIR   run the ball detector on images or a video (--labels: score it)
  calibrate ball        learn a ball's colour and size from labelled images
  calibrate intrinsics|extrinsics|stereo
                        calibrate a real camera rig into the rig YAML
  sim generate          write a simulated trajectory data set
  sim stats             launcher calibration against figures from real play
  sim calibrate-real FILE
                        fit drag, lift, rebound and noise to real recorded flights
  bag info|export|compare|play|reindex
                        rosbag2 (MCAP) sessions: inspect, export to CSV, compare, replay
"""

import argparse
import json
import os
import signal
import subprocess
import sys

from pp_bringup.paths import repo_root
from pp_bringup.cli_errors import check_positive, one_line, one_line_parsers
from pp_bringup.eval_cli import add_eval_parser, cmd_eval_predict
from pp_bringup.sim_cli import add_sim_parser, cmd_sim
from pp_common.config import config_path


def cmd_test(extra):
    """Run the whole test suite (unit, graph and lint tests) with pytest."""
    return subprocess.call([sys.executable, '-m', 'pytest'] + extra, cwd=repo_root(),
                           env=dict(os.environ))


def check_bench_arguments(args) -> None:
    """ValueError naming the first bad `pp bench` option, before any measurement."""
    from pp_common.jsonio import check_writable
    for option in ('accuracy_frames', 'points', 'frames', 'n', 'balls_per_target', 'balls'):
        check_positive(getattr(args, option), '--' + option.replace('_', '-'))
    if args.minutes is not None:
        check_positive(args.minutes, '--minutes')
    if args.predictor:
        from pp_predict.registry import predictor_names
        unknown = [n for n in args.predictor if n not in predictor_names()]
        if unknown:
            raise ValueError(f'--predictor {unknown[0]!r}: unknown predictor; known: '
                             f'{", ".join(predictor_names())}')
    if args.what == 'racket':
        from pp_bringup.bench_racket import SPIN_CLASSES, VARIANTS
        unknown = [n for n in args.planner or () if n not in VARIANTS]
        if unknown:
            raise ValueError(f'--planner {unknown[0]!r}: unknown planner; known: '
                             f'{", ".join(VARIANTS)}')
        if args.balls_per_target < len(SPIN_CLASSES):
            raise ValueError(f'--balls-per-target must be >= {len(SPIN_CLASSES)} (one per '
                             f'spin class), got {args.balls_per_target}')
    if args.set:
        from pp_bringup.launch import parse_overrides
        parse_overrides(args.set)
    if args.json:
        check_writable(args.json, '--json')


def cmd_bench(args):
    check_bench_arguments(args)
    if args.what == 'reliability':
        from pp_bringup.bench_reliability import cmd_bench_reliability
        return cmd_bench_reliability(args)
    results = {}
    if args.what == 'sim':
        from pp_bringup.bench_sim import bench_launcher, bench_render, format_sim_tables
        results['render'] = bench_render(frames=args.frames)
        results['launcher'] = bench_launcher()
        print(format_sim_tables(results['render'], results['launcher']))
    if args.what == 'vision':
        from pp_bringup.bench_triangulation import (bench_triangulation,
                                                    format_triangulation_table)
        from pp_bringup.bench_vision import bench_scenes
        results.update(bench_scenes(args.scene, frames=args.frames,
                                    accuracy_frames=args.accuracy_frames,
                                    clutter=not args.no_clutter))
        print()
        tri = bench_triangulation(n_points=args.points)
        print(format_triangulation_table(tri))
        results['triangulation'] = tri
    if args.what == 'racket':
        from pp_bringup.bench_racket import bench_racket, FEEDS, format_racket_tables
        res = bench_racket(balls_per_target=args.balls_per_target, layout=args.layout,
                           names=args.planner or None, feeds=args.feed or FEEDS,
                           ablation=not args.no_ablation,
                           progress=lambda m: print(f'  {m}', file=sys.stderr, flush=True))
        results.update(res)
        print(format_racket_tables(res))
    if args.what == 'e2e':
        from pp_bringup.bench_e2e import bench_e2e, format_e2e, PATHS
        res = bench_e2e(balls=args.balls, paths=args.path or list(PATHS), sets=args.set,
                        log_dir=args.log_dir)
        results.update(res)
        print(format_e2e(res))
    if args.what == 'calibration':
        from pp_bringup.bench_calibration import bench_calibration, format_calibration
        results.update(bench_calibration())
        print(format_calibration(results))
    if args.what == 'predict':
        from pp_bringup.bench_predict import bench_predict, format_comparison, format_table
        res = bench_predict(n_test=args.n, names=args.predictor or None,
                            lead_times=(0.15, 0.2),
                            out_of_model_seed=None if args.no_out_of_model else 2101)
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


#: the networks' validation flights (n, seed): every choice between configurations is made on
#: them (docs/PREDICTORS_ANN.md); the test seeds (2000+) never are
ANN_VALIDATION = (300, 1500)


def cmd_train(args):
    import dataclasses
    from pp_bringup.bench_predict import dataset
    from pp_predict.train_dual_ann import PRESETS, print_progress, train_and_save, TrainConfig

    # every argument is checked before the data are generated (ValueError: one line, 2)
    if args.seed < 1000 or args.seed >= 2000:
        raise ValueError(f'--seed {args.seed}: training seeds are 1000-1999 (test sets use '
                         '2000+)')
    if args.seed == ANN_VALIDATION[1]:
        raise ValueError(f'--seed {args.seed} is the validation seed; use another')
    check_positive(args.n, '--n', ' trajectories')
    if args.max_iterations is not None:
        check_positive(args.max_iterations, '--max-iterations')
    for option, sizes in (('--hidden1', args.hidden1), ('--hidden2', args.hidden2)):
        for size in sizes or ():
            check_positive(size, option, ' units')
    name = args.name or args.what.replace('-', '_')
    # the shipped models' own settings (PRESETS) unless a model's metadata says otherwise
    preset = args.preset or args.what.replace('-', '_')
    if preset not in PRESETS:
        raise ValueError(f'--preset {preset!r}: unknown; known: {", ".join(sorted(PRESETS))}')
    cfg = PRESETS[preset]
    if args.from_model:
        meta = read_model_metadata(args.from_model)
        known = {f.name for f in dataclasses.fields(TrainConfig)}
        cfg = TrainConfig(**{k: v for k, v in meta.get('config', {}).items() if k in known})
    data = dataset(args.n, args.seed)
    print(f'training data: {data} ({args.n} simulated trajectories, seed {args.seed})')
    overrides = {k: v for k, v in (('hidden1', args.hidden1), ('hidden2', args.hidden2),
                                   ('optimizer', args.optimizer),
                                   ('max_iterations', args.max_iterations)) if v is not None}
    cfg = dataclasses.replace(cfg, **overrides)
    out = config_path(f'models/{name}.npz')
    validation = dataset(*ANN_VALIDATION)
    meta = train_and_save(data, out, seed=args.train_seed, config=cfg, progress=print_progress,
                          validation_csv=validation)
    print(f'wrote {out} (+ .json); training time {meta.get("training_time_s", 0):.1f} s')
    ev = meta['evaluation']
    print(f'validation ({validation.name}, K = {ev["observations"]}): mean '
          f'{ev["mean_error_mm"]:.1f} mm, median {ev["median_error_mm"]:.1f} mm, success '
          f'{ev["success_rate"]:.1%}, {ev["failed_predictions"]} failed of {ev["n"]}')
    return 0


def read_model_metadata(path) -> dict:
    """A model's metadata JSON (`--from-model`); ValueError names the file and the fault."""
    from pathlib import Path
    try:
        meta = json.loads(Path(path).read_text())
    except FileNotFoundError as exc:
        raise FileNotFoundError(f'--from-model {path}: no such file') from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f'--from-model {path}: {exc}') from exc
    except json.JSONDecodeError as exc:
        raise ValueError(f'--from-model {path}: line {exc.lineno}, column {exc.colno}: '
                         f'{exc.msg}') from exc
    if not isinstance(meta, dict) or not isinstance(meta.get('config', {}), dict):
        raise ValueError(f'--from-model {path}: expected a model metadata object with '
                         '`config`')
    return meta


#: `pp train WHAT` for the racket planners: (speed mode, trainer, model file, options)
RACKET_MODELS = {
    'cascade': ('fixed', 'cascade', 'cascade', {}),
    'cascade-free': ('free', 'cascade', 'cascade_free', {}),
    'cascade-spin': ('fixed', 'cascade', 'cascade_spin', {'spin_input': True}),
    'lwr': ('fixed', 'lwr', 'lwr', {}),
    'lwr-free': ('free', 'lwr', 'lwr_free', {}),
}
#: the strike data seeds: training, validation (every choice is made on it), test (the
#: benchmark's held-out set, only recorded here)
RACKET_SEEDS = (3000, 3001, 3002)


def cmd_train_uncertainty(args):
    """`pp train uncertainty`: the strike covariance of papers 000/002/003 fitted on the
    validation flights (seed 1500, generated once), written to config/models/."""
    from pp_bringup.bench_predict import dataset
    from pp_predict.physics import uncertainty_fit
    data = dataset(*ANN_VALIDATION)
    print(f'validation flights: {data} ({ANN_VALIDATION[0]} simulated, seed '
          f'{ANN_VALIDATION[1]})', flush=True)
    return uncertainty_fit.main(['--data', str(data)])


def cmd_train_racket(args):
    from pp_bringup.paths import repo_root
    from pp_sim.strike_dataset import generate

    mode, trainer, name, options = RACKET_MODELS[args.what]
    check_positive(args.n_per_cell, '--n-per-cell', ' samples')
    data_dir = repo_root() / 'build' / 'data'
    paths = []
    for seed in RACKET_SEEDS[:2]:
        path = data_dir / f'strike_{mode}_seed{seed}_n{args.n_per_cell}.npz'
        if not path.is_file():
            print(f'generating {path.name} ({args.n_per_cell} samples per cell, seed {seed})',
                  flush=True)
            generate(args.n_per_cell, seed, mode, path,
                     progress=lambda m: print(f'  {m}', file=sys.stderr, flush=True))
        paths.append(path)
    out = config_path(f'models/{args.name or name}.npz')
    if trainer == 'cascade':
        from pp_racket.cascade_train import CascadeTrainConfig, train_and_save
        meta = train_and_save(out, paths[0], paths[1], CascadeTrainConfig(**options),
                              progress=print, test_seed=RACKET_SEEDS[2])
    else:
        from pp_racket.lwr import fit_and_save
        meta = fit_and_save(out, paths[0], paths[1], progress=print,
                            test_seed=RACKET_SEEDS[2])
    took = meta.get('training_time_s')
    print(f'wrote {out} (+ .json)' + (f'; training time {took:.1f} s' if took else ''))
    return 0


def cmd_demo(args):
    from pp_common.jsonio import check_writable
    from pp_bringup.demo import run_demo
    # the options are checked here, the graph and its parameters by run_demo, before any
    # node starts (ValueError: one line, exit 2)
    if args.balls < 1:
        raise ValueError(f'--balls {args.balls}: serve at least one ball')
    if args.timeout is not None:
        check_positive(args.timeout, '--timeout', ' s')
    for option, path in (('--json', args.json), ('--plot', args.plot)):
        if path:
            check_writable(path, option)
    if args.log_dir and os.path.exists(args.log_dir) and not os.path.isdir(args.log_dir):
        raise ValueError(f'--log-dir {args.log_dir}: not a directory')
    result = run_demo(args)
    if args.json:
        from pp_common.jsonio import write_json
        write_json(args.json, result)            # nan as null: strict JSON
    return 0 if result['ok'] else 1


def build_parser():
    parser = argparse.ArgumentParser(prog='pp', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.add_parser('test', help='run every test (pytest arguments may follow)')

    demo = sub.add_parser('demo', help='run the simulated graph and report each ball')
    demo.add_argument('--graph', default='graphs/demo.yaml',
                      help='graph file (relative to config/)')
    demo.add_argument('--balls', type=int, default=30, help='balls to serve (default 30)')
    demo.add_argument('--timeout', type=float, default=None,
                      help='give up after [s] (default 90 + 15 per ball)')
    demo.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                      help='override a node parameter (repeatable)')
    demo.add_argument('--record', metavar='DIR', help='record the session as a rosbag2 '
                      '(MCAP) bag in DIR (a new directory)')
    demo.add_argument('--plot', metavar='PNG', help='write top and side views of the balls')
    demo.add_argument('--images', action='store_true',
                      help='cameras publish images; pp_vision detector nodes detect '
                      '(config/graphs/demo_images.yaml)')
    demo.add_argument('--json', metavar='PATH', help='write the results as JSON')
    demo.add_argument('--log-dir', default=None, help='node logs (default: a temp dir)')

    bench = sub.add_parser('bench', help='benchmarks (print tables; --json writes figures)')
    bench.add_argument('what', choices=['sim', 'vision', 'predict', 'racket', 'e2e',
                                        'calibration', 'reliability'],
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
    bench.add_argument('--n', type=int, default=300, help='test trajectories (predict)')
    bench.add_argument('--predictor', action='append', help='only these (repeatable)')
    bench.add_argument('--no-out-of-model', action='store_true',
                       help='predict: skip the out-of-model set (seed 2101)')
    bench.add_argument('--planner', action='append', help='only these planners (racket)')
    bench.add_argument('--layout', default='grid9', choices=['grid9', 'grid6'],
                       help="targets (racket): paper 004's 3x3 grid or its 6-target layout")
    bench.add_argument('--balls-per-target', type=int, default=100,
                       help='incoming balls per target, a quarter per spin class (racket)')
    bench.add_argument('--feed', action='append',
                       choices=['true', 'predicted', 'true_nominal_racket'],
                       help='incoming states: the truth at the hit, or the predictor; '
                            'true_nominal_racket: the truth, racket as the planners assume')
    bench.add_argument('--no-ablation', action='store_true',
                       help="skip paper 004's ablation on the strike test set (racket)")
    bench.add_argument('--balls', type=int, default=10, help='balls per path (e2e)')
    bench.add_argument('--path', action='append', choices=['in_camera', 'images'],
                       help='only these detection paths (e2e; repeatable)')
    bench.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                       help='override a node parameter of the graph (e2e)')
    bench.add_argument('--log-dir', default=None, help='node logs (e2e; default: a temp dir)')
    bench.add_argument('--json', metavar='PATH', help='write the figures as JSON')
    bench.add_argument('--quick', action='store_true', help='reliability: about 2 minutes')
    bench.add_argument('--minutes', type=float, default=None,
                       help='reliability: simulated minutes of the load run (default 10, '
                            '--quick 0.25)')

    tr = sub.add_parser('train', help='train a predictor network or a racket planner on '
                                      'simulated data')
    tr.add_argument('what', choices=['dual-ann', 'single-ann', 'uncertainty']
                    + list(RACKET_MODELS))
    tr.add_argument('--n-per-cell', type=int, default=100,
                    help='strike samples per landing cell of the 3x3 grid (racket planners)')
    tr.add_argument('--n', type=int, default=4000, help='training trajectories')
    tr.add_argument('--seed', type=int, default=1000, help='data seed (1000-1999)')
    tr.add_argument('--train-seed', type=int, default=0, help='initialization seed')
    tr.add_argument('--name', help='model name under config/models/ (default: the shipped '
                                   "model's)")
    tr.add_argument('--preset', help='training settings of a shipped model: dual_ann, '
                                     'single_ann, dual_ann_tuned, dual_ann_k20, dual_ann_k30')
    tr.add_argument('--from-model', metavar='JSON',
                    help="take the training configuration from a model's metadata")
    tr.add_argument('--hidden1', type=int, nargs='+', help='hidden layers of net 1')
    tr.add_argument('--hidden2', type=int, nargs='+', help='hidden layers of net 2')
    tr.add_argument('--optimizer', choices=['lm', 'adam_lbfgs'])
    tr.add_argument('--max-iterations', type=int)

    add_eval_parser(sub)

    from pp_bringup.bag_cli import add_bag_parser
    from pp_bringup.launch_cli import add_launch_parser
    add_bag_parser(sub)
    add_launch_parser(sub)
    from pp_bringup.detect_cli import add_calibrate_ball_parser, add_detect_parser
    add_detect_parser(sub)
    calibrate = sub.add_parser('calibrate', help='calibration tools')
    calsub = calibrate.add_subparsers(dest='calibrate_command', metavar='WHAT', required=True)
    add_calibrate_ball_parser(calsub)
    from pp_bringup.calib_cli import add_calibrate_rig_parsers
    add_calibrate_rig_parsers(calsub)

    add_sim_parser(sub)
    return one_line_parsers(parser)


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    """Run one command; a user's mistake (bad value, missing or malformed file) is one
    line, exit 2; a failure of the work (a file that cannot be written), one line, exit 1.

    SIGTERM ends a command as Ctrl-C does: the node processes it started are stopped
    (`pp demo`, benchmarks), then it exits 130."""
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print('pp: interrupted', file=sys.stderr)
        return 130
    except BrokenPipeError:                  # `pp ... | head`: the reader has gone
        # Python's documented recipe: no error at the final flush of stdout
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except (ValueError, FileNotFoundError) as exc:     # a bad argument or input file
        print(f'pp: error: {one_line(exc)}', file=sys.stderr)
        return 2
    except OSError as exc:                  # the work failed: a file could not be written
        print(f'pp: error: {one_line(exc)}', file=sys.stderr)
        return 1


def _main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ['test']:
        return cmd_test(argv[1:])
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if args.command == 'demo':
        return cmd_demo(args)
    if args.command == 'bench':
        return cmd_bench(args)
    if args.command == 'eval-predict':
        return cmd_eval_predict(args)
    if args.command == 'bag':
        from pp_bringup.bag_cli import cmd_bag
        return cmd_bag(args)
    if args.command == 'launch':
        from pp_bringup.launch_cli import cmd_launch
        return cmd_launch(args)
    if args.command == 'train':
        if args.what in RACKET_MODELS:
            return cmd_train_racket(args)
        if args.what == 'uncertainty':
            return cmd_train_uncertainty(args)
        return cmd_train(args)
    if args.command == 'sim':
        return cmd_sim(args)
    if args.command == 'detect':
        from pp_bringup.detect_cli import cmd_detect
        return cmd_detect(args)
    if args.command == 'calibrate' and args.calibrate_command != 'ball':
        from pp_bringup.calib_cli import cmd_calibrate_rig
        return cmd_calibrate_rig(args)
    if args.command == 'calibrate':
        from pp_bringup.detect_cli import cmd_calibrate_ball
        return cmd_calibrate_ball(args)
    parser.error(f'unknown command {args.command}')
    return 2


if __name__ == '__main__':
    sys.exit(main())
