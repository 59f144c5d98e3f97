"""Generic return-map (Poincaré map) tools: fixed points, Jacobians, LQR, stability limits, basins.

Chapter §8.4.2.2 (Eqs 8.2–8.4, Fig 8.15) treats one step of a walking robot as a discrete-time
nonlinear system on a Poincaré section Σ,

    q_{k+1} = P(q_k, u_k),                                              (8.2)

linearises it about a fixed point q* = P(q*, u*),

    δq_{k+1} = Φ δq_k + Γ δu_k,   Φ = ∂P/∂q,  Γ = ∂P/∂u,                 (8.3)

and designs a discrete LQR for J = Σ δqᵀ Q δq + r δu² (8.4), with Q = diag(1/q_f²) from the
largest perturbation q_f of each component that does not make the robot fall.

Nothing here knows about walkers: any object with ``state_names`` and
``step(q, u) -> q_next | None`` (None = the robot fell) is a :class:`ReturnMap`. The walker
(:mod:`ipmc.walker.feedback`) supplies one; :class:`LinearReturnMap` turns printed matrices
(such as the chapter's Eqs 8.5–8.6) into one.

Sign convention: δu = −K δq (python-control's ``dlqr``). The chapter writes δu = F δq, so
F = −K. See docs/poincare.md for why the chapter's printed F does not stabilise its printed Φ.

Examples
--------
>>> import numpy as np
>>> from ipmc.poincare import LinearReturnMap, linearize, dlqr
>>> m = LinearReturnMap(np.array([[1.2, 0.1], [0.0, 0.5]]), np.array([[1.0], [0.5]]))
>>> lin = linearize(m, m.q_star, m.u_star)
>>> bool(np.allclose(lin.Phi, m.Phi)) and lin.agreement < 1e-8
True
>>> K, S, E = dlqr(lin.Phi, lin.Gamma, np.eye(2), 1.0)
>>> bool(np.max(np.abs(E)) < 1.0)
True
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from ipmc._validate import check_int, check_positive
from ipmc.errors import ConvergenceError, DataError, ParameterError

__all__ = [
    "ReturnMap",
    "Controller",
    "LinearReturnMap",
    "FixedPoint",
    "Linearization",
    "StabilityLimits",
    "OpenLoop",
    "LinearFeedback",
    "Push",
    "Trajectory",
    "Basin",
    "fixed_point",
    "linearize",
    "stability_limits",
    "weights_from_limits",
    "dlqr",
    "spectral_radius",
    "simulate",
    "basin",
    "GatedFeedback",
    "RecedingHorizon",
    "gate_feedback",
    "controllable_basin",
]

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------------
# Protocols
# --------------------------------------------------------------------------------------------
@runtime_checkable
class ReturnMap(Protocol):
    """A Poincaré (return) map q_{k+1} = P(q_k, u_k) (chapter Eq. 8.2).

    Attributes
    ----------
    state_names : sequence of str
        Names of the section coordinates (with units), e.g. ``("hip_angle_rad", ...)``.

    Methods
    -------
    step(q, u)
        The state on the section after one step from ``q`` with control parameter ``u`` for
        that step; ``None`` when the system fails (a walker falls) before returning to Σ.
    """

    state_names: Sequence[str]

    def step(self, q: np.ndarray, u: float | np.ndarray) -> np.ndarray | None: ...


class Controller(Protocol):
    """A per-step controller: the control parameter for step ``k`` from the section state ``q``.

    A controller MAY also provide ``many(Q, k) -> (n, m) array``, the inputs for every row
    of ``Q`` (n, dim) at once, equal row for row to ``__call__``; basins then call it once
    per step for a whole batch of starts instead of once per start.
    """

    def __call__(self, q: np.ndarray, k: int) -> np.ndarray: ...


def _u_vec(u: float | np.ndarray | Sequence[float]) -> np.ndarray:
    a = np.atleast_1d(np.asarray(u, dtype=float))
    if a.ndim != 1 or not np.all(np.isfinite(a)):
        raise ParameterError(f"u must be a finite scalar or 1-D array, got {u!r}")
    return a


def _step(pmap: ReturnMap, q: np.ndarray, u: np.ndarray) -> np.ndarray | None:
    """Call ``pmap.step`` with a scalar u when there is one input; None for a fall."""
    arg: float | np.ndarray = float(u[0]) if u.size == 1 else u.copy()
    out = pmap.step(np.array(q, dtype=float), arg)
    if out is None:
        return None
    out = np.asarray(out, dtype=float)
    if out.shape != np.shape(q) or not np.all(np.isfinite(out)):
        return None
    return out


def _q_vec(name: str, q: object, n: int | None = None) -> np.ndarray:
    try:
        a = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{name} must be numeric, got {type(q).__name__}") from None
    if a.ndim != 1 or (n is not None and a.size != n):
        want = f"({n},)" if n is not None else "1-D"
        raise DataError(f"{name} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise DataError(f"{name} must be finite, got {a}")
    return a


def _scales(x: np.ndarray, scale: object | None, name: str) -> np.ndarray:
    """Per-component magnitude used to size finite-difference steps and perturbations."""
    if scale is not None:
        s = np.broadcast_to(np.asarray(scale, dtype=float), x.shape).copy()
        if not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise ParameterError(f"{name} must be > 0 and finite, got {scale!r}")
        return s
    floor = 1e-3 * max(1.0, float(np.max(np.abs(x))) if x.size else 1.0)
    return np.maximum(np.abs(x), floor)


# --------------------------------------------------------------------------------------------
# A linear return map (printed matrices, toy problems)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=False)
class LinearReturnMap:
    """The affine map q⁺ = q* + Φ (q − q*) + Γ (u − u*), optionally with a "fall" region.

    Useful to study the chapter's printed linear model (Eqs 8.5–8.6) with the same tools as a
    simulated robot, and as a test problem with known Jacobians.

    Parameters
    ----------
    Phi : (n, n) array
        State Jacobian Φ.
    Gamma : (n, m) or (n,) array
        Input Jacobian Γ.
    q_star : (n,) array, optional
        Fixed point (default zeros).
    u_star : (m,) array or float, optional
        Input at the fixed point (default zeros).
    fall_radius : (n,) array or float, optional
        The map "falls" (returns None) when any ``|q − q*|_i`` exceeds ``fall_radius_i``
        (after the step). Default: never falls.
    state_names : tuple of str, optional

    Examples
    --------
    >>> import numpy as np
    >>> m = LinearReturnMap(np.diag([0.5, 2.0]), np.ones(2), fall_radius=1.0)
    >>> m.step(np.array([0.1, 0.1]), 0.0)
    array([0.05, 0.2 ])
    >>> m.step(np.array([0.1, 0.6]), 0.0) is None
    True
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    q_star: np.ndarray | None = None
    u_star: np.ndarray | float | None = None
    fall_radius: np.ndarray | float | None = None
    state_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        Phi = np.atleast_2d(np.asarray(self.Phi, dtype=float))
        n = Phi.shape[0]
        if Phi.shape != (n, n) or not np.all(np.isfinite(Phi)):
            raise DataError(f"Phi must be a finite square matrix, got shape {Phi.shape}")
        Gamma = np.asarray(self.Gamma, dtype=float)
        Gamma = Gamma.reshape(n, -1) if Gamma.ndim <= 1 else Gamma
        if Gamma.shape[0] != n or not np.all(np.isfinite(Gamma)):
            raise DataError(f"Gamma must have {n} rows, got shape {Gamma.shape}")
        m = Gamma.shape[1]
        q_star = np.zeros(n) if self.q_star is None else _q_vec("q_star", self.q_star, n)
        u_star = np.zeros(m) if self.u_star is None else _u_vec(self.u_star)
        if u_star.size != m:
            raise DataError(f"u_star must have {m} entries, got {u_star.size}")
        fr = None
        if self.fall_radius is not None:
            fr = np.broadcast_to(np.asarray(self.fall_radius, dtype=float), (n,)).copy()
            if np.any(fr <= 0):
                raise ParameterError(f"fall_radius must be > 0, got {self.fall_radius!r}")
        names = tuple(self.state_names) or tuple(f"q{i + 1}" for i in range(n))
        if len(names) != n:
            raise ParameterError(f"state_names must have {n} names, got {len(names)}")
        for k, v in (
            ("Phi", Phi),
            ("Gamma", Gamma),
            ("q_star", q_star),
            ("u_star", u_star),
            ("fall_radius", fr),
            ("state_names", names),
        ):
            object.__setattr__(self, k, v)

    def step(self, q: np.ndarray, u: float | np.ndarray | None = None) -> np.ndarray | None:
        """One step of the affine map; None when the result leaves the fall radius."""
        du = np.zeros(self.Gamma.shape[1]) if u is None else _u_vec(u) - self.u_star
        dq = self.Phi @ (np.asarray(q, dtype=float) - self.q_star) + self.Gamma @ du
        if self.fall_radius is not None and np.any(np.abs(dq) > self.fall_radius):
            return None
        return self.q_star + dq

    def step_many(
        self, states: np.ndarray, inputs: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`step` for many states at once (the batch return-map protocol).

        Parameters
        ----------
        states : (k, n) array
            Section states.
        inputs : (k, m) array, optional
            Inputs, one row per state (default u*).

        Returns
        -------
        next_states : (k, n) ndarray
            The states after the step (rows of fallen states are not meaningful).
        fell : (k,) bool ndarray

        Examples
        --------
        >>> m = LinearReturnMap(np.diag([0.5, 2.0]), np.ones(2), fall_radius=1.0)
        >>> nxt, fell = m.step_many(np.array([[0.1, 0.1], [0.1, 0.6]]))
        >>> nxt[0], fell
        (array([0.05, 0.2 ]), array([False,  True]))
        """
        X = np.atleast_2d(np.asarray(states, dtype=float))
        dq = (X - self.q_star) @ self.Phi.T
        if inputs is not None:
            U = np.asarray(inputs, dtype=float).reshape(X.shape[0], -1)
            dq = dq + (U - self.u_star) @ self.Gamma.T
        if self.fall_radius is None:
            fell = np.zeros(X.shape[0], dtype=bool)
        else:
            fell = np.any(np.abs(dq) > self.fall_radius, axis=1)
        return self.q_star + dq, fell


# --------------------------------------------------------------------------------------------
# Fixed point
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class FixedPoint:
    """A fixed point q* = P(q*, u*) found by Newton's method.

    Attributes
    ----------
    q : ndarray
        q* on the section.
    u : ndarray
        u* (held fixed during the search).
    residual : float
        ‖P(q*, u*) − q*‖_∞ at the returned point.
    iterations : int
        Newton iterations used.
    """

    q: np.ndarray
    u: np.ndarray
    residual: float
    iterations: int

    def summary(self) -> dict:
        return {
            "residual": self.residual,
            "iterations": self.iterations,
            **{f"q{i + 1}": float(v) for i, v in enumerate(self.q)},
        }


def _diff(difference: Callable | None, q: np.ndarray, q_next: np.ndarray) -> np.ndarray:
    """q_next − q, or the map's own difference (e.g. a phase wrapped into [−½, ½))."""
    if difference is None:
        return q_next - q
    return np.asarray(difference(q, q_next), dtype=float)


def _fd_jacobian_q(
    pmap: ReturnMap,
    q: np.ndarray,
    u: np.ndarray,
    h: np.ndarray,
    difference: Callable | None = None,
    method: str = "central",
) -> np.ndarray:
    n = q.size
    J = np.empty((n, n))
    f0 = _step(pmap, q, u) if method == "forward" else None
    for j in range(n):
        e = np.zeros(n)
        e[j] = h[j]
        fp = _step(pmap, q + e, u)
        fm = f0 if method == "forward" else _step(pmap, q - e, u)
        if fp is None or fm is None:
            raise ConvergenceError(
                f"the map fails (falls) within ±{h[j]:.3g} of q[{j}] = {q[j]:.6g} while "
                "differentiating; start closer to the fixed point"
            )
        J[:, j] = _diff(difference, fm, fp) / (h[j] if method == "forward" else 2 * h[j])
    return J


def fixed_point(
    pmap: ReturnMap,
    u0: float | np.ndarray,
    guess: np.ndarray | Sequence[float],
    *,
    tol: float = 1e-10,
    max_iter: int = 30,
    rel_step: float = 1e-6,
    scale: np.ndarray | float | None = None,
    residual_scale: np.ndarray | float | None = None,
    difference: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    project: Callable[[np.ndarray], np.ndarray] | None = None,
    max_step: float | None = None,
    accept: float | None = None,
    max_halvings: int = 10,
    method: str = "central",
    settle: int = 0,
) -> FixedPoint:
    """Solve q* = P(q*, u0) by damped Newton with a finite-difference Jacobian (§8.4.2.2).

    The Jacobian of F(q) = P(q, u0) − q is formed by finite differences with steps
    ``rel_step × scale``. Each Newton step δq is first shortened to ‖δq / scale‖∞ ≤
    ``max_step`` (a trust radius; none by default), then halved (up to ``max_halvings``
    times) until the map does not fall and the residual is acceptable: smaller than the
    current one (default), or below ``accept`` × the current one when ``accept`` is given.

    Parameters
    ----------
    pmap : ReturnMap
        The map.
    u0 : float or array
        Control parameter held fixed (the nominal input).
    guess : array
        Starting point on the section (units of ``pmap.state_names``).
    tol : float
        Convergence when ‖F‖_∞ ≤ tol · max(1, ‖q‖_∞), or, with ``residual_scale``,
        when ‖F / residual_scale‖_∞ ≤ tol.
    max_iter : int
        Newton iterations allowed.
    rel_step : float
        Relative finite-difference step.
    scale : array or float, optional
        Per-component magnitude for the difference steps and the trust radius (default
        ``max(|q|, 1e-3·max(1, ‖q‖_∞))``, recomputed at each iterate).
    residual_scale : array or float, optional
        Per-component magnitude the residual is measured in (see ``tol``).
    difference : callable, optional
        ``difference(q, q_next) -> q_next − q`` in the map's own sense (e.g. a drive phase
        wrapped into [−½, ½)); default plain subtraction.
    project : callable, optional
        Applied to every Newton iterate (e.g. a cycle phase taken modulo 1).
    max_step : float, optional
        Trust radius on ‖δq / scale‖∞ (a walker uses 0.1).
    accept : float, optional
        Accept a (shortened) step whose residual is below ``accept`` × the current one
        (> 0; a walker uses 4). Default: accept only a decrease (after 7 halvings, a residual
        below 1.5 × the current one).
    max_halvings : int
        Halvings of the step tried before giving up.
    method : {"central", "forward"}
        Finite differences for the Jacobian (forward: n + 1 map evaluations instead of 2n).
    settle : int
        Iterate the map this many times from ``guess`` before Newton (settles a stable cycle).

    Returns
    -------
    FixedPoint

    Raises
    ------
    ConvergenceError
        With the last residual, when Newton does not converge or the map falls at the guess.

    Examples
    --------
    >>> import numpy as np
    >>> class M:
    ...     state_names = ("x",)
    ...     def step(self, q, u):
    ...         return np.array([0.5 * q[0] + u])   # fixed point 2u
    >>> fp = fixed_point(M(), 1.0, [0.0])
    >>> round(float(fp.q[0]), 12)
    2.0
    """
    u = _u_vec(u0)
    q = _q_vec("guess", guess)
    check_positive("tol", tol)
    check_int("max_iter", max_iter, 1)
    check_positive("rel_step", rel_step)
    check_int("max_halvings", max_halvings, 0)
    check_int("settle", settle, 0)
    if max_step is not None:
        check_positive("max_step", max_step)
    if accept is not None:
        check_positive("accept", accept)
    if method not in ("central", "forward"):
        raise ParameterError(f"method must be 'central' or 'forward', got {method!r}")
    rs = None if residual_scale is None else _scales(q, residual_scale, "residual_scale")
    if scale is not None:
        _scales(q, scale, "scale")

    def norm(F: np.ndarray) -> float:
        return float(np.max(np.abs(F if rs is None else F / rs)))

    def done(q: np.ndarray, res: float) -> bool:
        return res <= (tol if rs is not None else tol * max(1.0, float(np.max(np.abs(q)))))

    for k in range(settle):
        f = _step(pmap, q, u)
        if f is None:
            raise ConvergenceError(f"the map fails (falls) after {k} settling iterations")
        q = f if project is None else np.asarray(project(f), dtype=float)
    f = _step(pmap, q, u)
    if f is None:
        raise ConvergenceError(f"the map fails (falls) at the initial guess {q}")
    F = _diff(difference, q, f)
    res = norm(F)
    for it in range(max_iter + 1):
        if done(q, res):
            return FixedPoint(q=q, u=u, residual=res, iterations=it)
        if it == max_iter:
            break
        sq = _scales(q, scale, "scale")
        J = _fd_jacobian_q(pmap, q, u, rel_step * sq, difference, method) - np.eye(q.size)
        try:
            dq = np.linalg.solve(J, -F)
        except np.linalg.LinAlgError:
            dq = np.linalg.lstsq(J, -F, rcond=None)[0]
        lam = 1.0
        if max_step is not None:
            big = float(np.max(np.abs(dq / sq)))
            if big > max_step:
                lam = max_step / big
        for h in range(max_halvings + 1):
            qn = q + lam * dq
            if project is not None:
                qn = np.asarray(project(qn), dtype=float)
            fn = _step(pmap, qn, u)
            if fn is not None:
                Fn = _diff(difference, qn, fn)
                rn = norm(Fn)
                if accept is not None:
                    if rn < accept * res:
                        break
                elif rn < res or h >= 7 and rn < 1.5 * res:
                    break
            lam *= 0.5
        else:
            raise ConvergenceError(
                f"fixed_point: no Newton step reduces the residual (‖P(q)−q‖∞ = {res:.3g}) "
                f"at q = {q}; the map may have no fixed point near the guess"
            )
        q, F, res = qn, Fn, rn
    raise ConvergenceError(
        f"fixed_point did not converge in {max_iter} iterations: residual ‖P(q)−q‖∞ = {res:.3g} "
        f"(tol {tol:g}) at q = {q}"
    )


# --------------------------------------------------------------------------------------------
# Linearisation
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class Linearization:
    """Φ = ∂P/∂q and Γ = ∂P/∂u at (q*, u*) by checked central differences (Eq. 8.3).

    Attributes
    ----------
    Phi, Gamma : ndarray
        Jacobians, shapes (n, n) and (n, m).
    q_star, u_star : ndarray
    steps : ndarray
        The finite-difference step used for each column ([q columns..., u columns...]).
    agreement : float
        Worst relative difference ‖D(h) − D(h/2)‖ / ‖D(h/2)‖ over the columns, between the
        central differences with the chosen step and half of it (the reported check).
    column_agreement : ndarray
        The same per column.
    richardson_Phi, richardson_Gamma : ndarray
        Richardson extrapolations (4 D(h/2) − D(h)) / 3, a third estimate.
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    q_star: np.ndarray
    u_star: np.ndarray
    steps: np.ndarray
    agreement: float
    column_agreement: np.ndarray
    richardson_Phi: np.ndarray
    richardson_Gamma: np.ndarray

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of Φ (the Floquet multipliers of the cycle on this section)."""
        return np.linalg.eigvals(self.Phi)

    @property
    def spectral_radius(self) -> float:
        """Spectral radius ``max |λ(Φ)|``; the cycle is stable when < 1."""
        return spectral_radius(self.Phi)

    def summary(self) -> dict:
        return {
            "spectral_radius": self.spectral_radius,
            "agreement": self.agreement,
            "n_states": int(self.Phi.shape[0]),
            "n_inputs": int(self.Gamma.shape[1]),
        }


def linearize(
    pmap: ReturnMap,
    q_star: np.ndarray | Sequence[float],
    u_star: float | np.ndarray,
    *,
    rel_steps: Sequence[float] = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6),
    scale: np.ndarray | float | None = None,
    u_scale: np.ndarray | float | None = None,
    tol: float | None = 1e-5,
    difference: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    inputs: bool = True,
) -> Linearization:
    """Φ, Γ of the map at (q*, u*) by central differences with an automatically checked step.

    For each column (each state component, then each input) the central difference
    D(h) = (P(x + h e) − P(x − h e)) / 2h is computed for every step h = rel_step × scale in
    ``rel_steps`` and for h/2. The step whose pair D(h), D(h/2) agrees best (truncation error
    falls as h², integration noise grows as 1/h, so the best pair sits between them) is kept;
    its relative disagreement is reported in ``agreement``. Steps where the map falls are
    skipped.

    Parameters
    ----------
    pmap : ReturnMap
    q_star : array
        Fixed point (see :func:`fixed_point`).
    u_star : float or array
        Input at the fixed point.
    rel_steps : sequence of float
        Candidate relative steps, largest first.
    scale, u_scale : array or float, optional
        Per-component magnitudes of q and u (default ``max(|x|, 1e-3·max(1, ‖x‖_∞))``).
    tol : float or None
        Raise ConvergenceError when the best agreement is worse than this (None: never). The
        check is relative per column, so a column that is zero in truth but carries integration
        noise fails it; pass ``tol=None`` and inspect ``column_agreement`` in that case.
    difference : callable, optional
        ``difference(a, b) -> b − a`` in the map's own sense (e.g. a drive phase wrapped
        into [−½, ½)); default plain subtraction.
    inputs : bool
        Differentiate with respect to u too (False: Φ only, Γ has no columns).

    Returns
    -------
    Linearization

    Examples
    --------
    >>> import numpy as np
    >>> class M:
    ...     state_names = ("x", "y")
    ...     def step(self, q, u):
    ...         return np.array([np.sin(q[0]) + q[1] * u, q[0] ** 2])
    >>> lin = linearize(M(), [0.3, 0.2], 0.5)
    >>> bool(np.allclose(lin.Phi, [[np.cos(0.3), 0.5], [0.6, 0.0]], rtol=1e-9, atol=1e-10))
    True
    >>> bool(np.allclose(lin.Gamma, [[0.2], [0.0]], atol=1e-10))
    True
    """
    q = _q_vec("q_star", q_star)
    u = _u_vec(u_star)
    n, m = q.size, u.size
    n_cols = n + m if inputs else n
    if not rel_steps:
        raise ParameterError("rel_steps must name at least one step")
    for h in rel_steps:
        check_positive("rel_steps[i]", h)
    sq = _scales(q, scale, "scale")
    su = _scales(u, u_scale, "u_scale")

    def column(j: int, h: float) -> np.ndarray | None:
        if j < n:
            e = np.zeros(n)
            e[j] = h
            fp, fm = _step(pmap, q + e, u), _step(pmap, q - e, u)
        else:
            e = np.zeros(m)
            e[j - n] = h
            fp, fm = _step(pmap, q, u + e), _step(pmap, q, u - e)
        if fp is None or fm is None:
            return None
        return _diff(difference, fm, fp) / (2.0 * h)

    cols, rich, steps, agree = [], [], [], []
    for j in range(n_cols):
        s = sq[j] if j < n else su[j - n]
        pairs = []
        for r in rel_steps:
            h = r * s
            d1 = column(j, h)
            d2 = None if d1 is None else column(j, h / 2)
            if d2 is not None:
                pairs.append((h, d1, d2))
        # A pair of exactly-zero differences next to non-zero ones means the step fell below
        # the map's resolution (quantised output), not a perfect agreement: skip such pairs.
        nonzero = [p for p in pairs if np.any(p[1] != 0.0) or np.any(p[2] != 0.0)]
        if nonzero:
            pairs = nonzero
        best = None
        for h, d1, d2 in pairs:
            n2 = float(np.linalg.norm(d2))
            a = float(np.linalg.norm(d1 - d2)) / n2 if n2 > 0 else (0.0 if not nonzero else np.inf)
            if best is None or a < best[0]:
                best = (a, d2, (4 * d2 - d1) / 3, h / 2)
        if best is None:
            what = f"q[{j}]" if j < n else f"u[{j - n}]"
            raise ConvergenceError(
                f"linearize: the map falls for every trial step in {what}; is (q*, u*) a gait?"
            )
        agree.append(best[0])
        cols.append(best[1])
        rich.append(best[2])
        steps.append(best[3])
    D = np.column_stack(cols).reshape(n, n_cols)
    R = np.column_stack(rich).reshape(n, n_cols)
    worst = float(max(agree))
    if tol is not None and worst > tol:
        raise ConvergenceError(
            f"linearize: finite differences with two step sizes agree only to {worst:.2g} "
            f"relative (tol {tol:g}); the map is too noisy (tighten the integrator) or not smooth"
        )
    return Linearization(
        Phi=D[:, :n],
        Gamma=D[:, n:],
        q_star=q,
        u_star=u,
        steps=np.array(steps),
        agreement=worst,
        column_agreement=np.array(agree),
        richardson_Phi=R[:, :n],
        richardson_Gamma=R[:, n:],
    )


