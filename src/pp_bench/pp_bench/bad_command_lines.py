"""Bad command lines of `pp`, as data: each must end in one line, the right exit status and
no traceback (a user's mistake is exit 2, a failure of the work exit 1).

:data:`CASES` lists them (name, arguments after ``pp``, exit status, a text the error line
must contain); :func:`make_fixtures` writes the bad and good input files they name into a
folder, :func:`run_case` runs one as ``python -m pp_bringup.cli ...`` in a subprocess and
:func:`run_cases` all of them, with the count of tracebacks (`test/cli/test_cli_errors.py`,
and the ``cli`` figures of a reliability benchmark). Every case fails in its argument or
input checks, before any long work starts: a few seconds at most each (the demo's
parameter check, which builds each node class once, is the slowest).

In ``argv``, ``{d}`` stands for the fixture folder.
"""

import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

from pp_common import seeds

#: the trajectory file's header
HEADER = 'traj_id,t,x,y,z\n'


@dataclass(frozen=True)
class Case:
    """One command line and what it must end in."""

    name: str
    argv: Tuple[str, ...]   #: arguments after ``pp`` (``{d}``: the fixture folder)
    code: int               #: exit status: 2 a bad argument or input, 1 a failure, 0 a note
    expect: str             #: text of the (one) error line, or of a note for code 0


def _c(name: str, code: int, expect: str, *argv: str) -> Case:
    return Case(name, tuple(argv), code, expect)


_EV = 'eval-predict'
_GOOD = '{d}/good.csv'
_GEN = ('sim', 'generate', '--seed', '1', '--out', '{d}/out.csv')

