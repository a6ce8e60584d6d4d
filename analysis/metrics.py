"""Per-trial RMSE and nRMSE against the simulated mean (paper eq. 14), and peak statistics."""
from __future__ import annotations

import numpy as np

from .align import DT_S, HOLD_S, MIN_SPEED_MPS, VARIABLES, Aligned
from .peaks import bazzi_peaks, velocity_peaks

#: The target region of the movement-end rule: within this distance of the target (m; x is
#: relative to the target). 0.05 m = 20 % of the 0.25 m start-to-target distance: the
#: mid-movement stops of the bundled trials lie 0.07 m (AK B3 trial 49) or farther from the
#: target; the final stops of every trial lie within 0.02 m of it.
TARGET_REGION_M = 0.05


def movement_end(speed: np.ndarray, x_m: np.ndarray, dt_s: float, threshold: float = MIN_SPEED_MPS,
                 hold_s: float = HOLD_S, region_m: float = TARGET_REGION_M) -> int:
    """Index from which the cart is in the target region (|x| <= region_m, x relative to the
    target, m) AND slow (|speed| < threshold, m/s) for hold_s; the end of the signal if never.

    A stop on the way (two submovements with a near-standstill between them, far from the
    target) does not end the movement phase: the second submovement's peak counts.
    """
    need = max(1, round(hold_s / dt_s))
    done = (np.abs(np.asarray(speed)) < threshold) & (np.abs(np.asarray(x_m)) <= region_m)
    run = 0
    for i, d in enumerate(done):
        run = run + 1 if d else 0
        if run >= need:
            return i - need + 1
    return len(done)


def movement_phase_end(a: Aligned) -> int:
    """End index (exclusive) of an aligned trajectory's movement phase (movement_end)."""
    return movement_end(a.xdot_filtered, a.data["x"], DT_S)


def peaks_of(a: Aligned):
    """Velocity peaks of an aligned trajectory in its movement phase (analysis.peaks rule)."""
    return velocity_peaks(a.xdot_filtered, DT_S, movement_phase_end(a))


def bazzi_peaks_of(a: Aligned):
    """Bazzi et al.'s extrema rule (peaks.bazzi_peaks) on the unfiltered aligned velocity, same
    movement phase as peaks_of."""
    return bazzi_peaks(a.data["xdot"], DT_S, movement_phase_end(a))


def _rmse_nrmse(data: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (14) along the last axis: RMSE of ``data`` (one trajectory, or one per row) against
    ``reference`` (state units) and nRMSE (% of the range of each ``data`` trajectory)."""
    rmse = np.sqrt(np.mean((data - reference) ** 2, axis=-1))
    return rmse, 100 * rmse / np.ptp(data, axis=-1)


def errors(data: dict[str, np.ndarray], reference: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Eq. (14) for one trajectory: per variable the RMSE against the reference (state units)
    and the nRMSE (% of the range of ``data``, the experimental trajectory). Equal lengths."""
    out = {"rmse": {}, "nrmse": {}}
    for var in VARIABLES:
        e, ne = _rmse_nrmse(np.asarray(data[var]), np.asarray(reference[var]))
        out["rmse"][var], out["nrmse"][var] = float(e), float(ne)
    return out


def rmse_table(trials: list[Aligned], sim_mean: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    """Per trial and variable: RMSE against the simulated mean and nRMSE (% of the trial's
    range). Every trajectory must already be truncated to the common length."""
    out = {"rmse": {}, "nrmse": {}}
    for var in VARIABLES:
        stacked = np.array([t.data[var] for t in trials])   # (trials, n)
        out["rmse"][var], out["nrmse"][var] = _rmse_nrmse(stacked, np.asarray(sim_mean[var]))
    return out


def mean_sd(values) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    return {"mean": float(np.mean(v)), "sd": float(np.std(v, ddof=1)) if v.size > 1 else 0.0, "n": int(v.size)}


def sim_mean(runs: list[Aligned]) -> dict[str, np.ndarray]:
    return {var: np.mean([r.data[var] for r in runs], axis=0) for var in VARIABLES}


def peak_stats(aligned: list[Aligned]) -> dict:
    """Two-peak fraction, ratio median and IQR, peak velocity and its time (means over runs)."""
    peaks = [peaks_of(a) for a in aligned]
    ratios = np.array([p.ratio for p in peaks if p.two_peaks])
    vmax = np.array([np.max(a.xdot_filtered) for a in aligned])
    tmax = np.array([np.argmax(a.xdot_filtered) * DT_S for a in aligned])
    return {
        "two_peak_fraction": float(np.mean([p.two_peaks for p in peaks])),
        "peak_ratio_median": float(np.median(ratios)) if ratios.size else None,
        "peak_ratio_iqr": [float(q) for q in np.percentile(ratios, [25, 75])] if ratios.size else None,
        "peak_ratios": [float(r) for r in ratios],
        "peak_velocity_mps": float(np.mean(vmax)), "peak_velocity_time_s": float(np.mean(tmax)),
    }
