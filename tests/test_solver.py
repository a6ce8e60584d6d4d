"""kalman_lqg: Todorov's reaching example, reduction to LQR/Kalman, CLI, bad input."""
import numpy as np
import pytest
from scipy.io import savemat

from cupball_core.examples import REACHING_EXPECTED_COST, reaching_problem
from cupball_core.kalman_lqg import kalman_lqg
from cupball_core.solve import load_problem, main as solve_main


def test_reaching_example_expected_cost():
    sol = reaching_problem().solve(rel_tol=1e-14)
    assert sol.converged
    # kalman_lqg.m reports 1.203582721566e-03; the issue allows 1e-9 relative error.
    assert abs(sol.expected_cost - REACHING_EXPECTED_COST) <= 1e-9 * REACHING_EXPECTED_COST
    assert sol.L.shape == (29, 1, 5) and sol.K.shape == (29, 5, 3) and sol.Xa.shape == (30, 5)


def _random_system(rng, n=4, p=2, k=3):
    A = np.eye(n) + 0.05 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, p))
    H = rng.standard_normal((k, n))
    C0 = 0.1 * rng.standard_normal((n, n))
    D0 = np.diag(rng.uniform(0.1, 0.5, k))
    N = 25
    Q = np.zeros((N, n, n))
    M = rng.standard_normal((n, n))
    Q[-5:] = M @ M.T
    S1 = 0.01 * np.eye(n)
    return A, B, H, C0, D0, Q, S1


def test_no_multiplicative_noise_gives_lqr_and_kalman_gains():
    rng = np.random.default_rng(3)
    A, B, H, C0, D0, Q, S1 = _random_system(rng)
    R = 0.3 * np.eye(2)
    X1 = rng.standard_normal(4)
    sol = kalman_lqg(A, B, 0, C0, H, 0, D0, 0, Q, R, X1, S1, rel_tol=1e-14)
    assert sol.converged
    N = Q.shape[0]
    # Finite-horizon LQR (Riccati recursion), computed independently.
    S = Q[-1]
    for k in range(N - 2, -1, -1):
        Lk = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
        np.testing.assert_allclose(sol.L[k], Lk, rtol=1e-9, atol=1e-12)
        S = Q[k] + A.T @ S @ (A - B @ Lk)
    # Predictor-form Kalman filter: K = A P H'(H P H' + D0 D0')^-1, P' = A P A' - K H P A' + C0 C0'.
    P = S1
    for k in range(N - 1):
        Kk = A @ P @ H.T @ np.linalg.inv(H @ P @ H.T + D0 @ D0.T)
        np.testing.assert_allclose(sol.K[k], Kk, rtol=1e-9, atol=1e-12)
        P = (A - Kk @ H) @ P @ A.T + C0 @ C0.T


def _noisy_random_problem(seed=5):
    """A random system with every kalman_lqg noise term on: signal-dependent c (scalar),
    process C0, state-dependent observation D, sensory D0, internal estimation E0, spread S1."""
    rng = np.random.default_rng(seed)
    A, B, H, C0, D0, Q, S1 = _random_system(rng)
    n, p, k = A.shape[0], B.shape[1], H.shape[0]
    return dict(A=A, B=B, C=0.5, C0=C0, H=H, D=0.3 * rng.standard_normal((k, n)), D0=D0,
                E0=0.05 * rng.standard_normal((n, n)), Q=Q, R=0.3 * np.eye(p),
                X1=rng.standard_normal(n), S1=S1)


