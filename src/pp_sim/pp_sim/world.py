"""The simulated world over time: balls served one after another, strike goals executed, judged.

Time is passed in (`advance(t)`, `receive(goal, t)`), never read: the sim node drives it from
its clock, tests and tools drive it as fast as they like. Each served ball's true flight is
computed when it is launched; the strike goal held for it is executed when the world reaches
its hit time (the racket at the goal's pose and velocity, the ball's own racket coefficients),
and the flight after the hit replaces the rest of the incoming one. Truth samples come out
at `truth_rate` on a fixed grid of world time.

Goals (pp_msgs/StrikeGoal's re-planning rule, with the time each goal is received):

* a goal is for the ball in play when its trajectory id is that ball's (or, with
  `adopt_goal_ids`, an id first seen while that ball is in play: the vision's ids are its
  own); others are not in play;
* a goal whose `goal_id` is not above the newest one seen for its ball is stale: ignored;
* an OK goal received by its deadline (and before its hit time) replaces the held one; one
  received after its deadline is late and changes nothing;
* a cancelled goal is never executed; received before the held goal's deadline it withdraws
  that goal (the driver has not committed to it yet), after that it changes nothing;
* a goal of any other status (a rejected re-plan: rejected, no solution, too late) is never
  executed and replaces nothing: the held OK goal stays held (until a newer OK goal, a
  cancel or its deadline). With no goal held it is kept as the reason.

A ball without an executed goal gets a verdict that says why: `no_goal` with "no goal",
"cancelled ..." or the status of the last goal, or `missed` with "goal for ball N arrived
X s after its deadline" when the only goals came late.
"""

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

from pp_sim.flight_samples import sample_truth
from pp_sim.launcher import Launcher, LauncherConfig, Serve
from pp_sim.referee import (judge_incoming, judge_strike, OUTCOME_MISSED, OUTCOME_NO_GOAL,
                            StrikeCommand, Verdict)

_LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class WorldConfig:
    """Timing of the served balls and the truth output."""

    truth_rate: float = 1000.0          #: truth samples per second of world time [Hz]
    first_serve: float = 0.5            #: world time of the first launch [s]
    pause: float = 0.8                  #: dead time between one ball's end and the next [s]
    n_balls: int = 0                    #: balls to serve; 0 = no limit
    #: the serves, with each ball's coefficients (its racket's too: LauncherConfig)
    launcher: LauncherConfig = field(default_factory=LauncherConfig)
    #: goals name the ball by the vision's trajectory id, which need not be the world's
    #: (a ball the cameras missed, a track split in two): when true, the first goal of an
    #: unknown id is taken for the ball then in play, as a robot driver that knows no ids
    #: would, unless its hit time (a goal without a strike: its deadline) is before that
    #: ball's launch; false: ids must match
    adopt_goal_ids: bool = False


@dataclass
class TruthSample:
    """The true ball state at one instant of world time."""

    t: float
    traj_id: int
    p: np.ndarray
    v: np.ndarray
    w: np.ndarray


GOAL_OK = 'ok'                   #: a goal to execute
GOAL_CANCELLED = 'cancelled'     #: withdraws the earlier goals of its ball

#: what :meth:`World.receive` did with a goal
ACCEPTED = 'accepted'            #: held, to be executed at its hit time
WITHDRAWN = 'withdrawn'          #: a cancel; the held goal was dropped
RECORDED = 'recorded'            #: not executable, nothing held: kept as the reason
KEPT = 'kept'                    #: a rejected re-plan; the held OK goal stays held
LATE = 'late'                    #: received after its deadline (or the held goal's)
STALE = 'stale'                  #: goal_id not newer than the newest seen for the ball
NOT_IN_PLAY = 'not_in_play'      #: no such ball in play, or it was already struck


