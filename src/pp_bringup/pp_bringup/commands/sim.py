"""`pp sim ...`: the simulator's command-line tools (generate, stats, calibrate-real).

A `pp.commands` entry point: :func:`add_sim_parser` adds the command, :func:`cmd_sim` runs
it.
"""

import sys
from pathlib import Path

from pp_common import seeds
from pp_common.cli_errors import check_positive, one_line_errors
from pp_common.jsonio import write_json


def cmd_sim_generate(args):
    from pp_sim.dataset import GeneratorConfig, ObservationConfig, generate
    from pp_sim.launcher import LauncherConfig

    if args.fps is not None and not args.fps > 0.0:
        raise ValueError(f'--fps must be > 0 Hz, got {args.fps}')
    oom = None                  # out-of-model: its fixed settings, 178 Hz unless --fps
    if args.truth == 'out-of-model' and args.fps is not None:
        from pp_sim.out_of_model import ObservationEffects, OutOfModelConfig
        oom = OutOfModelConfig(observation=ObservationEffects(fps=args.fps))
    if args.n < 1:
        raise ValueError(f'--n must be >= 1 trajectory, got {args.n}')
    for option, value in (('--noise-along', args.noise_along),
                          ('--noise-across', args.noise_across)):
        if not 0.0 <= value < float('inf'):
            raise ValueError(f'{option} must be >= 0 mm and finite, got {value}')
    if not abs(args.strike_x) < float('inf'):
        raise ValueError(f'--strike-x must be a finite number [m], got {args.strike_x}')
    if Path(args.out).is_dir():
        raise ValueError(f'--out {args.out}: is a directory')
    fps = args.fps if args.fps is not None else ObservationConfig.fps
    obs = ObservationConfig(fps=fps, noise_along=args.noise_along / 1000.0,
                            noise_across=args.noise_across / 1000.0)
    cfg = GeneratorConfig(n=args.n, seed=args.seed, strike_x=args.strike_x, observation=obs,
                          launcher=LauncherConfig(bounces=args.bounces,
                                                  randomize=not args.nominal),
                          truth=args.truth, out_of_model=oom)

    def progress(i, n):
        if i == n or i % max(1, n // 20) == 0:
            print(f'\r  {i}/{n} trajectories', end='' if i < n else '\n', file=sys.stderr,
                  flush=True)

    meta = generate(cfg, args.out, progress=progress)
    trajs = meta['trajectories']
    n_strike = sum(1 for t in trajs if t['strike'] is not None)
    print(f'wrote {args.out} ({len(trajs)} trajectories, {n_strike} cross x = '
          f'{args.strike_x} m after the bounce) with .truth.npz and .meta.json beside it')
    return 0


def cmd_sim_stats(args):
    from pp_sim.calibration import serve_statistics, summarize
    from pp_sim.launcher import LauncherConfig

    check_positive(args.n, '--n', ' serves')
    if args.json:
        from pp_common.jsonio import check_writable
        check_writable(args.json, '--json')
    rows = summarize(serve_statistics(args.n, args.seed,
                                      LauncherConfig(bounces=args.bounces)))
    print(f'launcher calibration, {args.n} serves, seed {args.seed}\n')
    print('| quantity | sim median | sim p10 | sim p90 | real median | real p10 | real p90 |')
    print('|---|---|---|---|---|---|---|')
    for r in rows:
        print(f"| {r['quantity']} | {r['median']:.2f} | {r['p10']:.2f} | {r['p90']:.2f} | "
              f"{r['real_median']} | {r['real_p10']} | {r['real_p90']} |")
    if args.json:
        write_json(args.json, {'n': args.n, 'seed': args.seed, 'rows': rows})
    return 0


def cmd_sim_calibrate_real(args):
    import math

    from pp_sim.real_calibration import FitConfig
    from pp_common.jsonio import write_json
    from pp_sim.real_calibration_report import calibrate_file, format_report, rebound_model
    if not math.isfinite(args.strike_x):
        raise ValueError(f'--strike-x {args.strike_x}: must be a finite number [m]')
    cfg = FitConfig(strike_x=args.strike_x)
    for option, path in (('--json', args.json), ('--rebound-out', args.rebound_out)):
        if path is not None and not Path(path).resolve().parent.is_dir():
            raise ValueError(f'{option} {path}: the directory does not exist')
    doc = calibrate_file(args.file, cfg)
    print(format_report(doc))
    if args.json:
        write_json(args.json, doc)
    if not doc['used']:
        print(f'pp sim calibrate-real: {args.file}: no flight could be fitted', file=sys.stderr)
        return 1
    if args.rebound_out:
        if 'linear_rebound' not in doc:
            print(f'pp sim calibrate-real: {args.file}: {doc["used"]} flights fitted, too few '
                  'for the linear rebound (8); --rebound-out not written', file=sys.stderr)
            return 1
        write_json(args.rebound_out, rebound_model(doc))
    return 0


def add_sim_parser(sub) -> None:
    """The ``sim`` command and its subcommands on the ``pp`` subparsers ``sub``."""
    sim = sub.add_parser('sim', help='simulator tools')
    sim.set_defaults(handler=cmd_sim)
    simsub = sim.add_subparsers(dest='sim_command', metavar='SIM_COMMAND', required=True)
    gen = simsub.add_parser('generate', help='write a simulated trajectory data set')
    gen.add_argument('--n', type=int, required=True, help='number of trajectories')
    gen.add_argument('--seed', type=int, required=True, help='random seed')
    gen.add_argument('--out', required=True, help='output CSV (traj_id,t,x,y,z)')
    gen.add_argument('--truth', default='in-model', choices=('in-model', 'out-of-model'),
                     help="the flight physics: the predictors' own (default) or laws no "
                          'predictor shares, with 178 Hz, jitter, dropped frames and '
                          'outliers (docs/SIM.md)')
    gen.add_argument('--fps', type=float, default=None,
                     help='observation rate [Hz] (default 169; out-of-model 178)')
    gen.add_argument('--noise-along', type=float, default=2.2,
                     help='RMS noise along the flight [mm] (default: real triangulated data)')
    gen.add_argument('--noise-across', type=float, default=1.1,
                     help='RMS noise across the flight [mm] (default: real triangulated data)')
    gen.add_argument('--strike-x', type=float, default=0.4, help='strike plane x [m]')
    gen.add_argument('--bounces', type=int, default=1, choices=(1, 2),
                     help='bounces on the robot half')
    gen.add_argument('--nominal', action='store_true',
                     help='no per-ball coefficient randomization')
    stats = simsub.add_parser('stats', help='launcher calibration against real-play figures')
    stats.add_argument('--n', type=int, default=500, help='number of serves')
    stats.add_argument('--seed', type=int, default=seeds.LAUNCHER_STATS, help='random seed')
    stats.add_argument('--bounces', type=int, default=1, choices=(1, 2))
    stats.add_argument('--json', metavar='PATH', help='write the figures as JSON')
    cal = one_line_errors(simsub.add_parser(
        'calibrate-real', help='fit drag, lift, rebound and noise to real recorded flights'))
    cal.add_argument('file', help='trajectory CSV of real flights with one bounce (groups '
                                  'from <stem>_index.csv beside it: traj_id,source_file)')
    cal.add_argument('--strike-x', type=float, default=0.2,
                     help='strike plane x [m] of the rebound check (default 0.2)')
    cal.add_argument('--json', metavar='PATH', help='write the figures as JSON')
    cal.add_argument('--rebound-out', metavar='PATH',
                     help='write the linear rebound model fitted on all flights as JSON')


def cmd_sim(args) -> int:
    """Run ``pp sim SIM_COMMAND``."""
    if args.sim_command == 'generate':
        return cmd_sim_generate(args)
    if args.sim_command == 'stats':
        return cmd_sim_stats(args)
    return cmd_sim_calibrate_real(args)
