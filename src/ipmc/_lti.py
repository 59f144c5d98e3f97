"""Small LTI helpers: balanced realisations and exact zero-order-hold simulation.

python-control provides the LTI objects; these helpers add the one thing the hot paths need,
a fast simulation. :func:`dsim` runs a discrete state-space model in modal form
``A = V Λ V⁻¹``: every mode is a first-order recursion run by ``scipy.signal.lfilter``
(compiled), so a simulation costs O(N·n) with no Python loop over samples, and of each
complex-conjugate pair only one mode is filtered. :func:`simulate` is the zero-order-hold
simulation of a continuous model on a time grid (one matrix exponential, then :func:`dsim`).
This is the package's only ZOH simulator (the actuator models, the servo plant and
identification all use it).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

__all__ = ["DStream", "dsim", "modal", "powers", "realize", "simulate", "zoh"]

COND_MAX = 1e8
CHUNK = 1 << 15  # samples per block of a simulation
DECAY_TOL = 1e-18  # a free response below this fraction of its start is set to exactly zero


def realize(num: object, den: object) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Balanced state-space realisation (A, B, C, D) of a SISO transfer function."""
    import scipy.signal as sps  # lazily: scipy.signal costs ≈ 0.3 s of start-up

    A, B, C, D = sps.tf2ss(np.atleast_1d(num), np.atleast_1d(den))
    if A.size:
        _, (scale, _perm) = sla.matrix_balance(A, permute=False, separate=True)
        A = A * (1.0 / scale)[:, None] * scale[None, :]
        B = B / scale[:, None]
        C = C * scale[None, :]
    return A, B, C, D


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: ``expm([[A, B], [0, 0]] dt)``."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * dt
    M[:n, n:] = B * dt
    E = sla.expm(M)
    return E[:n, :n], E[:n, n:]


def modal(A: np.ndarray) -> tuple[np.ndarray, ...] | None:
    """``(λ, V, V⁻¹, sel, w)`` of a real ``A``, or None if ``V`` is ill-conditioned.

    ``sel`` indexes the real modes and one mode of each complex-conjugate pair; ``w`` is 1 for
    a real mode and 2 for a pair, so that ``Re Σ_sel w_r f(λ_r)`` sums a real expression over
    all modes.
    """
    lam, V = np.linalg.eig(A)
    if A.shape[0]:
        sv = np.linalg.svd(V, compute_uv=False)  # 2-norm condition sv[0]/sv[-1], undivided
        if sv[0] > COND_MAX * sv[-1]:
            return None
    Vi = np.linalg.inv(V)
    real = lam.imag == 0
    upper = lam.imag > 0
    # LAPACK returns each complex pair with exactly conjugate values and vectors.
    if int(upper.sum()) != int((lam.imag < 0).sum()):
        return lam, V, Vi, np.arange(lam.size), np.ones(lam.size)
    sel = np.nonzero(real | upper)[0]
    w = np.where(real[sel], 1.0, 2.0)
    return lam, V, Vi, sel, w


def decay_length(lam: np.ndarray, n_samples: int) -> int:
    """Samples after which every ``|λ|ᵏ`` is below :data:`DECAY_TOL` (at most ``n_samples``)."""
    r = np.abs(np.asarray(lam, complex))
    if r.size == 0:
        return 0
    if np.any(r >= 1.0):
        return n_samples
    rmax = float(r.max())
    if rmax == 0.0:
        return min(1, n_samples)
    return min(n_samples, int(np.ceil(np.log(DECAY_TOL) / np.log(rmax))) + 1)


def powers(lam: np.ndarray, n_samples: int) -> np.ndarray:
    """``λ_rᵏ`` for k below the decay length (:func:`decay_length`), shape (K, n), K ≤ N.

    Past K every power is below ``1e-18`` and is taken as zero, so no subnormal float is formed.
    """
    import scipy.signal as sps  # lazily (start-up), as in realize()

    lam = np.asarray(lam, complex)
    K = decay_length(lam, n_samples)
    out = np.empty((K, lam.size), dtype=complex)
    if K == 0:
        return out
    imp = np.zeros(K)
    imp[0] = 1.0
    for r, lr in enumerate(lam):
        out[:, r] = sps.lfilter([1.0], [1.0, -lr], imp)
    return out