def _literal_kalman_lqg(A, B, C, C0, H, D, D0, E0, Q, R, X1, S1, iterations):
    """kalman_lqg.m's two passes transcribed line by line (pinv, no shared products), for one
    scalar C (C_i = c e_i e_i') and one D matrix: the oracle for the optimised passes."""
    n, p, N = A.shape[0], B.shape[1], Q.shape[0]
    K, L, costs = np.zeros((N - 1, n, H.shape[0])), np.zeros((N - 1, p, n)), []
    for _ in range(iterations):
        SiE, SiX, SiXE = S1.copy(), np.outer(X1, X1), np.zeros((n, n))
        for k in range(N - 1):
            temp = SiE + SiX + SiXE + SiXE.T
            K[k] = A @ SiE @ H.T @ np.linalg.pinv(H @ SiE @ H.T + D0 @ D0.T + D @ temp @ D.T)
            newE = E0 @ E0.T + C0 @ C0.T + (A - K[k] @ H) @ SiE @ A.T
            LSiL = L[k] @ SiX @ L[k].T
            newE = newE + B @ np.diag(np.diag(LSiL) * C ** 2) @ B.T
            AL = A - B @ L[k]
            SiX = (E0 @ E0.T + K[k] @ H @ SiE @ A.T + AL @ SiX @ AL.T
                   + AL @ SiXE @ H.T @ K[k].T + K[k] @ H @ SiXE.T @ AL.T)
            SiE = newE
            SiXE = AL @ SiXE @ (A - K[k] @ H).T - E0 @ E0.T
        Sx, Se, cost = Q[-1], np.zeros((n, n)), 0.0
        for k in range(N - 2, -1, -1):
            cost += np.trace(Sx @ C0 @ C0.T) + np.trace(
                Se @ (K[k] @ D0 @ D0.T @ K[k].T + E0 @ E0.T + C0 @ C0.T))
            temp = R + B.T @ Sx @ B + np.diag(np.diag(B.T @ (Sx + Se) @ B) * C ** 2)
            L[k] = np.linalg.pinv(temp) @ B.T @ Sx @ A
            AK = A - K[k] @ H
            newE = A.T @ Sx @ B @ L[k] + AK.T @ Se @ AK
            Sx = Q[k] + A.T @ Sx @ (A - B @ L[k]) + D.T @ (K[k].T @ Se @ K[k]) @ D
            Se = newE
        costs.append(cost + X1 @ Sx @ X1 + np.trace((Se + Sx) @ S1))
    return L, K, np.array(costs)


def test_passes_match_a_literal_transcription_of_kalman_lqg_m():
    """Every noise term on, 8 iterations: the optimised passes (shared products, Cholesky
    solves) give kalman_lqg.m's costs, L and K to rounding (1e-10 relative)."""
    problem = _noisy_random_problem()
    sol = kalman_lqg(**problem, rel_tol=0.0, max_iter=8)
    L, K, costs = _literal_kalman_lqg(**problem, iterations=8)
    assert sol.status == "max_iter" and sol.iterations == 8
    np.testing.assert_allclose(sol.cost, costs, rtol=1e-10)
    np.testing.assert_allclose(sol.L, L, rtol=0, atol=1e-10 * np.abs(L).max())
    np.testing.assert_allclose(sol.K, K, rtol=0, atol=1e-10 * np.abs(K).max())