def spectral_radius(A: np.ndarray) -> float:
    """Spectral radius ``max |λ(A)|`` of a square matrix.

    Parameters
    ----------
    A : (n, n) array_like
        Square matrix, e.g. a return-map Jacobian Φ (a scalar is read as 1 × 1).

    Returns
    -------
    float
        Largest eigenvalue modulus ≥ 0; the fixed point of δq⁺ = A δq is asymptotically
        stable when it is < 1.

    Examples
    --------
    >>> round(spectral_radius(np.array([[0.0, 2.0], [-2.0, 0.0]])), 12)
    2.0
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    return float(np.max(np.abs(np.linalg.eigvals(A))))


# --------------------------------------------------------------------------------------------
# Stability limits and weights (the chapter's procedure for Q)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class StabilityLimits:
    """Largest perturbation of each section component that does not make the system fail.

    Attributes
    ----------
    limits : ndarray
        q_f per component: min over the signs searched (units of ``state_names``).
    positive, negative : ndarray
        The limit for +δ and −δ perturbations (``inf`` when none up to ``max_perturbation``
        fails; ``nan`` for a sign not searched).
    state_names : tuple of str
    n_steps : int
        Steps each trial was run for.
    """

    limits: np.ndarray
    positive: np.ndarray
    negative: np.ndarray
    state_names: tuple[str, ...]
    n_steps: int

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame(
            {
                "state": list(self.state_names),
                "limit": self.limits,
                "limit_positive": self.positive,
                "limit_negative": self.negative,
            }
        )

    def summary(self) -> dict:
        return {f"limit_{n}": float(v) for n, v in zip(self.state_names, self.limits, strict=True)}


def _survives(pmap: ReturnMap, q0: np.ndarray, controller: Controller, n_steps: int) -> bool:
    q = q0
    for k in range(n_steps):
        q = _step(pmap, q, _u_vec(controller(q, k)))
        if q is None:
            return False
    return True


def stability_limits(
    pmap: ReturnMap,
    q_star: np.ndarray | Sequence[float],
    u_star: float | np.ndarray,
    *,
    controller: Controller | None = None,
    n_steps: int = 20,
    initial: np.ndarray | float | None = None,
    max_perturbation: np.ndarray | float | None = None,
    rtol: float = 1e-3,
    signs: Sequence[int] = (1, -1),
) -> StabilityLimits:
    """The chapter's step 1 for Q: the largest perturbation of each q_i that does not fall.

    For each component i and sign s, q* + s·δ·e_i is run for ``n_steps`` steps (open loop at u*
    unless a ``controller`` is given); δ is doubled from ``initial`` until the run fails, then
    bisected to relative width ``rtol``. The search assumes the failing set along the axis is
    "everything beyond a threshold"; it returns the first threshold found.

    Parameters
    ----------
    pmap : ReturnMap
    q_star, u_star :
        Fixed point and input.
    controller : Controller, optional
        Per-step controller used during the trials (default: constant u*).
    n_steps : int
        Steps a trial must survive.
    initial : array or float, optional
        First trial δ per component (default 1e-3 × scale of q*).
    max_perturbation : array or float, optional
        Largest δ tried per component (default 1e3 × scale); reported as ``inf`` if it survives.
    rtol : float
        Relative width of the final bracket.
    signs : sequence of {1, -1}
        Perturbation signs searched.

    Examples
    --------
    >>> import numpy as np
    >>> m = LinearReturnMap(np.diag([0.5, 0.5]), np.zeros(2), fall_radius=[0.2, 0.4])
    >>> lim = stability_limits(m, m.q_star, 0.0, n_steps=5, rtol=1e-6)
    >>> np.round(lim.limits, 4)   # 0.5·δ must stay within the radius
    array([0.4, 0.8])
    """
    q = _q_vec("q_star", q_star)
    u = _u_vec(u_star)
    n = q.size
    check_int("n_steps", n_steps, 1)
    check_positive("rtol", rtol)
    if not signs or any(s not in (1, -1) for s in signs):
        raise ParameterError(f"signs must be a non-empty subset of (1, -1), got {signs!r}")
    sc = _scales(q, None, "scale")
    init = (
        1e-3 * sc
        if initial is None
        else np.broadcast_to(np.asarray(initial, dtype=float), (n,)).copy()
    )
    top = (
        1e3 * sc
        if max_perturbation is None
        else np.broadcast_to(np.asarray(max_perturbation, dtype=float), (n,)).copy()
    )
    if np.any(init <= 0) or np.any(top < init):
        raise ParameterError("need 0 < initial ≤ max_perturbation for every component")
    ctrl = controller if controller is not None else OpenLoop(u)
    if not _survives(pmap, q, ctrl, n_steps):
        raise ConvergenceError("stability_limits: the unperturbed fixed point already fails")

    out = {1: np.full(n, np.nan), -1: np.full(n, np.nan)}
    for i in range(n):
        for s in signs:
            e = np.zeros(n)
            e[i] = s

            def ok(d: float, e: np.ndarray = e) -> bool:
                return _survives(pmap, q + d * e, ctrl, n_steps)

            lo, hi = 0.0, float(init[i])
            while ok(hi):
                lo = hi
                if hi >= top[i]:
                    hi = math.inf
                    break
                hi = min(2.0 * hi, float(top[i]))
            if math.isinf(hi):
                out[s][i] = math.inf
                continue
            while hi - lo > rtol * hi:
                mid = 0.5 * (lo + hi)
                if ok(mid):
                    lo = mid
                else:
                    hi = mid
            out[s][i] = lo
    limits = np.fmin(out[1], out[-1])
    names = tuple(getattr(pmap, "state_names", ())) or tuple(f"q{i + 1}" for i in range(n))
    return StabilityLimits(
        limits=limits, positive=out[1], negative=out[-1], state_names=names, n_steps=n_steps
    )


def weights_from_limits(limits: StabilityLimits | np.ndarray | Sequence[float]) -> np.ndarray:
    """The chapter's step 2: Q = diag(1/q_1f², …, 1/q_nf²).

    Parameters
    ----------
    limits : StabilityLimits or (n,) array_like
        Stability limits q_if > 0 of the section components (in the state's units; ``inf``
        gives weight 0), e.g. the result of :func:`stability_limits`.

    Returns
    -------
    (n, n) ndarray
        Diagonal state weight Q for :func:`dlqr`.

    Examples
    --------
    >>> [f"{w:.3g}" for w in np.diag(weights_from_limits([1.71e-3, 1.02e-2, 0.107]))]
    ['3.42e+05', '9.61e+03', '87.3']
    """
    q_f = limits.limits if isinstance(limits, StabilityLimits) else np.asarray(limits, float)
    q_f = np.atleast_1d(q_f)
    if np.any(~(q_f > 0)):
        raise ParameterError(f"stability limits must be > 0 (or inf), got {q_f}")
    return np.diag(1.0 / q_f**2)


# --------------------------------------------------------------------------------------------
# LQR
# --------------------------------------------------------------------------------------------
def dlqr(
    Phi: np.ndarray, Gamma: np.ndarray, Q: np.ndarray, r: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete LQR for δq⁺ = Φ δq + Γ δu, J = Σ δqᵀQδq + δuᵀ r δu (chapter Eq. 8.4).

    A thin, validated wrapper of ``control.dlqr(Phi, Gamma, Q, R, method="scipy")``.

    Parameters
    ----------
    Phi : (n, n) array
    Gamma : (n, m) or (n,) array
    Q : (n, n) array
        Symmetric positive semi-definite state weight.
    r : float or (m, m) array
        Input weight (positive definite).

    Returns
    -------
    K : (m, n) ndarray
        Gain for δu = −K δq (the chapter's F is −K).
    S : (n, n) ndarray
        Stabilising solution of the discrete algebraic Riccati equation.
    E : ndarray
        Closed-loop eigenvalues, eig(Φ − ΓK).

    Examples
    --------
    >>> K, S, E = dlqr(np.array([[2.0]]), np.array([[1.0]]), np.array([[1.0]]), 1.0)
    >>> round(float(K[0, 0]), 6)   # scalar DARE: s = 2 + √5, K = 2s/(1+s)
    1.618034
    """
    import control

    Phi = np.atleast_2d(np.asarray(Phi, dtype=float))
    n = Phi.shape[0]
    if Phi.shape != (n, n) or not np.all(np.isfinite(Phi)):
        raise DataError(f"Phi must be a finite square matrix, got shape {Phi.shape}")
    Gamma = np.asarray(Gamma, dtype=float)
    Gamma = Gamma.reshape(n, -1) if Gamma.ndim <= 1 else Gamma
    if Gamma.shape[0] != n or not np.all(np.isfinite(Gamma)):
        raise DataError(f"Gamma must have {n} rows, got shape {Gamma.shape}")
    m = Gamma.shape[1]
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    if Q.shape != (n, n) or not np.all(np.isfinite(Q)):
        raise DataError(f"Q must be a finite {n}×{n} matrix, got shape {Q.shape}")
    if not np.allclose(Q, Q.T, rtol=1e-12, atol=0) or np.min(np.linalg.eigvalsh(Q)) < -1e-12 * max(
        1.0, float(np.max(np.abs(Q)))
    ):
        raise ParameterError("Q must be symmetric positive semi-definite")
    R = np.atleast_2d(np.asarray(r, dtype=float))
    if R.size == 1 and m > 1:
        R = R[0, 0] * np.eye(m)
    if R.shape != (m, m) or not np.all(np.isfinite(R)):
        raise DataError(f"r must be a scalar or a {m}×{m} matrix, got shape {R.shape}")
    if not np.allclose(R, R.T) or np.min(np.linalg.eigvalsh(R)) <= 0:
        raise ParameterError(f"r must be positive definite, got {r!r}")
    try:
        K, S, E = control.dlqr(Phi, Gamma, Q, R, method="scipy")
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise ConvergenceError(
            f"dlqr: the Riccati equation has no stabilising solution ({exc}); "
            "is (Phi, Gamma) stabilisable?"
        ) from exc
    return np.asarray(K), np.asarray(S), np.asarray(E)


