"""Linear cart-pendulum-impedance model of the cup-and-ball task (paper section 3).

Continuous matrices follow paper equation (7); internal models of section 3.4; the discrete
model of equation (9) (forward Euler, or an exact zero-order hold); sensory delay by state
augmentation (section 3.2). Coordinates are target-relative: the target is at x = 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import STATE_NAMES, ModelParams

INTERNAL_MODELS = ("full", "no_impedance", "rigid")
NO_IMPEDANCE_STATES = ("x", "xdot", "phi", "phidot", "F")


@dataclass(frozen=True)
class LinearModel:
    """x' = A x + B u (continuous) or x[k+1] = A x[k] + B u[k] (discrete), with state names."""

    A: np.ndarray
    B: np.ndarray
    states: tuple[str, ...]

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    def index(self, names) -> list[int]:
        """Indices of the named states."""
        return [self.states.index(name) for name in names]


def continuous_full(p: ModelParams, coupling: float | None = None) -> LinearModel:
    """A and B of paper equation (7) for the 7 states of equation (5)."""
    G = p.coupling if coupling is None else coupling
    m, l, g, kh, bh, Mref = (p.ball_mass_kg, p.length_m, p.gravity_m_per_s2, p.k_h_n_per_m,
                             p.b_h_n_s_per_m, p.ref_mass_kg)
    alpha = p.arm_mass_kg + p.cart_mass_kg + m - m * G
    if alpha <= 0:
        raise ValueError(f"model.coupling = {G!r}: gives alpha = M_arm + M + m - mG = {alpha} <= 0")
    A = np.zeros((7, 7))
    A[0, 1] = 1.0
    A[1] = [-kh / alpha, -bh / alpha, m * g / alpha, 0, kh / alpha, bh / alpha, 0]
    A[2, 3] = 1.0
    A[3] = [G * kh / (l * alpha), G * bh / (l * alpha), -(g / l + G * m * g / (l * alpha)), 0,
            -G * kh / (l * alpha), -G * bh / (l * alpha), 0]
    A[4, 5] = 1.0
    A[5] = [kh / Mref, bh / Mref, 0, 0, -kh / Mref, -bh / Mref, 1 / Mref]
    A[6, 6] = -1 / p.tau_s
    B = np.zeros((7, 1))
    B[6, 0] = 1 / p.tau_s
    return LinearModel(A, B, STATE_NAMES)


def continuous_no_impedance(p: ModelParams) -> LinearModel:
    """Section 3.4: x_ref and xdot_ref removed, the muscle force F acts on the cart directly.

    Equations (1)-(3) with k_h (x_ref - x) + b_h (xdot_ref - xdot) replaced by F, so
    alpha xddot = m g phi + F and l phiddot = -g phi - G xddot.
    """
    full = continuous_full(p)
    keep = full.index(NO_IMPEDANCE_STATES)
    A = full.A[np.ix_(keep, keep)].copy()
    alpha = p.arm_mass_kg + p.cart_mass_kg + p.ball_mass_kg - p.ball_mass_kg * p.coupling
    A[1] = [0, 0, p.ball_mass_kg * p.gravity_m_per_s2 / alpha, 0, 1 / alpha]
    A[3] = [0, 0, -(p.gravity_m_per_s2 / p.length_m
                    + p.coupling * p.ball_mass_kg * p.gravity_m_per_s2 / (p.length_m * alpha)),
            0, -p.coupling / (p.length_m * alpha)]
    return LinearModel(A, full.B[keep], NO_IMPEDANCE_STATES)


def continuous_model(p: ModelParams, internal_model: str = "full") -> LinearModel:
    """Continuous model of one of ``INTERNAL_MODELS``; the true plant is always ``full``."""
    if internal_model == "full":
        return continuous_full(p)
    if internal_model == "rigid":
        return continuous_full(p, coupling=0.0)
    if internal_model == "no_impedance":
        return continuous_no_impedance(p)
    raise ValueError(f"internal_model = {internal_model!r}: expected one of {INTERNAL_MODELS}")


