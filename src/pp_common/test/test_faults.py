"""pp_common.faults: counts by kind, a throttle per kind, numpy warnings counted."""

import warnings

import numpy as np
import pytest

from pp_common.faults import BadInput, FaultLog


def test_counts_and_a_throttle_per_kind():
    log = FaultLog(['late', 'off_clock'], period=1.0)
    assert log.counts == {'late': 0, 'off_clock': 0} and log.due(0.0) == []
    log.add('late', 'late one')
    assert log.due(0.0) == ['late one (late: 1 so far)']
    log.add('late', 'late two')
    log.add('off_clock', 'far')
    assert log.due(0.5) == ['far (off_clock: 1 so far)']        # late told 0.5 s ago
    assert log.due(1.0) == ['late two (late: 2 so far)']
    assert log.due(5.0) == []                                   # nothing new
    err = log.refuse('new_kind', 'what')
    assert isinstance(err, BadInput) and isinstance(err, ValueError)
    assert err.kind == 'new_kind' and str(err) == 'what' and log.total == 4


def test_numpy_warnings_are_counted_not_printed():
    log = FaultLog(['numeric'])
    with warnings.catch_warnings():
        warnings.simplefilter('error')              # a warning shown would fail here
        with log.numeric('overflowing sum'):
            np.array([1e300]) * 1e300
            np.log(np.array([-1.0]))
    assert log.counts['numeric'] == 1
    assert 'overflowing sum: numpy warned 2 time(s)' in log.due(0.0)[0]
    with pytest.raises(ZeroDivisionError):
        with log.numeric('failing'):
            np.array([1e300]) * 1e300
            1 / 0
    assert log.counts['numeric'] == 2


def test_warn_due_logs_the_due_lines_as_warnings():
    class Logger:
        def __init__(self):
            self.lines = []

        def warning(self, line):
            self.lines.append(line)
    log, logger = FaultLog(['late'], period=1.0), Logger()
    log.add('late', 'late one')
    log.warn_due(logger, 0.0)
    log.add('late', 'late two')
    log.warn_due(logger, 0.5)                   # told 0.5 s ago: not yet
    assert logger.lines == ['late one (late: 1 so far)']
    log.warn_due(logger)                        # the steady clock, long past 1 s
    assert logger.lines[-1] == 'late two (late: 2 so far)'
