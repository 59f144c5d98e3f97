"""Redoping simulation: a film through a schedule of baths, exercise and rinses (§8.6).

:func:`simulate_redoping` runs a film (an ion or a composition) through a schedule
(:mod:`ipmc.doping.schedule`) with the first-order kinetics (default, exact solution per
segment) or the optional 1-D interdiffusion model, and returns a
:class:`RedopingResult` holding the compositions over time. The actuator at any time is
``LinearActuator(ion=composition)`` (compositions are mixed by :func:`ipmc.actuator.mix`);
the chapter's observable (Fig. 8.23) is the peak current of a 2.0 V step,
:meth:`RedopingResult.peak_current_at`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ipmc._validate import check_positive, check_steps, names, record_stride
from ipmc.doping.diffusion import InterdiffusionModel
from ipmc.doping.kinetics import ExchangeKinetics, as_bath, as_composition
from ipmc.doping.schedule import Segment, as_schedule, exercise_intensity
from ipmc.errors import ParameterError

__all__ = [
    "MAX_SAMPLES",
    "MAX_STEPS",
    "MEASUREMENT_VOLTAGE",
    "RedopingResult",
    "peak_current",
    "simulate_redoping",
]

MAX_SAMPLES = 2_000_000
"""Default limit on the compositions a redoping run stores (≈ 4 years at dt = 60 s)."""

MAX_STEPS = 1_000_000_000
"""Default limit on the full-rate samples of one redoping run (its compute time)."""

BLOCK = 1 << 15
"""Samples per streamed block of a first-order segment (the memory in flight)."""

MEASUREMENT_VOLTAGE: float = 2.0
"""Step voltage [V] of the chapter's measurement (§8.6.1)."""

MODELS = ("first_order", "diffusion")


def peak_current(
    composition: str | Mapping[str, float],
    voltage: float = MEASUREMENT_VOLTAGE,
    *,
    duration: float = 2.0,
    dt: float = 1e-3,
    **actuator_kw: object,
) -> float:
    """Peak current [A] of a ``voltage`` step for a film of ``composition``.

    ``LinearActuator(ion=composition, **actuator_kw).step(voltage)`` →
    ``summary()["peak_current_a"]`` (one elementary unit of four films by default).

    Parameters
    ----------
    composition : str or dict
        Film: a counterion name, or a dict ion → mole fraction (summing to 1).
    voltage : float, optional
        Step voltage [V]; default :data:`MEASUREMENT_VOLTAGE` (2.0 V, §8.6.1).
    duration : float, optional
        Length [s] of the simulated step, > 0; default 2.0 s.
    dt : float, optional
        Sample interval [s], 0 < dt ≤ ``duration``; default 1 ms.
    **actuator_kw
        Further keywords of :class:`ipmc.actuator.LinearActuator` (``n_parallel``,
        ``n_series``, ``voltage_limit``, ...).

    Returns
    -------
    float
        Peak current [A] of the step response.

    Examples
    --------
    >>> round(peak_current("Na"), 4)  # 4 films × 2.0 V / R_s(Na) = 8/15
    0.5333
    """
    from ipmc.actuator import LinearActuator

    comp = as_composition("composition", composition)
    act = LinearActuator(ion=comp, **actuator_kw)  # type: ignore[arg-type]
    return act.step(voltage, duration=duration, dt=dt).summary()["peak_current_a"]


@dataclass(frozen=True, slots=True)
class _Piece:
    t0: float
    t1: float
    x0: np.ndarray
    x_eq: np.ndarray | None
    u: float | Callable[[float], float]
    bath: dict[str, float] | None


