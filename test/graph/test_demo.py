"""`pp demo` end to end (every node a real process over Fast DDS) and its per-ball report."""

import json
import math
import os
import subprocess
import sys

from pp_bringup.demo_report import ball_report
from pp_common.stamps import to_time
from pp_msgs.msg import BallState, PredictedTrajectory


def _state(t, p):
    m = BallState()
    m.header.stamp = to_time(t)
    m.position.x, m.position.y, m.position.z = p
    return m


def _flight():
    """Truth of a ball served from the far end, bouncing at x = 1.0, crossing x = 0.4."""
    out = []
    for k in range(200):
        t = k * 0.005
        x = 2.6 - 4.0 * t
        z = 0.02 + abs(x - 1.0) * 0.2
        out.append(_state(10.0 + t, (x, 0.1 * t, z)))
    return out


def test_ball_report_scores_fused_states_and_predictions_against_the_truth():
    truth = _flight()
    fused = [_state(10.0 + k * 0.006, (2.6 - 4.0 * k * 0.006 + 0.003, 0.1 * k * 0.006,
                                       0.02 + abs(1.6 - 4.0 * k * 0.006) * 0.2))
             for k in range(100)]
    pred = PredictedTrajectory()
    pred.predictor = 'physics/ekf'
    pred.observations_used = 12
    pred.strike_valid = True
    pred.strike_time = to_time(10.55)
    pred.strike_point.x, pred.strike_point.y, pred.strike_point.z = 0.4, 0.045 + 0.03, 0.14
    r = ball_report(truth, fused, [pred])
    assert r['fused'] == 100 and r['predictions'] == 1
    assert math.isclose(r['fused_error_mm'], 3.0, abs_tol=0.1)
    # the predicted hit against the truth at its time: at t = 0.55 s the ball is at
    # x = 0.4, y = 0.055, z = 0.14
    assert math.isclose(r['strike_error_10_mm'], 20.0, abs_tol=0.5)
    late = PredictedTrajectory(observations_used=10, strike_valid=True)
    late.strike_time = to_time(20.0)            # past the truth: not scored
    assert 'strike_error_10_mm' not in ball_report(truth, fused, [late])
    assert 'strike_error_30_mm' not in r and r['predictor'] == 'physics/ekf'
    assert ball_report(truth[:1], fused, [pred]) == {'fused': 100, 'predictions': 1}


def test_demo_runs_the_closed_loop_and_reports_each_ball(tmp_path):
    out = tmp_path / 'demo.json'
    # real time: the world waits for a camera that falls behind (sim.max_camera_lag), so a
    # loaded machine slows the run down instead of losing the ball
    res = subprocess.run([sys.executable, '-m', 'pp_bringup.cli', 'demo', '--balls', '3',
                          '--set', 'sim.seed=3', '--json', str(out),
                          '--log-dir', str(tmp_path / 'logs')],
                         capture_output=True, text=True, timeout=400, env=dict(os.environ))
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    result = json.loads(out.read_text())
    assert result['ok'] and result['balls'] == 3
    assert set(result['exit_codes']) == {'sim', 'cam_left', 'cam_right', 'cam_aux', 'rig',
                                         'fusion', 'predictor', 'planner', 'viz'}
    assert all(code == 0 for code in result['exit_codes'].values())
    assert sum(result['outcomes'].values()) == 3
    for ball in result['per_ball']:
        # every camera saw the ball, every state reached the monitor, fusion fused it
        assert ball['truth_missing'] == 0
        assert len(ball['frames_seen']) == 3 and min(ball['frames_seen'].values()) > 20
        assert ball['fused_states'] > 40 and ball['fused_error_mm'] < 5.0
    returned = [b for b in result['per_ball'] if b['outcome'] == 'returned']
    # the closed loop: the planner's goals reached the world, which executed them
    assert result['returned'] == len(returned) >= 1
    for ball in returned:
        assert ball['strike_error_mm'] < 60.0       # racket aimed at the ball
        assert ball['landing_error_mm'] < 600.0     # and it landed near the target
    assert result['topics']['ball/state']['published'] >= sum(
        b['fused_states'] for b in result['per_ball'])
    assert result['bag'] is None
    # world seconds per wall second over the run: the lockstep keeps it at most 1
    assert 0.02 < result['real_time_factor'] <= 1.05, result['real_time_factor']
    assert 'x real time' in res.stdout
    assert '| ball |' in res.stdout and 'node exit codes' in res.stdout
    assert res.stdout.count('  ball ') >= 3            # one live line per ball
    assert sorted(p.name for p in (tmp_path / 'logs').iterdir())


def test_demo_refuses_bad_arguments_in_one_line():
    for args, what in [(['--balls', '0'], '--balls 0'),
                       (['--set', 'nosuchnode.x=1'], 'nosuchnode')]:
        res = subprocess.run([sys.executable, '-m', 'pp_bringup.cli', 'demo'] + args,
                             capture_output=True, text=True, timeout=60, env=dict(os.environ))
        assert res.returncode == 2, res.stderr
        assert what in res.stderr and 'Traceback' not in res.stderr


def _processes_in_domain(domain: str):
    """Pids of processes whose environment names ROS domain `domain`."""
    out = []
    for d in os.listdir('/proc'):
        if not d.isdigit():
            continue
        try:
            env = open(f'/proc/{d}/environ', 'rb').read().split(b'\0')
        except OSError:
            continue
        if f'ROS_DOMAIN_ID={domain}'.encode() in env:
            out.append(int(d))
    return out


