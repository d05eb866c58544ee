"""Process layer tests (no ROS graph)."""

import sys

import pytest

from pp_bringup.processes import Console, NodeDied, NodeSpec, ProcessGroup
from pp_common.node_args import format_param


@pytest.mark.parametrize('value,text', [
    (True, 'true'), (3, '3'), (1.0, '1.0'), (2.5e-7, '2.5e-07'), ('a b', "'a b'"),
    ([1.0, 2.0], '[1.0, 2.0]'), ("it's", "'it''s'"),
])
def test_format_param(value, text):
    assert format_param(value) == text


def test_command_line():
    spec = NodeSpec('det', 'pp_vision.detector_node', parameters={'camera': 'left'},
                    params_files=['a.yaml'], remappings={'in': 'out'})
    cmd = spec.command()
    assert cmd[:3] == [sys.executable, '-m', 'pp_vision.detector_node']
    assert cmd[cmd.index('--ros-args') + 1:] == [
        '-r', '__node:=det', '--params-file', 'a.yaml', '-p', "camera:='left'", '-r', 'in:=out']


def test_dead_process_is_reported_with_its_output(tmp_path):
    group = ProcessGroup(tmp_path)
    spec = NodeSpec('crasher', 'pp_bringup.no_such_module')
    group.start(spec)
    group.procs[0].popen.wait(30)
    with pytest.raises(NodeDied, match=r"(?s)'crasher'.*exited with code 1.*No module named"):
        group.check()
    assert group.stop() == {'crasher': 1}


#: a stand-in node (no ROS): prints, then waits for a signal; how it treats SIGINT and
#: SIGTERM is its first argument
STANDIN = '''
import signal, sys, time
mode = sys.argv[1]
# as a ROS node does (rclpy, pp_common.ros_node): its own SIGINT handler, so that it
# stops on SIGINT even when started from a shell that ignores SIGINT (a background job)
signal.signal(signal.SIGINT, signal.default_int_handler)
if mode in ('ignore_int', 'ignore_both'):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
if mode == 'ignore_both':
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
print('ready', mode, flush=True)
try:
    while True:
        time.sleep(0.01)
except KeyboardInterrupt:
    print('stopped at', repr(time.monotonic()), flush=True)
'''


def standin(tmp_path, name, mode, **kw):
    (tmp_path / 'standin_mod.py').write_text(STANDIN)
    return NodeSpec(name, 'standin_mod', args=[mode], env={'PYTHONPATH': str(tmp_path)}, **kw)


def wait_ready(group, tmp_path):
    import time
    deadline = time.monotonic() + 20
    for p in group.procs:
        while 'ready' not in p.log_path.read_text():
            assert time.monotonic() < deadline, p.tail()
            time.sleep(0.01)


def spawn_and_kill_s() -> float:
    """Seconds to start a Python process and kill it here now."""
    import subprocess
    import time
    t0 = time.monotonic()
    p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(30)'])
    p.kill()
    p.wait()
    return time.monotonic() - t0


def test_stop_escalates_from_sigint_to_sigterm_to_sigkill(tmp_path):
    import time
    group = ProcessGroup(tmp_path / 'logs')
    for name, mode in (('polite', 'polite'), ('deaf', 'ignore_int'), ('stone', 'ignore_both')):
        group.start(standin(tmp_path, name, mode))
    wait_ready(group, tmp_path)
    t0 = time.monotonic()
    codes = group.stop(timeout=0.5, term_timeout=0.5)
    took = time.monotonic() - t0
    assert codes == {'polite': 0, 'deaf': -15, 'stone': -9}
    assert [p.stopped_by for p in group.procs] == ['SIGINT', 'SIGTERM', 'SIGKILL']
    # both escalation steps were waited for; beyond them the stop costs what a process
    # start and kill costs on this machine now (measured, not a fixed bound)
    assert took >= 0.5 + 0.5 - 0.05, took
    assert took < 0.5 + 0.5 + 2.0 + 10.0 * spawn_and_kill_s(), took
    assert group.running() == []


def test_the_stop_last_node_is_interrupted_after_the_others(tmp_path):
    group = ProcessGroup(tmp_path / 'logs')
    group.start(standin(tmp_path, 'recorder', 'polite', stop_last=True))
    group.start(standin(tmp_path, 'a', 'polite'))
    group.start(standin(tmp_path, 'b', 'polite'))
    wait_ready(group, tmp_path)
    assert group.stop(timeout=5) == {'recorder': 0, 'a': 0, 'b': 0}

    def stopped_at(p):
        line = [ln for ln in p.log_path.read_text().splitlines() if ln.startswith('stopped')]
        return float(line[0].split()[-1])
    rec, a, b = group.procs
    assert stopped_at(rec) > max(stopped_at(a), stopped_at(b))


