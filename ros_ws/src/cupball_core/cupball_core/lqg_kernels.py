"""Compiled passes of kalman_lqg for one control, a selection H and a delay-line A (numba).

The case of every cupball problem: B has one column, H picks observed states (its rows are
unit rows e_j', ``kalman_lqg._selection``), there is no state-dependent observation noise
(D = 0), and A's lower rows copy states one step on (``kalman_lqg._shift_rows``): A = [T; shift]
with T the top m rows, not zero only in columns j0:j1, rows m.. copying states s.. and
B[m:] = 0. The recursions are ``kalman_lqg``'s numpy passes (the same products, in the same
forms) written as loops over that structure: products with A touch only T's non-zero
columns, the shift rows are index offsets, products with H are column picks, and no
n x n x n product is formed. Inner loops run along rows (contiguous, so they vectorise);
products that would run along a column are formed transposed, as rows: in the forward pass
the columns :m of W A' (``Nt``), in the backward pass Y = X A's columns j0:j1 as rows of
T' X, which is exact only for symmetric X — true of Sx and Se (their recursions are symmetric;
rounding keeps them symmetric to ~1e-16 relative, which is all the passes' equality to the
numpy passes, 1e-12, needs). Tested against the numpy passes and a line-by-line transcription
of kalman_lqg.m.

Arrays are as ``kalman_lqg._prepare`` gives them. The forward pass returns False when
H SiE H' + D0 D0' is not positive definite; the caller then solves the problem with the
numpy passes (pinv), as kalman_lqg.m does. numba compiles on first use and caches the machine
code beside this file (``cache=True``); ``fastmath`` allows reassociation and contraction only
(no assumption that values are finite, so a diverging cost still shows as inf or NaN).
"""
from __future__ import annotations

import numpy as np
from numba import njit

_FASTMATH = {"reassoc", "contract"}


@njit(cache=True, fastmath=_FASTMATH)
def _cholesky(M, U):
    """U upper triangular with U'U = M (k x k); False when M is not positive definite."""
    k = M.shape[0]
    for a in range(k):
        for c in range(a, k):
            acc = M[a, c]
            for e in range(a):
                acc -= U[e, a] * U[e, c]
            if a == c:
                if not acc > 0.0:
                    return False
                U[a, a] = np.sqrt(acc)
            else:
                U[a, c] = acc / U[a, a]
    return True


