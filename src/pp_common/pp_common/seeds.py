"""Every seed of every data set of the project, by name and role (plain Python, stdlib only).

Roles: a *training* seed's data fit something (network weights, a rebound model, a
covariance model, a ball calibration); a *validation* seed's data make every choice of
configuration; a *test* seed's data are scored once per choice, as reported, and never
fitted or tuned on. Within a family (the data of one generator for one purpose) the three
are disjoint, and no test seed of any family is a training seed anywhere
(``src/pp_common/test/test_seeds.py``). :data:`FAMILIES` lists them all.

The trajectory data sets are ``pp sim generate --seed S`` (pp_sim.dataset), the strike data
sets pp_sim.strike_dataset's; the benchmarks seed their own generators (launcher, renderer,
fuzzer) with the seeds at the end.
"""

from typing import Dict, Tuple

# --- the trajectory predictors: simulated flights (`pp sim generate --seed S`)

#: the ANN predictors' training flights (n 4000; `pp train dual-ann|single-ann`)
PREDICT_TRAIN = 1000
#: paper 002's rebound model (Eq 29, config/models/paper002_rebound.json; n 300)
REBOUND_FIT = 1001
#: every choice between predictor configurations (n 300), and the ANN models'
#: ``metadata.evaluation``
PREDICT_VALIDATION = 1500
#: `pp bench predict`, in model (n 300)
PREDICT_TEST = 2001
#: `pp bench predict`, the out-of-model truth (pp_sim.out_of_model; n 300)
PREDICT_TEST_OUT_OF_MODEL = 2101
#: the seeds `pp train` accepts for training flights (less the validation seed)
PREDICT_TRAIN_SEEDS = range(1000, 2000)
#: the predictors' test sets use this seed and above
PREDICT_TEST_FIRST = 2000

# --- the strike-point covariance of papers 000/002/003 (config/models/physics_uncertainty.json)

#: fitted on the predictors' validation flights (`pp train uncertainty`)
UNCERTAINTY_FIT = PREDICT_VALIDATION
#: the covariance model's own choices
UNCERTAINTY_VALIDATION = 1501

# --- the learned racket planners: strike data sets (pp_sim.strike_dataset)

RACKET_TRAIN = 3000         #: `pp train cascade|lwr|...` fits on it
RACKET_VALIDATION = 3001    #: every configuration choice of the planners
RACKET_TEST = 3002          #: `pp bench racket`'s ablation, run once
#: (training, validation, test), as `pp train` and `pp bench racket` use them
RACKET_SEEDS = (RACKET_TRAIN, RACKET_VALIDATION, RACKET_TEST)

# --- the distilled cascade: teacher data (pp_bringup.distill_data: launcher serves, the
# free-speed physics planner's plans for random targets)

RACKET_DISTILL_TRAIN = 3100        #: `pp train cascade` fits on it
RACKET_DISTILL_HARD = 3101         #: the pool its hard examples come from (also fitted)
RACKET_DISTILL_VALIDATION = 3102   #: every choice of its configuration
#: (training, hard-example pool, validation); its test is `pp bench racket` (RACKET_BENCH)
RACKET_DISTILL_SEEDS = (RACKET_DISTILL_TRAIN, RACKET_DISTILL_HARD, RACKET_DISTILL_VALIDATION)

# --- benchmarks

#: `pp bench racket`: the incoming balls (launcher serves) every planner is scored on
RACKET_BENCH = 4000
#: `pp bench identification`: the session's balls, rackets and observations
RACKET_IDENTIFICATION = 4100
#: the identification's settings (the estimator's options, the fit's window) were chosen
#: on sessions of this seed, never on the benchmark's
RACKET_IDENTIFICATION_VALIDATION = 4101
#: `pp bench vision`: the rendered flights scored (never looked at while tuning)
VISION_BENCH = 0
#: the harder scene's detector options were chosen on these rendered flights
VISION_TUNING = (1, 3)
#: the stream search calibrates each camera's ball on flights of the benchmark's seed plus
#: this (pp_bench.vision_search), never on the flights it is scored on
VISION_SEARCH_CALIBRATION_OFFSET = 500
#: `pp train detector`: the rendered training crops (and the drawn balls of the real ones)
DETECTOR_TRAIN = 600
#: the learned cue's rendered validation crops (its settings in the search were chosen on
#: these and the odd real frames)
DETECTOR_VALIDATION = 601
#: `pp bench vision`'s triangulation error (random points seen by the rig)
TRIANGULATION_BENCH = 0
#: `pp bench sim`: the served ball and the renderer's noise timed
SIM_BENCH = 0
#: `pp bench calibration`: board views and perturbed start cameras
CALIBRATION_BENCH = 14
#: `pp bench reliability`: the fuzzers (node k gets this + k) and the safety check
RELIABILITY_BENCH = 0
#: `pp sim stats`: the launcher's serves against the figures of real play
LAUNCHER_STATS = 7
#: the simulated flight the fuzz runs replay to the predictor and planner nodes (input only)
FUZZ_FLIGHTS = 2101
#: the good trajectory file of the bad-command-line cases (input only)
CLI_CASES_FLIGHTS = 2002

Roles = Dict[str, Tuple[int, ...]]

#: every data-set family: its training, validation and test seeds
FAMILIES: Dict[str, Roles] = {
    'predict': {'train': (PREDICT_TRAIN, REBOUND_FIT),
                'validation': (PREDICT_VALIDATION,),
                'test': (PREDICT_TEST, PREDICT_TEST_OUT_OF_MODEL)},
    'uncertainty': {'train': (UNCERTAINTY_FIT,),
                    'validation': (UNCERTAINTY_VALIDATION,),
                    'test': (PREDICT_TEST, PREDICT_TEST_OUT_OF_MODEL)},
    'racket_strikes': {'train': (RACKET_TRAIN,), 'validation': (RACKET_VALIDATION,),
                       'test': (RACKET_TEST,)},
    'racket_distill': {'train': (RACKET_DISTILL_TRAIN, RACKET_DISTILL_HARD),
                       'validation': (RACKET_DISTILL_VALIDATION,), 'test': (RACKET_BENCH,)},
    'racket_bench': {'train': (), 'validation': (), 'test': (RACKET_BENCH,)},
    'racket_identification': {'train': (), 'validation': (RACKET_IDENTIFICATION_VALIDATION,),
                              'test': (RACKET_IDENTIFICATION,)},
    'vision': {'train': (VISION_BENCH + VISION_SEARCH_CALIBRATION_OFFSET,),
               'validation': VISION_TUNING, 'test': (VISION_BENCH,)},
    'detector': {'train': (DETECTOR_TRAIN,), 'validation': (DETECTOR_VALIDATION,),
                 'test': (VISION_BENCH,)},
    'triangulation': {'train': (), 'validation': (), 'test': (TRIANGULATION_BENCH,)},
    'sim': {'train': (), 'validation': (), 'test': (SIM_BENCH,)},
    'calibration': {'train': (), 'validation': (), 'test': (CALIBRATION_BENCH,)},
    'reliability': {'train': (), 'validation': (), 'test': (RELIABILITY_BENCH, FUZZ_FLIGHTS,
                                                            CLI_CASES_FLIGHTS)},
    'launcher_stats': {'train': (), 'validation': (), 'test': (LAUNCHER_STATS,)},
}
