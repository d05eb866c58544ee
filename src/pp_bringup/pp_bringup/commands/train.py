"""`pp train WHAT`: the predictor networks, the strike covariance and the racket planners,
trained on simulated data and written to config/models/ (a `pp.commands` entry point)."""

import json
import sys

from pp_common import seeds
from pp_common.cli_errors import check_positive
from pp_common.config import config_path


#: the networks' validation flights (n, seed): every choice between configurations is made on
#: them (docs/PREDICTORS_ANN.md); the test seeds (2000+) never are
ANN_VALIDATION = (300, seeds.PREDICT_VALIDATION)


def cmd_train(args):
    import dataclasses
    from pp_bringup.data_sets import dataset
    from pp_predict.ann.train import print_progress, train_and_save
    from pp_predict.ann.train_config import PRESETS, TrainConfig

    # every argument is checked before the data are generated (ValueError: one line, 2)
    if args.seed not in seeds.PREDICT_TRAIN_SEEDS:
        train = seeds.PREDICT_TRAIN_SEEDS
        raise ValueError(f'--seed {args.seed}: training seeds are {train.start}-{train.stop - 1} '
                         f'(test sets use {seeds.PREDICT_TEST_FIRST}+)')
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
    'cascade': ('free', 'distilled', 'cascade_distilled', {}),
    'cascade-paper': ('fixed', 'cascade', 'cascade_paper', {}),
    'cascade-free': ('free', 'cascade', 'cascade_free', {}),
    'cascade-spin': ('fixed', 'cascade', 'cascade_spin', {'spin_input': True}),
    'lwr': ('fixed', 'lwr', 'lwr', {}),
    'lwr-free': ('free', 'lwr', 'lwr_free', {}),
}
#: the strike data seeds: training, validation (every choice is made on it), test (the
#: benchmark's held-out set, only recorded here)


def cmd_train_uncertainty(args):
    """`pp train uncertainty`: the strike covariance of papers 000/002/003 fitted on the
    validation flights (seed 1500, generated once), written to config/models/."""
    from pp_bringup.data_sets import dataset
    from pp_predict.physics import uncertainty_fit
    data = dataset(*ANN_VALIDATION)
    print(f'validation flights: {data} ({ANN_VALIDATION[0]} simulated, seed '
          f'{ANN_VALIDATION[1]})', flush=True)
    return uncertainty_fit.main(['--data', str(data)])


#: the spin classes: the simulator's training flights (seed, n) and the real set's share
#: of the prior (chosen on validation seed 1500 and the real development split:
#: docs/PREDICTORS_PHYSICS.md, "Spin classes")
SPIN_CLASS_FLIGHTS = (400, seeds.PREDICT_TRAIN)
SPIN_CLASS_REAL_SHARE = 0.5


def spin_class_model(real_share: float = SPIN_CLASS_REAL_SHARE, real_path=None):
    """The spin classes of physics/ekf_mm: the calibrated simulator's training flights
    by preset, and the real set's development split by launcher setting (where the real
    set is beside the checkout; else the simulator's alone, said in the model)."""
    from pp_bringup.data_sets import (dataset, real_groups, real_set_path, real_split)
    from pp_common.trajectory_io import read_trajectories
    from pp_predict.physics.ekf_mm import (combine_classes, fit_real_spin_classes,
                                           fit_spin_classes)
    from pp_sim.flight_samples import load_meta
    sim = fit_spin_classes(load_meta(dataset(*SPIN_CLASS_FLIGHTS))['trajectories'])
    sim.update(sim_seed=SPIN_CLASS_FLIGHTS[1], sim_flights=SPIN_CLASS_FLIGHTS[0])
    path = real_path or real_set_path()
    if not path.is_file():
        return dict(combine_classes(sim, [], 0.0), real_set=None)
    dev = real_split(read_trajectories(path), 'development')
    real = fit_real_spin_classes(dev, real_groups(path))
    return dict(combine_classes(sim, real, real_share), real_set=path.name,
                real_split='development', real_flights=len(dev))


