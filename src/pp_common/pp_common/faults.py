"""Bad input counted by kind, for the cores and their nodes (no rclpy).

A core that meets bad input counts it in a :class:`FaultLog` under a kind (``'late'``,
``'out_of_order'``, ...) with a message saying what was wrong, and either drops it and goes
on or raises the :class:`BadInput` that :meth:`FaultLog.refuse` returns. The node logs
:meth:`FaultLog.due` after each message: one line per kind whose count grew, at most once
per ``period`` of the time it passes in (a throttle per kind, so that one frequent kind
never hides another), each with the running count. ``counts`` is what the node's periodic
report shows. :meth:`FaultLog.numeric` turns numpy's floating-point warnings (overflow,
invalid values) inside a block into one count of kind ``numeric`` instead of lines on stderr.
"""

from contextlib import contextmanager
import time
from typing import Dict, Iterable, Iterator, List, Optional
import warnings


class BadInput(ValueError):
    """An input refused; ``kind`` names the counter it went to."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


class FaultLog:
    """Counts of bad input by kind, the latest message of each, and a throttle per kind."""

    def __init__(self, kinds: Iterable[str], period: float = 1.0) -> None:
        """Count the ``kinds`` (listed at 0 from the start; others are added as they come);
        :meth:`due` repeats a kind at most once per ``period`` [s]."""
        self.counts: Dict[str, int] = dict.fromkeys(kinds, 0)
        self.period = float(period)
        self._latest: Dict[str, str] = {}
        self._told: Dict[str, int] = {}
        self._told_at: Dict[str, float] = {}

    @property
    def total(self) -> int:
        """Bad inputs of every kind so far."""
        return sum(self.counts.values())

    def add(self, kind: str, message: str, n: int = 1) -> None:
        """Count ``n`` bad inputs of ``kind``; ``message`` says what the latest was."""
        self.counts[kind] = self.counts.get(kind, 0) + n
        self._latest[kind] = message

    def refuse(self, kind: str, message: str) -> BadInput:
        """Count one refused input of ``kind`` and return the BadInput to raise."""
        self.add(kind, message)
        return BadInput(kind, message)

    @contextmanager
    def numeric(self, what: str) -> Iterator[None]:
        """Count numpy's RuntimeWarnings raised inside the block as one ``numeric`` fault
        (``what`` names the computation); other warnings are shown as usual."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always', RuntimeWarning)
            try:
                yield
            finally:
                runtime = [w for w in caught if issubclass(w.category, RuntimeWarning)]
                if runtime:
                    self.add('numeric', f'{what}: numpy warned {len(runtime)} time(s), '
                             f'first: {runtime[0].message}')
        for w in caught:
            if not issubclass(w.category, RuntimeWarning):
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)

    def warn_due(self, logger, now: Optional[float] = None) -> None:
        """Each line :meth:`due` at ``now`` (default: ``time.monotonic()``) as a warning of
        ``logger`` (a node's rclpy logger, or any with ``warning``)."""
        for line in self.due(time.monotonic() if now is None else now):
            logger.warning(line)

    def due(self, now: float) -> List[str]:
        """The warning lines due at ``now`` [s, any steady clock]: for each kind counted
        since its last line and not told within ``period``, its latest message and count."""
        lines = []
        for kind, n in self.counts.items():
            if n == self._told.get(kind, 0):
                continue
            if now - self._told_at.get(kind, -float('inf')) < self.period:
                continue
            lines.append(f'{self._latest.get(kind, kind)} ({kind}: {n} so far)')
            self._told[kind] = n
            self._told_at[kind] = now
        return lines