def dsim(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    u: np.ndarray,
    x0: np.ndarray | None = None,
    *,
    states: bool = False,
    md: object = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Output of ``x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k]`` for ``u`` (N, m) → (N, p).

    Parameters
    ----------
    A, B, C, D : ndarray
        Discrete state-space matrices.
    u : ndarray, shape (N,) or (N, m)
        Input samples.
    x0 : ndarray, shape (n,), optional
        Initial state (zero by default).
    states : bool
        Also return the states x (N, n).
    md : tuple, optional
        :func:`modal` of ``A`` if already computed (None: ill-conditioned, use the recursion).

    Examples
    --------
    >>> y = dsim(np.array([[0.5]]), np.array([[1.0]]), np.array([[1.0]]), np.zeros((1, 1)),
    ...          np.ones(4))
    >>> y[:, 0].tolist()
    [0.0, 1.0, 1.5, 1.75]
    """
    u = np.asarray(u, float).reshape(len(u), -1)
    A = np.asarray(A, float)
    n = A.shape[0]
    N = u.shape[0]
    y = u @ np.asarray(D, float).T
    if n == 0:
        return (y, np.zeros((N, 0))) if states else y
    if md is False:
        md = modal(A)
    if md is None:
        x = np.zeros((N, n))
        xk = np.zeros(n) if x0 is None else np.asarray(x0, float)
        bu = u @ np.asarray(B, float).T
        AT = A.T
        for k in range(N):
            x[k] = xk
            xk = xk @ AT + bu[k]
        y = y + x @ np.asarray(C, float).T
        return (y, x) if states else y
    lam, V, Vi, sel, w = md
    ls = lam[sel]
    ViB = Vi[sel] @ B
    CVw = (C @ V[:, sel]) * w[None, :]
    Vw = V[:, sel] * w[None, :]
    P = powers(ls, N) if x0 is not None else None
    z0 = Vi[sel] @ np.asarray(x0, float) if x0 is not None else None
    x = np.empty((N, n)) if states else None
    zi = np.zeros((ls.size, 1), dtype=complex)
    import scipy.signal as sps  # lazily (start-up), as in realize()

    # Blocks of CHUNK samples (filter states carried over): memory O(CHUNK·n), not O(N·n).
    for a in range(0, N, CHUNK):
        b = min(a + CHUNK, N)
        v = u[a:b] @ ViB.T
        z = np.empty((b - a, ls.size), dtype=complex)
        for r, lr in enumerate(ls):
            z[:, r], zi[r] = sps.lfilter([0.0, 1.0], [1.0, -lr], v[:, r], zi=zi[r])
        if P is not None and a < P.shape[0]:
            k = min(b, P.shape[0])
            z[: k - a] += P[a:k] * z0[None, :]
        y[a:b] += np.real(z @ CVw.T)
        if states:
            x[a:b] = np.real(z @ Vw.T)
    return (y, x) if states else y


def simulate(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    t: np.ndarray,
    u: np.ndarray,
    x0: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Simulate ``x' = Ax + Bu, y = Cx + Du`` with the input held constant between samples.

    Parameters
    ----------
    A, B, C, D : ndarray
        Continuous state-space matrices.
    t : ndarray, shape (N,)
        Strictly increasing sample times [s].
    u : ndarray, shape (N, m)
        Input samples; ``u[k]`` is held on ``[t[k], t[k+1])``.
    x0 : ndarray, shape (n,), optional
        Initial state (zero by default).

    Returns
    -------
    y : ndarray, shape (N, p)
    x : ndarray, shape (N, n)

    Examples
    --------
    >>> t = np.arange(3) * np.log(2.0)
    >>> y, x = simulate(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]),
    ...                 np.zeros((1, 1)), t, np.ones((3, 1)))
    >>> np.round(y[:, 0], 12).tolist()  # 1 − e^{−t}
    [0.0, 0.5, 0.75]
    """
    t = np.asarray(t, float)
    u = np.asarray(u, float).reshape(t.size, -1)
    n = A.shape[0]
    N = t.size
    dts = np.diff(t)
    if N > 1 and np.ptp(dts) <= 1e-9 * dts.mean():
        Ad, Bd = zoh(A, B, float(dts.mean()))
        return dsim(Ad, Bd, C, D, u, x0, states=True)
    # Non-uniform grid: one matrix exponential per distinct step length.
    x = np.zeros((N, n))
    if x0 is not None:
        x[0] = x0
    cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    for k in range(N - 1):
        key = round(float(dts[k]), 15)
        if key not in cache:
            cache[key] = zoh(A, B, key)
        Ad, Bd = cache[key]
        x[k + 1] = Ad @ x[k] + Bd @ u[k]
    y = x @ C.T + u @ D.T
    return y, x


