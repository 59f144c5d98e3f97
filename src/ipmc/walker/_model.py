"""The walker's model assembly, kernel call and result builder (private; imported downward).

Every walker module imports from here (never from :mod:`ipmc.walker.simulate`, which sits
above): :class:`Model` (the plain arrays the compiled kernels of
:mod:`ipmc.walker.dynamics` need), :func:`build_model`, :func:`run_kernel` (one walk),
:func:`run_batch` (many starting states in one compiled call, the stride map's batch
protocol), the initial-state helpers and :func:`result_from_kernel`, which turns a kernel's
raw tuple into a :class:`WalkResult`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ipmc._validate import as_1d, check_int, check_positive, deprecated_init_argument
from ipmc.errors import ParameterError
from ipmc.walker import dynamics as dyn
from ipmc.walker.coupling import Coupling, build_coupling
from ipmc.walker.drives import (
    KIND_CALLABLE,
    Passive,
    SquareWave,
    StanceAngleSwitch,
    as_drive,
)
from ipmc.walker.params import WalkerParams

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "DEFAULT_MIN_STEP_ANGLE",
    "LEVEL_STARTS",
    "Model",
    "WalkResult",
    "build_model",
    "default_x0",
    "initial_state",
    "result_from_kernel",
    "run_batch",
    "run_kernel",
]

DEFAULT_MIN_STEP_ANGLE = 0.03  # rad: heel strikes with a smaller inter-leg angle are scuffs


@dataclass(frozen=True, slots=True)
class Model:
    """Everything the compiled kernel needs (plain arrays; picklable)."""

    params: WalkerParams
    coupling: Coupling
    mech: np.ndarray
    kind: int
    dp: np.ndarray
    h: float


def _check_params(params: object) -> WalkerParams:
    if not isinstance(params, WalkerParams):
        raise ParameterError(f"params must be a WalkerParams, got {type(params).__name__}")
    return params


def build_model(
    params: WalkerParams,
    actuator: object | None,
    drive: object,
    *,
    coupling: str = "full",
    dt: float | None = None,
    min_step_angle: float = DEFAULT_MIN_STEP_ANGLE,
    max_step_time: float | None = None,
) -> Model:
    """Assemble the kernel's arrays (validated)."""
    params = _check_params(params)
    drive = as_drive(drive)
    if actuator is not None and params.r_hip == 0.0:
        actuator = None
    cp = build_coupling(actuator, coupling)
    if cp.n == 0 and not isinstance(drive, Passive):
        if isinstance(drive, (SquareWave, StanceAngleSwitch)) and drive.amplitude != 0.0:
            raise ParameterError(
                "a voltage drive needs an actuator and r_hip > 0 "
                f"(actuator={actuator!r}, r_hip={params.r_hip:g} m)"
            )
    ts = params.time_scale
    h = 0.02 * ts if dt is None else check_positive("dt", dt, "s")
    if h > 0.05 * ts:
        raise ParameterError(
            f"dt = {h:g} s is too coarse for this walker; it must be ≤ 0.05·√(l/g) = "
            f"{0.05 * ts:g} s"
        )
    check_positive("min_step_angle", min_step_angle, "rad")
    tmax = (
        20.0 * ts if max_step_time is None else check_positive("max_step_time", max_step_time, "s")
    )
    mech = np.zeros(dyn.N_MECH)
    mech[dyn.M_LEG] = params.m_leg
    mech[dyn.M_HIP] = params.m_hip
    mech[dyn.A_] = params.a
    mech[dyn.B_] = params.b
    mech[dyn.L_] = float(params.l)
    mech[dyn.RF] = params.r_foot
    mech[dyn.G_] = params.g
    mech[dyn.SLOPE] = params.slope
    mech[dyn.SIN_SLOPE] = math.sin(params.slope)
    mech[dyn.COS_SLOPE] = math.cos(params.slope)
    mech[dyn.RH] = params.r_hip if cp.n else 0.0
    mech[dyn.ALPHA] = cp.alpha
    mech[dyn.BETA] = cp.beta
    mech[dyn.KSPR] = cp.gamma
    mech[dyn.DFV] = cp.Dfv
    mech[dyn.DE] = cp.De
    mech[dyn.PHIMIN] = min_step_angle
    mech[dyn.TMAX] = tmax
    if callable(drive) and not hasattr(drive, "encode"):
        kind, dp = KIND_CALLABLE, np.zeros(6)
    else:
        kind, dp = drive.encode()
    return Model(params=params, coupling=cp, mech=mech, kind=kind, dp=dp, h=h)