def _delay_line_problem(seed=1, cols=(0, 1), plant=3, delay=3):
    """A random plant (``plant`` states, one control) behind a delay line of ``delay`` copies
    (A's lower rows shift states, B = 0 there) observed by a selection H (unit rows picking
    states ``cols`` of the last copy), with every noise term on: the structure the passes
    exploit (``_shift_rows``, ``_selection``, the one-control signal-dependent term)."""
    rng = np.random.default_rng(seed)
    n, k = plant * (delay + 1), len(cols)
    A = np.zeros((n, n))
    A[:plant, :plant] = np.eye(plant) + 0.1 * rng.standard_normal((plant, plant))
    A[plant:, :-plant] = np.eye(n - plant)
    B = np.zeros((n, 1))
    B[:plant, 0] = rng.standard_normal(plant)
    H = np.zeros((k, n))
    H[np.arange(k), n - plant + np.asarray(cols)] = 1.0
    C0 = np.zeros((n, plant))
    C0[:plant] = 0.1 * rng.standard_normal((plant, plant))
    N = 20
    Q = np.zeros((N, n, n))
    M = rng.standard_normal((plant, plant))
    Q[-5:, :plant, :plant] = M @ M.T
    return dict(A=A, B=B, C=0.5, C0=C0, H=H, D=0.2 * rng.standard_normal((k, n)),
                D0=np.diag(rng.uniform(0.1, 0.5, k)), E0=0.05 * rng.standard_normal((n, plant)),
                Q=Q, R=0.3 * np.eye(1), X1=rng.standard_normal(n), S1=0.01 * np.eye(n))


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "numpy"])
@pytest.mark.parametrize("cols", [(0, 1), (2, 0)])
def test_structured_passes_match_the_literal_transcription(cols, compiled):
    """A delay line observed through a selection H (consecutive columns: slices; not
    consecutive: index arrays), one control: the passes' structured products (slice copies for
    the shift rows, selections for H, the one-control signal-dependent term) give
    kalman_lqg.m's costs, L and K to rounding. Without state-dependent observation noise
    (D = 0) the compiled passes (``lqg_kernels``) solve it, with D the numpy passes."""
    from cupball_core.kalman_lqg import _prepare, compiled_case
    problem = _delay_line_problem(cols=cols)
    if compiled:
        problem["D"] = 0.0
    pr = _prepare(**problem)
    assert pr["m"] == 3 and pr["hs"] is not None and pr["bb"] is not None
    assert isinstance(pr["hs"], slice) == (cols == (0, 1))
    assert compiled_case(pr) == compiled
    sol = kalman_lqg(**problem, rel_tol=0.0, max_iter=8)
    L, K, costs = _literal_kalman_lqg(**{**problem, "D": pr["Ds"].sum(axis=0)}, iterations=8)
    np.testing.assert_allclose(sol.cost, costs, rtol=1e-10)
    np.testing.assert_allclose(sol.L, L, rtol=0, atol=1e-10 * np.abs(L).max())
    np.testing.assert_allclose(sol.K, K, rtol=0, atol=1e-10 * np.abs(K).max())


def test_singular_innovation_covariance_falls_back_to_pinv(monkeypatch):
    """No sensory noise and no initial spread: H SiE H' + D0 D0' is 0 until the delay line
    fills, so the compiled forward pass gives up and the numpy passes' pinv solves it; the
    result is kalman_lqg.m's (pinv) to rounding. Broken once on purpose: a kernel that does
    not report the singular matrix gives NaN gains -> fails."""
    from cupball_core import kalman_lqg as kl
    problem = {**_delay_line_problem(), "D": 0.0, "D0": 0.0, "S1": 0.0}
    calls = []
    real = kl.numpy_iteration
    monkeypatch.setattr(kl, "numpy_iteration", lambda *a: calls.append(1) or real(*a))
    sol = kalman_lqg(**problem, rel_tol=0.0, max_iter=6)
    n, k = problem["A"].shape[0], problem["H"].shape[0]
    L, K, costs = _literal_kalman_lqg(**{**problem, "D": np.zeros((k, n)), "D0": np.zeros((k, k)),
                                         "S1": np.zeros((n, n))}, iterations=6)
    assert len(calls) == 6                               # every iteration fell back
    np.testing.assert_allclose(sol.cost, costs, rtol=1e-10)
    np.testing.assert_allclose(sol.L, L, rtol=0, atol=1e-10 * np.abs(L).max())
    np.testing.assert_allclose(sol.K, K, rtol=0, atol=1e-10 * np.abs(K).max())


