"""How much the counterion changes the walker: the doping-effectiveness measure (§8.4.3).

The chapter's thesis for walking is that, with the same ±2.5 V square-wave input, the
counterion changes the robot: Na⁺ walks faster at the same frequency and draws more power,
Cs⁺ walks slowly and frugally — and that "the design of the robot is important for the doping
to be effective for walking". :func:`doping_effect` measures it for one design: for every ion
and input frequency it solves for the period-1 gait of the stride map
(:func:`~ipmc.walker.find_gait`, spectral radius of ∂P/∂q) and classifies the point as

* ``"stable"`` — a stable period-1 gait entrained 1:1 by the drive (one stride per drive
  cycle: the step period is half the drive period within 2 %);
* ``"unstable"`` — a period-1 gait exists but is unstable (spectral radius ≥ 1);
* ``"not_entrained"`` — no 1:1 gait, but a walk from rest (:func:`simulate_walk`, 40 steps)
  does not fall: it walks at its own rhythm;
* ``"fell"`` — no 1:1 gait and the walk from rest falls.

Speeds, step lengths and powers of entrained gaits come from the gait; those of
non-entrained walks from the walk (second half of its steps) and are kept in their own
columns' rows: no score averages them with entrained gaits.

Scores (:meth:`DopingEffect.scores`): the shared stable band — the longest run of adjacent
grid frequencies at which *both* ions (the first two of ``ions``) have stable entrained
gaits, its width [Hz] is ``f_last − f_first`` (a single frequency is a band of width 0) —,
the fraction of that band where the first ion is faster (by more than 1 %), the mean speed
and power ratios first/second over the band, whether the first ion draws more power at
every frequency of the band, and the speed range [m/s] each ion covers on its stable gaits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ipmc._validate import check_range
from ipmc.actuator import LinearActuator
from ipmc.errors import IPMCError, ParameterError
from ipmc.walker.drives import SquareWave
from ipmc.walker.gait import Gait, find_gait
from ipmc.walker.params import WalkerParams
from ipmc.walker.simulate import simulate_walk

__all__ = [
    "DEFAULT_FREQUENCIES_HZ",
    "DopingEffect",
    "STATUSES",
    "doping_effect",
]

DEFAULT_FREQUENCIES_HZ = tuple(float(f) for f in np.round(np.arange(1.0, 4.01, 0.25), 4))
"""Input frequencies [Hz] of the measure: 1–4 Hz every 0.25 Hz (13 frequencies), bracketing
the chapter walker's own stride frequency (≈ 2.1–2.4 Hz) on both sides."""
STATUSES = ("stable", "unstable", "not_entrained", "fell")
MARGIN = 0.01  # "faster" / "more power": more than 1 % more
ENTRAINMENT_TOL = 0.02  # |2 T_step − T_drive| < 2 % of T_drive
N_WALK_STEPS = 40


def _entrained(step_period_s: float, period_s: float) -> bool:
    return bool(
        math.isfinite(step_period_s)
        and abs(2.0 * step_period_s - period_s) < ENTRAINMENT_TOL * period_s
    )


class _Transfer:
    """The three transfer functions of an actuator the hip coupling reads, computed once.

    :func:`~ipmc.walker.coupling.build_coupling` reads only ``active_force_tf``,
    ``compliance_tf`` and ``admittance_tf``; each is rebuilt from the unit model on every
    access (≈ 40 ms), and a doping-effect measure builds the coupling ≈ 50 times per ion.
    """

    __slots__ = (
        "active_force_tf",
        "admittance_tf",
        "compliance_tf",
        "ion",
        "n_parallel",
        "n_series",
    )

    def __init__(self, actuator: LinearActuator) -> None:
        self.active_force_tf = actuator.active_force_tf
        self.compliance_tf = actuator.compliance_tf
        self.admittance_tf = actuator.admittance_tf
        self.ion = actuator.ion
        self.n_parallel = actuator.n_parallel
        self.n_series = actuator.n_series


