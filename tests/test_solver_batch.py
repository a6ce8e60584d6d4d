"""kalman_lqg_batch / solve_problems equal one-at-a-time kalman_lqg solves to rounding."""
import numpy as np
import pytest

from cupball_core.config import load_config
from cupball_core.scenario import Scenario
from cupball_core.kalman_lqg import kalman_lqg
from cupball_core.kalman_lqg_batch import kalman_lqg_batch, solve_problems
from cupball_core.problem import scenario_problem
from test_solver import _noisy_random_problem


def _assert_equal(batch, single):
    for b, s in zip(batch, single, strict=True):
        assert (b.status, b.iterations) == (s.status, s.iterations)
        np.testing.assert_allclose(b.cost, s.cost, rtol=1e-12, atol=0)
        np.testing.assert_allclose(b.L, s.L, rtol=0, atol=1e-12 * np.abs(s.L).max())
        np.testing.assert_allclose(b.K, s.K, rtol=0, atol=1e-12 * np.abs(s.K).max())
        np.testing.assert_allclose(b.Xa, s.Xa, rtol=0, atol=1e-9 * np.abs(s.Xa).max())  # from L


def test_varied_cupball_problems_equal_single_solves():
    """Hold-weight scales, motor noise and two delays (two shapes, grouped by solve_problems):
    iteration counts from 3 to 17, each problem stopping at its own convergence."""
    cfg = load_config()
    problems = []
    for scale, motor, delay in [(0.01, 0.5, 5), (1, 0.2, 5), (30, 0.5, 5), (300, 0.8, 5),
                                (1, 0.5, 3), (30, 0.2, 3)]:
        c = cfg.replace(**{"cost.hold_weights": [w * scale for w in cfg.cost.hold_weights],
                           "noise.motor_scale": motor, "sensing.delay_steps": delay})
        problems.append(scenario_problem(Scenario(c, "full", 3)))
    single = [p.solve(rel_tol=1e-10) for p in problems]
    assert len({s.iterations for s in single}) >= 4
    _assert_equal(solve_problems(problems, rel_tol=1e-10), single)


def test_random_problems_with_every_noise_term_equal_single_solves():
    """Random 4-state systems (a different A, B, H per problem; no delay line) with every noise
    term on, plus an iteration cap reached by some of them."""
    problems = [_noisy_random_problem(seed) for seed in (0, 2, 3, 5, 7)]
    for max_iter in (500, 25):
        single = [kalman_lqg(**p, rel_tol=1e-12, max_iter=max_iter) for p in problems]
        _assert_equal(kalman_lqg_batch(problems, rel_tol=1e-12, max_iter=max_iter), single)
    assert {s.status for s in single} == {"converged", "max_iter"}


def test_batch_of_different_shapes_is_refused():
    with pytest.raises(ValueError, match="different shapes"):
        kalman_lqg_batch([_noisy_random_problem(0), scenario_problem(
            Scenario(load_config(), "full", 3)).arrays()])


@pytest.mark.parametrize("model", ["full", "no_impedance", "rigid"])
def test_compiled_passes_equal_numpy_passes_on_cupball_problems(model):
    """Every internal model, both delay-line layouts (sensed: 7 + 4 d states; state: 7 (d + 1)),
    a short and the shipped delay: the compiled passes give the numpy passes' iterations, costs,
    L and K to 1e-12 (observed differences ~1e-14: summation order only)."""
    cfg = load_config()
    for delay, chain in ((2, "state"), (5, "sensed"), (5, "state")):
        c = cfg.replace(**{"sensing.delay_steps": delay})
        p = scenario_problem(Scenario(c, model, 4), chain=chain).arrays()
        _assert_equal([kalman_lqg(**p, rel_tol=1e-10)], [kalman_lqg(**p, rel_tol=1e-10, compiled=False)])


def test_compiled_passes_equal_numpy_passes_where_the_recursion_is_sensitive():
    """A point of the fit's box (no-impedance model, hold weights 10^5.4 x the shipped ones):
    here rounding that breaks the symmetry of the backward pass's Se grows until the iteration
    diverges (a kernel version that did not re-symmetrise Se and Sx each step was off by 5e-4
    from the first iteration and never converged); the numpy passes converge in 8."""
    from cupball_experiments import openparams as op
    point = {"log10_hold_scale": 5.38, "log10_ratio_xdot": 0.41, "log10_ratio_phi": 0.34,
             "log10_ratio_phidot": -0.55, "delay_steps": 5, "log10_sensory_scale": -0.86,
             "log10_motor_scale": -0.45, "log10_estimation_scale": 0.63}
    cfg = load_config().replace(**op.overlay(point))
    p = scenario_problem(Scenario(cfg, "no_impedance", 3)).arrays()
    numpy = kalman_lqg(**p, rel_tol=1e-10, compiled=False)
    assert numpy.converged
    _assert_equal([kalman_lqg(**p, rel_tol=1e-10)], [numpy])

