# SPDX-License-Identifier: Apache-2.0
"""Remove the shared-memory files Fast DDS leaves when a process is killed (its "zombies").

Each participant keeps a segment, and each of its ports one, in /dev/shm, each with a lock
file (``_el``; ``_sl`` for a shared port) that it holds locked while it lives. SIGINT lets a
node remove its own; SIGKILL leaves them, and the next participants meet the dead ports.
With a few hundred of those on the machine, 5 lockstep starts in 13 waited a minute; with
none, none of 8 did. Most such waits had another cause (the plant's offers of t_0, since
fixed), so what the files cost is not measured. The rule is that of Fast DDS's own
``fastdds shm clean``: a lock file that nobody holds belongs to a dead process. Here it must
also be older than ``MIN_AGE``: Fast DDS creates the file a moment before it locks it, and
another test may be starting a node.
"""
import fcntl
import os
from pathlib import Path
import re
import time

SHM = Path("/dev/shm")
MIN_AGE = 2.0           # s: a lock file younger than this may be one being created
LOCK = re.compile(r"^fastdds_(port\d{1,5}|[0-9a-z]{16})_(el|sl)$")


def held(lock: Path) -> bool:
    """Return whether a live process holds ``lock`` (flock, as Fast DDS takes it).

    Opened read-only, so that a lock its process has just removed is not made again; that
    raises FileNotFoundError.
    """
    descriptor = os.open(lock, os.O_RDONLY)
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(descriptor)
    return False


def segment_of(lock: str) -> str:
    """Return the segment (or port) that the lock file named ``lock`` guards."""
    return lock[:-len("_el")]           # or "_sl", a port shared


def remove_zombies(folder: Path = SHM, min_age: float = MIN_AGE) -> list[str]:
    """Remove the segments and ports of dead Fast DDS processes; return the names removed.

    Per lock file nobody holds: the lock, its segment and, for a port, the port's mutex.
    """
    removed = []
    try:
        names = os.listdir(folder)
    except FileNotFoundError:
        return removed
    for name in names:
        found = LOCK.match(name)
        lock = folder / name
        try:
            if not found or time.time() - lock.stat().st_mtime < min_age or held(lock):
                continue
        except FileNotFoundError:       # its own process removed it meanwhile
            continue
        segment = segment_of(name)
        parts = [name, segment] + ([f"sem.{segment}_mutex"] if found[1].startswith("port") else [])
        for part in parts:
            try:
                (folder / part).unlink()
                removed.append(part)
            except FileNotFoundError:
                pass
    return removed
