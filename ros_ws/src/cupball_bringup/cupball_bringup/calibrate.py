"""Calibrate the one free cost scale against the human data, once, for every participant.

    python -m cupball_bringup.calibrate [--human DIR] [--config FILE]

The hold-phase weights are Q = s * d'd with d = diag(1, 0.2, l, 0.2 l) on (x, xdot, phi,
phidot): the ratios of Todorov's (2005) reaching example (position 1, velocity 0.2), with the
ball angle counted as the ball's displacement l*phi. Only the scale s is calibrated: for each
s on a log grid, the full internal model's expected trajectory (noise-free closed loop of the
true plant) of blocks 3 and 4 is aligned like the data (Appendix A) and compared with every
human trial; the objective is the mean nRMSE over x, xdot, phi, phidot, trials and blocks.
The script prints the objective per s and the best s; docs/parameters.md records the result
and a test checks that the shipped cupball.yaml holds the best s of the shipped grid.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from analysis.align import VARIABLES, align_uniform, truncate
from analysis.human import DATA_DIR
from analysis.metrics import peaks_of, rmse_table
from analysis.pipeline import analyse_human
from cupball_plant.params import Config, load_config
from cupball_plant.scenario import Scenario
from ofc_controller.problem import solve_scenario

from .batch import expected_rollout

GRID_LOG10 = np.arange(3.0, 8.01, 0.25)


def hold_weights(scale: float, length_m: float) -> list[float]:
    """s * diag(d)^2 with d = (1, 0.2, l, 0.2 l)."""
    return [scale * w for w in (1.0, 0.2**2, length_m**2, (0.2 * length_m) ** 2)]


def objective(cfg: Config, human_by_block: dict) -> float:
    """Mean nRMSE (%) of the full model's expected trajectory against the human trials."""
    values = []
    for block, trials in human_by_block.items():
        sc = Scenario(cfg, "full", block)
        r = expected_rollout(sc, solve_scenario(sc))
        names = sc.plant.states
        sim = align_uniform({v: r.x[0, :, names.index(v)] for v in VARIABLES}, sc.dt_s)
        _, (h, (s,)) = truncate([trials, [sim]])
        table = rmse_table(h, s.data)
        values += [np.mean(table["nrmse"][v]) for v in VARIABLES]
    return float(np.mean(values))


def calibrate(cfg: Config, human_by_block: dict, grid=GRID_LOG10, report=print) -> float:
    """Return the best scale s of the grid (and report the objective of every s)."""
    best = (np.inf, None)
    for lg in grid:
        c = cfg.replace(**{"cost.hold_weights": hold_weights(10.0**lg, cfg.model.length_m)})
        try:
            value = objective(c, human_by_block)
        except (RuntimeError, ValueError) as exc:  # a scale whose solve fails is skipped, said so
            report(f"  s = 1e{lg:.2f}: skipped ({exc})")
            continue
        report(f"  s = 1e{lg:.2f}: mean nRMSE {value:6.2f} %")
        best = min(best, (value, lg))
    if best[1] is None:
        raise RuntimeError("no scale of the grid could be evaluated")
    return float(10.0 ** best[1])


def sensitivity(cfg: Config, scales_log10=(4, 5, 6, 7), block: int = 3, report=print) -> list[dict]:
    """Peak ratio, final error and final |phi| of each internal model's expected trajectory
    for several hold-weight scales (the data constrain s only weakly; see docs/parameters.md)."""
    rows = []
    for lg in scales_log10:
        c = cfg.replace(**{"cost.hold_weights": hold_weights(10.0**lg, cfg.model.length_m)})
        for model in ("full", "no_impedance", "rigid"):
            sc = Scenario(c, model, block)
            r = expected_rollout(sc, solve_scenario(sc))
            names = sc.plant.states
            pk = peaks_of(align_uniform({v: r.x[0, :, names.index(v)] for v in VARIABLES}, sc.dt_s))
            rows.append({"s": 10.0**lg, "internal_model": model, "peak_ratio": pk.ratio,
                         "final_x_error_m": float(r.x[0, -1, 0]), "final_phi_abs_rad": float(abs(r.x[0, -1, 2]))})
            report(f"  s = 1e{lg:g}  {model:<13} ratio {pk.ratio:6.3f}  x(T) {r.x[0, -1, 0] * 1000:+5.1f} mm  "
                   f"|phi(T)| {abs(r.x[0, -1, 2]):.4f} rad")
    return rows


def human_trials_by_block(folder: Path) -> dict:
    hs = analyse_human(sorted(Path(folder).rglob("*.csv")))
    if hs.errors:
        raise ValueError("; ".join(hs.errors))
    out: dict = {}
    for a, row in zip(hs.trials, hs.rows):
        out.setdefault(row["block"], []).append(a)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cupball_bringup.calibrate", description=__doc__.split("\n\n")[0])
    ap.add_argument("--human", default=str(DATA_DIR), help="folder of trial CSVs (default: bundled S1)")
    ap.add_argument("--config", help="configuration whose other parameters are kept")
    ap.add_argument("--sensitivity", action="store_true",
                    help="also print each model's expected peak ratio, final error and |phi| for s = 1e4..1e7")
    args = ap.parse_args(argv)
    try:
        cfg = load_config(args.config)
        human = human_trials_by_block(Path(args.human))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"calibrating the hold-weight scale on {sum(map(len, human.values()))} trials "
          f"(blocks {sorted(human)}):")
    s = calibrate(cfg, human)
    print(f"best s = {s:.6g}; cost.hold_weights = {hold_weights(s, cfg.model.length_m)}")
    if args.sensitivity:
        print("sensitivity (block 3, expected trajectories of the true plant):")
        sensitivity(cfg)
    return 0


if __name__ == "__main__":
    sys.exit(main())
