"""
The ROS domain of this test run (see ``conftest.py``), claimed once per process.

Not a test module itself.
"""

import fcntl
import os
import tempfile
from typing import IO, Optional

#: Domains a run may claim when none is set: the range ROS 2 recommends on Linux.
CANDIDATES = range(1, 101)

_lock: Optional[IO[str]] = None


def claim() -> int:
    """
    Return ``ROS_DOMAIN_ID`` if set, else claim a domain no other run on this machine holds.

    :raises RuntimeError: if every candidate domain is held by another run.
    """
    global _lock
    given = os.environ.get('ROS_DOMAIN_ID', '')
    if given:
        return int(given)
    if _lock is not None:
        return int(_lock.name.rsplit('_', 1)[1].split('.')[0])
    for domain in CANDIDATES:
        stream = open(os.path.join(tempfile.gettempdir(),
                                   f'quat_ref_node_test_domain_{domain}.lock'), 'w')
        try:
            fcntl.flock(stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            stream.close()
            continue
        _lock = stream  # held, hence the domain claimed, until this process exits
        return domain
    raise RuntimeError('every ROS domain in 1..100 is held by another test run; set '
                       'ROS_DOMAIN_ID to run anyway')


def domain_id() -> int:
    """Return the domain this run uses (``conftest.py`` has set ``ROS_DOMAIN_ID``)."""
    return int(os.environ['ROS_DOMAIN_ID'])
