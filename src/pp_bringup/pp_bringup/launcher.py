"""The running loop behind `pp launch`: start a graph's node processes, watch them,
respawn the crashed ones their specs allow (from a warm spare process for `standby: true`,
pp_bringup.standby), stop them all on Ctrl-C (SIGINT), SIGTERM,
SIGHUP (the terminal closed) or the end of `duration`, and report each one's exit code.

The nodes run in the caller's environment, so in the user's ROS_DOMAIN_ID beside the
user's other ROS 2 processes. Output: each node's lines on the console prefixed
`[name]` (coloured on a terminal) and in full in `LOG_DIR/NAME.log`; the launcher's own
lines are prefixed `[pp launch]` and kept in `LOG_DIR/launch.log`.

Shutdown: SIGINT to every node, after `stop_timeout` SIGTERM to those still running,
after `term_timeout` more SIGKILL; the recorder (`stop_last`) gets its SIGINT once the
others have exited, so that its bag holds everything they published and is closed. The
stop is bounded: further signals meanwhile are ignored (a second Ctrl-C does not cut it
short), and no node outlives the launcher: the nodes started through `pp_common.ros_node.run_node`
get SIGTERM from the kernel should the launcher itself be killed (`PP_LAUNCHER_PID`).
"""

import datetime
import os
import signal
import time
from pathlib import Path
from typing import Dict, List, Optional

from pp_bringup.processes import Console, ManagedProcess, NodeSpec, ProcessGroup

#: [s] how often the loop looks at the children
POLL_PERIOD = 0.05
#: output lines of a crashed node shown in its report
TAIL_LINES = 15
#: [s] a node's warm spare (`standby: true`) is started this long after the node (its
#: imports would compete with the graph's start-up, or with the respawned node's)
STANDBY_DELAY = 3.0
#: the signals that stop the graph
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def default_log_dir() -> Path:
    """`$ROS_LOG_DIR`, else `$ROS_HOME/log`, else `~/.ros/log`, then
    `pp_launch_<date>-<time>_<pid>` (the place ROS 2 keeps its logs)."""
    base = os.environ.get('ROS_LOG_DIR') or os.path.join(
        os.environ.get('ROS_HOME') or os.path.join(os.path.expanduser('~'), '.ros'), 'log')
    stamp = datetime.datetime.now().strftime('%Y-%m-%d-%H-%M-%S')
    return Path(base) / f'pp_launch_{stamp}_{os.getpid()}'


