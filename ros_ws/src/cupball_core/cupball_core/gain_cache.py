"""Gains keyed by a hash of everything they depend on, reused across runs and processes.

The key is the SHA-256 of the solver version, the stopping rule and the SHA-256 of every
problem array (name, shape, dtype and bytes; ``LQGProblem.digest``). Entries live in memory
and as ``<key>.npz`` files in the cache directory (``$CUPBALL_CACHE_DIR``, default
``~/.cache/cupball/gains``), written atomically so concurrent processes never read a
half-written file. The memory holds the ``MEMORY_ENTRIES`` most recently used solutions (a
sweep solves thousands of problems, each ~0.3 MB). ``cached_solve_many`` solves the misses
of a list of problems with the batched solver (``kalman_lqg_batch.solve_problems``; equal to
one-at-a-time solves to rounding, tested).
"""
from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .kalman_lqg import LQGSolution

if TYPE_CHECKING:  # the problem type is only named here; problem.py imports this module
    from .problem import LQGProblem

#: Part of every key: gains of another solver version are not served (2: compiled passes,
#: equal to version 1's numpy passes to rounding; 3: the kernels' sums in another order).
SOLVER_VERSION = "kalman_lqg-py-3"
MEMORY_ENTRIES = 256
_memory: dict[str, LQGSolution] = {}  # insertion order = recency (least recent first)


def _remember(key: str, sol: LQGSolution) -> None:
    _memory.pop(key, None)
    _memory[key] = sol
    while len(_memory) > MEMORY_ENTRIES:
        del _memory[next(iter(_memory))]


def cache_dir() -> Path:
    return Path(os.environ.get("CUPBALL_CACHE_DIR", Path.home() / ".cache" / "cupball" / "gains"))


def problem_key(problem: "LQGProblem", rel_tol: float, max_iter: int) -> str:
    """SHA-256 of the solver version, the stopping rule and the problem's arrays (their hash,
    ``LQGProblem.digest``, computed once per problem object)."""
    return hashlib.sha256(f"{SOLVER_VERSION}|{rel_tol!r}|{max_iter}|{problem.digest}".encode()).hexdigest()


def _write(path: Path, sol: LQGSolution) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, L=sol.L, K=sol.K, cost=sol.cost, Xa=sol.Xa, iterations=sol.iterations,
                     status=sol.status, seconds=sol.seconds)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _read(path: Path) -> LQGSolution | None:
    try:
        with np.load(path) as z:
            return LQGSolution(L=z["L"], K=z["K"], cost=z["cost"], Xa=z["Xa"],
                               iterations=int(z["iterations"]), status=str(z["status"]),
                               seconds=float(z["seconds"]))
    except (OSError, ValueError, KeyError):
        return None  # unreadable entry: solve again and overwrite it


def cached_solve(problem: "LQGProblem", rel_tol: float = 1e-12, max_iter: int = 500,
                 use_disk: bool = True) -> LQGSolution:
    """Solve ``problem`` or return the stored solution of an identical problem.

    Raises ``RuntimeError`` when the iteration does not converge (nothing is cached then).
    """
    key = problem_key(problem, rel_tol, max_iter)
    sol = _lookup(key, use_disk)
    if sol is None:
        sol = _store(key, problem.solve(rel_tol=rel_tol, max_iter=max_iter), use_disk)
    _remember(key, sol)
    return sol


def _lookup(key: str, use_disk: bool) -> LQGSolution | None:
    if key in _memory:
        return _memory[key]
    path = cache_dir() / f"{key}.npz"
    return _read(path) if use_disk and path.exists() else None


def _store(key: str, sol: LQGSolution, use_disk: bool) -> LQGSolution:
    if not sol.converged:
        raise RuntimeError(f"kalman_lqg did not converge ({sol.status} after {sol.iterations} "
                           f"iterations, last cost {sol.cost[-1]:.6g})")
    if use_disk:
        _write(cache_dir() / f"{key}.npz", sol)
    return sol


def cached_solve_many(problems: list["LQGProblem"], rel_tol: float = 1e-12, max_iter: int = 500,
                      use_disk: bool = True) -> list[LQGSolution | RuntimeError]:
    """``cached_solve`` for a list: the misses are solved together by the batched solver
    (problems of one shape per batch). Returns, per problem, the solution or the
    ``RuntimeError`` a non-converged solve raises in ``cached_solve`` (nothing cached then)."""
    from .kalman_lqg_batch import solve_problems

    keys = [problem_key(p, rel_tol, max_iter) for p in problems]
    out: list = [_lookup(k, use_disk) for k in keys]
    todo = {k: i for i, (k, s) in enumerate(zip(keys, out)) if s is None}  # duplicates solved once
    misses = [problems[i] for i in todo.values()]
    solved = solve_problems(misses, rel_tol=rel_tol, max_iter=max_iter) if misses else []
    fresh = {}
    for k, sol in zip(todo, solved):
        try:
            fresh[k] = _store(k, sol, use_disk)
        except RuntimeError as exc:
            fresh[k] = exc
    for i, k in enumerate(keys):
        out[i] = out[i] if out[i] is not None else fresh[k]
        if not isinstance(out[i], RuntimeError):
            _remember(k, out[i])
    return out