@dataclass(frozen=True, slots=True, kw_only=True)
class RedopingResult:
    """Compositions of a film over a doping schedule.

    Attributes
    ----------
    time : ndarray
        Sample times [s] from the start of the schedule (baths and rinses).
    bath_time : ndarray
        Time spent in exchange baths up to each sample [s] (the chapter's time axis).
    ions : tuple of str
        Ion names, the columns of ``fractions``.
    fractions : ndarray (n_t, n_ions)
        Mole fractions (thickness averages for the diffusion model), each row sums to 1.
    exercise : ndarray
        Exercise intensity ``u`` of the segment each sample closes (NaN for rinses).
    segment : ndarray of int
        Index of the schedule segment each sample belongs to.
    model : str
        ``"first_order"`` or ``"diffusion"``.
    profiles : ndarray (n_t, n_cells, n_ions) or None
        Through-thickness profiles (diffusion model only).
    kinetics : ExchangeKinetics
        Exchange kinetics of the run (used by :meth:`fractions_at` to evaluate the exact
        first-order solution between samples).
    record_every : int
        Stride of the stored samples: every ``record_every``-th sample of the run, and
        each segment's end (1: every sample).
    full_rate : dict or None
        For a decimated first-order run, ``max_sum_error`` computed on every sample while
        streaming (see :meth:`summary`); None when every sample is stored.

    Examples
    --------
    >>> simulate_redoping("TEA", "Na", 600.0).fractions.shape  # 10 min sampled every 60 s
    (11, 2)
    """

    time: np.ndarray
    bath_time: np.ndarray
    ions: tuple[str, ...]
    fractions: np.ndarray
    exercise: np.ndarray
    segment: np.ndarray
    model: str
    profiles: np.ndarray | None = None
    kinetics: ExchangeKinetics = field(default_factory=ExchangeKinetics, repr=False)
    record_every: int = 1
    full_rate: dict[str, float] | None = None
    _pieces: tuple[_Piece, ...] = field(default=(), repr=False, compare=False)

    # -- compositions -----------------------------------------------------------------------
    def _check_t(self, t: float) -> float:
        t = float(t)
        if not (self.time[0] - 1e-9 <= t <= self.time[-1] + 1e-9):
            raise ParameterError(
                f"t = {t:g} s is outside the simulated span [{self.time[0]:g}, {self.time[-1]:g}] s"
            )
        return min(max(t, self.time[0]), self.time[-1])

    def fractions_at(self, t: float) -> np.ndarray:
        """Mole fractions (ordered as ``ions``) at time ``t`` [s].

        First-order model: exact solution of the segment containing ``t``; diffusion model:
        linear interpolation between samples.

        Examples
        --------
        >>> simulate_redoping("TEA", "Na", 600.0).fractions_at(0.0).tolist()
        [1.0, 0.0]
        """
        t = self._check_t(t)
        if self.model == "first_order" and self._pieces:
            for p in self._pieces:
                if t <= p.t1 + 1e-12:
                    if p.x_eq is None:
                        return p.x0.copy()
                    expo = self.kinetics.integrated_rate(p.u, t - p.t0, p.bath)
                    d = math.exp(-expo)
                    return d * p.x0 + (1.0 - d) * p.x_eq
        return np.array(
            [np.interp(t, self.time, self.fractions[:, j]) for j in range(len(self.ions))]
        )

    def composition_at(self, t: float, *, min_fraction: float = 0.0) -> dict[str, float]:
        """Composition dict at ``t`` [s]; ions below ``min_fraction`` dropped (renormalised).

        Examples
        --------
        >>> r = simulate_redoping("TEA", "Na", 3600.0)
        >>> sorted(r.composition_at(3600.0))
        ['Na', 'TEA']
        """
        x = self.fractions_at(t)
        comp = {i: float(v) for i, v in zip(self.ions, x, strict=True) if v > min_fraction}
        if min_fraction > 0:
            s = math.fsum(comp.values())
            comp = {k: v / s for k, v in comp.items()}
        return comp

    def ion_model_at(self, t: float):
        """The actuator's ion model at ``t`` [s]: :func:`ipmc.actuator.mix` of the composition.

        Examples
        --------
        >>> simulate_redoping("TEA", "Na", 60.0).ion_model_at(0.0).name
        'TEA'
        """
        from ipmc.actuator import mix

        return mix(self.composition_at(t))

    def actuator_at(self, t: float, **actuator_kw: object):
        """``ipmc.actuator.LinearActuator`` with the film's composition at ``t`` [s].

        Examples
        --------
        >>> act = simulate_redoping("TEA", "Na", 60.0).actuator_at(60.0, n_parallel=2)
        >>> act.n_parallel
        2
        """
        from ipmc.actuator import LinearActuator

        return LinearActuator(ion=self.ion_model_at(t), **actuator_kw)  # type: ignore[arg-type]

    def peak_current_at(
        self, t: float, voltage: float = MEASUREMENT_VOLTAGE, **kw: object
    ) -> float:
        """Peak current [A] of a ``voltage`` step (default 2.0 V, §8.6.1) at ``t`` [s].

        Examples
        --------
        >>> round(simulate_redoping("TEA", "Na", 600.0).peak_current_at(0.0), 4)  # 4 × 2 V / 120 Ω
        0.0667
        """
        return peak_current(self.composition_at(t), voltage, **kw)  # type: ignore[arg-type]

    def time_at_bath_time(self, bath_time: float) -> float:
        """The first time [s] at which ``bath_time`` [s] of exchange has accumulated.

        Examples
        --------
        >>> from ipmc.doping.schedule import chapter_protocol
        >>> r = simulate_redoping("TEA", "Na", chapter_protocol())  # 10 min rinse after each bath
        >>> r.time_at_bath_time(600.0), r.time_at_bath_time(1800.0)
        (600.0, 2400.0)
        """
        bt = float(bath_time)
        if not (0.0 <= bt <= self.bath_time[-1] + 1e-9):
            raise ParameterError(
                f"bath_time = {bt:g} s is outside [0, {self.bath_time[-1]:g}] s of this schedule"
            )
        i = int(np.searchsorted(self.bath_time, bt - 1e-9))
        i = min(i, self.time.size - 1)
        if i == 0:
            return float(self.time[0])
        b0, b1 = self.bath_time[i - 1], self.bath_time[i]
        if b1 == b0:
            return float(self.time[i])
        return float(np.interp(bt, [b0, b1], [self.time[i - 1], self.time[i]]))

    # -- tables ---------------------------------------------------------------------------
    def to_pandas(self) -> pd.DataFrame:
        """Tidy table: ``time_s, time_min, bath_time_s, bath_time_min, segment,
        exercise_u, x_<ion>…``.

        Examples
        --------
        >>> list(simulate_redoping("TEA", "Na", 60.0).to_pandas().columns)[-3:]
        ['exercise_u', 'x_TEA', 'x_Na']
        """
        df = pd.DataFrame(
            {
                "time_s": self.time,
                "time_min": self.time / 60.0,
                "bath_time_s": self.bath_time,
                "bath_time_min": self.bath_time / 60.0,
                "segment": self.segment,
                "exercise_u": self.exercise,
            }
        )
        for j, ion in enumerate(self.ions):
            df[f"x_{ion}"] = self.fractions[:, j]
        return df

    def summary(self) -> dict[str, float]:
        """Final time [s], bath time [s], final fractions ``x_<ion>`` and the largest
        deviation of ``Σx`` from 1.

        The final sample is always stored (a segment's end), so the final figures are
        exact at any ``record_every``; of a decimated first-order run ``max_sum_error`` is
        computed on every sample while streaming (:attr:`full_rate`), of a decimated
        diffusion run on the stored samples.

        Examples
        --------
        >>> round(simulate_redoping("TEA", "Na", 10800.0).summary()["x_Na"], 4)  # 1 − e^{−0.5}
        0.3935
        """
        out: dict[str, float] = {
            "final_time_s": float(self.time[-1]),
            "bath_time_s": float(self.bath_time[-1]),
            "max_sum_error": float(np.abs(self.fractions.sum(axis=1) - 1.0).max()),
        }
        if self.full_rate is not None:
            out["max_sum_error"] = self.full_rate["max_sum_error"]
        for j, ion in enumerate(self.ions):
            out[f"x_{ion}"] = float(self.fractions[-1, j])
        return out

    def plot(self, ax=None):
        """Mole fractions against time [min]; returns the axes.

        Examples
        --------
        >>> import matplotlib
        >>> matplotlib.use("Agg")
        >>> simulate_redoping("TEA", "Na", 600.0).plot().get_xlabel()
        'time [min]'
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 3.5))
        for j, ion in enumerate(self.ions):
            ax.plot(self.time / 60.0, self.fractions[:, j], label=ion)
        ax.set_xlabel("time [min]")
        ax.set_ylabel("mole fraction")
        ax.legend()
        return ax


def _ion_order(film: dict[str, float], segments: Sequence[Segment], default_bath) -> list[str]:
    ions = list(film)
    for s in segments:
        if s.rinse:
            continue
        b = s.bath if s.bath is not None else default_bath
        if isinstance(b, str):
            ions.append(b)
        elif isinstance(b, Mapping):
            ions.extend(b)
    return list(dict.fromkeys(ions))


def simulate_redoping(
    film_ion: str | Mapping[str, float],
    bath_ion: str | Mapping[str, float] | None = None,
    schedule: object = None,
    *,
    kinetics: ExchangeKinetics | None = None,
    model: str = "first_order",
    diffusion: InterdiffusionModel | None = None,
    dt: float = 60.0,
    record_every: int | None = None,
    max_samples: int = MAX_SAMPLES,
    max_steps: int = MAX_STEPS,
) -> RedopingResult:
    """Compositions of a film taken through a doping ``schedule`` (chapter §8.6).

    Parameters
    ----------
    film_ion : str or dict
        Initial film: an ion name or mole fractions summing to 1.
    bath_ion : str, dict or None
        Default bath for segments that do not name one (ion name, or dict ion → mol/m³).
    schedule : Segment, list, or float
        The segments (:class:`~ipmc.doping.schedule.Segment`, dicts for
        :meth:`Segment.from_dict`), or a single duration [s] in ``bath_ion`` at rest.
    kinetics : ExchangeKinetics, optional
        Rates (default: design.md §9 values); γ also scales the diffusion model.
    model : {"first_order", "diffusion"}
        Exchange model: the default first-order kinetics, or 1-D interdiffusion.
    diffusion : InterdiffusionModel, optional
        Settings of the diffusion model.
    dt : float
        Sample spacing [s] of the compositions (each segment's ends always sampled): the
        run has ``Σ ceil(segment duration / dt) + 1`` samples.
    record_every : int, optional
        Keep the compositions at every ``record_every``-th sample (and at each segment's
        end, so that :meth:`RedopingResult.time_at_bath_time` stays exact). Default None:
        every sample while at most ``max_samples`` rows are stored, then every 2nd, 4th, …
        (uniform decimation, so the series spans the whole schedule). The first-order
        model still evaluates every sample, in blocks of :data:`BLOCK` (its
        ``max_sum_error`` is computed on all of them, not on the decimated ones); the
        diffusion model integrates as before and is only read out at the stored samples.
        A fixed ``record_every`` whose series would exceed ``max_samples`` rows is refused
        up front (ParameterError with the numbers).
    max_samples : int
        Largest number of rows kept (default 2·10⁶).
    max_steps : int
        Largest number of samples of the run (default 10⁹); a longer schedule is refused
        before any work (raise ``dt``, or this limit).

    Returns
    -------
    RedopingResult

    Examples
    --------
    >>> from ipmc.doping.schedule import chapter_protocol
    >>> still = simulate_redoping("TEA", "Na", chapter_protocol(exercise=0.0))
    >>> moved = simulate_redoping("TEA", "Na", chapter_protocol(exercise=1.0))
    >>> t180 = still.time_at_bath_time(180 * 60.0)
    >>> t30 = moved.time_at_bath_time(30 * 60.0)
    >>> round(still.composition_at(t180)["Na"] - moved.composition_at(t30)["Na"], 12)
    0.0
    >>> year = simulate_redoping("TEA", "Na", 365 * 86400.0, record_every=1440)
    >>> year.time.size, float(year.time[1])  # a sample a minute, one a day stored
    (366, 86400.0)
    """
    from ipmc.actuator import available_ions, get_ion

    if model not in MODELS:
        raise ParameterError(f"model must be one of {names(MODELS)}, got {model!r}")
    kin = kinetics if kinetics is not None else ExchangeKinetics()
    if not isinstance(kin, ExchangeKinetics):
        raise ParameterError(f"kinetics must be an ExchangeKinetics, got {kin!r}")
    dt = check_positive("dt", dt, "s")
    film = as_composition("film_ion", film_ion)
    if schedule is None:
        raise ParameterError("schedule is required: a duration [s], a Segment or a list")
    segments = as_schedule(schedule)
    # Samples: 0, then ceil(duration / dt) per (non-empty) segment; each segment's end kept.
    counts = [max(1, math.ceil(s.duration / dt - 1e-9)) for s in segments if s.duration > 0.0]
    n_samples = 1 + sum(counts)
    ends = np.cumsum(counts, dtype=np.int64)
    total = sum(s.duration for s in segments)
    what = f"the schedule of {total:.6g} s at dt = {dt:g} s"
    check_steps(
        n_samples,
        max_steps,
        what=what,
        hint=f"raise dt to ≥ {total / max(1, max_steps - 1 - len(segments)):.3g} s",
    )

    def stored_rows(k: int) -> int:
        return len(range(0, n_samples, k)) + int(np.count_nonzero(ends % k))

    every = record_stride(n_samples, record_every, max_samples, what=what, rows=stored_rows)
    ions = _ion_order(film, segments, bath_ion)
    for ion in ions:
        try:
            get_ion(ion)
        except ParameterError:
            raise ParameterError(f"unknown ion {ion!r}; known: {names(available_ions())}") from None
    if any(s.is_exchange and s.bath is None for s in segments) and bath_ion is None:
        raise ParameterError("a bath segment names no bath and bath_ion was not given")

    idx = {ion: j for j, ion in enumerate(ions)}
    x = np.array([film.get(ion, 0.0) for ion in ions])
    dmodel = None
    profile = None
    if model == "diffusion":
        dmodel = diffusion if diffusion is not None else InterdiffusionModel()
        profile = dmodel.uniform(x)

    n_rows = stored_rows(every)
    times, btimes = np.empty(n_rows), np.empty(n_rows)
    rows = np.empty((n_rows, len(ions)))
    us, segs = np.empty(n_rows), np.zeros(n_rows, dtype=int)
    profs = np.empty((n_rows, *profile.shape)) if profile is not None else None
    times[0], btimes[0], rows[0], us[0] = 0.0, 0.0, x, np.nan
    if profs is not None:
        profs[0] = profile
    stored = 1
    sum_error = float(abs(x.sum() - 1.0))
    plain_rate = type(kin).integrated_rate is ExchangeKinetics.integrated_rate
    pieces = []
    t0, b0, g0 = 0.0, 0.0, 0  # start time, bath time and sample index of the segment
    for k, seg in enumerate(segments):
        if seg.duration == 0.0:
            continue
        n = max(1, math.ceil(seg.duration / dt - 1e-9))
        step = seg.duration / n  # the grid of np.linspace(0, duration, n + 1)
        if seg.rinse:
            x_eq, u, bath = None, float("nan"), None
        else:
            bath = as_bath(
                f"schedule[{k}].bath",
                seg.bath if seg.bath is not None else bath_ion,
                seg.concentration,
            )
            xe = kin.equilibrium(bath)
            x_eq = np.zeros(len(ions))
            for ion, v in xe.items():
                x_eq[idx[ion]] = v
            if seg.drive is not None:
                comp_now = {i: float(v) for i, v in zip(ions, x, strict=True) if v > 0}
                u = exercise_intensity(seg.drive, comp_now)
            else:
                u = seg.exercise
        u_val = float("nan") if (seg.rinse or callable(u)) else float(u)
        bath_scale = 0.0 if seg.rinse else 1.0

        def keep_of(j: np.ndarray, g0: int = g0, n: int = n) -> np.ndarray:
            """Samples j (1 … n) of this segment that are stored."""
            return ((g0 + j) % every == 0) | (j == n)

        def tau_of(j: np.ndarray, step: float = step, n: int = n, d: float = seg.duration):
            tau = j * step
            return np.where(j == n, d, tau)

        if dmodel is None:
            for j0 in range(1, n + 1, BLOCK):
                j = np.arange(j0, min(j0 + BLOCK, n + 1))
                tau = tau_of(j)
                if x_eq is None:
                    block = np.repeat(x[None], tau.size, axis=0)
                else:
                    if callable(u) or not plain_rate:
                        expo = np.array([kin.integrated_rate(u, float(s), bath) for s in tau])
                    else:
                        expo = kin.rate(float(u), bath) * tau
                    d = np.exp(-expo)[:, None]
                    block = d * x[None] + (1.0 - d) * x_eq[None]
                sum_error = max(sum_error, float(np.abs(block.sum(axis=1) - 1.0).max()))
                keep = keep_of(j)
                m = int(np.count_nonzero(keep))
                out = slice(stored, stored + m)
                times[out] = t0 + tau[keep]
                btimes[out] = b0 + bath_scale * tau[keep]
                rows[out] = block[keep]
                us[out], segs[out] = u_val, k
                stored += m
                last = block[-1]
        else:
            if x_eq is None:
                factor: float | Callable[[float], float] = 1.0
            elif callable(u):
                uu = u

                def factor(t: float, uu=uu, bb=bath) -> float:
                    return kin.rate(float(uu(t)), bb) / kin.k_still
            else:
                factor = kin.rate(u, bath) / kin.k_still
            j = np.arange(1, n + 1)
            j = j[keep_of(j)]
            tau = np.r_[0.0, tau_of(j)]
            run = dmodel.evolve(profile, ions, x_eq, seg.duration, rate_factor=factor, times=tau)
            block = dmodel.mean(run.profiles[1:])
            m = j.size
            out = slice(stored, stored + m)
            times[out] = t0 + tau[1:]
            btimes[out] = b0 + bath_scale * tau[1:]
            rows[out] = block
            us[out], segs[out] = u_val, k
            profs[out] = run.profiles[1:]
            stored += m
            profile = run.profiles[-1]
            last = block[-1]
        pieces.append(_Piece(t0, t0 + seg.duration, x.copy(), x_eq, u, bath))
        x = last.copy()
        t0 += seg.duration
        b0 += bath_scale * seg.duration
        g0 += n

    full_rate = None
    if every > 1 and dmodel is None:
        full_rate = {"max_sum_error": sum_error}
    return RedopingResult(
        time=times,
        bath_time=btimes,
        ions=tuple(ions),
        fractions=rows,
        exercise=us,
        segment=segs,
        model=model,
        profiles=profs,
        kinetics=kin,
        record_every=every,
        full_rate=full_rate,
        _pieces=tuple(pieces),
    )
