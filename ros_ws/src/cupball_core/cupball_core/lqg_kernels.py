"""Compiled passes of kalman_lqg for one control, a selection H and a delay-line A (numba).

The case of every cupball problem: B has one column, H picks observed states (its rows are
unit rows e_j', ``kalman_lqg._selection``), there is no state-dependent observation noise
(D = 0), and A's lower rows copy states one step on (``kalman_lqg._shift_rows``): A = [T; shift]
with T the top m rows, not zero only in columns j0:j1, rows m.. copying states s.. and
B[m:] = 0. The recursions are ``kalman_lqg``'s numpy passes written as loops over that
structure: products with A touch only T's non-zero columns, the shift rows are index offsets,
products with H are column picks, no n x n x n product is formed, and the noise and cost
terms (sparse: Q is zero before the hold and off four states) are added as lists of their
non-zeros (``nonzeros``). Inner loops run along rows (contiguous, so they vectorise);
products that would run along a column are formed transposed, as rows: in the forward pass
the columns :m of W A' (``Nt``) and the filter gains (both triangular solves on all rows at
once), in the backward pass A' X A by its non-zero blocks (``_add_congruence``). Where a
symmetric matrix's column is needed its row is read — SiE and SiX in the forward pass, Sx
and Se in the backward one. Their recursions are symmetric, but rounding breaks that by
~1e-16 and in the backward pass the asymmetry can grow until the iteration diverges (seen at
high hold weights), so Sx and Se are re-symmetrised every step (``_symmetrise``); then the
passes equal the numpy passes to 1e-12.
Tested against the numpy passes and a line-by-line transcription of kalman_lqg.m.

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
def forward_one(T, j0, j1, s, b, hs, L, D0D0, noise_at, noise, X1, S1, br0, br1, bblock, K):
    """Filter gains K (N-1, n, k), written in place, for control gains L (N-1, n).

    T (m, n), b (m,) = B[:m, 0], hs (k,) the observed columns, D0D0 (k, k), noise_at and
    noise the ``nonzeros`` of [E0E0' + C0C0', -E0E0', E0E0'] (the noise terms of SiE, SiXE and
    SiX), X1 (n,), S1 (n, n); bblock the signal-dependent block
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
        for a in range(m):                                    # G' = (A SiE H')', ((A-BL) SiXE H')', (A-BL) SiX L'
            r0, r1, r2 = W0[a], W1[a], W2[a]                  # top rows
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
        for e in range(kk):                                   # rows m..: the rows s.. of SiE,
            g, w, se, h = Gt[e], W1t[e], S0[hs[e]], hs[e]     # SiXE, SiX; of the symmetric SiE
            for i in range(r):                                # and SiX their columns are rows
                g[m + i] = se[s + i]
                w[m + i] = S1x[s + i, h]
        for jj in range(nj):
            w0, w1, w2, c0, c2, col = Wj[0, jj], Wj[1, jj], Wj[2, jj], S0[j0 + jj], S2[j0 + jj], j0 + jj
            for i in range(r):
                w0[m + i] = c0[s + i]
                w1[m + i] = S1x[s + i, col]
                w2[m + i] = c2[s + i]
        for i in range(r):
            W2L[m + i] = LS2[s + i]                           # SiX L' = (L SiX)'
        for q in range(m):                                    # columns :m: (.) A', (.)(A-BL)', as rows
            for c in range(3):
                Nt[c, q, :] = 0.0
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
        for a in range(kk):                                   # K' = M^-1 G' (two triangular
            ka = Kt[a]                                        # solves, all rows at once)
            ka[:] = Gt[a]
            for e in range(a):
                u, ke = U[e, a], Kt[e]
                for q in range(n):
                    ka[q] -= u * ke[q]
            d = U[a, a]
            for q in range(n):
                ka[q] /= d
        for a in range(kk - 1, -1, -1):
            ka = Kt[a]
            for e in range(a + 1, kk):
                u, ke = U[a, e], Kt[e]
                for q in range(n):
                    ka[q] -= u * ke[q]
            d = U[a, a]
            for q in range(n):
                ka[q] /= d
        for row in range(n):
            for a in range(kk):
                Kk[row, a] = Kt[a, row]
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
                N0[a, m + q] = r0[s + q]
                N1[a, m + q] = r1[s + q]
                N2[a, m + q] = r2[s + q]
            for e in range(kk):                               # - K G', - Z, + K G' + Z + Z'
                ka, wa = Kk[a, e], r1[hs[e]]
                for q in range(n):
                    kg = ka * Gt[e, q]
                    z = wa * Kt[e, q]
                    N0[a, q] -= kg
                    N1[a, q] -= z
                    N2[a, q] += kg + z + ka * W1t[e, q]
        for i in range(noise.shape[0]):                       # + the noise terms
            c, a, q = noise_at[i]
            Nn = N0 if c == 0 else N1 if c == 1 else N2
            Nn[a, q] += noise[i]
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
def _symmetrise(X):
    """X = (X + X') / 2 in place."""
    n = X.shape[0]
    for a in range(n):
        xa = X[a]
        for q in range(a):
            v = 0.5 * (xa[q] + X[q, a])
            xa[q] = v
            X[q, a] = v


