"""Start ROS 2 nodes as separate processes, watch them and stop them cleanly.

This is the process layer of the pp launcher and of the graph tests: each node runs in
its own Python interpreter (`python -m MODULE --ros-args ...`), as a user's launcher would
start it, in a session of its own (a Ctrl-C on the terminal reaches only the launcher,
which relays it). Its output goes to `LOG_DIR/NAME.log`, so that a node that dies can be
reported with the last lines it printed; with a `Console` the output also comes through a
pipe, teed to the log (in full) and to the console, each line prefixed `[name]`.

Stopping escalates: SIGINT (as Ctrl-C), after `timeout` SIGTERM, after `term_timeout`
SIGKILL. Nodes marked `stop_last` (the recorder, whose bag must be closed after the
last message of the others) get their SIGINT once every other node has exited. Each node
gets `PP_LAUNCHER_PID`, this process's pid: a node run by `pp_common.ros_node.run_node`
asks the kernel for SIGTERM when its parent dies (a launcher killed with SIGKILL leaves no
orphan).
"""

import logging
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, TextIO

from pp_common.node_args import ros_args

_LOG = logging.getLogger(__name__)

#: environment variable naming the pid of the process that started the node
LAUNCHER_PID = 'PP_LAUNCHER_PID'
#: the module of a node's warm spare process
STANDBY_MODULE = 'pp_bringup.standby'
#: ANSI colours of the console prefixes, one per node in start order
COLOURS = ('36', '33', '32', '35', '34', '31', '96', '93', '92', '95', '94', '91')


class NodeDied(RuntimeError):
    """A node process exited while the graph was expected to be running."""


@dataclass
class NodeSpec:
    """How to start one node process.

    `module` is a Python module with a `main()` (run as `python -m module`); `parameters`
    are set with `-p name:=value`; `params_files` are ROS 2 parameter YAML files;
    `remappings` are `from:=to` pairs; `namespace` is the node's namespace (`__ns`).
    The launcher's own fields: `respawn` a crashed node (non-zero exit) after
    `respawn_delay` seconds, at most `max_respawns` times, from a warm spare process if
    `standby` (pp_bringup.standby: the node's imports done, waiting); a `required` node
    that stays down stops the graph; `group` (`sim`: the simulated world); `stop_last`
    (stopped once every other node has exited); `origins` says where each parameter was
    set, for errors.
    """

    name: str
    module: str
    parameters: Dict[str, object] = field(default_factory=dict)
    params_files: List[str] = field(default_factory=list)
    remappings: Dict[str, str] = field(default_factory=dict)
    args: List[str] = field(default_factory=list)
    env: Dict[str, str] = field(default_factory=dict)
    namespace: str = ''
    respawn: bool = False
    respawn_delay: float = 1.0
    max_respawns: int = 3
    standby: bool = False
    required: bool = True
    group: str = ''
    stop_last: bool = False
    origins: Dict[str, str] = field(default_factory=dict)

    def ros_args(self) -> List[str]:
        """The `--ros-args ...` part of the command line."""
        return ros_args(self.name, self.parameters, self.namespace, self.params_files,
                        self.remappings)

    def command(self) -> List[str]:
        """The command line that starts this node."""
        return [sys.executable, '-m', self.module] + list(self.args) + self.ros_args()

    def standby_command(self) -> List[str]:
        """The command line of this node's warm spare (pp_bringup.standby): the node's
        own arguments, run once the launcher says so."""
        return [sys.executable, '-m', STANDBY_MODULE, self.module] + list(self.args) + \
            self.ros_args()

    @property
    def full_name(self) -> str:
        """`/namespace/name` as the ROS graph shows the node."""
        return f'{self.namespace.rstrip("/")}/{self.name}' if self.namespace else \
            f'/{self.name}'


class Console:
    """Node output on a terminal: each line prefixed `[name]`, in a colour per node.

    No colour when `stream` is not a TTY or `NO_COLOR` is set (no-color.org).
    """

    def __init__(self, stream: Optional[TextIO] = None, colour: Optional[bool] = None):
        self.stream = stream if stream is not None else sys.stdout
        if colour is None:
            colour = (not os.environ.get('NO_COLOR')
                      and hasattr(self.stream, 'isatty') and self.stream.isatty())
        self.colour = bool(colour)
        self._lock = threading.Lock()
        self._colours: Dict[str, str] = {}
        #: the stream could not be written any more (its lines are in the logs only)
        self.gone = False

    def prefix(self, name: str) -> str:
        """`[name] `, coloured when the console is."""
        if not self.colour:
            return f'[{name}] '
        code = self._colours.setdefault(name, COLOURS[len(self._colours) % len(COLOURS)])
        return f'\033[{code}m[{name}]\033[0m '

    def line(self, name: str, text: str) -> None:
        """Write one line of node `name`. A console that has gone (the terminal closed:
        SIGHUP, EIO; a closed pipe) is dropped: the logs keep every line, and the tee
        threads keep draining the nodes' pipes, so that no node blocks on its output."""
        with self._lock:
            if self.gone:
                return
            try:
                self.stream.write(self.prefix(name) + text.rstrip('\n') + '\n')
                self.stream.flush()
            except (OSError, ValueError):
                self.gone = True


