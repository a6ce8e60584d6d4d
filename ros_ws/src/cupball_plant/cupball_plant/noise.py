"""Seeded noise streams, one per noise source, shared by the batch simulator and the nodes.

Each source draws its own standard-normal (runs, dim) array every step from its own
generator, seeded by (seed, source). A node that owns a source draws exactly what the batch
simulator draws for it, which is what makes the graph and the batch path equal bit for bit.
"""
from __future__ import annotations

import numpy as np

SOURCES = {"process": 1, "motor": 2, "sensory": 3, "estimation": 4}


class NoiseStream:
    """Standard-normal draws of one source; ``draw()`` returns a (runs, dim) array."""

    def __init__(self, seed: int, source: str, runs: int, dim: int) -> None:
        if source not in SOURCES:
            raise ValueError(f"source = {source!r}: expected one of {sorted(SOURCES)}")
        if not (isinstance(runs, int) and runs >= 1):
            raise ValueError(f"runs = {runs!r}: expected a positive integer")
        self._rng = np.random.default_rng([int(seed), SOURCES[source]])
        self.shape = (runs, dim)

    def draw(self) -> np.ndarray:
        return self._rng.standard_normal(self.shape)
