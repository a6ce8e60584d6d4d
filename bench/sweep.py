"""Benchmark of the sweep: parameter points per second, serial and on a 2-worker LocalCluster.

    .venv/bin/python bench/sweep.py [--points 32] [--chunk 4] [--workers 2]

A point = 3 internal models x 2 blocks solved (gain cache in memory only), expected
trajectories, Appendix A alignment, nRMSE against all 86 trials, claims. Target: >= 10
points/s on 2 workers. Two samples of the open parameters (Latin hypercube, seed 0): over the
whole box (delays 3-12 steps, i.e. 19-55 states), and the same with the delay at the shipped
5 steps (27 states); a solve's cost grows with the square of the state count. Each figure
starts with an empty gain cache; the Dask figure includes sending the tasks but not starting
the workers (their start-up, imports and first solve, is printed separately). Also prints the
split of 8 points' time (solves vs the rest) from a serial run.
"""
import argparse
import os
import platform
import tempfile
import time

import numpy as np
from scipy.stats import qmc

from cupball_core import gain_cache
from cupball_core.config import Config
from cupball_core.problem import solve_scenarios
from cupball_core.scenario import Scenario
from cupball_experiments import openparams as op
from cupball_experiments.objective import Context, evaluate_points, human
from cupball_experiments.sweep import CHUNK, Store, dask_client, run_points


def sample(n, delay=None):
    """n Latin-hypercube points over the open parameters' box (the delay fixed if given)."""
    lo, hi = np.array(op.bounds()).T
    pts = [op.from_vector(lo + (hi - lo) * u) for u in qmc.LatinHypercube(d=len(lo), seed=0).random(n)]
    return [{**p, "delay_steps": delay} for p in pts] if delay is not None else pts


def warm(ctx):
    """A worker's start-up work: the human data, and one solve (numba loads its kernels)."""
    human(ctx.human_dir, None)
    evaluate_points([op.shipped_point(Config())], ctx)
    gain_cache._memory.clear()


def cold_cache():
    gain_cache._memory.clear()


def rate(pts, ctx, client=None, chunk=CHUNK):
    """Points per second of a sweep over pts, from an empty gain cache."""
    if client is not None:
        client.run(cold_cache)
    cold_cache()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_points(pts, ctx, Store(f"{tmp}/s.jsonl"), client=client, chunk=chunk, progress=False)
        return len(pts) / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=32)
    ap.add_argument("--chunk", type=int, default=CHUNK)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    ctx = Context()
    warm(ctx)
    print(f"{platform.python_version()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    shipped = Config().sensing.delay_steps
    samples = {"whole box": sample(a.points), f"delay {shipped} steps": sample(a.points, shipped)}
    c = samples["whole box"][:8]
    cfgs = [ctx.config().replace(**op.overlay(p)) for p in c]
    cold_cache()
    t0 = time.perf_counter()
    solve_scenarios([Scenario(g, m, b) for g in cfgs for b in ctx.blocks for m in ctx.models], use_disk=False)
    t1 = time.perf_counter()
    evaluate_points(c, ctx)
    t2 = time.perf_counter()
    print(f"{len(c)} points (whole box), serial: solves {(t1 - t0) / len(c):.3f} s per point, "
          f"the rest {(t2 - t1) / len(c):.3f} s per point")
    serial = {name: rate(pts, ctx, chunk=a.chunk) for name, pts in samples.items()}
    t0 = time.perf_counter()
    with dask_client(n_workers=a.workers) as client:
        client.run(warm, ctx)
        print(f"LocalCluster of {a.workers} workers started and warmed in {time.perf_counter() - t0:.1f} s")
        dask = {name: rate(pts, ctx, client, a.chunk) for name, pts in samples.items()}
    for name in samples:
        print(f"{name}, {a.points} points: serial: {serial[name]:.2f} points/s; "
              f"dask, {a.workers} workers: {dask[name]:.2f} points/s (target 10)")


if __name__ == "__main__":
    main()
