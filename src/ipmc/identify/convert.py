"""Continuous ↔ discrete conversion, coefficient trimming and model division (chapter §8.3.1–2).

* :func:`d2c` — inverse of the zero-order hold by the matrix logarithm of the balanced block
  matrix ``[[A_d, B_d], [0, I]]`` (design.md §4); poles on the negative real axis or at zero have
  no real continuous counterpart and are refused.
* :func:`c2d` — python-control's ``sample_system`` on a balanced realisation.
* :func:`trim_coefficients` / :func:`relative_degree` — the chapter's "the coefficient of the
  highest-order term of the numerator was much smaller than the other, so we eliminated it":
  a scale-aware rule, since raw coefficients of polynomials in ``s`` are not comparable.
* :func:`divide` — ``P1 = P2⁻¹ P`` (procedure 3), minimal in pole–zero form, checked proper
  and stable.
"""

from __future__ import annotations

import control
import numpy as np
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment

from ipmc import _lti
from ipmc._validate import check_positive
from ipmc.errors import IdentificationError, ParameterError

__all__ = [
    "c2d",
    "d2c",
    "divide",
    "lsim",
    "relative_degree",
    "ss2tf",
    "tf_coeffs",
    "trim_coefficients",
]


def tf_coeffs(sys: object) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of a SISO system, descending powers, leading zeros of ``num`` dropped,
    ``den`` monic.

    Parameters
    ----------
    sys : control.TransferFunction or control.StateSpace
        A SISO system, continuous or discrete (a state-space model goes through :func:`ss2tf`).

    Returns
    -------
    num : numpy.ndarray
        Numerator coefficients, descending powers, divided by the leading denominator coefficient
        (``[0.0]`` for a zero system).
    den : numpy.ndarray
        Monic denominator coefficients, descending powers.

    Raises
    ------
    ParameterError
        ``sys`` is not a python-control LTI object or is not SISO.

    Examples
    --------
    >>> n, d = tf_coeffs(control.tf([0.0, 2.0, 4.0], [2.0, 1.0]))
    >>> n.tolist(), d.tolist()
    ([1.0, 2.0], [1.0, 0.5])
    """
    if isinstance(sys, control.StateSpace):
        return ss2tf(sys)
    if not isinstance(sys, control.TransferFunction):
        raise ParameterError(f"expected a control.TransferFunction or StateSpace, got {sys!r}")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ParameterError("expected a SISO system (one input, one output)")
    num = np.atleast_1d(np.asarray(np.squeeze(sys.num[0][0]), float))
    den = np.atleast_1d(np.asarray(np.squeeze(sys.den[0][0]), float))
    den = np.trim_zeros(den, "f")
    num = np.trim_zeros(num, "f")
    if num.size == 0:
        num = np.zeros(1)
    return num / den[0], den / den[0]


def _ss_mats(sys: object) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, object]:
    if isinstance(sys, control.TransferFunction) and sys.ninputs == 1 and sys.noutputs == 1:
        num, den = tf_coeffs(sys)
        A, B, C, D = _lti.realize(num, den)
        return A, B, C, D, sys.dt
    if isinstance(sys, (control.StateSpace, control.TransferFunction)):
        s = control.ss(sys)
        return (
            np.asarray(s.A, float),
            np.asarray(s.B, float),
            np.asarray(s.C, float),
            np.asarray(s.D, float),
            s.dt,
        )
    raise ParameterError(f"expected a control.StateSpace or TransferFunction, got {sys!r}")


def ss2tf(sys: control.StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and monic denominator of a SISO state-space model (continuous or discrete).

    ``den = det(sI − A)`` from the eigenvalues, ``num = det(sI − A + BC) + (D − 1) den``;
    numerator coefficients at rounding level (below 1e-13 of the largest, scaled) are zeroed.

    Parameters
    ----------
    sys : control.StateSpace
        A SISO state-space model (one input, one output).

    Returns
    -------
    num : numpy.ndarray
        Numerator coefficients, descending powers, rounding-level leading terms dropped.
    den : numpy.ndarray
        Monic denominator ``det(sI − A)`` (or ``det(zI − A)``), descending powers; ``[1.0]``
        for a static gain.

    Raises
    ------
    ParameterError
        ``sys`` has more than one input or output.

    Examples
    --------
    >>> n, d = ss2tf(control.ss([[-2.0]], [[1.0]], [[3.0]], [[0.0]]))
    >>> n.tolist(), d.tolist()
    ([3.0], [1.0, 2.0])
    """
    A, B, C, D = (np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))
    if B.shape[1] != 1 or C.shape[0] != 1:
        raise ParameterError("ss2tf needs a SISO system")
    den = np.real(np.poly(np.linalg.eigvals(A))) if A.size else np.ones(1)
    if A.size == 0:
        return np.array([float(D[0, 0])]), den
    num = np.real(np.poly(np.linalg.eigvals(A - B @ C))) + (float(D[0, 0]) - 1.0) * den
    # Rounding-level leading coefficients: compare at the scale of the poles.
    w = max(float(np.max(np.abs(np.linalg.eigvals(A)))), 1e-300)
    k = np.arange(num.size - 1, -1, -1)
    mag = np.abs(num) * w**k
    scale = np.abs(den) * w ** np.arange(den.size - 1, -1, -1)
    small = mag <= 1e-13 * scale.max() * max(np.max(np.abs(B)) * np.max(np.abs(C)), 1.0)
    lead = 0
    while lead < num.size - 1 and small[lead]:
        lead += 1
    num = num[lead:]
    return num, den