def discretise(model: LinearModel, dt_s: float, method: str = "euler") -> LinearModel:
    """Paper equation (9): A_d = I + dt A, B_d = dt B (``euler``), or exact ``zoh``."""
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s = {dt_s!r}: expected a positive number")
    n, p = model.B.shape
    if method == "euler":
        return LinearModel(np.eye(n) + dt_s * model.A, dt_s * model.B, model.states)
    if method == "zoh":
        from scipy.linalg import expm    # here: every node process imports this module, few need it

        M = np.zeros((n + p, n + p))
        M[:n, :n], M[:n, n:] = model.A, model.B
        E = expm(M * dt_s)
        return LinearModel(E[:n, :n], E[:n, n:], model.states)
    raise ValueError(f"method = {method!r}: expected 'euler' or 'zoh'")


DELAY_CHAINS = ("sensed", "state")


@dataclass(frozen=True)
class DelayAugmentation:
    """A system with sensory delay, as an augmented state z[k] (section 3.2).

    z[k+1] = A z[k] + B u[k], y[k] = H z[k] (+ noise); ``current`` (n, n_aug) selects the present
    state, x[k] = current z[k]; ``lift`` (n_aug, n) is the augmented state of a system that has
    rested at x, z = lift x.
    """

    A: np.ndarray
    B: np.ndarray
    H: np.ndarray
    current: np.ndarray
    lift: np.ndarray

    @property
    def n(self) -> int:
        """Number of augmented states."""
        return self.A.shape[0]


def augment_delay(A: np.ndarray, B: np.ndarray, H: np.ndarray, delay_steps: int,
                  chain: str = "sensed") -> DelayAugmentation:
    """State augmentation for a sensory delay of d = ``delay_steps``: y[k] = H x[k-d].

    ``chain`` is what the delay line carries:
    - "sensed" (default): z[k] = [x[k], H x[k-1], ..., H x[k-d]], n + k d states;
    - "state": z[k] = [x[k], x[k-1], ..., x[k-d]], n (d + 1) states, the usual full-state form.
    Both give the same observations, and the solver the same gains on x[k] and the same expected
    cost (tested): past values of unsensed states reach neither y nor the cost. For the cup-ball
    problem (n = 7, k = 4, d = 5) the sensed chain has 27 states instead of 42.
    """
    if not (isinstance(delay_steps, int) and delay_steps >= 0):
        raise ValueError(f"delay_steps = {delay_steps!r}: expected a non-negative integer")
    if chain not in DELAY_CHAINS:
        raise ValueError(f"chain = {chain!r}: expected one of {DELAY_CHAINS}")
    n, k, d = A.shape[0], H.shape[0], delay_steps
    tap = np.eye(n) if chain == "state" else H         # what enters the delay line from x[k]
    w = tap.shape[0]
    N = n + w * d
    A_aug = np.zeros((N, N))
    A_aug[:n, :n] = A
    B_aug = np.zeros((N, B.shape[1]))
    B_aug[:n] = B
    H_aug = np.zeros((k, N))
    if d:
        A_aug[n:n + w, :n] = tap                          # slot 1 <- x[k]
        A_aug[n + w:, n:N - w] = np.eye(w * (d - 1))      # slot i+1 <- slot i
        H_aug[:, N - w:] = H if chain == "state" else np.eye(k)
    else:
        H_aug[:] = H
    return DelayAugmentation(A_aug, B_aug, H_aug, np.eye(n, N), np.vstack([np.eye(n)] + [tap] * d))


def initial_state(distance_m: float, states=STATE_NAMES) -> np.ndarray:
    """Rest at distance_m before the target: x = x_ref = -distance_m, everything else 0."""
    x0 = np.zeros(len(states))
    for name in ("x", "x_ref"):
        if name in states:
            x0[states.index(name)] = -distance_m
    return x0
