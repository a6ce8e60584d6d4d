"""Solve and simulate the six scenarios (3 internal models x 2 blocks) and print a table.

    python -m cupball_bringup.table [--config FILE] [--runs 10] [--seed 0]

Per scenario: solver iterations, expected cost, final mean position error and residual ball
angle after the hold (mean over runs of x and |phi| at the last time point), and the
velocity peak times (s from onset) of the true plant's expected trajectory, found exactly as
the analysis finds them (Appendix A filter and onset, analysis.peaks rule).
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from analysis.align import VARIABLES, align_uniform
from analysis.metrics import peaks_of
from cupball_plant.model import INTERNAL_MODELS
from cupball_plant.params import load_config
from cupball_plant.scenario import Scenario
from ofc_controller.problem import solve_scenario

from .batch import expected_rollout, simulate


def scenario_row(sc: Scenario, runs: int, seed: int) -> dict:
    gains = solve_scenario(sc)
    r = simulate(sc, runs, seed, gains)
    mean = expected_rollout(sc, gains)
    names = sc.plant.states
    peaks = peaks_of(align_uniform({v: mean.x[0, :, names.index(v)] for v in VARIABLES}, sc.dt_s))
    return {"internal_model": sc.internal_model, "block": sc.block, "iterations": gains.iterations,
            "expected_cost": gains.expected_cost, "final_x_error_m": float(r.x[:, -1, 0].mean()),
            "final_phi_abs_rad": float(np.abs(r.x[:, -1, 2]).mean()),
            "peak_times_s": [round(float(t), 2) for t in peaks.times_s]}


def format_rows(rows: list[dict]) -> str:
    head = f"{'internal model':<14} {'block':>5} {'iter':>4} {'exp. cost':>10} {'x(T) m':>9} {'|phi(T)| rad':>12}  velocity peaks (s)"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['internal_model']:<14} {r['block']:>5} {r['iterations']:>4} {r['expected_cost']:>10.4g} "
                     f"{r['final_x_error_m']:>9.4f} {r['final_phi_abs_rad']:>12.4f}  "
                     f"{', '.join(f'{t:.2f}' for t in r['peak_times_s']) or '-'}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cupball_bringup.table", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="ROS parameter YAML (default: the shipped cupball.yaml)")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    try:
        cfg = load_config(args.config)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rows = [scenario_row(Scenario(cfg, m, b), args.runs, args.seed) for m in INTERNAL_MODELS for b in (3, 4)]
    print(format_rows(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