CASES: List[Case] = [
    # pp eval-predict: the file, the predictors, the protocol, the output
    _c('eval_missing_file', 2, 'nope.csv: no such file', _EV, '{d}/nope.csv'),
    _c('eval_empty_file', 2, 'empty file', _EV, '{d}/empty.csv'),
    _c('eval_binary_file', 2, 'binary file', _EV, '{d}/binary.csv'),
    _c('eval_not_utf8', 2, 'not a text file', _EV, '{d}/latin1.csv'),
    _c('eval_malformed_header', 2, 'header must start with traj_id,t,x,y,z', _EV,
       '{d}/malformed.csv'),
    _c('eval_bad_number', 2, "line 3: x 'abc' is not a number", _EV, '{d}/bad_number.csv'),
    _c('eval_time_backwards', 2, 'line 3: t goes backwards in trajectory 7', _EV,
       '{d}/backwards.csv'),
    _c('eval_folder', 2, 'not a file', _EV, '{d}'),
    _c('eval_header_only', 2, 'no trajectories (only a header)', _EV, '{d}/header.csv'),
    _c('eval_one_point', 2, 'no trajectory has 3 samples or more', _EV, '{d}/one.csv'),
    _c('eval_two_points', 2, 'trajectory 4, has 2', _EV, '{d}/two.csv'),
    _c('eval_equal_stamps', 1, 'every prediction failed', _EV, '{d}/equal.csv',
       '--predictor', 'physics/ekf', '--predictor', 'physics/paper000'),
    _c('eval_duplicate_stamps', 0, 'duplicate stamps in trajectories 0', _EV,
       '{d}/duplicate.csv', '--predictor', 'physics/ekf'),
    _c('eval_no_flight_scored', 1, 'no flight could be scored', _EV, '{d}/no_bounce.csv',
       '--predictor', 'physics/ekf'),
    _c('eval_unknown_predictor', 2, "unknown predictor 'nosuch'", _EV, _GOOD,
       '--predictor', 'nosuch'),
    _c('eval_predictor_and_all', 2, 'mutually exclusive', _EV, _GOOD, '--predictor',
       'physics/ekf', '--all'),
    _c('eval_json_missing_folder', 2, '--json {d}/no/x.json: directory {d}/no does not exist',
       _EV, _GOOD, '--json', '{d}/no/x.json'),
    _c('eval_json_is_folder', 2, '--json {d}: is a directory', _EV, _GOOD, '--json', '{d}'),
    _c('eval_hit_box_three_numbers', 2, '--hit-box must be four numbers', _EV, _GOOD,
       '--hit-box', '0,1,0'),
    _c('eval_hit_box_min_max', 2, 'XMIN < XMAX', _EV, _GOOD, '--hit-box=0.5,0.1,0,0.8'),
    _c('eval_hit_policy_without_box', 2, '--hit-policy needs --hit-box', _EV, _GOOD,
       '--hit-policy', 'apex'),
    _c('eval_hit_box_and_strike_x', 2, '--strike-x and --hit-box are mutually exclusive',
       _EV, _GOOD, '--hit-box', '--strike-x', '0.4'),
    _c('eval_observations_0', 2, '--observations must be >= 3, got 0', _EV, _GOOD,
       '--observations', '0'),
    _c('eval_observations_2', 2, '--observations must be >= 3, got 2', _EV, _GOOD,
       '--observations', '2'),
    _c('eval_observations_negative', 2, '--observations must be >= 3, got -3', _EV, _GOOD,
       '--observations', '-3'),
    _c('eval_observations_below_predictor', 2, 'dual_ann needs at least 10', _EV, _GOOD,
       '--predictor', 'dual_ann', '--observations', '5'),
    _c('eval_observations_text', 2, "--observations: invalid int value: 'ten'", _EV, _GOOD,
       '--observations', 'ten'),
    _c('eval_lead_time_negative', 2, '--lead-time must be > 0', _EV, _GOOD,
       '--lead-time', '-1'),
    _c('eval_both_protocols', 2, 'mutually exclusive', _EV, _GOOD, '--observations', '10',
       '--lead-time', '0.1'),
    _c('eval_strike_x_nan', 2, 'strike_x must be finite', _EV, _GOOD, '--strike-x', 'nan'),
    _c('eval_no_file', 2, 'the following arguments are required: file', _EV),
    # pp sim
    _c('sim_generate_n_0', 2, '--n must be >= 1', *_GEN, '--n', '0'),
    _c('sim_generate_fps_0', 2, '--fps must be > 0', *_GEN, '--n', '1', '--fps', '0'),
    _c('sim_generate_negative_noise', 2, '--noise-along must be >= 0', *_GEN, '--n', '1',
       '--noise-along', '-1'),
    _c('sim_generate_nan_noise', 2, '--noise-across must be >= 0', *_GEN, '--n', '1',
       '--noise-across', 'nan'),
    _c('sim_generate_out_is_folder', 2, '--out {d}: is a directory', 'sim', 'generate',
       '--n', '1', '--seed', '1', '--out', '{d}'),
    _c('sim_generate_missing_options', 2, 'required: --seed, --out', 'sim', 'generate',
       '--n', '1'),
    _c('sim_stats_n_0', 2, '--n must be > 0', 'sim', 'stats', '--n', '0'),
    _c('sim_stats_json_missing_folder', 2, '--json {d}/no/x.json', 'sim', 'stats', '--json',
       '{d}/no/x.json'),
    _c('sim_calibrate_missing_file', 2, 'nope.csv: no such file', 'sim', 'calibrate-real',
       '{d}/nope.csv'),
    # pp demo: refused before any node starts
    _c('demo_unknown_node', 2, "no node 'nosuchnode'", 'demo', '--set', 'nosuchnode.x=1'),
    _c('demo_unknown_predictor', 2, "unknown predictor 'nonexistent'", 'demo', '--set',
       'predictor.predictor=nonexistent'),
    _c('demo_set_without_value', 2, 'is not of the form node.param=value', 'demo', '--set',
       'predictor'),
    _c('demo_missing_graph', 2, 'nosuch.yaml', 'demo', '--graph', '{d}/nosuch.yaml'),
    _c('demo_malformed_graph', 2, 'bad.yaml: line 2, column 3', 'demo', '--graph',
       '{d}/bad.yaml'),
    _c('demo_balls_0', 2, '--balls 0: serve at least one ball', 'demo', '--balls', '0'),
    _c('demo_balls_negative', 2, '--balls -3', 'demo', '--balls', '-3'),
    _c('demo_set_ball_count', 2, '--set sim.n_balls: the demo serves --balls N', 'demo',
       '--set', 'sim.n_balls=0'),
    _c('demo_plot_missing_folder', 2, '--plot {d}/no/x.png', 'demo', '--plot',
       '{d}/no/x.png'),
    _c('demo_timeout_0', 2, '--timeout must be > 0', 'demo', '--timeout', '0'),
    _c('demo_json_missing_folder', 2, '--json {d}/no/x.json', 'demo', '--json',
       '{d}/no/x.json'),
    _c('demo_record_exists', 2, '--record {d}: already exists', 'demo', '--record', '{d}'),
    # pp bench
    _c('bench_unknown_option', 2, 'unrecognized arguments: --nosuch', 'bench', 'predict',
       '--nosuch'),
    _c('bench_unknown_benchmark', 2, "invalid choice: 'nosuch'", 'bench', 'nosuch'),
    _c('bench_n_0', 2, '--n must be > 0', 'bench', 'predict', '--n', '0'),
    _c('bench_hit_n_0', 2, '--n must be > 0', 'bench', 'hit', '--n', '0'),
    _c('bench_graph_bad_rate', 2, "--rates '169,x': 'x' is not a number", 'bench', 'graph',
       '--rates', '169,x'),
    _c('bench_graph_no_bag', 2, '--bag /nonexistent/pp_bag: no such bag directory', 'bench',
       'graph', '--bag', '/nonexistent/pp_bag'),
    _c('bench_identification_balls_0', 2, '--balls must be > 0', 'bench', 'identification',
       '--balls', '0'),
    _c('bench_identification_unknown_racket', 2, "invalid choice: 'shiny'", 'bench',
       'identification', '--racket', 'shiny'),
    _c('bench_racket_serves_negative', 2, '--serves must be >= 0, got -1', 'bench',
       'racket', '--serves', '-1'),
    _c('bench_unknown_predictor', 2, "--predictor 'nosuch': unknown predictor", 'bench',
       'predict', '--predictor', 'nosuch'),
    _c('bench_unknown_planner', 2, "--planner 'nosuch': unknown planner", 'bench',
       'racket', '--planner', 'nosuch'),
    _c('bench_racket_balls_per_target_2', 2, '--balls-per-target must be >= 4', 'bench',
       'racket', '--balls-per-target', '2'),
    _c('bench_bad_override', 2, "override 'bad' is not of the form", 'bench', 'e2e', '--set',
       'bad'),
    _c('bench_json_missing_folder', 2, '--json {d}/no/x.json', 'bench', 'sim', '--json',
       '{d}/no/x.json'),
    # pp train
    _c('train_unknown_model', 2, "invalid choice: 'nosuch'", 'train', 'nosuch'),
    _c('train_from_model_missing', 2, '--from-model {d}/nope.json: no such file', 'train',
       'dual-ann', '--from-model', '{d}/nope.json'),
    _c('train_from_model_malformed', 2, 'bad.json: line 1, column 2', 'train', 'dual-ann',
       '--from-model', '{d}/bad.json'),
    _c('train_test_seed', 2, '--seed 2001: training seeds are 1000-1999', 'train',
       'dual-ann', '--seed', '2001'),
    _c('train_racket_n_per_cell_0', 2, '--n-per-cell must be > 0', 'train', 'cascade-paper',
       '--n-per-cell', '0'),
    _c('train_distilled_n_per_cell', 2, '--n-per-cell: pp train cascade draws its own',
       'train', 'cascade', '--n-per-cell', '50'),
    _c('train_detector_steps_0', 2, '--steps 0: expected at least 1', 'train', 'detector',
       '--steps', '0'),
    _c('train_unknown_preset', 2, "--preset 'nosuch': unknown", 'train', 'dual-ann',
       '--preset', 'nosuch'),
    # pp bag
    _c('bag_info_missing', 2, 'nobag does not exist', 'bag', 'info', '{d}/nobag'),
    _c('bag_info_not_a_bag', 2, 'is not a bag', 'bag', 'info', '{d}'),
    _c('bag_export_missing', 2, 'nobag does not exist', 'bag', 'export', '{d}/nobag',
       '--out', '{d}/x.csv'),
    _c('bag_export_out_missing_folder', 2, '--out {d}/no/x.csv', 'bag', 'export', '{d}',
       '--out', '{d}/no/x.csv'),
    _c('bag_compare_missing', 2, 'nobag does not exist', 'bag', 'compare', '{d}/nobag',
       '{d}/nobag'),
    _c('bag_play_missing', 2, 'nobag does not exist', 'bag', 'play', '{d}/nobag'),
    _c('bag_play_rate_0', 2, 'rate: must be a finite number > 0', 'bag', 'play', '{d}/nobag',
       '--rate', '0'),
    _c('bag_info_json_missing_folder', 2, '--json {d}/no/x.json', 'bag', 'info', '{d}',
       '--json', '{d}/no/x.json'),
    _c('bag_reindex_missing', 2, 'nobag does not exist', 'bag', 'reindex', '{d}/nobag'),
    # pp launch
    _c('launch_missing_graph', 2, 'nosuch.yaml', 'launch', '{d}/nosuch.yaml', '--check'),
    _c('launch_malformed_graph', 2, 'bad.yaml: line 2, column 3', 'launch', '{d}/bad.yaml',
       '--check'),
    _c('launch_unknown_node', 2, "no node 'nosuchnode'", 'launch', 'graphs/demo.yaml',
       '--set', 'nosuchnode.x=1', '--check'),
    _c('launch_malformed_params_file', 2, 'bad.yaml: line 2, column 3', 'launch',
       'graphs/demo.yaml', '--params-file', '{d}/bad.yaml', '--check'),
    _c('launch_missing_rig', 2, 'norig.yaml: no such file', 'launch', 'graphs/demo.yaml',
       '--rig', '{d}/norig.yaml', '--check'),
    _c('launch_record_exists', 2, '--record {d}: exists already', 'launch',
       'graphs/demo.yaml', '--record', '{d}', '--check'),
    _c('launch_duration_0', 2, '--duration', 'launch', 'graphs/demo.yaml', '--duration',
       '0'),
    # pp detect, pp calibrate ball
    _c('detect_missing_folder', 2, '--images {d}/noimg: not a folder', 'detect', '--images',
       '{d}/noimg'),
    _c('detect_missing_video', 2, '--video {d}/nope.mp4: no such file', 'detect', '--video',
       '{d}/nope.mp4'),
    _c('calibrate_ball_missing_folder', 2, '--images {d}/noimg: not a folder', 'calibrate',
       'ball', '--images', '{d}/noimg', '--labels', '{d}/nolabels.csv', '--out',
       '{d}/ball.yaml'),
    # pp itself
    _c('unknown_command', 2, "invalid choice: 'nosuchcmd'", 'nosuchcmd'),
]


