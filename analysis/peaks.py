"""Velocity peaks and the peak ratio (paper eq. 15, following Bazzi et al. 2023).

Definition used for experiment and simulation alike:
- signal: hand (cart) velocity xdot, low-pass filtered at 8 Hz (2nd-order Butterworth,
  zero-phase; the same filter as the onset rule of Appendix A) on a 0.01 s grid;
- movement phase: from onset to the first time after the speed maximum at which the filtered
  speed stays below the onset threshold for 80 ms (the onset rule run backwards);
- peaks: local maxima of xdot in the movement phase found by ``scipy.signal.find_peaks`` with
  height >= ``MIN_PEAK_MPS`` (positive peaks above the movement threshold), prominence >=
  ``MIN_PROMINENCE_MPS`` and at least ``MIN_SEPARATION_S`` apart;
- ratio: first over second such peak, in time order; undefined (NaN) with fewer than two.
The prominence floor keeps noise wiggles on one velocity burst from counting as a second peak.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

MIN_PEAK_MPS = 0.02
MIN_PROMINENCE_MPS = 0.01
MIN_SEPARATION_S = 0.15


@dataclass(frozen=True)
class Peaks:
    """Peak times (s, from the start of the given signal) and heights (m/s)."""

    times_s: np.ndarray
    heights_mps: np.ndarray

    @property
    def ratio(self) -> float:
        return float(self.heights_mps[0] / self.heights_mps[1]) if len(self.heights_mps) >= 2 else float("nan")

    @property
    def two_peaks(self) -> bool:
        return len(self.heights_mps) >= 2


def velocity_peaks(v_mps: np.ndarray, dt_s: float, end_index: int | None = None) -> Peaks:
    """Positive peaks of an (already filtered) velocity sampled at dt_s, up to end_index."""
    v = np.asarray(v_mps, dtype=float)[:end_index]
    idx, _ = find_peaks(v, height=MIN_PEAK_MPS, prominence=MIN_PROMINENCE_MPS,
                        distance=max(1, round(MIN_SEPARATION_S / dt_s)))
    return Peaks(idx * dt_s, v[idx])
