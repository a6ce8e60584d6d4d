"""Per-trial RMSE and nRMSE against the simulated mean (paper eq. 14), and peak statistics."""
from __future__ import annotations

import numpy as np

from .align import DT_S, VARIABLES, Aligned
from .peaks import velocity_peaks


def movement_end(speed: np.ndarray, dt_s: float, threshold: float = 0.02, hold_s: float = 0.08) -> int:
    """Index after the speed maximum from which |speed| stays below threshold for hold_s
    (the onset rule run backwards); the end of the signal if that never happens."""
    need = max(1, round(hold_s / dt_s))
    start = int(np.argmax(np.abs(speed)))
    run = 0
    for i in range(start, len(speed)):
        run = run + 1 if abs(speed[i]) < threshold else 0
        if run >= need:
            return i - need + 1
    return len(speed)


def peaks_of(a: Aligned):
    """Velocity peaks of an aligned trajectory in its movement phase (analysis.peaks rule)."""
    v = a.xdot_filtered
    return velocity_peaks(v, DT_S, movement_end(v, DT_S))


def rmse_table(trials: list[Aligned], sim_mean: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    """Per trial and variable: RMSE against the simulated mean and nRMSE (% of the trial's
    range). Every trajectory must already be truncated to the common length."""
    out = {"rmse": {}, "nrmse": {}}
    for var in VARIABLES:
        e = np.array([np.sqrt(np.mean((t.data[var] - sim_mean[var]) ** 2)) for t in trials])
        rng = np.array([np.ptp(t.data[var]) for t in trials])
        out["rmse"][var] = e
        out["nrmse"][var] = 100 * e / rng
    return out


def mean_sd(values) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    return {"mean": float(np.mean(v)), "sd": float(np.std(v, ddof=1)) if v.size > 1 else 0.0, "n": int(v.size)}


def sim_mean(runs: list[Aligned]) -> dict[str, np.ndarray]:
    return {var: np.mean([r.data[var] for r in runs], axis=0) for var in VARIABLES}
