"""Simulation of the snake-like swimmer (chapter §8.5): :func:`simulate_swim`, :func:`simulate_stroke`."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ipmc._validate import check_int, check_positive, check_range
from ipmc.drives import SquareWave, TravellingWave
from ipmc.errors import ConvergenceError, ParameterError
from ipmc.swimmer.drives import Drive, as_drive, sample
from ipmc.swimmer.dynamics import N_ACC, build_model, integrate, integrate_kinematic
from ipmc.swimmer.fluid import StokesRFT, StripTheory
from ipmc.swimmer.params import SwimmerParams

__all__ = [
    "SwimResult",
    "StrokeResult",
    "simulate_swim",
    "simulate_stroke",
    "cycle_window",
    "swim_point",
    "MAX_SAMPLES",
    "MAX_STEPS",
]

MAX_SAMPLES = 2_000_000
"""Default limit on the samples a swimmer run stores (≈ 0.5 GB for the chapter robot)."""

MAX_STEPS = 200_000_000
"""Default limit on the RK4 steps of one swimmer run (tens of minutes of compute)."""

_CHUNK_STEPS = 1 << 16
"""The drive is sampled and integrated this many steps at a time (bounded memory)."""


def _nodes(params: SwimmerParams, head: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """Node positions (N, n_links + 1, 2): head tip, joints, tail tip."""
    L = np.asarray(params.link_lengths)
    e = np.stack([np.cos(headings), np.sin(headings)], axis=-1)  # (N, nl, 2)
    steps = -L[None, :, None] * e
    return np.concatenate([head[:, None, :], head[:, None, :] + np.cumsum(steps, axis=1)], axis=1)


def _centroid(params: SwimmerParams, nodes: np.ndarray) -> np.ndarray:
    L = np.asarray(params.link_lengths)
    mid = 0.5 * (nodes[:, 1:] + nodes[:, :-1])
    return np.einsum("i,nic->nc", L / L.sum(), mid)


def cycle_window(
    time: np.ndarray, period: float | None, transient: float | None = None
) -> tuple[int, int, int]:
    """Sample indices (start, stop) of whole cycles after the start-up transient, and their count.

    The transient is ``max(2 periods, 25 % of the run)`` rounded up to whole cycles unless given
    [s]; at least one whole cycle is kept. Without a period the window is the part of the run
    after the transient (default 25 %) and the cycle count is 0.

    Examples
    --------
    >>> t = np.linspace(0, 60, 6001)
    >>> cycle_window(t, 2.0)
    (1600, 6000, 22)
    """
    T_end = float(time[-1] - time[0])
    dt = float(time[1] - time[0])
    if period is None:
        t0 = 0.25 * T_end if transient is None else float(transient)
        return int(round(t0 / dt)), time.size - 1, 0
    total = int(math.floor(T_end / period + 1e-9))
    if total < 1:
        raise ParameterError(
            f"duration {T_end:g} s is shorter than one drive period ({period:g} s); "
            f"simulate at least one whole cycle to average over"
        )
    t_skip = max(2 * period, 0.25 * T_end) if transient is None else float(transient)
    skip = min(int(math.ceil(t_skip / period - 1e-9)), total - 1)
    n = total - skip
    i0 = int(round(skip * period / dt))
    i1 = int(round(total * period / dt))
    return i0, i1, n


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class SwimResult:
    """Outcome of :func:`simulate_swim` (SI units; N samples, n links, n − 1 joints).

    Attributes
    ----------
    time : (N,) [s]
    nodes : (N, n + 1, 2) [m] — head tip, joints, tail tip.
    headings : (N, n) [rad] — link headings θ_i.
    joint_angles, joint_rates : (N, n − 1) [rad], [rad/s] — φ_j = θ_{j+1} − θ_j.
    qdot : (N, n + 2) — ẋ, ẏ [m/s] of the head tip and θ̇_i [rad/s].
    voltages, currents : (N, n − 1) [V], [A] per joint.
    moments : (N, n − 1) [N·m] — IPMC (active) moment per joint.
    power : (N,) [W] — electrical power Σ v_j i_j.
    electrical_energy, actuator_work, damping_loss, fluid_work : (N,) [J] — running integrals
        of Σ v i, Σ τ_act φ̇, Σ c φ̇² and of the fluid force power Σ∫ f·v (≤ 0).
    momentum : (N, 2) [kg·m/s] — generalised momenta of x, y: body + fluid (inertial fluid;
        zeros for Stokes).
    kinetic_energy, elastic_energy : (N,) [J] — ½ q̇ᵀMq̇ (body + added mass) and ½ Σ k φ².
    period : float or None — drive period [s] (None for an aperiodic drive).
    params : SwimmerParams — the swimmer that was simulated.
    fluid : StripTheory or StokesRFT — the fluid model used.
    ions : tuple of str — ion name per joint.
    dt : float — RK4 step [s] actually used (the samples are a multiple of it apart).
    ok : bool — False when the integration diverged (the arrays stop there).
    failure : str — why it diverged ("" when ``ok``).
    """

    time: np.ndarray
    nodes: np.ndarray
    headings: np.ndarray
    joint_angles: np.ndarray
    joint_rates: np.ndarray
    qdot: np.ndarray
    voltages: np.ndarray
    currents: np.ndarray
    moments: np.ndarray
    power: np.ndarray
    electrical_energy: np.ndarray
    actuator_work: np.ndarray
    damping_loss: np.ndarray
    fluid_work: np.ndarray
    momentum: np.ndarray
    kinetic_energy: np.ndarray
    elastic_energy: np.ndarray
    period: float | None
    params: SwimmerParams
    fluid: StripTheory | StokesRFT
    ions: tuple[str, ...]
    dt: float
    ok: bool = True
    failure: str = ""

    @property
    def head(self) -> np.ndarray:
        """(N, 2) head-tip position [m]."""
        return self.nodes[:, 0, :]

    @property
    def centroid(self) -> np.ndarray:
        """(N, 2) length-weighted centroid of the links [m]."""
        return _centroid(self.params, self.nodes)

    def summary(self, transient: float | None = None) -> dict[str, float]:
        """Cycle-averaged performance after the start-up transient (see :func:`cycle_window`).

        Keys: ``speed_m_per_s`` (head displacement along the mean body axis per time, > 0 =
        head first), ``lateral_drift_m_per_s`` (perpendicular to it, + = to the left),
        ``turn_rate_rad_per_s``, ``power_w`` (mean electrical power), ``energy_per_distance_j_per_m``
        (power / speed; NaN unless the robot moves head first), ``cycles``, ``reynolds``,
        ``joint_amplitude_rad`` (largest ``|φ|`` in the window), ``peak_current_a``.

        Examples
        --------
        >>> r = simulate_swim(duration=8.0)
        >>> r.summary()["speed_m_per_s"] > 0
        True
        """
        if not self.ok:
            raise ConvergenceError(
                f"no summary: {self.failure}; pass a smaller dt to simulate_swim "
                f"(this run used {self.dt:g} s)"
            )
        i0, i1, ncyc = cycle_window(self.time, self.period, transient)
        if i1 <= i0:
            raise ParameterError("the averaging window is empty; simulate longer")
        T = float(self.time[i1] - self.time[i0])
        th = self.headings[i0 : i1 + 1]
        axis = np.array([np.cos(th).mean(), np.sin(th).mean()])
        axis /= np.linalg.norm(axis)
        normal = np.array([-axis[1], axis[0]])
        d = self.head[i1] - self.head[i0]
        speed = float(d @ axis) / T
        power = float(self.electrical_energy[i1] - self.electrical_energy[i0]) / T
        mean_heading = np.unwrap(self.headings.mean(axis=1))
        out = {
            "speed_m_per_s": speed,
            "lateral_drift_m_per_s": float(d @ normal) / T,
            "turn_rate_rad_per_s": float(mean_heading[i1] - mean_heading[i0]) / T,
            "power_w": power,
            "energy_per_distance_j_per_m": power / speed if speed > 0 else math.nan,
            "cycles": int(ncyc),
            "averaging_time_s": float(T),
            "reynolds": self.params.reynolds(speed),
            "joint_amplitude_rad": float(np.abs(self.joint_angles[i0 : i1 + 1]).max()),
            "peak_current_a": float(np.abs(self.currents).max()),
        }
        return {k: float(v) for k, v in out.items()}

    def to_pandas(self) -> pd.DataFrame:
        """Time series, one row per sample, unit-suffixed columns.

        Examples
        --------
        >>> list(simulate_swim(duration=2.0).to_pandas().columns[:5])
        ['time_s', 'head_x_m', 'head_y_m', 'joint1_rad', 'joint2_rad']
        """
        cols: dict[str, np.ndarray] = {
            "time_s": self.time,
            "head_x_m": self.head[:, 0],
            "head_y_m": self.head[:, 1],
        }
        for j in range(self.joint_angles.shape[1]):
            cols[f"joint{j + 1}_rad"] = self.joint_angles[:, j]
        for j in range(self.voltages.shape[1]):
            cols[f"v{j + 1}_v"] = self.voltages[:, j]
        for j in range(self.currents.shape[1]):
            cols[f"i{j + 1}_a"] = self.currents[:, j]
        for i in range(self.headings.shape[1]):
            cols[f"heading{i + 1}_rad"] = self.headings[:, i]
        cols["power_w"] = self.power
        return pd.DataFrame(cols)

    def plot(self, ax=None):
        """Head trajectory, joint angles and voltages (the panels of Fig. 8.19).

        Examples
        --------
        >>> import matplotlib
        >>> matplotlib.use("Agg")
        >>> len(simulate_swim(duration=2.0).plot())
        3
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(3, 1, figsize=(6.4, 8.0))
        ax[0].plot(self.head[:, 0] * 1e3, self.head[:, 1] * 1e3)
        ax[0].set_xlabel("x [mm]")
        ax[0].set_ylabel("y [mm]")
        ax[0].set_aspect("equal", adjustable="datalim")
        for j in range(self.joint_angles.shape[1]):
            ax[1].plot(self.time, np.degrees(self.joint_angles[:, j]), label=f"joint {j + 1}")
            ax[2].plot(self.time, self.voltages[:, j], label=f"joint {j + 1}")
        ax[1].set_ylabel("joint angle [deg]")
        ax[2].set_ylabel("voltage [V]")
        ax[2].set_xlabel("time [s]")
        ax[1].legend(loc="upper right")
        return ax


