"""Compiled inner loop of the B/D/x0 least-squares regressor (private; numba, ``cache=True``).

:func:`modal_filter` runs every input through every mode of ``A = V Λ V⁻¹`` at once: the
first-order recursions ``z_{k+1} = λ z_k + u_k`` that :func:`scipy.signal.lfilter` ran one call
per (input, mode), the same arithmetic without a Python-level call per pair (on a record of
10³ samples the calls cost more than the arithmetic). ``NUMBA_DISABLE_JIT=1`` runs the same
code in plain Python.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ipmc._numba_gc import pause_gc_while_compiling

__all__ = ["gather_lower", "gram_blocks_direct", "modal_filter", "regressor_direct"]

pause_gc_while_compiling()  # see ipmc._numba_gc: a tenth of a cold compile was GC
# no C-callable wrappers below: nothing takes a kernel's address (about 3 % of a cold compile)


@njit(cache=True, no_cfunc_wrapper=True)
def modal_filter(u: np.ndarray, lam: np.ndarray, zi: np.ndarray, out: np.ndarray) -> None:
    """``out[i, k, r] = z_k`` with ``z_{k+1} = λ_r z_k + u[k, i]`` and ``z_0 = zi[i, r]``.

    Parameters
    ----------
    u : ndarray, shape (L, m), float64, C-contiguous
        Inputs, one column per input.
    lam : ndarray, shape (R,), complex128
        Modes λ_r.
    zi : ndarray, shape (m, R), complex128
        Initial filter states; overwritten with the final ones (``z_L``), so consecutive
        blocks of a record continue the recursion.
    out : ndarray, shape (m, L, R), complex128
        Written in place.

    Examples
    --------
    >>> out = np.empty((1, 3, 1), complex)
    >>> zi = np.zeros((1, 1), complex)
    >>> modal_filter(np.ones((3, 1)), np.array([0.5 + 0j]), zi, out)
    >>> out[0, :, 0].real.tolist(), complex(zi[0, 0])
    ([0.0, 1.0, 1.5], (1.75+0j))
    """
    L, m = u.shape
    R = lam.shape[0]
    for i in range(m):
        for r in range(R):
            z = zi[i, r]
            lr = lam[r]
            for k in range(L):
                out[i, k, r] = z
                z = lr * z + u[k, i]
            zi[i, r] = z


@njit(cache=True, fastmath=True, no_cfunc_wrapper=True)
def _lagged_products(x: np.ndarray, M: int, L: int, K0: np.ndarray) -> None:
    """``K0[i, j, δ] = Σ_{t<M} x[i, t] x[j, t+δ]`` for δ < L (x channel-major, contiguous).

    ``fastmath`` lets LLVM vectorise the sums over t (it reorders the additions, a rounding
    difference, never a different quantity); the inputs are finite (checked by the caller).
    """
    d = x.shape[0]
    for i in range(d):
        xi = x[i]
        for j in range(d):
            xj = x[j]
            for dl in range(L):
                acc = 0.0
                for t in range(M):
                    acc += xi[t] * xj[t + dl]
                K0[i, j, dl] = acc


@njit(cache=True, no_cfunc_wrapper=True)
def gram_blocks_direct(w: np.ndarray, L: int) -> np.ndarray:
    """``K[a, i, j, δ] = Σ_{t<M} w[t+a, i] w[t+a+δ, j]`` for a + δ < L (M = N − L + 1).

    The block-Hankel Gram matrix's upper block triangle by direct sums (the first block row,
    over the channel-major copy of ``w`` so that the sums run over contiguous memory) and the
    recursion ``K[a] = K[a−1] + w[M+a−1] w[M+a−1+δ]ᵀ − w[a−1] w[a−1+δ]ᵀ`` down each block
    diagonal: for short records, where it costs less than the FFT correlations of
    :func:`ipmc.identify.subspace._gram_blocks` (which it matches to rounding).

    Examples
    --------
    >>> w = np.arange(12.0).reshape(6, 2)
    >>> K = gram_blocks_direct(w, 2)  # M = 5
    >>> float(K[0, 0, 1, 1]), float(sum(w[t, 0] * w[t + 1, 1] for t in range(5)))
    (180.0, 180.0)
    """
    N, d = w.shape
    M = N - L + 1
    K = np.zeros((L, d, d, L))
    _lagged_products(np.ascontiguousarray(w.T), M, L, K[0])
    for a in range(1, L):
        for i in range(d):
            for j in range(d):
                for dl in range(L - a):
                    K[a, i, j, dl] = (
                        K[a - 1, i, j, dl]
                        + w[M + a - 1, i] * w[M + a - 1 + dl, j]
                        - w[a - 1, i] * w[a - 1 + dl, j]
                    )
    return K


@njit(cache=True, no_cfunc_wrapper=True)
def gather_lower(K: np.ndarray, lag: np.ndarray, chan: np.ndarray) -> np.ndarray:
    """Lower triangle of the Gram matrix of rows ``(lag[r], chan[r])`` from ``K``; upper zero.

    ``G[r, c]`` for c ≤ r is ``K[a_r, i_r, i_c, a_c − a_r]`` if ``a_r ≤ a_c``, else
    ``K[a_c, i_c, i_r, a_r − a_c]`` (the block upper triangle of :func:`gram_blocks_direct`):
    the same entries as :func:`ipmc.identify.subspace._gather`, for LAPACK's lower Cholesky
    (which reads nothing else).

    Examples
    --------
    >>> K = np.arange(16.0).reshape(2, 1, 1, 8)[:, :, :, :2].copy()  # 2 lags, 1 channel
    >>> gather_lower(K, np.array([0, 1]), np.array([0, 0])).tolist()
    [[0.0, 0.0], [1.0, 8.0]]
    """
    n = lag.shape[0]
    G = np.zeros((n, n))
    for r in range(n):
        a1 = lag[r]
        c1 = chan[r]
        for c in range(r + 1):
            a2 = lag[c]
            c2 = chan[c]
            if a1 <= a2:
                G[r, c] = K[a1, c1, c2, a2 - a1]
            else:
                G[r, c] = K[a2, c2, c1, a1 - a2]
    return G


@njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _emit_and_step(A, C, x, xn, Phi, N, t, c):
    """``Phi[q·N + t, c] = (C x)_q`` for every output q, then ``x ← A x`` (``xn`` scratch)."""
    n = x.shape[0]
    for q in range(C.shape[0]):
        acc = 0.0
        for r in range(n):
            acc += C[q, r] * x[r]
        Phi[q * N + t, c] = acc
    for r in range(n):
        acc = 0.0
        for j in range(n):
            acc += A[r, j] * x[j]
        xn[r] = acc
    for r in range(n):
        x[r] = xn[r]


@njit(cache=True, no_cfunc_wrapper=True)
def regressor_direct(
    A: np.ndarray, C: np.ndarray, u: np.ndarray, feedthrough: bool, with_x0: bool
) -> np.ndarray:
    """The B/D/x0 regressor Φ (p·N, k) of :func:`ipmc.identify._sim.output_regressors` by the
    state recursion itself: for short records and low orders, where the O(N·n³·m) recursion
    costs less than the modal decomposition's NumPy calls.

    Column ``i·n + l`` is the output of ``x_{t+1} = A x_t + e_l u[t, i]`` from ``x_0 = 0``;
    then (``feedthrough``) ``i·p + q``: ``u[t, i]`` in output q's rows; then (``with_x0``) the
    free response ``C Aᵗ`` (zero once ``Aᵗ`` has fallen below 1e-300, no subnormal floats).
    Rows are output-major (row ``q·N + t``).

    Examples
    --------
    >>> Phi = regressor_direct(np.array([[0.5]]), np.array([[2.0]]), np.ones((3, 1)), False, True)
    >>> Phi.tolist()  # y = 2 x, x_{t+1} = 0.5 x_t + u_t; free response 2·0.5ᵗ
    [[0.0, 2.0], [2.0, 1.0], [3.0, 0.5]]
    """
    N, m = u.shape
    n = A.shape[0]
    p = C.shape[0]
    kb = n * m
    kd = p * m if feedthrough else 0
    k = kb + kd + (n if with_x0 else 0)
    Phi = np.zeros((p * N, k))
    x = np.empty(n)
    xn = np.empty(n)
    for i in range(m):
        for col in range(n):  # the simulation driven through state ``col``
            for r in range(n):
                x[r] = 0.0
            for t in range(N):
                _emit_and_step(A, C, x, xn, Phi, N, t, i * n + col)
                x[col] += u[t, i]
    if feedthrough:
        for i in range(m):
            for q in range(p):
                for t in range(N):
                    Phi[q * N + t, kb + i * p + q] = u[t, i]
    if with_x0:
        o = kb + kd
        for col in range(n):  # C Aᵗ e_col
            for r in range(n):
                x[r] = 1.0 if r == col else 0.0
            for t in range(N):
                big = 0.0
                for r in range(n):
                    big = max(big, abs(x[r]))
                if big < 1e-300:
                    break
                _emit_and_step(A, C, x, xn, Phi, N, t, o + col)
    return Phi
