"""Appendix A alignment: 8 Hz zero-phase Butterworth, onset rule, PCHIP resampling, truncation.

Non-uniform sample times (the rig logs at ~91-95 Hz with jitter) are handled by first
interpolating every channel with PCHIP onto a uniform 1 ms grid; the 8 Hz filter runs on that
grid (fs = 1000 Hz), so the filter sees a true sampling rate. The onset is found on the
filtered speed; the trajectories are then resampled with PCHIP from the *raw* samples at
t_on + k * 0.01 s. Simulated trajectories (already on the 0.01 s grid) go through the same
filter, onset and trimming.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.signal import butter, sosfiltfilt

CUTOFF_HZ = 8.0
ORDER = 2
MIN_SPEED_MPS = 0.02
HOLD_S = 0.080
BASELINE_S = 0.3
DT_S = 0.01
FINE_DT_S = 0.001
VARIABLES = ("x", "xdot", "phi", "phidot")


@lru_cache(maxsize=8)
def _butterworth(dt_s: float) -> np.ndarray:
    """Second-order sections of the filter for a sampling interval dt_s (s), designed once."""
    return butter(ORDER, CUTOFF_HZ, fs=1.0 / dt_s, output="sos")


def lowpass(v: np.ndarray, dt_s: float) -> np.ndarray:
    """2nd-order Butterworth at 8 Hz, zero-phase (forward-backward), on a uniform grid."""
    return sosfiltfilt(_butterworth(dt_s).copy(), v)  # a copy: scipy wants a writable array


def onset_index(speed: np.ndarray, dt_s: float, baseline: bool = True) -> int:
    """First index from which the filtered speed stays above the threshold for >= 80 ms.

    Threshold max(0.02 m/s, 3 median|xdot|), the median taken over the first 0.3 s of the
    signal (the rest before the movement; over the whole trial it would depend on how much
    rest the file holds). ``baseline=False`` (simulated runs, which start moving at t = 0 and
    have no rest to measure) uses the 0.02 m/s floor alone. Raises ValueError when no onset
    is found.
    """
    base = speed[: max(1, round(BASELINE_S / dt_s))]
    threshold = max(MIN_SPEED_MPS, 3 * float(np.median(np.abs(base))) if baseline else 0.0)
    need = max(1, round(HOLD_S / dt_s))
    above = np.abs(speed) > threshold
    run = 0
    for i, a in enumerate(above):
        run = run + 1 if a else 0
        if run >= need:
            return i - need + 1
    raise ValueError(f"no movement onset: speed never exceeds {threshold:.3f} m/s for {HOLD_S * 1000:.0f} ms")


@dataclass(frozen=True)
class Aligned:
    """Trajectories from onset on the 0.01 s grid; ``data`` maps variable -> (K,) array."""

    onset_s: float
    data: dict[str, np.ndarray]
    xdot_filtered: np.ndarray

    @property
    def length(self) -> int:
        return len(self.data["x"])


def align_samples(t_s: np.ndarray, signals: dict[str, np.ndarray]) -> Aligned:
    """Align one trial sampled at (possibly non-uniform) times t_s (increasing)."""
    fine_t = np.arange(t_s[0], t_s[-1], FINE_DT_S)
    v_fine = lowpass(PchipInterpolator(t_s, signals["xdot"])(fine_t), FINE_DT_S)
    onset_s = float(fine_t[onset_index(v_fine, FINE_DT_S)])
    grid = np.arange(onset_s, t_s[-1] + 1e-12, DT_S)
    data = {k: PchipInterpolator(t_s, signals[k])(grid) for k in VARIABLES}
    filtered = np.interp(grid, fine_t, v_fine)
    return Aligned(onset_s - float(t_s[0]), data, filtered)


def align_uniform(signals: dict[str, np.ndarray], dt_s: float = DT_S) -> Aligned:
    """Align a simulated run already on a uniform grid (same filter, onset and trimming)."""
    v = lowpass(signals["xdot"], dt_s)
    i = onset_index(v, dt_s, baseline=False)
    return Aligned(i * dt_s, {k: np.asarray(signals[k][i:], dtype=float) for k in VARIABLES}, v[i:])


def truncate(sets: list[list[Aligned]], n_max: int | None = None) -> tuple[int, list[list[Aligned]]]:
    """Truncate every trajectory of every set to the common minimum length N_common (capped at
    n_max samples when given, e.g. the N_common shared with another data set)."""
    n = min([a.length for s in sets for a in s] + ([n_max] if n_max is not None else []))
    cut = [[Aligned(a.onset_s, {k: v[:n] for k, v in a.data.items()}, a.xdot_filtered[:n]) for a in s]
           for s in sets]
    return n, cut


def align_states(names, x: np.ndarray, dt_s: float = DT_S) -> list[Aligned]:
    """Align every run of simulated states ``x`` (runs, K, len(names)) sampled every dt_s,
    picking x, xdot, phi, phidot by name; raises ValueError naming a missing state."""
    names = list(names)
    missing = [v for v in VARIABLES if v not in names]
    if missing:
        raise ValueError(f"the states {names} lack {missing}")
    cols = {v: x[:, :, names.index(v)] for v in VARIABLES}
    return [align_uniform({v: cols[v][r] for v in VARIABLES}, dt_s) for r in range(x.shape[0])]
