"""One parameter point evaluated: every internal model and block, the fit objective, the claims.

``evaluate_point(point, ctx)`` is a pure function of the point and the context (the base
configuration as dotted names, the human-data folder and which participants, blocks, models):
it solves the 3 models x 2 blocks (batched through the gain cache, memory only), simulates
each scenario's *expected* trajectory once (noise-free closed loop of the linear plant, which
is the mean of the stochastic runs exactly), evaluates it (``evaluate.evaluate_rollout``, as
``evaluate.evaluate``: the full model against the human trials), and computes the claim facts
from it: two-peak share 1 or 0, the expected ratio as the median, the final x error, and the
residual |phi| amplitude = max |phi| over the last 0.2 s. The record is JSON-ready. Objective
(``objective_value``): the mean over blocks of the mean over participants (equally weighted)
of the mean nRMSE (%) over x, xdot, phi, phidot, as ``calibrate.objective``, plus optional
peak-ratio and peak-timing terms.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from analysis.human import DATA_DIR
from analysis.metrics import peak_stats
from cupball_core.config import Config
from cupball_core.problem import solve_scenarios
from cupball_core.scenario import Scenario

from .batch import Rollout, expected_rollout
from .calibrate import human_trials_by_block
from .claims import claims
from .evaluate import evaluate_rollout
from .openparams import canonical, overlay, point_key

MODELS = ("full", "no_impedance", "rigid")
TAIL_S = 0.2
#: Objective value of a point whose solve did not converge (percent; above any real nRMSE).
FAILED = 1000.0


@dataclass(frozen=True)
class Context:
    """What an evaluation depends on besides the point (hashable, cheap to send to workers)."""

    base: tuple = ()                      # dotted (name, value) pairs over the shipped file
    human_dir: str = str(DATA_DIR)
    participants: tuple | None = None     # None: every bundled participant
    blocks: tuple = (3, 4)
    models: tuple = MODELS
    ratio_weight: float = 0.0             # percent per unit |log(ratio / human median ratio)|
    timing_weight: float = 0.0            # percent per second of |t_peak - human median t_peak|

    def config(self) -> Config:
        return _base_config(self.base)


@lru_cache(maxsize=8)
def _base_config(base: tuple) -> Config:
    return Config().replace(**{k: (list(v) if isinstance(v, tuple) else v) for k, v in base})


@lru_cache(maxsize=8)
def human(human_dir: str, participants: tuple | None) -> dict:
    """block -> participant -> aligned trials (cached per process: workers load it once)."""
    data = human_trials_by_block(Path(human_dir))
    keep = (lambda p: True) if participants is None else (lambda p: p in participants)
    return {b: {p: t for p, t in parts.items() if keep(p)} for b, parts in data.items()}


@lru_cache(maxsize=8)
def experiment(human_dir: str, participants: tuple | None) -> dict:
    """Per block, the human peak statistics (all trials pooled) as ``claims`` expects them,
    and the median time of the velocity maximum (s after onset)."""
    out = {}
    for b, parts in human(human_dir, participants).items():
        trials = [t for ts in parts.values() for t in ts]
        if trials:
            st = peak_stats(trials)
            out[b] = {"n_trials": len(trials), **st,
                      "vmax_time_median_s": float(np.median([np.argmax(a.xdot_filtered) * 0.01 for a in trials]))}
    return out


def scenario_facts(mean: Rollout, row: dict) -> dict:
    """Claim facts of one scenario from its expected trajectory ``mean`` and its ``evaluate``
    row (see the module docstring)."""
    sc = mean.scenario
    tail = max(1, round(TAIL_S / sc.dt_s))
    ratio = row["expected_peak_ratio"]
    two = len(row["expected_peak_times_s"]) >= 2 and np.isfinite(ratio)
    return {"internal_model": sc.internal_model, "block": sc.block, "two_peak_fraction": 1.0 if two else 0.0,
            "peak_ratio_median": float(ratio) if two else None,
            "peak_times_s": row["expected_peak_times_s"],
            "final_x_error_m": row["expected_final_x_error_m"],
            "residual_phi_amplitude_rad": float(np.max(np.abs(mean.state("phi")[0, -tail:]))),
            "iterations": row["iterations"]}


def point_scenarios(point: dict, ctx: Context) -> list[Scenario]:
    """The scenarios of a point: its configuration in every block x internal model (that order)."""
    base = ctx.config()
    cfg = base.replace(**overlay(point, base))
    return [Scenario(cfg, m, b) for b in ctx.blocks for m in ctx.models]


def evaluate_point(point: dict, ctx: Context) -> dict:
    """The record of one point (see the module docstring); a non-converging solve gives
    ``error`` and objective ``FAILED`` instead of raising."""
    return evaluate_points([point], ctx)[0]


def evaluate_points(points: list[dict], ctx: Context) -> list[dict]:
    """``evaluate_point`` of each point, all their scenarios solved first in one batched call
    (same-shape problems of every point together); the unit of work of a sweep task. A
    record's ``seconds``: its share of the batched solve plus its own evaluation (s)."""
    t0 = time.perf_counter()
    points = [canonical(p) for p in points]
    scenarios = [point_scenarios(p, ctx) for p in points]
    solutions = solve_scenarios([sc for scs in scenarios for sc in scs], use_disk=False)
    share = (time.perf_counter() - t0) / max(1, len(points))
    n = len(ctx.blocks) * len(ctx.models)
    return [_record(p, scs, solutions[i * n:(i + 1) * n], ctx, share)
            for i, (p, scs) in enumerate(zip(points, scenarios))]


