"""Subspace identification: N4SID / MOESP / CVA from input-output data (chapter §8.3.1).

The chapter identifies P(s) and P2(s) with MATLAB's ``n4sid``; :func:`n4sid` is our
implementation (design.md §4 explains why no peer package is used).

Algorithm
---------
With ``s`` block rows ("horizon") for the past and for the future, the block-Hankel data
matrix ``H = [U_f; U_p; Y_p; Y_f]`` (``2 s (m+p)`` rows, ``N − 2s + 1`` columns) is never
formed. Its Gram matrix ``H Hᵀ`` is block-Hankel-structured: the first block row is a set of
cross-correlations (one FFT per channel pair) and every other block follows from

.. math:: R_{a+1,b+1} = R_{a,b} - w_a w_b^T + w_{a+M} w_{b+M}^T,

so it costs O(N log N + s²(m+p)²) time and O(N + s²(m+p)²) memory. Its Cholesky factor
``L`` is the ``L`` of the LQ factorisation ``H = L Q`` (up to column signs), from which

* **MOESP** (PO-MOESP, Verhaegen 1994): the SVD of ``L[Y_f, past]``;
* **CVA**: the SVD of ``(Y_f Π⊥ Y_fᵀ)^{-1/2} L[Y_f, past]``;
* **N4SID** (van Overschee & De Moor 1994): the SVD of the oblique projection
  ``L[Y_f, past] L[past, past]⁻¹ [L[past, U_f], L[past, past]]``;

give the extended observability matrix ``Γ_s = U₁ S₁^{1/2}``; ``C`` is its first block row and
``A`` the least-squares solution of the shift equation. ``B``, ``D`` and ``x₀`` then follow from
one linear least-squares fit of the *simulated* output to the data, which is what makes the
simulation fit good (design.md §4); it is accumulated block by block (an updated QR factor), so
its memory does not grow with N. The inputs and the outputs are each scaled by one common
factor (their joint RMS) first and the scaling is undone on the model; unlike a per-channel
scaling this leaves the MOESP subspace of several outputs unchanged (the same weighting as
SLICOT IB01).

If the Gram matrix is numerically singular (noise-free data), a diagonal jitter of
1e-13 … 1e-9 of its mean diagonal is added before the Cholesky factorisation.

Order and horizon choices (``order=None``, ``horizon="auto"``) are made on data the fit did not
see: the candidates are fitted on the first two thirds and scored by their simulation error on
the held-out last third, with a grid extension to horizons 384/512 when the best horizon spans
less than 2 rad of the slowest mode (docs/identify.md has the rules and measured accuracy).
Unstable poles are kept unless ``enforce_stability=True`` (as MATLAB's ``n4sid``).
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.fft as sfft
import scipy.linalg as sla
from scipy.linalg import lapack

from ipmc._validate import check_int, check_positive, check_range, deprecated_init_argument
from ipmc.errors import DataError, IdentificationError, ParameterError
from ipmc.identify import _sim
from ipmc.identify.metrics import fit_percent as _fit_percent

__all__ = ["SubspaceResult", "n4sid", "choose_order", "auto_horizons"]

log = logging.getLogger(__name__)

WEIGHTINGS = ("moesp", "cva", "n4sid")
MAX_AUTO_ORDER = 12
MAX_AUTO_HORIZON = 512
EXTEND_SPAN_RAD = 2.0  # a horizon should span ≥ 2 rad of the slowest mode's turn
ORDER_SCORE_RTOL = 0.05  # smallest order within 5 % of the best held-out score
ORDER_SCORE_ATOL = 1e-12  # normalised MSE below which every candidate counts as exact
HORIZON_SCORE_RTOL = 0.01  # of horizons within 1 % of the best score, the longest
HOLDOUT = 1.0 / 3.0
DIRECT_GRAM_WORK = 50_000_000  # L·d²·M multiply-adds below which the Gram is summed directly
DETRENDS = ("none", "mean", "linear")


@dataclass(frozen=True, slots=True, kw_only=True)
class SubspaceResult:
    """Result of :func:`n4sid`.

    Attributes
    ----------
    model : control.StateSpace
        Discrete-time model (``model.dt`` is the sample time [s]); inputs and outputs in the
        units of the data. Built from ``matrices`` on first access (a python-control object
        costs more than the identification of a short record).
    matrices : tuple of ndarray
        ``(A, B, C, D)`` of ``model``.
    dt : float
        Sample time [s].
    x0 : ndarray, shape (n,)
        Estimated initial state of ``model`` at the first sample.
    singular_values : ndarray
        Singular values of the weighted projection (for the order choice).
    order : int
        Model order n.
    horizon : int
        Block rows s used (past and future).
    weighting : str
        ``"moesp"``, ``"cva"`` or ``"n4sid"``.
    fit_percent : float or ndarray
        NRMSE fit (MATLAB ``compare``) of the simulated output on the estimation data [%].
    order_reason, horizon_reason : str
        How the order and horizon were chosen.
    candidates : tuple of (int, int, float)
        For the automatic choices: (horizon, order, normalised held-out MSE) of every
        candidate scored.
    detrend : str
        ``"none"``, ``"mean"`` or ``"linear"``: what was removed from the data first.
    u_offset, y_offset : ndarray, shape (m,), (p,)
        The removed levels (the mean, or the fitted line's value at mid-record) in the units
        of the data; :meth:`simulate` adds them back.
    stability_enforced : bool
        Whether unstable poles were reflected into the unit circle.
    reflected_poles : int
        How many were.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(500)
    >>> y = np.r_[0.0, 0.5 * u[:-1]]  # y[k] = 0.5 u[k-1]
    >>> res = n4sid(u, y, dt=0.1, order=1, horizon=5)
    >>> res.dt, res.order, bool(np.allclose(res.simulate(u)[:, 0], y))
    (0.1, 1, True)
    >>> sorted(res.summary())
    ['detrend', 'dt_s', 'fit_percent', 'horizon', 'order', 'reflected_poles', 'spectral_radius', 'u_offset', 'y_offset']
    """

    matrices: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    dt: float
    x0: np.ndarray
    singular_values: np.ndarray
    order: int
    horizon: int
    weighting: str
    fit_percent: float | np.ndarray
    order_reason: str = ""
    horizon_reason: str = ""
    candidates: tuple[tuple[int, int, float], ...] = field(default=())
    detrend: str = "none"
    u_offset: np.ndarray = field(default_factory=lambda: np.zeros(0))
    y_offset: np.ndarray = field(default_factory=lambda: np.zeros(0))
    stability_enforced: bool = False
    reflected_poles: int = 0
    _model: object = field(default=None, init=False, repr=False, compare=False)

    @property
    def model(self) -> control.StateSpace:
        """The discrete-time model (``control.StateSpace``, ``dt`` = the sample time [s])."""
        if self._model is None:
            object.__setattr__(self, "_model", control.ss(*self.matrices, self.dt))
        return self._model

    def _inputs(self, u: object) -> np.ndarray:
        m_in = self.matrices[1].shape[1]
        uu = np.asarray(u, float).reshape(np.shape(u)[0], -1)
        if uu.shape[1] != m_in:
            raise DataError(f"u has {uu.shape[1]} input columns but the model has {m_in}")
        if self.u_offset.size:
            uu = uu - self.u_offset[None, :]
        return uu

    def simulate(self, u: object, x0: object | None = None) -> np.ndarray:
        """Simulated output (N, p) for input samples ``u`` (N,) or (N, m), from ``x0`` (zero).

        The removed offsets (``detrend``) are subtracted from ``u`` and added to the output,
        so ``u`` and the result are in the units and levels of the data.
        """
        y = _sim.dsim(
            *self.matrices, self._inputs(u), None if x0 is None else np.asarray(x0, float)
        )
        return y + self.y_offset[None, :] if self.y_offset.size else y

    def compare(self, u: object, y: object, initial: str = "estimate") -> tuple[object, np.ndarray]:
        """Fit [%] (MATLAB ``compare``) and simulated output of the model on a record.

        Parameters
        ----------
        u, y : array_like
            Input (N, m) and measured output (N, p) of the record (e.g. validation data).
        initial : {"estimate", "zero"}
            Initial state: least-squares estimate from the record (MATLAB's default), or zero.

        Returns
        -------
        fit : float or ndarray
            ``100 (1 − ‖y − ŷ‖/‖y − ȳ‖)`` per output.
        y_sim : ndarray, shape (N, p)

        Examples
        --------
        >>> u = np.random.default_rng(2).standard_normal(400)
        >>> y = np.r_[0.0, 0.5 * u[:-1]]
        >>> res = n4sid(u, y, dt=1.0, order=1, horizon=5)
        >>> round(float(res.compare(u, y)[0]), 6)
        100.0
        """
        if initial not in ("estimate", "zero"):
            raise ParameterError(f"initial must be 'estimate' or 'zero', got {initial!r}")
        Y = _as_2d("y", y)
        ysim = self.simulate(u)
        if Y.shape != ysim.shape:
            raise DataError(f"y has shape {Y.shape} but the model gives {ysim.shape}")
        if initial == "estimate" and self.order:
            A, _, C, _ = self.matrices
            O = _sim.free_response(A, C, Y.shape[0])
            Phi = O.reshape(-1, self.order)  # (p·N, n), output-major
            x0, *_ = np.linalg.lstsq(Phi, (Y - ysim).T.reshape(-1), rcond=None)
            ysim = ysim + (Phi @ x0).reshape(Y.shape[1], -1).T
        p = Y.shape[1]
        return _fit_percent(Y[:, 0] if p == 1 else Y, ysim[:, 0] if p == 1 else ysim), ysim

    def summary(self) -> dict[str, object]:
        """Order, horizon, dt_s, fit_percent (first output), spectral_radius, detrend, offsets.

        ``order``, ``horizon`` and ``reflected_poles`` are ints; ``u_offset`` and ``y_offset``
        lists in the units of the data.
        """
        fit = np.atleast_1d(self.fit_percent)
        A = self.matrices[0]
        rho = float(np.max(np.abs(np.linalg.eigvals(A)))) if self.order else 0.0
        return {
            "order": int(self.order),
            "horizon": int(self.horizon),
            "dt_s": float(self.dt),
            "fit_percent": float(fit[0]),
            "spectral_radius": rho,
            "detrend": self.detrend,
            "u_offset": [float(x) for x in self.u_offset],
            "y_offset": [float(x) for x in self.y_offset],
            "reflected_poles": int(self.reflected_poles),
        }


# one release of the old constructor argument ``model=`` (a control.StateSpace)
deprecated_init_argument(
    SubspaceResult,
    "model",
    lambda model: {
        "matrices": tuple(np.asarray(M, float) for M in control.ssdata(model)),
        "dt": float(model.dt),
    },
    "SubspaceResult(model=...) is deprecated and will be removed in the next release; "
    "pass matrices=(A, B, C, D) and dt (n4sid builds its results itself)",
)


def _as_2d(name: str, x: object) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{name} must be numeric, got {type(x).__name__}") from None
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise DataError(f"{name} must have shape (N,) or (N, channels), got {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        k = int(np.argmax(bad.any(axis=1)))
        raise DataError(f"{name} must be finite; sample {k} is {a[k].tolist()!r}")
    return a


def _correlations(w: np.ndarray, n_lags: int, ncol: int, block: int = 1 << 16) -> np.ndarray:
    """``r[b, i, j] = Σ_{k<ncol} w[k, i] w[k+b, j]`` for b < n_lags, by FFT over blocks of k.

    Each block of ``block`` values of k is correlated with its ``n_lags − 1`` continuation by
    one FFT of length ≥ block + n_lags − 1 (no wrap-around for lags < n_lags), so the memory is
    O((block + n_lags)·d), not O(N·d).
    """
    N, d = w.shape
    r = np.zeros((n_lags, d, d))
    for a in range(0, ncol, block):
        b = min(a + block, ncol)
        x = w[a:b]
        z = w[a : min(b + n_lags - 1, N)]
        nfft = sfft.next_fast_len(z.shape[0], real=True)
        Fx = np.conj(sfft.rfft(x, n=nfft, axis=0))
        Fz = sfft.rfft(z, n=nfft, axis=0)
        if d <= 4:  # every channel pair in one inverse transform
            r += sfft.irfft(Fx[:, :, None] * Fz[:, None, :], n=nfft, axis=0)[:n_lags]
            continue
        for i in range(d):
            r[:, i, :] += sfft.irfft(Fx[:, i : i + 1] * Fz, n=nfft, axis=0)[:n_lags]
    return r


def block_gram(w: np.ndarray, n_lags: int) -> np.ndarray:
    """Gram matrix ``H Hᵀ`` of the block-Hankel matrix of ``w`` (N, d) with ``n_lags`` block rows.

    Row ``a·d + c`` of ``H`` is channel ``c`` delayed by ``a`` samples, over
    ``M = N − n_lags + 1`` columns. Costs O(N log N + n_lags² d²); ``H`` is never formed.

    Parameters
    ----------
    w : numpy.ndarray, shape (N, d)
        Stacked channels (e.g. inputs and outputs side by side), one row per sample.
    n_lags : int
        Number of block rows L of the Hankel matrix, 1 ≤ L ≤ N.

    Returns
    -------
    numpy.ndarray, shape (L·d, L·d)
        The symmetric positive semi-definite Gram matrix ``H Hᵀ``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> w = rng.standard_normal((50, 2))
    >>> H = np.vstack([w[a:a + 47].T for a in range(4)])
    >>> bool(np.allclose(block_gram(w, 4), H @ H.T))
    True
    """
    L = n_lags
    return _gather(_gram_blocks(w, L))


def _gram_blocks(w: np.ndarray, L: int) -> np.ndarray:
    """``K[a, i, j, δ]`` = Gram entry of rows (lag a, channel i) and (lag a + δ, channel j).

    Filled for a + δ < L (the upper block triangle; the rest of ``K`` is not used). The first
    block row is a set of cross-correlations (:func:`_correlations`); down each block
    diagonal the entries follow from the first by the cumulative sum of
    ``w[t+M, i] w[t+M+δ, j] − w[t, i] w[t+δ, j]`` over t < a, all pairs at once.
    """
    N, d = w.shape
    M = N - L + 1
    if L * d * d * M <= DIRECT_GRAM_WORK:
        # Short record: the direct sums cost less than the FFTs (and numpy's per-call
        # overhead of this vectorised form); same numbers to rounding.
        from ipmc.identify._kernels import gram_blocks_direct  # lazily: numba start-up

        return gram_blocks_direct(np.ascontiguousarray(w), L)
    r = _correlations(w, L, M)  # (L, d, d)
    head = np.zeros((2 * L, d))
    head[: min(2 * L, N)] = w[: min(2 * L, N)]
    tail = np.zeros((2 * L, d))
    nt = min(2 * L, N - M)
    tail[:nt] = w[M : M + nt]
    lag = _lag_index(L)  # (L-1, L): a + δ
    # E[a, i, j, δ] = tail[a, i] tail[a+δ, j] − head[a, i] head[a+δ, j]
    E = tail[: L - 1, :, None, None] * tail[lag].transpose(0, 2, 1)[:, None, :, :]
    E -= head[: L - 1, :, None, None] * head[lag].transpose(0, 2, 1)[:, None, :, :]
    K = np.empty((L, d, d, L))
    K[0] = 0.0
    np.cumsum(E, axis=0, out=K[1:])
    K += r.transpose(1, 2, 0)[None]
    return K


@functools.lru_cache(maxsize=16)
def _lag_index(L: int) -> np.ndarray:
    return np.add.outer(np.arange(L - 1), np.arange(L))


@functools.lru_cache(maxsize=16)
def _gather_index(L: int, d: int, s: int | None, m: int, p: int) -> np.ndarray:
    """Flat indices into :func:`_gram_blocks`'s ``K`` (L lags, d channels) of a Gram matrix.

    Rows: all ``L·d`` in lag-major order (``s is None``), or ``[U_f; U_p; Y_p; Y_f]`` at
    horizon ``s`` (:func:`_perm`).
    """
    r = np.arange(L * d) if s is None else _perm(s, m, p)
    a, c = r // d, r % d
    up = a[:, None] <= a[None, :]  # entry in the upper block triangle: read it directly
    lo = np.minimum(a[:, None], a[None, :])
    dl = np.abs(a[:, None] - a[None, :])
    ci = np.where(up, c[:, None], c[None, :])
    cj = np.where(up, c[None, :], c[:, None])
    flat = ((lo * d + ci) * d + cj) * L + dl
    flat = flat.astype(np.int32 if L * L * d * d < 2**31 else np.int64)
    flat.setflags(write=False)
    return flat


def _gather(K: np.ndarray, s: int | None = None, m: int = 0, p: int = 0) -> np.ndarray:
    """The symmetric Gram matrix (:func:`_gather_index`'s rows) from ``K``."""
    L, d = K.shape[0], K.shape[1]
    return K.ravel()[_gather_index(L, d, s, m, p)]


@functools.lru_cache(maxsize=64)
def _lag_chan(s: int, m: int, p: int) -> tuple[np.ndarray, np.ndarray]:
    """Lag and channel of each row of :func:`_perm` (int64, read-only)."""
    r = _perm(s, m, p)
    lag, chan = (r // (m + p)).astype(np.int64), (r % (m + p)).astype(np.int64)
    lag.setflags(write=False)
    chan.setflags(write=False)
    return lag, chan


def _gather_lower(K: np.ndarray, s: int, m: int, p: int) -> np.ndarray:
    """The lower triangle of :func:`_gather`'s matrix at horizon ``s`` (upper zero), for
    :func:`_cholesky`: half the entries, no index array."""
    from ipmc.identify._kernels import gather_lower  # lazily: numba start-up

    return gather_lower(K, *_lag_chan(s, m, p))


def _cholesky(G: np.ndarray) -> tuple[np.ndarray, float]:
    """Lower Cholesky factor of the Gram matrix ``G`` (only its lower triangle is read), with
    the smallest diagonal jitter (× mean diagonal) that makes it positive definite."""
    scale = float(np.trace(G)) / G.shape[0]
    for jitter in (0.0, 1e-13, 1e-12, 1e-11, 1e-10, 1e-9):
        Gj = G + (jitter * scale) * np.eye(G.shape[0]) if jitter else G
        # LAPACK's Cholesky directly: scipy.linalg.cholesky's checks cost more than the
        # factorisation itself on short records.
        Lc, info = lapack.dpotrf(Gj, lower=1, clean=1)
        if info == 0:
            return Lc, jitter
        if info < 0:
            raise IdentificationError(f"Cholesky of the data Gram matrix failed (info {info})")
    raise IdentificationError(
        "the data Gram matrix is not positive definite even with jitter; the input is not "
        "persistently exciting for this horizon (use a richer input, e.g. PRBS, or a smaller horizon)"
    )


@functools.lru_cache(maxsize=64)
def _perm(s: int, m: int, p: int) -> np.ndarray:
    """Row indices of [U_f; U_p; Y_p; Y_f] (lag-major rows a·d + c) in a larger Gram matrix."""
    d = m + p

    def rows(lags: range, chans: range) -> list[int]:
        return [a * d + c for a in lags for c in chans]

    uc, yc = range(m), range(m, d)
    out = np.array(
        rows(range(s, 2 * s), uc)
        + rows(range(s), uc)
        + rows(range(s), yc)
        + rows(range(s, 2 * s), yc)
    )
    out.setflags(write=False)  # cached: shared by every call
    return out


def choose_order(sv: np.ndarray, max_order: int, n_candidates: int = 1) -> tuple[list[int], str]:
    """Candidate orders from the singular values: the largest log-gaps above the noise floor.

    The noise floor is the median of the lower half of ``sv``; only indices k with
    ``sv[k-1] > 10·floor`` (1-based k ≤ ``max_order``) are candidates, ranked by the ratio
    ``sv[k-1]/sv[k]``. The ``n_candidates`` best are returned, in increasing order.

    Parameters
    ----------
    sv : numpy.ndarray, shape (k,)
        Singular values in decreasing order (from the subspace step).
    max_order : int
        Largest order considered; the cap used is ``max(1, min(max_order, len(sv) − 1))``.
    n_candidates : int, default 1
        How many orders to return (the best-ranked gaps).

    Returns
    -------
    orders : list of int
        The chosen candidate orders, in increasing order.
    why : str
        One line giving the noise floor and the singular-value ratio behind each candidate.

    Examples
    --------
    >>> choose_order(np.array([10.0, 5.0, 1e-6, 1e-7, 1e-7, 1e-7]), 4)[0]
    [2]
    """
    sv = np.asarray(sv, float)
    kmax = max(1, min(max_order, sv.size - 1))
    floor = float(np.median(sv[sv.size // 2 :])) if sv.size > 2 else 0.0
    ratio = sv[:kmax] / np.maximum(sv[1 : kmax + 1], np.finfo(float).tiny)
    cand = np.nonzero(sv[:kmax] > 10.0 * floor)[0]
    if cand.size == 0:
        cand = np.arange(kmax)
    ranked = cand[np.argsort(-ratio[cand], kind="stable")][:n_candidates]
    orders = sorted(int(k) + 1 for k in ranked)
    why = (
        f"singular-value gaps above 10× the noise floor {floor:.3g}: candidate orders "
        + ", ".join(f"{k} (σ{k}/σ{k + 1} = {ratio[k - 1]:.3g})" for k in orders)
    )
    return orders, why


def _max_horizon(n_samples: int, d: int) -> int:
    """Largest horizon s with ``N − 2s + 1 ≥ 4·2s·d`` Hankel columns (d = m + p channels)."""
    return int((n_samples + 1) // (2 + 8 * d))


def auto_horizons(n_samples: int, n_inputs: int, n_outputs: int, order: int | None) -> list[int]:
    """Horizons tried by ``horizon="auto"``: 16, 32, 64, 128, 256, within what N allows.

    A horizon s needs ``N − 2s + 1 ≥ 4·2s(m+p)`` Hankel columns; the smallest candidate must exceed
    the order (``s·p > n``).

    Parameters
    ----------
    n_samples : int
        Number of samples N in the record.
    n_inputs : int
        Number of input channels m.
    n_outputs : int
        Number of output channels p.
    order : int or None
        Model order n if fixed (horizons must then satisfy ``s ≥ n // p + 2``); None allows any
        horizon ≥ 2.

    Returns
    -------
    list of int
        Candidate horizons s in increasing order: those of 16, 32, 64, 128, 256 that fit, plus
        the largest that fits when it is below 256 and not already listed.

    Raises
    ------
    DataError
        No horizon fits (the record is too short for the number of channels and the order).

    Examples
    --------
    >>> auto_horizons(50_000, 1, 1, None)
    [16, 32, 64, 128, 256]
    >>> auto_horizons(5_000, 1, 1, None)
    [16, 32, 64, 128, 256]
    >>> auto_horizons(2_000, 1, 1, None)
    [16, 32, 64, 111]
    """
    d = n_inputs + n_outputs
    s_max = _max_horizon(n_samples, d)
    lo = 2 if order is None else order // n_outputs + 2
    out = [s for s in (16, 32, 64, 128, 256) if lo <= s <= s_max]
    if s_max >= lo and (not out or out[-1] < min(s_max, 256)) and s_max < 256:
        out.append(s_max)
    if not out:
        raise DataError(
            f"{n_samples} samples are too few for subspace identification with "
            f"{n_inputs} input(s) and {n_outputs} output(s) (need ≥ {(2 + 8 * d) * lo} samples)"
        )
    return out


def _fit_bdx0(
    A: np.ndarray, C: np.ndarray, u: np.ndarray, y: np.ndarray, feedthrough: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """B, D, x0 by least squares on the simulated output, and that output (N, p)."""
    return _sim.fit_bdx0_sim(A, C, u, y, feedthrough)


def _negative_real(A: np.ndarray) -> bool:
    """True if A has an eigenvalue on the closed negative real axis (no ZOH continuous twin)."""
    lam = np.linalg.eigvals(A)
    return bool(
        np.any((np.abs(lam.imag) <= 1e-12 * np.maximum(np.abs(lam), 1e-300)) & (lam.real <= 0))
    )


def _stabilize(A: np.ndarray) -> tuple[np.ndarray, int]:
    """Reflect eigenvalues outside the unit circle (λ → 1/λ̄), keeping the eigenvectors."""
    lam, V = np.linalg.eig(A)
    bad = np.abs(lam) > 1.0
    if not bad.any():
        return A, 0
    lam = np.where(bad, 1.0 / np.conj(lam), lam)
    return np.real(V @ np.diag(lam) @ np.linalg.inv(V)), int(bad.sum())


def _projection(
    Lfac: np.ndarray, s: int, m: int, p: int, weighting: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Left singular vectors, singular values and weighting of the projection at horizon s."""
    mu, past = s * m, s * (m + p)
    L42 = Lfac[mu + past :, mu : mu + past]
    if weighting == "moesp":
        # The SVD of L42ᵀ (tall), whose right singular vectors are L42's left ones: LAPACK's
        # divide and conquer is a little quicker on a tall matrix than on a wide one.
        _, sv, Vt, info = lapack.dgesdd(L42.T, full_matrices=0)
        if info != 0:  # LAPACK's divide and conquer did not converge: numpy's error path
            Umat, sv, _ = np.linalg.svd(L42, full_matrices=False)
            return Umat, sv, None
        return Vt.T, sv, None
    if weighting == "cva":
        M = Lfac[mu + past :, mu:]
        Wc = sla.cholesky(M @ M.T, lower=True)
        Umat, sv, _ = np.linalg.svd(sla.solve_triangular(Wc, L42, lower=True), full_matrices=False)
        return Umat, sv, Wc
    L22 = Lfac[mu : mu + past, mu : mu + past]
    L2 = Lfac[mu : mu + past, : mu + past]
    Ob = L42 @ sla.solve_triangular(L22, L2, lower=True)
    Umat, sv, _ = np.linalg.svd(Ob, full_matrices=False)
    return Umat, sv, None


def _ac(
    Umat: np.ndarray, sv: np.ndarray, W: np.ndarray | None, n: int, p: int, enforce: bool
) -> tuple[np.ndarray, np.ndarray, int]:
    """(A, C, reflected) of order n from the extended observability matrix Γ_s = U₁ S₁^{1/2}."""
    Gam = Umat[:, :n] * np.sqrt(sv[:n])[None, :]
    if W is not None:
        Gam = W @ Gam
    C = Gam[:p]
    A = _lstsq(Gam[:-p], Gam[p:])
    reflected = 0
    if enforce:
        A, reflected = _stabilize(A)
    return A, C, reflected


def _lstsq(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Least squares ``X⁻¹Y`` by LAPACK's QR solver (``dgels``) when X has full column rank.

    Falls back to ``numpy.linalg.lstsq`` (minimum norm, SVD) when ``dgels`` reports a singular
    factor or X is not a tall matrix; otherwise the same solution to rounding, at a fraction
    of the wrapper's cost on the small shift equation.
    """
    r, c = X.shape
    if r >= c > 0:
        _, x, info = lapack.dgels(X, Y)
        if info == 0 and np.all(np.isfinite(x[:c])):
            return x[:c]
    return np.linalg.lstsq(X, Y, rcond=None)[0]


def _score(y: np.ndarray, yhat: np.ndarray) -> float:
    """Mean over outputs of the normalised MSE ``mean((y − ŷ)²)/var(y)`` (inf if not finite)."""
    with np.errstate(all="ignore"):
        v = np.maximum(np.var(y, axis=0), np.finfo(float).tiny)
        e = float(np.mean(np.mean((y - yhat) ** 2, axis=0) / v))
    return e if math.isfinite(e) else math.inf


def _candidate_orders(order: int | None, s: int, p: int) -> list[int]:
    max_order = (s - 1) * p
    if order is None:
        return list(range(1, min(MAX_AUTO_ORDER, max_order) + 1))
    return [order] if order <= max_order else []


def _scan(
    w: np.ndarray,
    horizons: list[int],
    m: int,
    p: int,
    weighting: str,
    order: int | None,
    us: np.ndarray,
    ys: np.ndarray,
    n_fit: int,
    feedthrough: bool,
    continuous: bool,
    enforce: bool,
    rows: list[tuple[int, int, float]],
    failures: list[str],
    progress: bool,
) -> None:
    """Score every (horizon, order): fit on the first ``n_fit`` samples, score on the rest.

    With ``n_fit == N`` the score is on the estimation data itself (short records).
    """
    K = _gram_blocks(w[:n_fit], 2 * max(horizons))
    N = us.shape[0]
    for s in horizons:
        try:
            Lfac, _ = _cholesky(_gather_lower(K, s, m, p))
            with np.errstate(all="ignore"):
                Umat, sv, W = _projection(Lfac, s, m, p, weighting)
        except (IdentificationError, np.linalg.LinAlgError) as exc:
            failures.append(f"horizon {s}: {exc}")
            continue
        for n in _candidate_orders(order, s, p):
            with np.errstate(all="ignore"):
                A, C, _ = _ac(Umat, sv, W, n, p, enforce)
                if not np.all(np.isfinite(A)) or (continuous and _negative_real(A)):
                    continue
                try:
                    B, D, x0 = _sim.fit_bdx0(A, C, us[:n_fit], ys[:n_fit], feedthrough)
                    yhat = _sim.dsim(A, B, C, D, us, x0)
                except (np.linalg.LinAlgError, ValueError):
                    continue
            part = slice(n_fit, N) if n_fit < N else slice(0, N)
            sc = _score(ys[part], yhat[part])
            rows.append((s, n, sc))
            if progress:
                log.info("n4sid horizon %d order %d: score %.3g", s, n, sc)


def _choose(rows: list[tuple[int, int, float]], order_given: bool) -> tuple[int, int]:
    """(s, n): the smallest order within ORDER_SCORE_RTOL of the best score; then, of the
    horizons whose score at that order is within HORIZON_SCORE_RTOL of its best, the longest
    (a longer horizon is the statistically more efficient one where the data cannot tell)."""
    best = min(r[2] for r in rows)
    if order_given:
        n = rows[0][1]
    else:
        ok = [r for r in rows if r[2] <= (1.0 + ORDER_SCORE_RTOL) * best + ORDER_SCORE_ATOL]
        n = min(r[1] for r in ok)
    at_n = [r for r in rows if r[1] == n]
    bn = min(r[2] for r in at_n)
    s = max(r[0] for r in at_n if r[2] <= (1.0 + HORIZON_SCORE_RTOL) * bn + ORDER_SCORE_ATOL)
    return s, n


def _detrend_kind(detrend: str) -> str:
    if detrend not in DETRENDS:
        raise ParameterError(f"detrend must be one of {DETRENDS}, got {detrend!r}")
    return detrend


def n4sid(
    u: object,
    y: object | None = None,
    dt: float | None = None,
    order: int | None = None,
    horizon: int | str = "auto",
    weighting: str = "moesp",
    feedthrough: bool = False,
    progress: bool = False,
    continuous: bool = False,
    *,
    enforce_stability: bool | None = None,
    detrend: str = "none",
    holdout: float = HOLDOUT,
) -> SubspaceResult:
    """Identify a discrete-time state-space model from input-output samples (chapter §8.3.1).

    Parameters
    ----------
    u : array_like, shape (N,) or (N, m), or IOData
        Input samples (any unit; held constant between samples, i.e. ZOH). MISO and MIMO
        data are columns: the chapter's two-input gray-box model is ``u = [v, f_load]``.
        An :class:`~ipmc.identify.IOData` record supplies ``u``, ``y`` and ``dt`` at once.
    y : array_like, shape (N,) or (N, p)
        Output samples.
    dt : float
        Sample time [s].
    order : int, optional
        Model order n. ``None``: chosen on data the fit did not see. Every order
        1 … min(12, (s−1)·p) is fitted on the first ``1 − holdout`` of the record and its
        free-run simulation (from the initial state estimated on that part, continued through
        the rest) is scored on the held-out tail by the normalised MSE (mean over outputs of
        ``mean((y − ŷ)²)/var(y)``); the smallest order within 5 % of the best score is kept,
        and the model is then refitted on the whole record (``result.order_reason`` says so).
        Records too short for a hold-out are scored on the estimation data (stated too).
    horizon : int or "auto"
        Block rows s (past and future). ``"auto"`` scores the horizons of
        :func:`auto_horizons` (16 … 256, limited by N) on the held-out tail as above; if the
        best is the largest tried and spans less than 2 rad of the slowest identified mode,
        384 and 512 are tried too (N permitting). For stiff plants a long horizon is
        essential (design.md §4).
    weighting : {"moesp", "cva", "n4sid"}
        Weighting of the projection before the SVD.
    feedthrough : bool
        Estimate a direct term D (default: D = 0, right for sampled strictly proper plants).
    progress : bool
        Log each (horizon, order) scored at INFO level.
    continuous : bool
        The data are a sampled continuous-time plant: reject candidate models with a pole on
        the negative real axis (no continuous equivalent under a zero-order hold, so
        :func:`~ipmc.identify.d2c` would refuse them; for ZOH-sampled plants such poles are
        artefacts). If every candidate is rejected, IdentificationError.
    enforce_stability : bool, optional
        Reflect eigenvalues of A outside the unit circle into it (λ → 1/λ̄); the count is in
        ``result.reflected_poles``. Default (None) means False, as MATLAB's ``n4sid``: an
        open-loop unstable plant keeps its unstable poles. Until the next release a model
        that keeps unstable poles under the default warns (``FutureWarning``), since earlier
        releases reflected them; pass ``True`` or ``False`` explicitly to choose and silence.
    detrend : {"none", "mean", "linear"}
        Remove each channel's mean (or least-squares line) before identifying. The removed
        levels are ``result.u_offset`` / ``result.y_offset`` and :meth:`SubspaceResult.simulate`
        adds them back, so predictions are in the units and levels of the data.
    holdout : float
        Fraction of the record at its end held out for the automatic choices (0 < f < 1).

    Returns
    -------
    SubspaceResult

    Raises
    ------
    DataError
        Non-finite samples, mismatched lengths, no excitation, too few samples for the horizon.
    ParameterError
        Bad ``dt``, ``weighting``, ``horizon``, ``detrend`` or an order too large for the horizon.
    IdentificationError
        The data are not persistently exciting.

    Notes
    -----
    The inputs are scaled by one common factor (their joint RMS) and the outputs by another
    before the projection; a per-channel scaling would change the MOESP subspace for
    several outputs (it weights the outputs differently from SLICOT IB01), a common factor
    leaves it unchanged.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> u = rng.standard_normal(2000)
    >>> y = np.zeros(2000)
    >>> for k in range(1, 2000):
    ...     y[k] = 0.9 * y[k - 1] + 0.5 * u[k - 1]
    >>> res = n4sid(u, y, dt=0.01, order=1, horizon=10)
    >>> round(float(res.model.A[0, 0]), 6), round(res.fit_percent, 3)
    (0.9, 100.0)
    """
    from ipmc.identify.data import IOData, detrend_arrays

    if isinstance(u, IOData):
        if y is not None or dt is not None:
            raise ParameterError("with an IOData record, do not pass y or dt separately")
        u, y, dt = u.u, u.y, u.dt
    if y is None or dt is None:
        raise ParameterError("n4sid needs u, y and dt (or one IOData record)")
    dt = check_positive("dt", dt, "s")
    U = _as_2d("u", u)
    Y = _as_2d("y", y)
    if U.shape[0] != Y.shape[0]:
        raise DataError(f"u has {U.shape[0]} samples but y has {Y.shape[0]}; they must be equal")
    N, m = U.shape
    p = Y.shape[1]
    if weighting not in WEIGHTINGS:
        raise ParameterError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
    detrend = _detrend_kind(detrend)
    check_range("holdout", holdout, 0.0, 1.0, low_open=True, high_open=True)
    for name, X in (("u", U), ("y", Y)):
        flat = np.ptp(X, axis=0) == 0
        if flat.any():
            j = int(np.argmax(flat))
            raise DataError(
                f"{name} column {j} is constant (no excitation); identification needs a varying signal"
            )
    U, u_off = detrend_arrays(U, detrend)
    Y, y_off = detrend_arrays(Y, detrend)
    default_stability = enforce_stability is None
    enforce_stability = bool(enforce_stability) if not default_stability else False
    if order is not None:
        order = check_int("order", order, 1)
    d = m + p
    if horizon == "auto":
        horizons = auto_horizons(N, m, p, order)  # each fits the order: (s − 1)·p ≥ order
    elif isinstance(horizon, str):
        raise ParameterError(f"horizon must be a positive integer or 'auto', got {horizon!r}")
    else:
        s = check_int("horizon", horizon, 2)
        need = 2 * s * d + 2 * s - 1
        if N < need:
            raise DataError(
                f"horizon = {s} needs at least {need} samples with {m} input(s) and {p} "
                f"output(s) (2·horizon·(m+p) Hankel columns); got N = {N}. Lower the horizon"
            )
        if order is not None and order > (s - 1) * p:
            raise ParameterError(
                f"order = {order} is too large for horizon = {s}; need order ≤ "
                f"(horizon − 1)·outputs = {(s - 1) * p}"
            )
        horizons = [s]
    su = math.sqrt(float(np.vdot(U, U)) / U.size)  # joint RMS of the inputs, of the outputs
    sy = math.sqrt(float(np.vdot(Y, Y)) / Y.size)
    w = np.empty((N, d))  # [u/su, y/sy]; us and ys are views of it (memory O(N·(m+p)))
    np.divide(U, su, out=w[:, :m])
    np.divide(Y, sy, out=w[:, m:])
    us, ys = w[:, :m], w[:, m:]
    auto = order is None or horizon == "auto"
    why_o = f"order {order} given" if order is not None else ""
    hwhy = f"horizon {horizons[0]} given" if horizon != "auto" else ""
    rows: list[tuple[int, int, float]] = []
    if auto:
        n_fit = N - int(round(holdout * N))
        fit_h = [s for s in horizons if n_fit >= 2 * s * d + 2 * s - 1]
        if fit_h:
            where = f"the held-out last {N - n_fit} samples (fit on the first {n_fit})"
        else:
            n_fit, fit_h = N, horizons
            where = f"the estimation data (the record is too short to hold out {holdout:g})"
        failures: list[str] = []
        args = (m, p, weighting, order, us, ys, n_fit, feedthrough, continuous, enforce_stability)
        _scan(w, fit_h, *args, rows, failures, progress)
        if not rows and n_fit < N:
            # No candidate survived on the shorter estimation part: score on the whole record.
            n_fit, fit_h = N, horizons
            where = "the estimation data (no candidate survived the fit on the first part)"
            args = (
                m,
                p,
                weighting,
                order,
                us,
                ys,
                n_fit,
                feedthrough,
                continuous,
                enforce_stability,
            )
            _scan(w, fit_h, *args, rows, failures, progress)
        if not rows:
            raise IdentificationError(
                "subspace identification failed at every horizon and order tried (no finite "
                "simulation fit"
                + (" or every model had a pole on the negative real axis" if continuous else "")
                + "): "
                + ("; ".join(failures) or "check that the input excites the system")
            )
        s_best, n_best = _choose(rows, order is not None)
        extended: list[int] = []
        if horizon == "auto":
            # Grid extension: if the best horizon is the largest tried and spans less than
            # EXTEND_SPAN_RAD of the slowest identified mode, try longer horizons (≤ 512).
            s_cap = min(MAX_AUTO_HORIZON, _max_horizon(n_fit, d))
            if s_best == max(fit_h):
                lam = _slowest(rows, s_best, n_best, us, ys, n_fit, m, p, weighting, w)
                if s_best * lam < EXTEND_SPAN_RAD:
                    extended = [x for x in (384, 512) if max(fit_h) < x <= s_cap]
            if extended:
                _scan(w, extended, *args, rows, failures, progress)
                s_best, n_best = _choose(rows, order is not None)
        tried = sorted({r[0] for r in rows})
        if order is None:
            scores = ", ".join(f"n={r[1]}: {r[2]:.3g}" for r in rows if r[0] == s_best)
            why_o = (
                f"order {n_best}: the smallest within {100 * ORDER_SCORE_RTOL:g} % of the best "
                f"normalised simulation MSE on {where} (at horizon {s_best}: {scores}); "
                "refitted on the whole record"
            )
        if horizon == "auto":
            hwhy = (
                f"horizon {s_best}: the longest within {100 * HORIZON_SCORE_RTOL:g} % of the "
                f"smallest normalised simulation MSE on {where} among horizons {tried}"
            )
            if extended:
                hwhy += (
                    f" (extended beyond {max(fit_h)}: the best horizon was the largest and "
                    f"spanned < {EXTEND_SPAN_RAD:g} rad of the slowest mode)"
                )
        s_fin, n_fin = s_best, n_best
    else:
        s_fin, n_fin = horizons[0], order
    # Final model on the whole record.
    Lfac, jitter = _cholesky(_gather_lower(_gram_blocks(w, 2 * s_fin), s_fin, m, p))
    with np.errstate(all="ignore"):
        Umat, sv, W = _projection(Lfac, s_fin, m, p, weighting)  # n_fin ≤ (s_fin − 1)·p
        A, C, reflected = _ac(Umat, sv, W, n_fin, p, enforce_stability)
        if continuous and _negative_real(A):
            raise IdentificationError(
                f"the order-{n_fin} model has a pole on the negative real axis (continuous=True: "
                "no ZOH continuous equivalent); try another order or horizon"
            )
        if not np.all(np.isfinite(A)):
            raise IdentificationError("subspace identification produced a non-finite model")
        try:
            B, D, x0, yhat = _fit_bdx0(A, C, us, ys, feedthrough)
        except np.linalg.LinAlgError as exc:
            raise IdentificationError(f"the B, D, x0 least-squares fit failed: {exc}") from None
    if not (np.all(np.isfinite(B)) and np.all(np.isfinite(yhat))):
        raise IdentificationError(
            "subspace identification produced a non-finite simulation (check that the input "
            "excites the system, or try another order)"
        )
    if jitter:
        hwhy += f"; Gram jitter {jitter:g} × mean diagonal (near-noise-free data)"
    if enforce_stability and reflected:
        why_o += f"; {reflected} unstable pole(s) reflected into the unit circle"
    n_unstable = 0
    if default_stability and A.size:  # counted only for the warning of the default
        n_unstable = int(np.sum(np.abs(np.linalg.eigvals(A)) > 1.0))
    if n_unstable:
        import warnings

        warnings.warn(
            f"n4sid kept {n_unstable} unstable pole(s): unstable poles are no longer reflected "
            "by default (as MATLAB's n4sid); pass enforce_stability=True for the old "
            "behaviour, or enforce_stability=False to keep them without this warning",
            FutureWarning,
            stacklevel=2,
        )
    yhat *= sy
    # The NRMSE fit of metrics.fit_percent, without its checks (Y and ŷ are checked above);
    # one (N, p) scratch array, reused (peak memory on long records).
    e = Y - yhat
    num = np.einsum("ij,ij->j", e, e)
    np.subtract(Y, Y.mean(axis=0), out=e)
    fit = 100.0 * (1.0 - np.sqrt(num / np.einsum("ij,ij->j", e, e)))
    del e
    return SubspaceResult(
        matrices=(A, B / su, C * sy, D * sy / su),
        dt=dt,
        fit_percent=float(fit[0]) if p == 1 else fit,
        x0=x0,
        singular_values=sv,
        order=n_fin,
        horizon=s_fin,
        weighting=weighting,
        order_reason=why_o,
        horizon_reason=hwhy,
        candidates=tuple(rows),
        detrend=detrend,
        u_offset=u_off,
        y_offset=y_off,
        stability_enforced=enforce_stability,
        reflected_poles=reflected,
    )


def _slowest(rows, s, n, us, ys, n_fit, m, p, weighting, w) -> float:
    """Angle [rad/sample] of the slowest mode of the order-n model at horizon s (head data)."""
    Lfac, _ = _cholesky(_gather_lower(_gram_blocks(w[:n_fit], 2 * s), s, m, p))
    with np.errstate(all="ignore"):
        Umat, sv, W = _projection(Lfac, s, m, p, weighting)
        A, _, _ = _ac(Umat, sv, W, n, p, False)
        lam = np.linalg.eigvals(A).astype(complex)
        with np.errstate(divide="ignore"):
            return float(np.min(np.abs(np.log(lam)))) if lam.size else math.inf
