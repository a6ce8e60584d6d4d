"""The linear true plant (paper equations 8-9): full model, process and signal-dependent noise."""
from __future__ import annotations

import numpy as np

from cupball_core.noise import NoiseStream
from cupball_core.scenario import Scenario


class LinearPlant:
    """Batch of ``runs`` independent true plants; ``x`` is (runs, 7) at the current step."""

    LINEAR = True  # the noise-free run of a loop around it is the loop's expected trajectory

    def __init__(self, scenario: Scenario, seed: int | None, runs: int) -> None:
        m = scenario.plant_model
        self.states = m.states
        self.A, self.B = m.A, m.B
        self.C0 = scenario.process_noise(m.states)
        self.motor_scale = scenario.motor_scale
        self.x = np.tile(scenario.x0_plant, (runs, 1))
        self._process = NoiseStream(seed, "process", runs, m.n)
        self._motor = NoiseStream(seed, "motor", runs, m.B.shape[1])
        self._noise_free = seed is None

    def step(self, u: np.ndarray) -> np.ndarray:
        """Apply commands u (runs, p): x[k+1] = A x + B (1 + c eps) u + C0 w. Returns x[k+1].
        Noise-free (seed None) the zero noise terms are left out: the same numbers, faster."""
        if self._noise_free:
            self.x = self.x @ self.A.T + u @ self.B.T
            return self.x
        w, eps = self._process.draw(), self._motor.draw()
        self.x = self.x @ self.A.T + (u * (1.0 + self.motor_scale * eps)) @ self.B.T + w @ self.C0.T
        return self.x
