"""kalman_lqg for a stack of problems of one shape, in one call.

Problems of the compiled passes' case (one control, selection H, D = 0: every cupball
problem; ``kalman_lqg.compiled_case``) are solved one at a time: compiled, a solve has no
per-call cost left for a stack to share (measured: docs/benchmarks.md). The others run the
numpy passes with a leading problem axis: every product is one ``np.matmul`` over the stack,
so numpy's per-call cost is paid once per step for all problems instead of once per problem.
Each problem stops at its own convergence (``kalman_lqg._stop_status``); finished problems
drop out of the stack. Results equal one-at-a-time ``kalman_lqg`` solves to rounding (tested
to 1e-12 relative: L, K, costs, iterations, status).
"""
from __future__ import annotations

import time
from collections import defaultdict
from typing import Iterable, Mapping

import numpy as np

from .kalman_lqg import (LQGSolution, _expected_trajectory, _prepare, _solve_right,
                         _stop_status, compiled_passes, solve_prepared)

_ARGS = ("A", "B", "C", "C0", "H", "D", "D0", "E0", "Q", "R", "X1", "S1")


def _t(x: np.ndarray) -> np.ndarray:
    return x.swapaxes(-1, -2)


def _solve_sym(M: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """M^-1 rhs for a stack of symmetric M (P, q, q), rhs (P, q, w): batched LU, or the single
    path's Cholesky/pinv solve per problem when a matrix is singular."""
    try:
        return np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError:
        return np.stack([_solve_right(Mi, ri.T).T for Mi, ri in zip(M, rhs)])


def _forward_pass(TL, TR, s, H, Ls, BCBC, Ds, D0D0, noise3, X1, S1, K):
    """Batched ``kalman_lqg._forward_pass``: every argument has a leading problem axis P;
    TL, TR (P, N-1, 3, m, n); BCBC (P, n*n, p*p) or None; Ds (P, count, k, n)."""
    P, n, m = S1.shape[0], S1.shape[1], TL.shape[3]
    r = n - m
    Ht = _t(H)
    S = np.empty((P, 3, n, n))
    S[:, 0], S[:, 1], S[:, 2] = S1, 0.0, X1[:, :, None] * X1[:, None, :]
    W, Snew = np.empty_like(S), np.empty_like(S)
    for k in range(K.shape[1]):
        SiE = S[:, 0]
        M = H @ (SiE @ Ht) + D0D0
        if Ds.shape[1]:
            X = SiE + S[:, 2] + S[:, 1] + _t(S[:, 1])
            for i in range(Ds.shape[1]):
                M += Ds[:, i] @ X @ _t(Ds[:, i])
        np.matmul(TL[:, k], S, out=W[:, :, :m])         # [A SiE, (A-BL) SiXE, (A-BL) SiX]
        W[:, :, m:] = S[:, :, s:s + r]
        G = W[:, 0] @ Ht                                 # A SiE H'
        Kk = _t(_solve_sym(M, _t(G)))
        K[:, k] = Kk
        KG = Kk @ _t(G)
        Z = (W[:, 1] @ Ht) @ _t(Kk)
        np.matmul(W, _t(TR[:, k]), out=Snew[..., :m])
        Snew[..., m:] = W[..., s:s + r]
        Snew += noise3
        Snew[:, 0] -= KG
        Snew[:, 1] -= Z
        Snew[:, 2] += KG
        Snew[:, 2] += Z
        Snew[:, 2] += _t(Z)
        if BCBC is not None:
            LSiL = Ls[:, k] @ S[:, 2] @ _t(Ls[:, k])
            Snew[:, 0] += (BCBC @ LSiL.reshape(P, -1, 1)).reshape(P, n, n)
        S, Snew = Snew, S


def _backward_pass(A, T, s, B, AK, Ks, CC, DsT, We, C0C0, Q, R, X1, S1, L):
    """Batched ``kalman_lqg._backward_pass``; returns the expected costs (P,)."""
    P, n, m = A.shape[0], A.shape[1], T.shape[1]
    r = n - m
    Bm, Tt, At = B[:, :m], _t(T), _t(A)
    BmT = _t(Bm)
    Sx, Se, cost = Q[:, -1].copy(), np.zeros((P, n, n)), np.zeros(P)
    for k in range(L.shape[1] - 1, -1, -1):
        cost += (Sx * C0C0).sum(axis=(1, 2)) + (Se * We[:, k]).sum(axis=(1, 2))
        SxB = Sx[:, :, :m] @ Bm
        BSxB = BmT @ SxB[:, :m]
        M = R[:, k] + BSxB
        if CC is not None:
            BSB = BSxB + BmT @ (Se[:, :m, :m] @ Bm)
            M += (CC @ BSB.reshape(P, -1, 1)).reshape(M.shape)
        AtSxB = Tt @ SxB[:, :m]                          # A' Sx B
        AtSxB[:, s:s + r] += SxB[:, m:]
        Lk = _solve_sym(M, _t(AtSxB))
        L[:, k] = Lk
        PL = AtSxB @ Lk
        AKk = AK[:, k]
        newSe = _t(AKk) @ (Se @ AKk)
        newSe += PL
        newSx = At @ (Sx @ A)
        newSx -= PL
        newSx += Q[:, k]
        if DsT.shape[1]:
            KSK = _t(Ks[:, k]) @ Se @ Ks[:, k]
            for i in range(DsT.shape[1]):
                newSx += DsT[:, i] @ KSK @ _t(DsT[:, i])
        Sx, Se = newSx, newSe
    X1S = X1[:, None, :]
    return (cost + (X1S @ Sx @ _t(X1S))[:, 0, 0]
            + np.trace((Se + Sx) @ S1, axis1=1, axis2=2))


def _check_one_shape(preps: list[dict]) -> None:
    shapes = {(p["A"].shape, p["B"].shape, p["H"].shape, p["Q"].shape) for p in preps}
    if len(shapes) > 1:
        raise ValueError(f"kalman_lqg_batch: problems of different shapes {sorted(shapes)}; "
                         "use solve_problems to group them")


def _stack(preps: list[dict]) -> dict:
    """The prepared problems as stacks (P, ...); noise stacks padded to a common count."""
    n = preps[0]["A"].shape[0]
    st = {v: np.stack([p[v] for p in preps]) for v in
          ("A", "B", "H", "Q", "R", "X1", "S1", "C0C0", "D0D0", "E0E0", "noise3")}
    structure = {(p["m"], p["s"]) for p in preps}
    m, s = structure.pop() if len(structure) == 1 else (n, 0)
    st["m"], st["s"], st["T"] = m, s, st["A"][:, :m].copy()
    for key in ("BCBC", "CC"):
        mats = [p[key] for p in preps]
        like = next((x for x in mats if x is not None), None)
        st[key] = None if like is None else np.stack(
            [np.zeros_like(like) if x is None else x for x in mats])
    for key in ("Ds", "DsT"):
        count = max(p[key].shape[0] for p in preps)
        tail = preps[0][key].shape[1:]
        st[key] = np.stack([np.concatenate([p[key], np.zeros((count - p[key].shape[0],) + tail)])
                            for p in preps])
    return st


def _iteration(w: dict, st: dict, m: int) -> np.ndarray:
    """One iteration of the general batched passes (any A, B, H per problem); the costs (P,)."""
    T, B, L, K, A, H = w["T"], w["B"], w["L"], w["K"], w["A"], w["H"]
    TBL = T[:, None] - B[:, None, :m] @ L                # top rows of A - B L[k], (P, N-1, m, n)
    Tb = np.broadcast_to(T[:, None], TBL.shape)
    TL = np.stack([Tb, TBL, TBL], axis=2)
    TR = np.stack([Tb, Tb, TBL], axis=2)
    _forward_pass(TL, TR, st["s"], H, L, w.get("BCBC"), w["Ds"], w["D0D0"],
                  w["noise3"], w["X1"], w["S1"], K)
    We = K @ w["D0D0"][:, None] @ _t(K) + (w["E0E0"] + w["C0C0"])[:, None]
    return _backward_pass(A, T, st["s"], B, A[:, None] - K @ H[:, None], K, w.get("CC"),
                          w["DsT"], We, w["C0C0"], w["Q"], w["R"], w["X1"], w["S1"], L)


def kalman_lqg_batch(problems: Iterable[Mapping], *, rel_tol: float = 1e-12,
                     max_iter: int = 500) -> list[LQGSolution]:
    """Solve a stack of kalman_lqg problems of one shape (same n, p, k and N) together.

    problems: mappings of kalman_lqg's arguments (A, B, C, C0, H, D, D0, E0, Q, R, X1, S1;
    shapes and units as in ``kalman_lqg``), e.g. ``LQGProblem.arrays()``. Returns one
    LQGSolution per problem, in order, equal to ``kalman_lqg(**problem)`` to rounding.
    Problems the compiled passes solve (``kalman_lqg.compiled_case``: every cupball problem)
    are solved one at a time, exactly as ``kalman_lqg`` does; the others are stacked on the
    numpy passes, each solution's ``seconds`` then being the stack's wall time per problem.
    """
    preps = [_prepare(**{v: pr[v] for v in _ARGS}) for pr in problems]
    _check_one_shape(preps)
    sols: list[LQGSolution | None] = [None] * len(preps)
    stacked = []
    for i, pr in enumerate(preps):
        passes = compiled_passes(pr)
        if passes is not None:
            sols[i] = solve_prepared(pr, rel_tol, max_iter, time.perf_counter(), passes)
        else:
            stacked.append(i)
    if len(stacked) == 1:                                # a stack of one costs more than a solve
        sols[stacked[0]] = solve_prepared(preps[stacked[0]], rel_tol, max_iter, time.perf_counter(), None)
        stacked = []
    for i, sol in zip(stacked, _solve_stacked([preps[i] for i in stacked], rel_tol, max_iter)):
        sols[i] = sol
    return sols


def _solve_stacked(preps: list[dict], rel_tol: float, max_iter: int) -> list[LQGSolution]:
    """kalman_lqg's iteration on a stack of prepared problems, the numpy passes batched over
    the stack; each problem leaves the stack when it stops (``_stop_status``)."""
    t0 = time.perf_counter()
    if not preps:
        return []
    st = _stack(preps)
    P, N, n = st["Q"].shape[0], st["Q"].shape[1], st["A"].shape[1]
    p, k_obs, m = st["B"].shape[2], st["H"].shape[1], st["m"]
    work = {key: val for key, val in st.items() if isinstance(val, np.ndarray)}
    work["L"] = np.zeros((P, N - 1, p, n))
    work["K"] = np.zeros((P, N - 1, n, k_obs))
    index = np.arange(P)                                 # problem of each row of `work`
    costs: list[list[float]] = [[] for _ in range(P)]
    out: dict[int, tuple] = {}
    for it in range(max_iter):
        w = work
        L, K = w["L"], w["K"]
        cost = _iteration(w, st, m)
        done = np.zeros(len(index), dtype=bool)
        for row, prob in enumerate(index):
            costs[prob].append(float(cost[row]))
            status = _stop_status(costs[prob], rel_tol)
            if status is None and it == max_iter - 1:
                status = "max_iter"
            if status is not None:
                out[prob] = (L[row].copy(), K[row].copy(), status)
                done[row] = True
        if done.all():
            break
        if done.any():                                   # finished problems leave the stack
            keep = ~done
            index = index[keep]
            work = {key: (val[keep] if isinstance(val, np.ndarray) else val)
                    for key, val in work.items()}
    seconds = (time.perf_counter() - t0) / P
    sols = []
    for prob, pr in enumerate(preps):
        L, K, status = out[prob]
        sols.append(LQGSolution(L=L, K=K, cost=np.asarray(costs[prob]),
                                Xa=_expected_trajectory(pr["A"], pr["B"], L, pr["X1"]),
                                iterations=len(costs[prob]), status=status, seconds=seconds))
    return sols


def solve_problems(problems: list, *, rel_tol: float = 1e-12, max_iter: int = 500,
                   batch_size: int = 64) -> list[LQGSolution]:
    """Solve many problems (``LQGProblem`` objects or mappings of kalman_lqg's arguments):
    grouped by shape (n, p, k, N), each group in batches of up to ``batch_size``; returns
    the solutions in the order of ``problems``."""
    arrays = [pr.arrays() if hasattr(pr, "arrays") else pr for pr in problems]
    groups: dict[tuple, list[int]] = defaultdict(list)
    for i, a in enumerate(arrays):
        key = (np.shape(a["A"]), np.shape(a["B"]), np.shape(a["H"]), np.shape(a["Q"]))
        groups[key].append(i)
    sols: list[LQGSolution | None] = [None] * len(arrays)
    for members in groups.values():
        for start in range(0, len(members), batch_size):
            chunk = members[start:start + batch_size]
            for i, sol in zip(chunk, kalman_lqg_batch([arrays[i] for i in chunk],
                                                      rel_tol=rel_tol, max_iter=max_iter)):
                sols[i] = sol
    return sols