def c2d(sys: object, dt: float, method: str = "zoh") -> control.StateSpace:
    """Discretise a continuous system at ``dt`` [s] (python-control ``sample_system``).

    SISO transfer functions are first given a balanced realisation (their raw coefficients
    span many decades for the actuator, e.g. 1 … 1.33e6 for P2).

    Parameters
    ----------
    sys : control.TransferFunction or control.StateSpace
        Continuous-time system (``dt`` None or 0).
    dt : float
        Sample time [s], > 0.
    method : str, default "zoh"
        Discretisation method passed to ``control.sample_system`` (``"zoh"``, ``"foh"``,
        ``"bilinear"``/``"tustin"``, ``"euler"``, ``"backward_diff"``, ...); the identification
        procedures use the zero-order hold.

    Returns
    -------
    control.StateSpace
        Discrete-time system with sample time ``dt``.

    Raises
    ------
    ParameterError
        ``dt`` is not positive, or ``sys`` is already discrete or not an LTI object.

    Examples
    --------
    >>> sysd = c2d(control.tf([1.0], [1.0, 1.0]), 0.1)
    >>> round(float(sysd.A[0, 0]), 10) == round(float(np.exp(-0.1)), 10)
    True
    """
    dt = check_positive("dt", dt, "s")
    A, B, C, D, sdt = _ss_mats(sys)
    if sdt not in (None, 0):
        raise ParameterError(f"c2d needs a continuous-time system, got one with dt = {sdt}")
    return control.sample_system(control.ss(A, B, C, D), dt, method=method)