def default_x0(params: WalkerParams, candidate: int = 0) -> np.ndarray:
    """A starting state [θ_st, θ_sw, ω_st, ω_sw] just after a heel strike [rad, rad/s].

    On a slope of 1° or more: Goswami, Thuilot & Espiau's passive gait at 3° (post-impact
    [θ_st, θ_sw] = [γ − 0.271, γ + 0.271] rad, rates [0.349, 0.120]·√(g/l)), which lies in
    the basin of the passive gaits of slopes near 3°. Below 1° (actuated level walking):
    half inter-leg angle 0.05 rad, both rates 0.08·√(g/l) (0.79 rad/s for the chapter's
    walker). ``candidate`` 1–3 give further level-ground starts (used by ``find_gait``).

    Parameters
    ----------
    params : WalkerParams
        The walker (its ``slope`` [rad] and ``time_scale`` √(l/g) [s] set the start).
    candidate : int, optional
        Which level-ground start of :data:`LEVEL_STARTS` (taken modulo their number, 4);
        default 0. Ignored on a slope of 1° or more.

    Returns
    -------
    ndarray, shape (4,)
        [θ_st, θ_sw] [rad] and [ω_st, ω_sw] [rad/s].

    Examples
    --------
    >>> default_x0(WalkerParams.chapter()).round(3).tolist()
    [-0.05, 0.05, 0.792, 0.792]
    """
    w = 1.0 / params.time_scale
    g = params.slope
    if g >= math.radians(1.0):
        return np.array([g - 0.271, g + 0.271, 0.3486 * w, 0.1204 * w])
    half, r1, r2 = LEVEL_STARTS[candidate % len(LEVEL_STARTS)]
    return np.array([g - half, g + half, r1 * w, r2 * w])


LEVEL_STARTS = ((0.05, 0.08, 0.08), (0.075, 0.1, 0.0), (0.1, 0.15, 0.0), (0.05, 0.06, 0.1))


