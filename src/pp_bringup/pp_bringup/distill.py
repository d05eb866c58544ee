"""`pp train cascade`: the distilled cascade, end to end (no rclpy).

1. Teacher data (pp_bringup.distill_data), generated once into build/data/: the training
   set (seed RACKET_DISTILL_TRAIN), the hard-example pool (RACKET_DISTILL_HARD) and the
   validation set (RACKET_DISTILL_VALIDATION), with PREDICTED_SHARE of the training and
   validation balls also in the predicted feed's form; every row has its own racket
   (pp_racket.distilled.RACKET_RANGE) and the teacher's plan for it.
2. The net fitted on the training rows with true inputs (TRAIN_ON_PREDICTED), the epoch
   kept chosen on the validation rows with true inputs.
3. Hard examples: the student, told each row's racket, plans every pool row (true inputs)
   and the plans are flown against the rows' true balls and rackets in the teacher's
   model (the return with the nominal ball coefficients, where the teacher's plans land
   on their targets: the error is the student's own); the rows it lands more than
   HARD_ERROR from the target, or not at all, join the training rows with weight
   HARD_WEIGHT, and the net is trained on from where it was.
4. The model kept is the one (before or after the hard round) with more validation rows
   landed, then the lower mean executed landing error (each row flown with its own
   racket, the planner told it); its figures, the data sets' info and the seeds go into
   its metadata, with the kept model's figures on the validation rows all flown with the
   nominal racket, and with the worn one (RACKET_PRESETS['worn']) told to the planner or
   not (told the nominal racket).
"""

import time
from pathlib import Path
from typing import Callable, Dict, Optional

import numpy as np

from pp_bringup import distill_data
from pp_bringup.paths import repo_root
from pp_common import seeds
from pp_physics.params import RACKET_PRESETS, RacketParams
from pp_racket.base import PlannerConfig, SPEED_FREE
from pp_racket.distill_train import DistillTrainConfig, fine_tune, train
from pp_racket.distilled import DistilledCascadePlanner, DistilledModel, save_model

#: balls per spin class of the training set, the hard-example pool and the validation set
SIZES = {'train': 750, 'hard': 400, 'validation': 150}
#: share of a set's balls that also go in as the predicted feed gives them (the pool's hard
#: examples come from its true rows only)
PREDICTED_SHARE = {'train': 0.4, 'hard': 0.0, 'validation': 0.4}
#: fit the predicted rows too: validation said no (docs/RACKET.md, "Distilled cascade": with
#: them the executed error on the validation rows rose, true and predicted alike)
TRAIN_ON_PREDICTED = False
#: [m] a pool row landed farther than this from its target (in the teacher's model) is a
#: hard example
HARD_ERROR = 0.02
#: loss weight of a hard example (a training row has 1)
HARD_WEIGHT = 3.0

ProgressFn = Callable[[str], None]


def data_sets(progress: Optional[ProgressFn] = None) -> Dict[str, distill_data.TeacherSet]:
    """The three teacher sets (cached under build/data/)."""
    folder = repo_root() / 'build' / 'data'
    out = {}
    for role, seed in zip(('train', 'hard', 'validation'), seeds.RACKET_DISTILL_SEEDS):
        n = SIZES[role]
        path = folder / f'distill2_seed{seed}_n{n}.npz'
        out[role] = distill_data.cached(path, n, seed, PREDICTED_SHARE[role], progress)
    return out


def executed_summary(errors_m: np.ndarray, predicted: np.ndarray) -> Dict[str, object]:
    """Landed share, mean and p95 landing error [mm] and share within 40 cm, over all rows
    and per feed (true / predicted inputs)."""
    def one(e):
        landed = np.isfinite(e)
        ok = e[landed]
        return {'rows': int(len(e)), 'landed': float(landed.mean()) if len(e) else 0.0,
                'mean_error_mm': float(ok.mean() * 1e3) if len(ok) else float('nan'),
                'p95_error_mm': float(np.percentile(ok, 95) * 1e3) if len(ok) else float('nan'),
                'success_40cm': float((e < 0.4).mean()) if len(e) else 0.0}
    return {'all': one(errors_m), 'true': one(errors_m[~predicted]),
            'predicted': one(errors_m[predicted])}


def student(model: DistilledModel):
    """The planner of `model` told a racket (distill_data.PlannerFn)."""
    def planner_for(racket: RacketParams) -> DistilledCascadePlanner:
        return DistilledCascadePlanner(model, PlannerConfig(speed_mode=SPEED_FREE,
                                                            racket=racket))
    return planner_for


