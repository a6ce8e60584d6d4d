"""The LQG problem of a cupball scenario, in kalman_lqg's terms, and its cached gains.

The problem is posed on the internal model augmented with the sensory delay; the true plant
never enters it (the plant is simulated, not optimised for).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, fields
from functools import cached_property

import numpy as np

from cupball_core.model import augment_delay
from cupball_core.scenario import Scenario

from .gain_cache import cached_solve, cached_solve_many
from .kalman_lqg import LQGSolution, kalman_lqg


@dataclass(frozen=True)
class LQGProblem:
    """Arguments of ``kalman_lqg`` (time-first Q of shape (N, n, n))."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    C0: np.ndarray
    H: np.ndarray
    D: np.ndarray
    D0: np.ndarray
    E0: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    X1: np.ndarray
    S1: np.ndarray

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: np.asarray(getattr(self, f.name), dtype=float) for f in fields(self)}

    @cached_property
    def digest(self) -> str:
        """SHA-256 of every array (name, shape, dtype and bytes), the part of the gain cache's key
        that costs: hashed once per problem (a problem's arrays are never changed). Of Q, zero
        before the hold, the indices of its non-zero layers and those layers are hashed."""
        h = hashlib.sha256()
        for name, arr in sorted(self.arrays().items()):
            arr = np.ascontiguousarray(arr)
            h.update(f"|{name}{arr.shape}{arr.dtype}".encode())
            if name == "Q":
                layers = np.flatnonzero(arr.reshape(len(arr), -1).any(axis=1))
                h.update(layers.astype(np.int64))
                arr = np.ascontiguousarray(arr[layers])
            h.update(arr)  # the buffer itself, no copy
        return h.hexdigest()

    def solve(self, rel_tol: float = 1e-12, max_iter: int = 500) -> LQGSolution:
        return kalman_lqg(**self.arrays(), rel_tol=rel_tol, max_iter=max_iter)


def scenario_problem(sc: Scenario, chain: str = "sensed") -> LQGProblem:
    """Delay-augmented internal-model problem of a scenario (delay of ``sc.delay_steps``;
    ``chain`` as in ``cupball_core.model.augment_delay``), starting at rest."""
    m = sc.internal
    aug = augment_delay(m.A, m.B, sc.H_internal, sc.delay_steps, chain)
    S = aug.current
    Q = np.zeros((sc.n_steps + 1, aug.n, aug.n))  # S' Q S with S = [I 0]: Q on the present state z[:n],
    Q[:, :m.n, :m.n] = sc.state_cost(m.states)   # zero elsewhere (exactly; 8x faster than the matmul)
    return LQGProblem(A=aug.A, B=aug.B, C=np.array(sc.motor_scale),
                      C0=S.T @ sc.process_noise(m.states), H=aug.H, D=np.array(0.0),
                      D0=sc.sensory_noise, E0=S.T @ sc.estimation_noise, Q=Q,
                      R=np.array(sc.effort_weight), X1=aug.lift @ sc.x0_internal,
                      S1=np.zeros((aug.n, aug.n)))


def solve_scenario(sc: Scenario) -> LQGSolution:
    """Gains of a scenario from the gain cache (solved once per distinct problem; the problem
    built and hashed once per ``Scenario`` object, ``Scenario.problem``)."""
    return cached_solve(sc.problem, rel_tol=sc.config.solver.rel_tol,
                        max_iter=sc.config.solver.max_iter)


def solve_scenarios(scenarios: list[Scenario], use_disk: bool = True) -> list[LQGSolution | RuntimeError]:
    """Gains of many scenarios through the cache, the misses solved by the batched solver
    (scenarios of one shape together); per scenario the solution or the non-convergence
    ``RuntimeError``. A later ``solve_scenario`` of the same scenario hits the memory cache."""
    if len({(sc.config.solver.rel_tol, sc.config.solver.max_iter) for sc in scenarios}) > 1:
        return [s for sc in scenarios for s in solve_scenarios([sc], use_disk)]
    if not scenarios:
        return []
    solver = scenarios[0].config.solver
    return cached_solve_many([sc.problem for sc in scenarios], rel_tol=solver.rel_tol,
                             max_iter=solver.max_iter, use_disk=use_disk)
