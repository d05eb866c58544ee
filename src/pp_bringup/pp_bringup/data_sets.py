"""Simulated data sets, generated once into build/data/ and reused: the training, validation
and test flights of `pp train` and the benchmarks (their seeds: pp_common.seeds)."""

from pathlib import Path
from typing import Optional

from pp_bringup.paths import repo_root

#: file name tag of the out-of-model test sets under build/data/ (a new version of the
#: out-of-model truth would take a new tag, so that no stale set is reused)
OOM_FILE_TAG = 'oom2'      # oom2: the same laws, serves of the calibrated launcher
#: tag of the in-model sets (sim2: the simulator calibrated on real flights; a change of the
#: simulator's defaults needs a new tag, so a cached set is never stale)
SIM_FILE_TAG = 'sim2'
#: tag of the strike data sets (strike2: serves of the calibrated launcher, whose C_D, e and
#: mu spreads come from `pp sim calibrate-real`; strike_*: the pre-calibration spreads)
STRIKE_FILE_TAG = 'strike2'


def dataset(n: int, seed: int, out_dir: Optional[Path] = None,
            truth: str = 'in-model', end_x: Optional[float] = None) -> Path:
    """A simulated trajectory CSV (generated once, then reused from build/data/); `truth`
    'out-of-model': the physics no predictor shares (pp_sim.out_of_model); `end_x` [m]:
    the flights are observed until the ball is behind this x (default the generator's,
    -0.2 m; the hit-volume sets go on to -0.5 m, past the whole volume)."""
    from pp_sim.dataset import GeneratorConfig, generate, ObservationConfig
    out_dir = out_dir or repo_root() / 'build' / 'data'
    tag = SIM_FILE_TAG if truth == 'in-model' else OOM_FILE_TAG
    stem = f'{tag}_n{n}_seed{seed}' + ('' if end_x is None else f'_end{end_x:g}')
    path = Path(out_dir) / f'{stem}.csv'
    if not path.exists():
        extra = {} if end_x is None else {'observation': ObservationConfig(end_x=end_x)}
        generate(GeneratorConfig(n=n, seed=seed, truth=truth, **extra), path)
    return path


def strike_data(mode: str, seed: int, n_per_cell: int, progress=None) -> Path:
    """A strike data set (pp_sim.strike_dataset, speed `mode` 'fixed' or 'free'),
    generated once into build/data/ and then reused; `progress` gets one line per step."""
    from pp_sim.strike_dataset import generate
    name = f'{STRIKE_FILE_TAG}_{mode}_seed{seed}_n{n_per_cell}.npz'
    path = repo_root() / 'build' / 'data' / name
    if not path.is_file():
        if progress:
            progress(f'generating {path.name} ({n_per_cell} samples per cell, seed {seed})')
        generate(n_per_cell, seed, mode, path, progress=progress)
    return path


#: the shared real recordings beside the checkout (../shared/data/real): the development
#: split (every even trajectory id) is for choices, the validation split (every odd one)
#: for reporting
REAL_SET_DIR = ('shared', 'data', 'real', 'mpi_ball_prediction')
REAL_SPLITS = ('development', 'validation', 'all')


def real_set_path() -> Path:
    """The shared real set's trajectory CSV (it need not exist)."""
    return repo_root().parent.joinpath(*REAL_SET_DIR, 'mpi_ball_prediction.csv')


def real_split(trajectories, split: str):
    """The trajectories of one split of the real set (:data:`REAL_SPLITS`)."""
    if split not in REAL_SPLITS:
        raise ValueError(f'real split {split!r} is not one of {list(REAL_SPLITS)}')
    if split == 'all':
        return list(trajectories)
    parity = 0 if split == 'development' else 1
    return [t for t in trajectories if t.traj_id % 2 == parity]


def real_groups(path: Optional[Path] = None) -> dict:
    """Trajectory id -> launcher setting (the source file's name) of the real set's
    index CSV beside its trajectory CSV."""
    import csv
    path = Path(path) if path is not None else real_set_path()
    index = path.with_name(path.stem + '_index.csv')
    with open(index, newline='') as f:
        return {int(r['traj_id']): Path(r['source_file']).stem for r in csv.DictReader(f)}
