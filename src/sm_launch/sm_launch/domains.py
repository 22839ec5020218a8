"""ROS domain IDs for bringup, tests and benchmarks: the one allocator, so parallel runs never share a domain.

A claim takes a lock (``flock``) on one file per ID in :data:`LOCK_DIR`; the lock lasts until it
is released or the process ends (the kernel drops it even on SIGKILL), so a crashed run never
leaks an ID. IDs are taken from 1-101: ROS 2's port mapping keeps 0-101 clear of the ephemeral
ports, and 0 is every user's default domain.
"""

import fcntl
import os
import tempfile

FIRST_ID, LAST_ID = 1, 101
LOCK_DIR = os.environ.get('SM_DOMAIN_LOCK_DIR', os.path.join(tempfile.gettempdir(), 'sm_speed_supervisor_domains'))

_held = {}  # domain id -> open lock file


class DomainsExhausted(RuntimeError):
    """No block of free domain IDs is left on this machine."""


def _try_lock(domain_id):
    os.makedirs(LOCK_DIR, exist_ok=True)
    f = open(os.path.join(LOCK_DIR, f'{domain_id}.lock'), 'a')
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return None
    return f


def claim(count=1):
    """The first of ``count`` consecutive free domain IDs, now held by this process; raises DomainsExhausted."""
    span = LAST_ID - FIRST_ID + 1
    start = os.getpid() % span  # spread parallel processes over the range
    for offset in range(span):
        base = FIRST_ID + (start + offset) % span
        if base + count - 1 > LAST_ID or any(i in _held for i in range(base, base + count)):
            continue
        locks = []
        for domain_id in range(base, base + count):
            f = _try_lock(domain_id)
            if f is None:
                break
            locks.append(f)
        if len(locks) == count:
            _held.update(zip(range(base, base + count), locks))
            return base
        for f in locks:
            f.close()
    raise DomainsExhausted(f'no {count} consecutive free ROS domain IDs in {FIRST_ID}-{LAST_ID} '
                           f'(locks in {LOCK_DIR})')


def release(base, count=1):
    """Give back IDs taken by :func:`claim` (unknown ones are ignored)."""
    for domain_id in range(base, base + count):
        f = _held.pop(domain_id, None)
        if f is not None:
            f.close()


def domain_for_run():
    """``(domain id, claimed)``: the caller's ``ROS_DOMAIN_ID`` if set (not claimed), else a claimed one."""
    if os.environ.get('ROS_DOMAIN_ID'):
        return int(os.environ['ROS_DOMAIN_ID']), False
    return claim(), True