def cmd_train_spin_classes(args):
    """`pp train spin-classes`: the spin classes of physics/ekf_mm, written to
    config/models/spin_classes.json."""
    from pp_predict.physics.ekf_mm import save_spin_classes, SPIN_CLASSES_FILE
    model = spin_class_model()
    out = config_path(f'models/{args.name or SPIN_CLASSES_FILE[:-5]}.json')
    save_spin_classes(model, out)
    for c in model['classes']:
        print(f"  {c['name']}: share {c['share']:.3f}, topspin {c['topspin_mean']:+.0f} "
              f"+- {c['topspin_sd']:.0f}, sidespin {c['sidespin_mean']:+.0f} "
              f"+- {c['sidespin_sd']:.0f} rad/s")
    if model.get('real_set') is None:
        print('the real set is not beside the checkout: only the simulator classes')
    print(f'wrote {out}')
    return 0


#: the hit covariance scales: validation flights (n, seed, observed to end_x) and the
#: protocols pooled
HIT_COVARIANCE_FLIGHTS = (200, seeds.PREDICT_VALIDATION, -0.5)
HIT_COVARIANCE_PROTOCOLS = ((10, None), (30, None), (None, 0.15), (None, 0.2))


def hit_covariance_scales(progress=print):
    """Per predictor with a covariance, the factor on its hit's position SD that puts
    95 % of the 3D hit errors inside their 95 % ellipsoid, on validation seed 1500 and the
    real development split (where present), the protocols of `pp bench hit` pooled, the
    default hit box and policy."""
    from pp_bringup.data_sets import dataset, real_set_path, real_split
    from pp_common.trajectory_io import read_trajectories
    from pp_physics.hit import HitBox, HitPolicy
    from pp_predict.evaluate_hit import evaluate_hit
    from pp_predict.hit import fit_scale, HitChooser
    from pp_predict.registry import make_predictor, predictor_names
    n, seed, end_x = HIT_COVARIANCE_FLIGHTS
    sets = [read_trajectories(dataset(n, seed, end_x=end_x))]
    if real_set_path().is_file():
        sets.append(real_split(read_trajectories(real_set_path()), 'development'))
    chooser = HitChooser(HitBox(), HitPolicy(), covariance_scales={})
    scales = {}
    for name in predictor_names():
        residuals = []
        for trs in sets:
            for k, lead in HIT_COVARIANCE_PROTOCOLS:
                evaluate_hit(make_predictor(name), trs, chooser.box, chooser.policy, k, lead,
                             chooser=chooser, residuals=residuals)
        scale = fit_scale(residuals)
        if scale is not None:
            scales[name] = round(scale, 4)
            progress(f'  {name}: {scale:.3f} ({len(residuals)} hits)')
    return scales


def cmd_train_hit_covariance(args):
    """`pp train hit-covariance`: the hit covariance scales, written to
    config/models/hit_covariance.json."""
    from pp_predict.hit import HIT_COVARIANCE_FILE, save_scales
    scales = hit_covariance_scales()
    out = config_path(f'models/{HIT_COVARIANCE_FILE}')
    save_scales(scales, out, validation_seed=HIT_COVARIANCE_FLIGHTS[1],
                validation_flights=HIT_COVARIANCE_FLIGHTS[0], real_split='development',
                protocols=[list(p) for p in HIT_COVARIANCE_PROTOCOLS])
    print(f'wrote {out}')
    return 0


def cmd_train_racket(args):
    from pp_bringup.data_sets import strike_data

    mode, trainer, name, options = RACKET_MODELS[args.what]
    if trainer == 'distilled':
        if args.n_per_cell is not None:
            raise ValueError('--n-per-cell: pp train cascade draws its own teacher data '
                             '(pp_bringup.distill.SIZES); the option is for cascade-paper, '
                             'cascade-free, cascade-spin, lwr and lwr-free')
        return cmd_train_distilled(args, config_path(f'models/{args.name or name}.npz'))
    if args.n_per_cell is None:
        args.n_per_cell = 100
    check_positive(args.n_per_cell, '--n-per-cell', ' samples')
    paths = [strike_data(mode, seed, args.n_per_cell,
                         progress=lambda m: print(f'  {m}', file=sys.stderr, flush=True))
             for seed in seeds.RACKET_SEEDS[:2]]
    out = config_path(f'models/{args.name or name}.npz')
    if trainer == 'cascade':
        from pp_racket.cascade_train import CascadeTrainConfig, train_and_save
        meta = train_and_save(out, paths[0], paths[1], CascadeTrainConfig(**options),
                              progress=print, test_seed=seeds.RACKET_SEEDS[2])
    else:
        from pp_racket.lwr import fit_and_save
        meta = fit_and_save(out, paths[0], paths[1], progress=print,
                            test_seed=seeds.RACKET_SEEDS[2])
    took = meta.get('training_time_s')
    print(f'wrote {out} (+ .json)' + (f'; training time {took:.1f} s' if took else ''))
    return 0