class Launcher:
    """One run of a graph: `Launcher(specs, log_dir).run()` returns the exit status."""

    def __init__(self, specs: List[NodeSpec], log_dir: Path, stop_timeout: float = 5.0,
                 term_timeout: float = 3.0, console: Optional[Console] = None,
                 env: Optional[Dict[str, str]] = None):
        self.specs = list(specs)
        self.log_dir = Path(log_dir)
        self.stop_timeout = stop_timeout
        self.term_timeout = term_timeout
        self.console = console or Console()
        self.group = ProcessGroup(self.log_dir, env, self.console)
        self._log = open(self.log_dir / 'launch.log', 'a', encoding='utf-8')
        self._stop_reason: Optional[str] = None
        self.failed = False

    def say(self, text: str) -> None:
        """A line of the launcher's own, on the console and in launch.log."""
        for line in text.splitlines() or ['']:
            self.console.line('pp launch', line)
            self._log.write(line + '\n')
        self._log.flush()

    def _on_signal(self, signum, frame):
        if self._stop_reason is None:
            self._stop_reason = signal.Signals(signum).name

    def run(self, duration: Optional[float] = None) -> int:
        """Run until a signal, `duration` seconds, a required node down for good, or no
        node left; 0 if every node stopped cleanly, else 1."""
        previous = {s: signal.signal(s, self._on_signal) for s in STOP_SIGNALS}
        try:
            return self._run(duration)
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
            self._log.close()

    def _run(self, duration: Optional[float]) -> int:
        domain = os.environ.get('ROS_DOMAIN_ID', '0')
        self.say(f'{len(self.specs)} nodes, ROS_DOMAIN_ID={domain}; logs in {self.log_dir}')
        t0 = time.monotonic()
        for spec in self.specs:
            if self._stop_reason:
                break
            proc = self.group.start(spec)
            self.say(f'started {spec.full_name} ({spec.module}, pid {proc.popen.pid})')
        restart_at: Dict[int, float] = {}
        #: when to start each node's warm spare; a spare that failed is not tried again
        standby_at = {i: time.monotonic() + STANDBY_DELAY
                      for i, p in enumerate(self.group.procs) if p.spec.standby}
        done = set()
        while self._stop_reason is None:
            now = time.monotonic()
            if duration is not None and now - t0 >= duration:
                self._stop_reason = f'--duration {duration:g} s'
                break
            for i, proc in enumerate(self.group.procs):
                if i in done:
                    continue
                self._keep_standby(i, proc, standby_at, now)
                if i in restart_at:
                    if now >= restart_at[i]:
                        del restart_at[i]
                        self.group.restart(proc)
                        how = 'warm standby, ' if proc.warm else ''
                        self.say(f'{proc.spec.name}: restarted (respawn {proc.respawns} of '
                                 f'{proc.spec.max_respawns}, {how}pid {proc.popen.pid})')
                        if i in standby_at:
                            standby_at[i] = now + STANDBY_DELAY
                    continue
                rc = proc.popen.poll()
                if rc is None:
                    continue
                if rc != 0 and proc.spec.respawn and proc.respawns < proc.spec.max_respawns:
                    self._report_crash(proc, rc, f'respawning in {proc.spec.respawn_delay:g} s')
                    restart_at[i] = now + proc.spec.respawn_delay
                    continue
                done.add(i)
                self._report_exit(proc, rc)
            if len(done) == len(self.group.procs) and not restart_at:
                self._stop_reason = self._stop_reason or 'every node has exited'
            time.sleep(POLL_PERIOD)
        return self._shutdown()

    def _keep_standby(self, i: int, proc: ManagedProcess, standby_at: Dict[int, float],
                      now: float) -> None:
        """Start node `i`'s warm spare when due (none once its respawns are spent); a
        spare that exited by itself is reported and not started again."""
        spare = proc.standby
        if spare is not None:
            rc = spare.poll()
            if rc is not None:
                proc.standby = None
                standby_at.pop(i, None)
                self.say(f'{proc.spec.name}: its standby exited with code {rc} (its output '
                         f'in {proc.log_path}); respawns start cold')
            return
        if i in standby_at and now >= standby_at[i] and proc.popen.poll() is None:
            if proc.respawns >= proc.spec.max_respawns:
                del standby_at[i]
                return
            spare = self.group.start_standby(proc)
            self.say(f'{proc.spec.name}: standby started (pid {spare.pid})')

    def _report_crash(self, proc: ManagedProcess, rc: int, then: str) -> None:
        self.say(f'{proc.spec.name}: crashed with exit code {rc}; {then}; its last output '
                 f'({proc.log_path}):')
        for line in proc.tail(TAIL_LINES).splitlines():
            self.say(f'  | {line}')

    def _report_exit(self, proc: ManagedProcess, rc: int) -> None:
        if rc == 0:
            self.say(f'{proc.spec.name}: exited (code 0)')
            return
        gave_up = (f'gave up after {proc.respawns} respawns'
                   if proc.spec.respawn else 'no respawn')
        if proc.spec.required:
            self.failed = True
            self._stop_reason = self._stop_reason or f'required node {proc.spec.name} down'
            self._report_crash(proc, rc, f'{gave_up}; stopping the graph')
        else:
            self._report_crash(proc, rc, f'{gave_up}; not required, the graph goes on')

    def _shutdown(self) -> int:
        # a second Ctrl-C must not cut the bounded stop short
        for s in STOP_SIGNALS:
            signal.signal(s, signal.SIG_IGN)
        running = self.group.running()
        self.say(f'stopping ({self._stop_reason}): SIGINT to {len(running)} nodes, SIGTERM '
                 f'after {self.stop_timeout:g} s, SIGKILL after {self.term_timeout:g} s more')
        t0 = time.monotonic()
        stopped = set(running)
        codes = self.group.stop(self.stop_timeout, self.term_timeout)
        clean = not self.failed
        for proc in self.group.procs:
            name, rc = proc.spec.name, codes[proc.spec.name]
            how = ''
            if name in stopped:
                how = f' (on {proc.stopped_by})' if proc.stopped_by else ''
                clean = clean and rc == 0 and proc.stopped_by == 'SIGINT'
            self.say(f'  {name}: exit code {rc}{how}')
        self.say(f'stopped in {time.monotonic() - t0:.1f} s; '
                 f'{"clean" if clean else "NOT clean"}')
        return 0 if clean else 1
