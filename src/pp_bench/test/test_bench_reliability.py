"""The report of `pp bench reliability`: its tables and the targets a report misses, for
the load, signal and fault sections (the fuzz, safety and cli sections: test_fuzz_nodes)."""

from pp_bench.load_run import format_load
from pp_bench.reliability import (DETECTOR_RECOVERY_S, format_faults, format_signals,
                                  missed_targets)


def signal_row(left=0, readable=True):
    return {'children_left': left, 'seconds': 1.5, 'bag_readable': readable,
            'messages': 100, 'summary': True, 'traceback': False}


def doc(lost=0, left=0, readable=True, survived=True, recovery=1.2):
    return {
        'load': {'minutes': 0.25, 'cameras': 3, 'fps': 200.0, 'wall_s': 60.0,
                 'lost_reliable': lost,
                 'topics': {'/ball/state': {'published': 10, 'received': 10,
                                            'probe_received': 10, 'recorded': 10 - lost,
                                            'reliable': True}},
                 'latency_ms': {'/ball/state': {'n': 10, 'p50': 1.0, 'p90': 2.0, 'p99': 3.0,
                                                'max': 4.0}},
                 'rss_mb': {'fusion': {'start': 80.0, 'end': 81.0}}, 'rss_growth_mb': 1.0},
        'signals': {'SIGINT': signal_row(), 'SIGHUP': signal_row(left, readable)},
        'faults': {'detector_killed': {'survived': survived, 'recovery_s': recovery,
                                       'lost': 5},
                   'recorder_killed': {'survived': True, 'recovery_s': 0.3, 'lost': 3}},
    }


def test_a_clean_report_misses_nothing():
    assert missed_targets(doc()) == []


def test_each_miss_is_named():
    assert missed_targets(doc(lost=2)) == ['load: 2 messages lost on reliable topics']
    assert missed_targets(doc(left=3)) == [
        'signals SIGHUP: 3 children left, bag readable: True']
    assert missed_targets(doc(readable=False))[0].endswith('bag readable: False')
    assert missed_targets(doc(survived=False)) == ['faults detector_killed: not survived']
    slow = missed_targets(doc(recovery=DETECTOR_RECOVERY_S + 0.5))
    assert slow == ['faults detector_killed: back to tracking in 2.5 s (target 2 s)']
    assert missed_targets(doc(recovery=None))[0].startswith('faults detector_killed: back')


def test_the_tables():
    d = doc()
    load = format_load(d['load'])
    assert '| /ball/state | yes | 10 | 10 | 10 | 10 |' in load
    assert '| fusion | 80.0 | 81.0 |' in load and 'largest RSS growth: 1.0 MB' in load
    sig = format_signals(d['signals'], {'SIGTERM': signal_row()})
    assert '| pp launch | SIGHUP | 0 | 1.5 | yes | 100 | yes | no |' in sig
    assert '| pp demo | SIGTERM |' in sig
    assert '| recorder_killed | yes | 0.30 | 3 |' in format_faults(d['faults'])
