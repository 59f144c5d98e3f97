"""Periodic gaits: fixed points of the post-impact return map (chapter §8.4.2.2).

:func:`find_gait` settles the walker by simulation from an initial state, then solves
``P(q) = q`` by Newton's method with a finite-difference Jacobian of the return map
(:class:`~ipmc.walker.map.StrideMap`), and reports the eigenvalues of ``∂P/∂q`` at the fixed
point (central differences): the gait is stable when all lie inside the unit circle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ipmc import poincare as pc
from ipmc._validate import as_1d, check_int, check_positive
from ipmc.errors import ConvergenceError, ParameterError
from ipmc.walker import dynamics as dyn
from ipmc.walker.map import StrideMap
from ipmc.walker.params import WalkerParams

if TYPE_CHECKING:
    from ipmc.actuator import LinearActuator
from ipmc.walker._model import (
    DEFAULT_MIN_STEP_ANGLE,
    LEVEL_STARTS,
    default_x0,
    run_kernel,
)
from ipmc.walker._model import initial_state as _initial_state

__all__ = ["Gait", "find_gait", "guess_from_gait", "jacobian"]


@dataclass(frozen=True, slots=True, kw_only=True)
class Gait:
    """A periodic gait (fixed point of the return map).

    Attributes
    ----------
    state : ndarray
        Section state at the fixed point (``state_names``).
    state_names : tuple of str
        Names of the section state components.
    step_period : float
        Duration of one step [s] (a map iteration spans ``steps`` steps).
    step_length : float
        Distance between the feet at heel strike, along the ground [m].
    speed : float
        Average speed along the ground [m/s].
    eigenvalues : ndarray
        Eigenvalues of ∂P/∂q at the fixed point (all section components).
    jacobian : ndarray
        ∂P/∂q (central differences).
    stable : bool
        All ``|eigenvalues|`` < 1.
    residual : float
        Final ‖P(q) − q‖∞ (scaled components).
    u : float
        Input [V] the gait was found for.
    impact_loss, actuator_work : float
        Per step [J].
    electrical_energy : float
        Electrical energy ∫ v·i dt per step [J] on the settled gait: the actuator's circuit
        states (not part of the section state) start on their own periodic orbit
        (:meth:`StrideMap.periodic_circuit`), so no charging transient is included.
    iterations : int
        Newton iterations the fixed-point search took.
    stride_map : StrideMap
        The return map the gait is a fixed point of.
    fixed : ipmc.poincare.FixedPoint or None
        Full result of the fixed-point search (convergence details); None if not kept.
    linearization : ipmc.poincare.Linearization or None
        Checked central-difference Jacobians Φ, Γ at the gait (Eq. 8.3); None if not kept.
    circuit : ndarray or None
        The actuator's circuit states at the section on the settled gait (σ frame); a walk
        started on the gait (``simulate_walk(x0=gait)``) starts them there. None: at rest.
    """

    state: np.ndarray
    state_names: tuple[str, ...]
    step_period: float
    step_length: float
    speed: float
    eigenvalues: np.ndarray
    jacobian: np.ndarray
    stable: bool
    residual: float
    u: float
    impact_loss: float
    actuator_work: float
    electrical_energy: float
    iterations: int
    stride_map: StrideMap = field(repr=False)
    fixed: pc.FixedPoint | None = field(default=None, repr=False)
    linearization: pc.Linearization | None = field(default=None, repr=False)
    circuit: np.ndarray | None = field(default=None, repr=False)

    @property
    def spectral_radius(self) -> float:
        """Largest eigenvalue modulus of ∂P/∂q (the gait is stable when it is < 1)."""
        return float(np.max(np.abs(self.eigenvalues)))

    def summary(self) -> dict[str, object]:
        """Scalars and lists (JSON-friendly) of the gait.

        Powers are per step period on the exact (settled) gait: ``electrical_power_w`` =
        electrical energy ∫ v·i dt per step / step period, ``mechanical_power_w`` = net
        actuator work per step / step period; ``impact_loss_j``, ``actuator_work_j`` per step.
        """
        return {
            "step_period_s": self.step_period,
            "step_length_m": self.step_length,
            "speed_m_per_s": self.speed,
            "eigenvalues_abs": sorted((float(abs(e)) for e in self.eigenvalues), reverse=True),
            "spectral_radius": self.spectral_radius,
            "stable": bool(self.stable),
            "residual": self.residual,
            "u_v": self.u,
            "impact_loss_j": self.impact_loss,
            "actuator_work_j": self.actuator_work,
            "electrical_power_w": self.electrical_energy / self.step_period,
            "mechanical_power_w": self.actuator_work / self.step_period,
            "state": dict(zip(self.state_names, (float(x) for x in self.state), strict=True)),
        }


def _scales(smap: StrideMap, q: np.ndarray) -> np.ndarray:
    """Per-component scales for finite differences and convergence tests."""
    w = 1.0 / smap.params.time_scale
    sc = np.ones(q.size)
    sc[1] = sc[2] = w
    n = smap._n_mech
    if q.size > n:
        # actuator states: scaled by their effect on the hip force (Cf·x), so that a unit
        # scaled change of any of them moves the force by the same amount
        cf = np.abs(smap.model.coupling.Cf[: q.size - n])
        cf = np.where(cf > 0, cf, 1.0)
        force = float(np.max(np.abs(q[n:]) * cf))
        if force <= 0.0:
            force = 1e-6
        sc[n:] = force / cf
    return sc


def _newton_options(smap: StrideMap, sc: np.ndarray, tol: float, max_iter: int) -> dict:
    """The walker's settings of :func:`ipmc.poincare.fixed_point`.

    Residual in scaled components (angles rad, rates × √(l/g), actuator states by their hip
    force), forward differences with steps 1e-7 × scale, a trust radius of 0.1 scaled units,
    steps accepted while the residual grows less than 4×, the drive phase kept in [0, 1).
    """

    def project(q: np.ndarray) -> np.ndarray:
        q = q.copy()
        q[3] %= 1.0
        return q

    return {
        "tol": tol,
        "max_iter": max_iter,
        "rel_step": 1e-7,
        "scale": sc,
        "residual_scale": sc,
        "difference": smap.residual,
        "project": project if smap.clock else None,
        "max_step": 0.1,
        "accept": 4.0,
        "max_halvings": 11,
        "method": "forward",
    }


def jacobian(
    smap: StrideMap,
    q: np.ndarray,
    u: float | None = None,
    *,
    rel_step: float = 1e-6,
    central: bool = True,
) -> np.ndarray:
    """∂P/∂q at ``q``: Φ of :func:`ipmc.poincare.linearize` with the walker's scales.

    Central differences with the one step ``rel_step`` × component scale (angles rad, rates
    × √(l/g), actuator states by their hip force), the drive phase difference wrapped.

    Parameters
    ----------
    smap : StrideMap
        The return map.
    q : array_like
        Section state (``smap.state_names``).
    u : float, optional
        Drive amplitude [V] (default ``smap.nominal_u``).
    rel_step : float
        Relative finite-difference step.
    central : bool
        Deprecated: only central differences are computed (``False`` warns).

    Raises
    ------
    ConvergenceError
        If a perturbed step falls.

    Examples
    --------
    >>> import math
    >>> from ipmc.walker import WalkerParams, Passive, StrideMap, find_gait
    >>> g = find_gait(WalkerParams.goswami(), None, Passive())
    >>> J = jacobian(g.stride_map, g.state)
    >>> J.shape, bool(max(abs(np.linalg.eigvals(J))) < 1)
    ((3, 3), True)
    """
    if not central:
        import warnings

        warnings.warn(
            "jacobian(central=False) is deprecated: ipmc.poincare.linearize computes central "
            "differences only",
            DeprecationWarning,
            stacklevel=2,
        )
    q = as_1d("q", q)
    u = smap.nominal_u if u is None else float(u)
    lin = pc.linearize(
        smap,
        q,
        u,
        rel_steps=(rel_step,),
        scale=_scales(smap, q),
        difference=smap.residual,
        tol=None,
        inputs=False,
    )
    return lin.Phi


def guess_from_gait(smap: StrideMap, gait: Gait) -> np.ndarray:
    """A section state for ``smap`` from a gait of another map (e.g. the other coupling).

    Components with the same name are copied; compliance-filter states missing from the gait
    are put at rest for its hip angle; others start at zero.

    Examples
    --------
    >>> from ipmc.actuator import LinearActuator
    >>> from ipmc.walker import WalkerParams, SquareWave
    >>> act, w = LinearActuator(n_parallel=4, n_series=3), SquareWave(period=0.44, amplitude=2.5)
    >>> gi = find_gait(WalkerParams.chapter(), act, w, coupling="impedance")
    >>> full = StrideMap(WalkerParams.chapter(), act, w, coupling="full")
    >>> guess_from_gait(full, gi).shape
    (9,)
    """
    q = np.zeros(smap.dim)
    src = dict(zip(gait.state_names, gait.state, strict=True))
    for i, name in enumerate(smap.state_names):
        if name in src:
            q[i] = src[name]
    cp = smap.model.coupling
    n1, n2 = cp.n_p1, cp.n_force
    if n2 > n1 and not any(n.startswith("compliance_") for n in gait.state_names):
        y = smap.model.mech[dyn.RH] * (-q[0])
        sl = slice(n1, n2)
        z = np.linalg.solve(-cp.A[sl, sl], cp.By[sl] * y)
        q[smap._n_mech + n1 : smap._n_mech + n2] = z
    return q


def _settle(smap: StrideMap, x0, n_settle: int) -> np.ndarray:
    m = smap.model
    s0, t0 = _initial_state(m, x0)
    n = n_settle + (n_settle % 2)  # even: leg A in stance again
    tmax = t0 + n * m.mech[dyn.TMAX]
    status, t, s, sigma, k, *_ = run_kernel(m, s0, t0, n, tmax)
    if status != dyn.OK:
        raise ConvergenceError(
            f"the walker fell while settling towards a gait after {k} steps "
            f"({dyn.FALL_REASONS.get(int(status), 'time bound')}); give a better guess"
        )
    return smap.section_state(s, t, sigma)


def find_gait(
    params: WalkerParams,
    actuator: LinearActuator | None,
    drive: object,
    guess: object = None,
    *,
    u: float | None = None,
    coupling: str = "full",
    steps: int | None = None,
    n_settle: int = 60,
    tol: float = 1e-10,
    max_iter: int = 25,
    dt: float | None = None,
    min_step_angle: float = DEFAULT_MIN_STEP_ANGLE,
    stride_map: StrideMap | None = None,
    rel_steps: tuple[float, ...] = (1e-6,),
    jacobian_tol: float | None = None,
    jacobian_inputs: bool = False,
) -> Gait:
    """Period-1 gait of the walker: fixed point of the post-impact return map.

    Parameters
    ----------
    params, actuator, drive
        As for :func:`~ipmc.walker.simulate.simulate_walk` (no callable drives).
    guess : array_like or Gait, optional
        A :class:`Gait` (possibly of another map, e.g. the other coupling: see
        :func:`guess_from_gait`), or a section state (length ``StrideMap.dim``) used directly as Newton's start, or
        a 4-vector [θ_st, θ_sw, ω_st, ω_sw] from which the walker is first simulated for
        ``n_settle`` steps; default :func:`~ipmc.walker.simulate.default_x0`.
    u : float or array, optional
        Drive amplitude [V] (default: the drive's); for a map with
        ``inputs="amplitude+angle"`` also [amplitude V, switching angle rad].
    coupling : {"full", "impedance"}
        Actuator model at the hip (see :mod:`ipmc.walker.coupling`).
    steps : int, optional
        Heel strikes per map iteration (see :class:`~ipmc.walker.map.StrideMap`).
    n_settle : int
        Steps simulated from a 4-vector guess before Newton.
    tol : float
        Convergence: ‖P(q) − q‖∞ in scaled components (angles rad, rates × √(l/g)).
    max_iter : int
        Newton iterations allowed.
    dt : float, optional
        Integrator step [s] (see :func:`~ipmc.walker.simulate.simulate_walk`).
    min_step_angle : float
        Smallest hip angle [rad] counted as a heel strike.
    stride_map : StrideMap, optional
        Use this map (then ``params``, ``actuator``, ``drive``, ``coupling``, ``steps``,
        ``dt`` and ``min_step_angle`` are not used to build one).
    rel_steps : tuple of float
        Relative steps of :func:`ipmc.poincare.linearize` for the Jacobian (one step: no
        check; several: the best-agreeing pair is kept).
    jacobian_tol : float, optional
        Agreement the linearisation must reach (None: not checked).
    jacobian_inputs : bool
        Also compute Γ = ∂P/∂u (``gait.linearization.Gamma``).

    Notes
    -----
    The fixed point is solved by :func:`ipmc.poincare.fixed_point` with the walker's settings
    (scaled residual, forward differences, trust radius 0.1, steps accepted while the residual
    grows less than 4×) and linearised by :func:`ipmc.poincare.linearize`: the walker has no
    solver of its own. The energies per step are measured over one map iteration from the
    fixed point with the actuator's circuit states on their periodic orbit
    (:meth:`StrideMap.periodic_circuit`, kept as ``Gait.circuit``), so the electrical energy
    is the settled gait's, without the charging transient of a circuit at rest.

    Raises
    ------
    ConvergenceError
        No fixed point found (the message gives the residual), or the walker falls.

    Examples
    --------
    >>> import math
    >>> from ipmc.walker import WalkerParams, Passive
    >>> g = find_gait(WalkerParams.goswami(slope=math.radians(3.0)), None, Passive())
    >>> round(float(g.state[0]), 4), round(g.step_period, 3), g.stable
    (0.5421, 0.734, True)
    """
    smap = stride_map or StrideMap(
        params,
        actuator,
        drive,
        steps=steps,
        coupling=coupling,
        dt=dt,
        min_step_angle=min_step_angle,
    )
    check_int("n_settle", n_settle, 0)
    check_int("max_iter", max_iter, 1)
    check_positive("tol", tol)
    if getattr(smap, "inputs", "amplitude") == "amplitude+angle":
        uv = smap.nominal_inputs
        if u is not None and np.size(u) == 2:
            uv = as_1d("u", u).copy()
        elif u is not None:
            uv[0] = float(u)
        u_arg: float | np.ndarray = uv
        u = float(uv[0])
    else:
        u = smap.nominal_u if u is None else float(u)
        u_arg = u
    if isinstance(guess, Gait):
        guess = guess_from_gait(smap, guess)
    if guess is not None and np.size(guess) == smap.dim:
        q = as_1d("guess", guess).copy()
    elif guess is None:
        q = None
        err = None
        for cand in range(len(LEVEL_STARTS) if params.slope < np.radians(1.0) else 1):
            try:
                q = _settle(smap, default_x0(params, cand), n_settle)
                break
            except ConvergenceError as e:
                err = e
        if q is None:
            raise err
    elif np.size(guess) == 4:
        q = _settle(smap, guess, n_settle)
    else:
        raise ParameterError(
            f"guess must have {smap.dim} (section state {smap.state_names}) or 4 components, "
            f"got {np.size(guess)}"
        )
    sc = _scales(smap, q)
    fixed = pc.fixed_point(smap, u_arg, q, **_newton_options(smap, sc, tol, max_iter))
    q = fixed.q
    lin = pc.linearize(
        smap,
        q,
        u_arg,
        rel_steps=rel_steps,
        scale=sc,
        difference=smap.residual,
        tol=jacobian_tol,
        inputs=jacobian_inputs,
    )
    J = lin.Phi
    eig = np.linalg.eigvals(J)
    res = fixed.residual
    it = fixed.iterations
    circuit = smap.periodic_circuit(q, u_arg)
    info = smap.step_info(q, u_arg, circuit=circuit)
    n = smap.steps
    period = info["duration_s"] / n
    length = info["length_m"] / n
    return Gait(
        state=q,
        state_names=smap.state_names,
        step_period=period,
        step_length=length,
        speed=length / period,
        eigenvalues=eig,
        jacobian=J,
        stable=bool(np.max(np.abs(eig)) < 1.0),
        residual=res,
        u=u,
        impact_loss=info["impact_loss_j"] / n,
        actuator_work=info["actuator_work_j"] / n,
        electrical_energy=info["electrical_energy_j"] / n,
        iterations=it,
        stride_map=smap,
        fixed=fixed,
        linearization=lin,
        circuit=circuit,
    )
