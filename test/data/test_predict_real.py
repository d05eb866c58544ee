"""Every shipped predictor on real balls: no strike more than 0.5 m from the true one.

Ten flights of the real development set (``../shared/data/real/mpi_ball_prediction/``
beside the checkout: 178 Hz stereo tracking with dropped frames, jittered stamps, three
launcher spin settings), the protocol of ``pp eval-predict --strike-x 0.2 --observations
10``. A predictor may refuse a flight (no strike, or a ValueError naming the reason), but
at most half of them; a strike it does give must lie within 0.5 m of the recorded one.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from pp_common.trajectory_io import read_trajectories
from pp_predict.evaluate import usable_reference
from pp_predict.registry import make_predictor, predictor_names

DATA = (Path(__file__).resolve().parents[2].parent / 'shared' / 'data' / 'real'
        / 'mpi_ball_prediction' / 'mpi_ball_prediction.csv')
STRIKE_X = 0.2
OBSERVATIONS = 10
N_BALLS = 10
MAX_ERROR = 0.5         #: [m]


@pytest.fixture(scope='module')
def balls():
    """Ten scored flights spread over the set (every spin setting), with their references."""
    if not DATA.is_file():
        pytest.skip(f'the real development set is not beside the checkout ({DATA.name})')
    scored = []
    for traj in read_trajectories(DATA):
        ref, _ = usable_reference(traj, STRIKE_X, OBSERVATIONS)
        if ref is not None:
            scored.append((traj, ref))
    assert len(scored) >= N_BALLS
    pick = np.linspace(0, len(scored) - 1, N_BALLS).round().astype(int)
    return [scored[i] for i in pick]


@pytest.mark.parametrize('name', predictor_names())
def test_no_strike_more_than_half_a_metre_off_on_real_balls(name, balls):
    pred = make_predictor(name)
    errors, refused = [], []
    for traj, ref in balls:
        pred.reset()
        try:
            out = pred.predict(traj.t[:OBSERVATIONS], traj.p[:OBSERVATIONS], STRIKE_X)
        except ValueError as exc:
            refused.append(str(exc))
            continue
        if out.strike is None:
            refused.append(out.reason or 'no strike')
            continue
        d = out.strike.point - ref.strike_point
        errors.append(math.hypot(d[1], d[2]))
    far = [round(e, 3) for e in errors if e > MAX_ERROR]
    assert not far, f'{name}: strikes more than {MAX_ERROR} m off: {far} m'
    assert len(refused) <= len(balls) // 2, f'{name}: refused {len(refused)}: {refused}'
