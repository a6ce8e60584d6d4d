"""Remove the shared-memory segments Fast DDS leaves behind when a process ends without
destroying its participant (cupball's node processes do, see ``cupball_ros.host``; so
does any killed process).

A segment ``/dev/shm/fastrtps_<16 hex>`` is in use while its owner holds an exclusive lock on
``fastrtps_<16 hex>_el``; a segment whose lock can be taken belongs to a dead process. This is
what ``fastdds shm clean`` does for segments. Segments younger than ``min_age_s`` are left
alone: their owner may be between creating the lock file and locking it (microseconds; a run's
own segments are about a second old when its launcher cleans up).

Ports (``fastrtps_port<N>``, a participant's receive queue, with ``_el`` and a semaphore) are
left alone. Removing those whose lock was free, while other participants lived, broke later
runs (measured 2026-12-24): ports came back without their lock file (re-created, it seems, by
live senders), and every run that got such a port number failed with "no peer" until those
files were removed (README, "Known upstream issues").
"""
from __future__ import annotations

import fcntl
import time
from pathlib import Path

SHM_DIR = Path("/dev/shm")


def remove_stale_segments(shm_dir: Path = SHM_DIR, min_age_s: float = 0.5) -> int:
    """Delete the segments (and lock files) of dead processes; returns how many."""
    if not shm_dir.is_dir():
        return 0
    removed = 0
    for lock in shm_dir.glob("fastrtps_" + "?" * 16 + "_el"):
        try:
            if time.time() - lock.stat().st_mtime < min_age_s:
                continue
            with open(lock, "rb") as fh:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)  # fails while the owner lives
                lock.with_name(lock.name[:-3]).unlink(missing_ok=True)
                lock.unlink(missing_ok=True)
            removed += 1
        except OSError:  # in use, or gone meanwhile
            continue
    return removed