@njit(cache=True, fastmath=_FASTMATH)
def _add_congruence(X, T, j0, j1, s, Yj, Yt, out):
    """out += A' X A for a symmetric X and A = [T; rows copying states s..], by rows: only
    rows j0:j1 (T's columns) and s.. (the copied states) of A' X A are not zero. Yj: rows
    of T' X (columns j0:j1 of X A, by symmetry); Yt: the top rows of X A."""
    n, m = X.shape[0], T.shape[0]
    r = n - m
    for q in range(j0, j1):
        yq = Yj[q - j0]
        yq[:] = 0.0
        for i in range(m):
            t = T[i, q]
            if t != 0.0:
                xi = X[i]
                for a in range(n):
                    yq[a] += t * xi[a]
    for i in range(m):
        yi, xi = Yt[i], X[i]
        yi[:] = 0.0
        for q in range(j0, j1):
            yi[q] = Yj[q - j0, i]
        for e in range(r):
            yi[s + e] += xi[m + e]
    for a in range(j0, j1):                                   # rows j0:j1: T' (X A)[:m]
        oa = out[a]
        for i in range(m):
            t = T[i, a]
            if t != 0.0:
                yi = Yt[i]
                for q in range(n):
                    oa[q] += t * yi[q]
    for e in range(r):                                        # rows s..: (X A)[m..]
        oa, xe = out[s + e], X[m + e]
        for q in range(j0, j1):
            oa[q] += Yj[q - j0, m + e]
        for f in range(r):
            oa[s + f] += xe[m + f]


@njit(cache=True, fastmath=_FASTMATH)
def backward_one(T, j0, j1, s, b, hs, K, cc, D0D0, trace_at, trace, Q_at, Q, Q_from, R1, X1, S1, L):
    """Control gains L (N-1, n), written in place, for filter gains K (N-1, n, k); returns the
    expected cost of the pair. cc: the one entry of sum_i C_i' (x) C_i' (0 when C = 0);
    trace_at, trace: the ``nonzeros`` of [C0C0', E0E0' + C0C0'] (the cost's trace terms with
    Sx and Se); Q_at, Q: the ``nonzeros`` of Q (N, n, n), those of Q[k] at Q_from[k]:Q_from[k+1];
    R1 (N-1,) the effort cost; other arguments as in ``forward_one``."""
    n, m, kk = S1.shape[0], T.shape[0], hs.shape[0]
    r = n - m
    Yj = np.empty((j1 - j0, n))
    Sx, Se = np.zeros((n, n)), np.zeros((n, n))
    for i in range(Q_from[L.shape[0]], Q.shape[0]):          # Sx = Q[N-1]
        Sx[Q_at[i, 1], Q_at[i, 2]] = Q[i]
    nSx, nSe, Yt = np.empty((n, n)), np.empty((n, n)), np.empty((m, n))
    KSe, Kt, KV = np.empty((kk, n)), np.empty((kk, n)), np.empty((kk, n))
    KSeK = np.empty((kk, kk))
    SxB, At = np.empty(n), np.empty(n)
    cost = 0.0
    for k in range(L.shape[0] - 1, -1, -1):
        Kk, Lk = K[k], L[k]
        for c in range(kk):
            for q in range(n):
                Kt[c, q] = Kk[q, c]
        KSe[:] = 0.0                                          # K' Se (Se symmetric), as rows
        for a in range(n):
            sa = Se[a]
            for c in range(kk):
                kc, ksc = Kt[c, a], KSe[c]
                for q in range(n):
                    ksc[q] += kc * sa[q]
        acc = 0.0                         # trace(Sx C0C0') + trace(Se (K D0D0' K' + E0E0' + C0C0'))
        for i in range(trace.shape[0]):
            c, a, q = trace_at[i]
            acc += (Sx[a, q] if c == 0 else Se[a, q]) * trace[i]
        for a in range(kk):
            for c in range(kk):
                t = 0.0
                for q in range(n):
                    t += Kt[a, q] * KSe[c, q]
                KSeK[a, c] = t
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
        # Sx' = A' Sx A - A'Sx b L + Q[k];  Se' = A' V - H' K' V + A'Sx b L,  V = Se A - Se K H
        for c in range(kk):                                   # K'V = K'Se A - K'Se K H
            kv, ks = KV[c], KSe[c]
            kv[:] = 0.0
            for q in range(j0, j1):
                t = 0.0
                for i in range(m):
                    t += ks[i] * T[i, q]
                kv[q] = t
            for i in range(r):
                kv[s + i] += ks[m + i]
            for e in range(kk):
                kv[hs[e]] -= KSeK[c, e]
        for a in range(n):                                    # -+ A'Sx b L
            ox, oe, ata = nSx[a], nSe[a], At[a]
            for q in range(n):
                p = ata * Lk[q]
                ox[q] = -p
                oe[q] = p
        _add_congruence(Sx, T, j0, j1, s, Yj, Yt, nSx)        # Sx, Se are symmetric
        _add_congruence(Se, T, j0, j1, s, Yj, Yt, nSe)
        for a in range(j0, j1):                               # - (A' Se K) H
            oe = nSe[a]
            for i in range(m):
                t = T[i, a]
                if t != 0.0:
                    for c in range(kk):
                        oe[hs[c]] -= t * KSe[c, i]
        for e in range(r):
            oe = nSe[s + e]
            for c in range(kk):
                oe[hs[c]] -= KSe[c, m + e]
        for c in range(kk):                                   # - H' K' V
            oe, kv = nSe[hs[c]], KV[c]
            for q in range(n):
                oe[q] -= kv[q]
        for i in range(Q_from[k], Q_from[k + 1]):            # + Q[k]
            nSx[Q_at[i, 1], Q_at[i, 2]] += Q[i]
        _symmetrise(nSx)
        _symmetrise(nSe)
        Sx, nSx = nSx, Sx
        Se, nSe = nSe, Se
    tot = 0.0                                                 # + X1' Sx X1 + trace((Se + Sx) S1)
    for a in range(n):
        for q in range(n):
            tot += X1[a] * Sx[a, q] * X1[q] + (Se[a, q] + Sx[a, q]) * S1[q, a]
    return cost + tot