@njit(cache=True, fastmath=_FASTMATH)
def forward_one(T, j0, j1, s, b, hs, L, D0D0, noise3, X1, S1, br0, br1, bblock, K):
    """Filter gains K (N-1, n, k), written in place, for control gains L (N-1, n).

    T (m, n), b (m,) = B[:m, 0], hs (k,) the observed columns, D0D0 (k, k), noise3 (3, n, n)
    = [E0E0' + C0C0', -E0E0', E0E0'], X1 (n,), S1 (n, n); bblock the signal-dependent block
    sum_i (B C_i)(B C_i)' on rows br0:br1 (empty when C = 0). Returns False if H SiE H' +
    D0 D0' is not positive definite at some step (K is then incomplete).
    """
    n, m, kk = S1.shape[0], T.shape[0], hs.shape[0]
    r, nj = n - m, j1 - j0
    S0, S1x, S2 = S1.copy(), np.zeros((n, n)), np.outer(X1, X1)      # SiE, SiXE, SiX
    N0, N1, N2 = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    W0, W1, W2 = np.empty((m, n)), np.empty((m, n)), np.empty((m, n))  # top rows of A S, (A-BL) S
    LS1, LS2, W2L = np.empty(n), np.empty(n), np.empty(n)
    Gt, Kt, W1t = np.empty((kk, n)), np.empty((kk, n)), np.empty((kk, n))
    M, U = np.empty((kk, kk)), np.empty((kk, kk))
    E0, E1, E2 = noise3[0], noise3[1], noise3[2]
    Et = np.empty((3, m, n))                                  # noise3[:, :, :m] transposed
    for c in range(3):
        for q in range(m):
            for a in range(n):
                Et[c, q, a] = noise3[c, a, q]
    Wj = np.empty((3, nj, n))           # columns j of W = [A SiE, (A-BL) SiXE, (A-BL) SiX], transposed
    Nt = np.empty((3, m, n))            # columns :m of the three updates, transposed
    for k in range(L.shape[0]):
        Lk, Kk = L[k], K[k]
        for a in range(kk):                                   # M = H SiE H' + D0 D0'
            for c in range(kk):
                M[a, c] = S0[hs[a], hs[c]] + D0D0[a, c]
        LS1[:] = 0.0                                          # L SiXE, L SiX
        LS2[:] = 0.0
        for i in range(n):
            li = Lk[i]
            for q in range(n):
                LS1[q] += li * S1x[i, q]
                LS2[q] += li * S2[i, q]
        for i in range(m):                                    # top rows: T S, T S - b (L S)
            bi = b[i]
            for q in range(n):
                W0[i, q] = 0.0
                W1[i, q] = -bi * LS1[q]
                W2[i, q] = -bi * LS2[q]
            for jj in range(j0, j1):
                t = T[i, jj]
                if t != 0.0:
                    for q in range(n):
                        W0[i, q] += t * S0[jj, q]
                        W1[i, q] += t * S1x[jj, q]
                        W2[i, q] += t * S2[jj, q]
        for a in range(n):                                    # G' = (A SiE H')', ((A-BL) SiXE H')', (A-BL) SiX L'
            if a < m:
                r0, r1, r2 = W0[a], W1[a], W2[a]
            else:
                r0, r1, r2 = S0[s + a - m], S1x[s + a - m], S2[s + a - m]
            for e in range(kk):
                Gt[e, a] = r0[hs[e]]
                W1t[e, a] = r1[hs[e]]
            for jj in range(nj):
                Wj[0, jj, a] = r0[j0 + jj]
                Wj[1, jj, a] = r1[j0 + jj]
                Wj[2, jj, a] = r2[j0 + jj]
            acc = 0.0
            for q in range(n):
                acc += r2[q] * Lk[q]
            W2L[a] = acc
        for q in range(m):                                    # columns :m: (.) A', (.)(A-BL)', as rows
            for c in range(3):
                Nt[c, q, :] = Et[c, q, :]
            bq = b[q]
            for a in range(n):
                Nt[2, q, a] -= bq * W2L[a]
            for jj in range(nj):
                t = T[q, j0 + jj]
                if t != 0.0:
                    for c in range(3):
                        for a in range(n):
                            Nt[c, q, a] += t * Wj[c, jj, a]
        if not _cholesky(M, U):
            return False
        for row in range(n):                                  # K = G M^-1 (two triangular solves)
            for a in range(kk):
                acc = Gt[a, row]
                for e in range(a):
                    acc -= U[e, a] * Kk[row, e]
                Kk[row, a] = acc / U[a, a]
            for a in range(kk - 1, -1, -1):
                acc = Kk[row, a]
                for e in range(a + 1, kk):
                    acc -= U[a, e] * Kk[row, e]
                Kk[row, a] = acc / U[a, a]
            for a in range(kk):
                Kt[a, row] = Kk[row, a]
        for a in range(n):                                    # row a of the three updates
            if a < m:
                r0, r1, r2 = W0[a], W1[a], W2[a]
            else:
                r0, r1, r2 = S0[s + a - m], S1x[s + a - m], S2[s + a - m]
            for q in range(m):
                N0[a, q] = Nt[0, q, a]
                N1[a, q] = Nt[1, q, a]
                N2[a, q] = Nt[2, q, a]
            for q in range(r):
                N0[a, m + q] = r0[s + q] + E0[a, m + q]
                N1[a, m + q] = r1[s + q] + E1[a, m + q]
                N2[a, m + q] = r2[s + q] + E2[a, m + q]
            for e in range(kk):                               # - K G', - Z, + K G' + Z + Z'
                ka, wa = Kk[a, e], r1[hs[e]]
                for q in range(n):
                    kg = ka * Gt[e, q]
                    z = wa * Kt[e, q]
                    N0[a, q] -= kg
                    N1[a, q] -= z
                    N2[a, q] += kg + z + ka * W1t[e, q]
        if br1 > br0:                                         # + (L SiX L') sum_i B C_i C_i' B'
            lsl = 0.0
            for q in range(n):
                lsl += LS2[q] * Lk[q]
            for a in range(br1 - br0):
                for c in range(br1 - br0):
                    N0[br0 + a, br0 + c] += lsl * bblock[a, c]
        S0, N0 = N0, S0
        S1x, N1 = N1, S1x
        S2, N2 = N2, S2
    return True