# --------------------------------------------------------------------------------------------
# Controllers, disturbances, simulation
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class OpenLoop:
    """Constant control parameter u* every step (the open-loop gait).

    Examples
    --------
    >>> OpenLoop(2.5)(np.zeros(3), 0)
    array([2.5])
    """

    u_star: np.ndarray | float

    def __call__(self, q: np.ndarray, k: int) -> np.ndarray:
        return _u_vec(self.u_star).copy()

    def many(self, Q: np.ndarray, k: int) -> np.ndarray:
        """u* for every row of ``Q`` (n, dim): shape (n, m).

        Examples
        --------
        >>> OpenLoop(2.5).many(np.zeros((2, 3)), 0)
        array([[2.5],
               [2.5]])
        """
        return np.tile(_u_vec(self.u_star), (np.shape(Q)[0], 1))


@dataclass(frozen=True, slots=True, kw_only=True)
class LinearFeedback:
    """Per-step state feedback u_k = sat(u* − K (q_k − q*)) (δu = −K δq, chapter §8.4.2.2).

    The control parameter is recomputed once per step from the state on the section and held
    for that step. ``u_min``/``u_max`` saturate it (e.g. the electrolysis limit for a voltage).

    Parameters
    ----------
    K : (m, n) array
        Gain (from :func:`dlqr`).
    q_star : (n,) array
    u_star : float or (m,) array
    u_min, u_max : float or array, optional
        Saturation limits (units of u).

    Examples
    --------
    >>> c = LinearFeedback(K=[[10.0, 0.0]], q_star=[0.0, 0.0], u_star=2.5, u_min=0.0, u_max=3.0)
    >>> c(np.array([0.01, 0.0]), 0), c(np.array([-0.1, 0.0]), 0)
    (array([2.4]), array([3.]))
    """

    K: np.ndarray
    q_star: np.ndarray
    u_star: np.ndarray | float
    u_min: np.ndarray | float | None = None
    u_max: np.ndarray | float | None = None

    def __post_init__(self) -> None:
        K = np.atleast_2d(np.asarray(self.K, dtype=float))
        q = _q_vec("q_star", self.q_star, K.shape[1])
        u = _u_vec(self.u_star)
        if u.size != K.shape[0]:
            raise DataError(f"K has {K.shape[0]} rows but u_star has {u.size} entries")
        if (
            self.u_min is not None
            and self.u_max is not None
            and np.any(np.asarray(self.u_min) > np.asarray(self.u_max))
        ):
            raise ParameterError(f"u_min = {self.u_min} must be ≤ u_max = {self.u_max}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "q_star", q)
        object.__setattr__(self, "u_star", u)

    def __call__(self, q: np.ndarray, k: int) -> np.ndarray:
        return self.many(np.asarray(q, dtype=float)[None, :], k)[0]

    def many(self, Q: np.ndarray, k: int) -> np.ndarray:
        """The feedback for every row of ``Q`` (n, n_state): shape (n, m), row for row
        equal to :meth:`__call__`.

        Examples
        --------
        >>> c = LinearFeedback(K=[[10.0, 0.0]], q_star=[0.0, 0.0], u_star=2.5, u_max=3.0)
        >>> c.many(np.array([[0.01, 0.0], [-0.1, 0.0]]), 0)
        array([[2.4],
               [3. ]])
        """
        D = np.asarray(Q, dtype=float) - self.q_star
        # Σ_j K[:, j] δq_j summed in a fixed order: every row rounds as a single call does
        KD = np.zeros((D.shape[0], self.K.shape[0]))
        for j in range(D.shape[1]):
            KD += D[:, j, None] * self.K[None, :, j]
        U = self.u_star - KD
        if self.u_min is not None or self.u_max is not None:
            U = np.clip(U, self.u_min, self.u_max)
        return U


@dataclass(frozen=True, slots=True, kw_only=True)
class Push:
    """An impulsive disturbance: ``dq`` is added to the section state after step ``at_step``.

    ``at_step = 0`` perturbs the initial state before the first step.

    Examples
    --------
    >>> Push(at_step=5, dq=[0.0, 0.01, 0.0]).dq
    array([0.  , 0.01, 0.  ])
    """

    at_step: int
    dq: np.ndarray

    def __post_init__(self) -> None:
        check_int("at_step", self.at_step, 0)
        object.__setattr__(self, "dq", _q_vec("dq", self.dq))


@dataclass(frozen=True, slots=True, kw_only=True)
class Trajectory:
    """A run of the return map under a controller.

    Attributes
    ----------
    q : (k+1, n) ndarray
        States on the section, q_0 … q_k (k ≤ n_steps; fewer if it fell or stopped early).
    u : (k, m) ndarray
        Control parameter applied at each step.
    dq_norm : (k+1,) ndarray
        ‖q_k − q*‖₂.
    fell : bool
        True if the map failed.
    fell_at_step : int
        Index k of the step that failed (q_k was the last state), or −1 if none did.
    state_names : tuple of str
        Names of the state components (the map's ``state_names``, else ``q1``, ``q2``, …).
    q_star : (n,) ndarray
        Reference state q* the deviations ``dq_norm`` are measured from.
    """

    q: np.ndarray
    u: np.ndarray
    dq_norm: np.ndarray
    fell: bool
    fell_at_step: int
    state_names: tuple[str, ...]
    q_star: np.ndarray

    def steps_to_converge(self, tol: float = 1e-3) -> int | None:
        """First step k from which ‖δq‖₂ < tol for the rest of the run (None if never/fell)."""
        if self.fell:
            return None
        bad = np.nonzero(self.dq_norm >= tol)[0]
        if bad.size == 0:
            return 0
        k = int(bad[-1]) + 1
        return k if k < self.dq_norm.size else None

    def to_pandas(self):
        import pandas as pd

        d = {"step": np.arange(self.q.shape[0])}
        for i, nme in enumerate(self.state_names):
            d[nme] = self.q[:, i]
            d[f"d_{nme}"] = self.q[:, i] - self.q_star[i]
        d["dq_norm"] = self.dq_norm
        for j in range(self.u.shape[1]):
            col = np.full(self.q.shape[0], np.nan)
            col[: self.u.shape[0]] = self.u[:, j]
            d["u" if self.u.shape[1] == 1 else f"u{j}"] = col
        return pd.DataFrame(d)

    def summary(self, tol: float = 1e-3) -> dict:
        s = self.steps_to_converge(tol)
        return {
            "n_steps": int(self.u.shape[0]),
            "fell": self.fell,
            "fell_at_step": self.fell_at_step,
            "final_dq_norm": float(self.dq_norm[-1]),
            "steps_to_converge": -1 if s is None else s,
        }

    def plot(self, ax=None):
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        ax.semilogy(np.arange(self.dq_norm.size), np.maximum(self.dq_norm, 1e-16), "o-")
        ax.set_xlabel("step k")
        ax.set_ylabel("‖δq_k‖")
        return ax


def simulate(
    pmap: ReturnMap,
    controller: Controller,
    q0: np.ndarray | Sequence[float],
    n_steps: int,
    *,
    q_star: np.ndarray | Sequence[float] | None = None,
    pushes: Sequence[Push] = (),
    stop_tol: float | None = None,
    components: Sequence[int] | None = None,
) -> Trajectory:
    """Iterate q_{k+1} = P(q_k, controller(q_k, k)) with optional pushes.

    Disturbances: an initial deviation is ``q0 ≠ q*``; an impulsive push is a :class:`Push`;
    a slope change or a parameter mismatch is a *different map* passed here (constructed with
    the changed slope / parameters) while the controller was designed on the nominal one.

    Parameters
    ----------
    pmap : ReturnMap
        The "true" plant.
    controller : Controller
        E.g. :class:`OpenLoop` or :class:`LinearFeedback`.
    q0 : array
        Initial section state.
    n_steps : int
        Steps to run.
    q_star : array, optional
        Reference for ‖δq‖ (default: the controller's ``q_star`` if it has one, else q0).
    pushes : sequence of Push
    stop_tol : float, optional
        Stop early once ‖δq‖₂ < stop_tol (after the last push).
    components : sequence of int, optional
        Components entering ‖δq‖ (default all), e.g. the mechanical part of a walker's state.

    Examples
    --------
    >>> m = LinearReturnMap(np.array([[0.5]]), np.array([[1.0]]))
    >>> tr = simulate(m, OpenLoop(0.0), [1.0], 10, q_star=[0.0])
    >>> tr.steps_to_converge(1e-2)   # 0.5**7 < 1e-2
    7
    """
    q = _q_vec("q0", q0)
    check_int("n_steps", n_steps, 0)
    if q_star is None:
        q_star = getattr(controller, "q_star", None)
    qs = q.copy() if q_star is None else _q_vec("q_star", q_star, q.size)
    push_at: dict[int, np.ndarray] = {}
    for p in pushes:
        if p.dq.size != q.size:
            raise DataError(f"push dq has {p.dq.size} entries, the state has {q.size}")
        push_at[p.at_step] = push_at.get(p.at_step, 0.0) + p.dq
    last_push = max(push_at, default=-1)
    sel = np.arange(q.size) if components is None else np.asarray(components, dtype=int)
    if sel.size == 0 or np.any(sel < 0) or np.any(sel >= q.size):
        raise ParameterError(
            f"components must index the {q.size} state components, got {components!r}"
        )
    if 0 in push_at:
        q = q + push_at[0]
    qs_list, us = [q], []
    fell, fell_at = False, -1
    for k in range(n_steps):
        u = _u_vec(controller(q, k))
        qn = _step(pmap, q, u)
        us.append(u)
        if qn is None:
            fell, fell_at = True, k
            break
        if (k + 1) in push_at:
            qn = qn + push_at[k + 1]
        q = qn
        qs_list.append(q)
        if stop_tol is not None and k + 1 > last_push and np.linalg.norm((q - qs)[sel]) < stop_tol:
            break
    Q = np.array(qs_list)
    U = np.array(us).reshape(len(us), -1) if us else np.zeros((0, 1))
    names = tuple(getattr(pmap, "state_names", ())) or tuple(f"q{i + 1}" for i in range(q.size))
    return Trajectory(
        q=Q,
        u=U,
        dq_norm=np.linalg.norm((Q - qs)[:, sel], axis=1),
        fell=fell,
        fell_at_step=fell_at,
        state_names=names,
        q_star=qs,
    )


# --------------------------------------------------------------------------------------------
# Basin of attraction
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class Basin:
    """Which perturbations on a 2-D slice of the section converge back to the fixed point.

    Attributes
    ----------
    axis_i, axis_j : ndarray
        Perturbation values δq_i, δq_j of the grid (units of the state).
    converged : (n_i, n_j) bool ndarray
        True where the run ends with ‖δq‖₂ < tol without failing.
    fell : (n_i, n_j) bool ndarray
        True where the map failed.
    steps : (n_i, n_j) int ndarray
        Steps until convergence (−1 if not converged).
    area : float
        Converged fraction × slice rectangle area [units_i × units_j].
    fraction : float
        Converged fraction of the grid.
    slice : tuple of int
    state_names : tuple of str
    """

    axis_i: np.ndarray
    axis_j: np.ndarray
    converged: np.ndarray
    fell: np.ndarray
    steps: np.ndarray
    area: float
    fraction: float
    slice: tuple[int, int]
    state_names: tuple[str, ...]

    def to_pandas(self):
        import pandas as pd

        I, J = np.meshgrid(self.axis_i, self.axis_j, indexing="ij")
        ni, nj = (self.state_names[k] for k in self.slice)
        return pd.DataFrame(
            {
                f"d_{ni}": I.ravel(),
                f"d_{nj}": J.ravel(),
                "converged": self.converged.ravel(),
                "fell": self.fell.ravel(),
                "steps_to_converge": self.steps.ravel(),
            }
        )

    def summary(self) -> dict:
        return {
            "area": self.area,
            "fraction": self.fraction,
            "n_points": int(self.converged.size),
            "n_fell": int(self.fell.sum()),
        }

    def plot(self, ax=None, **kw):
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        from matplotlib.colors import ListedColormap

        # colour-blind safe (Okabe–Ito): falls vermillion, neither light grey, converges blue
        cmap = ListedColormap(["#D55E00", "#DDDDDD", "#0072B2"])
        code = np.where(self.converged, 2, np.where(self.fell, 0, 1))
        ax.pcolormesh(
            self.axis_j, self.axis_i, code, shading="nearest", vmin=0, vmax=2, cmap=cmap, **kw
        )
        ni, nj = (self.state_names[k] for k in self.slice)
        ax.set_xlabel(f"δ {nj}")
        ax.set_ylabel(f"δ {ni}")
        return ax


def _basin_point(args: tuple) -> tuple[bool, bool, int]:
    pmap, controller, q0, q_star, n_steps, tol, comps = args
    tr = simulate(pmap, controller, q0, n_steps, q_star=q_star, stop_tol=tol, components=comps)
    s = tr.steps_to_converge(tol)
    return (s is not None and tr.dq_norm[-1] < tol, tr.fell, -1 if s is None else s)


def _controls(controller: Controller, Q: np.ndarray, k: int) -> np.ndarray:
    """The inputs (n, m) of ``controller`` at step ``k`` for every row of ``Q``."""
    many = getattr(controller, "many", None)
    if many is None:
        return np.array([_u_vec(controller(q, k)) for q in Q])
    U = np.asarray(many(Q, k), dtype=float).reshape(Q.shape[0], -1)
    if not np.all(np.isfinite(U)):
        raise ParameterError("the controller returned a non-finite input")
    return U


def _batch_runs(
    pmap: ReturnMap,
    controller: Controller,
    Q0: np.ndarray,
    q_star: np.ndarray,
    n_steps: int,
    tol: float,
    comps: Sequence[int] | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_basin_point` for many starts at once with the map's ``step_many``.

    The same rules as :func:`simulate` with ``stop_tol``: a start stops once ‖δq‖₂ < tol
    after a step; its step count is the first step from which ‖δq‖ stays below tol.
    """
    sel = np.arange(q_star.size) if comps is None else np.asarray(comps, dtype=int)
    n = Q0.shape[0]
    conv = np.zeros(n, bool)
    fell = np.zeros(n, bool)
    steps = np.full(n, -1, dtype=int)
    last_bad = np.where(np.linalg.norm((Q0 - q_star)[:, sel], axis=1) >= tol, 0, -1)
    Q = Q0.copy()
    active = np.arange(n)
    for k in range(n_steps):
        if active.size == 0:
            break
        U = _controls(controller, Q[active], k)
        nxt, f = pmap.step_many(Q[active], U)
        nxt = np.asarray(nxt, dtype=float)
        f = np.asarray(f, dtype=bool) | ~np.all(np.isfinite(nxt), axis=1)
        fell[active[f]] = True
        ok = active[~f]
        Q[ok] = nxt[~f]
        d = np.linalg.norm((Q[ok] - q_star)[:, sel], axis=1)
        last_bad[ok[d >= tol]] = k + 1
        done = ok[d < tol]
        conv[done] = True
        active = ok[d >= tol]
    ok = conv & ~fell
    steps[ok] = last_bad[ok] + 1
    return ok, fell, np.where(ok, steps, -1)


class _BasinRows:
    """The point function of a basin for the sweep engine: one grid row per point.

    A point is one row ``row`` (perturbation ``d_i`` of component ``slice_i``) of the grid; the
    function runs all ``n_j`` starts of that row (with the map's batch ``step_many`` when it
    has one) and returns them as strings of 0/1 and comma-separated step counts, so that a
    store keeps whole rows and a resumed run recomputes only missing rows. The fixed
    parameters of the basin (slice, row length, half width, steps, tolerance) are part of the
    point so that a store is not silently reused for another basin.
    """

    def __init__(
        self,
        pmap: ReturnMap,
        controller: Controller,
        q_star: np.ndarray,
        ij: tuple[int, int],
        axis_j: np.ndarray,
        n_steps: int,
        tol: float,
        comps: Sequence[int] | None,
    ) -> None:
        self.pmap, self.controller, self.q_star = pmap, controller, q_star
        self.ij, self.axis_j, self.n_steps, self.tol, self.comps = ij, axis_j, n_steps, tol, comps
        self.__qualname__ = "basin_rows"  # a stable name for the result store

    def fixed(self) -> dict:
        return {
            "slice_i": int(self.ij[0]),
            "slice_j": int(self.ij[1]),
            "n_j": int(self.axis_j.size),
            "half_width_j": float(self.axis_j[-1]),
            "n_steps": int(self.n_steps),
            "tol": float(self.tol),
        }

    def evaluate(self, d_i: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        i, j = self.ij
        Q0 = np.tile(self.q_star, (self.axis_j.size, 1))
        Q0[:, i] += d_i
        Q0[:, j] += self.axis_j
        if hasattr(self.pmap, "step_many"):
            return _batch_runs(
                self.pmap, self.controller, Q0, self.q_star, self.n_steps, self.tol, self.comps
            )
        res = [
            _basin_point(
                (self.pmap, self.controller, q0, self.q_star, self.n_steps, self.tol, self.comps)
            )
            for q0 in Q0
        ]
        c = np.array([r[0] for r in res], dtype=bool)
        f = np.array([r[1] for r in res], dtype=bool)
        st = np.array([r[2] if r[0] else -1 for r in res], dtype=int)
        return c, f, st

    def __call__(
        self,
        row: int,
        d_i: float,
        slice_i: int,
        slice_j: int,
        n_j: int,
        half_width_j: float,
        n_steps: int,
        tol: float,
    ) -> dict:
        given = {
            "slice_i": slice_i,
            "slice_j": slice_j,
            "n_j": n_j,
            "half_width_j": half_width_j,
            "n_steps": n_steps,
            "tol": tol,
        }
        own = self.fixed()
        if any(own[k] != v for k, v in given.items()):
            raise ParameterError(f"basin row {row}: point {given} is not this basin's")
        c, f, st = self.evaluate(float(d_i))
        return {
            "converged": "".join("1" if x else "0" for x in c),
            "fell": "".join("1" if x else "0" for x in f),
            "steps": ",".join(str(int(x)) for x in st),
        }


def _rows_through_sweep(
    rows: _BasinRows,
    axis_i: np.ndarray,
    *,
    executor: str | None,
    workers: int | None,
    scheduler: str | None,
    store: str | None,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Evaluate the rows of a basin with :func:`ipmc.sweep.run_sweep` (one point per row)."""
    import tempfile
    from pathlib import Path

    from ipmc.sweep import Grid, load_results, run_sweep

    grid = Grid(
        zipped=[{"row": list(range(axis_i.size)), "d_i": [float(x) for x in axis_i]}],
        fixed=rows.fixed(),
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(store) if store is not None else Path(tmp) / "basin.sqlite"
        run_sweep(rows, grid, store=path, executor=executor, workers=workers, scheduler=scheduler)
        df = load_results(path)
    if "status" in df and not (df["status"] == "ok").all():
        bad = df[df["status"] != "ok"].iloc[0]
        raise ConvergenceError(f"basin: grid row {bad['row']} failed: {bad['error']}")
    fixed = rows.fixed()
    for k, v in fixed.items():
        df = df[df[k] == v]
    by_row = {
        int(r): (c, f, s)
        for r, c, f, s in zip(df["row"], df["converged"], df["fell"], df["steps"], strict=True)
    }
    out = []
    for r in range(axis_i.size):
        if r not in by_row:
            raise ConvergenceError(f"basin: row {r} has no result in the store (see its errors)")
        c, f, s = by_row[r]
        out.append(
            (
                np.array([ch == "1" for ch in c], dtype=bool),
                np.array([ch == "1" for ch in f], dtype=bool),
                np.array([int(x) for x in s.split(",")], dtype=int),
            )
        )
    return out


def _evaluate_rows(
    rows: _BasinRows,
    axis_i: np.ndarray,
    *,
    executor: str | None,
    workers: int | None,
    scheduler: str | None,
    store: str | None,
) -> list:
    """Every grid row of a basin: through the sweep engine when an executor, a store, a
    scheduler or more than one worker is asked for, else one after another in this process."""
    if executor is not None or store is not None or scheduler is not None or (workers or 0) > 1:
        if executor is None and scheduler is None:
            executor = "processes" if (workers or 0) > 1 else "serial"
        return _rows_through_sweep(
            rows, axis_i, executor=executor, workers=workers, scheduler=scheduler, store=store
        )
    return [rows.evaluate(float(di)) for di in axis_i]


def _basin_result(
    pmap: ReturnMap,
    conv: np.ndarray,
    fell: np.ndarray,
    steps: np.ndarray,
    axes: tuple[np.ndarray, np.ndarray],
    hw: Sequence[float],
    ij: tuple[int, int],
    n: int,
) -> Basin:
    """The :class:`Basin` of a grid's tables (area in the slice's state units; ``n`` states)."""
    frac = float(conv.mean())
    names = tuple(getattr(pmap, "state_names", ())) or tuple(f"q{k + 1}" for k in range(n))
    return Basin(
        axis_i=axes[0],
        axis_j=axes[1],
        converged=conv,
        fell=fell,
        steps=steps,
        area=frac * (2 * hw[0]) * (2 * hw[1]),
        fraction=frac,
        slice=ij,
        state_names=names,
    )


def _slice_grid(
    qs: np.ndarray,
    slice: tuple[int, int],  # noqa: A002 - the public argument's name
    grid: tuple[int, int],
    half_width: Sequence[float] | None,
) -> tuple[int, int, int, int, list[float]]:
    """Check a basin slice and its grid: (i, j, points along i, points along j, half widths).

    One check for :func:`basin` and :func:`controllable_basin`; the default half width is
    half of ``|q*|`` along each axis (0.1 where that component is 0).
    """
    n = qs.size
    i, j = (int(v) for v in slice)
    if not (0 <= i < n and 0 <= j < n and i != j):
        raise ParameterError(
            f"slice must name two different components in [0, {n - 1}], got {slice!r}"
        )
    gi = check_int("grid[0]", grid[0], 1)
    gj = check_int("grid[1]", grid[1], 1)
    if half_width is None:
        hw = [0.5 * abs(qs[i]) or 0.1, 0.5 * abs(qs[j]) or 0.1]
    else:
        hw = [
            check_positive("half_width[0]", half_width[0]),
            check_positive("half_width[1]", half_width[1]),
        ]
    return i, j, gi, gj, hw


def basin(
    pmap: ReturnMap,
    controller: Controller,
    slice: tuple[int, int] = (0, 1),  # noqa: A002 - the issue's name
    grid: tuple[int, int] = (21, 21),
    *,
    q_star: np.ndarray | Sequence[float] | None = None,
    half_width: Sequence[float] | None = None,
    n_steps: int = 30,
    tol: float = 1e-3,
    workers: int | None = None,
    scheduler: str | None = None,
    map_fn: Callable | None = None,
    components: Sequence[int] | None = None,
    executor: str | None = None,
    store: str | None = None,
) -> Basin:
    """Basin of attraction on the 2-D slice (δq_i, δq_j) of the section (chapter's future work).

    Every grid point q* + δq_i e_i + δq_j e_j is run under ``controller`` for up to ``n_steps``
    steps (stopping once ‖δq‖₂ < ``tol``); it belongs to the basin when it converges without
    failing. The other components start at q*.

    Parameters
    ----------
    pmap : ReturnMap
    controller : Controller
    slice : (int, int)
        The two section components spanning the slice.
    grid : (int, int)
        Grid points along i and j.
    q_star : array, optional
        Fixed point (default: ``controller.q_star``).
    half_width : (float, float), optional
        The slice spans ±half_width (default: 0.5 × ``|q*|`` per component, or 0.1 if zero).
    n_steps : int
        Steps allowed to converge.
    tol : float
        Convergence threshold on ‖δq‖₂.
    workers : int, optional
        Worker processes of the sweep engine's executor (see ``executor``); giving
        ``workers`` > 1 alone selects ``executor="processes"``.
    scheduler : str, optional
        Dask scheduler address (``tcp://host:port``): the sweep engine's Dask executor.
    map_fn : callable, optional
        Deprecated: ``map_fn(func, iterable) -> iterable`` evaluating the points one by one;
        use ``executor``.
    components : sequence of int, optional
        Components entering ‖δq‖ (default all).
    executor : {"serial", "processes", "dask"}, optional
        Evaluate the grid with :func:`ipmc.sweep.run_sweep`, one point per grid row (a zipped
        :class:`~ipmc.sweep.Grid` of row index and δq_i); each row runs its starts with the
        map's batch ``step_many(states, inputs) -> (next_states, fell)`` when it has one.
        Default: rows evaluated here without a store, unless ``workers``, ``scheduler`` or
        ``store`` is given. The map and controller must be picklable for processes / Dask.
    store : str, optional
        Result store (SQLite) of the sweep: a rerun with the same arguments recomputes only
        the missing rows (resume). Default: a temporary store. A store belongs to one basin
        (its slice, row length, half width, steps and tolerance are checked, the map and the
        controller are not).

    Notes
    -----
    Every path evaluates the same row function, so the tables are equal point for point
    whatever the executor.

    Examples
    --------
    >>> m = LinearReturnMap(np.diag([0.5, 0.5]), np.zeros(2), fall_radius=1.0)
    >>> b = basin(m, OpenLoop(0.0), (0, 1), (5, 5), q_star=[0, 0], half_width=(3, 3))
    >>> b.fraction, b.area   # |δ| ≤ 2 converges: 3×3 of the 5×5 points
    (0.36, 12.96)
    """
    if q_star is None:
        q_star = getattr(controller, "q_star", None)
        if q_star is None:
            raise ParameterError("basin needs q_star (the controller does not carry one)")
    qs = _q_vec("q_star", q_star)
    n = qs.size
    i, j, gi, gj, hw = _slice_grid(qs, slice, grid, half_width)
    check_int("n_steps", n_steps, 1)
    check_positive("tol", tol)
    ai = np.linspace(-hw[0], hw[0], gi)
    aj = np.linspace(-hw[1], hw[1], gj)
    comps = None if components is None else tuple(int(c) for c in components)
    rows = _BasinRows(pmap, controller, qs, (i, j), aj, n_steps, tol, comps)
    if map_fn is not None:
        import warnings

        warnings.warn(
            "basin(map_fn=...) is deprecated; use executor='processes' or 'dask'",
            DeprecationWarning,
            stacklevel=2,
        )
        jobs = []
        for di in ai:
            for dj in aj:
                q0 = qs.copy()
                q0[i] += di
                q0[j] += dj
                jobs.append((pmap, controller, q0, qs, n_steps, tol, comps))
        res = list(map_fn(_basin_point, jobs))
        conv = np.array([r[0] for r in res], dtype=bool).reshape(gi, gj)
        fell = np.array([r[1] for r in res], dtype=bool).reshape(gi, gj)
        steps = np.array([r[2] if r[0] else -1 for r in res], dtype=int).reshape(gi, gj)
    else:
        out = _evaluate_rows(
            rows, ai, executor=executor, workers=workers, scheduler=scheduler, store=store
        )
        conv = np.array([o[0] for o in out], dtype=bool).reshape(gi, gj)
        fell = np.array([o[1] for o in out], dtype=bool).reshape(gi, gj)
        steps = np.array([o[2] for o in out], dtype=int).reshape(gi, gj)
    return _basin_result(pmap, conv, fell, steps, (ai, aj), hw, (i, j), n)


# --------------------------------------------------------------------------------------------
# Controllers that respect their validity; the controllable basin
# --------------------------------------------------------------------------------------------
def _lyapunov(S: np.ndarray, dq: np.ndarray) -> float:
    return float(dq @ S @ dq)


@dataclass(frozen=True, slots=True, kw_only=True)
class GatedFeedback:
    """LQR inside its validated region, open loop outside (a gated linear law).

    u_k = feedback(q_k) when V(δq_k) = δq_kᵀ S δq_k ≤ ``level``, else u*; S is the closed
    loop's Lyapunov matrix (the DARE solution of :func:`dlqr`) and ``level`` the largest
    sublevel set on which sampled closed-loop runs of the nonlinear map neither fall nor
    saturate (see :func:`gate_feedback`).

    Parameters
    ----------
    feedback : LinearFeedback
        The LQR law (with its saturation).
    S : (n, n) array
        Lyapunov matrix.
    level : float
        Sublevel V ≤ level where the feedback acts.

    Examples
    --------
    >>> lqr = LinearFeedback(K=[[1.0, 0.0]], q_star=[0.0, 0.0], u_star=0.0)
    >>> g = GatedFeedback(feedback=lqr, S=np.eye(2), level=0.01)
    >>> g(np.array([0.05, 0.0]), 0), g(np.array([0.5, 0.0]), 0)
    (array([-0.05]), array([0.]))
    """

    feedback: LinearFeedback
    S: np.ndarray
    level: float

    def __post_init__(self) -> None:
        S = np.atleast_2d(np.asarray(self.S, dtype=float))
        n = self.feedback.q_star.size
        if S.shape != (n, n) or not np.all(np.isfinite(S)):
            raise DataError(f"S must be a finite {n}×{n} matrix, got shape {S.shape}")
        if not (self.level >= 0 and math.isfinite(self.level)):
            raise ParameterError(f"level must be finite and ≥ 0, got {self.level!r}")
        object.__setattr__(self, "S", S)

    @property
    def q_star(self) -> np.ndarray:
        return self.feedback.q_star

    @property
    def u_star(self) -> np.ndarray:
        return self.feedback.u_star

    def active(self, q: np.ndarray) -> bool:
        """True where the feedback acts (V(δq) ≤ level)."""
        return _lyapunov(self.S, np.asarray(q, dtype=float) - self.q_star) <= self.level

    def __call__(self, q: np.ndarray, k: int) -> np.ndarray:
        if self.active(q):
            return self.feedback(q, k)
        return self.u_star.copy()


def _ellipsoid_samples(S: np.ndarray, n_samples: int, seed: int) -> np.ndarray:
    """Unit-level points z with zᵀ S z = 1 (random directions, seeded)."""
    w, V = np.linalg.eigh(0.5 * (S + S.T))
    w = np.maximum(w, 1e-300)
    rng = np.random.default_rng(seed)
    Z = rng.normal(size=(n_samples, S.shape[0]))
    Z /= np.linalg.norm(Z, axis=1, keepdims=True)
    return (Z / np.sqrt(w)) @ V.T


def gate_feedback(
    pmap: ReturnMap,
    feedback: LinearFeedback,
    S: np.ndarray,
    *,
    n_samples: int = 24,
    n_steps: int = 30,
    seed: int = 0,
    max_doublings: int = 40,
    bisections: int = 6,
) -> GatedFeedback:
    """Estimate the region where the LQR is valid and gate the feedback to it.

    A level c is accepted when every one of ``n_samples`` seeded random points on the
    ellipsoid δqᵀ S δq = c, and the same points at half the radius, run under the
    (unsaturated) feedback on the *nonlinear* map for ``n_steps`` steps without falling,
    without the input leaving ``feedback``'s limits, and with V(δq) smaller at the end than
    at the start. The search starts 2⁻²⁰ below the level c_sat where the linear input first
    reaches a limit (c_sat = min_k room_k² / (K_k S⁻¹ K_kᵀ)), doubles until a level fails or
    c_sat is passed, then bisects between the last good and the first bad level. The
    estimate is a sampled one (a point between the samples may still fail); a larger
    ``n_samples`` makes it more conservative, never larger.

    Parameters
    ----------
    pmap : ReturnMap
        The nonlinear map.
    feedback : LinearFeedback
        The LQR law (``u_min``/``u_max`` define saturation).
    S : (n, n) array
        Lyapunov matrix of the closed loop (the DARE solution from :func:`dlqr`).
    n_samples : int
        Sample directions per level.
    n_steps : int
        Steps each sample is run.
    seed : int
        Seed of the directions.
    max_doublings, bisections : int
        Search effort on the level.

    Returns
    -------
    GatedFeedback

    Examples
    --------
    >>> m = LinearReturnMap(np.array([[1.2]]), np.array([[1.0]]), fall_radius=10.0)
    >>> K, S, _ = dlqr(m.Phi, m.Gamma, np.eye(1), 1.0)
    >>> lqr = LinearFeedback(K=K, q_star=[0.0], u_star=0.0, u_min=-0.5, u_max=0.5)
    >>> g = gate_feedback(m, lqr, S, n_samples=4)
    >>> bool(abs(np.sqrt(g.level / S[0, 0]) * K[0, 0] - 0.5) < 0.05)  # |K δq| ≤ u_max
    True
    """
    check_int("n_samples", n_samples, 1)
    check_int("n_steps", n_steps, 1)
    check_int("max_doublings", max_doublings, 1)
    check_int("bisections", bisections, 0)
    S = np.atleast_2d(np.asarray(S, dtype=float))
    qs, us = feedback.q_star, feedback.u_star
    Z = _ellipsoid_samples(S, n_samples, seed)
    Z = np.vstack([Z, 0.5 * Z])
    lo_u = -np.inf if feedback.u_min is None else np.asarray(feedback.u_min, dtype=float)
    hi_u = np.inf if feedback.u_max is None else np.asarray(feedback.u_max, dtype=float)

    def ok(c: float) -> bool:
        for z in Z:
            q = qs + math.sqrt(c) * z
            v0 = _lyapunov(S, q - qs)
            for _ in range(n_steps):
                u = us - feedback.K @ (q - qs)
                if np.any(u < lo_u) or np.any(u > hi_u):
                    return False
                q = _step(pmap, q, u)
                if q is None:
                    return False
            if not _lyapunov(S, q - qs) < v0:
                return False
        return True

    # the level where the unsaturated input first reaches a limit (linear analysis):
    # max over δqᵀSδq = c of |K_k δq| = √(c · K_k S⁻¹ K_kᵀ)
    Sinv = np.linalg.pinv(S)
    room = np.minimum(np.abs(hi_u - us), np.abs(us - lo_u)) * np.ones(us.size)
    gain = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", feedback.K, Sinv, feedback.K), 1e-300))
    c_sat = float(np.min((room / gain) ** 2))
    if not math.isfinite(c_sat):
        c_sat = 1e6 * float(np.max(np.linalg.eigvalsh(0.5 * (S + S.T))))
    c = c_sat / 2.0 ** min(max_doublings, 20)
    good = 0.0
    for _ in range(max_doublings):
        if c > c_sat or not ok(c):
            break
        good, c = c, 2.0 * c
    else:
        return GatedFeedback(feedback=feedback, S=S, level=good)
    bad = min(c, c_sat)
    for _ in range(bisections):
        mid = math.sqrt(good * bad) if good > 0 else 0.5 * bad
        if ok(mid):
            good = mid
        else:
            bad = mid
    return GatedFeedback(feedback=feedback, S=S, level=good)


def _input_grid(levels: Sequence[np.ndarray]) -> np.ndarray:
    """All combinations of per-component input levels, shape (L, m)."""
    mesh = np.meshgrid(*[np.asarray(v, dtype=float) for v in levels], indexing="ij")
    return np.column_stack([x.ravel() for x in mesh])


def _step_rows(pmap: ReturnMap, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One step of many (state, input) rows; (next, fell), with the batch path when present."""
    if X.shape[0] == 0:
        return X.copy(), np.zeros(0, dtype=bool)
    if hasattr(pmap, "step_many"):
        nxt, f = pmap.step_many(X, U)
        nxt = np.asarray(nxt, dtype=float)
        return nxt, np.asarray(f, dtype=bool) | ~np.all(np.isfinite(nxt), axis=1)
    nxt = np.empty_like(X)
    fell = np.zeros(X.shape[0], dtype=bool)
    for r in range(X.shape[0]):
        o = _step(pmap, X[r], U[r])
        if o is None:
            fell[r] = True
            nxt[r] = X[r]
        else:
            nxt[r] = o
    return nxt, fell


def _quad(X: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Row-wise quadratic forms xᵀ W x of the rows of X."""
    return np.einsum("ij,jk,ik->i", X, W, X)


def _policy_rows(policy: Controller, X: np.ndarray) -> np.ndarray:
    """Inputs of a per-step policy for many states, shape (n, m).

    Row by row through the policy's own ``__call__`` (so a plan's tail applies bit for bit
    the inputs the policy applies in a run); the open loop is tiled.
    """
    if isinstance(policy, OpenLoop):
        return np.tile(_u_vec(policy.u_star), (X.shape[0], 1))
    return np.array([_u_vec(policy(x, 0)) for x in X]).reshape(X.shape[0], -1)


_MEMORY_LIMIT = 4096
"""Stored plans a :class:`RecedingHorizon` keeps before it forgets them all (memory bound)."""


def _memory_key(q: np.ndarray) -> bytes:
    """A state's key in the plan memory: rounded to 1e-12 (the batch and the single-step
    paths of a map may differ in the last bit), with −0 and +0 made equal."""
    return (np.round(q, 12) + 0.0).tobytes()


@dataclass(frozen=True, slots=True, kw_only=True)
class RecedingHorizon:
    """Receding-horizon control on the nonlinear return map that never loses an open-loop start.

    The target set is the basin's gait neighbourhood T = {q : ‖(q − q*)_c‖₂ < ``tol``} (c =
    ``components``). At every step the controller looks ahead on the map itself (the nominal
    model ``pmap``) over a family F(q) of plans and follows the one that reaches T *earliest*
    without falling:

    * the open-loop continuation (u* held every step);
    * every sequence of d ≤ H = ``horizon`` corrective inputs from ``candidates`` (each an
      admissible input), followed by a tail policy: the gated LQR ``gate`` (when given) and
      the saturated LQR ``warm_start``; d = 0 is a tail policy itself from q (the LQR's own
      plan: the warm start).

    Each plan is simulated for at most ``lookahead`` steps; ties in the arrival step are
    broken by the LQR cost Σ (δqᵀQδq + δuᵀRδu) + δq_τᵀ S δq_τ of the plan. The chosen plan is
    remembered (keyed by the state it predicts for the next step, to 1e-12) and followed,
    shifted by one step; every ``replan_every`` steps the controller searches F again and replaces it
    only by a plan that arrives strictly earlier. Without any plan that arrives within
    ``lookahead`` steps it applies u* (the open loop) and stays open loop along the
    predicted open-loop path (the plans of F there are shifts of plans that already failed,
    except those with H new corrective inputs). In T it applies the first tail policy
    (``gate`` if given, else ``warm_start``).

    **Never-shrinking property (nominal map).** Let τ(q) be the arrival step of the plan the
    controller follows from q. The shift of a plan of F(q) by one step is again in F(q₁),
    q₁ = P(q, u₀): the open-loop continuation shifts to itself, and d corrective inputs plus
    the tail shift to d − 1 inputs plus the same tail (d = 0: the tail itself). On the exact
    map the shifted plan reaches T at τ(q) − 1, and it is either kept or replaced by one that
    arrives strictly earlier, so τ(q₁) ≤ τ(q) − 1: the closed loop reaches T within τ(q₀)
    steps. Since the open-loop continuation is in F(q₀), τ(q₀) ≤ τ_open(q₀): **every start
    whose open loop reaches T within ``lookahead`` steps is reached by this controller, in at
    most as many steps** (and likewise for each tail policy alone: the gated LQR, the LQR).
    In particular its basin contains the open-loop basin whenever ``lookahead`` ≥ the
    basin's ``n_steps``, and it
    contains the controllable basin :func:`controllable_basin` computed with the same
    ``inputs = candidates``, ``depth = horizon`` and ``tail``: a start certified by d ≤ K
    corrective inputs plus the tail owns that plan in F(q₀). If the open loop or every plan
    fails, u* is applied while no feasible plan exists, so the controller stays open loop —
    either it stays open loop, or it follows a certified plan that reaches T. The property is
    for the model the plans are computed on; on a different plant (a slope or mass
    mismatch) the plans are recomputed from the measured state every step, without the
    guarantee. The first call of a run (k = 0) ignores remembered plans, so a start's
    decisions do not depend on earlier runs.

    Cost: one batch of 1 + Σ_{d≤H} L^d plans (L candidates) per search, simulated together
    until the first arrival (at most ``lookahead`` steps, or one step less than the
    remembered plan's arrival); plans that coincide so far (same state and input) are
    stepped once.

    Parameters
    ----------
    pmap : ReturnMap
        The prediction model (the nominal map).
    warm_start : LinearFeedback
        The LQR (q*, u*, K and limits); a tail policy (with its saturation).
    S, Q : (n, n) array
        Terminal (DARE) and stage state weights of the tie-break cost.
    R : (m, m) array
        Input weight of the tie-break cost.
    candidates : (L, m) array
        Admissible inputs tried at each corrective step.
    horizon : int
        Corrective steps H (≥ 1).
    gate : GatedFeedback, optional
        The gated LQR, the first tail policy.
    tol : float
        Radius of the target set T on ‖δq_c‖₂ (units of the state; use the basin's ``tol``).
    components : sequence of int, optional
        Components c entering ‖δq‖ (default all; use the basin's ``components``).
    lookahead : int
        Steps each plan is simulated at most (use ≥ the basin's ``n_steps``).
    replan_every : int
        Search for an earlier-arriving plan every this many steps while following one (1:
        every step, the receding horizon proper; 0: never — the plan of the first step is
        followed to T). Replanning only shortens the arrival; the property below holds for
        every value.

    Examples
    --------
    >>> m = LinearReturnMap(np.array([[1.5]]), np.array([[1.0]]), fall_radius=2.0)
    >>> K, S, _ = dlqr(m.Phi, m.Gamma, np.eye(1), 1.0)
    >>> lqr = LinearFeedback(K=K, q_star=[0.0], u_star=0.0, u_min=-0.5, u_max=0.5)
    >>> mpc = RecedingHorizon(pmap=m, warm_start=lqr, S=S, Q=np.eye(1), R=np.eye(1),
    ...                       candidates=np.array([[-0.5], [0.0], [0.5]]), horizon=2,
    ...                       tol=1e-3, lookahead=50)
    >>> mpc(np.array([0.9]), 0)            # the open loop (1.5 q) would fall
    array([-0.5])
    >>> inputs, steps = mpc.plan(np.array([0.9]))
    >>> steps, bool(np.all(np.abs(inputs) <= 0.5))
    (12, True)
    """

    pmap: ReturnMap
    warm_start: LinearFeedback
    S: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    candidates: np.ndarray
    horizon: int = 2
    gate: GatedFeedback | None = None
    tol: float = 1e-3
    components: tuple[int, ...] | None = None
    lookahead: int = 400
    replan_every: int = 1
    _memory: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_int("horizon", self.horizon, 1)
        check_int("lookahead", self.lookahead, 1)
        check_int("replan_every", self.replan_every, 0)
        check_positive("tol", self.tol)
        n = self.warm_start.q_star.size
        m = self.warm_start.u_star.size
        C = np.asarray(self.candidates, dtype=float).reshape(-1, m)
        if C.shape[0] == 0 or not np.all(np.isfinite(C)):
            raise DataError(f"candidates must be a non-empty finite (L, {m}) array")
        for name, A, k in (("S", self.S, n), ("Q", self.Q, n), ("R", self.R, m)):
            A = np.atleast_2d(np.asarray(A, dtype=float))
            if A.shape != (k, k) or not np.all(np.isfinite(A)):
                raise DataError(f"{name} must be a finite {k}×{k} matrix, got shape {A.shape}")
            object.__setattr__(self, name, A)
        object.__setattr__(self, "candidates", C)
        if self.components is not None:
            comps = tuple(int(c) for c in self.components)
            if not comps or min(comps) < 0 or max(comps) >= n:
                raise ParameterError(
                    f"components must index the {n} state components, got {self.components!r}"
                )
            object.__setattr__(self, "components", comps)

    @property
    def q_star(self) -> np.ndarray:
        return self.warm_start.q_star

    @property
    def u_star(self) -> np.ndarray:
        return self.warm_start.u_star

    @property
    def tails(self) -> tuple[Controller, ...]:
        """The policies after the corrective inputs: (gated LQR, LQR), or (LQR,)."""
        return (self.warm_start,) if self.gate is None else (self.gate, self.warm_start)

    @property
    def n_plans(self) -> int:
        """Plans in the family F: open loop + (tail policies) × Σ_{d=0}^{H} L^d."""
        L = self.candidates.shape[0]
        return 1 + len(self.tails) * sum(L**d for d in range(self.horizon + 1))

    def _sel(self) -> np.ndarray | slice:
        return slice(None) if self.components is None else np.asarray(self.components)

    def in_target(self, q: np.ndarray) -> bool:
        """True when ‖(q − q*)_c‖₂ < tol (the plans' target set T)."""
        dq = (np.asarray(q, dtype=float) - self.q_star)[self._sel()]
        return bool(np.linalg.norm(dq) < self.tol)

    def _family(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Prefixes (P, H, m), corrective steps d (−1: open loop) and tail index of the plans."""
        C, H = self.candidates, self.horizon
        L, m = C.shape
        pre, depth = [np.full((1, H, m), np.nan)], [np.array([-1])]
        for d in range(H + 1):
            idx = np.indices((L,) * d).reshape(d, -1).T if d else np.zeros((1, 0), dtype=int)
            block = np.full((idx.shape[0], H, m), np.nan)
            block[:, :d] = C[idx]
            pre.append(block)
            depth.append(np.full(idx.shape[0], d))
        P, D = np.concatenate(pre[1:]), np.concatenate(depth[1:])
        n_t = len(self.tails)
        return (
            np.concatenate([pre[0], *([P] * n_t)]),
            np.concatenate([depth[0], *([D] * n_t)]),
            np.concatenate([[-1], np.repeat(np.arange(n_t), D.size)]),
        )

    def _search(self, q: np.ndarray, max_steps: int) -> tuple[bool, np.ndarray, np.ndarray]:
        """Simulate the plans of F(q) together until the first arrival (≤ ``max_steps``).

        Returns (True, inputs (τ, m), states (τ+1, n)) of the earliest-arriving plan (the
        tie-break cost decides between plans arriving at the same step), or (False, inputs,
        states) of the open-loop continuation (its states up to the last one before a fall, its
        inputs up to the falling step; or ``max_steps`` of both) when no plan arrives.
        """
        qs, us = self.q_star, self.u_star
        P, depth, tail_of = self._family()
        n_rows, m = P.shape[0], us.size
        sel = self._sel()
        X = np.tile(q, (n_rows, 1))
        alive = np.ones(n_rows, dtype=bool)
        J = np.zeros(n_rows)
        U_hist = np.zeros((n_rows, max_steps, m))
        X_hist = np.zeros((n_rows, max_steps + 1, q.size))
        X_hist[:, 0] = q
        ol_steps = max_steps  # steps the open-loop plan (row 0) survives
        for t in range(max_steps):
            rows = np.nonzero(alive)[0]
            if rows.size == 0:
                break
            x, d = X[rows], depth[rows]
            U = np.empty((rows.size, m))
            ol, pre = d < 0, d > t
            tl = ~ol & ~pre
            U[ol] = us
            if np.any(pre):
                U[pre] = P[rows[pre], t]
            for j, policy in enumerate(self.tails):
                w = tl & (tail_of[rows] == j)
                if np.any(w):
                    U[w] = _policy_rows(policy, x[w])
            J[rows] += _quad(x - qs, self.Q) + _quad(U - us, self.R)
            # plans that coincide so far (same state, same input) are stepped once
            _, first, inverse = np.unique(
                np.hstack([x, U]), axis=0, return_index=True, return_inverse=True
            )
            nxt, fell = _step_rows(self.pmap, x[first], U[first])
            inverse = inverse.ravel()
            nxt, fell = nxt[inverse], fell[inverse]
            U_hist[rows, t] = U
            alive[rows[fell]] = False
            if not alive[0] and ol_steps == max_steps:
                ol_steps = t
            ok = rows[~fell]
            X[ok] = nxt[~fell]
            X_hist[ok, t + 1] = X[ok]
            arrived = ok[np.linalg.norm((X[ok] - qs)[:, sel], axis=1) < self.tol]
            if arrived.size:
                total = J[arrived] + _quad(X[arrived] - qs, self.S)
                b = int(arrived[int(np.argmin(total))])
                return True, U_hist[b, : t + 1].copy(), X_hist[b, : t + 2].copy()
        # the open-loop path: its inputs up to and including the step that falls (if any)
        n_in = min(ol_steps + 1, max_steps)
        return False, U_hist[0, :n_in].copy(), X_hist[0, : ol_steps + 1].copy()

    def plan(self, q: np.ndarray) -> tuple[np.ndarray, int | None]:
        """The earliest-arriving plan from ``q`` (no memory): inputs (τ, m) and τ.

        τ = 0 (no inputs) when q is in T; τ = None (inputs: u* once) when no plan of F
        reaches T within ``lookahead`` steps.
        """
        q = np.asarray(q, dtype=float)
        if self.in_target(q):
            return np.zeros((0, self.u_star.size)), 0
        ok, inputs, _ = self._search(q, self.lookahead)
        if not ok:
            return self.u_star[None, :].copy(), None
        return inputs, int(inputs.shape[0])

    def __call__(self, q: np.ndarray, k: int) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if self.in_target(q):
            return _u_vec(self.tails[0](q, k)).copy()
        stored = self._memory.pop(_memory_key(q), None)
        if k == 0:
            stored = None  # a new run: decide from the state alone
        if stored is None:
            plan = self._search(q, self.lookahead)
        elif not stored[0] or self.replan_every == 0 or k % self.replan_every:
            plan = stored  # follow the remembered plan (or the open loop if none existed)
        else:
            limit = stored[1].shape[0] - 1  # look for a strictly earlier arrival
            found = self._search(q, limit) if limit > 0 else (False,)
            plan = found if found[0] else stored
        feasible, inputs, states = plan
        if inputs.shape[0] == 0:
            return self.u_star.copy()
        if inputs.shape[0] > 1:
            if len(self._memory) >= _MEMORY_LIMIT:
                self._memory.clear()
            self._memory[_memory_key(states[1])] = (feasible, inputs[1:], states[1:])
        return inputs[0].copy()


class _ControllableRows(_BasinRows):
    """Rows of the controllable basin: a search over input sequences per start."""

    def __init__(
        self,
        pmap: ReturnMap,
        tail: Controller,
        q_star: np.ndarray,
        ij: tuple[int, int],
        axis_j: np.ndarray,
        n_steps: int,
        tol: float,
        comps: Sequence[int] | None,
        *,
        u_star: np.ndarray,
        inputs: np.ndarray,
        depth: int,
    ) -> None:
        super().__init__(pmap, OpenLoop(u_star), q_star, ij, axis_j, n_steps, tol, comps)
        self.tail, self.inputs, self.depth = tail, inputs, depth
        self.__qualname__ = "controllable_basin_rows"

    def fixed(self) -> dict:
        return {**super().fixed(), "depth": int(self.depth)}

    def __call__(self, row: int, d_i: float, depth: int = 0, **fixed: object) -> dict:
        if depth != self.depth:
            raise ParameterError(f"basin row {row}: depth {depth} is not this basin's")
        return super().__call__(row, d_i, **fixed)

    def _tails(self, X: np.ndarray, n_left: int, ctrl: Controller):
        if n_left <= 0:
            sel = np.arange(self.q_star.size) if self.comps is None else np.asarray(self.comps)
            ok = np.linalg.norm((X - self.q_star)[:, sel], axis=1) < self.tol
            return ok, np.zeros(X.shape[0], dtype=int)
        if hasattr(self.pmap, "step_many"):
            c, _, s = _batch_runs(self.pmap, ctrl, X, self.q_star, n_left, self.tol, self.comps)
            return c, s
        res = [
            _basin_point((self.pmap, ctrl, x, self.q_star, n_left, self.tol, self.comps)) for x in X
        ]
        return np.array([r[0] for r in res], dtype=bool), np.array([r[2] for r in res])

    def evaluate(self, d_i: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        conv, fell, steps = super().evaluate(d_i)  # depth 0: the open loop itself
        i, j = self.ij
        L = self.inputs.shape[0]
        for p in np.nonzero(~conv)[0]:
            q0 = self.q_star.copy()
            q0[i] += d_i
            q0[j] += self.axis_j[p]
            X = q0[None, :]
            for d in range(1, self.depth + 1):
                idx = np.repeat(np.arange(X.shape[0]), L)
                U = np.tile(self.inputs, (X.shape[0], 1))
                nxt, f = _step_rows(self.pmap, X[idx], U)
                X = nxt[~f]
                if X.shape[0] == 0:
                    break
                c, s = self._tails(X, self.n_steps - d, self.tail)
                if np.any(c):
                    conv[p], fell[p] = True, False
                    steps[p] = d + int(np.min(s[c]))
                    break
        return conv, fell, steps


def controllable_basin(
    pmap: ReturnMap,
    slice: tuple[int, int] = (0, 1),  # noqa: A002 - the issue's name
    grid: tuple[int, int] = (21, 21),
    *,
    q_star: np.ndarray | Sequence[float],
    u_star: float | np.ndarray,
    inputs: np.ndarray | Sequence[float],
    depth: int = 2,
    tail: Controller | None = None,
    half_width: Sequence[float] | None = None,
    n_steps: int = 30,
    tol: float = 1e-3,
    components: Sequence[int] | None = None,
    executor: str | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    store: str | None = None,
) -> Basin:
    """Inner approximation of the controllable basin on a 2-D slice of the section.

    A start q₀ belongs to X_K when it is in the open-loop basin, or when some sequence of
    ``d ≤ K = depth`` per-step inputs from the finite admissible set ``inputs``, followed by
    the policy ``tail`` (default the open loop u*), converges (‖δq‖₂ < ``tol`` within
    ``n_steps`` steps in all) without falling. The search is exhaustive over the ``|U|^d``
    sequences (breadth first, falls pruned, stopped at the first success), on the exact map.

    Properties (used in the tests): X_K contains the open-loop basin (K = 0) and grows with
    K; every member is certified by an admissible input sequence, so X_K is an *inner*
    approximation of the true controllable set (the starts from which *some* admissible
    sequence converges). It grows towards that set as K grows and the input set is refined
    (nested grids give nested sets); a start whose rescue needs a finer input or more than K
    corrective steps is missed.

    Parameters
    ----------
    pmap : ReturnMap
        The exact map.
    slice, grid, half_width, n_steps, tol, components, executor, workers, scheduler, store
        As for :func:`basin`.
    q_star : array
        Fixed point.
    u_star : float or array
        Nominal input (the open loop).
    inputs : (L,) or (L, m) array
        The admissible inputs searched at every step (include u* for the nesting property).
    depth : int
        K, the number of corrective steps searched.
    tail : Controller, optional
        Policy after the corrective steps (default ``OpenLoop(u_star)``); it must apply
        admissible inputs only.

    Returns
    -------
    Basin

    Examples
    --------
    >>> m = LinearReturnMap(np.diag([0.9, 0.5]), np.array([[1.0], [0.0]]), fall_radius=1.0)
    >>> kw = dict(q_star=[0, 0], half_width=(1.5, 0.1), n_steps=100)
    >>> basin(m, OpenLoop(0.0), (0, 1), (3, 1), **kw).converged[:, 0].tolist()
    [False, True, False]
    >>> b = controllable_basin(m, (0, 1), (3, 1), u_star=0.0, inputs=[-0.5, 0.0, 0.5],
    ...                        depth=1, **kw)
    >>> b.converged[:, 0].tolist()   # 0.9 · 1.5 − 0.5 = 0.85: inside, then open loop
    [True, True, True]
    """
    qs = _q_vec("q_star", q_star)
    us = _u_vec(u_star)
    U = np.asarray(inputs, dtype=float).reshape(-1, us.size)
    if U.shape[0] == 0 or not np.all(np.isfinite(U)):
        raise DataError(f"inputs must be a non-empty finite (L, {us.size}) array")
    check_int("depth", depth, 0)
    n = qs.size
    i, j, gi, gj, hw = _slice_grid(qs, slice, grid, half_width)
    check_int("n_steps", n_steps, 1)
    check_positive("tol", tol)
    ai = np.linspace(-hw[0], hw[0], gi)
    aj = np.linspace(-hw[1], hw[1], gj)
    comps = None if components is None else tuple(int(c) for c in components)
    tail = OpenLoop(us) if tail is None else tail
    rows = _ControllableRows(
        pmap, tail, qs, (i, j), aj, n_steps, tol, comps, u_star=us, inputs=U, depth=depth
    )
    out = _evaluate_rows(
        rows, ai, executor=executor, workers=workers, scheduler=scheduler, store=store
    )
    conv = np.array([o[0] for o in out], dtype=bool).reshape(gi, gj)
    fell = np.array([o[1] for o in out], dtype=bool).reshape(gi, gj) & ~conv
    steps = np.array([o[2] for o in out], dtype=int).reshape(gi, gj)
    return _basin_result(pmap, conv, fell, steps, (ai, aj), hw, (i, j), n)
