"""One simulated scenario: configuration + true plant + internal model + block, in discrete time.

Collects what the plant, sensor, estimator and controller need: the true plant (a name in
``cupball_core.registry``; its states and linearisation are the full model's), the internal
model the estimator and controller use, how observations of the true plant map onto the
internal model's states (by state name), the noise matrices and the cost schedule. Plain
numpy; no ROS.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from .model import INTERNAL_MODELS, LinearModel, continuous_model, discretise, initial_state
from .config import COST_STATES, Config

if TYPE_CHECKING:
    from .problem import LQGProblem


def selector(states, names) -> np.ndarray:
    """Rows picking the named states out of a state vector with the given state names."""
    S = np.zeros((len(names), len(states)))
    for row, name in enumerate(names):
        S[row, list(states).index(name)] = 1.0
    return S


@dataclass(frozen=True)
class Scenario:
    """A block of ``config.task.blocks`` simulated on a true plant with one internal model."""

    config: Config
    internal_model: str = "full"
    block: int = 3
    plant: str = "linear"

    def __post_init__(self) -> None:
        if self.internal_model not in INTERNAL_MODELS:
            raise ValueError(f"internal_model = {self.internal_model!r}: expected one of {INTERNAL_MODELS}")
        if self.block not in self.config.task.blocks:
            raise ValueError(f"block = {self.block!r}: expected one of task.blocks {self.config.task.blocks}")
        if not (isinstance(self.plant, str) and self.plant):
            raise ValueError(f"plant = {self.plant!r}: expected a plant name (cupball_core.registry)")

    # --- time --------------------------------------------------------------------------
    @property
    def dt_s(self) -> float:
        return self.config.task.dt_s

    @property
    def movement_s(self) -> float:
        return self.config.task.movement_s(self.block)

    @property
    def n_steps(self) -> int:
        """Control steps of movement plus hold (200 for block 3 at dt = 0.01 s)."""
        return round((self.movement_s + self.config.task.hold_s) / self.dt_s)

    @property
    def n_move_steps(self) -> int:
        return round(self.movement_s / self.dt_s)

    # --- models ------------------------------------------------------------------------
    def _discrete(self, which: str) -> LinearModel:
        return discretise(continuous_model(self.config.model, which), self.dt_s,
                          self.config.task.discretisation)

    @cached_property
    def plant_model(self) -> LinearModel:
        """The full linear model (eq. 7, discretised): the true plant's states and, for the
        ``linear`` plant, its dynamics; a nonlinear plant linearises to it at phi = 0."""
        return self._discrete("full")

    @cached_property
    def internal(self) -> LinearModel:
        """The model the estimator and controller believe in."""
        return self._discrete(self.internal_model)

    @cached_property
    def problem(self) -> LQGProblem:
        """The delay-augmented LQG problem (``problem.scenario_problem``), built once per
        scenario object: the gain-cache lookups and the estimator all read this one."""
        from .problem import scenario_problem  # problem.py builds on this module

        return scenario_problem(self)

    @property
    def observed(self) -> list[str]:
        return list(self.config.sensing.observed)

    @property
    def delay_steps(self) -> int:
        return self.config.sensing.delay_steps

    @property
    def H_plant(self) -> np.ndarray:
        """(k, 7): the sensed channels of the true state."""
        return selector(self.plant_model.states, self.observed)

    @property
    def H_internal(self) -> np.ndarray:
        """(k, n_int): the same channels in the internal model's coordinates (by name)."""
        return selector(self.internal.states, self.observed)

    @property
    def x0_plant(self) -> np.ndarray:
        return initial_state(self.config.task.distance_m, self.plant_model.states)

    @property
    def x0_internal(self) -> np.ndarray:
        return initial_state(self.config.task.distance_m, self.internal.states)

    # --- noise -------------------------------------------------------------------------
    def _per_state(self, values, states) -> np.ndarray:
        full = dict(zip(self.plant_model.states, values))
        return np.array([full[s] for s in states])

    def process_noise(self, states) -> np.ndarray:
        """C0 (n, n) for the given states: dt * diag(process_std) (paper eq. 9, xi_k = dt xi)."""
        return np.diag(self.dt_s * self._per_state(self.config.noise.process_std, states))

    @property
    def motor_scale(self) -> float:
        return self.config.noise.motor_scale

    @property
    def sensory_noise(self) -> np.ndarray:
        """D0 (k, k): diag of the sensory standard deviations of the observed channels."""
        return np.diag(self.config.sensing.sensory_std)

    @property
    def estimation_noise(self) -> np.ndarray:
        """E0 (n_int, n_int): internal estimation noise per step, internal-model states."""
        return np.diag(self._per_state(self.config.noise.estimation_std, self.internal.states))

    # --- cost --------------------------------------------------------------------------
    def state_cost(self, states) -> np.ndarray:
        """Q (n_steps + 1, n, n): zero in the movement, diag(hold_weights) on the last
        ``cost.hold_steps`` time points, on x, xdot, phi, phidot only (paper section 3.3)."""
        Q = np.zeros((self.n_steps + 1, len(states), len(states)))
        S = selector(states, COST_STATES)
        Q[-self.config.cost.hold_steps:] = S.T @ np.diag(self.config.cost.hold_weights) @ S
        return Q

    @property
    def effort_weight(self) -> float:
        return self.config.cost.effort_weight