def _mass_weight(params: WalkerParams) -> float:
    return params.total_mass * params.g


def gait_point(
    params: WalkerParams,
    actuator: LinearActuator,
    frequency_hz: float,
    amplitude_v: float,
    *,
    guess: Gait | None = None,
    coupling: str = "full",
    n_settle: int = 40,
    max_iter: int = 15,
) -> tuple[dict[str, object], Gait | None]:
    """Classify one (design, ion, frequency) point; return its row and the gait (or None).

    Parameters
    ----------
    params : WalkerParams
        The walker.
    actuator : LinearActuator
        The hip actuator doped with one ion.
    frequency_hz : float
        Square-wave frequency [Hz] (one cycle per stride).
    amplitude_v : float
        Square-wave amplitude [V].
    guess : Gait, optional
        A gait of a neighbouring frequency to start Newton's method from (continuation);
        when it fails the walker is settled from its standard starts instead.
    coupling : str
        Actuator model at the hip (:mod:`ipmc.walker.coupling`).
    n_settle, max_iter : int
        Passed to :func:`~ipmc.walker.find_gait`.

    Returns
    -------
    row : dict
        ``status`` (one of :data:`STATUSES`), ``spectral_radius``, ``speed_m_per_s``,
        ``step_length_m``, ``step_period_s``, ``power_w`` (mean electrical power v·i [W]),
        ``cost_of_transport`` (``power_w / (m_total g v)``, dimensionless), ``gait_note``
        (why there is no entrained gait, or empty; at most 300 characters).
    gait : Gait or None
        The period-1 gait when one was found (entrained or not).

    Examples
    --------
    >>> row, g = gait_point(WalkerParams.chapter(m_leg=0.001),
    ...                     LinearActuator(ion="Na", n_parallel=4, n_series=3), 2.0, 2.5)
    >>> row["status"], round(row["step_period_s"], 3)
    ('stable', 0.25)
    """
    period = 1.0 / float(frequency_hz)
    drive = SquareWave(period=period, amplitude=float(amplitude_v))
    gait, note = None, ""
    starts = ([guess] if guess is not None else []) + [None]
    for start in starts:
        try:
            gait = find_gait(
                params,
                actuator,
                drive,
                guess=start,
                coupling=coupling,
                n_settle=n_settle,
                max_iter=max_iter,
            )
            break
        except IPMCError as exc:  # no gait from this start: a result, not an error
            note = f"{type(exc).__name__}: {exc}"
    row: dict[str, object] = {"spectral_radius": math.nan, "gait_note": ""}
    weight = _mass_weight(params)
    if gait is not None and _entrained(gait.step_period, period):
        power = gait.electrical_energy / gait.step_period
        row.update(
            status="stable" if gait.stable else "unstable",
            spectral_radius=gait.spectral_radius,
            speed_m_per_s=gait.speed,
            step_length_m=gait.step_length,
            step_period_s=gait.step_period,
            power_w=power,
        )
    else:
        if gait is not None:
            note = f"period-1 gait not entrained 1:1 (step period {gait.step_period:.4g} s)"
        res = simulate_walk(params, actuator, drive, n_steps=N_WALK_STEPS, coupling=coupling)
        s = res.summary()
        fell = bool(s["fell"])
        row.update(
            status="fell" if fell else "not_entrained",
            speed_m_per_s=math.nan if fell else float(s["speed_m_per_s"]),
            step_length_m=math.nan if fell else float(s["step_length_m"]),
            step_period_s=math.nan if fell else float(s["step_period_s"]),
            power_w=math.nan if fell else float(s["mean_power_w"]),
            gait_note=(note + (f"; fell: {s['fall_reason']}" if fell else ""))[:300],
        )
        gait = gait if gait is not None and _entrained(gait.step_period, period) else None
    v = float(row["speed_m_per_s"])
    row["cost_of_transport"] = (
        float(row["power_w"]) / (weight * v) if math.isfinite(v) and v > 0 else math.nan
    )
    return row, gait