class DStream:
    """:func:`dsim` fed block by block: the filter states are carried between the blocks.

    ``DStream(A, B, C, D, x0, n_samples=N)`` then ``y_b = stream(u_b)`` for consecutive
    input blocks ``u_b`` (N_b, m) gives the outputs (N_b, p) of the same recursion
    ``x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k]`` as one :func:`dsim` call on the
    whole input (same modal form, same ``lfilter`` recursions, same decay cut-off; equal to
    rounding, the complex products being split into real ones), with memory O(block · n)
    instead of O(N · n): a long simulation can be streamed and decimated. The blocking
    does not change a bit of the result (the recursions carry their states exactly).

    Parameters
    ----------
    A, B, C, D : ndarray
        Discrete state-space matrices.
    x0 : ndarray, shape (n,), optional
        Initial state (zero by default).
    n_samples : int
        Total samples that will be fed (sets the decay length of the free response, as in
        :func:`dsim`).
    md : tuple, optional
        :func:`modal` of ``A`` if already computed.

    Examples
    --------
    >>> A, B = np.array([[0.5]]), np.array([[1.0]])
    >>> s = DStream(A, B, np.array([[1.0]]), np.zeros((1, 1)), n_samples=4)
    >>> np.r_[s(np.ones(2))[:, 0], s(np.ones(2))[:, 0]].tolist()
    [0.0, 1.0, 1.5, 1.75]
    """

    def __init__(
        self,
        A: np.ndarray,
        B: np.ndarray,
        C: np.ndarray,
        D: np.ndarray,
        x0: np.ndarray | None = None,
        *,
        n_samples: int,
        md: object = False,
    ) -> None:
        self.A = np.asarray(A, float)
        self.B = np.asarray(B, float)
        self.C = np.asarray(C, float)
        self.D = np.asarray(D, float)
        n = self.A.shape[0]
        self.k = 0  # samples fed so far
        self.md = None
        if n == 0:
            return
        if md is False:
            md = modal(self.A)
        if md is None:  # ill-conditioned eigenvectors: the plain recursion
            self.xk = np.zeros(n) if x0 is None else np.asarray(x0, float).copy()
            return
        lam, V, Vi, sel, w = md
        self.md = md
        self.ls = lam[sel]
        self.ViB = Vi[sel] @ self.B
        self.CVw = (self.C @ V[:, sel]) * w[None, :]
        self.zi = np.zeros((self.ls.size, 1), dtype=complex)
        self.z0 = Vi[sel] @ np.asarray(x0, float) if x0 is not None else None
        self.K = decay_length(self.ls, int(n_samples)) if x0 is not None else 0
        self.pzi = np.zeros((self.ls.size, 1), dtype=complex)  # state of the powers λᵏ

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """Outputs (N_b, p) of the next input block ``u`` (N_b,) or (N_b, m)."""
        import scipy.signal as sps  # lazily (start-up), as in realize()

        u = np.asarray(u, float).reshape(len(u), -1)
        a, m = self.k, u.shape[0]
        self.k += m
        y = u @ self.D.T
        if self.A.shape[0] == 0:
            return y
        if self.md is None:
            x = np.zeros((m, self.A.shape[0]))
            bu = u @ self.B.T
            AT = self.A.T
            xk = self.xk
            for k in range(m):
                x[k] = xk
                xk = xk @ AT + bu[k]
            self.xk = xk
            return y + x @ self.C.T
        # complex products split into real ones (complex BLAS is ≈ 10× slower on thin blocks)
        v = u @ self.ViB.real.T + 1j * (u @ self.ViB.imag.T)
        z = np.empty((m, self.ls.size), dtype=complex)
        for r, lr in enumerate(self.ls):
            z[:, r], self.zi[r] = sps.lfilter([0.0, 1.0], [1.0, -lr], v[:, r], zi=self.zi[r])
        if self.z0 is not None and a < self.K:
            kk = min(a + m, self.K) - a
            imp = np.zeros(kk)
            if a == 0:
                imp[0] = 1.0
            P = np.empty((kk, self.ls.size), dtype=complex)
            for r, lr in enumerate(self.ls):
                P[:, r], self.pzi[r] = sps.lfilter([1.0], [1.0, -lr], imp, zi=self.pzi[r])
            z[:kk] += P * self.z0[None, :]
        return y + (z.real @ self.CVw.real.T - z.imag @ self.CVw.imag.T)
