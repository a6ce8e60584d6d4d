"""The paper's three claims evaluated on scenario facts, and the claim map over parameter points.

    python -m cupball_experiments.claims --grid delay_steps=3:12:10 log10_motor_scale=-1.3:0.18:9
                                         --around best.yaml --out DIR [--scheduler ADDR] [--resume]

``claims(summary)`` takes per-model scenario facts (two-peak share, median peak ratio, final
x error, residual |phi| amplitude over the last 0.2 s) and the human peak ratios per block;
the main job passes the stochastic runs' facts, the sweeps the expected trajectories' facts
(``objective.scenario_facts``). The CLI evaluates a 2-D grid of two open parameters (the
others at the point of ``--around``: a fit's ``best.yaml``, or the shipped set) and writes
points.csv, one heat map per claim and block, and report.md.
"""
from __future__ import annotations

import sys

#: Thresholds of the claims (stated in the report): the ball counts as stabilised when its
#: residual oscillation amplitude over the last 0.2 s is below this (rad; 5 mm of ball travel
#: at l = 0.5 m), the target as reached when the mean final error is below this (m).
STABLE_PHI_RAD = 0.01
TARGET_TOL_M = 0.01


def claims(summary: dict) -> list[dict]:
    """Each claim of the paper, the measured value and whether it holds."""
    sc = {(s["internal_model"], s["block"]): s for s in summary["scenarios"]}
    exp = summary["experiment"]
    rows = []
    for b in sorted({s["block"] for s in summary["scenarios"]}):
        full, rigid, noimp = sc.get(("full", b)), sc.get(("rigid", b)), sc.get(("no_impedance", b))
        e = exp.get(b) or exp.get(str(b))
        if full and e and e["peak_ratios"]:
            lo, hi = min(e["peak_ratios"]), max(e["peak_ratios"])
            med = full["peak_ratio_median"]
            ok = full["two_peak_fraction"] >= 0.5 and med is not None and lo <= med <= hi
            rows.append({"block": b, "claim": "full model: two velocity peaks, ratio inside the human range",
                         "measured": f"{full['two_peak_fraction']:.0%} of runs with two peaks; median ratio "
                                     f"{med if med is None else round(med, 3)}; human range {lo:.3f}-{hi:.3f} "
                                     f"(median {e['peak_ratio_median']:.3f})",
                         "holds": bool(ok)})
        if rigid and full:
            ok = rigid["residual_phi_amplitude_rad"] >= STABLE_PHI_RAD
            rows.append({"block": b, "claim": "rigid model fails to stabilise the ball by the end",
                         "measured": f"residual abs(phi) amplitude rigid {rigid['residual_phi_amplitude_rad']:.4f} rad "
                                     f"(stable < {STABLE_PHI_RAD}); for comparison full "
                                     f"{full['residual_phi_amplitude_rad']:.4f} rad",
                         "holds": bool(ok)})
        if noimp:
            ok = abs(noimp["final_x_error_m"]) >= TARGET_TOL_M and noimp["two_peak_fraction"] < 0.5
            rows.append({"block": b, "claim": "no-impedance model misses the target and loses the second peak",
                         "measured": f"final x error {noimp['final_x_error_m'] * 1000:.1f} mm (reached < "
                                     f"{TARGET_TOL_M * 1000:.0f} mm); {noimp['two_peak_fraction']:.0%} of runs "
                                     f"with two peaks",
                         "holds": bool(ok)})
    return rows


#: Short names of the claims, in the order ``claims`` returns them per block.
CLAIM_NAMES = {"full model: two velocity peaks, ratio inside the human range": "full_two_peaks_ratio",
               "rigid model fails to stabilise the ball by the end": "rigid_unstable",
               "no-impedance model misses the target and loses the second peak": "noimp_misses_no_peak"}


def claim_flags(record: dict) -> dict[str, bool]:
    """``{"<short name>_b<block>": holds}`` of an evaluation record (empty when it failed)."""
    return {f"{CLAIM_NAMES[c['claim']]}_b{c['block']}": bool(c["holds"]) for c in record.get("claims", [])}


def claims_failing(record: dict) -> int:
    """How many claim-and-block flags of a record do not hold (all six for a failed record)."""
    flags = claim_flags(record)
    return sum(not v for v in flags.values()) if flags else 2 * len(CLAIM_NAMES)


