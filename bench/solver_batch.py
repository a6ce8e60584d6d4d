"""Benchmark of the solver: compiled against numpy passes on cup-ball problems, the batched
call against one at a time, and the time per iteration of the 42-state (full-state delay
chain) problem.

    .venv/bin/python bench/solver_batch.py [--problems 64] [--repeats 3]

Targets (2-core machine): <= 6.5 ms per iteration of the 42-state, 201-step problem; per-problem
time in a batch of 64 cup-ball problems >= 3x lower than one at a time (set for the numpy
passes, whose per-call cost a stack shares; see docs/benchmarks.md). Runs are interleaved;
medians over repeats; the first (compiling or cache-loading) call is not timed. CI runs it at
a tiny size.
"""
import argparse
import platform
import statistics
import time

import numpy as np

from cupball_core.config import load_config
from cupball_core.scenario import Scenario
from cupball_core.kalman_lqg import kalman_lqg
from cupball_core.kalman_lqg_batch import kalman_lqg_batch
from cupball_core.problem import scenario_problem


def cupball_problems(count):
    """Block 3, default (27-state) delay chain; hold-weight scale and motor noise varied."""
    cfg = load_config()
    side = int(np.ceil(np.sqrt(count)))
    out = []
    for scale in np.geomspace(0.1, 10, side):
        for motor in np.linspace(0.2, 0.8, side):
            c = cfg.replace(**{"cost.hold_weights": [w * scale for w in cfg.cost.hold_weights],
                               "noise.motor_scale": float(motor)})
            out.append(scenario_problem(Scenario(c, "full", 3)).arrays())
    return out[:count]


def per_problem(fn, problems):
    """Wall time of fn(problems) per problem (s) and its solutions."""
    t0 = time.perf_counter()
    sols = fn(problems)
    return (time.perf_counter() - t0) / len(problems), sols


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--problems", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"numpy {np.__version__}")
    rel_tol = load_config().solver.rel_tol
    problems = cupball_problems(args.problems)
    kalman_lqg(**problems[0], rel_tol=rel_tol)                    # compile / load the kernels
    ways = {"compiled, batched call": lambda ps: kalman_lqg_batch(ps, rel_tol=rel_tol),
            "compiled, one at a time": lambda ps: [kalman_lqg(**p, rel_tol=rel_tol) for p in ps],
            "numpy passes, one at a time": lambda ps: [kalman_lqg(**p, rel_tol=rel_tol, compiled=False) for p in ps]}
    times = {name: [] for name in ways}
    its = None
    for _ in range(args.repeats):
        for name, fn in ways.items():
            t, sols = per_problem(fn, problems)
            times[name].append(t)
            counts = [s.iterations for s in sols]
            assert its is None or counts == its, name
            its = counts
    med = {name: statistics.median(ts) for name, ts in times.items()}
    print(f"{len(problems)} cup-ball problems (27 states, 201 steps, {min(its)}-{max(its)} it), per problem, "
          f"median of {args.repeats}:")
    for name, t in med.items():
        print(f"  {name}: {t * 1e3:.1f} ms")
    one = med["compiled, one at a time"]
    print(f"batched vs one at a time: ratio {one / med['compiled, batched call']:.2f}x; "
          f"compiled vs numpy passes: {med['numpy passes, one at a time'] / one:.2f}x")
    p42 = scenario_problem(Scenario(load_config(), "full", 3), chain="state").arrays()
    for compiled in (True, False):
        per_it = []
        for _ in range(args.repeats):
            sol = kalman_lqg(**p42, rel_tol=rel_tol, compiled=compiled)
            per_it.append(sol.seconds / sol.iterations)
        print(f"42-state full-state delay chain, 201 steps, {'compiled' if compiled else 'numpy passes'}: "
              f"median {statistics.median(per_it) * 1e3:.2f} ms per iteration (min {min(per_it) * 1e3:.2f}, "
              f"max {max(per_it) * 1e3:.2f}, {sol.iterations} it, n={args.repeats})")


if __name__ == "__main__":
    main()