@njit(cache=True, fastmath=_FASTMATH)
def _times_a(X, T, j0, j1, s, Yj, Y):
    """Y = X A for a symmetric X and A = [T; rows copying states s..]: Y's columns j0:j1 are
    rows of T' X (formed as rows, Yj, then placed), the others copies of X's columns m.."""
    n, m = X.shape[0], T.shape[0]
    for q in range(j0, j1):
        yq = Yj[q - j0]
        yq[:] = 0.0
        for i in range(m):
            t = T[i, q]
            if t != 0.0:
                xi = X[i]
                for a in range(n):
                    yq[a] += t * xi[a]
    for a in range(n):
        xa, ya = X[a], Y[a]
        ya[:] = 0.0
        for q in range(j0, j1):
            ya[q] = Yj[q - j0, a]
        for i in range(n - m):
            ya[s + i] += xa[m + i]


@njit(cache=True, fastmath=_FASTMATH)
def backward_one(T, j0, j1, s, b, hs, K, cc, D0D0, E0C0, C0C0, Q, R1, X1, S1, L):
    """Control gains L (N-1, n), written in place, for filter gains K (N-1, n, k); returns the
    expected cost of the pair. cc: the one entry of sum_i C_i' (x) C_i' (0 when C = 0);
    E0C0 = E0E0' + C0C0'; Q (N, n, n); R1 (N-1,) the effort cost; other arguments as in
    ``forward_one``."""
    n, m, kk = Q.shape[1], T.shape[0], hs.shape[0]
    r = n - m
    Yj = np.empty((j1 - j0, n))
    row_of = np.full(n, -1)                                   # H' picks: state -> channel
    for c in range(kk):
        row_of[hs[c]] = c
    Sx, Se = Q[Q.shape[0] - 1].copy(), np.zeros((n, n))
    nSx, nSe, Y, V = np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    SeK, Kt, KV = np.empty((n, kk)), np.empty((kk, n)), np.empty((kk, n))
    SxB, At = np.empty(n), np.empty(n)
    cost = 0.0
    for k in range(L.shape[0] - 1, -1, -1):
        Kk, Lk = K[k], L[k]
        for c in range(kk):
            for q in range(n):
                Kt[c, q] = Kk[q, c]
        acc = 0.0                         # trace(Sx C0C0') + trace(Se (K D0D0' K' + E0E0' + C0C0'))
        for a in range(n):
            sa = Se[a]
            for c in range(kk):
                t = 0.0
                for q in range(n):
                    t += sa[q] * Kt[c, q]
                SeK[a, c] = t
            for q in range(n):
                acc += Sx[a, q] * C0C0[a, q] + sa[q] * E0C0[a, q]
        for a in range(kk):
            for c in range(kk):
                t = 0.0
                for q in range(n):
                    t += Kt[a, q] * SeK[q, c]
                acc += t * D0D0[a, c]
        cost += acc
        for a in range(n):                                    # Sx b
            t = 0.0
            for i in range(m):
                t += Sx[a, i] * b[i]
            SxB[a] = t
        bsxb = 0.0
        for i in range(m):
            bsxb += b[i] * SxB[i]
        Mk = R1[k] + bsxb
        if cc != 0.0:                                         # + c^2 b' (Sx + Se) b
            bseb = 0.0
            for i in range(m):
                for e in range(m):
                    bseb += b[i] * Se[i, e] * b[e]
            Mk += cc * (bsxb + bseb)
        At[:] = 0.0                                           # A' Sx b
        for q in range(j0, j1):
            t = 0.0
            for i in range(m):
                t += T[i, q] * SxB[i]
            At[q] = t
        for i in range(r):
            At[s + i] += SxB[m + i]
        for q in range(n):
            Lk[q] = At[q] / Mk                                # (R + ...)^-1 b' Sx A
        # Sx' = A' (Sx A) - A'Sx b L + Q[k];  Se' = A' V - H' K' V + A'Sx b L,  V = Se A - Se K H
        _times_a(Sx, T, j0, j1, s, Yj, Y)                   # Sx, Se are symmetric
        _times_a(Se, T, j0, j1, s, Yj, V)
        for a in range(n):
            for c in range(kk):
                V[a, hs[c]] -= SeK[a, c]
        KV[:] = 0.0
        for a in range(n):
            va = V[a]
            for c in range(kk):
                ka = Kk[a, c]
                for q in range(n):
                    KV[c, q] += ka * va[q]
        for a in range(n):
            ox, oe, ata, qa = nSx[a], nSe[a], At[a], Q[k, a]
            for q in range(n):
                p = ata * Lk[q]
                ox[q] = qa[q] - p
                oe[q] = p
            if j0 <= a < j1:
                for i in range(m):
                    t = T[i, a]
                    if t != 0.0:
                        yi, vi = Y[i], V[i]
                        for q in range(n):
                            ox[q] += t * yi[q]
                            oe[q] += t * vi[q]
            if s <= a < s + r:
                yi, vi = Y[m + a - s], V[m + a - s]
                for q in range(n):
                    ox[q] += yi[q]
                    oe[q] += vi[q]
            c = row_of[a]
            if c >= 0:
                for q in range(n):
                    oe[q] -= KV[c, q]
        Sx, nSx = nSx, Sx
        Se, nSe = nSe, Se
    tot = 0.0                                                 # + X1' Sx X1 + trace((Se + Sx) S1)
    for a in range(n):
        for q in range(n):
            tot += X1[a] * Sx[a, q] * X1[q] + (Se[a, q] + Sx[a, q]) * S1[q, a]
    return cost + tot



