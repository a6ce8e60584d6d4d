"""One scenario evaluated the way every experiment needs it: gains, expected trajectory, runs.

``evaluate`` is the one experiment function that the main job, the scenario table and the
calibration share (and the sweeps build on): it solves the scenario, simulates its expected
trajectory and, optionally, a batch of stochastic runs, finds the velocity peaks exactly as
the analysis does (Appendix A filter and onset, ``analysis.peaks`` rule) and, given human
trials, their nRMSE against the expected trajectory. It returns a row; it prints nothing.
"""
from __future__ import annotations

import numpy as np

from analysis.align import VARIABLES, Aligned, align_states, truncate
from analysis.metrics import peaks_of, rmse_table
from cupball_core import registry
from cupball_core.config import Config
from cupball_core.problem import solve_scenario
from cupball_core.scenario import Scenario

from .batch import Rollout, expected_rollout, simulate


def evaluate(config: Config, internal_model: str = "full", block: int = 3, runs: int = 0, seed: int = 0,
             plant: str = registry.DEFAULTS["plant"], controller: str = registry.DEFAULTS["controller"],
             human: list[Aligned] | dict[str, list[Aligned]] | None = None) -> dict:
    """Facts of one scenario (SI units; times in s from the simulated onset).

    Always: solver ``iterations`` and ``expected_cost``; the expected trajectory's
    ``expected_peak_times_s``, ``expected_peak_ratio`` (NaN without two peaks),
    ``expected_final_x_error_m`` and ``expected_final_phi_abs_rad``. With ``runs`` > 0 also
    ``final_x_error_m`` and ``final_phi_abs_rad``: means over the stochastic runs at the last
    time point. With ``human`` (aligned trials of the same block, or a mapping participant ->
    trials) the per-variable ``nrmse`` (%) of the expected trajectory against the trials (mean
    over trials; over participants, each weighted equally, with ``nrmse_by_participant``) and
    their mean over variables ``mean_nrmse``.
    """
    sc = Scenario(config, internal_model, block, plant)
    return evaluate_rollout(expected_rollout(sc, controller), controller, runs, seed, human)


def evaluate_rollout(mean: Rollout, controller: str = registry.DEFAULTS["controller"], runs: int = 0,
                     seed: int = 0, human: list[Aligned] | dict[str, list[Aligned]] | None = None) -> dict:
    """``evaluate`` of a scenario whose expected trajectory ``mean`` (``expected_rollout`` of
    ``mean.scenario`` with ``controller``) is at hand, e.g. to use it also for other facts."""
    sc = mean.scenario
    gains = solve_scenario(sc)
    aligned = align_states(mean.states, mean.x, sc.dt_s)[0]
    pk = peaks_of(aligned)
    row = {"internal_model": sc.internal_model, "block": sc.block, "plant": sc.plant, "controller": controller,
           "iterations": gains.iterations, "expected_cost": float(gains.expected_cost),
           "expected_peak_times_s": [round(float(t), 2) for t in pk.times_s],
           "expected_peak_ratio": float(pk.ratio),
           "expected_final_x_error_m": float(mean.state("x")[0, -1]),
           "expected_final_phi_abs_rad": float(abs(mean.state("phi")[0, -1]))}
    if runs:
        r = simulate(sc, runs, seed, controller)
        row.update(final_x_error_m=float(r.state("x")[:, -1].mean()),
                   final_phi_abs_rad=float(np.abs(r.state("phi")[:, -1]).mean()))
    if human:
        groups = human if isinstance(human, dict) else {None: human}
        by_group = {p: _mean_nrmse(trials, aligned) for p, trials in groups.items()}
        row["nrmse"] = {v: float(np.mean([g[v] for g in by_group.values()])) for v in VARIABLES}
        row["mean_nrmse"] = float(np.mean(list(row["nrmse"].values())))
        if isinstance(human, dict):
            row["nrmse_by_participant"] = by_group
    return row


def _mean_nrmse(trials: list[Aligned], sim: Aligned) -> dict[str, float]:
    """Per variable, the mean over trials of the nRMSE (%) of ``sim`` against each trial."""
    _, (cut, (sim_cut,)) = truncate([trials, [sim]])
    table = rmse_table(cut, sim_cut.data)
    return {v: float(np.mean(table["nrmse"][v])) for v in VARIABLES}
