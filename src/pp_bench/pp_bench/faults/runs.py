"""One run of a graph under test for the fault and signal cases: its processes marked in
their environment (so that none outlives the case unnoticed), its recording's summary as the
independent mcap reader sees it, the `pp launch` and `pp demo` command lines.
"""

import os
import re
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

from pp_common.domains import claim_domain_id

#: environment variable that marks every process of one run (inherited by its children)
MARK = 'PP_FAULTS_RUN'
#: the signals `signals()` sends
SIGNALS = ('SIGINT', 'SIGTERM', 'SIGHUP')
#: [s] from SIGINT to SIGTERM to the nodes (`pp launch --stop-timeout`)
STOP_TIMEOUT = 5.0
#: [s] the longest a stop may take: SIGINT, SIGTERM after STOP_TIMEOUT, SIGKILL 3 s later,
#: for the nodes and then for the recorder (stopped last), and slack for a loaded machine
STOP_BOUND = 2 * (STOP_TIMEOUT + 3.0) + 10.0


def run_env(token: str) -> Dict[str, str]:
    """The environment of a run: a private ROS domain, loopback discovery, the marker."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(claim_domain_id())
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    env[MARK] = token
    return env


def marked_processes(token: str) -> List[int]:
    """Live (not zombie) processes whose environment carries `MARK=token`."""
    needle = f'{MARK}={token}'.encode()
    out = []
    for name in os.listdir('/proc'):
        if not name.isdigit():
            continue
        try:
            with open(f'/proc/{name}/environ', 'rb') as f:
                if needle not in f.read().split(b'\0'):
                    continue
            with open(f'/proc/{name}/stat', 'rb') as f:
                state = f.read().rsplit(b')', 1)[1].split()[0]
        except OSError:                 # gone meanwhile, or not ours
            continue
        if state not in (b'Z', b'X'):
            out.append(int(name))
    return out


def kill_marked(token: str) -> int:
    """SIGKILL every live process of the run; how many there were."""
    pids = marked_processes(token)
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    return len(pids)


def bag_summary(bag: Path) -> Tuple[bool, int, Dict[str, int]]:
    """(closed and readable, messages read, messages per topic) of a bag directory, read
    with the `mcap` package (not pp's reader): closed means metadata.yaml and the MCAP
    summary are there and the summary's count equals what was read."""
    from mcap.reader import make_reader
    files = sorted(Path(bag).glob('*.mcap'))
    if not files:
        return False, 0, {}
    per_topic: Dict[str, int] = {}
    try:
        with open(files[0], 'rb') as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            for _, channel, _ in reader.iter_messages(log_time_order=False):
                per_topic[channel.topic] = per_topic.get(channel.topic, 0) + 1
    except Exception:                   # noqa: BLE001 (any reader error: not readable)
        return False, sum(per_topic.values()), per_topic
    n = sum(per_topic.values())
    closed = (summary is not None and summary.statistics is not None
              and summary.statistics.message_count == n
              and (Path(bag) / 'metadata.yaml').exists())
    return closed, n, per_topic


def flushed(bag: Path) -> Dict[str, int]:
    """Messages per topic in the complete chunks of a bag being written."""
    from pp_bag.recover import scan_mcap
    files = sorted(Path(bag).glob('*.mcap'))
    if not files:
        return {}
    try:
        scan = scan_mcap(files[0])
    except (OSError, ValueError):
        return {}
    return {scan.channels[c].topic: k for c, k in scan.counts().items() if c in scan.channels}


class Run:
    """A `pp launch` / `pp demo` process of one case, its output in a file."""

    def __init__(self, cmd: Sequence[str], work: Path, token: Optional[str] = None):
        self.token = token or uuid.uuid4().hex
        self.env = run_env(self.token)
        self.work = Path(work)
        self.out_path = self.work / 'out.txt'
        with open(self.out_path, 'wb') as out:
            # a session of its own, as a shell starts a job: a signal to its process
            # group is what a terminal sends
            self.popen = subprocess.Popen(list(cmd), stdout=out, stderr=subprocess.STDOUT,
                                          stdin=subprocess.DEVNULL, env=self.env,
                                          cwd=str(self.work), start_new_session=True)

    def text(self) -> str:
        """The output so far."""
        return self.out_path.read_text(errors='replace')

    def wait_output(self, pattern: str, timeout: float) -> Optional[re.Match]:
        """The first match of `pattern` in the output within `timeout`, else None."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and self.popen.poll() is None:
            m = re.search(pattern, self.text(), re.M)
            if m:
                return m
            time.sleep(0.05)
        return re.search(pattern, self.text(), re.M)

    def pid_of(self, node: str, after: int = 0) -> Optional[int]:
        """The pid the launcher printed for `node` (its last start or restart)."""
        pids = re.findall(rf'(?:started \S*/{re.escape(node)} \(\S+, |{re.escape(node)}: '
                          rf'restarted \(respawn \d+ of \d+, (?:warm standby, )?)pid (\d+)\)',
                          self.text())
        pids = [int(p) for p in pids]
        return pids[-1] if len(pids) > after else None

    def close(self) -> int:
        """Stop the run if it still goes (SIGINT, then SIGKILL); kill what it left."""
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGINT)
            try:
                self.popen.wait(STOP_BOUND)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        return kill_marked(self.token)


def launch_cmd(graph: str, bag: Optional[Path], duration: float = 300.0,
               extra: Sequence[str] = ()) -> List[str]:
    """`pp launch GRAPH` (its module) with a recorder into `bag`."""
    cmd = [sys.executable, '-m', 'pp_bringup.commands.launch', str(graph), '--no-check',
           '--duration', f'{duration:g}', '--stop-timeout', f'{STOP_TIMEOUT:g}',
           '--log-dir', 'logs']
    if bag is not None:
        cmd += ['--record', str(bag)]
    return cmd + list(extra)


def demo_cmd(bag: Path, balls: int = 30) -> List[str]:
    """`pp demo` (its module) with `--record bag`."""
    return [sys.executable, '-m', 'pp_bringup.cli', 'demo', '--balls', str(balls),
            '--record', str(bag), '--log-dir', 'logs']


def wait_recording(bag: Path, run: Run, topic: str, timeout: float) -> bool:
    """Whether the bag's complete chunks hold messages of `topic` within `timeout`."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and run.popen.poll() is None:
        if flushed(bag).get(topic, 0) > 0:
            return True
        time.sleep(0.2)
    return flushed(bag).get(topic, 0) > 0
