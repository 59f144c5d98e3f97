"""Simulation of the IPMC-driven compass-gait walker (chapter §8.4.1–8.4.2.1).

:func:`simulate_walk` integrates the hybrid dynamics of :mod:`ipmc.walker.dynamics` (compiled
fixed-step RK4 with exact landing on voltage switches and refined event location) and returns
a :class:`WalkResult`. A fall is a result (``fell``, ``fall_reason``, ``fall_time``), never an
exception. The model assembly and the kernel call live in :mod:`ipmc.walker._model`
(re-exported here under their old names).
"""

from __future__ import annotations

from ipmc._validate import check_int, check_positive
from ipmc.walker._model import (
    DEFAULT_MAX_SAMPLES,
    WalkResult,
    build_model,
    check_storage,
    default_x0,
    initial_state,
    result_from_kernel,
    run_kernel,
)
from ipmc.walker._model import DEFAULT_MIN_STEP_ANGLE as DEFAULT_MIN_STEP_ANGLE
from ipmc.walker._model import LEVEL_STARTS as LEVEL_STARTS
from ipmc.walker._model import Model as Model
from ipmc.walker._model import _rest_filter as _rest_filter
from ipmc.walker.drives import KIND_CALLABLE, as_drive
from ipmc.walker.params import WalkerParams

__all__ = ["WalkResult", "default_x0", "simulate_walk"]

# old private names, kept for callers outside this package
_initial_state = initial_state
_result_from_kernel = result_from_kernel


def simulate_walk(
    params: WalkerParams,
    actuator: object | None = None,
    drive: object = None,
    x0: object = None,
    n_steps: int = 20,
    max_time: float | None = None,
    *,
    coupling: str = "full",
    dt: float | None = None,
    min_step_angle: float = DEFAULT_MIN_STEP_ANGLE,
    max_step_time: float | None = None,
    record_every: int | None = None,
    max_samples: int = DEFAULT_MAX_SAMPLES,
) -> WalkResult:
    """Simulate the walker for ``n_steps`` heel strikes (chapter §8.4.1, Figs. 8.13–8.14).

    Parameters
    ----------
    params : WalkerParams
        Geometry, masses, slope.
    actuator : ipmc.actuator.LinearActuator or None
        The hip actuator (chapter: 4 parallel × 3 series Na⁺ units). None: no actuator.
    drive : SquareWave, StanceAngleSwitch, Passive or callable
        Voltage input. A callable ``(t, state) -> V`` gets ``state = [θ_st, θ_sw, ω_st, ω_sw,
        σ]`` (σ = +1 while leg A is in stance) and is integrated with scipy's DOP853.
    x0 : array_like of 4, Gait or None
        Initial [θ_st, θ_sw, ω_st, ω_sw] [rad, rad/s] (actuator at rest), or a
        :class:`~ipmc.walker.gait.Gait` to start on its periodic orbit; default
        :func:`default_x0`.
    n_steps : int
        Heel strikes to simulate.
    max_time : float, optional
        Time bound [s]; default ``n_steps`` × 30·√(l/g).
    coupling : {"full", "impedance"}
        Actuator model at the hip (:mod:`ipmc.walker.coupling`).
    dt : float, optional
        Integrator step [s]; default 0.02·√(l/g) (2 ms for the chapter's walker).
    min_step_angle : float
        Smallest inter-leg angle [rad] counted as a heel strike (smaller: scuff, ignored).
    max_step_time : float, optional
        A step longer than this [s] is a fall ("no heel strike"); default 20·√(l/g).
    record_every : int, optional
        Keep the time series at every ``record_every``-th integrator step. Default None:
        every step while at most ``max_samples`` rows are stored, then every 2nd, 4th, …
        (uniform decimation, so the series spans the whole walk). The per-step table
        (``steps``, ``summary()``) is never decimated. A fixed ``record_every`` whose series
        could exceed ``max_samples`` rows is refused up front (ParameterError with the
        numbers).
    max_samples : int
        Largest number of time-series rows kept (default 10⁶: 88 MB). A walk whose storage
        (series + per-step table) would exceed 512 MiB is refused up front.

    Returns
    -------
    WalkResult

    Examples
    --------
    >>> from ipmc.walker import WalkerParams, Passive
    >>> import math
    >>> p = WalkerParams.goswami(slope=math.radians(3.0))
    >>> r = simulate_walk(p, None, Passive(), n_steps=10)
    >>> r.fell, r.n_steps
    (False, 10)
    """
    check_int("n_steps", n_steps, 1)
    drive = as_drive(drive)
    model = build_model(
        params,
        actuator,
        drive,
        coupling=coupling,
        dt=dt,
        min_step_angle=min_step_angle,
        max_step_time=max_step_time,
    )
    if max_time is None:
        max_time = n_steps * 30.0 * model.params.time_scale
    check_positive("max_time", max_time, "s")
    s0, t0 = initial_state(model, x0)
    check_storage(model, t0, n_steps, t0 + max_time, record_every, max_samples)
    if model.kind == KIND_CALLABLE:
        from ipmc.walker._reference import simulate_reference

        return simulate_reference(model, drive, s0, t0, n_steps, t0 + max_time)
    out = run_kernel(
        model,
        s0,
        t0,
        n_steps,
        t0 + max_time,
        record=True,
        record_every=record_every,
        max_samples=max_samples,
    )
    return result_from_kernel(model, out)