def test_expected_cost_matches_monte_carlo_with_every_noise_term():
    """A random system with all of kalman_lqg's noise terms on (signal-dependent C, process C0,
    state-dependent observation D, sensory D0, internal estimation E0, initial spread S1): the
    mean realised cost of 20,000 runs with the solver's L and K lies within 3 standard errors of
    the expected cost (fails ~0.3 % of seeds by chance; the seed is fixed)."""
    problem = _noisy_random_problem()
    sol = kalman_lqg(**problem, rel_tol=1e-12)
    assert sol.converged
    A, B, c, C0, H, D, D0, E0, Q, R, X1, S1 = problem.values()
    n, p, k = A.shape[0], B.shape[1], H.shape[0]
    rng = np.random.default_rng(6)

    runs = 20_000
    x = X1 + rng.standard_normal((runs, n)) @ np.linalg.cholesky(S1).T
    xhat = np.tile(X1, (runs, 1))
    cost = np.zeros(runs)
    for t in range(Q.shape[0] - 1):
        u = -xhat @ sol.L[t].T
        cost += np.einsum("ri,ij,rj->r", x, Q[t], x) + np.einsum("ri,ij,rj->r", u, R, u)
        y = (x @ H.T + rng.standard_normal((runs, 1)) * (x @ D.T)
             + rng.standard_normal((runs, k)) @ D0.T)
        u_noisy = u * (1 + c * rng.standard_normal((runs, p)))   # C_i = c e_i e_i'
        x = x @ A.T + u_noisy @ B.T + rng.standard_normal((runs, C0.shape[1])) @ C0.T
        xhat = (xhat @ A.T + u @ B.T + (y - xhat @ H.T) @ sol.K[t].T
                + rng.standard_normal((runs, n)) @ E0.T)
    cost += np.einsum("ri,ij,rj->r", x, Q[-1], x)
    se = cost.std(ddof=1) / np.sqrt(runs)
    assert abs(cost.mean() - sol.expected_cost) < 3 * se, (cost.mean(), sol.expected_cost, se)
    assert 3 * se < 0.05 * sol.expected_cost   # power: a 5 % error in the formula would show


def test_expected_trajectory_follows_mean_dynamics():
    sol = reaching_problem().solve()
    p = reaching_problem()
    for k in range(29):
        np.testing.assert_allclose(sol.Xa[k + 1], (p.A - p.B @ sol.L[k]) @ sol.Xa[k], atol=1e-15)


def test_iteration_cap_is_reported():
    sol = reaching_problem().solve(rel_tol=1e-300, max_iter=3)
    assert sol.status == "max_iter" and sol.iterations == 3 and len(sol.cost) == 3


@pytest.mark.parametrize("change, message", [
    (dict(A=np.eye(3)), "B: shape"),
    (dict(Q=np.zeros((5, 5))), "Q: shape"),
    (dict(X1=np.array([np.nan, 0, 0, 0, 0.1])), "X1 contains NaN"),
    (dict(R=np.array(-1.0)), "R: expected positive definite"),
    (dict(H=np.eye(3, 4)), "H: shape"),
])
def test_bad_input_names_the_argument(change, message):
    args = reaching_problem().arrays() | change
    with pytest.raises(ValueError, match=message):
        kalman_lqg(**args)


def test_cli_solves_matlab_layout(tmp_path, capsys):
    p = reaching_problem()
    mat = {k: v for k, v in p.arrays().items()}
    mat["Q"] = np.moveaxis(mat["Q"], 0, -1)  # MATLAB: n x n x N
    savemat(tmp_path / "reach.mat", mat)
    out = tmp_path / "gains.npz"
    assert solve_main([str(tmp_path / "reach.mat"), "--out", str(out)]) == 0
    z = np.load(out)
    assert z["L"].shape == (29, 1, 5) and z["K"].shape == (29, 5, 3)
    assert abs(z["cost"][-1] - REACHING_EXPECTED_COST) <= 1e-9 * REACHING_EXPECTED_COST
    assert int(z["iterations"]) == len(z["cost"]) and float(z["seconds"]) > 0
    # An existing output is never overwritten without --force.
    before = out.read_bytes()
    assert solve_main([str(tmp_path / "reach.mat"), "--out", str(out)]) == 2
    assert out.read_bytes() == before
    assert "exists" in capsys.readouterr().err


def test_cli_rejects_problem_missing_variables(tmp_path, capsys):
    np.savez(tmp_path / "p.npz", A=np.eye(2))
    assert solve_main([str(tmp_path / "p.npz"), "--out", str(tmp_path / "o.npz")]) == 2
    assert "missing variables" in capsys.readouterr().err
    assert not (tmp_path / "o.npz").exists()


