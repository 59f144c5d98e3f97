"""Fast discrete-time simulation and the least-squares fit of B, D, x0 (private).

Both rely on the modal form ``A = V Λ V⁻¹``: every mode is a first-order recursion, compiled
(``scipy.signal.lfilter`` in the simulator; :func:`ipmc.identify._kernels.modal_filter`, every
input through every mode in one call, in the regressor), so a simulation costs O(N·n) with no
Python loop over samples; of a complex-conjugate pair only one mode is filtered (the other is
its conjugate).
When ``V`` is badly conditioned (near-defective ``A``) a plain state recursion is used instead.
A short record at low order (one block, ``N·m·n³ ≤`` :data:`DIRECT_REGRESSOR_WORK`) gets its
regressor from the state recursion itself, compiled
(:func:`ipmc.identify._kernels.regressor_direct`): there the eigendecomposition and the NumPy
calls of the modal form cost more than the arithmetic.
The simulator itself lives in :mod:`ipmc._lti` (level 0, shared with the actuator models);
:func:`dsim` is re-exported here.

The free response ``C Aᵏ x₀`` of a stable mode falls below ``1e-18`` of its start after
``log(1e-18)/log|λ|`` samples; it is computed over that decay length only and is exactly zero
afterwards (no subnormal floats, and the x₀ part of the regressor costs O(decay · n), not O(N · n)).
"""

from __future__ import annotations

import control
import numpy as np
from scipy.linalg import lapack

from ipmc import _lti
from ipmc._lti import dsim, modal
from ipmc.errors import DataError, ParameterError

__all__ = [
    "dsim",
    "fit_bdx0",
    "fit_bdx0_sim",
    "free_response",
    "output_regressors",
    "discrete_matrices",
]

CHUNK = 1 << 13  # samples per block of the least-squares accumulation (peak memory: measured)
# N·m·n³ below which a single-block regressor is built by the state recursion itself
# (ipmc.identify._kernels.regressor_direct) rather than through the modal form
DIRECT_REGRESSOR_WORK = 50_000


def free_response(
    A: np.ndarray, C: np.ndarray, n_samples: int, md: object = False, *, full: bool = True
) -> np.ndarray:
    """``O[q, k, l] = (C Aᵏ)[q, l]`` for k < ``n_samples``; zero past the decay length.

    With ``full=False`` only the first K ≤ ``n_samples`` samples (up to the decay length,
    :func:`ipmc._lti.decay_length`) are returned, shape (p, K, n). ``md``:
    :func:`ipmc._lti.modal` of A if already computed.
    """
    n, p = A.shape[0], C.shape[0]
    if md is False:
        md = modal(A)
    if md is None:
        rows = []
        M = C.copy()
        for _ in range(n_samples):
            rows.append(M)
            M = M @ A
            if not np.any(np.abs(M) > 1e-300):
                break
        part = np.stack(rows, axis=1) if rows else np.zeros((p, 0, n))
    else:
        lam, V, Vi, sel, w = md
        P = _powers(lam[sel], n_samples)  # (K, nsel), K ≤ n_samples
        part = _free_from_powers(P, (C @ V)[:, sel] * w[None, :], Vi[sel])
    if not full:
        return part
    out = np.zeros((p, n_samples, n))
    out[:, : part.shape[1]] = part
    return out


def _free_from_powers(P: np.ndarray, CVw: np.ndarray, Vis: np.ndarray) -> np.ndarray:
    """``O[q, k, l] = Re Σ_r CVw[q, r] P[k, r] Vis[r, l]``: the free response, shape (p, K, n)."""
    return np.real((P[None, :, :] * CVw[:, None, :]) @ Vis)


def _powers(lam: np.ndarray, n_samples: int) -> np.ndarray:
    """:func:`ipmc._lti.powers` (``λ_rᵏ`` below the decay length) by one cumulative product.

    The same recursion ``λᵏ = λ·λᵏ⁻¹`` as the filter there, so the same floats, without a
    filter call per mode.
    """
    lam = np.asarray(lam, complex)
    K = _lti.decay_length(lam, n_samples)
    out = np.empty((K, lam.size), dtype=complex)
    if K:
        out[0] = 1.0
        out[1:] = lam[None, :]
        np.cumprod(out, axis=0, out=out)
    return out


