"""Output folder of a fit: points.csv, best.yaml, cv.csv, claim maps, Monte Carlo check, report.md."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from analysis.align import VARIABLES, align_states
from analysis.population import participant_errors
from cupball_core.outputs import write_report
from cupball_core.scenario import Scenario

from . import openparams as op
from .batch import simulate
from .claims import STABLE_PHI_RAD, TARGET_TOL_M, all_hold, claim_flags, claim_map_figure, claims_failing
from .objective import Context, human


def points_csv(records: list[dict], path: Path) -> Path:
    """One row per record: key, coordinates, objective, nRMSE per block, claim flags, error."""
    flags = sorted({k for r in records for k in claim_flags(r)})
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["key", *op.NAMES, "objective", "nrmse_b3", "nrmse_b4", *flags, "error", "seconds"])
        for r in records:
            b = r.get("blocks", {})
            f = claim_flags(r)
            w.writerow([r["key"], *(r["point"][n] for n in op.NAMES), r["objective"],
                        b.get("3", {}).get("mean_nrmse", ""), b.get("4", {}).get("mean_nrmse", ""),
                        *(f.get(k, "") for k in flags), r.get("error") or "", round(r.get("seconds", 0), 3)])
    return path


def monte_carlo_nrmse(ctx: Context, point: dict, runs: int = 10, seed: int = 0) -> float:
    """Mean nRMSE (%) of the mean of ``runs`` stochastic runs of the full model (batch
    simulator) against the trials: mean over blocks of the participant-equal mean over variables
    (``analysis.population.participant_errors``)."""
    cfg = ctx.config().replace(**op.overlay(point, ctx.config()))
    vals = []
    for b, sets in human(ctx.human_dir, ctx.participants).items():
        if b not in ctx.blocks or not sets:
            continue
        r = simulate(Scenario(cfg, "full", b), runs, seed)
        across = participant_errors(sets, align_states(r.states, r.x, cfg.task.dt_s))["across"]["nrmse"]
        vals.append(np.mean([across[v]["mean"] for v in VARIABLES]))
    return float(np.mean(vals))


def claim_summary(records: list[dict], margin: float) -> dict:
    """Best record, the share of near-optimal records (objective <= best + margin) where each
    claim holds, the best record under which every claim holds, and the record with the fewest
    failing claims (then the lowest objective)."""
    ok = [r for r in records if not r.get("error")]
    best = min(ok, key=lambda r: r["objective"])
    near = [r for r in ok if r["objective"] <= best["objective"] + margin]
    names = sorted({k for r in ok for k in claim_flags(r)})
    shares = {k: float(np.mean([claim_flags(r).get(k, False) for r in near])) for k in names}
    shares_all = {k: float(np.mean([claim_flags(r).get(k, False) for r in ok])) for k in names}
    holding = [r for r in ok if all_hold(r)]
    return {"best": best, "near": len(near), "n": len(ok), "shares_near": shares, "shares_all": shares_all,
            "all_hold_share_near": float(np.mean([all_hold(r) for r in near])),
            "best_all_hold": min(holding, key=lambda r: r["objective"]) if holding else None,
            "fewest_failing": min(ok, key=lambda r: (claims_failing(r), r["objective"]))}


def write_outputs(result: dict, out: Path, ctx: Context, store, args, cfg, seconds: float) -> int:
    """Write the fit's output folder (see the module docstring); returns the exit status 0."""
    from .fit import CLAIM_PENALTY, best_yaml

    records = list(store.records.values())
    points_csv(records, out / "points.csv")
    best_yaml(result["best"], out / "best.yaml", cfg)
    summ = claim_summary(records, args.margin)
    shipped_rec = store.records[op.point_key(result["shipped"])]
    best_rec = store.records[op.point_key(result["best"])]
    figs = []
    for (x, y), recs in result["grids"].items():
        figs.append(claim_map_figure(recs, x, y, {"fitted optimum": result["best"],
                                                      "shipped (these 2 coordinates)": result["shipped"]},
                                     out / f"claims_{x}_{y}.png").name)
    mc = {k: monte_carlo_nrmse(ctx, p) for k, p in (("fitted", result["best"]), ("shipped", result["shipped"]))}
    L = ["# Fit of the open parameters to the human population", "",
         f"{len(records)} evaluated points ({summ['n']} converged), budget {args.budget}, seed {args.seed}, "
         f"{seconds:.0f} s. Objective: mean over blocks 3 and 4 of the participant-equal mean nRMSE (%) over "
         "x, xdot, phi, phidot of the full model's expected trajectory (calibrate.objective).", "",
         "| set | objective % (expected trajectory) | Monte Carlo mean of 10 runs % | claims holding |",
         "|---|---|---|---|"]
    for name, rec in (("shipped", shipped_rec), ("fitted", best_rec)):
        f = claim_flags(rec)
        L.append(f"| {name} | {rec['objective']:.3f} | {mc[name]:.3f} | {sum(f.values())}/{len(f)} |")
    L += ["", "Fitted point (search coordinates; `best.yaml` holds the Config overlay):", "", "| parameter | shipped | fitted |",
          "|---|---|---|"]
    L += [f"| {n} | {result['shipped'][n]:.4g} | {result['best'][n]:.4g} |" for n in op.NAMES]
    if result["cv"]:
        L += ["", "## Leave-one-participant-out cross-validation (nRMSE %, mean over blocks and variables)", "",
              "| participant | fitted on the others | shipped | within-participant ceiling |", "|---|---|---|---|"]
        L += [f"| {r['participant']} | {r['heldout_fit']:.2f} | {r['heldout_shipped']:.2f} | {r['within_ceiling']:.2f} |"
              for r in result["cv"]]
        m = {k: np.mean([r[k] for r in result["cv"]]) for k in ("heldout_fit", "heldout_shipped", "within_ceiling")}
        L.append(f"| mean | {m['heldout_fit']:.2f} | {m['heldout_shipped']:.2f} | {m['within_ceiling']:.2f} |")
        with (out / "cv.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["participant", "heldout_fit", "heldout_shipped", "within_ceiling", "train_objective"])
            for r in result["cv"]:
                w.writerow([r["participant"], r["heldout_fit"], r["heldout_shipped"], r["within_ceiling"], r["train_objective"]])
    L += ["", f"## Claims over the evaluated points (margin {args.margin} percentage points)", "",
          "Claim facts from the expected trajectories (not stochastic runs): two-peak share 1/0, the expected ratio, "
          f"final x error (reached < {TARGET_TOL_M * 1000:.0f} mm), max |phi| over the last 0.2 s (stable < "
          f"{STABLE_PHI_RAD} rad); human ratio range: all trials of the block pooled.", "",
          f"| claim | share, {summ['near']} near-optimal points | share, all {summ['n']} points |", "|---|---|---|"]
    L += [f"| {k} | {summ['shares_near'][k]:.0%} | {summ['shares_all'][k]:.0%} |" for k in summ["shares_near"]]
    L.append(f"| all claims, both blocks | {summ['all_hold_share_near']:.0%} | |")
    b = summ["best_all_hold"]
    budget = args.budget if getattr(args, "claims_budget", None) is None else args.claims_budget
    L += ["", f"Searched for it: a DE run of {budget} evaluations minimising the objective plus "
          f"{CLAIM_PENALTY:g} per failing claim and block, beside every other evaluated point." if budget else
          "Not searched for (--claims-budget 0): from the evaluated points only."]
    L += ["", ("Best point under which all claims hold: objective "
               f"{b['objective']:.3f} %, {b['objective'] - summ['best']['objective']:+.3f} points worse than the best "
               f"evaluated ({summ['best']['objective']:.3f} %): {b['point']}" if b else
               "No evaluated point makes all claims hold in both blocks."), ""]
    if not b:
        c = summ["fewest_failing"]
        fails = [k for k, v in claim_flags(c).items() if not v]
        facts = "; ".join(f"{s['internal_model']} b{s['block']}: final x error {s['final_x_error_m'] * 1000:.1f} mm, "
                          f"{'two peaks' if s['two_peak_fraction'] else 'one peak'}" for s in c["scenarios"])
        L += [f"Closest: {len(claim_flags(c)) - len(fails)} of {len(claim_flags(c))} claim flags hold at objective "
              f"{c['objective']:.3f} % ({c['objective'] - summ['best']['objective']:+.3f} points against the best), "
              f"failing {', '.join(fails)}; {facts}; point {c['point']}.", ""]
    L += [f"![claim map]({f})" for f in figs]
    write_report(out, L)
    return 0