def d2c(sysd: object, method: str = "zoh") -> control.StateSpace | control.TransferFunction:
    """Continuous system whose zero-order-hold sampling is ``sysd`` (chapter §8.3.1).

    ``[[A, B], [0, 0]] = log([[A_d, B_d], [0, I]]) / dt``, the logarithm taken of the balanced
    block matrix and un-balanced after. ``C`` and ``D`` are unchanged.

    Parameters
    ----------
    sysd : control.StateSpace or control.TransferFunction
        Discrete-time system (``dt`` > 0).
    method : {"zoh"}
        Only the zero-order hold is supported (the chapter's data are sampled with one).

    Returns
    -------
    control.StateSpace or control.TransferFunction
        Same kind as the input.

    Raises
    ------
    IdentificationError
        If a pole lies on the negative real axis or at zero (no real continuous equivalent).

    Examples
    --------
    >>> sysc = d2c(c2d(control.tf([2.0], [1.0, 3.0]), 0.01))
    >>> n, d = ss2tf(sysc)
    >>> bool(np.allclose(n, [2.0]) and np.allclose(d, [1.0, 3.0]))
    True
    """
    if method != "zoh":
        raise ParameterError(f"method must be 'zoh', got {method!r}")
    A, B, C, D, dt = _ss_mats(sysd)
    if dt in (None, 0) or dt is True:
        raise ParameterError(f"d2c needs a discrete-time system with a numeric dt, got dt = {dt}")
    dt = float(dt)
    n, m = B.shape
    lam = np.linalg.eigvals(A) if n else np.zeros(0)
    for z in lam:
        on_axis = abs(z.imag) <= 1e-12 * max(abs(z), 1e-300)
        if abs(z) < 1e-12 or (on_axis and z.real <= 0):
            raise IdentificationError(
                f"discrete pole {complex(z):.6g} lies on the negative real axis or at zero; "
                "it has no real continuous-time equivalent under a zero-order hold (try another "
                "order, or a shorter sample time)"
            )
    M = np.eye(n + m)
    M[:n, :n] = A
    M[:n, n:] = B
    _, (scale, _perm) = sla.matrix_balance(M, permute=False, separate=True)
    Mb = M * (1.0 / scale)[:, None] * scale[None, :]
    Lb = sla.logm(Mb)
    if np.iscomplexobj(Lb):
        if np.max(np.abs(Lb.imag)) > 1e-8 * max(np.max(np.abs(Lb.real)), 1e-300):
            raise IdentificationError("the matrix logarithm is not real; d2c is not defined here")
        Lb = Lb.real
    Lm = Lb * scale[:, None] * (1.0 / scale)[None, :]
    Ac, Bc = Lm[:n, :n] / dt, Lm[:n, n:] / dt
    sysc = control.ss(Ac, Bc, C, D)
    if isinstance(sysd, control.TransferFunction):
        num, den = ss2tf(sysc)
        return control.tf(num, den)
    return sysc


def lsim(sys: object, u: object, dt: float, x0: object | None = None) -> np.ndarray:
    """Response of an LTI block to input samples held between samples (ZOH), O(N·n).

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction
        Continuous (discretised exactly by ZOH at ``dt``) or discrete with the same ``dt``.
    u : array_like, shape (N,) or (N, m)
        Input samples.
    dt : float
        Sample time [s].
    x0 : array_like, optional
        Initial state of the discretised realisation (zero: at rest).

    Returns
    -------
    ndarray, shape (N, p)

    Examples
    --------
    >>> y = lsim(control.tf([2.0], [1.0, 2.0]), np.ones(2001), 1e-3)
    >>> round(float(y[-1, 0]), 6)  # 1 − exp(−2·2 s)
    0.981684
    """
    from ipmc.identify import _sim

    step = check_positive("dt", dt, "s")
    uu = np.asarray(u, float)
    uu = uu.reshape(uu.shape[0], -1)
    return _sim.dsim(
        *_sim.discrete_matrices(sys, step), uu, None if x0 is None else np.asarray(x0, float)
    )


def relative_degree(sys: object) -> int:
    """deg(den) − deg(num) of a SISO system (exact leading zeros ignored).

    Parameters
    ----------
    sys : control.TransferFunction or control.StateSpace
        A SISO system.

    Returns
    -------
    int
        Number of poles minus number of zeros (≥ 0 for a proper system).

    Raises
    ------
    ParameterError
        ``sys`` is the zero transfer function (its relative degree is undefined) or is not SISO.

    Examples
    --------
    >>> relative_degree(control.tf([1.0, 2.0], [1.0, 3.0, 2.0]))
    1
    """
    num, den = tf_coeffs(sys)
    if not np.any(num):
        raise ParameterError("relative degree of a zero transfer function is undefined")
    return int(den.size - num.size)


