"""Fit the open parameters to the human population; leave-one-participant-out CV; claim maps.

    python -m cupball_experiments.fit --budget N --out DIR [--scheduler ADDR] [--resume] [--seed S]
                                      [--cv-budget M] [--claims-budget K] [--grid-size G]
                                      [--participants P ...]

Global optimiser: scipy's differential evolution (``integrality`` for the delay, ``workers`` =
a map over dask.distributed, deferred updating), seeded; the objective is
``objective.objective_value`` (mean nRMSE of the full model's expected trajectory against
all participants, equally weighted, both blocks). Every evaluated point is appended to
DIR/evaluations.jsonl as it completes; ``--resume`` replays the seeded optimiser against that
store, so nothing is computed twice. A second seeded DE run (``--claims-budget``) searches for
the best set under which every claim holds in both blocks (objective + CLAIM_PENALTY per
failing claim), which prices the claims: how much worse that set fits. Output: points.csv, best.yaml (an overlay usable as
``--config``), cv.csv, claim-map figures, report.md.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import yaml
from scipy.optimize import differential_evolution

from cupball_core.cli import add_config, add_output, config_or_exit, output_dir_or_none, parser
from cupball_core.config import nest

from . import openparams as op
from .claims import claims_failing
from .objective import Context, evaluate_points, objective_value
from .sweep import Progress, Store, add_sweep_options, dask_client, run_points

POPSIZE = 6  # population = POPSIZE x 8 open parameters = 48 points per generation
#: Added to the objective (%) per claim and block that does not hold, in the search for the
#: best set under which every claim holds: far above any objective difference, so the search
#: first lowers the number of failing claims, then the objective.
CLAIM_PENALTY = 100.0


class _Map:
    """The ``workers`` map of differential_evolution: the points through ``run_points``."""

    def __init__(self, ctx, store, client, participants, progress, fn, penalty=0.0):
        self.ctx, self.store, self.client, self.participants, self.progress = ctx, store, client, participants, progress
        self.fn, self.calls, self.penalty = fn, 0, penalty

    def value(self, rec: dict) -> float:
        """The searched function: the objective, plus ``penalty`` per failing claim."""
        v = objective_value(rec, self.ctx, self.participants)
        return v + self.penalty * claims_failing(rec) if self.penalty else v

    def __call__(self, func, xs):
        recs = run_points([op.from_vector(x) for x in xs], self.ctx, self.store, self.client, fn=self.fn,
                          progress=self.progress)
        self.calls += len(recs)
        return [self.value(r) for r in recs]


def _unused(x):  # pragma: no cover - the map computes the objective, never this function
    raise AssertionError("evaluations go through the workers map")


def fit(ctx: Context, store: Store, budget: int, seed: int = 0, client=None, participants=None,
        label: str = "fit", report=print, popsize: int = POPSIZE, fn=evaluate_points,
        claims: bool = False) -> tuple[dict, float]:
    """Best point and searched value of a seeded DE run of at most ``budget`` evaluations
    (objective on ``participants``; None = every participant of ``ctx``; ``fn`` evaluates a
    chunk of points, as in ``sweep.run_points``). ``claims``: search for the best point under
    which every claim holds (the objective plus CLAIM_PENALTY per failing claim and block)."""
    pop = popsize * len(op.NAMES)
    maxiter = max(0, budget // pop - 1)
    mapper = _Map(ctx, store, client, participants, Progress(pop, label, every=pop, out=None), fn,
                  CLAIM_PENALTY if claims else 0.0)
    gen = [0]

    def callback(xk, convergence=None):
        gen[0] += 1
        report(f"  {label}: generation {gen[0]}/{maxiter}, {mapper.calls} evaluations, "
               f"best {mapper.value(store.records[op.point_key(op.from_vector(xk))]):.3f}")

    res = differential_evolution(_unused, op.bounds(), popsize=popsize, maxiter=maxiter, seed=seed, polish=False,
                                 init="latinhypercube", updating="deferred", workers=mapper,
                                 integrality=op.integrality(), callback=callback, tol=0.0)
    best = op.from_vector(res.x)
    return best, float(res.fun)


def best_yaml(point: dict, path: Path, base=None) -> Path:
    """Write the point's overlay as a ROS parameter file (``load_config`` reads it)."""
    ov = op.overlay(point, base)
    path.write_text("# fitted open parameters (cupball_experiments.fit); every other parameter as shipped\n"
                    + yaml.safe_dump({"/**": {"ros__parameters": nest(ov)}}, sort_keys=False))
    return path


