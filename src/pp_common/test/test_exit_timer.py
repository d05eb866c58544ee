"""The teardown bound in real processes (pp_common.exit_timer, pp_common.ros_node):
the deadline ends a process whose main thread holds the GIL in a C call that never
returns (the hang of rmw_destroy_node: a catastrophic regular expression holds the GIL
the same way), with exit 0 and the hung stack in the log; a cancelled one does nothing;
run_node arms it only once inside rclpy's Node.destroy_node, so a node's own long
clean-up is never cut short, while a hang in rclpy's part ends the node with exit 0."""

import signal
import subprocess
import sys
import textwrap
import time

import pytest

from pp_common.exit_timer import available

pytestmark = pytest.mark.skipif(not available(), reason='POSIX timers of glibc only')

#: a C call that holds the GIL for far longer than any test (the `re` engine keeps it)
HANG = "import re; re.match(r'(a+)+$', 'a' * 40 + 'b')"


def run_script(source: str, timeout: float = 60.0, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-c', textwrap.dedent(source)], text=True,
                          capture_output=True, timeout=timeout, **kw)


def test_the_timer_ends_a_process_stuck_holding_the_gil_with_exit_0():
    t0 = time.monotonic()
    r = run_script(f'''
        from pp_common.exit_timer import ExitTimer
        assert ExitTimer(0).arm(0.5)
        def stuck_in_c():
            {HANG}
        stuck_in_c()
        print('returned')
        ''')
    assert r.returncode == 0, r.stderr
    assert time.monotonic() - t0 < 30.0
    assert 'returned' not in r.stdout
    assert 'Timeout' in r.stderr and 'stuck_in_c' in r.stderr, r.stderr


def test_a_cancelled_timer_lets_the_process_run_on():
    r = run_script('''
        import sys, time
        from pp_common.exit_timer import ExitTimer
        t = ExitTimer(0)
        assert t.arm(0.3) and t.armed
        t.cancel()
        assert not t.armed
        time.sleep(1.0)
        sys.exit(3)
        ''')
    assert r.returncode == 3, r.stderr
    assert 'Timeout' not in r.stderr


#: a node in its own process: its clean-up writes `cleaned` after `clean_s` seconds, then
#: rclpy's Node.destroy_node runs (or, with `hang`, a stand-in that holds the GIL forever)
NODE = '''
    import pathlib, sys, time
    import rclpy.node
    from pp_common import ros_node
    out, clean_s, hang = pathlib.Path(sys.argv[1]), float(sys.argv[2]), sys.argv[3] == '1'
    ros_node.MIDDLEWARE_TEARDOWN_S = 1.0
    if hang:
        def destroy_node(self):
            {hang_line}
        rclpy.node.Node.destroy_node = destroy_node

    class Cleaning(rclpy.node.Node):
        def __init__(self):
            super().__init__('cleaning')
            self.create_timer(0.05, lambda: (out / 'ready').touch())

        def destroy_node(self):
            time.sleep(clean_s)             # the node's own clean-up (a bag closed)
            (out / 'cleaned').write_text('yes')
            return super().destroy_node()

    ros_node.run_node(Cleaning, [])
    print('run_node returned')
    '''


def stop_node(tmp_path, clean_s: float, hang: bool):
    source = textwrap.dedent(NODE).replace('{hang_line}', HANG)
    proc = subprocess.Popen([sys.executable, '-c', source, str(tmp_path), str(clean_s),
                             '1' if hang else '0'], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60.0
        while not (tmp_path / 'ready').exists() and proc.poll() is None:
            assert time.monotonic() < deadline, 'the node did not start'
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60.0)
        return proc.returncode, time.monotonic() - t0, out, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_hang_inside_rclpys_destroy_node_ends_the_node_with_exit_0(tmp_path):
    code, seconds, out, err = stop_node(tmp_path, 0.0, hang=True)
    assert code == 0, err
    assert (tmp_path / 'cleaned').read_text() == 'yes'      # its own clean-up ran
    assert 'run_node returned' not in out
    assert 'Timeout' in err and 'destroy_node' in err, err
    assert seconds < 20.0


def test_a_long_clean_up_of_the_node_itself_is_not_cut_short(tmp_path):
    code, seconds, out, err = stop_node(tmp_path, 2.5, hang=False)     # over the 1 s bound
    assert code == 0, err
    assert (tmp_path / 'cleaned').read_text() == 'yes'
    assert 'run_node returned' in out
    assert 'Timeout' not in err, err
    assert seconds >= 2.5