@njit(cache=True, fastmath=_FASTMATH)
def expected_one(T, j0, j1, s, b, L, X1, Xa):
    """The mean state under u = -L x without noise, Xa (N, n) written in place from X1:
    Xa[k+1] = A Xa[k] - B (L[k] Xa[k]), A = [T; rows copying states s..], B = [b; 0]."""
    n, m = X1.shape[0], T.shape[0]
    Xa[0] = X1
    for k in range(L.shape[0]):
        x, y, lk = Xa[k], Xa[k + 1], L[k]
        u = 0.0
        for q in range(n):
            u += lk[q] * x[q]
        for i in range(m):
            t = 0.0
            for q in range(j0, j1):
                t += T[i, q] * x[q]
            y[i] = t - b[i] * u
        for i in range(n - m):
            y[m + i] = x[s + i]


def nonzeros(stack: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The non-zero entries of a (layers, n, n) stack in C order: their indices (nnz, 3)
    [layer, row, column] and values (nnz,), how the kernels take noise and cost terms."""
    layers = np.flatnonzero(stack.reshape(len(stack), -1).any(axis=1))   # Q: the hold's only
    part = stack[layers]
    i = np.flatnonzero(part)
    layer, row, col = np.unravel_index(i, part.shape)
    return np.stack([layers[layer], row, col], axis=1), part.ravel()[i]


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
        self.R1 = np.ascontiguousarray(pr["R"][:, 0, 0])
        self.noise = nonzeros(pr["noise3"])
        self.trace = nonzeros(np.stack([pr["C0C0"], pr["E0E0"] + pr["C0C0"]]))
        self.Q = nonzeros(pr["Q"])
        self.Q_from = np.searchsorted(self.Q[0][:, 0], np.arange(pr["Q"].shape[0] + 1))

    def expected_trajectory(self, L: np.ndarray) -> np.ndarray:
        """Xa (N, n): the mean state under u = -L x (no noise), for L (N-1, 1, n)."""
        Xa = np.empty((L.shape[0] + 1, self.T.shape[1]))
        expected_one(self.T, self.j.start, self.j.stop, self.s, self.b, L[:, 0], self.pr["X1"], Xa)
        return Xa

    def iteration(self, L: np.ndarray, K: np.ndarray) -> float | None:
        """Forward pass (K from L), then backward pass (L from K), both in place on L
        (N-1, 1, n) and K (N-1, n, k); the expected cost, or None (L unchanged) when the
        forward pass met an innovation covariance that is not positive definite."""
        pr, L1 = self.pr, L[:, 0]
        t = (self.T, self.j.start, self.j.stop, self.s, self.b, self.hs)
        if not forward_one(*t, L1, pr["D0D0"], *self.noise, pr["X1"], pr["S1"], self.rows[0],
                           self.rows[1], self.bblock, K):
            return None
        return backward_one(*t, K, self.cc, pr["D0D0"], *self.trace, *self.Q, self.Q_from,
                            self.R1, pr["X1"], pr["S1"], L1)
