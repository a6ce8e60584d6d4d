"""The sweep machinery: persistence and resume, Dask against serial, a killed worker."""
import json
import os
import signal
import time

import cloudpickle
import numpy as np
import pytest

from cupball_core.config import Config
from cupball_core.scenario import Scenario
from cupball_experiments import openparams as op
from cupball_experiments.batch import simulate
from cupball_experiments.evaluate import evaluate
from cupball_experiments.objective import Context, evaluate_points, human
from cupball_experiments.sweep import Store, dask_client, run_points

import sys

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the fakes below run on the workers

CALLS = []


def fake(points, ctx, delay=0.0):
    """A cheap stand-in for evaluate_points: objective = a quadratic of the coordinates."""
    out = []
    for p in points:
        CALLS.append(op.point_key(p))
        time.sleep(delay)
        v = sum((op.to_vector(p) - 0.5) ** 2)
        out.append({"key": op.point_key(p), "point": op.canonical(p), "objective": float(v), "error": None,
                    "blocks": {"3": {"by_participant": {"A": float(v), "B": float(2 * v)}}}, "claims": []})
    return out


def slow_fake(points, ctx):
    return fake(points, ctx, delay=0.4)


def points(n):
    lo, hi = zip(*op.bounds())
    return [op.from_vector([lo[i] + (hi[i] - lo[i]) * ((k * 0.37 + i * 0.11) % 1) for i in range(len(lo))])
            for k in range(n)]


def test_resume_after_an_interruption_computes_no_point_twice(tmp_path):
    """Broken once: Store() not reading the existing file -> the resumed run recomputes all 10."""
    CALLS.clear()
    pts, store = points(10), Store(tmp_path / "e.jsonl")

    def interrupted(chunk, ctx):
        if len(CALLS) >= 4:
            raise KeyboardInterrupt
        return fake(chunk, ctx)

    with pytest.raises(KeyboardInterrupt):
        run_points(pts, Context(), store, fn=interrupted, chunk=2, progress=False)
    assert len(CALLS) == 4
    with (tmp_path / "e.jsonl").open("a") as fh:
        fh.write('{"key": "cut sho')  # a line a crash cut short is ignored, not fatal
    CALLS.clear()
    recs = run_points(pts + pts[:3], Context(), Store(tmp_path / "e.jsonl"), fn=fake, chunk=2, progress=False)
    assert len(CALLS) == 6                       # only the 6 points not stored before
    assert [r["key"] for r in recs] == [op.point_key(p) for p in pts + pts[:3]]
    lines = (tmp_path / "e.jsonl").read_text().splitlines()
    assert lines[4] == '{"key": "cut sho'  # kept as it was, the next record on a line of its own
    keys = [json.loads(line)["key"] for i, line in enumerate(lines) if i != 4]
    assert sorted(keys) == sorted({op.point_key(p) for p in pts})


@pytest.fixture(scope="module")
def client():
    with dask_client(n_workers=2) as c:
        yield c


def test_dask_path_equals_the_serial_path(tmp_path, client):
    """Real evaluations (1 participant, block 3, 3 models) on a LocalCluster of 2 worker
    processes equal the serial ones exactly. Broken once: Context.blocks ignored on the
    workers' side (a default Context sent to the workers) -> the records differ."""
    ctx = Context(participants=("AK",), blocks=(3,))
    base = op.shipped_point(Config())
    pts = [{**base, "delay_steps": d, "log10_motor_scale": m} for d, m in ((4, -0.5), (7, -0.2), (10, 0.0))]
    serial = run_points(pts, ctx, Store(tmp_path / "s.jsonl"), chunk=2, progress=False)
    dask = run_points(pts, ctx, Store(tmp_path / "d.jsonl"), client=client, chunk=2, progress=False)
    strip = [{k: v for k, v in r.items() if k != "seconds"} for r in serial]
    assert strip == [{k: v for k, v in r.items() if k != "seconds"} for r in dask]
    assert len({r["objective"] for r in serial}) == 3 and all(r["error"] is None for r in serial)


def test_a_worker_killed_mid_sweep_loses_and_duplicates_no_point(tmp_path, client):
    """SIGKILL one worker process while tasks are pending: Dask reruns its tasks elsewhere;
    the store has every point exactly once, with the right values. Broken once: Store.add
    without its key check -> the re-added record is written twice and the test fails."""
    pts = points(16)
    store = Store(tmp_path / "k.jsonl")
    pids = list(client.run(os.getpid).values())
    victim = pids[0]
    killed = []

    class Killer:
        def __init__(self):
            self.n = 0

        def update(self, rec):
            self.n += 1
            if self.n == 2 and not killed:
                os.kill(victim, signal.SIGKILL)
                killed.append(victim)

    recs = run_points(pts, Context(), store, client=client, fn=slow_fake, chunk=1, progress=Killer())
    assert killed and victim not in client.run(os.getpid).values()
    lines = (tmp_path / "k.jsonl").read_text().splitlines()
    assert len(lines) == len(pts) and len({json.loads(x)["key"] for x in lines}) == len(pts)
    assert [r["objective"] for r in recs] == [r["objective"] for r in fake(pts, None)]
    Store(tmp_path / "k.jsonl").add(recs[0])  # adding a stored key again writes nothing
    assert len((tmp_path / "k.jsonl").read_text().splitlines()) == len(pts)


def test_real_evaluations_are_deterministic_and_chunking_free(tmp_path):
    """The same point gives the same record in a chunk of 1 and inside a chunk of 3 (batched
    solves of 3 x 2 same-shape problems against single solves): objective to 1e-9 %."""
    ctx = Context(participants=("AP",), blocks=(4,))
    base = op.shipped_point(Config())
    pts = [{**base, "log10_hold_scale": s} for s in (3.5, 4.5, 5.5)]
    together = evaluate_points(pts, ctx)
    alone = evaluate_points(pts[1:2], ctx)
    assert together[1]["objective"] == pytest.approx(alone[0]["objective"], rel=0, abs=1e-9)
    assert together[1]["claims"] == alone[0]["claims"]


def test_a_record_equals_its_straightforward_recomputation():
    """evaluate_points simulates each scenario once (its row and its claim facts share the run);
    the record equals one rebuilt from ``evaluate`` of every model and block and a separate
    noise-free run per scenario, exactly. Broken once (on purpose): every scenario's facts
    from the first scenario's run -> fails."""
    ctx = Context(participants=("AK", "AP"))
    point = {**op.shipped_point(Config()), "delay_steps": 7, "log10_hold_scale": 4.5}
    rec = evaluate_points([point], ctx)[0]
    cfg = ctx.config().replace(**op.overlay(point, ctx.config()))
    hum = human(ctx.human_dir, ctx.participants)
    facts = iter(rec["scenarios"])
    for b in ctx.blocks:
        for m in ctx.models:
            row = evaluate(cfg, m, b, human=hum[b] if m == "full" else None)
            phi = simulate(Scenario(cfg, m, b), 1, None).state("phi")[0]
            f = next(facts)
            assert (f["internal_model"], f["block"], f["iterations"]) == (m, b, row["iterations"])
            assert (f["peak_times_s"], f["final_x_error_m"]) == (row["expected_peak_times_s"], row["expected_final_x_error_m"])
            assert f["residual_phi_amplitude_rad"] == np.max(np.abs(phi[-20:]))
            if m == "full":
                assert rec["blocks"][str(b)] == {"mean_nrmse": row["mean_nrmse"], "by_participant": {
                    p: float(np.mean(list(v.values()))) for p, v in row["nrmse_by_participant"].items()}}
