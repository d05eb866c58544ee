"""A node's health as lab tools read it: the content of its 1 Hz diagnostics (no rclpy).

Every pp node says, once a second, what it has done and what went wrong, as a
``diagnostic_msgs/DiagnosticStatus`` on ``diagnostics`` (rqt_runtime_monitor and Foxglove's
diagnostics panel show it). A node describes itself by a :class:`Report` (what
``diagnostics()`` of the node returns: cumulative counters, its fault counts, latencies and
other values); :class:`Diagnostics` turns successive reports into a status: each counter's
rate over the last period, the fault counts, the level.

The level: ERROR when the node says so (``Report.error``), WARN when a fault was counted in
the last period or the node gives a warning (``Report.warning``), else OK; the message says
why in a few words.
"""

from dataclasses import dataclass, field
import math
from typing import List, Mapping, Optional, Tuple

#: DiagnosticStatus levels (diagnostic_msgs/DiagnosticStatus)
OK, WARN, ERROR, STALE = 0, 1, 2, 3
#: [s] the period of a node's diagnostics
PERIOD = 1.0


@dataclass
class Report:
    """What a node says of itself at one instant.

    Attributes:
        counts: cumulative counters (``frames``, ``published``, ...): the status shows each
            and its rate over the last period as ``<name>_rate_hz``.
        faults: bad input by kind, cumulative (a FaultLog's ``counts``).
        timing: cumulative (seconds, times) of a timed step by name (``detect``,
            ``plan``...): the status shows the mean over the last period as
            ``<name>_latency_ms`` (over the whole run at the first status).
        latency_ms: other latencies by name [ms], as the node measures them.
        values: other key-values (the identified racket, the predictor's name), shown as
            text.
        warning: a warning of the node's own (``no frame though a camera is matched``).
        error: an error of the node's own.
        hardware_id: what the status is about (a camera name), empty for the node itself.
    """

    counts: Mapping[str, float] = field(default_factory=dict)
    faults: Mapping[str, int] = field(default_factory=dict)
    timing: Mapping[str, Tuple[float, float]] = field(default_factory=dict)
    latency_ms: Mapping[str, float] = field(default_factory=dict)
    values: Mapping[str, object] = field(default_factory=dict)
    warning: str = ''
    error: str = ''
    hardware_id: str = ''


@dataclass(frozen=True)
class Status:
    """One DiagnosticStatus, in plain values."""

    level: int
    name: str
    message: str
    hardware_id: str
    values: Tuple[Tuple[str, str], ...]

    def value(self, key: str) -> Optional[str]:
        """The value of ``key``, or None."""
        for k, v in self.values:
            if k == key:
                return v
        return None


def _text(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return 'nan' if math.isnan(value) else f'{value:.6g}'
    return str(value)


class Diagnostics:
    """Successive reports of one node -> its statuses, with rates over each period."""

    def __init__(self, name: str) -> None:
        """``name``: the status name, the node's fully qualified name (``/fusion``)."""
        self.name = name
        self._last: Optional[tuple] = None    # (now, counts, faults, timing)

    def status(self, now: float, report: Report) -> Status:
        """The status of ``report`` taken at ``now`` [s, a steady clock]."""
        counts = {k: float(v) for k, v in report.counts.items()}
        faults = {k: int(v) for k, v in report.faults.items()}
        total = sum(faults.values())
        values: List[Tuple[str, str]] = []
        last = self._last
        dt = now - last[0] if last is not None else 0.0
        for key, n in counts.items():
            values.append((key, _text(int(n) if n == int(n) else n)))
            if last is not None and dt > 0.0:
                rate = (n - last[1].get(key, 0.0)) / dt
                values.append((f'{key}_rate_hz', f'{rate:.2f}'))
        before_t = last[3] if last is not None else {}
        timing = {k: (float(sec), float(n)) for k, (sec, n) in report.timing.items()}
        for key, (sec, n) in timing.items():
            sec0, n0 = before_t.get(key, (0.0, 0.0))
            mean = 1e3 * (sec - sec0) / (n - n0) if n > n0 else math.nan
            values.append((f'{key}_latency_ms', _text(mean)))
        for key, ms in report.latency_ms.items():
            values.append((f'{key}_latency_ms', _text(float(ms))))
        values.append(('faults', str(total)))
        values += [(f'faults.{k}', str(n)) for k, n in faults.items() if n]
        values += [(k, _text(v)) for k, v in report.values.items()]
        before = last[2] if last is not None else {}
        grown = [k for k, n in faults.items() if n > before.get(k, 0)]
        new_faults = total - sum(before.values())
        if report.error:
            level, message = ERROR, report.error
        elif report.warning:
            level, message = WARN, report.warning
        elif grown:
            level, message = WARN, f'{new_faults} bad input(s) in the last period ' \
                                   f'({", ".join(grown)})'
        else:
            level, message = OK, 'ok'
        self._last = (now, counts, faults, timing)
        return Status(level=level, name=self.name, message=message,
                      hardware_id=report.hardware_id, values=tuple(values))
