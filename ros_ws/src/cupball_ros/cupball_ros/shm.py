"""Remove the shared-memory files Fast DDS leaves behind when a process ends without
destroying its participant (cupball's node processes do, see ``cupball_ros.host``; so
does any killed process).

Two kinds, the rule of ``fastdds shm clean`` for both. A segment ``/dev/shm/fastrtps_<16 hex>``
is in use while its owner holds a lock on ``fastrtps_<16 hex>_el``. A port (a participant's
receive queue, named by its port number) ``fastrtps_port<N>`` is in use while its listener
holds a lock on ``fastrtps_port<N>_el`` (or ``_sl``); it also has a semaphore,
``sem.fastrtps_port<N>_mutex``. A file whose lock can be taken belongs to a dead process.
Stale ports pile up (659 on this machine after a day of tests) and a new participant that
gets a stale port's number reuses its queue: a joining echo missed the run more often with
them (README, "Known upstream issues"). Files younger than ``min_age_s`` are left alone:
their owner may be between creating the lock file and locking it (microseconds; a run's own
files are about a second old when its launcher cleans up).
"""
from __future__ import annotations

import fcntl
import re
import time
from pathlib import Path

SHM_DIR = Path("/dev/shm")
_SEGMENT_LOCK = re.compile(r"fastrtps_[0-9a-f]{16}_el")
_PORT_LOCK = re.compile(r"fastrtps_port\d+_(el|sl)")


def _files_of(lock: Path) -> list[Path]:
    """The files of the segment or port whose lock file is ``lock``."""
    data = lock.with_name(lock.name[:-3])
    if _PORT_LOCK.fullmatch(lock.name):
        return [data, lock.with_name(f"sem.{data.name}_mutex")]
    return [data]


def remove_stale_files(shm_dir: Path = SHM_DIR, min_age_s: float = 0.5) -> int:
    """Delete the segments and ports (with their lock files) of dead processes; returns how
    many segments and ports were removed."""
    if not shm_dir.is_dir():
        return 0
    removed = 0
    for lock in shm_dir.iterdir():
        if not (_SEGMENT_LOCK.fullmatch(lock.name) or _PORT_LOCK.fullmatch(lock.name)):
            continue
        try:
            if time.time() - lock.stat().st_mtime < min_age_s:
                continue
            with open(lock, "rb") as fh:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)  # fails while the owner lives
                for f in _files_of(lock):
                    f.unlink(missing_ok=True)
                lock.unlink(missing_ok=True)
            removed += 1
        except OSError:  # in use, or gone meanwhile
            continue
    return removed
