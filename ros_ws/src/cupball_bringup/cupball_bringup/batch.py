"""Batch simulator: the sensorimotor loop without ROS, vectorised over runs and seeded.

Uses the very components the graph's nodes wrap (TruePlant, DelayedSensor,
DelayKalmanFilter, FeedbackPolicy), in the graph's order, so that for the same configuration
and seed both paths give the same numbers bit for bit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cupball_plant.dynamics import TruePlant
from cupball_plant.scenario import Scenario
from cupball_sensor.sensing import DelayedSensor
from estimator.kalman import DelayKalmanFilter
from ofc_controller.kalman_lqg import LQGSolution
from ofc_controller.policy import FeedbackPolicy
from ofc_controller.problem import scenario_problem, solve_scenario


@dataclass(frozen=True)
class Rollout:
    """Arrays of one batch of runs, time axis second; stamps t = k dt.

    x: (runs, N+1, 7) true states; y: (runs, N+1, k) observations; xhat: (runs, N+1, n_int)
    present-state estimates; u: (runs, N, p) commands.
    """

    scenario: Scenario
    x: np.ndarray
    y: np.ndarray
    xhat: np.ndarray
    u: np.ndarray

    @property
    def t_s(self) -> np.ndarray:
        return np.arange(self.x.shape[1]) * self.scenario.dt_s


def simulate(sc: Scenario, runs: int, seed: int, gains: LQGSolution | None = None) -> Rollout:
    """Simulate ``runs`` stochastic runs of ``sc`` with the OFC controller."""
    if not (isinstance(runs, int) and runs >= 1):
        raise ValueError(f"runs = {runs!r}: expected a positive integer")
    gains = gains if gains is not None else solve_scenario(sc)
    problem = scenario_problem(sc)
    plant = TruePlant(sc, seed, runs)
    sensor = DelayedSensor(sc, seed, runs)
    kf = DelayKalmanFilter(problem, gains.K, sc, seed, runs)
    policy = FeedbackPolicy(gains.L, sc.internal.n)
    N = sc.n_steps
    # Filled time-major (each step writes one contiguous block), returned run-major as views.
    x = np.empty((N + 1, runs, plant.x.shape[1]))
    y = np.empty((N + 1, runs, sc.H_plant.shape[0]))
    xhat = np.empty((N + 1, runs, sc.internal.n))
    u = np.empty((N, runs, problem.B.shape[1]))
    for k in range(N):
        x[k], xhat[k] = plant.x, kf.current
        y[k] = sensor.observe(plant.x)
        u[k] = policy.command(k, kf.current)
        plant.step(u[k])
        kf.update(u[k], y[k])
    x[N], xhat[N] = plant.x, kf.current
    y[N] = sensor.observe(plant.x)
    x, y, xhat, u = (a.swapaxes(0, 1) for a in (x, y, xhat, u))
    return Rollout(sc, x, y, xhat, u)


def realised_cost(r: Rollout) -> np.ndarray:
    """Per-run cost sum_k x'Q_k x + u'R u of the true states (runs,), paper equation (11)."""
    Q = r.scenario.state_cost(r.scenario.plant.states)
    state = np.einsum("rki,kij,rkj->r", r.x, Q, r.x)
    return state + r.scenario.effort_weight * np.einsum("rkp,rkp->r", r.u, r.u)


def expected_rollout(sc: Scenario, gains: LQGSolution | None = None) -> Rollout:
    """The mean closed-loop trajectory of the true plant (one run, every noise draw zero).

    The loop is linear and every noise is zero-mean (the signal-dependent one too), so the
    noise-free run of the same gains is the expected trajectory of the true plant; for a
    mismatched internal model it differs from the solver's ``Xa``, which is the internal model's.
    """
    gains = gains if gains is not None else solve_scenario(sc)
    quiet = sc.config.replace(**{"noise.motor_scale": 0.0, "noise.process_std": [0.0] * 7,
                                 "noise.estimation_std": [0.0] * 7,
                                 "sensing.sensory_std": [0.0] * len(sc.observed)})
    return simulate(Scenario(quiet, sc.internal_model, sc.block), 1, 0, gains)