@dataclass(frozen=True)
class Goal:
    """A strike goal as the world sees it (the fields of pp_msgs/StrikeGoal that matter).

    ``status`` is GOAL_OK, GOAL_CANCELLED or another status name (e.g.
    'rejected_workspace'); ``command`` the strike to execute, for GOAL_OK only;
    ``deadline`` [s] the world time by which it must be received.
    """

    traj_id: int
    goal_id: int
    status: str
    deadline: float
    command: Optional[StrikeCommand] = None
    reason: str = ''

    def __post_init__(self) -> None:
        if self.status == GOAL_OK and self.command is None:
            raise ValueError('command: an OK goal needs a strike command')
        if self.status != GOAL_OK and self.command is not None:
            raise ValueError(f'command: a {self.status} goal is never executed, give None')
        if math.isnan(self.deadline):
            raise ValueError('deadline must be a number')


@dataclass
class ActiveBall:
    """A ball in play: its serve, launch time, the flight being followed, its goals."""

    traj_id: int
    serve: Serve
    t_launch: float
    flight: object                      #: pp_physics Trajectory in world time
    goal: Optional[Goal] = None         #: the goal held for execution
    newest_goal_id: int = -1            #: highest goal_id seen for this ball
    miss: Optional[Verdict] = None      #: why nothing is held (the last goal's story)
    struck: bool = False
    verdict: Optional[Verdict] = None

    @property
    def command(self) -> Optional[StrikeCommand]:
        """The strike to execute at its hit time, or None."""
        return None if self.goal is None else self.goal.command

    @property
    def t_end(self) -> float:
        return float(self.flight.t[-1])


