"""Profiles beyond the open parameters: the objective and the claims as one parameter the paper
fixes is varied, every open parameter held at a point (a fit's ``best.yaml``, or the shipped set).

    python -m cupball_experiments.profiles [--around best.yaml] [--points 7] --out DIR
                                            [--scheduler ADDR | --serial] [--resume]

Profiled (``PROFILES``): the arm stiffness k_h and damping b_h over the ranges Bazzi et al.'s
later fits were confined to (K = 25-250 N/m, B = 7.5-75 N s/m; docs/input_shaping.md), and
both movement times scaled by 0.8-1.2 (the paper fixes them at the blocks' empirical mean
durations). Each value is one ``objective.evaluate_point`` under the changed configuration,
persisted as it completes (``--resume`` computes only the missing ones). Output: profiles.csv,
profiles.png (objective against each parameter, the points where all claims hold marked),
report.md.
"""
from __future__ import annotations

import csv
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .claims import all_hold, claim_flags
from .objective import Context, evaluate_point


@dataclass(frozen=True)
class Profile:
    """One profiled parameter: dotted Config name (or ``task.movement_time_scale``), range, unit."""

    name: str
    low: float
    high: float
    log: bool
    unit: str
    label: str
    source: str

    def values(self, n: int) -> list[float]:
        """``n`` values over the range (log-spaced when ``log``), the end points included."""
        v = np.geomspace(self.low, self.high, n) if self.log else np.linspace(self.low, self.high, n)
        return [float(x) for x in v]


MOVEMENT_TIME_SCALE = "task.movement_time_scale"
PROFILES = (
    Profile("model.k_h_n_per_m", 25.0, 250.0, True, "N/m", "arm stiffness k_h",
            "Bazzi et al., simulationFolder.m: fits confined to K = 25-250 N/m"),
    Profile("model.b_h_n_s_per_m", 7.5, 75.0, True, "N s/m", "arm damping b_h",
            "Bazzi et al., simulationFolder.m: fits confined to B = 7.5-75 N s/m"),
    Profile(MOVEMENT_TIME_SCALE, 0.8, 1.2, False, "× block mean", "movement times, both blocks",
            "+-20 % around the blocks' empirical mean durations (paper A.3)"),
)


def profile_context(ctx: Context, name: str, value: float) -> Context:
    """``ctx`` with one fixed parameter changed (the movement-time scale multiplies both blocks')."""
    base = dict(ctx.base)
    if name == MOVEMENT_TIME_SCALE:
        times = base.get("task.movement_times_s") or tuple(ctx.config().task.movement_times_s)
        base["task.movement_times_s"] = tuple(t * value for t in times)
    else:
        base[name] = value
    return replace(ctx, base=tuple(base.items()))


def profile_record(item: tuple[str, float], point: dict, ctx: Context) -> dict:
    """The evaluation record of ``point`` with parameter ``item = (name, value)`` changed,
    keyed by the parameter and value (a pure function: runs on Dask workers as it is)."""
    name, value = item
    rec = evaluate_point(point, profile_context(ctx, name, value))
    return {**rec, "key": f"{name}={value!r}", "parameter": name, "value": value}


def write_csv(records: list[dict], path: Path) -> Path:
    flags = sorted({k for r in records for k in claim_flags(r)})
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["parameter", "value", "objective", *flags, "error"])
        for r in records:
            f = claim_flags(r)
            w.writerow([r["parameter"], r["value"], r["objective"], *(f.get(k, "") for k in flags), r.get("error") or ""])
    return path


def figure(records: list[dict], shipped: dict[str, float], path: Path) -> Path:
    """One panel per profile: objective (%) against the value; filled where every claim holds
    in both blocks; the configuration's own value (``shipped``) as a dashed line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, FormatStrFormatter, NullFormatter

    fig, axes = plt.subplots(1, len(PROFILES), figsize=(3.4 * len(PROFILES), 3.0), sharey=True,
                             layout="constrained")
    for ax, prof in zip(np.atleast_1d(axes), PROFILES):
        rs = sorted((r for r in records if r["parameter"] == prof.name and not r.get("error")), key=lambda r: r["value"])
        x = [r["value"] for r in rs]
        ax.plot(x, [r["objective"] for r in rs], "-", color="0.4", lw=1)
        for r in rs:
            ax.plot(r["value"], r["objective"], "o", ms=5, color="C0",
                    mfc="C0" if all_hold(r) else "white")
        ax.axvline(shipped[prof.name], ls="--", lw=0.8, color="0.5")
        if prof.log:
            ax.set_xscale("log")
            ax.xaxis.set_major_locator(FixedLocator([prof.low, np.sqrt(prof.low * prof.high), prof.high]))
            ax.xaxis.set_major_formatter(FormatStrFormatter("%.3g"))
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(f"{prof.label} ({prof.unit})")
    np.atleast_1d(axes)[0].set_ylabel("objective: mean nRMSE (%)")
    fig.legend(handles=[plt.Line2D([], [], marker="o", ls="", color="C0", label="all claims hold, both blocks"),
                        plt.Line2D([], [], marker="o", ls="", color="C0", mfc="white", label="some claim fails"),
                        plt.Line2D([], [], ls="--", color="0.5", label="value of the configuration")],
               loc="outside lower center", ncol=3, frameon=False)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path


def shipped_values(cfg) -> dict[str, float]:
    """The configuration's value of each profiled parameter (movement-time scale: 1)."""
    return {"model.k_h_n_per_m": cfg.model.k_h_n_per_m, "model.b_h_n_s_per_m": cfg.model.b_h_n_s_per_m,
            MOVEMENT_TIME_SCALE: 1.0}


