"""Open parameters, the batched cache path, the DE fit with resume, a CI-sized fit command."""
import sys

import cloudpickle
import numpy as np
import pytest

from cupball_core import gain_cache
from cupball_core.config import load_config
from cupball_core.problem import solve_scenario, solve_scenarios
from cupball_core.scenario import Scenario
from cupball_experiments import openparams as op
from cupball_experiments.fit import best_yaml, fit
from cupball_experiments.objective import Context, fold_nrmse
from cupball_experiments.sweep import Store

import test_sweep

cloudpickle.register_pickle_by_value(sys.modules[__name__])


def test_shipped_point_overlays_back_to_the_shipped_file(config, tmp_path):
    """The shipped coordinates reproduce cupball.yaml; best.yaml loads as a --config."""
    p = op.shipped_point(config)
    assert p["delay_steps"] == 5 and p["log10_hold_scale"] == pytest.approx(3.75, abs=1e-12)
    cfg = config.replace(**op.overlay(p, config))
    assert cfg.sensing == config.sensing
    np.testing.assert_allclose(cfg.cost.hold_weights, config.cost.hold_weights, rtol=1e-12)
    q = {**p, "delay_steps": 9, "log10_motor_scale": 0.0}
    loaded = load_config(best_yaml(q, tmp_path / "best.yaml"))
    assert loaded.sensing.delay_steps == 9 and loaded.noise.motor_scale == 1.0
    assert loaded.model == config.model and loaded.task == config.task
    assert all(op.in_bounds({**p, n: getattr(op.BY_NAME[n], e)}) for n in op.NAMES for e in ("low", "high"))


def test_batched_cache_path_equals_single_solves(config, monkeypatch):
    """solve_scenarios (kalman_lqg_batch through the cache) against solve_scenario one at a time
    (kalman_lqg): L and K to 1e-9 relative, same iterations; then served from memory.
    Broken once: the batch results matched to the wrong keys (zip over a reversed list) -> fails."""
    scs = [Scenario(config.replace(**{"noise.motor_scale": m}), model, 3)
           for m in (0.3, 0.6) for model in ("full", "rigid", "no_impedance")]
    monkeypatch.setattr(gain_cache, "_memory", {})
    single = [solve_scenario(sc) for sc in scs]
    monkeypatch.setattr(gain_cache, "_memory", {})
    batched = solve_scenarios(scs, use_disk=False)
    for a, b in zip(single, batched):
        assert a.iterations == b.iterations
        for x, y in ((a.L, b.L), (a.K, b.K)):
            assert np.max(np.abs(x - y)) <= 1e-9 * np.max(np.abs(x))
    monkeypatch.setattr("cupball_core.kalman_lqg_batch.solve_problems",
                        lambda *a, **k: pytest.fail("solved again despite the cache"))
    assert all(x is y for x, y in zip(solve_scenarios(scs, use_disk=False), batched))


def test_fit_resumes_without_recomputing(tmp_path):
    """A DE fit interrupted after its first generation and resumed from the store evaluates
    exactly the points the uninterrupted fit evaluates, and finds the same optimum.
    Broken once: fit() without its seed -> the resumed run's points are not in the store."""
    ctx = Context()
    test_sweep.CALLS.clear()
    ref = fit(ctx, Store(tmp_path / "ref.jsonl"), 40, seed=3, popsize=1, fn=test_sweep.fake, report=lambda *_: None)
    n_ref = len(test_sweep.CALLS)
    assert n_ref == 40                                  # 8 initial + 4 generations of 8
    test_sweep.CALLS.clear()

    def stop_after_16(points, c):
        if len(test_sweep.CALLS) >= 16:
            raise KeyboardInterrupt
        return test_sweep.fake(points, c)

    with pytest.raises(KeyboardInterrupt):
        fit(ctx, Store(tmp_path / "r.jsonl"), 40, seed=3, popsize=1, fn=stop_after_16, report=lambda *_: None)
    first = len(test_sweep.CALLS)
    test_sweep.CALLS.clear()
    res = fit(ctx, Store(tmp_path / "r.jsonl"), 40, seed=3, popsize=1, fn=test_sweep.fake, report=lambda *_: None)
    assert first + len(test_sweep.CALLS) == n_ref and res == ref
    rec = Store(tmp_path / "r.jsonl").records[op.point_key(res[0])]
    assert fold_nrmse(rec, ["B"]) == 2 * fold_nrmse(rec, ["A"])