class World:
    """Serves balls and produces truth samples and verdicts as world time advances."""

    def __init__(self, config: WorldConfig = WorldConfig(), seed: int = 0):
        self.config = config
        self.launcher = Launcher(config.launcher, seed=seed)
        self.t = 0.0
        self._tick = 0
        self.ball: Optional[ActiveBall] = None
        self.next_launch = config.first_serve
        self.served = 0
        self.verdicts: List[Verdict] = []
        self._adopted: Dict[int, int] = {}     # goal trajectory id -> world ball id

    @property
    def done(self) -> bool:
        """True when n_balls were served and the last one is judged."""
        n = self.config.n_balls
        return n > 0 and self.served >= n and self.ball is None

    def receive(self, goal: Goal, t_received: Optional[float] = None) -> str:
        """Take a strike goal received at world time `t_received` (default: now).

        Returns what was done with it (ACCEPTED, WITHDRAWN, KEPT, RECORDED, LATE, STALE,
        NOT_IN_PLAY); the rules are in the module docstring.
        """
        t_rx = self.t if t_received is None else float(t_received)
        b = self.ball
        if b is None or b.struck or self._ball_of(goal) != b.traj_id:
            return NOT_IN_PLAY
        goal = dataclasses.replace(goal, traj_id=b.traj_id)
        if goal.goal_id <= b.newest_goal_id:
            return STALE
        b.newest_goal_id = goal.goal_id
        if goal.status == GOAL_OK:
            late = t_rx - min(goal.deadline, goal.command.t)
            if late > 0.0:
                if b.goal is None:
                    what = 'deadline' if goal.deadline <= goal.command.t else 'hit time'
                    b.miss = Verdict(OUTCOME_MISSED, f'goal for ball {goal.traj_id} arrived '
                                     f'{late:.3f} s after its {what}', math.nan)
                return LATE
            b.goal, b.miss = goal, None
            return ACCEPTED
        if goal.status == GOAL_CANCELLED:
            detail = f'cancelled (goal {goal.goal_id}{": " + goal.reason if goal.reason else ""})'
        else:
            detail = (f'goal {goal.goal_id} not executed: {goal.status}'
                      f'{" (" + goal.reason + ")" if goal.reason else ""}')
        if b.goal is not None:
            if goal.status != GOAL_CANCELLED:
                return KEPT          # a rejected re-plan voids no executable goal
            if t_rx > b.goal.deadline:
                return LATE
            b.goal = None
            b.miss = Verdict(OUTCOME_NO_GOAL, detail, math.nan)
            return WITHDRAWN
        b.miss = Verdict(OUTCOME_NO_GOAL, detail, math.nan)
        return RECORDED

    def _ball_of(self, goal: Goal) -> int:
        """The world ball id a goal is for (its own id unless `adopt_goal_ids`)."""
        if not self.config.adopt_goal_ids:
            return goal.traj_id
        tid = self._adopted.get(goal.traj_id)
        b = self.ball
        when = goal.command.t if goal.command is not None else goal.deadline
        if tid is None and b is not None and when >= b.t_launch:
            tid = self._adopted[goal.traj_id] = b.traj_id
            while len(self._adopted) > 1000:
                self._adopted.pop(next(iter(self._adopted)))
        return -1 if tid is None else tid

    def command(self, traj_id: int, command: StrikeCommand) -> bool:
        """Hold `command` for ball `traj_id` now, as a new OK goal due by its hit time.

        Returns False (and ignores it) if that ball is not in play, was already struck, or
        the hit time has already passed.
        """
        b = self.ball
        if b is None or b.traj_id != traj_id:
            return False
        goal = Goal(traj_id, b.newest_goal_id + 1, GOAL_OK, command.t, command)
        return self.receive(goal) == ACCEPTED

    def advance(self, t: float):
        """Advance world time to `t`; returns (truth samples, verdicts) produced on the way."""
        if t < self.t:
            raise ValueError(f'world time cannot go back ({t} < {self.t})')
        samples: List[TruthSample] = []
        verdicts: List[Verdict] = []
        dt = 1.0 / self.config.truth_rate
        while (self._tick + 1) * dt <= t + 1e-12:
            self._tick += 1
            now = self._tick * dt
            self._update(now, verdicts)
            b = self.ball
            if b is not None and now <= b.t_end:
                p, v, w = sample_truth(b.flight, np.array([now]))
                samples.append(TruthSample(now, b.traj_id, p[0], v[0], w[0]))
        self.t = t
        self.verdicts += verdicts
        return samples, verdicts

    def _update(self, now: float, verdicts: List[Verdict]):
        b = self.ball
        if b is None:
            n = self.config.n_balls
            if now >= self.next_launch and (n == 0 or self.served < n):
                self._launch(now)
            return
        if b.command is not None and not b.struck and now >= b.command.t:
            self._strike(b)
        if now > b.t_end or (b.verdict is not None and now >= b.verdict.t):
            verdict = b.verdict or self._unstruck_verdict(b)
            verdict.traj_id = b.traj_id
            verdicts.append(verdict)
            _LOG.info('ball %d: %s (%s)', b.traj_id, verdict.outcome_name, verdict.detail)
            self.ball = None
            self.next_launch = now + self.config.pause

    def _launch(self, now: float):
        serve = self.launcher.serve()
        tr = serve.trajectory
        flight = type(tr)(tr.t + now, tr.p, tr.v, tr.w,
                          [dataclasses.replace(e, t=e.t + now) for e in tr.events])
        self.ball = ActiveBall(self.served, serve, now, flight)
        self.served += 1
        fault = judge_incoming(tr, serve.table)
        if fault is not None:
            fault.t += now
            self.ball.verdict = fault

    def _strike(self, b: ActiveBall):
        b.struck = True
        verdict, ret = judge_strike(b.flight, b.command, b.serve.ball, b.serve.table,
                                    b.serve.racket)
        b.verdict = verdict
        verdict.goal_id = b.goal.goal_id
        if ret is not None:
            keep = b.flight.t < b.command.t
            b.flight = type(ret)(np.concatenate([b.flight.t[keep], ret.t]),
                                 np.concatenate([b.flight.p[keep], ret.p]),
                                 np.concatenate([b.flight.v[keep], ret.v]),
                                 np.concatenate([b.flight.w[keep], ret.w]), ret.events)
            verdict.t = min(verdict.t, b.t_end)
        else:
            verdict.t = b.t_end

    def _unstruck_verdict(self, b: ActiveBall) -> Verdict:
        if b.command is not None:
            return Verdict(OUTCOME_MISSED, 'hit time never reached', b.t_end,
                           goal_id=b.goal.goal_id)
        if b.miss is not None:
            return dataclasses.replace(b.miss, t=b.t_end)
        return Verdict(OUTCOME_NO_GOAL, 'no goal', b.t_end)

    def serve_info(self) -> Dict[str, object]:
        """Description of the ball in play (empty when none)."""
        return {} if self.ball is None else dict(self.ball.serve.info(),
                                                 traj_id=self.ball.traj_id,
                                                 t_launch=self.ball.t_launch)