def all_hold(record: dict) -> bool:
    """Whether every claim holds in every block of a record (False for a failed one)."""
    flags = claim_flags(record)
    return bool(flags) and all(flags.values())


def grid_points(center: dict, xname: str, yname: str, n: int, ranges: dict | None = None) -> list[dict]:
    """An n x n grid over two open parameters (their bounds, or ``ranges[name] = (lo, hi)``),
    the other parameters at ``center``; an integer parameter takes the distinct rounded values."""
    import numpy as np

    from .openparams import BY_NAME, canonical

    def axis(name):
        p = BY_NAME[name]
        lo, hi = (ranges or {}).get(name, (p.low, p.high))
        v = np.linspace(lo, hi, n)
        return np.unique(np.round(v)).astype(int).tolist() if p.integer else v.tolist()

    return [canonical({**center, xname: x, yname: y}) for y in axis(yname) for x in axis(xname)]


LABELS = {"delay_steps": ("sensory delay", lambda v: v * 10, "ms"),
          "log10_motor_scale": ("signal-dependent motor noise c", lambda v: 10.0 ** v, "–, log axis"),
          "log10_hold_scale": ("hold-weight scale s", lambda v: 10.0 ** v, "–, log axis"),
          "log10_sensory_scale": ("sensory-noise scale", lambda v: 10.0 ** v, "× shipped, log axis"),
          "log10_estimation_scale": ("estimation-noise scale", lambda v: 10.0 ** v, "× shipped, log axis"),
          "log10_ratio_xdot": ("xdot weight ratio", lambda v: 10.0 ** v, "× Todorov, log axis"),
          "log10_ratio_phi": ("phi weight ratio", lambda v: 10.0 ** v, "× l², log axis"),
          "log10_ratio_phidot": ("phidot weight ratio", lambda v: 10.0 ** v, "× (0.2 l)², log axis")}


