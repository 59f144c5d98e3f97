"""Walking control on the Poincaré map: LQR on the walker's return map (chapter §8.4.2.2–8.4.2.3).

Glue between the generic tools of :mod:`ipmc.poincare` and the walker's
:class:`~ipmc.walker.map.StrideMap`:

* :func:`chapter_experimental_map` — the preset of §8.4.2.1/§8.4.2.3: the experimental robot
  (9.6 g legs, 32.1 g hip, a = 42.9 mm, b = 56.9 mm, r_h = 11.3 mm, level ground), a 4 × 3 array
  of Na⁺ units, and the state-switched input (polarity flips when the stance-leg angle crosses
  ``switch_angle`` = 0, mid-stance), nominal amplitude u* = −2.5 V (the polarity that gives a
  stable gait, as in the walker's Fig. 8.14), full actuator coupling. The control parameter u of
  a step is the drive amplitude [V] of that step.
* :func:`design_feedback` — fixed point, checked Φ and Γ, stability limits, Q = diag(1/q_f²),
  python-control's dlqr, and the saturated per-step controller (``|u|`` ≤ 3 V, the electrolysis
  limit) → :class:`FeedbackDesign`.
* :func:`compare_runs` — open loop vs LQR from the same deviated start (optionally with a push,
  or on a mismatched plant: another slope / other parameters) → :class:`ControlComparison`.
* :func:`closed_loop_walk` — the time history (angles, voltage) of a run, replaying its
  per-step amplitudes in the walker's integrator (Fig. 8.16 a, c).
* :func:`compare_basins` — basins of attraction, open loop vs LQR, on a 2-D slice.

The section state is the walker's (``StrideMap.state_names``): the chapter's [hip angle,
stance rate, swing rate] plus the states of the actuator's force filter P1 (without them the
map is not a function of the state) and, with the full coupling, the two states of the
compliance filter. Convergence is measured on the chapter's three components
(:data:`~ipmc.walker.map.CHAPTER_SLICE`); Q weights all components by the chapter's rule.

Examples
--------
>>> d = design_feedback(chapter_experimental_map(), limit_steps=5)
>>> d.closed_loop_spectral_radius < d.open_loop_spectral_radius < 1.0
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ipmc import poincare as pc
from ipmc._validate import ELECTROLYSIS_LIMIT_V, check_int, check_positive
from ipmc.errors import ParameterError
from ipmc.walker.map import CHAPTER_SLICE, StrideMap

__all__ = [
    "BasinComparison",
    "CHAPTER_COMPONENTS",
    "CONTROLLERS",
    "PRESETS",
    "ControlComparison",
    "FeedbackDesign",
    "chapter_experimental_map",
    "closed_loop_walk",
    "compare_basins",
    "compare_runs",
    "design_feedback",
    "gait_control_study",
    "GaitControlStudy",
    "make_map",
    "perturbed_plant",
]

CHAPTER_COMPONENTS: tuple[int, ...] = tuple(range(CHAPTER_SLICE.start, CHAPTER_SLICE.stop))
"""Indices of the chapter's q = [hip angle, stance rate, swing rate] in the section state."""

DEFAULT_SWITCH_ANGLE = 0.0
"""Stance-leg switching angle [rad] of the preset (our choice: the chapter does not print it)."""

_CHECKED_STEPS = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6)
"""Relative steps of the checked linearisation (:func:`ipmc.poincare.linearize`'s default)."""

DEFAULT_AMPLITUDE = -2.5
"""Nominal drive amplitude [V] of the preset: the chapter's 2.5 V, in the polarity that walks."""


def chapter_experimental_map(
    *,
    amplitude: float = DEFAULT_AMPLITUDE,
    switch_angle: float = DEFAULT_SWITCH_ANGLE,
    slope: float = 0.0,
    coupling: str = "full",
    n_parallel: int = 4,
    n_series: int = 3,
    ion: str = "Na",
    inputs: str = "amplitude",
    **param_changes: float,
) -> StrideMap:
    """The return map of the chapter's experimental walker under the state-switched input.

    Parameters
    ----------
    amplitude : float
        Nominal drive amplitude u* [V], ``|u|`` ≤ 3 V. The chapter's magnitude 2.5 V; the sign picks
        the polarity (:class:`~ipmc.walker.drives.StanceAngleSwitch`): with a switch at
        mid-stance only −2.5 V gives a gait for this robot (+2.5 V falls while settling).
    switch_angle : float
        Stance-leg angle [rad] at which the polarity flips (not printed in the chapter; 0 =
        mid-stance is our choice, the most stable of {0, ±0.05, ±0.1} rad in the walker's
        Fig. 8.14 search; with ``|angle|`` ≥ 0.05 rad the stance leg never reaches the angle in a
        step and the input degenerates to a polarity flip at heel strike).
    slope : float
        Ground slope [rad] (0: level ground, as in the chapter). Changing it on the plant while
        the controller keeps the nominal design is the "slope change" disturbance.
    coupling : {"full", "impedance"}
        Actuator model at the hip (see :mod:`ipmc.walker.coupling`; design.md §6 default).
    n_parallel, n_series : int
        Units of the array (chapter §8.4.1: 4 × 3).
    ion : str
        Counterion of the units.
    inputs : {"amplitude", "amplitude+angle"}
        Per-step control input: the amplitude alone, or the amplitude and the switching
        angle (see :class:`~ipmc.walker.map.StrideMap`).
    **param_changes
        Further :class:`~ipmc.walker.params.WalkerParams` fields to change (e.g. ``m_hip``: a
        parameter mismatch).

    Examples
    --------
    >>> m = chapter_experimental_map()
    >>> m.state_names[:3], m.nominal_u
    (('hip_angle', 'stance_rate', 'swing_rate'), -2.5)
    """
    from ipmc.actuator import LinearActuator
    from ipmc.walker.drives import StanceAngleSwitch
    from ipmc.walker.params import WalkerParams

    params = WalkerParams.chapter_experimental(slope=slope, **param_changes)
    act = LinearActuator(ion=ion, n_parallel=n_parallel, n_series=n_series)
    drive = StanceAngleSwitch(angle=switch_angle, amplitude=amplitude)
    return StrideMap(params, act, drive, coupling=coupling, inputs=inputs)