def output_regressors(
    A: np.ndarray, C: np.ndarray, u: np.ndarray, *, feedthrough: bool, with_x0: bool = True
) -> np.ndarray:
    """Regressor Φ with ``vec(y) = Φ [vec(B); vec(D); x0]`` for known ``A``, ``C``.

    Rows are ordered output-major (all samples of output 0, then output 1, …); ``vec`` is
    column-major (Fortran) order, so ``B.reshape(-1, order="F")``. Memory O(N·p·(n m + n));
    :func:`fit_bdx0` solves the same problem block by block without forming Φ.
    """
    u = np.asarray(u, float).reshape(len(u), -1)
    blocks = [b for b, _ in _regressor_blocks(A, C, u, feedthrough, with_x0, max(len(u), 1))]
    full = np.concatenate(blocks, axis=1)  # (p, N, k)
    return full.reshape(-1, full.shape[2])


def _regressor_blocks(A, C, u, feedthrough, with_x0, chunk, md=False):
    """Yield ``(Φ_block (p, L, k), slice)`` over consecutive blocks of ``chunk`` samples."""
    N, m = u.shape
    n, p = A.shape[0], C.shape[0]
    if md is False:
        md = modal(A)
    k_b = n * m
    k_d = p * m if feedthrough else 0
    k = k_b + k_d + (n if with_x0 else 0)
    if md is None:
        full = np.zeros((p, N, k))
        for i in range(m):
            for l in range(n):
                Bl = np.zeros((n, m))
                Bl[l, i] = 1.0
                full[:, :, i * n + l] = dsim(A, Bl, C, np.zeros((p, m)), u).T
        if feedthrough:
            for i in range(m):
                for q in range(p):
                    full[q, :, k_b + i * p + q] = u[:, i]
        if with_x0:
            full[:, :, k_b + k_d :] = free_response(A, C, N)
        for a in range(0, N, chunk):
            yield full[:, a : a + chunk], slice(a, min(a + chunk, N))
        return
    lam, V, Vi, sel, w = md
    ls = lam[sel]
    CVw = (C @ V)[:, sel] * w[None, :]
    # G[:, q·n + l]: column l of output q's B-block is Re(F_i @ G[:, q·n:(q+1)·n]), F_i the
    # modal filter of input i (every input and output in one product below).
    G = (CVw.T[:, :, None] * Vi[sel][:, None, :]).reshape(ls.size, p * n)
    zi = np.zeros((m, ls.size), dtype=complex)
    O = _free_from_powers(_powers(ls, N), CVw, Vi[sel]) if with_x0 else None
    K = O.shape[1] if with_x0 else 0
    from ipmc.identify._kernels import modal_filter  # lazily: numba costs start-up time

    ls = np.ascontiguousarray(ls)
    for a in range(0, N, chunk):
        b = min(a + chunk, N)
        L = b - a
        blk = np.zeros((p, L, k))
        Fall = np.empty((m, L, ls.size), dtype=complex)
        modal_filter(np.ascontiguousarray(u[a:b]), ls, zi, Fall)
        FG = np.real(Fall.reshape(m * L, ls.size) @ G).reshape(m, L, p, n)
        blk[:, :, :k_b] = FG.transpose(2, 1, 0, 3).reshape(p, L, m * n)  # column i·n + l
        if feedthrough:
            for i in range(m):
                for q in range(p):
                    blk[q, :, k_b + i * p + q] = u[a:b, i]
        if with_x0 and a < K:
            blk[:, : min(b, K) - a, k_b + k_d :] = O[:, a : min(b, K)]
        yield blk, slice(a, b)


