"""The planner node's racket identification (no rclpy): the estimator, the strikes it
observes, its file and what the node publishes of it.

:class:`Identification` holds a pp_racket.racket_model.RacketModelEstimator and the
pp_racket.strike_observer.StrikeObserver that feeds it: the planner core hands it every
STATUS_OK goal (:meth:`Identification.on_goal`) and every cancel, the node every fused
ball state; :meth:`Identification.poll` ends the strikes whose return has been seen.
While ``enabled``, :meth:`Identification.planner_config` is the planners' configuration
with the identified racket (else the nominal one), and strikes update the estimate; while
not, strikes are neither observed nor used. ``path`` names the file the estimate is read
from at start (a missing one: the nominal racket; a malformed one: ValueError) and saved
to by :meth:`Identification.save` (the node calls it at shutdown; only an estimate that
moved since, by a strike or a reset, is written).
"""

import os
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from pp_racket.base import PlannerConfig
from pp_racket.racket_model import RacketModelEstimator
from pp_racket.strike_observer import strike_of_plan, StrikeObserver, StrikeOutcome

#: the name of the node's DiagnosticStatus
STATUS_NAME = 'planner: racket identification'


class Identification:
    """See the module doc. ``options``: RacketModelEstimator's."""

    def __init__(self, config: PlannerConfig, enabled: bool = True, path: str = '',
                 **options) -> None:
        self.config = config
        self.estimator = RacketModelEstimator(config, **options)
        self.observer = StrikeObserver(self.estimator, config.ball)
        self.enabled = bool(enabled)
        self.path = os.path.expanduser(str(path)) if path else ''
        self.last: Optional[StrikeOutcome] = None
        #: whether the estimate moved (a strike used, a reset) since it was read
        self.changed = False
        self.loaded = self._load()

    def _load(self) -> str:
        """What start-up found (a line for the log); ValueError for a malformed file."""
        if not self.path:
            return 'no identification file: starting from the nominal racket'
        if not Path(self.path).exists():
            return f'no identified racket at {self.path} yet: starting from the nominal one'
        self.estimator.load(self.path)
        return f'identified racket read from {self.path}: {self.describe()}'

    def describe(self) -> str:
        """The estimate in one line."""
        s = self.estimator.summary()
        c, sd = s['coefficients'], s['sd']
        return (f'k_e {c["k_e"]:.3f} +- {sd["k_e"]:.3f}, k_e_slope {c["k_e_slope"]:+.4f} +- '
                f'{sd["k_e_slope"]:.4f} s/m, k_v {c["k_v"]:.3f} +- {sd["k_v"]:.3f} '
                f'({s["observations_used"]} strikes used, {s["observations_refused"]} '
                'refused)')

    def planner_config(self) -> PlannerConfig:
        """The configuration the planners plan with."""
        return self.estimator.planner_config() if self.enabled else self.config

    def on_goal(self, trajectory_id: int, goal_id: int, request, plan, racket) -> None:
        """A STATUS_OK goal sent (it stands for its ball until the next); `racket` is the
        one its planner assumed."""
        if self.enabled:
            self.observer.on_goal(strike_of_plan(trajectory_id, goal_id, request, plan, racket,
                                                 self.config.ball))

    def on_cancel(self, trajectory_id: int) -> None:
        """The ball's goal was withdrawn."""
        self.observer.on_cancel(trajectory_id)

    def on_state(self, t: float, position) -> None:
        """A fused ball position [m] at time t [s] (the node's clock)."""
        if self.enabled:
            self.observer.on_state(t, position)

    def poll(self, now: float) -> List[StrikeOutcome]:
        """The strikes ended by ``now``; the estimate moves with the ones used."""
        out = self.observer.poll(now)
        for o in out:
            self.changed |= o.used
            self.last = o
        return out

    def reset(self) -> None:
        """Back to the nominal racket (the strikes pending are kept)."""
        self.estimator.reset()
        self.changed = True

    def save(self) -> Optional[str]:
        """Write the estimate to ``path`` if it moved since it was read (None when there is
        no path or nothing to save: a node built and destroyed writes nothing)."""
        if not self.path or not self.changed:
            return None
        path = str(self.estimator.save(self.path))
        self.changed = False
        return path

    def status(self) -> Tuple[str, List[Tuple[str, str]]]:
        """(message, key-value pairs) of the node's DiagnosticStatus."""
        s = self.estimator.summary()
        values: Dict[str, object] = {'enabled': self.enabled}
        for k, v in s['coefficients'].items():
            values[k] = f'{v:.6g}'
            values[f'{k}_sd'] = f'{s["sd"][k]:.3g}'
        for k, v in s['nominal'].items():
            values[f'nominal_{k}'] = f'{v:.6g}'
        values.update(strikes_used=s['observations_used'],
                      strikes_refused=s['observations_refused'],
                      strikes_pending=self.observer.pending,
                      last_reason=self.last.reason if self.last else '',
                      file=self.path)
        for k, v in s['refused_by_reason'].items():
            values[f'refused_{k.replace(" ", "_")}'] = v
        message = self.describe() if self.enabled else 'off: the nominal racket'
        return message, [(k, str(v)) for k, v in values.items()]