def test_sigterm_stops_the_demo_and_every_node_it_started(tmp_path):
    import re
    import signal
    proc = subprocess.Popen([sys.executable, '-m', 'pp_bringup.cli', 'demo', '--balls', '5',
                             '--log-dir', str(tmp_path / 'logs')], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    domain = None
    for line in proc.stdout:
        m = re.match(r'ROS_DOMAIN_ID=(\d+)', line)
        if m:
            domain = m.group(1)
            break
    assert domain is not None
    up = next((line for line in proc.stdout if 'the graph is up' in line), None)
    assert up is not None, 'the demo ended before its graph was up'
    assert len(_processes_in_domain(domain)) >= 5
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert 'Traceback' not in err and 'interrupted' in err
    assert _processes_in_domain(domain) == []        # every node stopped


def test_goal_verdict_and_camera_bookkeeping_of_a_ball():
    from pp_bringup.demo_report import (frames_seen, goal_report, live_line,
                                        published_detections, verdict_report)
    from pp_msgs.msg import BallDetection, RefereeResult, StrikeGoal
    truth = _flight()
    for m in truth:                     # 4 m/s toward the robot, 0.1 m/s to the left
        m.velocity.x, m.velocity.y = -4.0, 0.1
    goal = StrikeGoal(status=StrikeGoal.STATUS_OK, planner='physics')
    goal.hit_time = to_time(10.55)
    goal.hit_point.x, goal.hit_point.y, goal.hit_point.z = 0.4, 0.055 + 0.02, 0.14
    rejected = StrikeGoal(status=StrikeGoal.STATUS_NO_SOLUTION)
    g = goal_report(truth, [goal, rejected])
    assert g['goals'] == 2 and g['ok_goals'] == 1 and g['planner'] == 'physics'
    # the ball was at (0.4, 0.055, 0.14) at the hit time: the racket 20 mm off in y
    assert math.isclose(g['strike_error_mm'], 20.0, abs_tol=0.5)
    r = RefereeResult(outcome=RefereeResult.OUTCOME_RETURNED, detail='landed', hit=True,
                      landing_valid=True, target_valid=True, landing_error=0.07)
    r.target_point.x, r.landing_point.x, r.landing_point.y = 2.1, 2.1, 0.07
    v = verdict_report(r)
    assert v['outcome'] == 'returned' and math.isclose(v['landing_error_mm'], 70.0)
    assert v['target_point'] == [2.1, 0.0] and v['landing_point'] == [2.1, 0.07]
    missed = verdict_report(RefereeResult(outcome=RefereeResult.OUTCOME_NO_GOAL))
    assert 'target_point' not in missed and 'landing_point' not in missed
    assert verdict_report(RefereeResult())['outcome'] == 'unknown'
    line = live_line(3, {**g, **v, 'fused': 42})
    assert line.startswith('  ball 3: returned') and '[20 mm]' in line and '42 states' in line
    # the planner's racket identification, from its DiagnosticStatus values
    from pp_bringup.demo_report import racket_estimate
    est = racket_estimate({'enabled': 'True', 'k_e': '0.71', 'k_v': '0.5', 'k_e_slope': '-0.01',
                           'strikes_used': '12', 'k_w': 'x'})
    assert est['enabled'] and est['k_e'] == 0.71 and math.isnan(est['k_w'])
    line = live_line(3, {**g, **v, 'fused': 42, 'racket_estimate': est})
    assert 'racket k_e 0.710 k_v 0.500 slope -0.0100 (12 strikes)' in line
    off = live_line(3, {**g, **v, 'racket_estimate': dict(est, enabled=False)})
    assert 'racket k_e' not in off
    dets = []
    for i, (cam, found) in enumerate([('a', True), ('a', False), ('b', True), ('a', True)]):
        d = BallDetection(found=found, frame_index=10 + i)
        d.header.frame_id = cam
        d.header.stamp = to_time(10.0 + 0.01 * i)
        dets.append(d)
    assert frames_seen(dets, 10.0, 10.025) == {'a': 1, 'b': 1}
    # frame indices 10..13 of camera a: 4 published, 3 received
    assert published_detections(dets) == {'a': 4, 'b': 1}


def test_the_first_goal_lead_is_the_hit_time_less_the_first_ok_goals_arrival():
    from pp_bringup.demo_report import goal_report, summary_tables
    from pp_msgs.msg import StrikeGoal
    truth = _flight()
    goals = []
    for status, stamp, hit in ((StrikeGoal.STATUS_NO_SOLUTION, 10.20, 10.57),
                               (StrikeGoal.STATUS_OK, 10.30, 10.56),
                               (StrikeGoal.STATUS_OK, 10.40, 10.55)):
        goals.append(StrikeGoal(status=status))
        goals[-1].header.stamp, goals[-1].hit_time = to_time(stamp), to_time(hit)
    # the executed (last OK) goal's hit time less the world clock when the first OK came
    g = goal_report(truth, goals, [10.25, 10.31, 10.41])
    assert math.isclose(g['first_goal_lead_ms'], 240.0, abs_tol=1e-6)
    # without the arrival times: the stamp of the prediction it was planned from
    g = goal_report(truth, goals)
    assert math.isclose(g['first_goal_lead_ms'], 250.0, abs_tol=1e-6)
    assert 'first_goal_lead_ms' not in goal_report(truth, goals[:1])
    table = summary_tables({0: {**g, 'outcome': 'returned'}}, ['cam_a_optical'])
    assert '| first goal lead [ms] |' in table.splitlines()[0]
    assert '| 250 |' in table.splitlines()[2]
