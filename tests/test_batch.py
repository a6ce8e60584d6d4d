"""Batch simulator: Monte Carlo against the solver, coordinates, seeding, gain cache."""
import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from cupball_experiments.batch import realised_cost, simulate
from cupball_core.noise import NoiseStream
from cupball_core.scenario import Scenario
from cupball_core import gain_cache
from cupball_core import problem as problem_module
from cupball_core.problem import scenario_problem, solve_scenario, solve_scenarios


def test_monte_carlo_cost_matches_expected_cost(config):
    """Full internal model (= plant), every noise source on: mean realised cost of 4000 runs
    lies within 3 standard errors of kalman_lqg's expected cost (fails ~0.3 % by chance)."""
    sc = Scenario(config, "full", 3)
    cfg = sc.config
    assert cfg.noise.motor_scale > 0 and max(cfg.noise.process_std) > 0
    assert min(cfg.sensing.sensory_std) > 0 and max(cfg.noise.estimation_std) > 0
    sol = solve_scenario(sc)
    cost = realised_cost(simulate(sc, runs=4000, seed=11))
    se = cost.std(ddof=1) / np.sqrt(cost.size)
    assert abs(cost.mean() - sol.expected_cost) < 3 * se, (cost.mean(), sol.expected_cost, se)
    # The test has power: a 5 % error in the expected cost would be detected.
    assert 3 * se < 0.05 * sol.expected_cost


def test_gains_vanish_on_delayed_blocks(config):
    for model in ("full", "no_impedance", "rigid"):
        sc = Scenario(config, model, 4)
        L = solve_scenario(sc).L
        assert np.all(L[:, :, sc.internal.n:] == 0)
        assert np.any(L[:, :, :sc.internal.n] != 0)


def test_sensed_delay_chain_gives_the_full_state_chains_gains(config):
    """The solved problem carries only the sensed channels through the delay (27 states for
    the full model); the usual full-state augmentation (42 states) has the same expected cost
    per iteration and the same gains on the present state, to rounding (1e-12 relative; the
    two differ only in the order of floating-point sums). Filter gains agree on the states the
    two share: the present state and the sensed channels of every delayed block."""
    for model in ("full", "no_impedance"):
        sc = Scenario(config, model, 3)
        sensed, full = (scenario_problem(sc, chain).solve(rel_tol=1e-10) for chain in ("sensed", "state"))
        n, d = sc.internal.n, sc.delay_steps
        k = sc.H_internal.shape[0]
        assert sensed.L.shape[2] == n + k * d and full.L.shape[2] == n * (d + 1)
        assert sensed.iterations == full.iterations
        np.testing.assert_allclose(sensed.cost, full.cost, rtol=1e-12)
        np.testing.assert_allclose(sensed.L[:, :, :n], full.L[:, :, :n], rtol=0,
                                   atol=1e-12 * np.abs(full.L).max())
        sensed_rows = np.argmax(sc.H_internal, axis=1)     # state index of each channel
        shared = np.concatenate([np.arange(n)] + [n * (j + 1) + sensed_rows for j in range(d)])
        np.testing.assert_allclose(sensed.K, full.K[:, shared], rtol=0,
                                   atol=1e-12 * np.abs(full.K).max())


def test_no_impedance_observations_map_by_name(config):
    """The true plant's sensed channels x, xdot, phi, phidot are the no-impedance model's
    states 0..3; its force state F (index 4) is never observed."""
    sc = Scenario(config, "no_impedance", 3)
    assert sc.internal.states == ("x", "xdot", "phi", "phidot", "F")
    np.testing.assert_array_equal(sc.H_internal, np.eye(4, 5))
    np.testing.assert_array_equal(sc.H_plant, np.eye(4, 7))
    # Noise-free, the no-impedance filter's position estimate tracks the true position
    # (up to model mismatch, within 2 cm over the run) while its F drifts from the plant's F.
    r = simulate(sc, runs=1, seed=None)
    assert np.max(np.abs(r.xhat[0, :, 0] - r.x[0, :, 0])) < 0.02
    np.testing.assert_array_equal(r.xhat[0, 0], [-0.25, 0, 0, 0, 0])