class CompiledPasses:
    """One kalman_lqg iteration of a prepared problem (``kalman_lqg.compiled_passes``) on
    the kernels above."""

    def __init__(self, pr: dict):
        hs = pr["hs"]
        self.hs = np.arange(hs.start, hs.stop) if isinstance(hs, slice) else np.asarray(hs, dtype=np.int64)
        m = pr["m"]
        self.T, self.j, self.s, self.b = pr["T"], pr["j"], pr["s"], pr["B"][:m, 0].copy()
        rows, self.bblock = pr["bb"] if pr["bb"] is not None else (slice(0, 0), np.zeros((0, 0)))
        self.rows = (rows.start, rows.stop)
        self.cc = 0.0 if pr["CC"] is None else float(pr["CC"][0, 0])
        self.pr = pr
        self.E0C0 = pr["E0E0"] + pr["C0C0"]
        self.R1 = np.ascontiguousarray(pr["R"][:, 0, 0])

    def iteration(self, L: np.ndarray, K: np.ndarray) -> float | None:
        """Forward pass (K from L), then backward pass (L from K), both in place on L
        (N-1, 1, n) and K (N-1, n, k); the expected cost, or None (L unchanged) when the
        forward pass met an innovation covariance that is not positive definite."""
        pr, L1 = self.pr, L[:, 0]
        t = (self.T, self.j.start, self.j.stop, self.s, self.b, self.hs)
        if not forward_one(*t, L1, pr["D0D0"], pr["noise3"], pr["X1"], pr["S1"], self.rows[0],
                           self.rows[1], self.bblock, K):
            return None
        return backward_one(*t, K, self.cc, pr["D0D0"], self.E0C0, pr["C0C0"], pr["Q"], self.R1,
                            pr["X1"], pr["S1"], L1)