def make_fixtures(folder) -> Path:
    """Write the files the cases name into ``folder`` (created); returns it."""
    from pp_common.trajectory_io import read_trajectories, write_trajectories
    from pp_sim.dataset import GeneratorConfig, generate
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    generate(GeneratorConfig(n=2, seed=seeds.CLI_CASES_FLIGHTS), d / 'good.csv')
    good = read_trajectories(d / 'good.csv')
    (d / 'empty.csv').write_text('')
    (d / 'binary.csv').write_bytes(bytes(range(256)) * 4)
    (d / 'latin1.csv').write_bytes(f'{HEADER}0,0.1,1,2,\xe9\n'.encode('latin-1'))
    (d / 'malformed.csv').write_text('hello,world\n1,2,3\n')
    (d / 'bad_number.csv').write_text(f'{HEADER}0,0.0,1,2,3\n0,0.01,abc,0.1,0.3\n')
    (d / 'backwards.csv').write_text(f'{HEADER}7,0.02,1,2,3\n7,0.01,1,2,3\n')
    (d / 'header.csv').write_text(HEADER)
    (d / 'one.csv').write_text(f'{HEADER}3,0.0,2.5,0.0,0.3\n')
    (d / 'two.csv').write_text(f'{HEADER}4,0.0,2.5,0.0,0.3\n4,0.006,2.45,0.0,0.31\n')
    (d / 'no_bounce.csv').write_text(HEADER + ''.join(
        f'5,{0.006 * i:.3f},{2.5 - 0.05 * i:.3f},0.0,0.3\n' for i in range(6)))
    equal = [type(tr)(tr.traj_id, tr.t * 0.0 + tr.t[0], tr.p) for tr in good]
    write_trajectories(d / 'equal.csv', equal)
    dup = [type(tr)(tr.traj_id, tr.t.copy(), tr.p) for tr in good]
    dup[0].t[5] = dup[0].t[4]
    write_trajectories(d / 'duplicate.csv', dup)
    (d / 'bad.yaml').write_text('nodes: [\n  - {name: x\n')
    (d / 'bad.json').write_text('{not json\n')
    return d