@dataclass
class ManagedProcess:
    """One running node process and its log file."""

    spec: NodeSpec
    popen: subprocess.Popen
    log_path: Path
    reader: Optional[threading.Thread] = None
    respawns: int = 0
    #: the signal that ended it at stop (SIGINT, SIGTERM, SIGKILL), None if it had exited
    stopped_by: Optional[str] = None
    #: the warm spare (`spec.standby`), its output reader, and whether the last respawn
    #: came from it
    standby: Optional[subprocess.Popen] = None
    standby_reader: Optional[threading.Thread] = None
    warm: bool = False

    def tail(self, lines: int = 30) -> str:
        """The last lines the process printed."""
        if self.reader is not None and self.popen.poll() is not None:
            self.reader.join(2.0)
        try:
            text = self.log_path.read_text(errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.splitlines()[-lines:])


def _tee(pipe, log_path: Path, name: str, console: Console) -> None:
    """Copy a child's output, line by line, to its log file and the console."""
    with open(log_path, 'ab') as logf:
        for raw in iter(pipe.readline, b''):
            logf.write(raw)
            logf.flush()
            console.line(name, raw.decode('utf-8', errors='replace'))
    pipe.close()


class ProcessGroup:
    """A set of node processes started together and stopped together."""

    def __init__(self, log_dir: Path, env: Optional[Dict[str, str]] = None,
                 console: Optional[Console] = None):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ if env is None else env)
        self.console = console
        self.procs: List[ManagedProcess] = []

    def _spawn(self, spec: NodeSpec, log_path: Path, append: bool, standby: bool = False):
        command = spec.standby_command() if standby else spec.command()
        stdin = subprocess.PIPE if standby else subprocess.DEVNULL
        env = dict(self.env)
        env.update(spec.env)
        env.setdefault('PYTHONUNBUFFERED', '1')
        # the node asks the kernel for SIGTERM should this process die (pp_common.ros_node)
        env[LAUNCHER_PID] = str(os.getpid())
        if self.console is None:
            with open(log_path, 'ab' if append else 'wb') as logf:
                popen = subprocess.Popen(command, stdout=logf, stderr=subprocess.STDOUT,
                                         stdin=stdin, env=env, start_new_session=True)
            return popen, None
        if not append:
            log_path.write_bytes(b'')
        popen = subprocess.Popen(command, stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, stdin=stdin, env=env,
                                 start_new_session=True)
        reader = threading.Thread(target=_tee, args=(popen.stdout, log_path, spec.name,
                                                     self.console),
                                  name=f'tee-{spec.name}', daemon=True)
        reader.start()
        return popen, reader

    def start(self, spec: NodeSpec) -> ManagedProcess:
        """Start one node process."""
        log_path = self.log_dir / f'{spec.name}.log'
        popen, reader = self._spawn(spec, log_path, append=False)
        proc = ManagedProcess(spec, popen, log_path, reader)
        self.procs.append(proc)
        _LOG.info('started %s (pid %d)', spec.name, popen.pid)
        return proc

    def restart(self, proc: ManagedProcess) -> ManagedProcess:
        """Start an exited node again (its log continues in the same file): its warm
        spare made the node, if it has a live one (`proc.warm`), else a new process."""
        if proc.popen.poll() is None:
            raise RuntimeError(f'node {proc.spec.name!r} is still running')
        if proc.reader is not None:
            proc.reader.join(2.0)
        spare, proc.standby = proc.standby, None
        proc.warm = spare is not None and spare.poll() is None and _go(spare)
        if proc.warm:
            proc.popen, proc.reader = spare, proc.standby_reader
        else:
            if spare is not None:
                _end_standby(spare)
            proc.popen, proc.reader = self._spawn(proc.spec, proc.log_path, append=True)
        proc.standby_reader = None
        proc.respawns += 1
        return proc

    def start_standby(self, proc: ManagedProcess) -> subprocess.Popen:
        """Start the warm spare of a node (pp_bringup.standby), its output in the node's
        log; it waits for `restart` to make it the node."""
        if proc.standby is not None and proc.standby.poll() is None:
            raise RuntimeError(f'node {proc.spec.name!r} has a standby already')
        proc.standby, proc.standby_reader = self._spawn(proc.spec, proc.log_path,
                                                        append=True, standby=True)
        _LOG.info('standby of %s (pid %d)', proc.spec.name, proc.standby.pid)
        return proc.standby

    def stop_standbys(self) -> None:
        """End every waiting spare (end of its input, then SIGKILL after a second)."""
        spares = [p.standby for p in self.procs if p.standby is not None]
        for p in self.procs:
            p.standby = None
        for spare in spares:
            _end_standby(spare, wait=False)
        deadline = time.monotonic() + 1.0
        for spare in spares:
            try:
                spare.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                spare.kill()
                spare.wait()

    def check(self) -> None:
        """Raise NodeDied naming the first node that has exited."""
        for p in self.procs:
            rc = p.popen.poll()
            if rc is not None:
                raise NodeDied(
                    f'node {p.spec.name!r} ({p.spec.module}) exited with code {rc}; '
                    f'its last output ({p.log_path}):\n{p.tail()}')

    def running(self) -> List[str]:
        """Names of the nodes still running."""
        return [p.spec.name for p in self.procs if p.popen.poll() is None]

    def stop(self, timeout: float = 10.0, term_timeout: float = 3.0) -> Dict[str, int]:
        """Interrupt every node (SIGINT, like Ctrl-C); after `timeout` s terminate the
        stragglers (SIGTERM), after `term_timeout` s more kill them (SIGKILL).

        Nodes marked `stop_last` are interrupted once the others have exited. Returns the
        exit code of each node by name (negative: the signal that killed it).
        """
        self.stop_standbys()
        codes: Dict[str, int] = {}
        for last in (False, True):
            batch = [p for p in self.procs if p.spec.stop_last == last]
            codes.update(_stop_batch(batch, timeout, term_timeout))
        for p in self.procs:
            if p.reader is not None:
                p.reader.join(2.0)
        return {p.spec.name: codes[p.spec.name] for p in self.procs}


