"""Private ROS domains: concurrent pp processes never share one."""

import fcntl
import subprocess
import sys
import tempfile
from pathlib import Path

from pp_common.domains import claim_domain_id


def test_a_claimed_domain_is_not_given_to_another_process():
    folder = Path(tempfile.gettempdir()) / 'pp-ros-domains'
    folder.mkdir(exist_ok=True)
    mine = claim_domain_id()
    assert claim_domain_id() == mine               # this process keeps its id
    held = []
    for d in range(1, 101):                        # hold every id but one
        if d == mine:
            continue
        f = open(folder / f'{d}.lock', 'w')
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            held.append(f)
        except OSError:                            # held by another pp process
            f.close()
    try:
        code = ('from pp_common.domains import claim_domain_id\n'
                'try:\n    print(claim_domain_id(tries=2000))\n'
                'except RuntimeError as e:\n    print("none")\n')
        out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                             timeout=60).stdout.strip()
        # every id is held (by this process or by others): the child gets none
        assert out == 'none'
    finally:
        for f in held:
            f.close()


def test_another_domain_is_not_this_process_id_and_is_released_after():
    import fcntl as _f
    from pp_common.domains import another_domain
    mine = claim_domain_id()
    folder = Path(tempfile.gettempdir()) / 'pp-ros-domains'
    with another_domain() as other:
        assert other != mine
        with open(folder / f'{other}.lock', 'w') as f:    # held while the block runs
            try:
                _f.flock(f, _f.LOCK_EX | _f.LOCK_NB)
                locked = False
            except OSError:
                locked = True
        assert locked
    with open(folder / f'{other}.lock', 'w') as f:        # released after it
        _f.flock(f, _f.LOCK_EX | _f.LOCK_NB)
