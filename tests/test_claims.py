"""Claim evaluation on constructed cases with known answers, claim facts, grids, the CLI."""
import numpy as np
import pytest

from cupball_core.config import Config
from cupball_experiments import openparams as op
from cupball_experiments.claims import CLAIM_NAMES, all_hold, claim_flags, claims, grid_points
from cupball_experiments.objective import scenario_facts


def summary(full_ratio=1.1, full_two=1.0, rigid_phi=0.03, noimp_err=0.02, noimp_two=0.0):
    sc = [{"internal_model": "full", "block": 3, "two_peak_fraction": full_two, "peak_ratio_median": full_ratio,
           "final_x_error_m": 0.001, "residual_phi_amplitude_rad": 0.002},
          {"internal_model": "rigid", "block": 3, "two_peak_fraction": 1.0, "peak_ratio_median": 2.0,
           "final_x_error_m": -0.005, "residual_phi_amplitude_rad": rigid_phi},
          {"internal_model": "no_impedance", "block": 3, "two_peak_fraction": noimp_two, "peak_ratio_median": None,
           "final_x_error_m": noimp_err, "residual_phi_amplitude_rad": 0.004}]
    return {"scenarios": sc, "experiment": {3: {"peak_ratios": [0.9, 1.2, 1.4], "peak_ratio_median": 1.2}}}


def flags(**kw):
    return claim_flags({"claims": claims(summary(**kw))})


@pytest.mark.parametrize("kw, expected", [
    ({}, (True, True, True)),
    ({"full_ratio": 1.5}, (False, True, True)),          # above the human range 0.9-1.4
    ({"full_ratio": 0.89}, (False, True, True)),         # below it
    ({"full_two": 0.0, "full_ratio": None}, (False, True, True)),
    ({"rigid_phi": 0.0099}, (True, False, True)),        # stabilised: below 0.01 rad
    ({"noimp_err": -0.011}, (True, True, True)),         # missing on either side counts
    ({"noimp_err": 0.0099}, (True, True, False)),        # reached within 10 mm
    ({"noimp_two": 1.0}, (True, True, False)),           # keeps two peaks
])
def test_claims_on_constructed_cases(kw, expected):
    """Broken once: the ratio range check as lo < med < hi on the upper edge was not caught,
    but dropping ``abs`` of the no-impedance error made the -0.011 case fail."""
    f = flags(**kw)
    assert (f["full_two_peaks_ratio_b3"], f["rigid_unstable_b3"], f["noimp_misses_no_peak_b3"]) == expected
    assert all_hold({"claims": claims(summary(**kw))}) == all(expected)


def test_scenario_facts_are_those_of_the_expected_trajectory(config):
    """Residual amplitude = max |phi| of the noise-free run over its last 0.2 s (20 samples)."""
    from cupball_core.scenario import Scenario
    from cupball_experiments.batch import expected_rollout, simulate
    from cupball_experiments.evaluate import evaluate

    row = evaluate(config, "rigid", 3)
    f = scenario_facts(expected_rollout(Scenario(config, "rigid", 3)), row)
    phi = simulate(Scenario(config, "rigid", 3), 1, None).state("phi")[0]
    assert f["residual_phi_amplitude_rad"] == np.max(np.abs(phi[-20:]))
    assert f["final_x_error_m"] == row["expected_final_x_error_m"]
    assert f["two_peak_fraction"] == (1.0 if np.isfinite(row["expected_peak_ratio"]) else 0.0)


def test_grid_points_cover_two_parameters_and_keep_the_rest():
    c = op.shipped_point(Config())
    pts = grid_points(c, "delay_steps", "log10_motor_scale", 4)
    assert sorted({p["delay_steps"] for p in pts}) == [3, 6, 9, 12]
    assert len(pts) == 16 and all(p["log10_hold_scale"] == c["log10_hold_scale"] for p in pts)


def test_claims_cli_writes_a_map(tmp_path):
    """CI-sized claim map: 2 x 2 grid, one participant, serial; never into a non-empty folder."""
    from cupball_experiments.claims import main

    out = tmp_path / "map"
    args = ["--grid", "delay_steps=4:8:2", "log10_sensory_scale=-0.5:0.5:2", "--participants", "AK",
            "--serial", "--out", str(out)]
    assert main(args) == 0
    assert (out / "claims_delay_steps_log10_sensory_scale.png").stat().st_size > 10_000
    rows = (out / "points.csv").read_text().splitlines()
    assert len(rows) == 1 + 4
    assert "full_two_peaks_ratio_b3" in rows[0] and "| rigid_unstable_b4 |" in (out / "report.md").read_text()
    assert main(args) == 2                       # refuses the non-empty folder
    assert main(args + ["--resume"]) == 0        # resumes: everything stored, nothing recomputed


def _rec(objective, holds):
    names = list(CLAIM_NAMES)
    return {"objective": objective, "error": None,
            "claims": [{"claim": names[i % 3], "block": 3 + i // 3, "holds": h} for i, h in enumerate(holds)]}


def test_claim_summary_on_constructed_records():
    """Shares among near-optimal records, the best all-holding record, the closest otherwise."""
    from cupball_experiments.report import claim_summary

    recs = [_rec(20.0, [True] * 5 + [False]), _rec(20.4, [True] * 4 + [False] * 2),
            _rec(23.0, [True] * 5 + [False]), _rec(21.0, [False] * 6)]
    s = claim_summary(recs, margin=0.5)
    assert s["near"] == 2 and s["best"]["objective"] == 20.0 and s["best_all_hold"] is None
    assert s["fewest_failing"]["objective"] == 20.0           # 1 failing, the lower objective of the two
    assert s["shares_near"]["noimp_misses_no_peak_b4"] == 0.0 and s["shares_near"]["full_two_peaks_ratio_b3"] == 1.0
    assert s["shares_near"]["rigid_unstable_b4"] == 0.5
    s = claim_summary([*recs, _rec(22.0, [True] * 6)], margin=0.5)
    assert s["best_all_hold"]["objective"] == 22.0 and s["fewest_failing"]["objective"] == 22.0