def main(argv: list[str] | None = None) -> int:
    from cupball_core.cli import add_output, config_or_exit, output_dir_or_none, parser
    from cupball_core.outputs import write_report

    from . import openparams as op
    from .sweep import Progress, Store, add_sweep_options, dask_client

    ap = parser("python -m cupball_experiments.profiles", __doc__)
    ap.add_argument("--around", default=None, help="configuration of the open parameters (e.g. a fit's best.yaml; "
                                                   "None: the shipped set)")
    ap.add_argument("--points", type=int, default=7, help="values per profile (>= 2)")
    add_sweep_options(ap)
    add_output(ap)
    args = ap.parse_args(argv)
    if args.points < 2:
        ap.exit(2, f"error: --points {args.points}: expected at least 2\n")
    cfg = config_or_exit(ap, args.around)
    out = output_dir_or_none(args.out, args.force or args.resume)
    if out is None:
        return 2
    point = op.shipped_point(cfg)
    base = tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in cfg.to_flat().items())
    ctx = Context(base=base, human_dir=args.human, participants=tuple(args.participants) if args.participants else None)
    shipped = shipped_values(cfg)  # each profile passes through the --around configuration
    items = [(p.name, v) for p in PROFILES for v in sorted({*p.values(args.points), shipped[p.name]})]
    store = Store(out / "evaluations.jsonl")
    todo = [it for it in items if f"{it[0]}={it[1]!r}" not in store]
    prog = Progress(len(todo), "profile points", every=1)
    t0 = time.monotonic()
    print(f"profiles: {len(items)} points ({len(items) - len(todo)} stored) around {point}", flush=True)

    def done(rec):
        store.add(rec)
        prog.update(rec)

    if args.serial:
        for it in todo:
            done(profile_record(it, point, ctx))
    elif todo:
        from distributed import as_completed

        with dask_client(args.scheduler, args.workers) as client:
            for fut in as_completed(client.map(profile_record, todo, point=point, ctx=ctx, pure=False)):
                done(fut.result())
    recs = [store.records[f"{n}={v!r}"] for n, v in items]
    write_csv(recs, out / "profiles.csv")
    fig = figure(recs, shipped, out / "profiles.png")
    lines = ["# Profiles beyond the open parameters", "",
             f"{len(recs)} points, {time.monotonic() - t0:.0f} s; open parameters at {point}. Objective and "
             "claims as in the fit (expected trajectories); each profile includes the configuration's own value "
             f"({', '.join(f'{k} = {v:g}' for k, v in shipped.items())}).", "",
             "| parameter | range | source | best value | objective there % | objective range % | all claims hold at |",
             "|---|---|---|---|---|---|---|"]
    for p in PROFILES:
        rs = [r for r in recs if r["parameter"] == p.name and not r.get("error")]
        if not rs:
            lines.append(f"| {p.label} | {p.low:g}-{p.high:g} {p.unit} | {p.source} | – | – | – | – |")
            continue
        b = min(rs, key=lambda r: r["objective"])
        held = [f"{r['value']:.3g}" for r in rs if all_hold(r)]
        lines.append(f"| {p.label} | {p.low:g}-{p.high:g} {p.unit} | {p.source} | {b['value']:.3g} | "
                     f"{b['objective']:.3f} | {min(r['objective'] for r in rs):.3f}-{max(r['objective'] for r in rs):.3f} | "
                     f"{', '.join(held) or 'none'} |")
    lines += ["", f"![profiles]({Path(fig).name})", ""]
    write_report(out, lines)
    return 0


if __name__ == "__main__":
    sys.exit(main())