def cmd_train_distilled(args, out):
    """`pp train cascade`: the distilled cascade (pp_bringup.distill)."""
    from pp_bringup.distill import distill, model_summary
    from pp_racket.distilled import load_model
    meta = distill(out, progress=lambda m: print(m, flush=True))
    print(f'wrote {out} (+ .json): {model_summary(load_model(out))}; total time '
          f'{meta["total_time_s"]:.0f} s')
    return 0


def cmd_train_any(args):
    """Run `pp train WHAT`."""
    if args.what in RACKET_MODELS:
        return cmd_train_racket(args)
    if args.what == 'uncertainty':
        return cmd_train_uncertainty(args)
    if args.what == 'spin-classes':
        return cmd_train_spin_classes(args)
    if args.what == 'hit-covariance':
        return cmd_train_hit_covariance(args)
    if args.what == 'detector':
        return cmd_train_detector(args)
    return cmd_train(args)


def cmd_train_detector(args):
    """`pp train detector`: the learned ball cue (pp_bringup.detector_train)."""
    from pp_bringup.detector_train import STEPS, train_detector
    from pp_vision.search.learned_cue import DEFAULT_MODEL, model_paths
    steps = STEPS if args.steps is None else args.steps
    if steps < 1:
        raise ValueError(f'--steps {steps}: expected at least 1')
    name = args.name or DEFAULT_MODEL
    meta = train_detector(name, steps, args.train_seed,
                          progress=lambda m: print(m, flush=True))
    real = meta['validation']['real_odd']
    print(f'wrote {model_paths(name)[0]} (+ .json): {meta["parameters"]} parameters; odd real '
          f'frames {real["peak_in_box"]} / {real["frames"]} (the network alone); total time '
          f'{meta["total_time_s"]:.0f} s')
    return 0


def add_train_parser(sub):
    """Add `train` to the `pp` command line's subparsers."""
    tr = sub.add_parser('train', help='train a predictor network, a racket planner or the '
                                      'learned ball cue')
    tr.add_argument('what', choices=['dual-ann', 'single-ann', 'uncertainty', 'spin-classes',
                                     'hit-covariance', 'detector'] + list(RACKET_MODELS))
    tr.add_argument('--n-per-cell', type=int, default=None,
                    help='strike samples per landing cell of the 3x3 grid, default 100 (the '
                         'racket planners trained on strike data: cascade-paper, '
                         'cascade-free, cascade-spin, lwr, lwr-free)')
    tr.add_argument('--n', type=int, default=4000, help='training trajectories')
    tr.add_argument('--seed', type=int, default=seeds.PREDICT_TRAIN,
                    help='data seed (1000-1999)')
    tr.add_argument('--train-seed', type=int, default=0, help='initialization seed')
    tr.add_argument('--name', help='model name under config/models/ (default: the shipped '
                                   "model's)")
    tr.add_argument('--preset', help='training settings of a shipped model: dual_ann, '
                                     'single_ann, dual_ann_tuned, dual_ann_k20, dual_ann_k30')
    tr.add_argument('--from-model', metavar='JSON',
                    help="take the training configuration from a model's metadata")
    tr.add_argument('--hidden1', type=int, nargs='+', help='hidden layers of net 1')
    tr.add_argument('--hidden2', type=int, nargs='+', help='hidden layers of net 2')
    tr.add_argument('--steps', type=int, default=None,
                    help='training steps of the learned ball cue (detector; default 3000, in two '
                         'rounds)')
    tr.add_argument('--optimizer', choices=['lm', 'adam_lbfgs'])
    tr.add_argument('--max-iterations', type=int)
    tr.set_defaults(handler=cmd_train_any)
    return tr