@dataclass(frozen=True, slots=True, kw_only=True)
class WalkResult:
    """Result of :func:`simulate_walk`.

    Angles are in the stance/swing frame (``stance_angle``, ``swing_angle`` from the vertical,
    positive leaning forward) and per physical leg (``leg_a_angle``, ``leg_b_angle``; leg A is
    in stance at t = 0). ``steps`` is the per-step table (one row per heel strike), a
    DataFrame built from ``step_table`` on first access (pandas is imported only then, so
    a run that needs only :meth:`summary` never loads it).

    Attributes
    ----------
    time : ndarray  [s]
    stance_angle, swing_angle : ndarray  [rad]
    stance_rate, swing_rate : ndarray  [rad/s]
    stance_leg : ndarray  (+1: leg A in stance, −1: leg B)
    leg_a_angle, leg_b_angle : ndarray  [rad]
    voltage : ndarray  [V] (physical; positive opens ψ = θ_A − θ_B)
    current : ndarray  [A]
    power : ndarray  electrical power v·i [W]
    hip_torque : ndarray  actuator torque on the inter-leg angle φ = θ_st − θ_sw [N·m]
    actuator_displacement : ndarray  contraction y = r_h ψ [m]
    normal_force : ndarray  ground reaction normal to the slope [N]
    steps : pandas.DataFrame  per-step table: a ``step`` index column, then the columns of
        :data:`dynamics.STEP_COLS` (``switched`` as bool)
    step_table : ndarray  (n_steps, len(STEP_COLS)) the same numbers as plain floats
    fell : bool
    fall_reason : str  ("" if it did not fall)
    fall_time : float  [s] (nan if it did not fall)
    end_time : float  [s] time at which the run ended (after ``n_steps`` heel strikes, at the
        time bound, or at the fall)
    params : WalkerParams  the walker that was simulated
    final_state : ndarray  kernel state at the end
    """

    time: np.ndarray
    stance_angle: np.ndarray
    swing_angle: np.ndarray
    stance_rate: np.ndarray
    swing_rate: np.ndarray
    stance_leg: np.ndarray
    voltage: np.ndarray
    current: np.ndarray
    hip_torque: np.ndarray
    actuator_displacement: np.ndarray
    normal_force: np.ndarray
    step_table: np.ndarray = field(repr=False)
    fell: bool
    fall_reason: str
    fall_time: float
    end_time: float
    params: WalkerParams
    final_state: np.ndarray = field(repr=False)
    _steps: pd.DataFrame | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def steps(self) -> pd.DataFrame:
        """Per-step table, one row per heel strike (built once, on first access)."""
        table = self._steps
        if table is None:
            import pandas as pd  # lazily: pandas costs ≈ 0.4 s of start-up

            table = pd.DataFrame(self.step_table, columns=list(dyn.STEP_COLS))
            table["switched"] = table["switched"].astype(bool)
            table.insert(0, "step", np.arange(len(self.step_table)))
            object.__setattr__(self, "_steps", table)
        return table

    def _column(self, name: str) -> np.ndarray:
        return self.step_table[:, dyn.STEP_COLS.index(name)]

    @property
    def leg_a_angle(self) -> np.ndarray:
        return np.where(self.stance_leg > 0, self.stance_angle, self.swing_angle)

    @property
    def leg_b_angle(self) -> np.ndarray:
        return np.where(self.stance_leg > 0, self.swing_angle, self.stance_angle)

    @property
    def leg_a_rate(self) -> np.ndarray:
        return np.where(self.stance_leg > 0, self.stance_rate, self.swing_rate)

    @property
    def leg_b_rate(self) -> np.ndarray:
        return np.where(self.stance_leg > 0, self.swing_rate, self.stance_rate)

    @property
    def power(self) -> np.ndarray:
        return self.voltage * self.current

    @property
    def n_steps(self) -> int:
        return len(self.step_table)

    def summary(self, skip: int | None = None) -> dict[str, float]:
        """Scalars of the walk, averaged over the steps after the first ``skip``.

        ``skip`` defaults to half the completed steps (the transient from the initial
        state is left out). Keys: ``n_steps``, ``fell``, ``fall_reason``, ``fall_time_s``,
        ``distance_m`` (whole run), ``speed_m_per_s``, ``step_period_s``, ``step_length_m``,
        ``mean_power_w`` (electrical), ``mechanical_power_w`` (net actuator work / time),
        ``positive_mechanical_power_w``, ``impact_loss_w``, ``cost_of_transport``
        (electrical power / (M g speed), dimensionless; nan when not moving),
        ``mechanical_cost_of_transport``.
        """
        n = len(self.step_table)
        k0 = n // 2 if skip is None else min(int(skip), n)
        period, length = self._column("period_s"), self._column("length_m")
        dur = _skipna_sum(period[k0:])
        dist = _skipna_sum(length[k0:])
        nan = float("nan")
        speed = dist / dur if dur > 0 else nan
        mg = self.params.total_mass * self.params.g
        p_el = _skipna_sum(self._column("electrical_energy_j")[k0:]) / dur if dur > 0 else nan
        p_mech = _skipna_sum(self._column("actuator_work_j")[k0:]) / dur if dur > 0 else nan
        loss = _skipna_sum(self._column("impact_loss_j")[k0:])
        return {
            "n_steps": n,
            "fell": bool(self.fell),
            "fall_reason": self.fall_reason,
            "fall_time_s": self.fall_time,
            "duration_s": self.end_time - float(self.time[0]) if self.time.size else 0.0,
            "distance_m": _skipna_sum(length),
            "speed_m_per_s": speed,
            "step_period_s": _skipna_mean(period[k0:]) if n > k0 else nan,
            "step_length_m": _skipna_mean(length[k0:]) if n > k0 else nan,
            "mean_power_w": p_el,
            "mechanical_power_w": p_mech,
            "positive_mechanical_power_w": self._pos_power(k0),
            "impact_loss_w": loss / dur if dur > 0 else nan,
            "cost_of_transport": p_el / (mg * speed) if speed and speed > 0 else nan,
            "mechanical_cost_of_transport": (p_mech / (mg * speed) if speed and speed > 0 else nan),
        }

    def _pos_power(self, k0: int) -> float:
        if len(self.step_table) <= k0:
            return float("nan")
        t0 = float(self._column("t_start_s")[k0])
        t1 = float(self._column("t_impact_s")[-1])
        m = (self.time >= t0) & (self.time <= t1)
        if m.sum() < 2 or t1 <= t0:
            return float("nan")
        p = np.clip(self.hip_torque * (self.stance_rate - self.swing_rate), 0.0, None)
        return float(np.trapezoid(p[m], self.time[m]) / (t1 - t0))

    def to_pandas(self) -> pd.DataFrame:
        """Time series with unit-suffixed columns."""
        import pandas as pd

        return pd.DataFrame(
            {
                "time_s": self.time,
                "stance_angle_rad": self.stance_angle,
                "swing_angle_rad": self.swing_angle,
                "stance_rate_rad_per_s": self.stance_rate,
                "swing_rate_rad_per_s": self.swing_rate,
                "stance_leg": self.stance_leg,
                "leg_a_angle_rad": self.leg_a_angle,
                "leg_b_angle_rad": self.leg_b_angle,
                "voltage_v": self.voltage,
                "current_a": self.current,
                "power_w": self.power,
                "hip_torque_n_m": self.hip_torque,
                "actuator_displacement_m": self.actuator_displacement,
                "normal_force_n": self.normal_force,
            }
        )

    def plot(self, ax=None):
        """Leg angles and voltage against time; returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
        ax[0].plot(self.time, self.leg_a_angle, label="leg A")
        ax[0].plot(self.time, self.leg_b_angle, label="leg B")
        ax[0].set_ylabel("angle [rad]")
        ax[0].legend(loc="upper right")
        ax[1].plot(self.time, self.voltage, drawstyle="steps-post")
        ax[1].set_ylabel("voltage [V]")
        ax[1].set_xlabel("time [s]")
        if self.fell:
            ax[0].set_title(f"fell at {self.fall_time:.3f} s: {self.fall_reason}")
        return ax


def _skipna_sum(x: np.ndarray) -> float:
    """Sum skipping NaN (0 for none), as pandas' ``Series.sum``: NaN set to 0, then summed."""
    return float(np.where(np.isnan(x), 0.0, x).sum())