def fit_bdx0(
    A: np.ndarray,
    C: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    feedthrough: bool,
    with_x0: bool = True,
    chunk: int = CHUNK,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares (B, D, x0) minimising ``‖y − ŷ‖²`` of the simulated output.

    The regressor is built and reduced block by block (an updated QR factor of
    ``[Φ | vec y]``), so memory is O(chunk·p·k + k²) with ``k = n m + p m + n``, independent of N.
    """
    B, D, x0, _ = fit_bdx0_sim(A, C, u, y, feedthrough, with_x0, chunk, simulate=False)
    return B, D, x0


def fit_bdx0_sim(
    A: np.ndarray,
    C: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    feedthrough: bool,
    with_x0: bool = True,
    chunk: int = CHUNK,
    *,
    simulate: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """:func:`fit_bdx0` and (``simulate=True``) the fitted simulated output ŷ (N, p)."""
    u = np.asarray(u, float).reshape(len(u), -1)
    y = np.asarray(y, float).reshape(len(y), -1)
    N, m = u.shape
    n, p = A.shape[0], C.shape[0]
    if N <= chunk and N * m * n**3 <= DIRECT_REGRESSOR_WORK:
        from ipmc.identify._kernels import regressor_direct  # lazily: numba start-up

        md = False  # not needed: dsim below computes it if ever required
        blocks = [
            (
                regressor_direct(
                    np.ascontiguousarray(A),
                    np.ascontiguousarray(C),
                    np.ascontiguousarray(u),
                    feedthrough,
                    with_x0,
                ).reshape(p, N, -1),
                slice(0, N),
            )
        ]
    else:
        md = modal(A)
        blocks = _regressor_blocks(A, C, u, feedthrough, with_x0, chunk, md)
    R = None
    kept = []
    for blk, sl in blocks:
        k = blk.shape[2]
        flat = blk.reshape(-1, k)
        rows = np.concatenate([flat, y[sl].T.reshape(-1, 1)], axis=1)
        if simulate and N <= chunk:
            kept.append(flat)
        M = rows if R is None else np.vstack([R, rows])
        # LAPACK's QR directly (scipy.linalg.qr's checks cost more than the factorisation
        # on a record of 10³ samples); R is its upper triangle.
        qr, _, _, info = lapack.dgeqrf(M, overwrite_a=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"QR of the regressor failed (LAPACK info {info})")
        R = np.triu(qr[: k + 1])
    k = R.shape[1] - 1
    theta = _solve_r(R[:k, :k], R[:k, k])
    B = theta[: n * m].reshape(n, m, order="F")
    j = n * m
    if feedthrough:
        D = theta[j : j + p * m].reshape(p, m, order="F")
        j += p * m
    else:
        D = np.zeros((p, m))
    x0 = theta[j : j + n] if with_x0 else np.zeros(n)
    yhat = None
    if simulate:
        if kept:
            yhat = (kept[0] @ theta).reshape(p, N).T
        else:
            yhat = dsim(A, B, C, D, u, x0, md=md)
    return B, D, x0, yhat


def _solve_r(R: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``R⁻¹ b`` for the triangular factor of the regressor; least squares if R is near-singular.

    A back substitution when the diagonal is well away from zero (``|r_ii| > 1e-10 max|r_jj|``),
    else the minimum-norm least-squares solution (``numpy.linalg.lstsq``), as before. A
    non-finite factor (the regressor of an unstable mode overflowed over a long record) is a
    ``LinAlgError``: LAPACK would print a complaint to the standard output and return NaN.
    """
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(b))):
        raise np.linalg.LinAlgError(
            "the B, D, x0 regressor is not finite (an unstable mode overflowed over the record)"
        )
    d = np.abs(np.diagonal(R))
    if d.size and d.min() > 1e-10 * d.max():
        x, info = lapack.dtrtrs(R, b)
        if info == 0 and np.all(np.isfinite(x)):
            return x
    return np.linalg.lstsq(R, b, rcond=None)[0]


def discrete_matrices(
    sys: object, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(Ad, Bd, C, D) of an LTI object at sample time ``dt`` [s] (ZOH for continuous systems)."""
    if isinstance(sys, control.TransferFunction) and sys.ninputs == 1 and sys.noutputs == 1:
        num = np.trim_zeros(np.atleast_1d(np.squeeze(sys.num[0][0])), "f")
        den = np.trim_zeros(np.atleast_1d(np.squeeze(sys.den[0][0])), "f")
        if num.size == 0:
            num = np.zeros(1)
        A, B, C, D = _lti.realize(num / den[0], den / den[0])
        sysdt = sys.dt
    elif isinstance(sys, (control.StateSpace, control.TransferFunction)):
        ss = control.ss(sys)
        A, B, C, D = (np.asarray(M, float) for M in (ss.A, ss.B, ss.C, ss.D))
        sysdt = ss.dt
    else:
        raise ParameterError(
            f"linear must be a control.StateSpace or control.TransferFunction, got {sys!r}"
        )
    if sysdt is None or sysdt == 0:
        if A.size:
            Ad, Bd = _lti.zoh(A, B, dt)
        else:
            Ad, Bd = A, B
        return Ad, Bd, C, D
    if sysdt is True or abs(float(sysdt) - dt) > 1e-9 * dt:
        raise DataError(
            f"the discrete LTI block has dt = {sysdt} s but the data are sampled at dt = {dt:g} s"
        )
    return A, B, C, D
