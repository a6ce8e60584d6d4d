"""Coupled optimal control and estimation for LQG with signal-dependent noise (Todorov 2005).

The general form of Todorov's public ``kalman_lqg.m``::

    x[k+1]    = A x[k] + B (I + sum_i eps_i C_i) u[k] + C0 w[k]
    y[k]      = H x[k] + sum_i eps_i D_i x[k] + D0 v[k]
    xhat[k+1] = A xhat[k] + B u[k] + K[k] (y[k] - H xhat[k]) + E0 n[k]
    u[k]      = -L[k] xhat[k]
    cost      = sum_k x[k]' Q[k] x[k] + u[k]' R[k] u[k],   x[0] ~ N(X1, S1)

with N time points (k = 0..N-1), N-1 control steps. The iteration alternates a forward pass
(filter gains K given L) and a backward pass (control gains L given K, and the expected cost
of that pair) until the cost changes by less than ``rel_tol`` relative to itself.

Array layout is time-first (numpy habit): Q is (N, n, n); the MATLAB layout (n, n, N) is
converted at the file boundary, in ``cupball_core.solve.load_problem``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LQGSolution:
    """Gains and diagnostics of one solve.

    L: (N-1, p, n) control gains; K: (N-1, n, k) filter gains; cost: expected cost of every
    iteration; Xa: (N, n) expected state trajectory; seconds: wall time of the solve (s);
    status: 'converged', 'max_iter' or 'diverged'.
    """

    L: np.ndarray
    K: np.ndarray
    cost: np.ndarray
    Xa: np.ndarray
    iterations: int
    status: str
    seconds: float

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def expected_cost(self) -> float:
        return float(self.cost[-1])


def _as_stack(name: str, value, shape_tail: tuple[int, ...]) -> np.ndarray:
    """Noise scalings as a stack (count, *shape_tail); 0 or None means none."""
    if value is None or (np.ndim(value) == 0 and float(value) == 0.0):
        return np.zeros((0,) + shape_tail)
    arr = np.asarray(value, dtype=float)
    if arr.shape == shape_tail:
        arr = arr[None]
    if arr.ndim != len(shape_tail) + 1 or arr.shape[1:] != shape_tail:
        raise ValueError(f"{name}: shape {arr.shape}, expected {shape_tail} or (count, *{shape_tail})")
    return arr


def _matrix(name: str, value, rows: int, default_cols: int | None = None) -> np.ndarray:
    """A noise input matrix with ``rows`` rows; 0 means a zero column."""
    if value is None or (np.ndim(value) == 0 and float(value) == 0.0):
        return np.zeros((rows, default_cols or 1))
    arr = np.atleast_2d(np.asarray(value, dtype=float))
    if arr.shape[0] != rows:
        raise ValueError(f"{name}: shape {arr.shape}, expected {rows} rows")
    return arr


def signal_dependent_stack(C, p: int) -> np.ndarray:
    """C_i matrices (count, p, p) from kalman_lqg's conventions.

    A scalar c or a length-p vector means independent noise on each control channel
    (C_i = c_i e_i e_i'); a (p, p) matrix is one C_1; a (count, p, p) stack is taken as is.
    """
    if C is None:
        return np.zeros((0, p, p))
    arr = np.asarray(C, dtype=float)
    if arr.ndim == 0 or (arr.ndim == 1 and arr.size == p) or arr.shape == (p, 1):
        c = np.broadcast_to(arr.ravel(), (p,))
        stack = np.zeros((p, p, p))
        for i in range(p):
            stack[i, i, i] = c[i]
        return stack[np.abs(c) > 0]
    return _as_stack("C", arr, (p, p))


def _validate(A, B, H, Q, R, X1, S1):
    for name, arr in (("A", A), ("B", B), ("H", H), ("Q", Q), ("R", R), ("X1", X1), ("S1", S1)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contains NaN or inf")
    n = A.shape[0]
    if A.shape != (n, n):
        raise ValueError(f"A: shape {A.shape}, expected square")
    if B.ndim != 2 or B.shape[0] != n:
        raise ValueError(f"B: shape {B.shape}, expected ({n}, p)")
    if H.ndim != 2 or H.shape[1] != n:
        raise ValueError(f"H: shape {H.shape}, expected (k, {n})")
    if Q.ndim != 3 or Q.shape[1:] != (n, n) or Q.shape[0] < 2:
        raise ValueError(f"Q: shape {Q.shape}, expected (N, {n}, {n}) with N >= 2 time points")
    if X1.shape != (n,):
        raise ValueError(f"X1: shape {X1.shape}, expected ({n},)")
    if S1.shape != (n, n):
        raise ValueError(f"S1: shape {S1.shape}, expected ({n}, {n})")


def _solve_right(M: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """rhs @ pinv(M) for a symmetric M: Cholesky solve (LAPACK dposv, called directly since
    numpy's solve wrapper costs more than the solve) where M is positive definite, else pinv."""
    from scipy.linalg.lapack import dposv   # here: importing scipy costs a node process 0.2 s

    _, X, info = dposv(M, rhs.T)
    if info == 0:
        return X.T
    return rhs @ np.linalg.pinv(M)


def _congruence_sum(Ms: np.ndarray, X: np.ndarray) -> np.ndarray:
    """sum_i M_i X M_i' (a short loop beats einsum for the few small matrices here)."""
    acc = Ms[0] @ X @ Ms[0].T
    for Mi in Ms[1:]:
        acc = acc + Mi @ X @ Mi.T
    return acc


def _shift_rows(A: np.ndarray, B: np.ndarray) -> tuple[int, int]:
    """(m, s) with A[m + i] = e[s + i]' and B[m + i] = 0 for i < n - m: the rows of a delay
    line, which copy states s.. one step on. m = n when the last row is not such a row."""
    n = A.shape[0]
    m, s = n, 0
    for i in range(n - 1, -1, -1):
        nz = np.flatnonzero(A[i])
        if len(nz) != 1 or A[i, nz[0]] != 1.0 or np.any(B[i]) or (m < n and nz[0] != s - 1):
            break
        m, s = i, int(nz[0])
    return m, s


def _hull(mask: np.ndarray) -> slice:
    """The shortest slice holding every True of ``mask`` (an empty slice when none)."""
    nz = np.flatnonzero(mask)
    return slice(int(nz[0]), int(nz[-1]) + 1) if len(nz) else slice(0, 0)


def _selection(H: np.ndarray) -> slice | np.ndarray | None:
    """Columns picked by H when every row of H is a unit row e_j' (y = x[cols], each column
    once): a slice when they are consecutive, else an index array; None for any other H.
    Products with such an H are exact copies (x * 1 + 0 * y ... = x), so selecting instead of
    multiplying changes no bit."""
    cols = []
    for row in H:
        nz = np.flatnonzero(row)
        if len(nz) != 1 or row[nz[0]] != 1.0:
            return None
        cols.append(int(nz[0]))
    c = np.array(cols)
    if len(set(cols)) < len(cols):                         # a state observed twice: K H adds
        return None
    if np.all(np.diff(c) == 1):
        return slice(int(c[0]), int(c[-1]) + 1)
    return c


# The two passes are kalman_lqg.m's recursions with the products they share formed once:
# with G = A SiE H' and K = G M^-1, (A-KH) SiE A' = A SiE A' - K G', K H SiE A' = K G', and
# (A-BL) SiXE (A-KH)' = Y A' - Z with Y = (A-BL) SiXE, Z = Y H' K'. The forward pass keeps
# [SiE, SiXE, SiX] as one (3, n, n) stack, so the six n x n x n products of a step are two
# stacked products with A, A - B L (left, then right). A delay line's rows of A (``_shift_rows``)
# copy states: only the top m rows T of A (and T - B L) are multiplied, the rest is a slice
# copy. Gain-dependent matrices are formed for all k at once before each loop; np.dot is used
# for 2-D products because it costs less than @ per call (the loops are call-bound).
_dot = np.dot


def _forward_pass(TL, TR, s, H, hs, Ls, BCBC, bb, Ds, D0D0, noise3, X1, S1, K):
    """Filter gains K[k] (written in place) for control gains Ls.

    TL[k], TR[k]: (3, m, n) top rows of the left factors (A, A-BL[k], A-BL[k]) and the right
    factors (A, A, A-BL[k]) of [SiE, SiXE, SiX]; the rows below m copy states s.. (delay line).
    hs: the columns H selects (``_selection``) or None. BCBC: (n*n, p*p) sum_i (B C_i) (x)
    (B C_i), or None; bb: for one control, (rows, block) of sum_i (B C_i)(B C_i)' on the rows
    of B that are not zero (used instead of BCBC), else None. noise3: (3, n, n) constant terms.
    """
    n = S1.shape[0]
    m = TL.shape[2]
    r = n - m
    Ht = H.T
    S = np.empty((3, n, n))                            # [SiE, SiXE, SiX]
    S[0], S[1], S[2] = S1, 0.0, np.outer(X1, X1)
    W, Snew = np.empty((3, n, n)), np.empty((3, n, n))
    pick = hs is not None
    hs2 = (hs, hs) if isinstance(hs, slice) else (np.ix_(hs, hs) if pick else None)
    if bb is not None:
        brows, bblock = bb
    for k in range(K.shape[0]):
        SiE = S[0]
        if pick:
            M = SiE[hs2] + D0D0                            # H SiE H' + D0 D0'
        else:
            M = _dot(H, _dot(SiE, Ht))
            M += D0D0
        if len(Ds):
            M = M + _congruence_sum(Ds, SiE + S[2] + S[1] + S[1].T)
        np.matmul(TL[k], S, out=W[:, :m])
        W[:, m:] = S[:, s:s + r]                           # W = [A SiE, Y, (A-BL) SiX]
        G = W[0][:, hs] if pick else _dot(W[0], Ht)        # A SiE H'
        Kk = _solve_right(M, G)                            # A SiE H' (H SiE H' + ...)^-1
        K[k] = Kk
        KG = _dot(Kk, G.T)                                 # K H SiE A'
        Z = _dot(W[1][:, hs] if pick else _dot(W[1], Ht), Kk.T)   # (A-BL) SiXE H' K'
        np.matmul(W, TR[k].transpose(0, 2, 1), out=Snew[:, :, :m])
        Snew[:, :, m:] = W[:, :, s:s + r]                  # [A SiE A', Y A', (A-BL) SiX (A-BL)']
        Snew += noise3                                     # + [E0E0' + C0C0', -E0E0', E0E0']
        Snew[0] -= KG                                      # SiE: (A-KH) SiE A' + ...
        Snew[1] -= Z                                       # SiXE: (A-BL) SiXE (A-KH)' - E0E0'
        Snew[2] += KG                                      # SiX: ... + Z + Z' + K H SiE A'
        Snew[2] += Z
        Snew[2] += Z.T
        if bb is not None:                                 # SiE: + (L SiX L') sum_i B C_i C_i' B'
            LSiX = _dot(Ls[k, 0], S[2])
            Snew[0, brows, brows] += _dot(LSiX, Ls[k, 0]) * bblock
        elif BCBC is not None:                             # SiE: + sum_i B C_i L SiX L' C_i' B'
            LSiL = _dot(_dot(Ls[k], S[2]), Ls[k].T)
            Snew[0] += _dot(BCBC, LSiL.ravel()).reshape(n, n)
        S, Snew = Snew, S


def _backward_pass(A, T, s, B, AK, Ks, CC, DsT, We, C0C0, Q, R, X1, S1, L):
    """Control gains L[k] (written in place) for filter gains Ks, with AK[k] = A - K[k] H and
    We[k] = K[k] D0D0' K[k]' + E0E0' + C0C0'; returns the expected cost of the pair.

    T: (m, n) top rows of A; rows m.. copy states s.. and B[m:] = 0 (``_shift_rows``).
    CC: (p*p, p*p) sum_i C_i' (x) C_i' or None.
    """
    n, m = T.shape[1], T.shape[0]
    r = n - m
    Bm, Tt = B[:m], T.T
    BmT = Bm.T
    sr = slice(s, s + r)
    At = A.T
    Sx, Se, cost = Q[-1].copy(), np.zeros((n, n)), 0.0
    for k in range(L.shape[0] - 1, -1, -1):
        # trace(Sx C0C0') + trace(Se (K D0D0' K' + E0E0' + C0C0')), as elementwise sums
        cost += np.vdot(Sx, C0C0) + np.vdot(Se, We[k])
        SxB = _dot(Sx[:, :m], Bm)
        BSxB = _dot(BmT, SxB[:m])
        M = R[k] + BSxB
        if CC is not None:                                 # + sum_i C_i' B' (Sx + Se) B C_i
            BSB = BSxB + _dot(BmT, _dot(Se[:m, :m], Bm))
            M += _dot(CC, BSB.ravel()).reshape(M.shape)
        AtSxB = _dot(Tt, SxB[:m])                          # A' Sx B
        AtSxB[sr] += SxB[m:]
        Lk = _solve_right(M, AtSxB).T                      # (R + ...)^-1 B' Sx A
        L[k] = Lk
        P = _dot(AtSxB, Lk)                                # A' Sx B L
        newSe = _dot(AK[k].T, _dot(Se, AK[k]))             # (A-KH)' Se (A-KH)
        newSe += P                                         # A'Sx B L + (A-KH)' Se (A-KH)
        newSx = _dot(At, _dot(Sx, A))                      # Q + A' Sx (A - B L)
        newSx -= P
        newSx += Q[k]
        if len(DsT):
            newSx += _congruence_sum(DsT, _dot(_dot(Ks[k].T, Se), Ks[k]))
        Sx, Se = newSx, newSe
    return cost + X1 @ Sx @ X1 + np.trace((Se + Sx) @ S1)


# Rounding level: over the last _NOISE_WINDOW iterations the cost moved both ways, by no more
# than _NOISE_CAP relative, ended within the largest single change of where it started (no
# drift) and the changes stopped shrinking. Long horizons amplify rounding in the recursions:
# 8000-step cup-ball problems fluctuate by 1e-9 relative, a 2000-step undamped oscillator by
# 3e-9, above rel_tol = 1e-10, and kalman_lqg.m's guard then called the converged cost diverged.
_NOISE_WINDOW = 10
_NOISE_CAP = 1e-6


def _stop_status(costs: list[float], rel_tol: float) -> str | None:
    """'converged', 'diverged' or None (go on) after the expected costs of iterations so far."""
    cost = costs[-1]
    if not np.isfinite(cost):
        return "diverged"
    if len(costs) > 1 and abs(costs[-2] - cost) <= rel_tol * abs(cost):
        return "converged"
    if len(costs) > _NOISE_WINDOW:
        steps = np.diff(costs[-_NOISE_WINDOW - 1:])
        size = np.abs(steps)
        half = _NOISE_WINDOW // 2
        if (size.max() <= _NOISE_CAP * abs(cost) and steps.min() < 0 < steps.max()
                and abs(cost - costs[-_NOISE_WINDOW - 1]) <= size.max()
                and size[half:].max() >= 0.5 * size[:half].max()):
            return "converged"
    # Divergence guard: kalman_lqg.m's rule (the cost rose in more than 3 of the last 10
    # iterations), but only while the changes stop shrinking; a cost that converges from
    # below (rising by ever smaller steps, seen for large hold weights) is not divergence.
    if len(costs) > 20:
        steps = np.diff(costs[-11:])
        if np.sum(steps > 0) > 3 and abs(steps[-1]) >= abs(steps[-2]):
            return "diverged"
    return None


def _prepare(A, B, C, C0, H, D, D0, E0, Q, R, X1, S1) -> dict:
    """kalman_lqg's arguments checked and in the passes' form (shared with the batched solve)."""
    A, B, H = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (A, B, H))
    Q = np.ascontiguousarray(Q, dtype=float)
    X1 = np.asarray(X1, dtype=float).ravel()
    S1 = np.atleast_2d(np.asarray(S1, dtype=float)) if np.ndim(S1) else np.zeros((A.shape[0],) * 2)
    n, p, k_obs = A.shape[0], B.shape[1], H.shape[0]
    R_arr = np.asarray(R, dtype=float)
    _validate(A, B, H, Q, R_arr, X1, S1)
    N = Q.shape[0]
    if R_arr.ndim == 0:
        R_arr = np.broadcast_to(R_arr * np.eye(p), (N - 1, p, p))
    elif R_arr.shape == (p, p):
        R_arr = np.broadcast_to(R_arr, (N - 1, p, p))
    elif R_arr.shape != (N - 1, p, p):
        raise ValueError(f"R: shape {R_arr.shape}, expected scalar, ({p}, {p}) or ({N - 1}, {p}, {p})")
    if np.any(np.linalg.eigvalsh(R_arr) <= 0):
        raise ValueError("R: expected positive definite effort cost")
    Cs = signal_dependent_stack(C, p)
    Ds = _as_stack("D", D, (k_obs, n))
    C0 = _matrix("C0", C0, n)
    D0 = _matrix("D0", D0, k_obs)
    E0 = _matrix("E0", E0, n)
    C0C0, D0D0, E0E0 = C0 @ C0.T, D0 @ D0.T, E0 @ E0.T
    DsT = Ds.transpose(0, 2, 1).copy()

    m, s = _shift_rows(A, B)
    T = A[:m].copy()
    j = _hull(T.any(axis=0))                               # columns where T is not zero
    hs = _selection(H)
    noise3 = np.stack([E0E0 + C0C0, -E0E0, E0E0])
    BCs = np.matmul(B, Cs)                                 # B C_i, (count, n, p)
    BCBC = (np.einsum("iac,ibd->abcd", BCs, BCs).reshape(n * n, p * p) if len(Cs) else None)
    CC = (np.einsum("ica,idb->abcd", Cs, Cs).reshape(p * p, p * p) if len(Cs) else None)
    bb = None
    if p == 1 and len(Cs):                                 # BCBC on the rows where B is not 0
        rows = _hull(B[:, 0] != 0)
        bb = (rows, BCBC.reshape(n, n)[rows, rows].copy())
    return dict(A=A, B=B, H=H, Q=Q, R=R_arr, X1=X1, S1=S1, Cs=Cs, Ds=Ds, DsT=DsT, C0C0=C0C0,
                D0D0=D0D0, E0E0=E0E0, m=m, s=s, T=T, j=j, hs=hs, noise3=noise3, BCBC=BCBC,
                CC=CC, bb=bb)


def _expected_trajectory(A, B, L, X1) -> np.ndarray:
    """Xa (N, n): the mean state under u = -L x (no noise), from X1."""
    Xa = np.zeros((L.shape[0] + 1, A.shape[0]))
    Xa[0] = X1
    for k in range(L.shape[0]):                  # A x - B (L x): products with vectors only
        x = Xa[k]
        Xa[k + 1] = _dot(A, x) - _dot(B, _dot(L[k], x))
    return Xa


def compiled_case(pr: dict) -> bool:
    """Whether the compiled passes (``lqg_kernels``) solve a prepared problem: one control,
    a selection H, no state-dependent observation noise (every cupball problem)."""
    return pr["B"].shape[1] == 1 and pr["hs"] is not None and len(pr["Ds"]) == 0


def compiled_passes(pr: dict):
    """``lqg_kernels.CompiledPasses`` of a prepared problem in ``compiled_case``, else None.
    numba is imported here, not at module level, so processes that only load cached gains
    (the graph's nodes) do not pay for it."""
    if not compiled_case(pr):
        return None
    from .lqg_kernels import CompiledPasses
    return CompiledPasses(pr)


def numpy_iteration(pr: dict, L: np.ndarray, K: np.ndarray) -> float:
    """One iteration of the numpy passes on a prepared problem: K from L, then L from K (in
    place, L (N-1, p, n), K (N-1, n, k)); the expected cost of the new pair."""
    A, B, H, T, m, s = pr["A"], pr["B"], pr["H"], pr["T"], pr["m"], pr["s"]
    TBL = T - np.matmul(B[:m], L)                          # top rows of A - B L[k]
    Tb = np.broadcast_to(T, TBL.shape)
    TL = np.stack([Tb, TBL, TBL], axis=1)
    TR = np.stack([Tb, Tb, TBL], axis=1)
    _forward_pass(TL, TR, s, H, pr["hs"], L, pr["BCBC"], pr["bb"], pr["Ds"], pr["D0D0"],
                  pr["noise3"], pr["X1"], pr["S1"], K)
    We = np.matmul(np.matmul(K, pr["D0D0"]), K.transpose(0, 2, 1)) + (pr["E0E0"] + pr["C0C0"])
    return _backward_pass(A, T, s, B, A - np.matmul(K, H), K, pr["CC"], pr["DsT"], We,
                          pr["C0C0"], pr["Q"], pr["R"], pr["X1"], pr["S1"], L)


def kalman_lqg(A, B, C, C0, H, D, D0, E0, Q, R, X1, S1, *, rel_tol: float = 1e-12,
               max_iter: int = 500, compiled: bool = True) -> LQGSolution:
    """Solve the finite-horizon LQG problem with multiplicative noise (Todorov 2005).

    Parameters
    ----------
    A : (n, n) state transition; B : (n, p) control input.
    C : signal-dependent noise scaling: scalar, (p,) vector, (p, p) or (count, p, p); 0 = none.
    C0 : (n, c0) additive process noise input, 0 = none.
    H : (k, n) observation matrix. D : state-dependent observation noise, (k, n) or
        (count, k, n); 0 = none. D0 : (k, d0) sensory noise input. E0 : (n, e0) internal
        estimation noise input, 0 = none.
    Q : (N, n, n) state cost per time point. R : scalar, (p, p) or (N-1, p, p) effort cost.
    X1 : (n,) initial mean; S1 : (n, n) initial covariance.
    rel_tol : stop when |cost[i] - cost[i-1]| <= rel_tol * |cost[i]|.
    max_iter : iteration cap.
    compiled : use the compiled passes where they apply (``compiled_case``); False: the numpy
        passes throughout (the reference the compiled ones are tested against).

    Returns
    -------
    LQGSolution

    Raises
    ------
    ValueError on mismatched shapes, NaN or a non-positive-definite effort cost.
    """
    t0 = time.perf_counter()
    pr = _prepare(A, B, C, C0, H, D, D0, E0, Q, R, X1, S1)
    return solve_prepared(pr, rel_tol, max_iter, t0, compiled_passes(pr) if compiled else None)


def solve_prepared(pr: dict, rel_tol: float, max_iter: int, t0: float, passes) -> LQGSolution:
    """kalman_lqg's iteration on a prepared problem (``_prepare``) with ``passes`` (from
    ``compiled_passes``; None: the numpy passes); t0: perf_counter at the start of the solve
    (for ``seconds``)."""
    N, n, p, k_obs = pr["Q"].shape[0], pr["A"].shape[0], pr["B"].shape[1], pr["H"].shape[0]
    L = np.zeros((N - 1, p, n))
    K = np.zeros((N - 1, n, k_obs))
    costs: list[float] = []
    for _ in range(max_iter):
        cost = passes.iteration(L, K) if passes is not None else None
        if cost is None:                                   # not the kernels' case, or pinv needed
            cost = numpy_iteration(pr, L, K)
        costs.append(float(cost))
        status = _stop_status(costs, rel_tol)
        if status is not None:
            break
    else:
        status = "max_iter"
    Xa = (passes.expected_trajectory(L) if passes is not None
          else _expected_trajectory(pr["A"], pr["B"], L, pr["X1"]))
    return LQGSolution(L=L, K=K, cost=np.asarray(costs), Xa=Xa, iterations=len(costs),
                       status=status, seconds=time.perf_counter() - t0)