def _skipna_mean(x: np.ndarray) -> float:
    """Mean skipping NaN (nan for none), as pandas' ``Series.mean``: NaN-free sum / count."""
    count = int(np.count_nonzero(~np.isnan(x)))
    return _skipna_sum(x) / count if count else float("nan")


# one release of the old constructor argument ``steps=`` (the per-step DataFrame)
deprecated_init_argument(
    WalkResult,
    "steps",
    lambda steps: {"step_table": steps[list(dyn.STEP_COLS)].to_numpy(dtype=float)},
    "WalkResult(steps=...) is deprecated and will be removed in the next release; pass "
    "step_table, the (n_steps, len(dynamics.STEP_COLS)) array (steps is built from it)",
)


def initial_state(model: Model, x0: object) -> tuple[np.ndarray, float]:
    """Kernel state and start time from x0 (4 angles/rates, or a section state/Gait)."""
    na = model.coupling.n
    s = np.zeros(4 + na + 3)
    t0 = 0.0
    if x0 is None:
        s[:4] = default_x0(model.params)
        _rest_filter(model, s)
        return s, t0
    if hasattr(x0, "stride_map") and hasattr(x0, "state"):
        # a Gait: start on its section state
        smap = x0.stride_map
        circuit = getattr(x0, "circuit", None)
        if circuit is not None and np.size(circuit) != model.coupling.n - model.coupling.n_force:
            circuit = None  # a gait of another actuator model: its circuit starts at rest
        s_full, t0 = smap.kernel_state(np.asarray(x0.state, float), circuit)
        s[: s_full.size] = s_full
        return s, t0
    x = as_1d("x0", x0)
    if x.size != 4:
        raise ParameterError(
            f"x0 must be [stance angle rad, swing angle rad, stance rate rad/s, swing rate rad/s] "
            f"(4 values) or a Gait, got {x.size} values"
        )
    if abs(x[0]) >= math.pi / 2 or abs(x[1]) >= math.pi / 2:
        raise ParameterError(f"x0 leg angles must lie in (−π/2, π/2) rad, got {x[:2].tolist()}")
    s[:4] = x
    _rest_filter(model, s)
    return s, t0


