"""kalman_lqg: Todorov's reaching example, reduction to LQR/Kalman, CLI, bad input."""
import numpy as np
import pytest
from scipy.io import savemat

from ofc_controller.examples import REACHING_EXPECTED_COST, reaching_problem
from ofc_controller.kalman_lqg import kalman_lqg
from ofc_controller.solve import load_problem, main as solve_main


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
    from cupball_plant.params import load_config
    from cupball_plant.scenario import Scenario
    from ofc_controller.problem import scenario_problem

    cfg = load_config().replace(**{"cost.hold_weights": [1e7, 4e5, 2.5e6, 1e5]})
    s = scenario_problem(Scenario(cfg, "full", 3)).solve(rel_tol=1e-12, max_iter=500)
    assert s.converged and s.iterations > 21 and np.all(np.diff(s.cost[3:]) > 0)