def main(argv: list[str] | None = None) -> int:
    ap = parser("python -m cupball_experiments.fit", __doc__)
    ap.add_argument("--budget", type=int, default=480, help="evaluations of the main fit")
    ap.add_argument("--cv-budget", type=int, default=None, help="evaluations per CV fold (None: --budget; 0: no CV)")
    ap.add_argument("--grid-size", type=int, default=8, help="points per axis of the claim maps (0: none)")
    ap.add_argument("--claims-budget", type=int, default=None,
                    help="evaluations of the search for the best set under which every claim holds (None: --budget; 0: none)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--popsize", type=int, default=POPSIZE, help="DE population per open parameter")
    add_sweep_options(ap)
    ap.add_argument("--margin", type=float, default=0.5, help="near-optimal: objective within this (percentage points)")
    add_config(ap)
    add_output(ap)
    args = ap.parse_args(argv)
    cfg = config_or_exit(ap, args.config)
    out = output_dir_or_none(args.out, args.force or args.resume)
    if out is None:
        return 2
    base = tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in cfg.to_flat().items())
    ctx = Context(base=base, human_dir=str(args.human),
                  participants=tuple(args.participants) if args.participants else None)
    from .report import write_outputs  # figures and tables (matplotlib) only when run

    store = Store(out / "evaluations.jsonl")
    print(f"fit: {len(store)} points already in {store.path}; budget {args.budget}, seed {args.seed}", flush=True)
    t0 = time.monotonic()
    if args.serial:
        return write_outputs(_run(args, ctx, store, None, cfg), out, ctx, store, args, cfg, time.monotonic() - t0)
    with dask_client(args.scheduler, args.workers) as client:
        print(f"dask: {len(client.scheduler_info()['workers'])} workers at {client.scheduler.address}", flush=True)
        result = _run(args, ctx, store, client, cfg)
    return write_outputs(result, out, ctx, store, args, cfg, time.monotonic() - t0)


def _run(args, ctx: Context, store: Store, client, cfg) -> dict:
    """Shipped point, main fit, LOPO folds and claim maps; returns what the report needs."""
    from .claims import grid_points
    from .cv import lopo

    shipped = op.shipped_point(cfg)
    run_points([shipped], ctx, store, client, progress=False)
    best, value = fit(ctx, store, args.budget, args.seed, client, popsize=args.popsize)
    print(f"best objective {value:.3f} % at {best}", flush=True)
    cv_budget = args.budget if args.cv_budget is None else args.cv_budget
    cv = lopo(ctx, store, cv_budget, args.seed, client, shipped, popsize=args.popsize) if cv_budget else None
    claims_budget = args.budget if args.claims_budget is None else args.claims_budget
    if claims_budget:
        point, searched = fit(ctx, store, claims_budget, args.seed, client, label="claims search",
                              popsize=args.popsize, claims=True)
        print(f"claims search: best {searched:.3f} at {point} "
              f"({claims_failing(store.records[op.point_key(point)])} claim flags failing)", flush=True)
    grids = {}
    if args.grid_size:
        for xname, yname in (("delay_steps", "log10_motor_scale"), ("log10_hold_scale", "log10_sensory_scale")):
            pts = grid_points(best, xname, yname, args.grid_size)
            print(f"claim map {xname} x {yname}: {len(pts)} points", flush=True)
            grids[(xname, yname)] = run_points(pts, ctx, store, client)
    return {"best": best, "value": value, "shipped": shipped, "cv": cv, "grids": grids}


if __name__ == "__main__":
    sys.exit(main())