def test_same_seed_same_runs_different_seed_different_runs(config):
    sc = Scenario(config, "rigid", 4)
    a, b, c = (simulate(sc, 3, s) for s in (5, 5, 6))
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)
    assert np.max(np.abs(a.x - c.x)) > 1e-4
    # Noise is drawn per step as (runs, dim): reproducibility holds for a fixed (seed, runs).
    assert a.x.shape == (3, 187, 7) and a.y.shape == (3, 187, 4) and a.u.shape == (3, 186, 1)


def test_gain_cache_reuses_and_keys_on_inputs(config, tmp_path, monkeypatch):
    monkeypatch.setenv("CUPBALL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(gain_cache, "_memory", {})
    sc = Scenario(config, "full", 3)
    first = solve_scenario(sc)
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1
    # A fresh process finds the entry on disk and solves nothing.
    code = ("import os, cupball_core.kalman_lqg as k; k.kalman_lqg = None; "
            "import cupball_core.problem as p; from cupball_core.config import load_config; "
            "from cupball_core.scenario import Scenario; "
            "print(p.solve_scenario(Scenario(load_config(), 'full', 3)).expected_cost)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "CUPBALL_CACHE_DIR": str(tmp_path)}, check=True)
    assert float(out.stdout) == first.expected_cost
    # Any change of an input is a different key.
    other = Scenario(config.replace(**{"sensing.delay_steps": 4}), "full", 3)
    k1 = gain_cache.problem_key(scenario_problem(sc), 1e-10, 500)
    k2 = gain_cache.problem_key(scenario_problem(other), 1e-10, 500)
    assert k1 != k2 and k1 == gain_cache.problem_key(scenario_problem(sc), 1e-10, 500)
    assert gain_cache.problem_key(scenario_problem(sc), 1e-11, 500) != k1
    # Q is hashed by its non-zero layers and their indices: the same layers one step earlier,
    # or one value changed, are other problems.
    problem = scenario_problem(sc)
    Q = problem.Q.copy()
    Q[-1, 0, 0] *= 1.5
    for changed in (np.roll(problem.Q, -1, axis=0), Q):
        assert dataclasses.replace(problem, Q=changed).digest != problem.digest


@pytest.mark.parametrize("model", ["full", "no_impedance"])
def test_noise_free_run_equals_the_noisy_formulas_with_zero_draws(config, monkeypatch, model):
    """Seed None: the plant, sensor and filter leave their zero noise terms out; every array
    equals that of the full noisy formulas fed zero draws. Broken once (on purpose): the
    sensor's noise-free branch reading the newest state instead of the delayed one -> fails."""
    sc = Scenario(config, model, 3)
    fast = simulate(sc, 2, None)
    monkeypatch.setattr(NoiseStream, "draw", lambda self: np.zeros(self.shape))
    slow = simulate(sc, 2, 0)  # seeded, so the noisy formulas run, every draw zero
    for name in ("x", "y", "xhat", "u"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)


def test_a_scenario_builds_its_problem_once(config, monkeypatch):
    """One problem (built, hashed) per Scenario object, shared by the batched solve, later
    lookups and a rollout's filter and policy. Broken once (on purpose): ``Scenario.problem``
    a plain property -> built 4 times."""
    built = []
    real = problem_module.scenario_problem
    monkeypatch.setattr(problem_module, "scenario_problem", lambda sc, chain="sensed": built.append(sc) or real(sc, chain))
    sc = Scenario(config, "rigid", 3)
    solve_scenarios([sc], use_disk=False)
    solve_scenario(sc)
    simulate(sc, 1, None)
    assert built == [sc]
    assert sc.problem.digest == real(sc).digest  # the cached digest is that of a fresh build


def test_runs_must_be_positive(config):
    with pytest.raises(ValueError, match="runs = 0"):
        simulate(Scenario(config), runs=0, seed=0)