def racket_figures(planner_for, val: distill_data.TeacherSet) -> Dict[str, object]:
    """The executed summaries on the validation rows all flown with the nominal racket (the
    planner told it), and with the worn one, the planner told it or the nominal one."""
    nominal, worn = RACKET_PRESETS['nominal'], RACKET_PRESETS['worn']
    out = {}
    for key, racket, told in (('nominal', nominal, None), ('worn_told_worn', worn, None),
                              ('worn_told_nominal', worn, nominal)):
        err = distill_data.executed_errors(planner_for, val, racket=racket, told=told)
        out[key] = executed_summary(err, val.predicted)
    return out


def distill(out: Path, config: DistillTrainConfig = DistillTrainConfig(),
            progress: Optional[ProgressFn] = None) -> Dict[str, object]:
    """Train the distilled cascade and write it to `out` (.npz + .json); returns its
    metadata."""
    say = progress or (lambda m: None)
    t0 = time.perf_counter()
    sets = data_sets(say)
    tr, pool, val = sets['train'], sets['hard'], sets['validation']
    meta = {'teacher': "physics planner, free racket speed, told the row's racket "
                       '(PlannerConfig defaults otherwise)',
            'data': {role: s.info for role, s in sets.items()},
            'seeds': {'train': seeds.RACKET_DISTILL_TRAIN, 'hard': seeds.RACKET_DISTILL_HARD,
                      'validation': seeds.RACKET_DISTILL_VALIDATION,
                      'test': seeds.RACKET_BENCH},
            'hard_error_m': HARD_ERROR, 'hard_weight': HARD_WEIGHT}
    if not TRAIN_ON_PREDICTED:
        tr = tr.subset(np.nonzero(~tr.predicted)[0])
    meta['train_on_predicted'] = TRAIN_ON_PREDICTED
    # the epoch kept: the loss on the validation rows with true inputs (a predicted row's
    # label is the truth's plan, which its noisy inputs cannot pin down)
    vt = val.subset(np.nonzero(~val.predicted)[0])
    say(f'training on {len(tr)} rows (validation {len(vt)} for the epoch, {len(val)} '
        'executed)')
    first = train(tr.plan_inputs(), tr.y, vt.plan_inputs(), vt.y, config, meta,
                  progress=say)
    val_first = distill_data.executed_errors(student(first), val)
    say(f'validation, executed: {executed_summary(val_first, val.predicted)["all"]}')
    pool_err = distill_data.executed_errors(student(first), pool, in_model=True)
    hard = ~(pool_err <= HARD_ERROR)
    say(f'hard examples: {int(hard.sum())} of {len(pool)} pool rows (true inputs)')
    x = np.concatenate([tr.plan_inputs(), pool.plan_inputs()[hard]])
    y = np.concatenate([tr.y, pool.y[hard]])
    w = np.concatenate([np.ones(len(tr)), np.full(int(hard.sum()), HARD_WEIGHT)])
    second = fine_tune(first, x, y, vt.plan_inputs(), vt.y, row_weight=w, config=config,
                       progress=say)
    val_second = distill_data.executed_errors(student(second), val)
    s1 = executed_summary(val_first, val.predicted)
    s2 = executed_summary(val_second, val.predicted)
    say(f'validation, executed, after the hard round: {s2["all"]}')

    def score(s):
        return (-s['all']['landed'], s['all']['mean_error_mm'])
    keep = second if score(s2) <= score(s1) else first
    rackets = racket_figures(student(keep), val)
    for key, s in rackets.items():
        say(f'validation, executed, {key}: {s["all"]}')
    keep.metadata.update({
        'validation_rackets': rackets,
        'hard_examples': int(hard.sum()), 'pool_rows': int(len(pool)),
        'validation_executed': {'before_hard_round': s1, 'after_hard_round': s2},
        'kept': 'after_hard_round' if keep is second else 'before_hard_round',
        'total_time_s': round(time.perf_counter() - t0, 1)})
    save_model(keep, out)
    return keep.metadata


def model_summary(model: DistilledModel) -> str:
    """One line: layers, parameters, the kept round's validation figures."""
    m = model.metadata
    v = m.get('validation_executed', {}).get(m.get('kept', 'before_hard_round'),
                                             {}).get('all', {})
    return (f'layers {m.get("layers")}, {model.n_parameters} parameters; validation: '
            f'{100 * v.get("landed", float("nan")):.1f} % landed, '
            f'{v.get("mean_error_mm", float("nan")):.1f} mm mean')