def _rest_filter(model: Model, s: np.ndarray) -> None:
    """Put the compliance-filter states (full coupling) at rest for the current hip angle."""
    cp = model.coupling
    n1, n2 = cp.n_p1, cp.n_force
    if n2 > n1:
        y = model.mech[dyn.RH] * (s[0] - s[1])
        sl = slice(n1, n2)
        s[4 + n1 : 4 + n2] = np.linalg.solve(-cp.A[sl, sl], cp.By[sl] * y)


DEFAULT_MAX_SAMPLES = 1_000_000
"""Default bound on the rows of a recorded time series (11 columns of 8 bytes: 88 MB)."""

MAX_STORAGE_BYTES = 512 * 2**20
"""Largest kernel storage (time series + per-step table) a run may ask for [bytes]."""

N_REC_COLS = dyn.N_REC_COLS  # columns of the kernel's time-series buffer (dyn.REC_COLS)


def samples_needed(model: Model, t0: float, n_steps: int, max_time: float) -> int:
    """Upper bound on the integrator steps of a run, i.e. the rows recorded at every step."""
    return int((max_time - t0) / model.h) + 4 * n_steps + 16


def check_storage(
    model: Model,
    t0: float,
    n_steps: int,
    max_time: float,
    record_every: int | None,
    max_samples: int,
) -> int:
    """Validate the recording options up front; returns the buffer rows to allocate.

    Raises :class:`~ipmc.errors.ParameterError` (with the numbers) when a fixed
    ``record_every`` would need more than ``max_samples`` rows, or when the storage
    (time series + per-step table) would exceed :data:`MAX_STORAGE_BYTES`.
    """
    max_samples = check_int("max_samples", max_samples, 2)
    need = samples_needed(model, t0, n_steps, max_time)
    if record_every is not None:
        record_every = check_int("record_every", record_every, 1)
        rows = need // record_every + 1
        if rows > max_samples:
            raise ParameterError(
                f"recording every {record_every} integrator step(s) of up to {need:,} steps "
                f"(n_steps = {n_steps}, max_time = {max_time - t0:g} s, dt = {model.h:g} s) "
                f"needs up to {rows:,} samples > max_samples = {max_samples:,}; use "
                f"record_every ≥ {-(-need // max_samples)}, a larger max_samples, or "
                "record_every=None (automatic decimation)"
            )
    rows = min(need, max_samples)
    nbytes = 8 * (rows * N_REC_COLS + max(n_steps, 1) * dyn.N_STEP_COLS)
    if nbytes > MAX_STORAGE_BYTES:
        raise ParameterError(
            f"this walk would store {nbytes / 2**20:,.0f} MiB ({rows:,} samples × "
            f"{N_REC_COLS} columns + {n_steps:,} steps × {dyn.N_STEP_COLS} columns, 8 bytes "
            f"each) > the limit {MAX_STORAGE_BYTES / 2**20:,.0f} MiB; lower n_steps "
            f"(≤ {MAX_STORAGE_BYTES // (8 * dyn.N_STEP_COLS):,} steps) or max_samples"
        )
    return rows


def run_kernel(
    model: Model,
    s0: np.ndarray,
    t0: float,
    n_steps: int,
    max_time: float,
    amps: np.ndarray | None = None,
    record: bool = False,
    sigma0: float = 1.0,
    *,
    record_every: int | None = None,
    max_samples: int = DEFAULT_MAX_SAMPLES,
):
    """Call the compiled kernel (returns its raw tuple).

    With ``record``: the time series keeps the state at every ``record_every``-th integrator
    step; ``None`` records every step and halves the density each time ``max_samples`` rows
    are full (so the series spans the whole run). See :func:`check_storage`.
    """
    cp = model.coupling
    if amps is None:
        amps = np.zeros(0)
    rec_max = (
        check_storage(model, t0, n_steps, max_time, record_every, max_samples) if record else 1
    )
    s = np.array(s0, dtype=float)  # the kernel advances its own copy in place
    return dyn.walk_kernel(
        s,
        float(t0),
        float(sigma0),
        int(n_steps),
        float(max_time),
        model.h,
        model.mech,
        cp.A,
        cp.Bv,
        cp.By,
        cp.Cf,
        cp.Ce,
        model.kind,
        model.dp,
        np.ascontiguousarray(amps, dtype=float),
        bool(record),
        0 if record_every is None else int(record_every),
        *_kernel_buffers(n_steps, rec_max),
    )