def claim_map_figure(records: list[dict], xname: str, yname: str, marks: dict, path):
    """Heat map of the objective over a 2-D grid, one panel per claim and block, the region
    where the claim holds hatched, ``marks`` (label -> point) drawn as markers. Saves ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.patches import Patch

    xs = sorted({r["point"][xname] for r in records})
    ys = sorted({r["point"][yname] for r in records})
    obj = np.full((len(ys), len(xs)), np.nan)
    names = sorted({k for r in records for k in claim_flags(r)})
    held = {k: np.full((len(ys), len(xs)), np.nan) for k in names}
    for r in records:
        i, j = ys.index(r["point"][yname]), xs.index(r["point"][xname])
        obj[i, j] = r["objective"] if not r.get("error") else np.nan
        for k, v in claim_flags(r).items():
            held[k][i, j] = float(v)
    fx, fy = LABELS[xname][1], LABELS[yname][1]
    X, Y = np.array([fx(v) for v in xs]), np.array([fy(v) for v in ys])
    blocks = sorted({k.rsplit("_b", 1)[1] for k in names})
    kinds = list(dict.fromkeys(k.rsplit("_b", 1)[0] for k in names))
    fig, axes = plt.subplots(len(blocks), len(kinds), figsize=(4.2 * len(kinds), 3.6 * len(blocks)),
                             squeeze=False, constrained_layout=True)
    vmin, vmax = np.nanmin(obj), np.nanpercentile(obj, 95)
    for bi, b in enumerate(blocks):
        for ki, kind in enumerate(kinds):
            ax = axes[bi, ki]
            mesh = ax.pcolormesh(X, Y, obj, shading="nearest", cmap="viridis_r", vmin=vmin, vmax=vmax)
            h = held.get(f"{kind}_b{b}")
            if h is not None and np.nanmax(h) > 0:  # hatch every grid cell where the claim holds
                cells = ax.pcolor(X, Y, np.ma.masked_where(h != 1, h), shading="nearest", hatch="///",
                                  edgecolor="black", linewidth=0)
                cells.set_facecolor("none")
            for (label, p), m in zip(marks.items(), ("*", "o", "s")):
                ax.plot(fx(p[xname]), fy(p[yname]), m, ms=13 if m == "*" else 8, mfc="red" if m == "*" else "white",
                        mec="black", mew=1.0, label=label, linestyle="none")
            if not LABELS[xname][2].startswith("ms") and "log" in LABELS[xname][2]:
                ax.set_xscale("log")
            if "log" in LABELS[yname][2]:
                ax.set_yscale("log")
            ax.set_title(f"block {b}: {kind.replace('_', ' ')}", fontsize=10)
            ax.set_xlabel(f"{LABELS[xname][0]} ({LABELS[xname][2].replace(', log axis', '')})")
            ax.set_ylabel(f"{LABELS[yname][0]} ({LABELS[yname][2].replace(', log axis', '')})")
    fig.colorbar(mesh, ax=axes, label="objective: mean nRMSE (%), full model vs humans", shrink=0.8)
    handles = [Patch(facecolor="none", hatch="///", edgecolor="black", label="claim holds")]
    handles += axes[0, 0].get_legend_handles_labels()[0]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), frameon=False)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    """CLI: a claim map over a 2-D grid (see the module docstring)."""
    import time
    from pathlib import Path

    from cupball_core.cli import add_output, config_or_exit, output_dir_or_none, parser
    from cupball_core.outputs import write_report

    from . import openparams as op
    from .objective import Context
    from .report import points_csv
    from .sweep import Store, add_sweep_options, dask_client, run_points

    ap = parser("python -m cupball_experiments.claims", __doc__)
    ap.add_argument("--grid", nargs=2, required=True, metavar="NAME=LO:HI:N",
                    help=f"two open parameters and their ranges (search coordinates); names: {', '.join(op.NAMES)}")
    ap.add_argument("--around", default=None, help="configuration (e.g. a fit's best.yaml) of the other parameters "
                                                   "(None: the shipped set)")
    add_sweep_options(ap)
    add_output(ap)
    args = ap.parse_args(argv)
    specs = {}
    for g in args.grid:
        name, _, rng = g.partition("=")
        try:
            lo, hi, n = rng.split(":")
            specs[name] = (float(lo), float(hi), int(n))
        except ValueError:
            ap.exit(2, f"error: --grid {g!r}: expected NAME=LO:HI:N\n")
        if name not in op.NAMES:
            ap.exit(2, f"error: --grid {name!r}: not an open parameter ({', '.join(op.NAMES)})\n")
    (xname, (xl, xh, n)), (yname, (yl, yh, _)) = specs.items()
    cfg = config_or_exit(ap, args.around)
    out = output_dir_or_none(args.out, args.force or args.resume)
    if out is None:
        return 2
    center = op.shipped_point(cfg)
    pts = grid_points(center, xname, yname, n, {xname: (xl, xh), yname: (yl, yh)})
    base = tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in cfg.to_flat().items())
    ctx = Context(base=base, human_dir=args.human, participants=tuple(args.participants) if args.participants else None)
    store = Store(out / "evaluations.jsonl")
    t0 = time.monotonic()
    print(f"claim map {xname} x {yname}: {len(pts)} points ({len(store)} stored)", flush=True)
    if args.serial:
        recs = run_points(pts, ctx, store)
    else:
        with dask_client(args.scheduler, args.workers) as client:
            recs = run_points(pts, ctx, store, client)
    points_csv(recs, out / "points.csv")
    fig = claim_map_figure(recs, xname, yname, {"--around point": center}, out / f"claims_{xname}_{yname}.png")
    lines = [f"# Claim map {xname} x {yname}", "", f"{len(recs)} points, {time.monotonic() - t0:.0f} s; other "
             f"parameters at {center}. Claim facts from expected trajectories (objective.scenario_facts); "
             f"thresholds: stabilised below {STABLE_PHI_RAD} rad, target reached within {TARGET_TOL_M * 1000:.0f} mm.",
             "", "| claim | share of grid points where it holds |", "|---|---|"]
    for k in sorted({k for r in recs for k in claim_flags(r)}):
        lines.append(f"| {k} | {sum(claim_flags(r).get(k, False) for r in recs) / len(recs):.0%} |")
    lines += ["", f"![claim map]({Path(fig).name})", ""]
    write_report(out, lines)
    return 0


if __name__ == "__main__":
    sys.exit(main())
