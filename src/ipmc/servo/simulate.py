"""Closed-loop simulation: the discrete LQ servo against a continuous plant (chapter §8.3.4).

Each sample ``k`` (period ``dt``):

1. measure ``y_k`` (the plant's contraction plus optional Gaussian noise, seeded);
2. ``w_k = −K(x̂_k − N_x r_k) + N_u r_k − k_i z_k`` (virtual input of the LTI part);
3. saturate in ``w`` space at the image of the voltage limit, ``w̄_k = clip(w_k, N(−3), N(3))``,
   and apply ``v_k = N⁻¹(w̄_k)`` (Fig. 8.10; ``v_k = w̄_k`` for a linear plant) — so ``|v|`` ≤ 3 V
   always;
4. integrate ``z_{k+1} = z_k + dt (y_k − r_k)`` — with anti-windup (conditional integration),
   the step is skipped while the controller is saturated and the error would drive it further
   into saturation;
5. observer ``x̂_{k+1} = A_d x̂_k + B_d w̄_k + L (y_k − C_d x̂_k)`` (fed with the input actually
   applied, with or without anti-windup);
6. the plant (a continuous LTI block, possibly with its own static map ``N_true``, gain mismatch
   and slow mode) is advanced by the exact zero-order-hold solution over ``[t_k, t_{k+1})``.

So the samples of the continuous plant are exact, not an ODE approximation — except for a plant
with an LTI block *before* its map (``ServoPlant.pre``, the chapter's N at P2's input), whose
map output is sampled and held. Current and power
come from the plant's admittance driven by the applied voltage.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ipmc import _lti
from ipmc._validate import check_int, check_positive, check_steps, record_stride
from ipmc.errors import ParameterError
from ipmc.servo.design import ServoDesign
from ipmc.servo.plant import as_plant, balanced, discretize
from ipmc.servo.reference import Reference

__all__ = [
    "MAX_SAMPLES",
    "MAX_STEPS",
    "ServoResult",
    "UnreachableReferenceWarning",
    "simulate_servo",
]

MAX_SAMPLES = 2_000_000
"""Default limit on the stored rows of one servo run (≈ 200 MB)."""

MAX_STEPS = 100_000_000
"""Default limit on the controller samples of one servo run (its compute time: hours)."""

BLOCK = 4096
"""Controller samples per streamed block (the reference, noise and current in flight)."""

_FULL_RATE_KEYS = (
    "rms_error_m",
    "peak_voltage_v",
    "final_voltage_v",
    "saturation_fraction",
    "saturated_at_end",
    "peak_current_a",
    "mean_power_w",
    "energy_j",
)


class UnreachableReferenceWarning(UserWarning):
    """The reference leaves the static range the actuator reaches within the voltage limit."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ServoResult:
    """Time series of a closed-loop run, from :func:`simulate_servo`.

    Attributes
    ----------
    time : ndarray
        Sample times [s].
    reference : ndarray
        Reference contraction [m].
    displacement : ndarray
        True contraction of the plant [m].
    measurement : ndarray
        Measured contraction (with noise) [m].
    estimated_displacement : ndarray
        Observer's estimate ``C_d x̂`` [m].
    voltage : ndarray
        Applied voltage [V] (``|v|`` ≤ the limit).
    control : ndarray
        Unsaturated controller output ``w`` (volt-equivalents).
    integrator : ndarray
        Error integral ``z`` [m·s].
    saturated : ndarray of bool
        Whether the controller output was clipped at that sample.
    current, power : ndarray
        Current [A] and electrical power [W] (NaN if the plant has no admittance).
    voltage_limit : float
        [V].
    anti_windup : bool
        Whether conditional integration was on.
    reference_unreachable : bool
        The reference leaves the design model's static range ``output_range`` at some time.
    output_range : tuple of float
        That range [m].
    record_every : int
        Stride of the stored samples: the series holds every ``record_every``-th controller
        sample (1: every sample).
    full_rate : dict or None
        For a decimated run (``record_every`` > 1), the summary figures computed on the
        full-rate signals while streaming (see :meth:`summary`); None when every sample is
        stored.

    Examples
    --------
    >>> from ipmc.servo import design_lq_servo
    >>> res = simulate_servo(design_lq_servo("Na"), None, "step:0.001", 2.0)
    >>> list(res.to_pandas().columns[:4])
    ['time_s', 'reference_m', 'displacement_m', 'measurement_m']
    >>> res.summary()["reference_unreachable"]
    False
    """

    time: np.ndarray
    reference: np.ndarray
    displacement: np.ndarray
    measurement: np.ndarray
    estimated_displacement: np.ndarray
    voltage: np.ndarray
    control: np.ndarray
    integrator: np.ndarray
    saturated: np.ndarray
    current: np.ndarray
    power: np.ndarray
    voltage_limit: float
    anti_windup: bool
    reference_unreachable: bool
    output_range: tuple[float, float]
    record_every: int = 1
    full_rate: dict[str, float | bool] | None = None

    def summary(self) -> dict[str, float | bool]:
        """Scalar figures of the run.

        A *plateau* is a stretch of constant reference (≥ 3 samples); a *change* runs from the
        end of one plateau (or from t = 0 and the initial displacement) to the end of the next
        plateau with a different level — a step, or a ramp and its plateau. The step figures
        refer to the first change (NaN if there is none, e.g. for a sine):

        * ``rise_time_s`` — 10 % to 90 % of the change, from its start;
        * ``overshoot`` — largest excursion beyond the target, as a fraction of the change
          (≥ 0);
        * ``settling_time_s`` — last time outside ±2 % of the change, from its start;
        * ``steady_state_error_m`` / ``steady_state_error_rel`` — mean ``|y − r|`` over the last
          10 % of the last plateau covering ≥ 5 % of the run, absolute [m] and relative to
          the change that led to it (NaN if there is none, e.g. a sine);
        * ``rms_error_m`` — RMS of ``y − r`` over the whole run;
        * ``peak_voltage_v``, ``final_voltage_v``, ``saturation_fraction`` (of the samples);
        * ``voltage_drift_v_per_s`` — slope of a straight-line fit to the voltage over the
          second half of the run (the creep of Fig. 8.11b);
        * ``reference_unreachable`` — the flag; ``saturated_at_end`` — saturated throughout
          the last 5 % of the run;
        * ``peak_current_a``, ``mean_power_w``, ``energy_j``.

        Of a decimated run (``record_every`` > 1), ``rms_error_m``, ``peak_voltage_v``,
        ``final_voltage_v``, ``saturation_fraction``, ``saturated_at_end``,
        ``peak_current_a``, ``mean_power_w`` and ``energy_j`` are exact: computed on the
        full-rate signals while streaming (:attr:`full_rate`), not on the stored samples.
        The step figures, the steady-state error and the drift are read from the stored
        samples (plateaus counted in stored samples; times within ``record_every`` × dt).
        """
        t, y, r, v = self.time, self.displacement, self.reference, self.voltage
        # Plateaus: stretches of constant reference of ≥ 3 samples; a "change" runs from the
        # end of one plateau (or t = 0, from the initial displacement) to the end of the next.
        plateaus = [seg for seg in _segments(r) if seg[1] - seg[0] >= 3]
        y0 = float(y[0])
        out: dict[str, float | bool] = {
            "rise_time_s": np.nan,
            "overshoot": np.nan,
            "settling_time_s": np.nan,
            "steady_state_error_m": np.nan,
            "steady_state_error_rel": np.nan,
        }
        changes = []  # (change start index, plateau end index, level before, level after)
        prev_end, prev_level = 0, y0
        for a, b in plateaus:
            if r[a] != prev_level:
                changes.append((prev_end, b, prev_level, float(r[a])))
            prev_end, prev_level = b, float(r[a])
        if changes:
            a, b, _, target = changes[0]
            start = float(y[a]) if a > 0 else y0
            step = target - start
            if step != 0:
                ts, ys = t[a:b] - t[a], (y[a:b] - start) / step
                out["rise_time_s"] = _crossing(ts, ys, 0.9) - _crossing(ts, ys, 0.1)
                out["overshoot"] = max(0.0, float(np.max(ys)) - 1.0)
                outside = np.nonzero(np.abs(ys - 1.0) > 0.02)[0]
                out["settling_time_s"] = (
                    float(ts[outside[-1] + 1])
                    if outside.size and outside[-1] + 1 < ts.size
                    else (np.nan if outside.size else 0.0)
                )
        long = [seg for seg in plateaus if seg[1] - seg[0] >= max(10, 0.05 * t.size)]
        if long:
            a, b = long[-1]
            before = next((c[2] for c in reversed(changes) if c[1] == b), None)
            tail = slice(b - max(1, (b - a) // 10), b)
            sse = float(np.mean(np.abs(y[tail] - r[tail])))
            out["steady_state_error_m"] = sse
            if before is not None and r[a] != before:
                out["steady_state_error_rel"] = sse / abs(float(r[a]) - before)
        half = t >= t[0] + 0.5 * (t[-1] - t[0])
        drift = float(np.polyfit(t[half], v[half], 1)[0]) if half.sum() >= 2 else np.nan
        n_end = max(1, t.size // 20)
        out.update(
            {
                "rms_error_m": float(np.sqrt(np.mean((y - r) ** 2))),
                "peak_voltage_v": float(np.max(np.abs(v))),
                "final_voltage_v": float(v[-1]),
                "voltage_drift_v_per_s": drift,
                "saturation_fraction": float(np.mean(self.saturated)),
                "reference_unreachable": bool(self.reference_unreachable),
                "saturated_at_end": bool(np.all(self.saturated[-n_end:])),
                "peak_current_a": float(np.max(np.abs(self.current)))
                if np.all(np.isfinite(self.current))
                else np.nan,
                "mean_power_w": float(np.mean(self.power)),
                "energy_j": float(np.sum(self.power[:-1] * np.diff(t))),
            }
        )
        if self.full_rate is not None:
            out.update({key: self.full_rate[key] for key in _FULL_RATE_KEYS})
        return out

    def to_pandas(self) -> pd.DataFrame:
        """Tidy table with unit-suffixed columns."""
        return pd.DataFrame(
            {
                "time_s": self.time,
                "reference_m": self.reference,
                "displacement_m": self.displacement,
                "measurement_m": self.measurement,
                "estimated_displacement_m": self.estimated_displacement,
                "voltage_v": self.voltage,
                "control_v": self.control,
                "integrator_m_s": self.integrator,
                "saturated": self.saturated,
                "current_a": self.current,
                "power_w": self.power,
            }
        )

    def plot(self, ax=None, label: str | None = None):
        """Displacement and reference [mm] over voltage [V]; returns the two axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(2, 1, sharex=True, figsize=(6.5, 5))
        ax[0].plot(self.time, self.reference * 1e3, "k--", lw=1, label="reference")
        ax[0].plot(self.time, self.displacement * 1e3, label=label or "displacement")
        ax[0].set_ylabel("contraction [mm]")
        ax[0].legend(loc="best", fontsize=8)
        ax[1].plot(self.time, self.voltage, label=label)
        for s in (-1, 1):
            ax[1].axhline(s * self.voltage_limit, color="r", lw=0.7, ls=":")
        ax[1].set_ylabel("voltage [V]")
        ax[1].set_xlabel("time [s]")
        return ax


def _segments(r: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [a, b) over which ``r`` is constant."""
    cuts = np.nonzero(np.diff(r) != 0)[0] + 1
    edges = np.r_[0, cuts, r.size]
    return [(int(edges[i]), int(edges[i + 1])) for i in range(edges.size - 1)]


def _crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    i = int(np.argmax(y >= level))
    if y[i] < level:
        return np.nan
    if i == 0:
        return float(t[0])
    return float(np.interp(level, [y[i - 1], y[i]], [t[i - 1], t[i]]))


def simulate_servo(
    design: ServoDesign,
    plant: object = None,
    reference: object = 0.002,
    duration: float = 20.0,
    dt: float | None = None,
    *,
    noise: float = 0.0,
    seed: int | None = 0,
    anti_windup: bool = True,
    record_every: int | None = None,
    max_samples: int = MAX_SAMPLES,
    max_steps: int = MAX_STEPS,
) -> ServoResult:
    """Run the discrete LQ servo against a continuous plant.

    Parameters
    ----------
    design : ServoDesign
        From :func:`~ipmc.servo.design_lq_servo`.
    plant : optional
        The "true" plant: a :class:`~ipmc.servo.ServoPlant` (gain mismatch, slow mode,
        static map), a LinearActuator, an ion name, an LTI system or a Hammerstein model.
        Default: the plant the design was made for.
    reference : float, str, Reference or callable
        Reference contraction [m]: a number (a step at t = 0), a spec ``step:A[:DELAY]``,
        ``square:A:PERIOD``, ``sine:A:PERIOD``, ``csv:PATH``, a :class:`Reference`, or a
        function of time [s] returning [m].
    duration : float
        Simulated time [s], > 0.
    dt : float, optional
        Must equal the design's sample time if given (the controller runs at it).
    noise : float
        Standard deviation of the measurement noise [m], ≥ 0.
    seed : int or None
        Seed of the noise generator (explicit, for reproducible runs).
    anti_windup : bool
        Conditional integration while saturated (default); False to compare without it.
    record_every : int, optional
        Keep the time series at every ``record_every``-th controller sample. Default None:
        every sample while at most ``max_samples`` rows are stored, then every 2nd, 4th, …
        (uniform decimation, so the series spans the whole run). The loop always runs at
        the full rate (the decimation changes no sample); the error, voltage, current,
        power and energy figures of :meth:`ServoResult.summary` are computed on the
        full-rate signals while streaming, not on the decimated ones. A fixed
        ``record_every`` whose series would exceed ``max_samples`` rows is refused up front
        (ParameterError with the numbers).
    max_samples : int
        Largest number of time-series rows kept (default 2·10⁶: ≈ 180 MB).
    max_steps : int
        Largest number of controller samples (``duration / dt + 1``, default 10⁸); a longer
        run is refused before any work (shorten ``duration``, or raise this limit). The
        reference, the noise and the current are generated in blocks of :data:`BLOCK`
        samples, so memory does not grow with the run, only with the stored rows.

    Returns
    -------
    ServoResult

    Warns
    -----
    UnreachableReferenceWarning
        If the reference leaves the static range the design model reaches within the
        voltage limit (``design.output_range``); ``summary()["reference_unreachable"]`` is
        then True. The servo still runs (and saturates), it does not chase silently.

    Examples
    --------
    >>> from ipmc.servo import design_lq_servo
    >>> d = design_lq_servo("Na")
    >>> s = simulate_servo(d, reference="step:0.002", duration=5.0).summary()
    >>> bool(s["steady_state_error_rel"] < 1e-3), bool(s["peak_voltage_v"] <= 3.0)
    (True, True)
    >>> long = simulate_servo(d, reference="square:0.001:4", duration=40.0, record_every=10)
    >>> long.time.size, round(float(long.time[1]), 6)  # 40 001 samples run, 4 001 stored
    (4001, 0.01)
    """
    if not isinstance(design, ServoDesign):
        raise ParameterError(
            f"design must be a ServoDesign from design_lq_servo, got {type(design).__name__}"
        )
    h = design.dt
    if dt is not None and abs(check_positive("dt", dt, "s") - h) > 1e-12 * h:
        raise ParameterError(
            f"dt = {dt:g} s differs from the design's sample time {h:g} s; redesign at that dt"
        )
    duration = check_positive("duration", duration, "s")
    if duration < 2 * h:
        raise ParameterError(
            f"duration = {duration:g} s must cover at least two samples of {h:g} s"
        )
    n_steps = int(round(duration / h)) + 1
    what = f"duration = {duration:g} s at the design's sample time {h:g} s"
    check_steps(
        n_steps, max_steps, what=what, hint=f"duration ≤ {(max(2, max_steps) - 1) * h:.6g} s"
    )
    every = record_stride(n_steps, record_every, max_samples, what=what)
    noise = check_positive("noise", noise, "m", allow_zero=True)
    if seed is not None:
        seed = check_int("seed", seed, 0)
    sp = design.plant if plant is None else as_plant(plant)

    if callable(reference) and not isinstance(reference, (str, Reference)):
        ref_fn = reference

        def ref_at(t: np.ndarray) -> np.ndarray:
            r = np.asarray(ref_fn(t), dtype=float)
            if r.shape != t.shape or not np.all(np.isfinite(r)):
                raise ParameterError(
                    "a reference function must return one finite value [m] per time"
                )
            return r
    else:
        ref_at = Reference.parse(reference).sample

    # The reference first, block by block: checked and its range known before any work.
    lo, hi = design.output_range
    tol = 1e-9 * max(abs(lo), abs(hi))
    unreachable, r_far = False, 0.0
    for a in range(0, n_steps, BLOCK):
        rb = ref_at(np.arange(a, min(a + BLOCK, n_steps)) * h)
        j = int(np.argmax(np.abs(rb)))
        if abs(rb[j]) > abs(r_far):
            r_far = float(rb[j])
        unreachable = unreachable or bool(np.any(rb > hi + tol) or np.any(rb < lo - tol))
    if unreachable:
        warnings.warn(
            f"the reference reaches {r_far * 1e3:.4g} mm, outside the "
            f"static range [{lo * 1e3:.4g}, {hi * 1e3:.4g}] mm the actuator reaches within "
            f"±{design.voltage_limit:g} V; the servo will saturate and cannot track it",
            UnreachableReferenceWarning,
            stacklevel=2,
        )

    rng = np.random.default_rng(seed)

    # Controller (design model) matrices.
    Ad, Bd, Cd = (
        np.asarray(m, dtype=float) for m in (design.model_d.A, design.model_d.B, design.model_d.C)
    )
    bd, cd = Bd[:, 0], Cd[0]
    K, L, Ki = design.K, design.L, design.Ki
    kr = float(K @ design.Nx + design.Nu) if design.feedforward else 0.0
    wlo, whi = design.input_range
    comp = design.compensation
    vlim = design.voltage_limit

    # True plant, exact ZOH at the controller's sample time.
    Ap, Bp, Cp, Dp = discretize(sp.state_space(), h, "plant")
    bp, cp, dp = Bp[:, 0], Cp[0], float(Dp[0, 0])
    n_true = sp.nonlinearity
    pre = sp.pre_state_space()
    if pre is not None:
        A1, B1, C1, D1 = discretize(pre, h, "pre")
        b1, c1, d1 = B1[:, 0], C1[0], float(D1[0, 0])
        x1 = np.zeros(A1.shape[0])
    # Current: the admittance driven by the applied voltage, streamed block by block.
    admittance = None
    if sp.admittance is not None:
        adm = balanced(sp.admittance, "admittance")
        admittance = _lti.DStream(*discretize(adm, h, "admittance"), n_samples=n_steps)

    n = Ad.shape[0]
    xh = np.zeros(n)
    xp = np.zeros(Ap.shape[0])
    z = 0.0
    u_prev = 0.0
    rows = (n_steps - 1) // every + 1
    cols = {name: np.empty(rows) for name in ("t", "r", "y", "ym", "yh", "v", "w", "z", "i")}
    sat_out = np.zeros(rows, dtype=bool)
    y, ym, yh = np.empty(BLOCK), np.empty(BLOCK), np.empty(BLOCK)
    v, w_out, zs = np.empty(BLOCK), np.empty(BLOCK), np.empty(BLOCK)
    sat = np.zeros(BLOCK, dtype=bool)
    # Full-rate figures, accumulated while streaming.
    sq_err = peak_v = n_sat = p_sum = energy = peak_i = 0.0
    i_finite = True
    last_unsat = -1
    t_prev = p_prev = 0.0
    stored = 0
    for a in range(0, n_steps, BLOCK):
        m = min(BLOCK, n_steps - a)
        t = np.arange(a, a + m) * h
        r = ref_at(t)
        e_noise = rng.normal(0.0, noise, m) if noise > 0 else np.zeros(m)
        for j in range(m):
            yk = cp @ xp + dp * u_prev
            ymk = yk + e_noise[j]
            rk = r[j]
            yhk = cd @ xh
            wk = -(K @ xh) + kr * rk - Ki * z
            wb = min(max(wk, wlo), whi)
            if comp is not None:
                vk = comp.voltage_scalar(wb)
            else:
                vk = wb
            vk = min(max(vk, -vlim), vlim)
            ek = ymk - rk
            saturated = wb != wk
            if not (anti_windup and saturated and (wk - wb) * (-Ki * ek) > 0):
                z_next = z + h * ek
            else:
                z_next = z
            y[j], ym[j], yh[j], v[j], w_out[j], zs[j], sat[j] = yk, ymk, yhk, vk, wk, z, saturated
            # Observer with the input the LTI block is believed to receive.
            xh = Ad @ xh + bd * wb + L * (ymk - yhk)
            z = z_next
            if pre is not None:
                fk = c1 @ x1 + d1 * vk  # output of the block before the map, held over the sample
                x1 = A1 @ x1 + b1 * vk
            else:
                fk = vk
            up = float(n_true(np.asarray([fk]))[0]) if n_true is not None else fk
            xp = Ap @ xp + bp * up
            u_prev = up
        vb, sb = v[:m], sat[:m]
        ib = admittance(vb)[:, 0] if admittance is not None else np.full(m, np.nan)
        pb = vb * ib
        sq_err += float(np.sum((y[:m] - r) ** 2))
        peak_v = max(peak_v, float(np.max(np.abs(vb))))
        n_sat += int(np.count_nonzero(sb))
        if not sb.all():
            last_unsat = a + int(np.nonzero(~sb)[0][-1])
        i_finite = i_finite and bool(np.all(np.isfinite(ib)))
        if i_finite:
            peak_i = max(peak_i, float(np.max(np.abs(ib))))
        p_sum += float(np.sum(pb))
        if a > 0:
            energy += p_prev * (float(t[0]) - t_prev)
        energy += float(np.sum(pb[:-1] * np.diff(t)))
        t_prev, p_prev = float(t[-1]), float(pb[-1])
        keep = slice((-a) % every, m, every)
        k = len(range(*keep.indices(m)))
        out = slice(stored, stored + k)
        for name, src in (
            ("t", t),
            ("r", r),
            ("y", y),
            ("ym", ym),
            ("yh", yh),
            ("v", v),
            ("w", w_out),
            ("z", zs),
            ("i", ib),
        ):
            cols[name][out] = src[keep]
        sat_out[out] = sat[keep]
        stored += k

    full_rate = None
    if every > 1:
        full_rate = {
            "rms_error_m": float(np.sqrt(sq_err / n_steps)),
            "peak_voltage_v": peak_v,
            "final_voltage_v": float(v[(n_steps - 1) % BLOCK]),
            "saturation_fraction": n_sat / n_steps,
            "saturated_at_end": bool(last_unsat < n_steps - max(1, n_steps // 20)),
            "peak_current_a": peak_i if i_finite else np.nan,
            "mean_power_w": p_sum / n_steps,
            "energy_j": energy,
        }
    return ServoResult(
        time=cols["t"],
        reference=cols["r"],
        displacement=cols["y"],
        measurement=cols["ym"],
        estimated_displacement=cols["yh"],
        voltage=cols["v"],
        control=cols["w"],
        integrator=cols["z"],
        saturated=sat_out,
        current=cols["i"],
        power=cols["v"] * cols["i"],
        voltage_limit=vlim,
        anti_windup=bool(anti_windup),
        reference_unreachable=unreachable,
        output_range=(lo, hi),
        record_every=every,
        full_rate=full_rate,
    )
