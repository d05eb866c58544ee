"""Private ROS domains: a domain id no other pp process on this machine holds, and the
loopback-only discovery every test, benchmark and demo runs with (no rclpy)."""

import contextlib
import fcntl
import os
import random
import tempfile
from pathlib import Path
from typing import Dict

#: lock files of the domain ids this process holds (kept open for its lifetime)
_HELD: Dict[int, object] = {}


def _lock_free_domain(tries: int):
    """(domain id, its locked file): an id no open lock holds, this process's included
    (flock locks belong to the open file, so an id held here fails too)."""
    folder = Path(tempfile.gettempdir()) / 'pp-ros-domains'
    folder.mkdir(exist_ok=True)
    rng = random.Random(os.getpid() ^ random.getrandbits(16))
    for _ in range(tries):
        domain = rng.randint(1, 100)
        f = open(folder / f'{domain}.lock', 'w')
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        return domain, f
    raise RuntimeError(f'no free ROS domain id in 1-100 (locks in {folder})')


def claim_domain_id(tries: int = 200) -> int:
    """A domain id no other pp process on this machine holds (an exclusive lock file per
    id in the temp directory, released when this process exits), so that concurrent
    tests, demos and benchmarks never share a graph; one per process."""
    if not _HELD:
        domain, f = _lock_free_domain(tries)
        _HELD[domain] = f
    return next(iter(_HELD))


@contextlib.contextmanager
def another_domain(tries: int = 200):
    """A domain id for a while: held by no pp process (this one's graph included) until
    the block ends, e.g. for the launcher's parameter check beside a running graph."""
    domain, f = _lock_free_domain(tries)
    try:
        yield domain
    finally:
        f.close()


def ensure_private_domain(env=None) -> int:
    """Give `env` (default os.environ) a private ROS_DOMAIN_ID and loopback-only discovery.

    A domain id already set is kept; otherwise one no other pp process holds is claimed.
    Returns the domain id.
    """
    env = os.environ if env is None else env
    if not env.get('ROS_DOMAIN_ID'):
        env['ROS_DOMAIN_ID'] = str(claim_domain_id())
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return int(env['ROS_DOMAIN_ID'])
