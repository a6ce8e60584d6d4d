"""Predictor-form Kalman filter of paper equation (13) on the delay-augmented internal model.

xhat[k+1] = A xhat[k] + B u[k] + K[k] (y[k] - H xhat[k]) + E0 eta[k], vectorised over runs.
The observation y of the true plant's channels ``scenario.observed`` is read, by state name,
as the same channels of the internal model (``Scenario.H_internal``); for the no-impedance
model that is x, xdot, phi, phidot of its five states [x, xdot, phi, phidot, F].
"""
from __future__ import annotations

import numpy as np

from cupball_core.noise import NoiseStream
from cupball_core.problem import solve_scenario
from cupball_core.scenario import Scenario


class DelayKalmanFilter:
    """Batch of ``runs`` filters; ``current`` is the present-state estimate (runs, n_int).
    The gains K are the scenario's kalman_lqg solution (from the gain cache)."""

    def __init__(self, scenario: Scenario, seed: int | None, runs: int) -> None:
        problem = scenario.problem
        self.A, self.B, self.H, self.E0 = problem.A, problem.B, problem.H, problem.E0
        self.K = solve_scenario(scenario).K
        self.n_current = scenario.internal.n
        self.xhat = np.tile(problem.X1, (runs, 1))
        self.k = 0
        self._noise = NoiseStream(seed, "estimation", runs, self.E0.shape[1])
        self._noise_free = seed is None

    @property
    def current(self) -> np.ndarray:
        return self.xhat[:, :self.n_current]

    def update(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Advance from step k to k+1 with commands u (runs, p) and observations y (runs, k)
        (noise-free, seed None, without the zero noise term: the same numbers, faster)."""
        xhat = self.xhat
        innovation = y - xhat @ self.H.T
        self.xhat = xhat @ self.A.T + u @ self.B.T + innovation @ self.K[self.k].T
        if not self._noise_free:
            self.xhat = self.xhat + self._noise.draw() @ self.E0.T
        self.k += 1
        return self.current