def _kernel_buffers(n_steps: int, rec_rows: int) -> tuple[np.ndarray, np.ndarray]:
    """The step table and record arrays :func:`dyn.walk_kernel` writes into.

    ``np.empty``: callers read only the rows the kernel reports as written.
    """
    table = np.empty((max(int(n_steps), 1), dyn.N_STEP_COLS))
    rec = np.empty((max(int(rec_rows), 1), N_REC_COLS))
    return table, rec


def run_batch(
    model: Model,
    s0: np.ndarray,
    t0: np.ndarray,
    n_steps: int,
    max_time: np.ndarray,
    amps: np.ndarray | None = None,
    sigma0: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Run the kernel from many starts in one compiled call (no recording).

    Parameters
    ----------
    model : Model
    s0 : ndarray, shape (n, ns)
        Kernel states (as for :func:`run_kernel`), one row per start.
    t0, max_time : ndarray, shape (n,)
        Start times and absolute time bounds [s].
    n_steps : int
        Heel strikes per start.
    amps : ndarray, shape (n, k), optional
        Per-step drive amplitudes [V] of each start (k ≥ 0; steps beyond k use the drive's).
    sigma0 : float
        Stance-leg sign at the start (+1: leg A).

    Returns
    -------
    status, t, s, sigma, steps_done : ndarray
        Per start: kernel status code, end time [s], end state (n, ns), stance-leg sign and
        completed heel strikes — the same numbers as :func:`run_kernel` row by row.

    Examples
    --------
    >>> import math
    >>> p = WalkerParams.goswami(slope=math.radians(3.0))
    >>> m = build_model(p, None, Passive())
    >>> s = np.zeros((2, 7)); s[:, :4] = default_x0(p)
    >>> st, t, s1, sg, k = run_batch(m, s, np.zeros(2), 1, np.full(2, 10.0))
    >>> st.tolist(), k.tolist(), bool(np.allclose(s1[0], s1[1]))
    ([0, 0], [1, 1], True)
    """
    cp = model.coupling
    s = np.array(s0, dtype=float)  # a C-ordered copy: the kernel advances each row in place
    n = s.shape[0]
    if amps is None:
        amps = np.zeros((n, 0))
    status, t_end, sigma, k = np.empty(n, np.int64), np.empty(n), np.empty(n), np.empty(n, np.int64)
    dyn.walk_batch(
        s,
        np.ascontiguousarray(np.broadcast_to(t0, (n,)), dtype=float),
        float(sigma0),
        int(n_steps),
        np.ascontiguousarray(np.broadcast_to(max_time, (n,)), dtype=float),
        model.h,
        model.mech,
        cp.A,
        cp.Bv,
        cp.By,
        cp.Cf,
        cp.Ce,
        model.kind,
        model.dp,
        np.ascontiguousarray(amps, dtype=float),
        status,
        t_end,
        sigma,
        k,
        *_kernel_buffers(n_steps, 1),
    )
    return status, t_end, s, sigma, k


def result_from_kernel(model: Model, out) -> WalkResult:
    status, t_end, s_end, _sigma, k, table, rec, n_rec, _crossed = out
    rec = rec[:n_rec]
    fell = status >= 10
    return WalkResult(
        time=rec[:, 0].copy(),
        stance_angle=rec[:, 1].copy(),
        swing_angle=rec[:, 2].copy(),
        stance_rate=rec[:, 3].copy(),
        swing_rate=rec[:, 4].copy(),
        stance_leg=rec[:, 5].copy(),
        voltage=rec[:, 6].copy(),
        current=rec[:, 7].copy(),
        hip_torque=rec[:, 8].copy(),
        actuator_displacement=rec[:, 9] * rec[:, 5],
        normal_force=rec[:, 10].copy(),
        step_table=table[:k],
        fell=bool(fell),
        fall_reason=dyn.FALL_REASONS.get(int(status), ""),
        fall_time=float(t_end) if fell else float("nan"),
        end_time=float(t_end),
        params=model.params,
        final_state=np.asarray(s_end).copy(),
    )


# old private names (feedback.py, gait.py and the tests use them)
_result_from_kernel = result_from_kernel
_initial_state = initial_state
