"""Delayed, noisy observations y[k] = H x[k-d] + D0 v[k] (paper equation 10, section 3.2)."""
from __future__ import annotations

from collections import deque

import numpy as np

from cupball_core.noise import NoiseStream
from cupball_core.scenario import Scenario


class DelayedSensor:
    """Senses ``scenario.observed`` of the true state with a delay of ``delay_steps``.

    Keeps the last d+1 true states (runs, 7); until d steps have passed the oldest one is the
    initial state, as in the augmented model's initial state [x0, ..., x0].
    """

    def __init__(self, scenario: Scenario, seed: int | None, runs: int) -> None:
        self.H, self.D0 = scenario.H_plant, scenario.sensory_noise
        self.delay_steps = scenario.delay_steps
        self._buffer: deque[np.ndarray] = deque(maxlen=self.delay_steps + 1)
        self._noise = NoiseStream(seed, "sensory", runs, self.H.shape[0])
        self._noise_free = seed is None

    def observe(self, x: np.ndarray) -> np.ndarray:
        """Take the true state (runs, 7) of this step, return this step's observation (runs, k)
        (noise-free, seed None, without the zero noise term: the same numbers, faster)."""
        if not self._buffer:
            self._buffer.extend([x] * (self.delay_steps + 1))
        else:
            self._buffer.append(x)
        if self._noise_free:
            return self._buffer[0] @ self.H.T
        return self._buffer[0] @ self.H.T + self._noise.draw() @ self.D0.T