def test_fit_command_ci_sized(tmp_path):
    """The whole command at CI size: 2 participants, population 8, 16 evaluations, 2-fold CV,
    an 8-evaluation claims search, 2 x 2 claim maps, serial. Output files exist; best.yaml loads; CV rows per participant."""
    from cupball_experiments.fit import main

    out = tmp_path / "fit"
    args = ["--budget", "16", "--popsize", "1", "--cv-budget", "8", "--claims-budget", "8", "--grid-size", "2",
            "--participants", "AK", "AP",
            "--serial", "--out", str(out)]
    assert main(args) == 0
    for f in ("points.csv", "best.yaml", "cv.csv", "report.md", "claims_delay_steps_log10_motor_scale.png"):
        assert (out / f).exists(), f
    load_config(out / "best.yaml")
    cv = (out / "cv.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in cv[1:]] == ["AK", "AP"]
    text = (out / "report.md").read_text()
    assert "within-participant ceiling" in text and "Monte Carlo mean of 10 runs" in text
    assert "a DE run of 8 evaluations minimising the objective plus 100 per failing claim" in text
    assert main(args) == 2


def claims_fake(points, ctx):
    """``test_sweep.fake`` with every claim holding exactly where the delay is >= 10 steps
    (the fake objective's optimum lies at the lower bound, 3 steps)."""
    from cupball_experiments.claims import CLAIM_NAMES

    recs = test_sweep.fake(points, ctx)
    for r in recs:
        ok = r["point"]["delay_steps"] >= 10
        r["claims"] = [{"claim": c, "block": b, "holds": ok} for c in CLAIM_NAMES for b in (3, 4)]
    return recs


def test_claims_search_finds_the_best_point_where_every_claim_holds(tmp_path):
    """Constructed case: claims hold only at delays >= 10 steps, the objective is best at 3.
    The unconstrained fit lands outside the claim region, the claims search inside it, no
    better than the unconstrained optimum. Broken once: the penalty left at 0 -> the search
    returns the unconstrained point (delay 3) and fails."""
    from cupball_experiments.claims import claims_failing

    ctx, store, quiet = Context(), Store(tmp_path / "e.jsonl"), (lambda *_: None)
    free, free_value = fit(ctx, store, 96, seed=1, popsize=2, fn=claims_fake, report=quiet)
    held, _ = fit(ctx, store, 96, seed=1, popsize=2, fn=claims_fake, report=quiet, claims=True)
    assert free["delay_steps"] < 10 and held["delay_steps"] >= 10
    rec = store.records[op.point_key(held)]
    assert claims_failing(rec) == 0 and rec["objective"] >= free_value


def test_a_coordinate_means_the_same_whatever_is_shipped(config):
    """The noise scales multiply fixed literature values, so a stored evaluation stays valid
    when the shipped file changes (e.g. after shipping a fit). Checked: overlay() taking the
    reference from its base configuration fails the first assertion."""
    p = {**op.shipped_point(config), "log10_sensory_scale": -0.5, "log10_estimation_scale": 0.25}
    other = config.replace(**{"sensing.sensory_std": [1.0, 1.0, 1.0, 1.0], "noise.estimation_std": [0.5] * 7})
    a, b = op.overlay(p, config), op.overlay(p, other)
    assert a["sensing.sensory_std"] == b["sensing.sensory_std"] == [v * 10 ** -0.5 for v in op.REFERENCE_SENSORY_STD]
    assert a["noise.estimation_std"] == b["noise.estimation_std"]