@dataclass(frozen=True, slots=True, kw_only=True)
class DopingEffect:
    """Result of :func:`doping_effect`: per-(ion, frequency) gaits and the summary scores.

    Attributes
    ----------
    params : WalkerParams
        The walker.
    n_parallel, n_series : int
        Units of its actuator.
    ions : tuple of str
        Counterions compared (the first two are scored: first vs second).
    frequencies_hz : tuple of float
        Input frequencies [Hz].
    amplitude_v : float
        Square-wave amplitude [V].
    table : pandas.DataFrame
        One row per ion and frequency: ``ion``, ``frequency_hz``, ``status``,
        ``spectral_radius``, ``speed_m_per_s``, ``step_length_m``, ``step_period_s``,
        ``power_w``, ``cost_of_transport``, ``gait_note``.
    """

    params: WalkerParams
    n_parallel: int
    n_series: int
    ions: tuple[str, ...]
    frequencies_hz: tuple[float, ...]
    amplitude_v: float
    table: pd.DataFrame = field(repr=False)

    def _pair(self) -> pd.DataFrame:
        a, b = self.ions[0], self.ions[1]
        t = self.table
        pair = pd.merge(
            t[t["ion"] == a], t[t["ion"] == b], on="frequency_hz", suffixes=("_1", "_2")
        )
        return pair.set_index("frequency_hz").sort_index()

    def shared_band(self) -> tuple[float, ...]:
        """Frequencies [Hz] of the longest run of adjacent grid points where both stable.

        Examples
        --------
        >>> import pandas as pd
        >>> rows = [("Na", f, s) for f, s in [(1, "stable"), (2, "stable"), (3, "fell")]]
        >>> rows += [("Cs", f, "stable") for f in (1, 2, 3)]
        >>> t = pd.DataFrame(rows, columns=["ion", "frequency_hz", "status"])
        >>> DopingEffect(params=WalkerParams.chapter(), n_parallel=4, n_series=3,
        ...              ions=("Na", "Cs"), frequencies_hz=(1.0, 2.0, 3.0), amplitude_v=2.5,
        ...              table=t).shared_band()
        (1.0, 2.0)
        """
        pair = self._pair()
        both = (pair["status_1"] == "stable") & (pair["status_2"] == "stable")
        best: list[float] = []
        run: list[float] = []
        for f, ok in zip(pair.index, both, strict=True):
            if ok:
                run.append(float(f))
                if len(run) > len(best):
                    best = list(run)
            else:
                run = []
        return tuple(best)

    def scores(self) -> dict[str, object]:
        """The summary scores (see the module docstring); NaN where undefined.

        Examples
        --------
        >>> e = doping_effect(WalkerParams.chapter(m_leg=0.001), 4, 3,
        ...                   frequencies=(2.0, 2.25))  # doctest: +SKIP
        >>> e.scores()["shared_band_width_hz"]  # doctest: +SKIP
        0.25
        """
        band = self.shared_band()
        pair = self._pair().loc[list(band)] if band else self._pair().iloc[:0]
        out: dict[str, object] = {
            "first_ion": self.ions[0],
            "second_ion": self.ions[1],
            "shared_band_lo_hz": band[0] if band else math.nan,
            "shared_band_hi_hz": band[-1] if band else math.nan,
            "shared_band_width_hz": (band[-1] - band[0]) if band else 0.0,
            "n_shared_band": len(band),
        }
        if band:
            v1, v2 = pair["speed_m_per_s_1"], pair["speed_m_per_s_2"]
            p1, p2 = pair["power_w_1"], pair["power_w_2"]
            out["fraction_first_faster"] = float((v1 > (1 + MARGIN) * v2).mean())
            out["mean_speed_ratio"] = float((v1 / v2).mean())
            out["mean_power_ratio"] = float((p1 / p2).mean())
            out["first_more_power_everywhere"] = bool((p1 > (1 + MARGIN) * p2).all())
        else:
            out["fraction_first_faster"] = math.nan
            out["mean_speed_ratio"] = math.nan
            out["mean_power_ratio"] = math.nan
            out["first_more_power_everywhere"] = False
        t = self.table
        for k, ion in enumerate(self.ions[:2], start=1):
            st = t[(t["ion"] == ion) & (t["status"] == "stable")]
            out[f"n_stable_{k}"] = len(st)
            for s in STATUSES[1:]:
                out[f"n_{s}_{k}"] = int(((t["ion"] == ion) & (t["status"] == s)).sum())
            out[f"speed_min_{k}_m_per_s"] = (
                float(st["speed_m_per_s"].min()) if len(st) else math.nan
            )
            out[f"speed_max_{k}_m_per_s"] = (
                float(st["speed_m_per_s"].max()) if len(st) else math.nan
            )
            out[f"mean_power_{k}_w"] = float(st["power_w"].mean()) if len(st) else math.nan
        out["doping_effective"] = bool(
            out["shared_band_width_hz"] >= 0.5 - 1e-9
            and out["fraction_first_faster"] >= 0.9
            and out["first_more_power_everywhere"]
        )
        return out

    def summary(self) -> dict[str, object]:
        """Scores plus the design (JSON-ready; counts as ints).

        Examples
        --------
        >>> e = doping_effect(WalkerParams.chapter(), 4, 3, frequencies=(2.0,))
        >>> e.summary()["n_parallel"], e.summary()["n_frequencies"]
        (4, 1)
        """
        return {
            "params": self.params.to_dict(),
            "n_parallel": int(self.n_parallel),
            "n_series": int(self.n_series),
            "amplitude_v": float(self.amplitude_v),
            "n_frequencies": len(self.frequencies_hz),
            **self.scores(),
        }

    def to_pandas(self) -> pd.DataFrame:
        """The per-(ion, frequency) table (a copy)."""
        return self.table.copy()

    def plot(self, ax=None, title: str | None = None):
        """Speed against frequency per ion: entrained, non-entrained and falls distinct.

        Stable entrained gaits are filled markers joined by a line only between adjacent
        stable frequencies; unstable gaits open markers; non-entrained walks small grey-edged
        markers at their own speed; falls crosses on the frequency axis (never a speed).

        Examples
        --------
        >>> import matplotlib
        >>> matplotlib.use("Agg")
        >>> e = doping_effect(WalkerParams.chapter(), 4, 3, frequencies=(2.0, 2.5))
        >>> ax = e.plot()
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 4))
        plot_speed_vs_frequency(ax, self.table, self.ions)
        ax.set_title(title or "speed vs input frequency")
        return ax


ION_STYLES = {
    "Na": ("#0072B2", "-", "o"),
    "Cs": ("#D55E00", "--", "s"),
    "TEA": ("#009E73", ":", "^"),
}
"""Colour-blind-safe (Okabe–Ito) colour, line style and marker per ion."""


def ion_style(ion: str) -> tuple[str, str, str]:
    """Colour, line style and marker of ``ion`` in the doping-effect plots."""
    return ION_STYLES.get(ion, ("#CC79A7", "-.", "D"))


def plot_speed_vs_frequency(ax, table: pd.DataFrame, ions: Sequence[str], style=ion_style) -> None:
    """Draw the speed–frequency panel of a doping-effect table on ``ax`` (see ``plot``)."""
    for ion in ions:
        d = table[table["ion"] == ion].sort_values("frequency_hz")
        color, ls, marker = style(ion)
        f = d["frequency_hz"].to_numpy(float)
        v = d["speed_m_per_s"].to_numpy(float) * 1e3
        st = d["status"].to_numpy()
        stable = st == "stable"
        seg = np.where(stable, v, np.nan)  # NaN breaks the line at every non-stable point
        ax.plot(f, seg, ls=ls, color=color, lw=1.2)
        ax.plot(
            f[stable], v[stable], marker, color=color, ms=6, ls="none", label=f"{ion}⁺ stable gait"
        )
        m = st == "unstable"
        ax.plot(
            f[m],
            v[m],
            marker,
            mfc="none",
            color=color,
            ms=6,
            ls="none",
            label=f"{ion}⁺ unstable gait",
        )
        m = st == "not_entrained"
        ax.plot(f[m], v[m], ".", color=color, ms=5, ls="none", label=f"{ion}⁺ not entrained")
        m = st == "fell"
        ax.plot(
            f[m],
            np.full(m.sum(), 0.02),
            "x",
            transform=ax.get_xaxis_transform(),
            color=color,
            ms=7,
            ls="none",
            label=f"{ion}⁺ fell (no speed)",
        )
    ax.set_xlabel("input frequency [Hz]")
    ax.set_ylabel("average speed [mm/s]")
    ax.grid(alpha=0.3)


def doping_effect(
    params: WalkerParams,
    n_parallel: int | LinearActuator = 4,
    n_series: int = 3,
    *,
    ions: Sequence[str] = ("Na", "Cs"),
    amplitude_v: float = 2.5,
    frequencies: Sequence[float] = DEFAULT_FREQUENCIES_HZ,
    coupling: str = "full",
) -> DopingEffect:
    """Measure the doping effect on a walker design (chapter §8.4.3).

    Parameters
    ----------
    params : WalkerParams
        The walker (level ground: ``slope`` is used as given).
    n_parallel : int or LinearActuator
        Units in parallel of the hip actuator, or an actuator whose ``n_parallel`` and
        ``n_series`` are used (its ion is replaced by each of ``ions``).
    n_series : int
        Units in series (ignored when ``n_parallel`` is an actuator).
    ions : sequence of str
        Counterions, at least two; the scores compare the first with the second.
    amplitude_v : float
        Amplitude of the ±square wave [V], 0 < amplitude ≤ 3 V (chapter: 2.5 V).
    frequencies : sequence of float
        Input frequencies [Hz], increasing (gaits are continued from one to the next).
    coupling : str
        Actuator model at the hip.

    Returns
    -------
    DopingEffect

    Examples
    --------
    >>> e = doping_effect(WalkerParams.chapter(m_leg=0.001), 4, 3, frequencies=(2.0,))
    >>> e.table["status"].tolist()
    ['stable', 'stable']
    """
    if not isinstance(params, WalkerParams):
        raise ParameterError(f"params must be a WalkerParams, got {type(params).__name__}")
    if isinstance(n_parallel, LinearActuator):
        n_parallel, n_series = n_parallel.n_parallel, n_parallel.n_series
    ions = tuple(str(i) for i in ions)
    if len(ions) < 2:
        raise ParameterError(f"ions must name at least two counterions, got {ions}")
    check_range("amplitude_v", amplitude_v, 0.0, 3.0, "V", low_open=True)
    freqs = tuple(float(f) for f in frequencies)
    if not freqs or any(f <= 0 for f in freqs) or any(np.diff(freqs) <= 0):
        raise ParameterError(f"frequencies must be positive and increasing [Hz], got {freqs}")
    rows = []
    for ion in ions:
        act = _Transfer(LinearActuator(ion=ion, n_parallel=int(n_parallel), n_series=int(n_series)))
        prev = None
        for f in freqs:
            row, gait = gait_point(params, act, f, amplitude_v, guess=prev, coupling=coupling)
            prev = gait
            rows.append({"ion": ion, "frequency_hz": f, **row})
    cols = [
        "ion",
        "frequency_hz",
        "status",
        "spectral_radius",
        "speed_m_per_s",
        "step_length_m",
        "step_period_s",
        "power_w",
        "cost_of_transport",
        "gait_note",
    ]
    return DopingEffect(
        params=params,
        n_parallel=int(n_parallel),
        n_series=int(n_series),
        ions=ions,
        frequencies_hz=freqs,
        amplitude_v=float(amplitude_v),
        table=pd.DataFrame(rows, columns=cols),
    )