PRESETS = {"chapter-experimental": chapter_experimental_map}
"""Named walker presets for :func:`make_map` and ``ipmc gait-control --preset``."""


def make_map(preset: str = "chapter-experimental", **kw: object) -> StrideMap:
    """The return map of a named preset (see :data:`PRESETS`).

    Examples
    --------
    >>> make_map("chapter-experimental").nominal_u
    -2.5
    """
    if preset not in PRESETS:
        raise ParameterError(f"preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    return PRESETS[preset](**kw)


@dataclass(frozen=True, slots=True, kw_only=True)
class FeedbackDesign:
    """An LQR design on the walker's return map (chapter §8.4.2.2, Eqs 8.3–8.4).

    Attributes
    ----------
    stride_map : StrideMap
        The nominal map the design is for.
    gait : ipmc.walker.gait.Gait
        The gait (``find_gait``), with its eigenvalues.
    fixed : ipmc.poincare.FixedPoint
        q*, u* from :func:`ipmc.poincare.fixed_point` (``gait.fixed``).
    lin : ipmc.poincare.Linearization
        Φ, Γ (checked central differences, ``gait.linearization``).
    limits : ipmc.poincare.StabilityLimits or None
        The stability limits Q was built from (None if Q was given).
    Q : ndarray
    r : float
    K, S, E : ndarray
        dlqr gain (δu = −K δq), Riccati solution, closed-loop eigenvalues.
    controller : ipmc.poincare.LinearFeedback
        u_k = sat(u* − K (q_k − q*)), saturated at ±3 V.
    """

    stride_map: StrideMap
    gait: object
    fixed: pc.FixedPoint
    lin: pc.Linearization
    limits: pc.StabilityLimits | None
    Q: np.ndarray
    r: float
    R: np.ndarray
    K: np.ndarray
    S: np.ndarray
    E: np.ndarray
    controller: pc.LinearFeedback

    @property
    def q_star(self) -> np.ndarray:
        return self.fixed.q

    @property
    def u_star(self) -> float:
        """Nominal amplitude u* [V] (first input)."""
        return float(self.fixed.u[0])

    @property
    def u_star_inputs(self) -> np.ndarray:
        """All nominal inputs ([V] or [V, rad])."""
        return self.fixed.u.copy()

    @property
    def n_inputs(self) -> int:
        return int(self.fixed.u.size)

    @property
    def open_loop_spectral_radius(self) -> float:
        return self.lin.spectral_radius

    @property
    def closed_loop_spectral_radius(self) -> float:
        return float(np.max(np.abs(self.E)))

    @property
    def open_loop(self) -> pc.OpenLoop:
        return pc.OpenLoop(self.u_star_inputs)

    def gated(self, *, n_samples: int = 24, n_steps: int = 30, seed: int = 0) -> pc.GatedFeedback:
        """The LQR gated to its sampled validity region (:func:`ipmc.poincare.gate_feedback`).

        Examples
        --------
        >>> d = design_feedback(chapter_experimental_map(), limit_steps=3)
        >>> g = d.gated(n_samples=4, n_steps=5)
        >>> bool(g.level > 0) and bool(g.active(d.q_star))
        True
        """
        return pc.gate_feedback(
            self.stride_map,
            self.controller,
            self.S,
            n_samples=n_samples,
            n_steps=n_steps,
            seed=seed,
        )

    def receding_horizon(
        self,
        *,
        horizon: int = 2,
        levels: int = 5,
        gate: pc.GatedFeedback | None = None,
        tol: float = 1e-3,
        lookahead: int = 400,
        replan_every: int = 1,
    ) -> pc.RecedingHorizon:
        """Receding-horizon control on the nonlinear stride map, warm-started from the LQR.

        Candidates at each corrective step: ``levels`` amplitudes evenly spread over the
        controller's limits plus u* (and, with two inputs, ``levels`` switching angles over
        ``angle_range`` plus the nominal one, in all combinations) — the input set
        :func:`compare_basins` searches for the controllable basin. The target set is
        ‖δq‖₂ < ``tol`` on the chapter's three components (the basins' criterion); plans are
        simulated up to ``lookahead`` steps and searched again every ``replan_every`` steps;
        the tail policies are ``gate`` (when given) and the LQR; Q, R and S of the tie-break
        cost are the LQR's. See :class:`ipmc.poincare.RecedingHorizon` (its basin contains the
        open-loop basin on the nominal map).

        Examples
        --------
        >>> d = design_feedback(chapter_experimental_map(), limit_steps=3)
        >>> mpc = d.receding_horizon(horizon=1, levels=3)
        >>> mpc.candidates.shape, mpc.n_plans
        ((4, 1), 6)
        """
        check_int("levels", levels, 2)
        return pc.RecedingHorizon(
            pmap=self.stride_map,
            warm_start=self.controller,
            S=self.S,
            Q=self.Q,
            R=self.R,
            candidates=self.input_set(levels),
            horizon=horizon,
            gate=gate,
            tol=tol,
            components=CHAPTER_COMPONENTS,
            lookahead=lookahead,
            replan_every=replan_every,
        )

    def input_set(self, levels: int = 3) -> np.ndarray:
        """Admissible inputs: ``levels`` per input over the controller's limits, plus u*.

        Shape (L, m), all combinations with two inputs (amplitude [V], switching angle [rad]).

        Examples
        --------
        >>> d = design_feedback(chapter_experimental_map(), limit_steps=3)
        >>> d.input_set(3).ravel().tolist()
        [-3.0, -2.5, 0.0, 3.0]
        """
        check_int("levels", levels, 2)
        c = self.controller
        lo = np.broadcast_to(np.asarray(c.u_min, dtype=float), (self.n_inputs,))
        hi = np.broadcast_to(np.asarray(c.u_max, dtype=float), (self.n_inputs,))
        axes = [
            np.unique(np.append(np.linspace(lo[k], hi[k], levels), self.fixed.u[k]))
            for k in range(self.n_inputs)
        ]
        return pc._input_grid(axes)

    def with_limits(
        self, du_max: float | None = None, *, u_min: float | None = None, u_max: float | None = None
    ) -> FeedbackDesign:
        """The same design with another saturation of the controller.

        ``du_max`` limits the feedback's authority to ``|u − u*|`` ≤ du_max [V]; ``u_min``/``u_max``
        set absolute limits [V] (within the electrolysis limits ±3 V).

        Examples
        --------
        >>> d = design_feedback(chapter_experimental_map(), limit_steps=3)
        >>> d2 = d.with_limits(0.25)
        >>> d2.controller.u_min, d2.controller.u_max
        (-2.75, -2.25)
        """
        lo = -ELECTROLYSIS_LIMIT_V if u_min is None else float(u_min)
        hi = ELECTROLYSIS_LIMIT_V if u_max is None else float(u_max)
        if du_max is not None:
            check_positive("du_max", du_max, "V")
            lo, hi = max(lo, self.u_star - du_max), min(hi, self.u_star + du_max)
        if not -ELECTROLYSIS_LIMIT_V <= lo < hi <= ELECTROLYSIS_LIMIT_V:
            raise ParameterError(
                f"limits [{lo:g}, {hi:g}] V must satisfy −3 ≤ low < high ≤ 3 V (electrolysis limit)"
            )
        from dataclasses import replace

        if self.n_inputs > 1:
            c = self.controller
            lo = np.concatenate([[lo], np.asarray(c.u_min, dtype=float)[1:]])
            hi = np.concatenate([[hi], np.asarray(c.u_max, dtype=float)[1:]])
        ctrl = pc.LinearFeedback(
            K=self.K, q_star=self.q_star, u_star=self.u_star_inputs, u_min=lo, u_max=hi
        )
        return replace(self, controller=ctrl)

    def summary(self) -> dict:
        """Matrices as nested lists and key scalars (JSON-friendly)."""
        return {
            "state_names": list(self.stride_map.state_names),
            "q_star": self.q_star.tolist(),
            "u_star_v": self.u_star,
            "Phi": self.lin.Phi.tolist(),
            "Gamma": (self.lin.Gamma.ravel() if self.n_inputs == 1 else self.lin.Gamma).tolist(),
            "jacobian_agreement": self.lin.agreement,
            "Q_diag": np.diag(self.Q).tolist(),
            "r": self.r,
            "R_diag": np.diag(self.R).tolist(),
            "input_names": list(getattr(self.stride_map, "input_names", ("amplitude_v",))),
            "K": (self.K.ravel() if self.n_inputs == 1 else self.K).tolist(),
            "open_loop_spectral_radius": self.open_loop_spectral_radius,
            "closed_loop_spectral_radius": self.closed_loop_spectral_radius,
            "gait_spectral_radius": float(np.max(np.abs(self.gait.eigenvalues))),
            "stability_limits": None if self.limits is None else self.limits.limits.tolist(),
        }


def design_feedback(
    stride_map: StrideMap,
    *,
    r: float = 1.0,
    Q: np.ndarray | None = None,
    u_star: float | None = None,
    limit_steps: int = 10,
    u_limits: tuple[float, float] = (-ELECTROLYSIS_LIMIT_V, ELECTROLYSIS_LIMIT_V),
    du_max: float | None = None,
    guess: np.ndarray | None = None,
    r_angle: float | None = None,
) -> FeedbackDesign:
    """LQR on the walker's return map by the chapter's procedure (§8.4.2.3).

    1. Gait: :func:`~ipmc.walker.gait.find_gait` (settling, then
       :func:`ipmc.poincare.fixed_point` with the walker's scaling).
    2. Φ, Γ by :func:`ipmc.poincare.linearize` inside the same call (two step sizes must agree
       to 1e-5): one solve, one linearisation.
    3. Q = diag(1/q_f²) from :func:`ipmc.poincare.stability_limits` (each component perturbed
       alone, ``limit_steps`` steps without falling), unless ``Q`` is given.
    4. K from python-control's dlqr with weight ``r``; the controller saturates at ``u_limits``.

    Parameters
    ----------
    stride_map : StrideMap
    r : float
        Input weight [1/V²] (chapter: 1.0, "adjusted manually").
    Q : array, optional
        State weight (default from stability limits).
    u_star : float, optional
        Nominal amplitude [V] (default ``stride_map.nominal_u``).
    limit_steps : int
        Steps a perturbed start must survive in the stability-limit search.
    u_limits : (float, float)
        Saturation of the amplitude [V] (default the electrolysis limits ±3 V).
    du_max : float, optional
        Further limit on the feedback's authority, ``|u − u*|`` ≤ du_max [V] (see
        :meth:`FeedbackDesign.with_limits`).
    guess : array, optional
        Starting section state for the gait search.
    r_angle : float, optional
        With a two-input map (``inputs="amplitude+angle"``): the weight of the switching angle
        [1/rad²]; R = diag(r, r_angle). Default r · (3 V / half the angle range)², the same
        weight per fraction of each input's admissible range (Bryson's rule on the ranges).

    Returns
    -------
    FeedbackDesign

    Examples
    --------
    >>> d = design_feedback(chapter_experimental_map(), r=1.0, limit_steps=3)
    >>> d.K.shape, bool(d.lin.agreement < 1e-5)
    ((1, 8), True)
    """
    from ipmc.walker.gait import find_gait

    check_positive("r", r)
    check_int("limit_steps", limit_steps, 1)
    lo, hi = (float(u_limits[0]), float(u_limits[1]))
    if not -ELECTROLYSIS_LIMIT_V <= lo < hi <= ELECTROLYSIS_LIMIT_V:
        raise ParameterError(
            f"u_limits = {u_limits!r} V must satisfy −3 ≤ low < high ≤ 3 V (electrolysis limit)"
        )
    u_amp = stride_map.nominal_u if u_star is None else float(u_star)
    two = getattr(stride_map, "inputs", "amplitude") == "amplitude+angle"
    u0 = np.array([u_amp, stride_map.nominal_inputs[1]]) if two else u_amp
    gait = find_gait(
        stride_map.params,
        stride_map.actuator,
        stride_map.drive,
        guess,
        u=u0,
        stride_map=stride_map,
        rel_steps=_CHECKED_STEPS,
        jacobian_tol=1e-5,
        jacobian_inputs=True,
    )
    fixed, lin = gait.fixed, gait.linearization
    limits = None
    if Q is None:
        limits = pc.stability_limits(stride_map, fixed.q, u0, n_steps=limit_steps)
        Q = pc.weights_from_limits(limits)
    if du_max is not None:
        check_positive("du_max", du_max, "V")
        lo, hi = max(lo, u_amp - du_max), min(hi, u_amp + du_max)
    if two:
        a_lo, a_hi = stride_map.angle_range
        if r_angle is None:
            r_angle = r * (ELECTROLYSIS_LIMIT_V / (0.5 * (a_hi - a_lo))) ** 2
        check_positive("r_angle", r_angle, "1/rad²")
        R = np.diag([float(r), float(r_angle)])
        u_lo, u_hi = np.array([lo, a_lo]), np.array([hi, a_hi])
    else:
        R = np.array([[float(r)]])
        u_lo, u_hi = lo, hi
    K, S, E = pc.dlqr(lin.Phi, lin.Gamma, Q, R)
    ctrl = pc.LinearFeedback(K=K, q_star=fixed.q, u_star=u0, u_min=u_lo, u_max=u_hi)
    return FeedbackDesign(
        stride_map=stride_map,
        gait=gait,
        fixed=fixed,
        lin=lin,
        limits=limits,
        Q=np.asarray(Q, dtype=float),
        r=float(r),
        R=R,
        K=K,
        S=S,
        E=E,
        controller=ctrl,
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class ControlComparison:
    """Open loop vs LQR from the same start (chapter Fig. 8.16 b, c).

    Attributes
    ----------
    open, lqr : ipmc.poincare.Trajectory
    dq0 : ndarray
        Initial deviation from q*.
    tol : float
        Convergence threshold on ‖δq‖₂ over the chapter's three components.
    """

    open: pc.Trajectory
    lqr: pc.Trajectory
    dq0: np.ndarray
    tol: float

    @property
    def steps_to_converge_open(self) -> int | None:
        return self.open.steps_to_converge(self.tol)

    @property
    def steps_to_converge_lqr(self) -> int | None:
        return self.lqr.steps_to_converge(self.tol)

    def to_pandas(self):
        """Columns ``step, dq1_open, dq1_lqr, voltage_lqr_v`` (+ norms and open-loop voltage)."""
        import pandas as pd

        n = max(self.open.q.shape[0], self.lqr.q.shape[0])

        def pad(x: np.ndarray) -> np.ndarray:
            out = np.full(n, np.nan)
            out[: x.size] = x
            return out

        return pd.DataFrame(
            {
                "step": np.arange(n),
                "dq1_open": pad(self.open.q[:, 0] - self.open.q_star[0]),
                "dq1_lqr": pad(self.lqr.q[:, 0] - self.lqr.q_star[0]),
                "voltage_lqr_v": pad(self.lqr.u[:, 0]),
                "voltage_open_v": pad(self.open.u[:, 0]),
                "dq_norm_open": pad(self.open.dq_norm),
                "dq_norm_lqr": pad(self.lqr.dq_norm),
            }
        )

    def summary(self) -> dict:
        so, sl = self.steps_to_converge_open, self.steps_to_converge_lqr
        return {
            "steps_to_converge_open": -1 if so is None else so,
            "steps_to_converge_lqr": -1 if sl is None else sl,
            "fell_open": self.open.fell,
            "fell_lqr": self.lqr.fell,
            "tol": self.tol,
        }


def _deviation(design: FeedbackDesign, dq0: Sequence[float] | float | None) -> np.ndarray:
    n = design.q_star.size
    if dq0 is None:
        # default: half the stability limit of the hip angle, in the direction it is smaller
        lim = design.limits
        d = 0.5 * float(lim.limits[0]) if lim is not None else 0.1 * abs(design.q_star[0])
        out = np.zeros(n)
        out[0] = d if lim is None or lim.positive[0] <= lim.negative[0] else -d
        return out
    a = np.atleast_1d(np.asarray(dq0, dtype=float))
    if a.size > n:
        raise ParameterError(f"dq0 has {a.size} components, the section state has {n}")
    out = np.zeros(n)
    out[: a.size] = a
    return out


def compare_runs(
    design: FeedbackDesign,
    dq0: Sequence[float] | None = None,
    n_steps: int = 300,
    *,
    pushes: Sequence[pc.Push] = (),
    plant: StrideMap | None = None,
    tol: float = 1e-3,
) -> ControlComparison:
    """Open loop (u = u*) and LQR from q* + dq0 on the same plant.

    Parameters
    ----------
    design : FeedbackDesign
    dq0 : sequence of float, optional
        Initial deviation (leading components; the rest 0). Default: half the hip-angle
        stability limit.
    n_steps : int
        Steps to run.
    pushes : sequence of ipmc.poincare.Push
        Impulsive disturbances on the section state (leading components; the rest 0).
    plant : StrideMap, optional
        The plant actually walked (another slope or parameters: a mismatch); default the
        design's map.
    tol : float
        ‖δq‖₂ threshold (chapter's three components) for "converged".

    Examples
    --------
    >>> d = design_feedback(chapter_experimental_map(), limit_steps=3)
    >>> c = compare_runs(d, [0.002], n_steps=300)
    >>> c.steps_to_converge_lqr < c.steps_to_converge_open
    True
    """
    check_int("n_steps", n_steps, 1)
    plant = design.stride_map if plant is None else plant
    d = _deviation(design, dq0)
    q0 = design.q_star + d
    n = design.q_star.size
    padded = []
    for p in pushes:
        if p.dq.size > n:
            raise ParameterError(f"push dq has {p.dq.size} components, the section state has {n}")
        padded.append(
            pc.Push(at_step=p.at_step, dq=np.concatenate([p.dq, np.zeros(n - p.dq.size)]))
        )
    kw = dict(q_star=design.q_star, pushes=padded, components=CHAPTER_COMPONENTS)
    ol = pc.simulate(plant, design.open_loop, q0, n_steps, **kw)
    lq = pc.simulate(plant, design.controller, q0, n_steps, **kw)
    return ControlComparison(open=ol, lqr=lq, dq0=d, tol=tol)


def closed_loop_walk(stride_map: StrideMap, trajectory: pc.Trajectory):
    """Time history of a section-level run: replays its per-step amplitudes in the integrator.

    Returns the walker's :class:`~ipmc.walker.simulate.WalkResult` (angles, voltage, …) of the
    run that starts at ``trajectory.q[0]`` and applies ``trajectory.u[k]`` during step k. Since
    the map is the same integrator, the heel-strike states of the result equal the trajectory's
    section states (checked in the tests).

    Examples
    --------
    >>> d = design_feedback(chapter_experimental_map(), limit_steps=3)
    >>> walk = closed_loop_walk(d.stride_map, compare_runs(d, n_steps=4).lqr)
    >>> walk.n_steps, walk.fell
    (4, False)
    """
    from ipmc.walker import dynamics as dyn
    from ipmc.walker._model import result_from_kernel, run_kernel

    m = stride_map.model
    n = trajectory.u.shape[0]
    if trajectory.u.shape[1] > 1:
        raise ParameterError(
            "closed_loop_walk replays per-step amplitudes only; a run with per-step switching "
            "angles cannot be replayed in one kernel call (it holds one switching angle)"
        )
    if n == 0:
        raise ParameterError("the trajectory has no steps to replay")
    s0, t0 = stride_map.kernel_state(trajectory.q[0])
    tmax = t0 + stride_map.steps * n * m.mech[dyn.TMAX] * 1.01
    amps = np.repeat(trajectory.u[:, 0], stride_map.steps)
    out = run_kernel(m, s0, t0, n * stride_map.steps, tmax, amps=amps, record=True)
    return result_from_kernel(m, out)


CONTROLLERS = ("lqr", "gated-lqr", "mpc")
"""Per-step controllers :func:`compare_basins` and ``ipmc gait-control --controller`` know."""


def _key(name: str) -> str:
    return name.replace("-", "_")


@dataclass(frozen=True, slots=True, kw_only=True)
class BasinComparison:
    """Basins on one slice: open loop, the controllable basin and each controller.

    Attributes
    ----------
    basins : dict of str to ipmc.poincare.Basin
        ``"open"``, ``"controllable"`` (when computed) and one per controller (names of
        :data:`CONTROLLERS`), all on the same grid.
    depth : int
        Corrective steps K searched for the controllable basin.
    inputs : ndarray
        The admissible input set searched per step, shape (L, m).
    n_first_step_falls : int
        Grid starts outside the controllable basin that fall within the first step under
        *every* input of a 9-level-per-input admissible set: no per-step controller can save
        them (the input of the first step is all it has before the fall).
    n_outside : int
        Grid starts outside the controllable basin.
    tol : float
        Convergence threshold on ‖δq‖₂ (chapter's three components).
    """

    basins: dict
    depth: int
    inputs: np.ndarray
    n_first_step_falls: int
    n_outside: int
    tol: float

    def __iter__(self):
        import warnings

        warnings.warn(
            "unpacking compare_basins() as (open, lqr) is deprecated; use result.basins[name]",
            DeprecationWarning,
            stacklevel=2,
        )
        return iter((self.basins["open"], self.basins.get("lqr")))

    @property
    def controllers(self) -> tuple[str, ...]:
        return tuple(k for k in self.basins if k not in ("open", "controllable"))

    def common(self) -> np.ndarray:
        """Starts every basin contains (open loop and all controllers)."""
        m = self.basins["open"].converged.copy()
        for k in self.controllers:
            m &= self.basins[k].converged
        return m

    def summary(self) -> dict:
        """Areas [rad²/s], fractions of the grid and of the controllable basin, mean steps."""
        out: dict = {}
        ref = self.basins.get("controllable")
        common = self.common()
        for name, b in self.basins.items():
            k = _key(name)
            out[f"basin_area_{k}"] = float(b.area)
            out[f"basin_fraction_{k}"] = float(b.fraction)
            if ref is not None and ref.area > 0:
                out[f"fraction_of_controllable_{k}"] = float(b.area / ref.area)
            if name != "controllable":
                s = b.steps[common]
                out[f"mean_steps_common_{k}"] = float(s.mean()) if s.size else None
        out["n_common"] = int(common.sum())
        out["grid"] = int(self.basins["open"].converged.shape[0])
        out["depth"] = int(self.depth)
        out["n_inputs_searched"] = int(self.inputs.shape[0])
        out["n_outside_controllable"] = int(self.n_outside)
        out["n_first_step_falls"] = int(self.n_first_step_falls)
        out["tol"] = float(self.tol)
        return out

    def to_pandas(self):
        """One row per grid point: the perturbation and each basin's converged / fell / steps."""
        import pandas as pd

        b0 = self.basins["open"]
        ni, nj = (b0.state_names[k] for k in b0.slice)
        I, J = np.meshgrid(b0.axis_i, b0.axis_j, indexing="ij")
        d = {f"d_{ni}": I.ravel(), f"d_{nj}": J.ravel()}
        for name, b in self.basins.items():
            k = _key(name)
            d[f"converged_{k}"] = b.converged.ravel()
            d[f"fell_{k}"] = b.fell.ravel()
            d[f"steps_{k}"] = b.steps.ravel()
        return pd.DataFrame(d)

    def plot(self, axes=None):
        """One panel per basin (same slice and colours): converges / neither / falls."""
        import matplotlib.pyplot as plt
        from matplotlib.colors import ListedColormap

        names = list(self.basins)
        if axes is None:
            _, axes = plt.subplots(1, len(names), figsize=(3.3 * len(names), 3.4), sharey=True)
        axes = np.atleast_1d(axes)
        # colour-blind safe (Okabe–Ito): falls vermillion, neither light grey, converges blue
        cmap = ListedColormap(["#D55E00", "#DDDDDD", "#0072B2"])
        for ax, name in zip(axes, names, strict=False):
            b = self.basins[name]
            code = np.where(b.converged, 2, np.where(b.fell, 0, 1))
            ax.pcolormesh(b.axis_j, b.axis_i, code, shading="nearest", vmin=0, vmax=2, cmap=cmap)
            ax.set_title(f"{name}: {b.area:.3g} ({100 * b.fraction:.0f} %)", fontsize=8)
            nj = b.state_names[b.slice[1]]
            ax.set_xlabel(f"δ {nj}")
        b0 = self.basins["open"]
        axes[0].set_ylabel(f"δ {b0.state_names[b0.slice[0]]}")
        return axes


def _first_step_falls(design: FeedbackDesign, plant: StrideMap, b: pc.Basin) -> tuple[int, int]:
    """Starts outside ``b`` that fall in the first step under every input of a fine set."""
    c = design.controller
    lo = np.broadcast_to(np.asarray(c.u_min, dtype=float), (design.n_inputs,))
    hi = np.broadcast_to(np.asarray(c.u_max, dtype=float), (design.n_inputs,))
    U = pc._input_grid([np.linspace(lo[k], hi[k], 9) for k in range(design.n_inputs)])
    i, j = b.slice
    outside = np.argwhere(~b.converged)
    nu = U.shape[0]
    per_call = max(1, 8192 // nu)  # starts per batched call (bounded memory)
    n_all = 0
    for k in range(0, outside.shape[0], per_call):
        part = outside[k : k + per_call]
        Q = np.repeat(design.q_star[None, :], part.shape[0], axis=0)
        Q[:, i] += b.axis_i[part[:, 0]]
        Q[:, j] += b.axis_j[part[:, 1]]
        # every start under every input of U: rows start-major, nu inputs each
        _, fell = pc._step_rows(plant, np.repeat(Q, nu, axis=0), np.tile(U, (part.shape[0], 1)))
        n_all += int(np.sum(np.all(np.asarray(fell).reshape(part.shape[0], nu), axis=1)))
    return n_all, int(outside.shape[0])


def compare_basins(
    design: FeedbackDesign,
    grid: int = 11,
    *,
    slice: tuple[int, int] = (0, 1),  # noqa: A002
    half_width: Sequence[float] | None = None,
    n_steps: int = 400,
    tol: float = 1e-3,
    plant: StrideMap | None = None,
    workers: int | None = None,
    controllers: Sequence[str] = ("lqr",),
    controllable: bool = True,
    depth: int = 2,
    levels: int = 3,
    horizon: int = 2,
    replan_every: int = 5,
    executor: str | None = None,
    scheduler: str | None = None,
    store: str | None = None,
) -> BasinComparison:
    """Basins on a 2-D slice: open loop, the controllable basin and each controller.

    The default slice is (hip angle, stance rate) spanning ± 2 × the stability limits of those
    components (a region where the open loop partly falls). ``n_steps`` must be long enough for
    the slow open loop to reach ``tol``.

    The controllable basin (:func:`ipmc.poincare.controllable_basin`) is searched over the
    admissible inputs ``levels`` values per input spread over the controller's limits, plus
    u* (with two inputs, all combinations), ``depth`` corrective steps, followed by the gated
    LQR; it is an inner approximation of the true controllable set and contains the open-loop
    basin by construction.

    Parameters
    ----------
    design : FeedbackDesign
        The nominal design (its map, LQR, limits).
    grid : int
        Grid points per axis.
    slice : (int, int)
        Section components of the slice.
    half_width : (float, float), optional
        Slice half widths (default 2 × the stability limits).
    n_steps : int
        Steps allowed to converge.
    tol : float
        Convergence threshold on ‖δq‖₂ (chapter's three components).
    plant : StrideMap, optional
        The plant walked (default the design's map).
    workers : int, optional
        Worker processes of the sweep engine (see :func:`ipmc.poincare.basin`).
    controllers : sequence of {"lqr", "gated-lqr", "mpc"}
        Controllers whose basins are computed.
    controllable : bool
        Also compute the controllable basin.
    depth : int
        Corrective steps K of the controllable-basin search.
    levels : int
        Input levels per input of the controllable-basin search and the receding horizon.
    horizon : int
        Corrective steps H of the receding-horizon controller (with ``horizon`` ≥ ``depth``
        its basin contains the controllable basin on the nominal map).
    replan_every : int
        The receding-horizon controller searches for an earlier-arriving plan every this many
        steps (1: every step; the never-shrinking property holds for every value).
    executor, scheduler : str, optional
        Sweep engine executor / Dask scheduler (see :func:`ipmc.poincare.basin`).
    store : str, optional
        Result store path F; each basin is kept in its own file ``F-<name>.sqlite`` (resume).

    Returns
    -------
    BasinComparison

    Examples
    --------
    >>> d = design_feedback(chapter_experimental_map(), limit_steps=3)
    >>> c = compare_basins(d, grid=3, n_steps=50, controllable=False)
    >>> c.basins["open"].converged.shape, sorted(c.basins)
    ((3, 3), ['lqr', 'open'])
    """
    from pathlib import Path

    check_int("grid", grid, 2)
    check_int("depth", depth, 0)
    check_int("levels", levels, 2)
    for c in controllers:
        if c not in CONTROLLERS:
            raise ParameterError(f"controllers must be among {', '.join(CONTROLLERS)}, got {c!r}")
    plant = design.stride_map if plant is None else plant
    i, j = slice
    if half_width is None:
        if design.limits is None:
            raise ParameterError("give half_width (the design has no stability limits)")
        lim = design.limits.limits
        half_width = tuple(
            2.0 * float(lim[k]) if math.isfinite(lim[k]) else 0.5 * abs(design.q_star[k]) or 0.1
            for k in (i, j)
        )

    def where(name: str) -> str | None:
        if store is None:
            return None
        p = Path(store)
        return str(p.with_name(f"{p.stem}-{name}{p.suffix or '.sqlite'}"))

    kw = dict(
        q_star=design.q_star,
        half_width=half_width,
        n_steps=n_steps,
        tol=tol,
        workers=workers,
        components=CHAPTER_COMPONENTS,
        executor=executor,
        scheduler=scheduler,
    )
    basins: dict = {
        "open": pc.basin(plant, design.open_loop, (i, j), (grid, grid), store=where("open"), **kw)
    }
    gate = None
    if controllable or any(c in ("gated-lqr", "mpc") for c in controllers):
        gate = design.gated()
    U = design.input_set(levels)
    if controllable:
        basins["controllable"] = pc.controllable_basin(
            plant,
            (i, j),
            (grid, grid),
            u_star=design.u_star_inputs,
            inputs=U,
            depth=depth,
            tail=gate,
            store=where("controllable"),
            **kw,
        )
    laws = {
        "lqr": lambda: design.controller,
        "gated-lqr": lambda: gate,
        "mpc": lambda: design.receding_horizon(
            horizon=horizon,
            levels=levels,
            gate=gate,
            tol=tol,
            lookahead=n_steps,
            replan_every=replan_every,
        ),
    }
    for name in controllers:
        basins[name] = pc.basin(
            plant, laws[name](), (i, j), (grid, grid), store=where(_key(name)), **kw
        )
    ref = basins.get("controllable", basins["open"])
    n_all, n_out = _first_step_falls(design, plant, ref)
    return BasinComparison(
        basins=basins,
        depth=int(depth),
        inputs=U,
        n_first_step_falls=n_all,
        n_outside=n_out,
        tol=float(tol),
    )


_MISMATCH_FIELDS = ("m_leg", "m_hip", "a", "b", "r_hip")
"""Plant parameters a mismatch study may scale."""


def perturbed_plant(
    stride_map: StrideMap, *, slope: float = 0.0, mismatch: dict[str, float] | None = None
) -> StrideMap | None:
    """The plant actually walked: ``stride_map`` on another slope / with scaled parameters.

    Parameters
    ----------
    stride_map : StrideMap
        The nominal map.
    slope : float
        Ground slope [rad] of the plant (0: the nominal level ground).
    mismatch : dict of str to float, optional
        Factors on the parameters in ``m_leg, m_hip, a, b, r_hip``.

    Returns
    -------
    StrideMap or None
        None when nothing is changed (the plant is the nominal map).

    Examples
    --------
    >>> p = perturbed_plant(chapter_experimental_map(), mismatch={"m_hip": 1.1})
    >>> round(p.params.m_hip / chapter_experimental_map().params.m_hip, 6)
    1.1
    """
    from dataclasses import replace

    mismatch = dict(mismatch or {})
    for k, f in mismatch.items():
        if k not in _MISMATCH_FIELDS:
            raise ParameterError(
                f"mismatch field must be one of {', '.join(_MISMATCH_FIELDS)}, got {k!r}"
            )
        if not (f > 0 and math.isfinite(f)):
            raise ParameterError(f"mismatch factor of {k} must be finite and > 0, got {f!r}")
    if not slope and not mismatch:
        return None
    p = stride_map.params
    changes = {k: getattr(p, k) * f for k, f in mismatch.items()}
    if slope:
        changes["slope"] = slope
    newp = replace(p, **changes, l=None) if {"a", "b"} & changes.keys() else replace(p, **changes)
    return StrideMap(
        newp,
        stride_map.actuator,
        stride_map.drive,
        coupling=stride_map.coupling_name,
        inputs=stride_map.inputs,
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class GaitControlStudy:
    """What ``ipmc gait-control`` computes: the design, a run comparison and basins.

    Attributes
    ----------
    preset : str
    design : FeedbackDesign
    comparison : ControlComparison
        Open loop vs LQR from the same start.
    basins : BasinComparison or None
    """

    preset: str
    design: FeedbackDesign
    comparison: ControlComparison
    basins: BasinComparison | None

    def summary(self) -> dict:
        """The design, the convergence keys and ``basin_area_<name>`` (None without basins)."""
        s = self.comparison.summary()
        out = {"preset": self.preset, **self.design.summary()}
        for k in ("steps_to_converge_open", "steps_to_converge_lqr"):
            out[k] = None if s[k] < 0 else int(s[k])
        out["fell_open"] = bool(s["fell_open"])
        out["fell_lqr"] = bool(s["fell_lqr"])
        out["initial_deviation"] = self.comparison.dq0.tolist()
        if self.basins is None:
            out["basin_area_open"] = None
            out["basin_area_lqr"] = None
        else:
            out.update(self.basins.summary())
            out["basin_grid"] = out["grid"]
        return out

    def to_pandas(self):
        """The per-step table of the run comparison."""
        return self.comparison.to_pandas()

    def plot(self, ax=None):
        """δq1 per step, open loop and LQR."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(7, 4))
        df = self.to_pandas()
        ax.plot(df["step"], df["dq1_open"], label="open loop")
        ax.plot(df["step"], df["dq1_lqr"], label="LQR")
        ax.set_xlabel("step k")
        ax.set_ylabel("δq1 [rad]")
        ax.legend()
        return ax


def gait_control_study(
    preset: str = "chapter-experimental",
    *,
    r: float = 1.0,
    coupling: str = "full",
    inputs: str = "amplitude",
    du_max: float | None = None,
    dq0: Sequence[float] | None = None,
    pushes: Sequence[pc.Push] = (),
    slope: float = 0.0,
    mismatch: dict[str, float] | None = None,
    n_steps: int = 300,
    tol: float = 1e-3,
    basin_grid: int = 0,
    controllers: Sequence[str] = ("lqr",),
    depth: int = 2,
    workers: int | None = None,
    executor: str | None = None,
    scheduler: str | None = None,
    store: str | None = None,
) -> GaitControlStudy:
    """Design, compare runs and (optionally) basins: the whole ``ipmc gait-control`` study.

    Parameters
    ----------
    preset : str
        Walker preset (:data:`PRESETS`).
    r : float
        LQR input weight [1/V²].
    coupling : {"full", "impedance"}
        Actuator coupling.
    inputs : {"amplitude", "amplitude+angle"}
        Per-step control inputs.
    du_max : float, optional
        Limit on the feedback's authority [V].
    dq0 : sequence of float, optional
        Initial deviation (see :func:`compare_runs`).
    pushes : sequence of ipmc.poincare.Push
        Pushes during the runs.
    slope : float
        Plant slope [rad] (the design stays on the nominal ground).
    mismatch : dict, optional
        Plant parameter factors (see :func:`perturbed_plant`).
    n_steps : int
        Steps of the run comparison.
    tol : float
        Convergence threshold on ‖δq‖₂.
    basin_grid : int
        Basins on an N × N grid (0: none).
    controllers : sequence of str
        Controllers compared in the basins (:data:`CONTROLLERS`).
    depth : int
        Corrective steps K of the controllable-basin search; the receding horizon uses
        H = max(K, 1) corrective steps over the same inputs (so its basin contains the
        controllable one).
    workers, executor, scheduler, store
        Sweep engine settings of the basins (see :func:`compare_basins`).

    Returns
    -------
    GaitControlStudy

    Examples
    --------
    >>> st = gait_control_study(n_steps=20)
    >>> sorted(k for k in st.summary() if k.startswith("basin_area"))
    ['basin_area_lqr', 'basin_area_open']
    """
    check_int("basin_grid", basin_grid, 0)
    if basin_grid == 1:
        raise ParameterError(f"basin grid must be 0 (off) or ≥ 2, got {basin_grid}")
    smap = make_map(preset, coupling=coupling, inputs=inputs)
    design = design_feedback(smap, r=r, du_max=du_max)
    plant = perturbed_plant(smap, slope=slope, mismatch=mismatch)
    cmp = compare_runs(design, dq0, n_steps, pushes=pushes, plant=plant, tol=tol)
    basins = None
    if basin_grid:
        basins = compare_basins(
            design,
            grid=basin_grid,
            plant=plant,
            controllers=tuple(controllers),
            depth=depth,
            horizon=max(depth, 1),
            workers=workers,
            executor=executor,
            scheduler=scheduler,
            store=store,
        )
    return GaitControlStudy(preset=preset, design=design, comparison=cmp, basins=basins)
