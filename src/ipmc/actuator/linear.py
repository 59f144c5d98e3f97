"""The IPMC linear actuator: elementary units in parallel and series (chapter §8.2.1, Fig. 8.2).

Sign convention (docs/models.md §1). With the compliance ``G = −P2`` (positive) and the
active force ``F_a = −f1`` (positive for positive voltage), the displacement is

.. math:: y = G\\,(F_a - f_{load}),

``y > 0`` is contraction, and ``load`` [N] is positive when it *resists* contraction (a
weight hanging from the actuator, Fig. 8.5): it reduces ``y`` and leaves the current
unchanged, since the electrical branch does not see the mechanics (§8.2.2.2).

An array of ``n_parallel`` × ``n_series`` units gives force ×n_p, displacement ×n_s,
stiffness ×n_p/n_s (the same poles: each unit's effective mass scales with its stiffness) and
current ×(n_p·n_s) (every unit is driven by the full voltage).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ipmc import _lti
from ipmc._validate import (
    ELECTROLYSIS_LIMIT_V,
    as_time,
    broadcast_signal,
    check_finite,
    check_int,
    check_positive,
    check_steps,
    check_voltage,
    record_stride,
)
from ipmc.actuator.ions import FILMS_PER_UNIT, IonModel, get_ion
from ipmc.actuator.unit import UnitModel
from ipmc.errors import ParameterError

if TYPE_CHECKING:  # python-control and pandas are imported where used (fast CLI start-up)
    import control
    import pandas as pd

__all__ = [
    "MAX_UNITS",
    "STEP_MAX_SAMPLES",
    "STEP_MAX_STEPS",
    "ActuatorResponse",
    "LinearActuator",
]

#: Most units in series or in parallel accepted without ``allow_extreme=True``: 10⁴ units of
#: the chapter's 5.18 mm stroke are a 52 m actuator, far beyond anything buildable.
MAX_UNITS = 10_000

STEP_MAX_SAMPLES = 2_000_000
"""Default limit on the stored samples of :meth:`LinearActuator.step` (≈ 100 MB)."""

STEP_BLOCK = 8192
"""Samples per block of a streamed :meth:`LinearActuator.step` (the memory in flight)."""

STEP_MAX_STEPS = 1_000_000_000
"""Default limit on the full-rate samples of one :meth:`LinearActuator.step` (its compute
time, ≈ a minute; memory is bounded by ``max_samples`` whatever the length)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ActuatorResponse:
    """Time response of a :class:`LinearActuator`.

    Attributes
    ----------
    time : ndarray
        Sample times [s].
    voltage : ndarray
        Applied voltage [V] (after clipping, if requested).
    load : ndarray
        External load [N], positive resisting contraction.
    displacement : ndarray
        Contraction [m] (positive = shorter).
    force : ndarray
        Active (generated) force ``F_a`` [N] of the array.
    current : ndarray
        Current drawn [A].
    power : ndarray
        Electrical power ``v·i`` [W].
    record_every : int
        Stride of the stored samples: the series holds every ``record_every``-th sample of
        the simulation (1: every sample).
    full_rate : dict or None
        For a decimated run (``record_every`` > 1), the summary figures computed on the
        full-rate signal while streaming (see :meth:`summary`); None when every sample is
        stored.
    """

    time: np.ndarray
    voltage: np.ndarray
    load: np.ndarray
    displacement: np.ndarray
    force: np.ndarray
    current: np.ndarray
    power: np.ndarray
    record_every: int = 1
    full_rate: dict[str, float] | None = None

    def summary(self) -> dict[str, float]:
        """Scalar figures of the response.

        Keys: ``peak_displacement_m`` (the displacement where it is farthest from its start),
        ``time_to_peak_s``, ``final_displacement_m``, ``decay_fraction`` (fall-back after the
        peak relative to the peak excursion, 0 for a monotonic response), ``rise_time_s``
        (10–90 % of the peak excursion, interpolated), ``peak_current_a`` (largest ``|i|``,
        signed), ``mean_power_w``, ``energy_j``.

        Of a decimated run (``record_every`` > 1) every figure but ``rise_time_s`` is exact:
        computed on the full-rate signal while streaming (:attr:`full_rate`), not on the
        stored samples; ``rise_time_s`` is interpolated between the stored samples up to the
        (exact) peak, so its error is below the stored spacing ``record_every`` × dt.
        """
        t, y = self.time, self.displacement
        dy = y - y[0]
        if self.full_rate is not None:
            fr = self.full_rate
            excursion = fr["peak_displacement_m"] - float(y[0])
            upto = int(np.searchsorted(t, fr["time_to_peak_s"], side="right"))
            tt, yy = t[:upto], np.abs(dy[:upto])
            if tt[-1] < fr["time_to_peak_s"]:  # the peak itself is known exactly: add it
                tt, yy = np.r_[tt, fr["time_to_peak_s"]], np.r_[yy, abs(excursion)]
            out = dict(fr)
            out["rise_time_s"] = _rise_time(tt, yy, abs(excursion))
            return {key: out[key] for key in _SUMMARY_KEYS}
        k = int(np.argmax(np.abs(dy)))
        excursion, settle = float(dy[k]), float(dy[-1])
        return {
            "peak_displacement_m": float(y[k]),
            "time_to_peak_s": float(t[k]),
            "final_displacement_m": float(y[-1]),
            "decay_fraction": (excursion - settle) / excursion if excursion != 0 else 0.0,
            "rise_time_s": _rise_time(t[: k + 1], np.abs(dy[: k + 1]), abs(excursion)),
            "peak_current_a": float(self.current[int(np.argmax(np.abs(self.current)))]),
            "mean_power_w": _mean(t, self.power),
            "energy_j": float(np.trapezoid(self.power, t)),
        }

    def to_pandas(self) -> pd.DataFrame:
        """Tidy table with unit-suffixed columns."""
        import pandas as pd

        return pd.DataFrame(
            {
                "time_s": self.time,
                "voltage_v": self.voltage,
                "load_n": self.load,
                "displacement_m": self.displacement,
                "force_n": self.force,
                "current_a": self.current,
                "power_w": self.power,
            }
        )

    def plot(self, ax=None):
        """Plot displacement [mm] and current [mA] against time; returns the two axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
        ax[0].plot(self.time, self.displacement * 1e3)
        ax[0].set_ylabel("displacement [mm]")
        ax[1].plot(self.time, self.current * 1e3)
        ax[1].set_ylabel("current [mA]")
        ax[1].set_xlabel("time [s]")
        return ax


_SUMMARY_KEYS = (
    "peak_displacement_m",
    "time_to_peak_s",
    "final_displacement_m",
    "decay_fraction",
    "rise_time_s",
    "peak_current_a",
    "mean_power_w",
    "energy_j",
)


class _StepFigures:
    """The exact summary figures of a step response, accumulated block by block."""

    def __init__(self) -> None:
        self.y0 = self.peak_dy = self.t_peak = self.y_last = 0.0
        self.i_peak = self.t_last = self.p_last = 0.0
        self.energy = 0.0
        self.t0: float | None = None

    def add(self, t: np.ndarray, y: np.ndarray, i: np.ndarray, p: np.ndarray) -> None:
        if self.t0 is None:
            self.t0, self.y0 = float(t[0]), float(y[0])
            self.i_peak = float(i[0])
        else:  # the trapezoid between the previous block's last sample and this block's first
            self.energy += 0.5 * (self.p_last + float(p[0])) * (float(t[0]) - self.t_last)
        dy = np.abs(y - self.y0)
        k = int(np.argmax(dy))
        if dy[k] > abs(self.peak_dy):  # strictly: the first peak is kept, as np.argmax does
            self.peak_dy, self.t_peak = float(y[k]) - self.y0, float(t[k])
        k = int(np.argmax(np.abs(i)))
        if abs(i[k]) > abs(self.i_peak):
            self.i_peak = float(i[k])
        self.energy += float(np.trapezoid(p, t))
        self.t_last, self.p_last, self.y_last = float(t[-1]), float(p[-1]), float(y[-1])

    def figures(self) -> dict[str, float]:
        excursion, settle = self.peak_dy, self.y_last - self.y0
        span = self.t_last - float(self.t0)
        return {
            "peak_displacement_m": self.y0 + self.peak_dy,
            "time_to_peak_s": self.t_peak,
            "final_displacement_m": self.y_last,
            "decay_fraction": (excursion - settle) / excursion if excursion != 0 else 0.0,
            "peak_current_a": self.i_peak,
            "mean_power_w": self.energy / span if span > 0 else self.p_last,
            "energy_j": self.energy,
        }


def _mean(t: np.ndarray, x: np.ndarray) -> float:
    span = float(t[-1] - t[0])
    return float(np.trapezoid(x, t) / span) if span > 0 else float(x[0])


def _rise_time(t: np.ndarray, y: np.ndarray, peak: float) -> float:
    if peak == 0 or t.size < 2:
        return 0.0

    def crossing(level: float) -> float:
        i = int(np.argmax(y >= level))
        if i == 0:
            return float(t[0])
        return float(np.interp(level, [y[i - 1], y[i]], [t[i - 1], t[i]]))

    return crossing(0.9 * peak) - crossing(0.1 * peak)


@dataclass(frozen=True, slots=True, kw_only=True)
class LinearActuator:
    """An array of ``n_parallel`` × ``n_series`` elementary units (Fig. 8.2).

    Parameters
    ----------
    ion : str, IonModel or dict
        Counterion name (``"Na"``, ``"Cs"``, ``"TEA"`` or a registered one), a model, or a
        composition such as ``{"Na": 0.3, "TEA": 0.7}``.
    n_parallel, n_series : int
        Units side by side (force ×n_p) and end to end (displacement ×n_s); ≥ 1.
    voltage_limit : float
        Largest admissible ``|voltage|`` [V]; default the electrolysis limit 3.0 V (§8.2.2.2).
    allow_extreme : bool
        Accept more than :data:`MAX_UNITS` (10⁴) units in series or in parallel — valid
        numbers, but no buildable actuator (10⁴ × 5.18 mm is a 52 m stroke). Default False:
        such arrays raise :class:`~ipmc.errors.ParameterError` with the allowed range.

    Examples
    --------
    >>> act = LinearActuator(ion="Na", n_parallel=4, n_series=3)
    >>> r = act.step(voltage=2.5, duration=2.0)
    >>> round(r.summary()["peak_displacement_m"] * 1e3, 2)  # 3 × 5.18 mm
    15.55
    """

    ion: str | IonModel | dict[str, float] = "Na"
    n_parallel: int = 1
    n_series: int = 1
    voltage_limit: float = ELECTROLYSIS_LIMIT_V
    allow_extreme: bool = False
    model: IonModel = field(init=False, repr=False, compare=False)
    _ss: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        high = None if self.allow_extreme else MAX_UNITS
        for name in ("n_parallel", "n_series"):
            value = getattr(self, name)
            try:
                check_int(name, value, 1, high)
            except ParameterError as exc:
                too_many = high is not None and isinstance(value, int) and value > high
                if not too_many:  # not an integer, or below 1: the plain message
                    raise
                raise ParameterError(
                    f"{exc} (more than {MAX_UNITS} units is no buildable actuator; pass "
                    "allow_extreme=True, or --allow-extreme on the command line, to proceed)"
                ) from None
        check_positive("voltage_limit", self.voltage_limit, "V")
        object.__setattr__(self, "model", get_ion(self.ion))
        object.__setattr__(self, "_ss", self._build_state_space())

    # -- transfer functions of the array (positive conventions) ---------------------------
    @property
    def unit(self) -> UnitModel:
        """The elementary unit this array is built from."""
        return UnitModel(self.model)

    @property
    def active_force_tf(self) -> control.TransferFunction:
        """Voltage [V] → active force ``F_a = −n_p·f1`` [N]."""
        return -self.n_parallel * self.unit.P1

    @property
    def compliance_tf(self) -> control.TransferFunction:
        """Force [N] → contraction [m]: ``G = −(n_s/n_p)·P2``."""
        return -(self.n_series / self.n_parallel) * self.unit.P2

    @property
    def displacement_tf(self) -> control.TransferFunction:
        """Voltage [V] → free contraction [m]: ``n_s·P2·P1``."""
        return self.n_series * self.unit.P

    @property
    def admittance_tf(self) -> control.TransferFunction:
        """Voltage [V] → current [A] of all ``n_p·n_s`` units."""
        return self.n_parallel * self.n_series * self.unit.admittance

    @property
    def stiffness(self) -> float:
        """Static stiffness of the array [N/m]."""
        return 1.0 / float(self.compliance_tf.dcgain())

    def blocked_force(self, voltage: float) -> float:
        """Static active force at ``voltage`` [V] → [N] (zero displacement)."""
        return float(self.active_force_tf.dcgain()) * voltage

    def free_displacement(self, voltage: float) -> float:
        """Static contraction at ``voltage`` [V] with no load → [m]."""
        return float(self.displacement_tf.dcgain()) * voltage

    def state_space(self) -> control.StateSpace:
        """Continuous model with inputs [voltage V, load N] and outputs
        [displacement m, active force N, current A]."""
        import control

        A, B, C, D = self._ss
        return control.ss(
            A, B, C, D, inputs=["voltage", "load"], outputs=["displacement", "force", "current"]
        )

    def _build_state_space(self) -> tuple[np.ndarray, ...]:
        m, n_p, n_s = self.model, self.n_parallel, self.n_series
        A1, B1, C1, D1 = _lti.realize(-n_p * np.asarray(m.p1_num), m.p1_den)
        A2, B2, C2, D2 = _lti.realize(-(n_s / n_p) * np.asarray(m.p2_num), m.p2_den)
        ynum, yden = m.circuit.admittance_coeffs
        A3, B3, C3, D3 = _lti.realize(n_p * n_s * FILMS_PER_UNIT * np.asarray(ynum), yden)
        n1, n2, n3 = A1.shape[0], A2.shape[0], A3.shape[0]
        n = n1 + n2 + n3
        A = np.zeros((n, n))
        B = np.zeros((n, 2))
        C = np.zeros((3, n))
        D = np.zeros((3, 2))
        s1, s2, s3 = slice(0, n1), slice(n1, n1 + n2), slice(n1 + n2, n)
        A[s1, s1] = A1
        A[s2, s1] = B2 @ C1
        A[s2, s2] = A2
        A[s3, s3] = A3
        B[s1, 0] = B1[:, 0]
        B[s2, 0] = (B2 @ D1)[:, 0]
        B[s2, 1] = -B2[:, 0]
        B[s3, 0] = B3[:, 0]
        C[0, s1] = (D2 @ C1)[0]
        C[0, s2] = C2[0]
        C[1, s1] = C1[0]
        C[2, s3] = C3[0]
        D[0] = [D2[0, 0] * D1[0, 0], -D2[0, 0]]
        D[1, 0] = D1[0, 0]
        D[2, 0] = D3[0, 0]
        return A, B, C, D

    # -- simulation -----------------------------------------------------------------------
    def simulate(
        self,
        time: object,
        voltage: object,
        load: object = 0.0,
        *,
        initial_load: float = 0.0,
        clip: bool = False,
    ) -> ActuatorResponse:
        """Response to a voltage [V] and load [N] history, held constant between samples.

        Parameters
        ----------
        time : array_like
            Strictly increasing sample times [s].
        voltage : float or array_like
            Voltage [V] per sample; ``|v|`` ≤ ``voltage_limit`` unless ``clip``.
        load : float or array_like
            Load [N] per sample, positive resisting contraction.
        initial_load : float
            The actuator starts at rest in equilibrium under this load [N] (a weight hung
            before t = 0, Fig. 8.5); 0 starts from the unloaded rest state.
        clip : bool
            Clip the voltage to ±``voltage_limit`` instead of refusing it.

        Raises
        ------
        DataError
            Non-finite, wrongly shaped or non-increasing inputs.
        ParameterError
            A voltage beyond the limit without ``clip``.
        """
        t = as_time("time", time)
        v = check_voltage(
            "voltage",
            broadcast_signal("voltage", voltage, t.size),
            clip=clip,
            limit=self.voltage_limit,
        )
        f = broadcast_signal("load", load, t.size)
        A, B, C, D = self._ss
        f0 = check_finite("initial_load", initial_load, "N")
        x0 = -np.linalg.solve(A, B[:, 1] * f0) if f0 else None
        y, _ = _lti.simulate(A, B, C, D, t - t[0], np.column_stack([v, f]), x0)
        current = y[:, 2]
        return ActuatorResponse(
            time=t,
            voltage=v,
            load=f,
            displacement=y[:, 0],
            force=y[:, 1],
            current=current,
            power=v * current,
        )

    def step(
        self,
        voltage: float = 2.5,
        load: float = 0.0,
        duration: float = 5.0,
        dt: float = 1e-3,
        *,
        preloaded: bool = False,
        clip: bool = False,
        record_every: int | None = None,
        max_samples: int = STEP_MAX_SAMPLES,
        max_steps: int = STEP_MAX_STEPS,
    ) -> ActuatorResponse:
        """Step response: ``voltage`` [V] applied at t = 0 for ``duration`` [s].

        The exact zero-order-hold solution at the samples ``k·dt`` (:mod:`ipmc._lti`),
        streamed in blocks of :data:`STEP_BLOCK` samples with the state carried over,
        so memory grows with the stored samples only, not with ``duration / dt``.

        Parameters
        ----------
        voltage : float
            Step voltage [V], ``|v|`` ≤ ``voltage_limit`` unless ``clip``.
        load : float
            Load [N], positive resisting contraction, applied at t = 0 too — or, with
            ``preloaded``, hanging on the actuator from before t = 0 (it starts at rest
            under the load, as in Fig. 8.5).
        duration : float
            Simulated time [s], > 0.
        dt : float
            Sample time [s], 0 < dt ≤ ``duration``.
        preloaded : bool
            Start in equilibrium under ``load``.
        clip : bool
            Clip the voltage to ±``voltage_limit`` instead of refusing it.
        record_every : int, optional
            Keep the time series at every ``record_every``-th sample (``k·dt``,
            k = 0, r, 2r, …). Default None: every sample while at most ``max_samples``
            rows are stored, then every 2nd, 4th, … (uniform decimation, so the series
            spans the whole run). The summary is computed on the full-rate signal while
            streaming, never on the decimated one (see :meth:`ActuatorResponse.summary`).
            A fixed ``record_every`` whose series would exceed ``max_samples`` rows is
            refused up front (ParameterError with the numbers).
        max_samples : int
            Largest number of time-series rows kept (default 2·10⁶: ≈ 110 MB).
        max_steps : int
            Largest number of full-rate samples (``duration / dt + 1``, default 10⁹); a
            longer run is refused before any work (raise ``dt``, or this limit).

        Returns
        -------
        ActuatorResponse

        Examples
        --------
        >>> s = LinearActuator().step(2.5).summary()
        >>> round(s["peak_displacement_m"] * 1e3, 2), round(s["time_to_peak_s"], 2)
        (5.18, 0.74)
        >>> long = LinearActuator().step(2.5, duration=60.0, record_every=100)
        >>> long.time.size, float(long.time[1])  # 60 001 samples simulated, 601 stored
        (601, 0.1)
        """
        check_positive("duration", duration, "s")
        check_positive("dt", dt, "s")
        if dt > duration:
            raise ParameterError(f"dt = {dt:g} s must not exceed duration = {duration:g} s")
        n_samples = round(duration / dt) + 1
        what = f"duration = {duration:g} s at dt = {dt:g} s"
        check_steps(
            n_samples,
            max_steps,
            what=what,
            hint=f"raise dt to ≥ {duration / max(1, max_steps - 1):.3g} s",
        )
        every = record_stride(n_samples, record_every, max_samples, what=what)
        v = float(
            check_voltage(
                "voltage",
                broadcast_signal("voltage", voltage, 1),
                clip=clip,
                limit=self.voltage_limit,
            )[0]
        )
        f = float(check_finite("load", load, "N"))
        A, B, C, D = self._ss
        x0 = -np.linalg.solve(A, B[:, 1] * f) if (preloaded and f) else None
        Ad, Bd = _lti.zoh(A, B, dt)
        stream = _lti.DStream(Ad, Bd, C, D, x0, n_samples=n_samples)
        rows = (n_samples - 1) // every + 1
        ts, ys = np.empty(rows), np.empty((rows, 3))
        figs = _StepFigures()
        u = np.empty((STEP_BLOCK, 2))
        u[:, 0], u[:, 1] = v, f
        stored = 0
        for a in range(0, n_samples, STEP_BLOCK):
            b = min(a + STEP_BLOCK, n_samples)
            t = np.arange(a, b) * dt
            y = stream(u[: b - a])
            if every > 1:
                figs.add(t, y[:, 0], y[:, 2], v * y[:, 2])
            keep = slice((-a) % every, b - a, every)
            m = len(range(*keep.indices(b - a)))
            ts[stored : stored + m], ys[stored : stored + m] = t[keep], y[keep]
            stored += m
        current = ys[:, 2]
        return ActuatorResponse(
            time=ts,
            voltage=np.full(rows, v),
            load=np.full(rows, f),
            displacement=ys[:, 0],
            force=ys[:, 1],
            current=current,
            power=v * current,
            record_every=every,
            full_rate=figs.figures() if every > 1 else None,
        )
