"""The chapter's identification procedure for the gray-box actuator model (§8.3.1, Fig. 8.7).

1. P(s) = P2(s)P1(s) from voltage → displacement data (subspace ID, then d2c);
2. P2(s) from load → displacement data;
3. P1(s) = P2(s)⁻¹P(s), either by dividing the two transfer functions (``"divide"``: P2's
   poles cancelled against the matching poles of P) or, when P's identified poles do not
   contain P2's (the usual case: P2's slow pair is nearly invisible in voltage → displacement
   data, since P1's own poles sit at the same frequencies), by applying P2⁻¹ to the voltage
   experiment's data (``"filter"``): with a low-pass ``F(s) = ω_f^r/(s + ω_f)^r`` of P2's
   relative degree r, ``F P2⁻¹ y = P1 (F v)`` exactly, so P1 is identified (order 3) from
   ``F v`` to ``F P2⁻¹ y``. ``F P2⁻¹`` is discretised by the matched pole–zero map
   ``z = exp(s·dt)`` (its zeros, P2's poles, then sit exactly on the sampled modes of y, so the
   40 Hz resonance cancels), DC gain matched; ``F`` by ZOH (the voltage is held between samples);

each continuous model trimmed of negligible leading numerator coefficients
(:func:`~ipmc.identify.trim_coefficients`: the chapter's "relative degree 1 → 2" for P2), and
of zeros beyond the Nyquist frequency ``π/dt``, which the samples do not determine (with a
nonlinear plant or a multi-level load the far zero of P2 lands at 5–15·10³ rad/s, of either
sign, where the coefficient rule keeps it; P2⁻¹ would then be unstable or amplify the noise).
The result can be registered as a new counterion model
(:meth:`ActuatorIdentification.register`), after which every ``ion=`` argument of the
package accepts its name.

Sign convention (docs/models.md): with the package's ``y = G (F_a − f_load)``, ``G = −P2``,
``F_a = −P1 v``, the displacement is ``y = P v + P2 f_load``, so load → displacement data give
P2 directly, with the chapter's sign.

:func:`synthetic_experiment` makes "measured" data from the chapter's model (plus, on request,
a large-deformation static nonlinearity at P2's input, and noise), for demos, figures and tests.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.signal as sps

from ipmc import _lti
from ipmc._validate import check_finite, check_int, check_positive
from ipmc.errors import IdentificationError, ParameterError
from ipmc.identify import _sim
from ipmc.identify.convert import (
    d2c,
    divide,
    relative_degree,
    tf_coeffs,
    trim_coefficients,
)
from ipmc.identify.data import IOData
from ipmc.identify.signals import multilevel, prbs
from ipmc.identify.subspace import SubspaceResult, n4sid

__all__ = ["ActuatorIdentification", "fit_circuit", "identify_actuator", "synthetic_experiment"]


@dataclass(frozen=True, slots=True, kw_only=True)
class ActuatorIdentification:
    """Result of :func:`identify_actuator`.

    Attributes
    ----------
    P, P1, P2 : control.TransferFunction
        Continuous, trimmed: V → m, V → N, N → m (chapter signs).
    P2_untrimmed : control.TransferFunction
        P2 straight from d2c (relative degree 1 in the chapter).
    relative_degree_before, relative_degree_after : int
        Relative degree of P2 before and after trimming.
    result_P, result_P2 : SubspaceResult
        The two subspace identifications (discrete models, fits, horizons, orders).
    result_P1 : SubspaceResult or None
        The identification of P1 from filtered data (``p1_method == "filter"``).
    p1_method : str
        How P1 = P2⁻¹P was computed: ``"divide"`` or ``"filter"``.
    provenance : dict
        Data sources and options.

    Examples
    --------
    >>> r = identify_actuator(synthetic_experiment("voltage", 6000, seed=0),
    ...                       synthetic_experiment("load", 6000, seed=1))
    >>> sorted(r.to_models())
    ['P', 'P1', 'P2', 'P2_untrimmed']
    >>> r.to_ion("Na_id").name, r.summary()["order_P2"]
    ('Na_id', 4.0)
    >>> from ipmc.actuator import get_ion, unregister_ion
    >>> _ = r.register("Na_id", overwrite=True); get_ion("Na_id").name
    'Na_id'
    >>> unregister_ion("Na_id")
    """

    P: control.TransferFunction
    P1: control.TransferFunction
    P2: control.TransferFunction
    P2_untrimmed: control.TransferFunction
    relative_degree_before: int
    relative_degree_after: int
    result_P: SubspaceResult
    result_P2: SubspaceResult
    result_P1: SubspaceResult | None = None
    p1_method: str = "divide"
    provenance: dict = field(default_factory=dict)

    def to_models(self) -> dict[str, control.TransferFunction]:
        """The continuous models by name (for :func:`~ipmc.identify.save_model`)."""
        return {"P": self.P, "P1": self.P1, "P2": self.P2, "P2_untrimmed": self.P2_untrimmed}

    def to_ion(
        self,
        name: str,
        *,
        label: str = "",
        circuit: object | None = None,
        provenance: dict[str, str] | None = None,
    ) -> object:
        """An :class:`ipmc.actuator.IonModel` with the identified P1 and P2.

        Parameters
        ----------
        name, label : str
            Identifier and human-readable name.
        circuit : FilmCircuit, optional
            A measured film circuit (:func:`fit_circuit`); default the Na⁺ estimate.
        provenance : dict of str to str, optional
            Extra provenance entries (source files, hashes, fits …), stored after P1 and P2's.
        """
        from ipmc.actuator import IonModel

        src = self.provenance.get("voltage_data", "?"), self.provenance.get("load_data", "?")
        m = IonModel.from_transfer_functions(
            name,
            self.P1,
            self.P2,
            circuit=circuit,
            provenance=f"identified (ipmc.identify) from {src[0]}, {src[1]}",
            label=label,
        )
        extra = dict(m.provenance)
        extra["circuit"] = (
            "measured: fit_circuit from the voltage record's current"
            if circuit is not None
            else "estimate: the Na+ film circuit (no current recorded)"
        )
        extra.update({str(k): str(v) for k, v in (provenance or {}).items()})
        return dataclasses.replace(m, provenance=tuple(extra.items()))

    def register(self, name: str, *, overwrite: bool = False, label: str = "") -> object:
        """Register :meth:`to_ion` under ``name`` (``ipmc.actuator.register_ion``)."""
        from ipmc.actuator import register_ion

        return register_ion(self.to_ion(name, label=label), overwrite=overwrite)

    def summary(self) -> dict[str, float]:
        """DC gains, relative degrees, fits and orders."""
        return {
            "P1_dc_n_per_v": float(np.real(self.P1.dcgain())),
            "P2_dc_m_per_n": float(np.real(self.P2.dcgain())),
            "P_dc_m_per_v": float(np.real(self.P.dcgain())),
            "relative_degree_P2_before": float(self.relative_degree_before),
            "relative_degree_P2_after": float(self.relative_degree_after),
            "fit_P_percent": float(np.atleast_1d(self.result_P.fit_percent)[0]),
            "fit_P2_percent": float(np.atleast_1d(self.result_P2.fit_percent)[0]),
            "order_P": float(self.result_P.order),
            "order_P2": float(self.result_P2.order),
            "p1_filtered": float(self.p1_method == "filter"),
        }


def _siso(name: str, d: IOData) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(d, IOData):
        raise ParameterError(f"{name} must be an IOData (see IOData.from_arrays / load_csv)")
    if d.u.shape[1] != 1 or d.y.shape[1] != 1:
        raise ParameterError(f"{name} must have one input and one output column")
    return d.u[:, 0], d.y[:, 0]


def _continuous(res: SubspaceResult) -> control.TransferFunction:
    c = d2c(res.model)
    num, den = tf_coeffs(c)
    return control.tf(num, den)


def _p1_by_filter(
    P2: control.TransferFunction,
    v: np.ndarray,
    y: np.ndarray,
    dt: float,
    order: int | None,
    horizon: int | str,
    filter_bandwidth: float,
) -> SubspaceResult:
    num2, den2 = tf_coeffs(P2)
    zeros = np.roots(num2)
    if np.any(zeros.real >= 0):
        raise IdentificationError(
            f"P2 has zeros {zeros[zeros.real >= 0]} in the right half-plane; P2⁻¹ is unstable, "
            "so P1 cannot be obtained by filtering (use p1_method='divide')"
        )
    r = den2.size - num2.size
    wf = filter_bandwidth
    Fden = np.real(np.poly(np.full(r, -wf)))
    # F·P2⁻¹ by the matched pole-zero map z = exp(s·dt): its zeros (P2's poles) land exactly
    # on the sampled modes of y, so the 40 Hz resonance cancels; DC gain matched.
    zd = np.exp(np.roots(den2) * dt)
    pd_ = np.exp(np.r_[np.roots(num2), np.full(r, -wf)] * dt)
    k = (den2[-1] / num2[-1]) * np.real(np.prod(1 - pd_)) / np.real(np.prod(1 - zd))
    yf = sps.sosfilt(sps.zpk2sos(zd, pd_, k), y)
    vf = _sim.dsim(*_sim.discrete_matrices(control.tf([wf**r], Fden), dt), v)[:, 0]
    return n4sid(vf, yf, dt, order=order, horizon=horizon, continuous=True, enforce_stability=True)


def identify_actuator(
    voltage_data: IOData,
    load_data: IOData,
    *,
    order_P: int | None = 7,
    order_P2: int | None = 4,
    horizon: int | str = "auto",
    order_P1: int | None = 3,
    trim_rtol: float = 1e-2,
    cancel_tol: float = 0.05,
    p1_method: str = "auto",
    filter_bandwidth: float = 20.0,
) -> ActuatorIdentification:
    """The chapter's procedure 1–3 (§8.3.1): P, P2 by subspace ID, P1 = P2⁻¹P.

    Parameters
    ----------
    voltage_data : IOData
        Input: voltage [V]; output: displacement [m]; no load.
    load_data : IOData
        Input: load [N] (positive resisting contraction); output: displacement [m]; 0 V.
    order_P, order_P2 : int or None
        Orders of P and P2 (the chapter's Eq. 8.1: 7 and 4; ``None``: automatic).
    horizon : int or "auto"
        Subspace horizon for both identifications.
    trim_rtol : float
        Relative size of leading numerator terms dropped at the bandwidth
        (:func:`~ipmc.identify.trim_coefficients`).
    order_P1 : int or None
        Order of P1 when it is identified from filtered data (Eq. 8.1: 3).
    cancel_tol : float
        Relative distance below which a pole of P2 cancels a pole of P (the two models come
        from different experiments, so their common poles differ by the identification error).
    p1_method : {"auto", "divide", "filter"}
        How to form P1 = P2⁻¹P (module docstring). ``"auto"`` computes both where possible
        (``"divide"`` needs every pole and zero of P2 to have a partner in P within
        ``cancel_tol``) and keeps the one whose P2·P1 has the smaller simulation MSE on the
        voltage experiment. The choice is in ``result.p1_method``, the MSEs in the provenance.
    filter_bandwidth : float
        ω_f of the low-pass used by the filter method [rad/s] (default 20 rad/s, 4× P1's
        poles of Eq. 8.1; higher values amplify the noise through P2⁻¹).

    Returns
    -------
    ActuatorIdentification

    Notes
    -----
    Unlike :func:`~ipmc.identify.n4sid`'s default, the subspace fits here use
    ``enforce_stability=True``: an IPMC film is a stable plant, so an unstable identified pole
    is an artefact of noise and is reflected into the unit circle.

    Examples
    --------
    >>> v, f = synthetic_experiment("voltage", 8000, seed=0), synthetic_experiment("load", 8000, seed=1)
    >>> r = identify_actuator(v, f)
    >>> r.relative_degree_before, r.relative_degree_after
    (1, 2)
    >>> round(float(r.P2.dcgain()), 1)  # chapter: -2.865 m/N
    -2.9
    """
    uv, yv = _siso("voltage_data", voltage_data)
    uf, yf = _siso("load_data", load_data)
    # IPMC films are stable plants (a documented choice, docs/identify.md): enforce stability.
    kw = {"continuous": True, "enforce_stability": True}
    res_P = n4sid(uv, yv, voltage_data.dt, order=order_P, horizon=horizon, **kw)
    res_P2 = n4sid(uf, yf, load_data.dt, order=order_P2, horizon=horizon, **kw)
    P_raw = _continuous(res_P)
    P2_raw = _continuous(res_P2)
    # Zeros beyond the Nyquist frequency are not determined by the samples (convert.py).
    P = trim_coefficients(P_raw, rtol=trim_rtol, max_zero=np.pi / voltage_data.dt)
    P2 = trim_coefficients(P2_raw, rtol=trim_rtol, max_zero=np.pi / load_data.dt)
    if p1_method not in ("auto", "divide", "filter"):
        raise ParameterError(f"p1_method must be 'auto', 'divide' or 'filter', got {p1_method!r}")
    res_P1 = None
    candidates: dict[str, control.TransferFunction] = {}
    errors: dict[str, str] = {}
    if p1_method in ("auto", "divide"):
        try:
            candidates["divide"] = divide(P, P2, tol=cancel_tol)
        except IdentificationError as exc:
            if p1_method == "divide":
                raise
            errors["divide"] = str(exc)
    if p1_method in ("auto", "filter"):
        fb = check_positive("filter_bandwidth", filter_bandwidth, "rad/s")
        try:
            res_P1 = _p1_by_filter(P2, uv, yv, voltage_data.dt, order_P1, horizon, fb)
            candidates["filter"] = _continuous(res_P1)
        except IdentificationError as exc:
            if p1_method == "filter" or not candidates:
                raise
            errors["filter"] = str(exc)
    # With both available, keep the one whose P2·P1 simulates the voltage experiment best.
    sim_mse = {
        k: float(
            np.mean(
                (yv - _sim.dsim(*_sim.discrete_matrices(P2 * c, voltage_data.dt), uv)[:, 0]) ** 2
            )
        )
        for k, c in candidates.items()
    }
    method = min(sim_mse, key=sim_mse.get)
    P1 = candidates[method]
    if method != "filter":
        res_P1 = None
    P1 = trim_coefficients(P1, rtol=trim_rtol)
    prov = {
        "method": "ipmc.identify.identify_actuator (chapter §8.3.1 procedure 1-3)",
        "voltage_data": voltage_data.source or "arrays",
        "load_data": load_data.source or "arrays",
        "horizon_P": res_P.horizon,
        "horizon_P2": res_P2.horizon,
        "order_P": res_P.order,
        "order_P2": res_P2.order,
        "weighting": res_P.weighting,
        "trim_rtol": trim_rtol,
        "cancel_tol": cancel_tol,
        "p1_method": method,
        "p1_candidates_mse_m2": sim_mse,
        "p1_rejected": errors,
        "filter_bandwidth_rad_per_s": filter_bandwidth if method == "filter" else None,
        "dt_s": voltage_data.dt,
    }
    return ActuatorIdentification(
        P=P,
        P1=P1,
        P2=P2,
        P2_untrimmed=P2_raw,
        relative_degree_before=relative_degree(P2_raw),
        relative_degree_after=relative_degree(P2),
        result_P=res_P,
        result_P2=res_P2,
        result_P1=res_P1,
        p1_method=method,
        provenance=prov,
    )


def large_deformation(force_scale: float = 3e-3, quadratic: float = 0.1) -> Callable:
    """A large-deformation static map at P2's input (an **assumption** for synthetic data).

    ``N(f) = f_s tanh(f/f_s) + q f²/f_s``: linear for small forces (slope 1, so the chapter's
    small-signal model holds), saturating and asymmetric for large ones. ``f_s`` [N]. The
    defaults (f_s = 3 mN, q = 0.1) soften the response by 14 % at +3 mN and 34 % at −3 mN
    (±3 mN is about the largest force at P2's input with ±2.5 V and a ±1.5 mN load).
    They are a plausible guess chosen before looking at any fit, not fitted to anything.

    Parameters
    ----------
    force_scale : float, default 3e-3
        Saturation force ``f_s`` [N], > 0.
    quadratic : float, default 0.1
        Asymmetry coefficient ``q`` [-] (finite; 0 gives a symmetric ``tanh`` saturation).

    Returns
    -------
    Callable
        ``N(f)``: force [N] (array_like) → force [N] (ndarray), for the ``nonlinearity``
        argument of :func:`synthetic_experiment`.

    Raises
    ------
    ParameterError
        ``force_scale`` is not positive or ``quadratic`` is not finite.

    Examples
    --------
    >>> n = large_deformation()
    >>> bool(abs(n(1e-6) - 1e-6) < 1e-9)
    True
    """
    fs = check_positive("force_scale", force_scale, "N")
    q = check_finite("quadratic", quadratic)

    def N(f: np.ndarray) -> np.ndarray:
        f = np.asarray(f, float)
        return fs * np.tanh(f / fs) + q * f**2 / fs

    return N


def synthetic_experiment(
    kind: str,
    n_samples: int = 20_000,
    *,
    dt: float = 1e-3,
    seed: int = 0,
    snr_db: float | None = 30.0,
    amplitude: float | None = None,
    hold: int | None = None,
    nonlinearity: Callable | None = None,
    ion: str = "Na",
    voltage: np.ndarray | None = None,
    load: np.ndarray | None = None,
) -> IOData:
    """Synthetic "measured" data from the chapter's model (Eq. 8.1), seeded. Not real data.

    Parameters
    ----------
    kind : {"voltage", "load", "both"}
        ``"voltage"``: PRBS voltage (±``amplitude`` V, default 2.5 V, hold 7 samples), no
        load (a short hold keeps the PRBS spectrum free of nulls near the 40 Hz resonance).
        ``"load"``: PRBS load (±1 mN, hold 20), 0 V. ``"both"``: multi-level voltage and
        load at once (Fig. 8.9's situation); inputs ``[voltage_v, load_n]``.
    n_samples : int
        Length of the record.
    dt : float
        Sample time [s].
    seed : int
        Seeds the excitation and the noise.
    snr_db : float or None
        Output signal-to-noise ratio [dB] of white Gaussian noise (None: noise-free).
    amplitude : float, optional
        Excitation amplitude: the voltage PRBS level [V] for ``"voltage"`` (default 2.5 V),
        the load PRBS level [N] for ``"load"`` (default 1e-3 N) and the load multi-level
        range ±``amplitude`` [N] for ``"both"`` (default 1.5e-3 N; the voltage stays
        ±2.5 V). Ignored for an input given explicitly.
    hold : int, optional
        Samples each excitation level is held (≥ 1). None: 7 (voltage PRBS), 20 (load PRBS),
        or 500 for the voltage and 700 for the load with ``"both"``; a value given applies to
        every generated input.
    nonlinearity : callable, optional
        Static map applied to P2's input force ``f2 = f1 − f_load`` (e.g.
        :func:`large_deformation`); None: the linear model.
    ion : str, default "Na"
        Counterion of the simulated actuator (anything :func:`ipmc.actuator.get_ion`
        accepts by name or file path).
    voltage, load : ndarray, optional
        Use these inputs instead of generated ones.

    Returns
    -------
    IOData
        ``source`` says it is synthetic.

    Examples
    --------
    >>> d = synthetic_experiment("load", 1000, seed=2)
    >>> d.input_names, d.output_names, d.source.startswith("synthetic")
    (('load_n',), ('displacement_m',), True)
    """
    from ipmc.actuator import LinearActuator

    if kind not in ("voltage", "load", "both"):
        raise ParameterError(f"kind must be 'voltage', 'load' or 'both', got {kind!r}")
    n = check_int("n_samples", n_samples, 10)
    dt = check_positive("dt", dt, "s")
    rng = np.random.default_rng(seed)
    sub = [int(s) for s in rng.integers(0, 2**31, 3)]
    t = np.arange(n) * dt
    if kind == "voltage":
        a = 2.5 if amplitude is None else amplitude
        v = prbs(n, hold or 7, a, seed=sub[0]) if voltage is None else voltage
        f = np.zeros(n) if load is None else load
    elif kind == "load":
        a = 1e-3 if amplitude is None else amplitude
        f = prbs(n, hold or 20, a, seed=sub[0]) if load is None else load
        v = np.zeros(n) if voltage is None else voltage
    else:
        v = multilevel(n, hold or 500, -2.5, 2.5, seed=sub[0]) if voltage is None else voltage
        a = 1.5e-3 if amplitude is None else amplitude
        f = multilevel(n, hold or 700, -a, a, seed=sub[1]) if load is None else load
    act = LinearActuator(ion=ion)
    if nonlinearity is None:
        y = act.simulate(t, v, f).displacement
    else:
        f1 = -act.simulate(t, v, 0.0).force  # P1 v (chapter sign)
        f2 = np.asarray(nonlinearity(f1 - f), float)
        num, den = tf_coeffs(act.unit.P2)
        A, B, C, D = _lti.realize(num, den)
        y = _lti.simulate(A, B, C, D, t, f2[:, None])[0][:, 0]
    if snr_db is not None:
        sd = np.sqrt(np.mean(y**2)) / 10 ** (check_finite("snr_db", snr_db, "dB") / 20)
        y = y + sd * np.random.default_rng(sub[2]).standard_normal(n)
    if kind == "voltage":
        u, names = v, "voltage_v"
    elif kind == "load":
        u, names = f, "load_n"
    else:
        u, names = np.column_stack([v, f]), ("voltage_v", "load_n")
    nl = "with a static large-deformation map at P2's input" if nonlinearity else "linear"
    src = f"synthetic: chapter Eq. (8.1) {ion} model, {nl}, SNR {snr_db} dB, seed {seed}"
    return IOData.from_arrays(
        u=u, y=y, dt=dt, input_names=names, output_names="displacement_m", source=src
    )


def fit_circuit(voltage: object, current: object, dt: float, *, films: int | None = None) -> object:
    """The film circuit (:class:`~ipmc.actuator.FilmCircuit`) from a voltage → current record.

    The unit's admittance ``Y(s)`` (V → A, order 2 with a direct term: the series resistor
    passes a step at once) is identified by :func:`~ipmc.identify.n4sid` (``feedthrough=True``),
    converted by :func:`~ipmc.identify.d2c`, divided by the number of films of the unit
    (all driven in parallel, chapter §8.2.1), and matched coefficient by coefficient to

    .. math:: Y(s) = \\frac{N_p(s)}{R_s N_p(s) + R_2 C_2 s + 1},\\;
              N_p = C_1 R_2 C_2 s^2 + (C_1 + C_2 + R_2 C_2/R_{leak}) s + 1/R_{leak}

    (:class:`~ipmc.actuator.FilmCircuit`): ``R_s = b₂/a₂`` from the leading coefficients, the
    rest in closed form.

    Parameters
    ----------
    voltage, current : array_like, shape (N,)
        Voltage [V] across the unit and the current [A] it draws.
    dt : float
        Sample time [s].
    films : int, optional
        Films per unit (default: the chapter's four).

    Raises
    ------
    IdentificationError
        The identified admittance does not correspond to positive R and C values.

    Examples
    --------
    >>> from ipmc.actuator import LinearActuator
    >>> from ipmc.identify import prbs
    >>> t = np.arange(20_000) * 1e-3
    >>> v = prbs(t.size, hold=30, amplitude=1.0, seed=0)
    >>> i = LinearActuator(ion="Na").simulate(t, v).current
    >>> round(fit_circuit(v, i, 1e-3).R_s, 6)  # Na+: 15 Ω
    15.0
    """
    from ipmc.actuator import FilmCircuit
    from ipmc.actuator.ions import FILMS_PER_UNIT

    nf = FILMS_PER_UNIT if films is None else check_int("films", films, 1)
    v = np.asarray(voltage, float)
    i = np.asarray(current, float) / nf
    res = n4sid(v, i, dt, order=2, horizon=20, feedthrough=True, continuous=True)
    num, den = tf_coeffs(d2c(res.model))
    num = np.concatenate([np.zeros(3 - num.size), num])[-3:]
    den = np.concatenate([np.zeros(3 - den.size), den])[-3:]
    a2, a1, a0 = num
    b2, b1, b0 = den
    try:
        R_s = b2 / a2
        k = 1.0 / (b0 - R_s * a0)
        R_leak = 1.0 / (k * a0)
        T = k * (b1 - R_s * a1)  # R2 C2
        C1 = k * a2 / T
        C2 = k * a1 - C1 - T / R_leak
        R2 = T / C2
        vals = {"R_s": R_s, "C1": C1, "R2": R2, "C2": C2, "R_leak": R_leak}
        return FilmCircuit(**{k: float(x) for k, x in vals.items()})
    except (ZeroDivisionError, FloatingPointError, ParameterError) as exc:
        raise IdentificationError(
            f"the identified admittance (num {num.tolist()}, den {den.tolist()}) is not a "
            f"physical film circuit (positive R and C): {exc}"
        ) from None