def _record(point: dict, scenarios: list[Scenario], solutions: list, ctx: Context, seconds: float) -> dict:
    """The record of a canonical point from its scenarios and their solutions (or the
    ``RuntimeError`` of a solve that did not converge); ``seconds`` (s) spent on it so far."""
    t0 = time.perf_counter()
    rec = {"key": point_key(point), "point": point, "error": None}
    failed = [f"{sc.internal_model} b{sc.block}: {s}" for sc, s in zip(scenarios, solutions)
              if isinstance(s, RuntimeError)]
    if failed:
        rec.update(error="; ".join(failed), objective=FAILED, seconds=seconds + time.perf_counter() - t0)
        return rec
    hum = human(ctx.human_dir, ctx.participants)
    blocks, facts = {}, []
    for sc in scenarios:
        full = sc.internal_model == "full"
        mean = expected_rollout(sc)   # one simulation per scenario, for the row and the facts
        row = evaluate_rollout(mean, human=hum.get(sc.block) if full else None)
        facts.append(scenario_facts(mean, row))
        if full:
            blocks[str(sc.block)] = {"mean_nrmse": row.get("mean_nrmse"),
                                     "by_participant": {p: float(np.mean(list(v.values())))
                                                        for p, v in row.get("nrmse_by_participant", {}).items()}}
    rec["blocks"] = blocks
    rec["scenarios"] = facts
    rec["claims"] = [{k: c[k] for k in ("block", "claim", "holds")}
                     for c in claims({"scenarios": facts, "experiment": experiment(ctx.human_dir, ctx.participants)})]
    rec["objective"] = objective_value(rec, ctx)
    rec["seconds"] = seconds + time.perf_counter() - t0
    return rec


def fold_nrmse(rec: dict, participants=None) -> float:
    """Mean over blocks of the equally weighted mean over ``participants`` (None: all stored)
    of their mean nRMSE (%); NaN when the record failed or no participant is in any block."""
    if rec.get("error") or "blocks" not in rec:
        return float("nan")
    vals = []
    for blk in rec["blocks"].values():
        ps = [v for p, v in blk["by_participant"].items() if participants is None or p in participants]
        if ps:
            vals.append(np.mean(ps))
    return float(np.mean(vals)) if vals else float("nan")


def objective_value(rec: dict, ctx: Context, participants=None) -> float:
    """Objective (%) of a record: ``fold_nrmse`` plus the optional ratio and timing terms of the
    full model against the human medians; ``FAILED`` for a failed record."""
    value = fold_nrmse(rec, participants)
    if not np.isfinite(value):
        return FAILED
    if ctx.ratio_weight or ctx.timing_weight:
        exp = experiment(ctx.human_dir, ctx.participants)
        for s in rec["scenarios"]:
            e = exp.get(s["block"])
            if s["internal_model"] != "full" or not e:
                continue
            if ctx.ratio_weight:
                r = s["peak_ratio_median"]
                value += ctx.ratio_weight * (abs(np.log(r / e["peak_ratio_median"])) if r else 1.0) / len(ctx.blocks)
            if ctx.timing_weight and s["peak_times_s"]:
                value += ctx.timing_weight * abs(max(s["peak_times_s"][:2]) - e["vmax_time_median_s"]) / len(ctx.blocks)
    return float(value)
