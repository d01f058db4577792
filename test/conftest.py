# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Test-wide settings: ROS 2 discovery stays on this host, in a domain no other session uses.

Every node the tests start is called ``lwr4_fri_bridge``: two test sessions in one ROS
domain (two developers' runs, a CI job beside a local one) would drive each other's nodes
and see each other's goals. Each session therefore holds a lock on its domain for as long
as it runs (``flock`` on a file per domain in the temporary directory, released by the
kernel when the session ends, however it ends) and takes the first domain no other session
holds, starting from ``ROS_DOMAIN_ID`` if that is set (``scripts/test.sh`` sets one).
"""

import fcntl
import os
from pathlib import Path
import random
import tempfile
from typing import IO

#: ROS domains the tests may use (Fast DDS on Linux allows 0..101 with its default ports).
DOMAINS = range(1, 101)
_LOCKS = Path(tempfile.gettempdir()) / 'lwr4_fri_bridge-test-ros-domains'


def _hold_free_domain(first: int) -> tuple[int, IO[bytes]]:
    """Lock the first domain from ``first`` on that no other test session holds."""
    _LOCKS.mkdir(exist_ok=True)
    order = [d for d in DOMAINS if d >= first] + [d for d in DOMAINS if d < first]
    for domain in order:
        lock = (_LOCKS / f'{domain}.lock').open('wb')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        return domain, lock
    raise RuntimeError(f'every ROS domain in {DOMAINS} is held by another test session '
                       f'(locks in {_LOCKS})')


_wanted = os.environ.get('ROS_DOMAIN_ID', '')
_DOMAIN, _DOMAIN_LOCK = _hold_free_domain(
    int(_wanted) if _wanted.isdigit() and int(_wanted) in DOMAINS
    else random.choice(DOMAINS))
# Every ROS process a test starts inherits these (scripts/test.sh sets them as well).
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(_DOMAIN)
