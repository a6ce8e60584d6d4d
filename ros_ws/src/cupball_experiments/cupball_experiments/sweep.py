"""Evaluate many parameter points, serially or on dask.distributed, persisting each as it completes.

The store is an append-only JSON-lines file, one record per point, keyed by
``openparams.point_key``; a point already in the store is never computed again (resume).
Records are written by the client process only, as futures complete, so a worker that dies
mid-sweep (Dask reschedules its tasks) can neither lose nor duplicate a point. The tasks are
pure functions of (point, context); the Dask path gives the serial path's records.

Cluster: by default a ``LocalCluster`` of one single-threaded worker process per core on
127.0.0.1; ``scheduler="tcp://host:8786"`` uses an existing one (``dask scheduler`` and
``dask worker tcp://host:8786 --nthreads 1`` on machines with this workspace's packages
installed and the human-data folder at the same path; the gain cache is not used by sweeps).
"""
from __future__ import annotations

import json
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterable

from .objective import Context, evaluate_points
from .openparams import canonical, point_key


class Store:
    """Append-only JSON-lines store of evaluation records keyed by ``record["key"]``."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.records: dict[str, dict] = {}
        self._newline = False  # the file ends in a line a crash cut short: start a new line
        if self.path.exists():
            text = self.path.read_bytes()
            self._newline = bool(text) and not text.endswith(b"\n")
            with self.path.open() as fh:
                for line in fh:
                    line = line.strip()
                    if not line:
                        continue
                    try:
                        rec = json.loads(line)
                    except json.JSONDecodeError:  # a line cut short by a crash: computed again
                        continue
                    self.records.setdefault(rec["key"], rec)

    def __contains__(self, key: str) -> bool:
        return key in self.records

    def __len__(self) -> int:
        return len(self.records)

    def add(self, rec: dict) -> None:
        """Append ``rec`` (flushed and fsynced) unless its key is already stored."""
        if rec["key"] in self.records:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a") as fh:
            fh.write(("\n" if self._newline else "") + json.dumps(rec, default=float) + "\n")
            self._newline = False
            fh.flush()
            os.fsync(fh.fileno())
        self.records[rec["key"]] = rec


def add_sweep_options(ap) -> None:
    """The command-line options every sweep shares: where it runs, resuming, the human data."""
    from analysis.human import DATA_DIR

    ap.add_argument("--scheduler", default=None, help="address of a running dask scheduler (None: a LocalCluster)")
    ap.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (None: one per core)")
    ap.add_argument("--serial", action="store_true", help="no Dask: evaluate in this process")
    ap.add_argument("--resume", action="store_true", help="continue in a non-empty --out from its evaluations.jsonl")
    ap.add_argument("--human", default=str(DATA_DIR), help="folder of trial CSVs")
    ap.add_argument("--participants", nargs="+", default=None, help="participants (None: all)")


@contextmanager
def dask_client(scheduler: str | None = None, n_workers: int | None = None):
    """A ``distributed.Client``: to ``scheduler`` if given, else to a new LocalCluster on
    127.0.0.1 (``n_workers`` processes, default one per core, one thread each, no dashboard)."""
    from distributed import Client, LocalCluster

    if scheduler:
        with Client(scheduler) as client:
            yield client
        return
    with LocalCluster(n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                      host="127.0.0.1", dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}  # health HTTP: loopback
                      ) as cluster, Client(cluster) as client:
        yield client


class Progress:
    """One line per ``every`` completed points (and at the end): count, rate, best objective."""

    def __init__(self, total: int, label: str = "points", every: int = 10, out=sys.stderr):
        self.total, self.label, self.every, self.out = total, label, every, out
        self.done, self.best, self.t0 = 0, float("inf"), time.perf_counter()

    def update(self, rec: dict) -> None:
        self.done += 1
        self.best = min(self.best, rec.get("objective", float("inf")))
        if self.out and (self.done % self.every == 0 or self.done == self.total):
            rate = self.done / max(time.perf_counter() - self.t0, 1e-9)
            print(f"  [{self.done}/{self.total} {self.label}] {rate:.2f}/s, best objective {self.best:.3f}",
                  file=self.out, flush=True)


#: Points per task. A point's record does not depend on its chunk (cupball problems are solved
#: one at a time, kalman_lqg_batch); smaller tasks balance the workers better, more tasks cost
#: scheduling (bench/sweep.py, 64 points on 2 workers: 5.9 / 6.3 / 5.8 points/s at 8 / 4 / 2).
CHUNK = 4


def run_points(points: Iterable[dict], ctx: Context, store: Store, client=None,
               fn: Callable[[list[dict], Context], list[dict]] = evaluate_points,
               progress: Progress | bool = True, chunk: int = CHUNK) -> list[dict]:
    """The record of every point (in order), computing only the points not yet in ``store``
    (each once even if repeated), ``chunk`` points per task, adding each record to the store
    as its task completes."""
    points = [canonical(p) for p in points]
    keys = [point_key(p) for p in points]
    todo = list({k: p for k, p in zip(keys, points) if k not in store}.items())
    chunks = [todo[i:i + chunk] for i in range(0, len(todo), chunk)]
    prog = progress if hasattr(progress, "update") else Progress(len(todo), out=sys.stderr if progress else None)

    def done(recs):
        for rec in recs:
            store.add(rec)
            prog.update(rec)

    if client is None:
        for c in chunks:
            done(fn([p for _, p in c], ctx))
    elif chunks:
        from distributed import as_completed

        futures = client.map(fn, [[p for _, p in c] for c in chunks], ctx=ctx,
                             key=[f"points-{c[0][0]}-{len(c)}" for c in chunks], pure=False)
        for fut in as_completed(futures):
            done(fut.result())
            fut.release()
    return [store.records[k] for k in keys]