def test_npz_and_mat_layouts_agree(tmp_path):
    p = reaching_problem()
    np.savez(tmp_path / "p.npz", **p.arrays())
    mat = p.arrays()
    mat["Q"] = np.moveaxis(mat["Q"], 0, -1)
    savemat(tmp_path / "p.mat", mat)
    a, b = load_problem(tmp_path / "p.npz").solve(), load_problem(tmp_path / "p.mat").solve()
    np.testing.assert_allclose(a.L, b.L, rtol=1e-12)  # same numbers, only the memory layout differs


def test_divergence_guard_lets_convergence_from_below_finish():
    """With large hold weights the cup-ball cost rises every iteration by shrinking steps;
    kalman_lqg.m's bare rule (rose in > 3 of the last 10) would stop it at iteration 21."""
    from cupball_core.config import load_config
    from cupball_core.scenario import Scenario
    from cupball_core.problem import scenario_problem

    cfg = load_config().replace(**{"cost.hold_weights": [1e7, 4e5, 2.5e6, 1e5]})
    s = scenario_problem(Scenario(cfg, "full", 3)).solve(rel_tol=1e-12, max_iter=500)
    assert s.converged and s.iterations > 21 and np.all(np.diff(s.cost[3:]) > 0)


def _undamped_oscillator(n_steps=2000, omega=8.8, dt=0.01):
    """A 2-state oscillator held at the end of a 20 s horizon, Euler-discretised (slightly
    unstable open loop, like the cup-ball pendulum): its recursions amplify rounding so the
    converged cost fluctuates by ~1e-9 relative, as 8000-step cup-ball problems do."""
    Q = np.zeros((n_steps + 1, 2, 2))
    Q[-50:] = np.diag([1e4, 400.0])
    return dict(A=np.array([[1, dt], [-omega ** 2 * dt, 1]]), B=np.array([[0], [dt]]), C=0.5,
                C0=np.diag([0, 0.1 * dt]), H=np.array([[1.0, 0.0]]), D=0, D0=np.array([[0.01]]),
                E0=np.diag([1e-3, 1e-3]), Q=Q, R=np.eye(1), X1=np.array([-0.25, 0]),
                S1=np.zeros((2, 2)))


def test_cost_at_rounding_level_on_a_long_horizon_is_converged():
    """The reported bug: the cost settles within 3 iterations, then moves by ~1e-9 relative
    (rounding) against rel_tol; kalman_lqg.m's guard called that 'diverged' at 21. (rel_tol
    1e-12 rather than 1e-10 so that a change that happens to fall below it is unlikely; the
    numpy passes' rounding shows the case, the compiled passes' rounding here happens to fall
    below rel_tol at iteration 4 - both must end converged.)"""
    for compiled in (False, True):
        sol = kalman_lqg(**_undamped_oscillator(), rel_tol=1e-12, max_iter=100, compiled=compiled)
        assert sol.status == "converged" and sol.iterations <= 20, (compiled, sol.status, sol.iterations)
    sol = kalman_lqg(**_undamped_oscillator(), rel_tol=1e-12, max_iter=100, compiled=False)
    last = np.abs(np.diff(sol.cost[-5:])) / sol.cost[-1]
    assert 1e-12 < last.min() and last.max() < 1e-7    # stopped at rounding level


def test_rounding_level_rule_leaves_a_drifting_cost_alone():
    """Costs that move both ways but drift, or whose changes shrink, are not rounding noise."""
    from cupball_core.kalman_lqg import _stop_status

    base = 1.0 + 1e-9 * np.array([0, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1])
    assert _stop_status(list(base), 1e-15) == "converged"
    assert _stop_status(list(base + 1.5e-9 * np.arange(11)), 1e-15) is None       # drift
    shrinking = 1.0 + 1e-9 * np.cumsum([(-0.5) ** i for i in range(11)])
    assert _stop_status(list(shrinking), 1e-15) is None                          # converging
    assert _stop_status(list(1.0 + 1e-3 * np.array([0, 1] * 5 + [0])), 1e-15) is None  # cycle