def _go(spare: subprocess.Popen) -> bool:
    """Tell a waiting spare to become its node; False if it is gone already."""
    try:
        spare.stdin.write(b'go\n')
        spare.stdin.close()
    except (OSError, ValueError):
        return False
    return True


def _end_standby(spare: subprocess.Popen, wait: bool = True) -> None:
    """End a spare that is not needed: the end of its input, and SIGTERM (it may be in
    its imports still); both end it quietly (code 0, or -15 before its handlers are set)."""
    try:
        spare.stdin.close()
    except (OSError, ValueError):
        pass
    if spare.poll() is None:
        try:
            spare.terminate()
        except ProcessLookupError:
            pass
    if wait:
        try:
            spare.wait(1.0)
        except subprocess.TimeoutExpired:
            spare.kill()
            spare.wait()


def _signal(proc: ManagedProcess, signum: int) -> None:
    """Send `signum` to the node's process group (its session), or the process."""
    try:
        os.killpg(proc.popen.pid, signum)
    except (ProcessLookupError, PermissionError):
        try:
            proc.popen.send_signal(signum)
        except ProcessLookupError:
            pass


def catches(pid: int, signum: int) -> bool:
    """Whether process `pid` has a handler for `signum` (its SigCgt mask in /proc)."""
    try:
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith('SigCgt:'):
                    return bool(int(line.split()[1], 16) >> (signum - 1) & 1)
    except (OSError, ValueError):
        pass
    return False


def _dump_stacks(proc: ManagedProcess) -> None:
    """A node that did not stop on SIGINT: its threads' Python stacks into its log
    (SIGUSR1, which pp_common.ros_node.run_node hands to faulthandler), if it catches SIGUSR1."""
    if proc.popen.poll() is None and catches(proc.popen.pid, signal.SIGUSR1):
        try:
            os.kill(proc.popen.pid, signal.SIGUSR1)
        except ProcessLookupError:
            return
        time.sleep(0.2)         # the dump before the SIGTERM that follows


def _stop_batch(batch: List[ManagedProcess], timeout: float,
                term_timeout: float) -> Dict[str, int]:
    steps = [(signal.SIGINT, timeout), (signal.SIGTERM, term_timeout),
             (signal.SIGKILL, 10.0)]
    left = [p for p in batch if p.popen.poll() is None]
    for signum, wait in steps:
        for p in left:
            if p.popen.poll() is None:
                if signum == signal.SIGTERM:
                    _dump_stacks(p)
                if signum != signal.SIGINT:
                    _LOG.warning('%s did not stop; sending %s (its stacks: %s)', p.spec.name,
                                 signal.Signals(signum).name, p.log_path)
                p.stopped_by = signal.Signals(signum).name
                _signal(p, signum)
        deadline = time.monotonic() + wait
        while left and time.monotonic() < deadline:
            left = [p for p in left if p.popen.poll() is None]
            if left:
                time.sleep(0.02)
        left = [p for p in left if p.popen.poll() is None]
        if not left:
            break
    return {p.spec.name: p.popen.wait() for p in batch}