def _bandwidth(den: np.ndarray) -> float:
    poles = np.roots(den)
    if poles.size == 0:
        return 1.0
    return float(np.max(np.abs(poles))) or 1.0


def trim_coefficients(
    sys: object,
    bandwidth: float | None = None,
    rtol: float = 1e-2,
    *,
    max_zero: float | None = None,
) -> control.TransferFunction:
    """Drop negligible leading numerator coefficients, judged at the bandwidth (chapter §8.3.2).

    A numerator term ``b_k s^k`` is compared at the frequency ``ω_c`` where the model matters:
    the leading (highest-power) terms are removed while
    ``|b_k| ω_c^k < rtol · max_j |b_j| ω_c^j``, i.e. while the term contributes less than
    ``rtol`` of the dominant numerator term at ``ω_c``. Raw coefficients are not comparable
    (``b_k`` has units of rad/s to a power), which is why the rule is scale-aware.

    Parameters
    ----------
    sys : control.TransferFunction or control.StateSpace
        Continuous SISO model.
    bandwidth : float, optional
        ``ω_c`` [rad/s]; default the largest pole magnitude (the fastest mode's natural
        frequency: 254 rad/s for Eq. 8.1's P2).
    rtol : float
        Relative size below which a leading term is dropped.
    max_zero : float, optional
        Largest zero magnitude [rad/s] the data can determine (:func:`identify_actuator`
        passes the Nyquist frequency ``π/dt``). Leading terms are also dropped while the
        numerator has a zero beyond it: under :func:`d2c` such a zero is the image of the
        discrete sampling zero near ``z = −1`` and its place (and sign) is set by the noise,
        not by the plant. Dropping the leading term removes the farthest zero and keeps the
        DC gain. ``None``: no such rule.

    Returns
    -------
    control.TransferFunction

    Examples
    --------
    >>> P2 = control.tf([0.035, -3.49e3, -1.23e6, -3.81e6], [1, 7.19, 6.49e4, 4.14e5, 1.33e6])
    >>> relative_degree(P2), relative_degree(trim_coefficients(P2))
    (1, 2)

    A zero at 1.2·10⁴ rad/s (2 % of the s² term at 254 rad/s, so ``rtol`` keeps it) lies
    beyond the Nyquist frequency of 1 ms samples (3142 rad/s):

    >>> P2 = control.tf([-0.29, -3.5e3, -1.23e6, -3.81e6], [1, 7.19, 6.49e4, 4.14e5, 1.33e6])
    >>> relative_degree(trim_coefficients(P2)), relative_degree(
    ...     trim_coefficients(P2, max_zero=np.pi / 1e-3))
    (1, 2)
    """
    num, den = tf_coeffs(sys)
    rtol = check_positive("rtol", rtol)
    wc = _bandwidth(den) if bandwidth is None else check_positive("bandwidth", bandwidth, "rad/s")
    k = np.arange(num.size - 1, -1, -1)
    mag = np.abs(num) * wc**k
    top = mag.max()
    zmax = None if max_zero is None else check_positive("max_zero", max_zero, "rad/s")

    def unresolved(c: np.ndarray) -> bool:
        return zmax is not None and bool(np.max(np.abs(np.roots(c))) > zmax)

    lead = 0
    while lead < num.size - 1 and (mag[lead] < rtol * top or unresolved(num[lead:])):
        lead += 1
    return control.tf(num[lead:], den)