def _grid(duration: float, dt: float, output_dt: float) -> tuple[float, int, int]:
    """(step h [s], steps, steps per sample): the largest ``h = output_dt / stride`` that is
    not longer than ``dt`` (to 1e-9 relative), so a stability bound on ``dt`` holds for h."""
    stride = max(1, math.ceil(output_dt / dt * (1.0 - 1e-9)))
    h = output_dt / stride
    nout = int(math.ceil(duration / output_dt - 1e-9))
    return h, nout * stride, stride


def simulate_swim(
    params: SwimmerParams | None = None,
    drive: Drive | object | None = None,
    *,
    ions: object = "Na",
    duration: float = 60.0,
    fluid: StripTheory | StokesRFT | None = None,
    dt: float | None = None,
    output_dt: float = 0.01,
    heading: float = 0.0,
    max_samples: int = MAX_SAMPLES,
    max_steps: int = MAX_STEPS,
) -> SwimResult:
    """Simulate the IPMC snake swimmer driven by joint voltages (chapter §8.5).

    Parameters
    ----------
    params : SwimmerParams, optional
        The robot (default :meth:`SwimmerParams.chapter`).
    drive : TravellingWave, JointFunction, voltage law or callable, optional
        Joint voltages [V] (:mod:`ipmc.drives`); default the chapter's ±2.5 V, 2 s square
        waves with a 90° (0.25 cycle) lag, :meth:`TravellingWave.chapter` (§8.5.1). A scalar
        voltage law drives every joint alike; a callable gets the time vector (N,) and
        returns (N, n_joints) volts.
    ions : str, IonModel, dict, or a list/tuple of those (one per joint)
        Counterion of every joint, or of each joint (joint 1 next to the head first) for
        partial doping (§8.6): e.g. ``["Na", {"Na": 0.3, "TEA": 0.7}]``.
    duration : float
        Simulated time [s] (> 0).
    fluid : StripTheory or StokesRFT, optional
        Default :class:`StripTheory`.
    dt : float, optional
        Longest RK4 step [s]; the step used is the largest ``output_dt / k`` (k whole) not
        longer than it (default 5 ms for strip theory, 1 ms for Stokes, at most period/200 and
        at most ``1/|λ_max|`` of the linearised model (stiff joints or tiny drag);
        5 ms keeps the head position within ~10 nm of a 0.25 ms run over 20 s).
    output_dt : float
        Sample interval of the result [s] (a multiple of the step; adjusted, if needed, so
        that a drive period holds a whole number of samples, or — for a drive faster than
        ``output_dt`` — a sample holds a whole number of periods).
    heading : float
        Initial heading of the straight body [rad] (the head points along it).
    max_samples : int
        Largest number of stored samples (``duration / output_dt + 1``); a longer request is
        refused before any work (raise ``output_dt``, or this limit).
    max_steps : int
        Largest number of RK4 steps (``duration / dt``); a run needing more is refused before
        any work. The drive is sampled and integrated in chunks, so memory does not grow with
        the number of steps, only with the stored samples.

    Returns
    -------
    SwimResult

    Examples
    --------
    >>> r = simulate_swim(duration=4.0, ions=["Na", "TEA"])
    >>> r.ions, r.voltages.shape
    (('Na', 'TEA'), (401, 2))
    """
    params = SwimmerParams.chapter() if params is None else params
    if not isinstance(params, SwimmerParams):
        raise ParameterError(f"params must be a SwimmerParams, got {type(params).__name__}")
    nj = params.n_joints
    drv = as_drive(drive, nj)
    check_range("duration", duration, 0.0, 1e9, "s", low_open=True)
    check_range("output_dt", output_dt, 0.0, 1e6, "s", low_open=True)
    check_range("heading", heading, -100.0, 100.0, "rad")
    max_samples = check_int("max_samples", max_samples, 2)
    max_steps = check_int("max_steps", max_steps, 1)
    model = build_model(params, fluid, ions)
    period = drv.period
    if period is not None:  # whole samples per cycle (or whole cycles per sample)
        if period >= output_dt:
            output_dt = period / math.ceil(period / output_dt - 1e-9)
        else:
            output_dt = period * math.floor(output_dt / period + 1e-9)
    n_samples = math.ceil(duration / output_dt - 1e-9) + 1
    if n_samples > max_samples:
        raise ParameterError(
            f"duration = {duration:g} s at output_dt = {output_dt:g} s would store "
            f"{n_samples:.3g} samples; allowed at most max_samples = {max_samples} "
            f"(raise output_dt to ≥ {duration / (max_samples - 1):.3g} s, or max_samples)"
        )
    if dt is None:
        dt = 5e-3 if model.inertial else 1e-3
        if period is not None:
            dt = min(dt, period / 200.0)
        dt = min(dt, 1.0 / model.fastest_rate())  # well inside RK4's stability region
    else:
        check_range("dt", dt, 0.0, 0.1, "s", low_open=True)
    dt = min(dt, output_dt)
    h, nsteps, stride = _grid(duration, dt, output_dt)
    if nsteps > max_steps:
        raise ParameterError(
            f"duration = {duration:g} s with RK4 step {h:.3g} s needs {nsteps:.3g} steps; "
            f"allowed at most max_steps = {max_steps} (shorten the duration, use a slower "
            f"drive (period ≥ {200 * duration / max_steps:.3g} s), or raise max_steps)"
        )
    y = model.initial_state(heading)
    eps = 1e-6 * h
    chunk = max(1, _CHUNK_STEPS // stride) * stride
    Ys, QDs, Vs = [], [], []
    ok, n0 = True, 0
    while n0 < nsteps:
        m = min(chunk, nsteps - n0)
        tn = (n0 + np.arange(m + 1)) * h
        V1 = np.ascontiguousarray(sample(drv, tn + eps))
        Vm = np.ascontiguousarray(sample(drv, tn[:-1] + 0.5 * h))
        V4 = np.ascontiguousarray(sample(drv, tn[1:] - eps))
        Y, QD, nvalid = integrate(model, y, h, m, stride, V1, Vm, V4)
        first = 0 if n0 == 0 else 1  # a chunk's first row is the previous chunk's last
        Ys.append(Y[first:nvalid])
        QDs.append(QD[first:nvalid])
        Vs.append(V1[::stride][first:nvalid])
        if nvalid < Y.shape[0]:
            ok = False
            break
        y = Y[-1].copy()
        n0 += m
    Y, QD, V = np.concatenate(Ys), np.concatenate(QDs), np.concatenate(Vs)
    time = (np.arange(Y.shape[0]) * stride) * h
    failure = "" if ok else f"the state became non-finite after t = {time[-1]:.6g} s"
    return _result(model, drv, Y, QD, V, time, h, ok, failure)


def _result(model, drv, Y, QD, V, time, h, ok, failure) -> SwimResult:
    p = model.params
    nq, nz = model.nq, model.nz
    pk = model.pack
    kj, Ct, Dt, Ci, Di = pk.kj, pk.Ct, pk.Dt, pk.Ci, pk.Di
    oz = 2 * nq if model.inertial else nq
    oa = oz + nz
    q = Y[:, :nq]
    headings = q[:, 2:]
    z = Y[:, oz:oa]
    acc = Y[:, oa : oa + N_ACC]
    currents = z @ Ci.T + V * Di
    moments = z @ Ct.T + V * Dt
    phi = np.diff(headings, axis=1)
    if model.inertial:
        pm = Y[:, nq : 2 * nq]
        momentum = pm[:, :2].copy()
        kinetic = 0.5 * np.einsum("nk,nk->n", pm, QD)
    else:
        momentum = np.zeros((Y.shape[0], 2))
        kinetic = np.zeros(Y.shape[0])
    return SwimResult(
        time=time,
        nodes=_nodes(p, q[:, :2], headings),
        headings=headings,
        joint_angles=phi,
        joint_rates=np.diff(QD[:, 2:], axis=1),
        qdot=QD,
        voltages=V,
        currents=currents,
        moments=moments,
        power=np.einsum("nj,nj->n", V, currents),
        electrical_energy=acc[:, 3],
        actuator_work=acc[:, 0],
        damping_loss=acc[:, 1],
        fluid_work=acc[:, 2],
        momentum=momentum,
        kinetic_energy=kinetic,
        elastic_energy=0.5 * (phi**2 @ kj),
        period=getattr(drv, "period", None),
        params=p,
        fluid=model.fluid,
        ions=tuple(m.name for m in model.ions),
        dt=h,
        ok=ok,
        failure=failure,
    )


# --------------------------------------------------------------------------- prescribed strokes


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class StrokeResult:
    """Motion of a swimmer whose joint angles are prescribed (:func:`simulate_stroke`).

    Attributes
    ----------
    time : (N,) ndarray
        Sample times [s], ``steps_per_cycle`` samples per period.
    nodes : (N, n + 1, 2) ndarray
        Node positions [m]: head tip, joints, tail tip.
    headings : (N, n) ndarray
        Link headings θ_i [rad].
    joint_angles : (N, n − 1) ndarray
        Prescribed joint angles φ_j = θ_{j+1} − θ_j [rad].
    dissipation : (N,) ndarray
        Running work done on the fluid [J] (≥ 0).
    period : float
        Stroke period [s].
    params : SwimmerParams
        The swimmer that was simulated.
    """

    time: np.ndarray
    nodes: np.ndarray
    headings: np.ndarray
    joint_angles: np.ndarray
    dissipation: np.ndarray
    period: float
    params: SwimmerParams

    @property
    def centroid(self) -> np.ndarray:
        return _centroid(self.params, self.nodes)

    def displacement_per_cycle(self) -> np.ndarray:
        """Centroid displacement over each cycle, in the frame of the mean body axis of that
        cycle: (n_cycles, 2) [m], columns (along the axis towards the head, to the left).

        Examples
        --------
        >>> simulate_stroke(amplitude=0.1, cycles=3).displacement_per_cycle().shape
        (3, 2)
        """
        dt = self.time[1] - self.time[0]
        k = int(round(self.period / dt))
        idx = np.arange(0, self.time.size, k)
        out = []
        for a, b in zip(idx[:-1], idx[1:], strict=True):
            th = self.headings[a : b + 1]
            ax = np.array([np.cos(th).mean(), np.sin(th).mean()])
            ax /= np.linalg.norm(ax)
            d = self.centroid[b] - self.centroid[a]
            out.append([d @ ax, d @ np.array([-ax[1], ax[0]])])
        return np.asarray(out)

    def summary(self) -> dict[str, float]:
        """Mean displacement per cycle [m] (along, lateral), mean speed [m/s], mean power [W].

        Examples
        --------
        >>> simulate_stroke(amplitude=0.1).summary()["speed_m_per_s"] > 0
        True
        """
        d = self.displacement_per_cycle()
        T = self.time[-1] - self.time[0]
        return {
            "displacement_per_cycle_m": float(d[:, 0].mean()),
            "lateral_per_cycle_m": float(d[:, 1].mean()),
            "speed_m_per_s": float(d[:, 0].mean() / self.period),
            "power_w": float(self.dissipation[-1] / T),
        }

    def to_pandas(self) -> pd.DataFrame:
        cols = {
            "time_s": self.time,
            "centroid_x_m": self.centroid[:, 0],
            "centroid_y_m": self.centroid[:, 1],
        }
        for j in range(self.joint_angles.shape[1]):
            cols[f"joint{j + 1}_rad"] = self.joint_angles[:, j]
        return pd.DataFrame(cols)


def _lag_from(lag: float | None, phase_deg: float | None, where: str) -> float:
    """The joint lag [cycle fraction]; ``phase_deg`` [deg] is the deprecated spelling."""
    if phase_deg is not None:
        if lag is not None:
            raise ParameterError(f"{where}: give lag [cycle fraction] or phase_deg, not both")
        warnings.warn(
            f"{where}(phase_deg=...) is deprecated and will be removed in the next release; "
            "use lag = phase_deg / 360 (a cycle fraction, like every phase in ipmc.drives)",
            DeprecationWarning,
            stacklevel=3,
        )
        return check_range("phase_deg", phase_deg, -360.0, 360.0, "deg") / 360.0
    return check_range("lag", 0.25 if lag is None else lag, -1.0, 1.0, "cycle fraction")


def simulate_stroke(
    params: SwimmerParams | None = None,
    *,
    amplitude: float = 0.1,
    lag: float | None = None,
    phase_deg: float | None = None,
    period: float = 1.0,
    cycles: int = 2,
    fluid: StokesRFT | None = None,
    steps_per_cycle: int = 400,
    angles=None,
) -> StrokeResult:
    """Stokes swimmer with prescribed joint angles (Purcell's three-link swimmer; validation).

    Joint ``j`` follows ``φ_j(t) = amplitude · cos(2π (t / T − j·lag))`` (or ``angles(t)`` →
    (φ, φ̇), each (N, n_joints)); the body moves so that the total fluid force and moment
    vanish (no inertia).

    Parameters
    ----------
    params : SwimmerParams, optional
        Swimmer geometry (link lengths, joints); default :meth:`SwimmerParams.chapter`.
    amplitude : float
        Joint-angle amplitude ε [rad] (0 … π/2).
    lag : float
        Lag of each joint behind the previous one [cycle fraction], −1 … 1 (default 0.25 =
        90°).
    phase_deg : float, optional
        Deprecated: the lag in degrees (``lag = phase_deg / 360``).
    period : float
        Stroke period [s].
    cycles : int
        Number of strokes.
    fluid : StokesRFT, optional
        Drag coefficients (default :class:`StokesRFT`).
    steps_per_cycle : int
        RK4 steps per stroke, 8 … 10⁷ (the output has the same resolution).
    angles : callable, optional
        ``angles(t) -> (phi, phi_dot)``: joint angles [rad] and rates [rad/s], each
        (N, n_joints), for an (N,) array of times ``t`` [s]; replaces the cosine stroke
        (``amplitude`` and ``lag`` are then unused). Default None.

    Returns
    -------
    StrokeResult
        The motion over ``cycles`` strokes, starting from rest at the origin.

    Examples
    --------
    >>> r = simulate_stroke(amplitude=0.2, cycles=1)
    >>> abs(r.summary()["displacement_per_cycle_m"]) > 0
    True
    """
    params = SwimmerParams.chapter() if params is None else params
    fluid = StokesRFT() if fluid is None else fluid
    if not isinstance(fluid, StokesRFT):
        raise ParameterError("simulate_stroke needs a StokesRFT fluid (prescribed strokes, Re = 0)")
    check_range("amplitude", amplitude, 0.0, math.pi / 2, "rad")
    lag = _lag_from(lag, phase_deg, "simulate_stroke")
    check_positive("period", period, "s")
    check_int("cycles", cycles, 1, 100000)
    check_int("steps_per_cycle", steps_per_cycle, 8, 10**7)
    nj = params.n_joints
    omega = 2 * math.pi / period
    shift = 2 * math.pi * lag * np.arange(nj)

    def default_angles(t):
        x = omega * t[:, None] - shift[None, :]
        return amplitude * np.cos(x), -amplitude * omega * np.sin(x)

    fn = default_angles if angles is None else angles
    h = period / steps_per_cycle
    nsteps = cycles * steps_per_cycle
    tn = np.arange(nsteps + 1) * h
    P1, D1 = fn(tn[:-1])
    Pm, Dm = fn(tn[:-1] + 0.5 * h)
    P4, D4 = fn(tn[1:])
    P = tuple(np.ascontiguousarray(a, dtype=float) for a in (P1, Pm, P4))
    D = tuple(np.ascontiguousarray(a, dtype=float) for a in (D1, Dm, D4))
    Y = integrate_kinematic(params, fluid, np.zeros(4), h, nsteps, 1, P, D)
    phi_all, _ = fn(tn)
    phi_all = np.asarray(phi_all, dtype=float)
    headings = Y[:, 2:3] + np.concatenate(
        [np.zeros((tn.size, 1)), np.cumsum(phi_all, axis=1)], axis=1
    )
    return StrokeResult(
        time=tn,
        nodes=_nodes(params, Y[:, :2], headings),
        headings=headings,
        joint_angles=phi_all,
        dissipation=Y[:, 3],
        period=period,
        params=params,
    )


def swim_point(
    ion: str = "Na",
    frequency_hz: float = 0.5,
    amplitude: float = 2.5,
    phase_deg: float | None = None,
    cycles: int = 10,
    fluid: str = "strip",
    lag: float | None = None,
) -> dict[str, float]:
    """One point of a drive sweep (for :func:`ipmc.sweep.run_sweep`): summary scalars.

    Runs ``cycles`` periods of the square-wave drive (``amplitude`` [V], joint ``lag``
    [cycle fraction], default 0.25 = 90°; ``phase_deg`` is its deprecated spelling in
    degrees) at ``frequency_hz`` [Hz] in the ``fluid`` ("strip" or "stokes") and returns
    the :meth:`SwimResult.summary` numbers (the first cycles are the start-up transient).

    Examples
    --------
    >>> round(swim_point("Na", 0.5, cycles=4)["speed_m_per_s"], 4) > 0
    True
    """
    f = check_range("frequency_hz", frequency_hz, 0.0, 100.0, "Hz", low_open=True)
    n = check_int("cycles", cycles, 1, 100000)
    if fluid not in ("strip", "stokes"):
        raise ParameterError(f"fluid must be 'strip' or 'stokes', got {fluid!r}")
    T = 1.0 / f
    res = simulate_swim(
        drive=TravellingWave(
            base=SquareWave(amplitude=amplitude, period=T),
            lag=_lag_from(lag, phase_deg, "swim_point"),
        ),
        ions=ion,
        duration=n * T,
        fluid=StripTheory() if fluid == "strip" else StokesRFT(),
        output_dt=T / 200.0,
    )
    out = res.summary()
    out["cycles_averaged"] = out.pop("cycles")
    out["ok"] = float(res.ok)
    return out
