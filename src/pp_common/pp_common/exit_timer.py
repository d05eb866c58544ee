"""A deadline that ends the process even while a C call holds the GIL (plain Python, ctypes).

A Python thread or signal handler cannot end a process whose main thread is stuck in a C
call that holds the GIL (rclpy destroys the rmw node that way: its pybind11 binding does
not release the GIL). `ExitTimer` arms a POSIX timer whose expiry runs in a thread of
glibc's own (SIGEV_THREAD), which calls `_exit(status)` directly: no Python, no GIL. Just
before that, faulthandler (its own C watchdog thread, no GIL either) writes every thread's
Python stack to stderr, headed `Timeout (0:00:05)!`, so the log shows where it hung.
Linux with glibc only; elsewhere `available()` is False and arming does nothing.
"""

import ctypes
import faulthandler
import sys

#: <signal.h>: notify by a function run in a new thread
_SIGEV_THREAD = 2
#: <time.h>
_CLOCK_MONOTONIC = 1
#: [s] the stack dump comes this long before the exit
DUMP_AHEAD = 0.2


class _Timespec(ctypes.Structure):
    _fields_ = [('tv_sec', ctypes.c_long), ('tv_nsec', ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [('it_interval', _Timespec), ('it_value', _Timespec)]


class _SigeventThread(ctypes.Structure):
    _fields_ = [('function', ctypes.c_void_p), ('attribute', ctypes.c_void_p)]


class _SigeventUnion(ctypes.Union):
    _fields_ = [('pad', ctypes.c_int * 12), ('tid', ctypes.c_int),
                ('thread', _SigeventThread)]


class _Sigevent(ctypes.Structure):
    """struct sigevent of Linux (64 bytes on LP64): sigval, signo, notify, the union."""
    _fields_ = [('value', ctypes.c_void_p), ('signo', ctypes.c_int), ('notify', ctypes.c_int),
                ('un', _SigeventUnion)]


def _libc():
    if not sys.platform.startswith('linux'):
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.timer_create         # glibc 2.34 on; older ones keep it in librt
    except (OSError, AttributeError):
        try:
            libc = ctypes.CDLL('librt.so.1', use_errno=True)
        except OSError:
            return None
    for name in ('timer_create', 'timer_settime', 'timer_delete', '_exit'):
        if not hasattr(libc, name):
            return None
    return libc


_LIBC = _libc()


def available() -> bool:
    """Whether this platform has the timer (Linux with glibc)."""
    return _LIBC is not None and ctypes.sizeof(_Sigevent) == 64


class ExitTimer:
    """`arm(seconds)`: unless `cancel()` comes first, dump the stacks and `_exit(status)`
    after `seconds` of the monotonic clock, whatever the main thread is doing."""

    def __init__(self, status: int = 0):
        self.status = status
        self._timer = None

    @property
    def armed(self) -> bool:
        return self._timer is not None

    def arm(self, seconds: float) -> bool:
        """Arm the deadline; False where the platform has no such timer."""
        if self._timer is not None or not available():
            return self._timer is not None
        event = _Sigevent()
        event.value = self.status           # sigval: the one argument of _exit
        event.notify = _SIGEV_THREAD
        event.un.thread.function = ctypes.cast(_LIBC._exit, ctypes.c_void_p).value
        timer = ctypes.c_void_p()
        if _LIBC.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(timer)):
            return False
        spec = _Itimerspec()
        spec.it_value.tv_sec = int(seconds)
        spec.it_value.tv_nsec = max(1, int(round((seconds - int(seconds)) * 1e9)))
        if _LIBC.timer_settime(timer, 0, ctypes.byref(spec), None):
            _LIBC.timer_delete(timer)
            return False
        self._timer = timer
        faulthandler.dump_traceback_later(max(0.05, seconds - DUMP_AHEAD), exit=False)
        return True

    def cancel(self) -> None:
        if self._timer is not None:
            _LIBC.timer_delete(self._timer)
            self._timer = None
            faulthandler.cancel_dump_traceback_later()
