"""Every bad command line of `pp` (pp_bench.bad_command_lines.CASES) ends in one line naming the
file, option or field, exit status 2 (a bad argument or input) or 1 (a failure), and no
traceback; each is refused before any long work starts."""

import math

import pytest

from pp_bench.bad_command_lines import CASES, make_fixtures, run_case

#: [s] the most one case may take (the demo's parameter check builds every node class)
CASE_SECONDS = 20.0


@pytest.fixture(scope='module')
def fixtures(tmp_path_factory):
    return make_fixtures(tmp_path_factory.mktemp('cli_cases'))


def test_the_cases_cover_every_kind_of_mistake():
    names = [c.name for c in CASES]
    assert len(names) == len(set(names)) and len(names) >= 30
    commands = {c.argv[0] for c in CASES if c.argv}
    assert {'eval-predict', 'sim', 'demo', 'bench', 'train', 'bag', 'launch', 'detect',
            'calibrate'} <= commands
    assert all(c.code in (0, 1, 2) and c.expect for c in CASES)


@pytest.mark.parametrize('case', CASES, ids=[c.name for c in CASES])
def test_a_bad_command_line_ends_in_one_line(case, fixtures):
    res = run_case(case, fixtures, timeout=60.0)
    assert not res['traceback'], res['stderr']
    assert res['code'] == case.code, res['stderr']
    assert res['matched'], (case.expect, res['stderr'])
    assert res['seconds'] < CASE_SECONDS, res['seconds']
    if case.argv[0] == 'demo':                # refused before any node started
        assert 'ROS_DOMAIN_ID=' not in res['stdout'] and 'pp demo:' not in res['stdout']
    if case.code == 2:
        assert not (fixtures / 'no').exists() and not (fixtures / 'out.csv').exists()


def test_a_negative_observation_count_never_reaches_the_predictor(fixtures):
    # the core refuses it too: a slice [:-3] would hand the predictor the future
    from pp_common.trajectory_io import read_trajectories
    from pp_predict.evaluate import evaluate
    from pp_predict.registry import make_predictor
    trajs = read_trajectories(fixtures / 'good.csv')
    for k in (-3, 0, 2):
        with pytest.raises(ValueError, match='--observations must be >= 3'):
            evaluate(make_predictor('physics/ekf'), trajs, observations=k)
    res = evaluate(make_predictor('physics/ekf'), trajs, observations=3)
    assert res['observations'] == 3 and math.isfinite(res['mean_observations_used'])
