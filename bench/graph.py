"""Benchmark of the ROS graph: lockstep steps/s and run-steps/s in both process layouts.

    .venv/bin/python bench/graph.py [--repeats 3] [--runs 10]

Lockstep time is measured by the clock driver from its first /clock to the last step's
completion (start-up and discovery excluded; the whole-command time is printed beside it).
Targets (issue 3, 2-core machine): >= 500 steps/s multi-process, >= 2,000 single-process,
>= 5,000 run-steps/s multi-process with 10 runs per message.
"""
import argparse
import statistics
import tempfile
from pathlib import Path

from cupball_bringup.launch import run_graph


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--runs", type=int, default=10)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        i = 0
        for single in (False, True):
            for runs in (1, args.runs):
                rates, walls = [], []
                for _ in range(args.repeats):
                    i += 1
                    r = run_graph(Path(tmp) / f"b{i}", "full", 3, runs, 0, single_process=single)
                    rates.append(r.n_steps / r.lockstep_s)
                    walls.append(r.seconds)
                med = statistics.median(rates)
                print(f"{'single' if single else 'multi ':<6}-process, {runs:>2} runs/msg: "
                      f"{med:7.0f} steps/s ({min(rates):.0f}-{max(rates):.0f}), {med * runs:8.0f} run-steps/s; "
                      f"whole command {statistics.median(walls):.2f} s for {r.n_steps} steps")


if __name__ == "__main__":
    main()