def _match(a: np.ndarray, b: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices of ``a`` and ``b`` matched pairwise (relative distance ≤ tol), optimal assignment."""
    if a.size == 0 or b.size == 0:
        return np.zeros(0, int), np.zeros(0, int)
    cost = np.abs(a[:, None] - b[None, :]) / np.maximum(
        np.maximum(np.abs(a[:, None]), np.abs(b[None, :])), 1e-300
    )
    ia, ib = linear_sum_assignment(cost)
    ok = cost[ia, ib] <= tol
    return ia[ok], ib[ok]


def _real_poly(roots: np.ndarray) -> np.ndarray:
    return np.real(np.poly(roots)) if roots.size else np.ones(1)


def divide(
    P: object, P2: object, tol: float = 1e-6, *, require_cancel: bool = True
) -> control.TransferFunction:
    """``P1 = P2⁻¹ P`` (chapter §8.3.1, procedure 3), minimal, proper and stable.

    The quotient is formed in pole–zero form: ``P1``'s zeros are P's zeros and P2's poles, its
    poles are P's poles and P2's zeros; P2's poles are cancelled against the nearest poles of
    ``P`` and P2's zeros against the nearest zeros of ``P`` (optimal assignment, relative
    distance ≤ ``tol``) — the transfer-function ``minreal``. The gain is set so that
    ``P1(0) = P(0)/P2(0)`` exactly (or the leading-coefficient ratio when a DC gain is
    infinite or zero).

    Parameters
    ----------
    P, P2 : control.TransferFunction or control.StateSpace
        Continuous SISO models (V → m and N → m for the actuator).
    tol : float
        Relative pole/zero distance below which a pair cancels. For two *identified* models
        their common poles differ by the identification error: use e.g. 1e-2.
    require_cancel : bool
        Refuse (IdentificationError) when a pole or zero of P2 has no partner in P: the
        quotient would then carry P2's dynamics as extra zeros/poles instead of being minimal.

    Raises
    ------
    IdentificationError
        If the quotient is not minimal (see ``require_cancel``), improper or unstable (the
        two models are inconsistent).

    Examples
    --------
    >>> P1 = control.tf([2.0], [1.0, 3.0])
    >>> P2 = control.tf([1.0, 1.0], [1.0, 2.0, 5.0])
    >>> n, d = tf_coeffs(divide(P2 * P1, P2))
    >>> bool(np.allclose(n, [2.0]) and np.allclose(d, [1.0, 3.0]))
    True
    """
    check_positive("tol", tol)
    nP, dP = tf_coeffs(P)
    n2, d2 = tf_coeffs(P2)
    for name, s in (("P", P), ("P2", P2)):
        if getattr(s, "dt", None) not in (None, 0):
            raise ParameterError(f"{name} must be continuous-time")
    if not np.any(n2):
        raise IdentificationError("P2 is zero; it cannot be inverted")
    zP, pP = np.roots(nP), np.roots(dP)
    z2, p2 = np.roots(n2), np.roots(d2)
    ip, i2 = _match(pP, p2, tol)
    iz, j2 = _match(zP, z2, tol)
    if require_cancel and (i2.size < p2.size or j2.size < z2.size):
        raise IdentificationError(
            f"P2⁻¹P is not minimal: P2's poles {np.delete(p2, i2)} / zeros {np.delete(z2, j2)} "
            f"have no partner in P within the relative tolerance tol = {tol:g} (raise tol, "
            "identify P with an order that shows P2's dynamics, or pass require_cancel=False)"
        )
    zeros = np.concatenate([np.delete(zP, iz), np.delete(p2, i2)])
    poles = np.concatenate([np.delete(pP, ip), np.delete(z2, j2)])
    num, den = _real_poly(zeros), _real_poly(poles)
    if num.size > den.size:
        raise IdentificationError(
            f"P2⁻¹P is improper ({num.size - 1} zeros, {den.size - 1} poles): P2's poles "
            f"{np.delete(p2, i2)} are not poles of P within tol = {tol:g} (raise tol, or identify "
            "P with an order that includes P2's dynamics)"
        )
    if np.any(poles.real >= 0):
        raise IdentificationError(f"P2⁻¹P is unstable: poles {poles[poles.real >= 0]}")
    with np.errstate(divide="ignore", invalid="ignore"):
        target = (nP[-1] / dP[-1]) / (n2[-1] / d2[-1])
        here = num[-1] / den[-1]
    if np.isfinite(target) and np.isfinite(here) and here != 0 and target != 0:
        k = target / here
    else:
        k = (nP[0] / dP[0]) / (n2[0] / d2[0])
    return control.tf(k * num, den)