def _argv(case: Case, folder) -> List[str]:
    return [a.replace('{d}', str(folder)) for a in case.argv]


def run_case(case: Case, folder, timeout: float = 60.0,
             env: Optional[Dict[str, str]] = None) -> Dict[str, object]:
    """Run one case in a subprocess; what it did and whether that is what the case asks
    (``ok``: the exit status, no traceback, and for an error exactly one line on stderr,
    containing ``expect``)."""
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, '-m', 'pp_bringup.cli', *_argv(case, folder)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, text=True, env=dict(env or os.environ))
    try:
        out, err = proc.communicate(timeout=timeout)
        code = proc.returncode
    except subprocess.TimeoutExpired:
        # a case that got past its checks (a started demo): SIGTERM stops its nodes
        proc.terminate()
        try:
            out, err = proc.communicate(timeout=60.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
        code = None
    lines = [ln for ln in err.splitlines() if ln.strip()]
    expect = case.expect.replace('{d}', str(folder))
    traceback = 'Traceback (most recent call last)' in out + err
    if case.code:
        matched = len(lines) == 1 and expect in lines[0]
    else:
        matched = expect in err
    return {'name': case.name, 'code': code, 'expected_code': case.code,
            'traceback': traceback, 'lines': len(lines), 'matched': matched,
            'ok': code == case.code and not traceback and matched,
            'seconds': time.monotonic() - t0, 'stdout': out[-2000:], 'stderr': err[-2000:]}


def run_cases(folder, cases: Sequence[Case] = CASES, timeout: float = 60.0
              ) -> Dict[str, object]:
    """Every case (fixtures written into ``folder``): ``{"cases", "tracebacks", "failed",
    "results"}``."""
    make_fixtures(folder)
    results = [run_case(c, folder, timeout) for c in cases]
    return {'cases': len(results), 'tracebacks': sum(r['traceback'] for r in results),
            'failed': [r['name'] for r in results if not r['ok']], 'results': results}