def test_console_tee_prefixes_lines_and_keeps_the_full_log(tmp_path):
    import io
    out = io.StringIO()
    console = Console(out)
    assert not console.colour                          # not a TTY: no colour
    assert Console(out, colour=True).prefix('x') == '\033[36m[x]\033[0m '
    group = ProcessGroup(tmp_path / 'logs', console=console)
    proc = group.start(standin(tmp_path, 'talker', 'polite'))
    wait_ready(group, tmp_path)
    assert group.stop() == {'talker': 0}
    assert '[talker] ready polite' in out.getvalue().splitlines()
    assert proc.log_path.read_text().startswith('ready polite\n')
    # a restart appends to the same log
    crash = NodeSpec('crasher', 'pp_bringup.no_such_module')
    p = group.start(crash)
    p.popen.wait(30)
    group.restart(p)
    p.popen.wait(30)
    assert p.respawns == 1 and p.tail().count('No module named') == 2


def test_console_colour_follows_no_color(monkeypatch):
    class Tty:
        def isatty(self):
            return True
    monkeypatch.setenv('NO_COLOR', '1')
    assert not Console(Tty()).colour
    monkeypatch.delenv('NO_COLOR')
    assert Console(Tty()).colour


#: a stand-in node module with a slow import and a main(), as the pp nodes have
SPARE = '''
import os, signal, sys, time
time.sleep(0.3)                       # the heavy imports
IMPORTED_BY = os.getpid()


def main():
    signal.signal(signal.SIGINT, signal.default_int_handler)
    print('main', sys.argv[1:], 'imported by', IMPORTED_BY, 'running as', os.getpid(),
          flush=True)
    try:
        while True:
            time.sleep(0.01)
    except KeyboardInterrupt:
        print('stopped', flush=True)


if __name__ == '__main__':
    main()
'''


def spare_spec(tmp_path, **kw):
    (tmp_path / 'spare_mod.py').write_text(SPARE)
    import os
    path = os.pathsep.join([str(tmp_path), os.environ.get('PYTHONPATH', '')])
    return NodeSpec('spared', 'spare_mod', args=['x'], parameters={'p': 1},
                    env={'PYTHONPATH': path}, respawn=True, standby=True, **kw)


def wait_text(path, text, timeout=20.0, count=1):
    import time
    deadline = time.monotonic() + timeout
    while path.read_text().count(text) < count:
        assert time.monotonic() < deadline, path.read_text()
        time.sleep(0.01)


def test_a_warm_spare_becomes_the_node_with_its_command_line(tmp_path):
    import signal as sig
    group = ProcessGroup(tmp_path / 'logs')
    proc = group.start(spare_spec(tmp_path))
    wait_text(proc.log_path, 'main')
    spare = group.start_standby(proc)
    wait_text(proc.log_path, 'standby: spare_mod imported in')
    first = proc.popen.pid
    proc.popen.send_signal(sig.SIGKILL)
    proc.popen.wait(10)
    group.restart(proc)
    assert proc.warm and proc.popen is spare and proc.respawns == 1
    wait_text(proc.log_path, 'main', count=2)
    lines = [ln for ln in proc.log_path.read_text().splitlines() if ln.startswith('main')]
    # the same arguments as the cold start, the module imported before the crash
    assert lines[0].split(' imported')[0] == lines[1].split(' imported')[0]
    assert f'imported by {spare.pid} running as {spare.pid}' in lines[1]
    assert str(first) in lines[0]
    assert group.stop(timeout=5) == {'spared': 0}
    assert 'Traceback' not in proc.log_path.read_text()


def test_a_waiting_spare_ends_quietly_at_the_stop_and_a_dead_one_means_a_cold_start(
        tmp_path):
    group = ProcessGroup(tmp_path / 'logs')
    proc = group.start(spare_spec(tmp_path))
    spare = group.start_standby(proc)
    with pytest.raises(RuntimeError, match='has a standby already'):
        group.start_standby(proc)
    wait_text(proc.log_path, 'standby: spare_mod imported in')
    spare.kill()
    spare.wait(10)
    proc.popen.kill()
    proc.popen.wait(10)
    group.restart(proc)                                # the spare is gone: a new process
    assert not proc.warm and proc.popen.pid != spare.pid
    wait_text(proc.log_path, 'main', count=2)
    spare = group.start_standby(proc)                  # stopped while it imports
    assert group.stop(timeout=5) == {'spared': 0}
    # code 0 once its handlers are in place, else SIGTERM's default end: quiet both ways
    assert spare.poll() in (0, -15) and proc.standby is None
    assert 'Traceback' not in proc.log_path.read_text()
