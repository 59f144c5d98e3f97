"""Counterion models of the elementary unit (chapter §8.2.2.3, design.md §3).

An :class:`IonModel` holds the transfer-function coefficients of one elementary unit doped
with one counterion (or a mixture), the equivalent circuit of its films, and the provenance of
every number. The three built-in ions come from ``data/ions.toml``:

* ``"Na"`` — Eq. (8.1) verbatim.
* ``"Cs"``, ``"TEA"`` — the Na⁺ model stretched in time and blended with a decay-free branch
  (**estimates**, see the data file):

  .. math::

     P_{1,X}(s) = g_X\\left[(1-\\beta_X)\\,P_{1,Na}(a_X s)
                  + \\beta_X \\frac{P_{1,Na}(0)}{a_X \\tau_0 s + 1}\\right]

``P2`` (force → displacement, the unit's mechanics) is the same for every ion.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ipmc._validate import check_fractions, check_positive, check_range, names
from ipmc.errors import DataError, ParameterError

__all__ = [
    "FilmCircuit",
    "IonModel",
    "available_ions",
    "get_ion",
    "load_ion",
    "mix",
    "register_ion",
    "provenance_table",
    "unregister_ion",
]

Coeffs = tuple[float, ...]


def _load_data() -> dict:
    text = resources.files("ipmc.actuator").joinpath("data/ions.toml").read_text("utf-8")
    return tomllib.loads(text)


_DATA = _load_data()


def _value(entry: dict) -> object:
    return entry["value"]


@dataclass(frozen=True, slots=True, kw_only=True)
class FilmCircuit:
    """Equivalent circuit of one IPMC film: ``v → R_s → [C1 ∥ (R2 + C2) ∥ R_leak]``.

    Parameters
    ----------
    R_s, R2, R_leak : float
        Series, slow-branch and leakage resistances [Ω].
    C1, C2 : float
        Double-layer and slow-branch capacitances [F]. ``C1 = 0`` (allowed) drops the fast
        branch: Y(s) is then first order (the physics ions' sub-millisecond geometric
        capacitance residualized for the fixed-step robot integrators, docs/physics.md).

    Notes
    -----
    The admittance (V → A) is

    .. math:: Y(s) = \\frac{N_p(s)}{R_s N_p(s) + R_2 C_2 s + 1},\\quad
              N_p(s) = C_1 R_2 C_2 s^2 + (C_1 + C_2 + R_2 C_2/R_{leak}) s + 1/R_{leak},

    so a voltage step draws ``v/R_s`` at once and decays towards ``v/(R_s + R_leak)``
    (chapter §8.2.2.1).

    Examples
    --------
    >>> c = FilmCircuit(R_s=15.0, C1=1e-3, R2=100.0, C2=3e-3, R_leak=500.0)
    >>> round(c.dc_conductance * 515, 12)
    1.0
    """

    R_s: float
    C1: float
    R2: float
    C2: float
    R_leak: float

    def __post_init__(self) -> None:
        for name in ("R_s", "R2", "R_leak"):
            check_positive(f"FilmCircuit.{name}", getattr(self, name), "Ω")
        check_positive("FilmCircuit.C1", self.C1, "F", allow_zero=True)
        check_positive("FilmCircuit.C2", self.C2, "F")

    @property
    def admittance_coeffs(self) -> tuple[Coeffs, Coeffs]:
        """Numerator and denominator of Y(s) [A/V], descending powers of s."""
        np_ = (
            self.C1 * self.R2 * self.C2,
            self.C1 + self.C2 + self.R2 * self.C2 / self.R_leak,
            1.0 / self.R_leak,
        )
        den = (self.R_s * np_[0], self.R_s * np_[1] + self.R2 * self.C2, self.R_s * np_[2] + 1.0)
        if self.C1 == 0.0:  # no fast branch: first order
            return np_[1:], den[1:]
        return np_, den

    @property
    def dc_conductance(self) -> float:
        """Steady-state conductance 1/(R_s + R_leak) [S]."""
        return 1.0 / (self.R_s + self.R_leak)

    def scaled(self, resistance_scale: float) -> FilmCircuit:
        """The same circuit with every resistance multiplied by ``resistance_scale``."""
        k = check_positive("resistance_scale", resistance_scale)
        return FilmCircuit(
            R_s=self.R_s * k, C1=self.C1, R2=self.R2 * k, C2=self.C2, R_leak=self.R_leak * k
        )


_REF = _DATA["reference"]
_P1_NA: tuple[Coeffs, Coeffs] = (tuple(_value(_REF["P1_num"])), tuple(_value(_REF["P1_den"])))
_P2_REF: tuple[Coeffs, Coeffs] = (tuple(_value(_REF["P2_num"])), tuple(_value(_REF["P2_den"])))
TAU0_S: float = float(_value(_REF["tau0"]))
FILMS_PER_UNIT: int = int(_value(_REF["films_per_unit"]))
_CIRCUIT_NA = FilmCircuit(**{k: float(_value(v)) for k, v in _DATA["circuit"].items()})


def _stretch(num: Coeffs, den: Coeffs, a: float) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of N(a s)/D(a s), denominator made monic."""
    n = np.asarray(num, float) * a ** np.arange(len(num) - 1, -1, -1)
    d = np.asarray(den, float) * a ** np.arange(len(den) - 1, -1, -1)
    return n / d[0], d / d[0]


def _p1_from_parameters(
    time_scale: float, gain: float, beta: float, tau0: float
) -> tuple[Coeffs, Coeffs]:
    """P1_X of design.md §3 from the Na⁺ model; exact Eq. (8.1) for a = g = 1, β = 0."""
    num0, den0 = _P1_NA
    if time_scale == 1.0 and gain == 1.0 and beta == 0.0:
        return num0, den0
    k0 = num0[-1] / den0[-1]  # P1_Na(0) [N/V]
    n_fast, d_fast = _stretch(num0, den0, time_scale)
    pole = 1.0 / (time_scale * tau0)
    if beta == 0.0:
        num, den = gain * n_fast, d_fast
    elif beta == 1.0:
        num, den = np.array([gain * k0 * pole]), np.array([1.0, pole])
    else:
        lag_d = np.array([1.0, pole])
        num = gain * np.polyadd((1 - beta) * np.polymul(n_fast, lag_d), beta * k0 * pole * d_fast)
        den = np.polymul(d_fast, lag_d)
    return tuple(float(c) for c in num), tuple(float(c) for c in den)


@dataclass(frozen=True, slots=True, kw_only=True)
class IonModel:
    """Model of one elementary unit doped with a counterion (or a mixture).

    Build one with :meth:`from_parameters` (the design.md §3 form) or
    :meth:`from_transfer_functions` (e.g. an identified model); the built-ins come from
    :func:`get_ion`.

    Parameters
    ----------
    name : str
        Identifier used everywhere an ion is named (API, CLI, CSV columns).
    p1_num, p1_den : tuple of float
        P1(s), voltage [V] → generated force [N], descending powers of s (chapter sign: negative).
    p2_num, p2_den : tuple of float
        P2(s), force [N] → displacement [m] (chapter sign: negative).
    circuit : FilmCircuit
        Equivalent circuit of one film.
    time_scale, gain, decay_free_fraction : float or None
        The design.md §3 parameters a, g, β when the model was built from them (None for a
        model given as transfer functions).
    tau0 : float
        Time constant of the decay-free branch [s].
    composition : tuple of (str, float)
        Mole fractions of the counterions this model stands for.
    provenance : tuple of (str, str)
        Where each parameter comes from ("chapter: …", "literature: …", "estimate: …").
    label : str
        Human-readable name (e.g. "Na+").
    """

    name: str
    p1_num: Coeffs
    p1_den: Coeffs
    p2_num: Coeffs = _P2_REF[0]
    p2_den: Coeffs = _P2_REF[1]
    circuit: FilmCircuit = _CIRCUIT_NA
    time_scale: float | None = None
    gain: float | None = None
    decay_free_fraction: float | None = None
    tau0: float = TAU0_S
    composition: tuple[tuple[str, float], ...] = ()
    provenance: tuple[tuple[str, str], ...] = ()
    label: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ParameterError(f"IonModel.name must be a non-empty string, got {self.name!r}")
        for attr in ("p1_num", "p1_den", "p2_num", "p2_den"):
            coeffs = tuple(float(c) for c in getattr(self, attr))
            if not coeffs or not all(math.isfinite(c) for c in coeffs):
                raise ParameterError(f"IonModel.{attr} must be finite coefficients, got {coeffs}")
            object.__setattr__(self, attr, coeffs)
        for den in ("p1_den", "p2_den"):
            if getattr(self, den)[0] == 0.0:
                raise ParameterError(f"IonModel.{den} must have a non-zero leading coefficient")
        if len(self.p1_num) > len(self.p1_den) or len(self.p2_num) > len(self.p2_den):
            raise ParameterError(f"ion {self.name!r}: P1 and P2 must be proper transfer functions")
        check_positive("IonModel.tau0", self.tau0, "s")
        if not self.composition:
            object.__setattr__(self, "composition", ((self.name, 1.0),))
        if not self.label:
            object.__setattr__(self, "label", self.name)

    @classmethod
    def from_parameters(
        cls,
        name: str,
        *,
        time_scale: float,
        gain: float,
        decay_free_fraction: float,
        resistance_scale: float = 1.0,
        tau0: float = TAU0_S,
        label: str = "",
        provenance: dict[str, str] | None = None,
    ) -> IonModel:
        """Build an ion from the design.md §3 parameters (a, g, β) and a circuit scale.

        Parameters
        ----------
        name : str
            Identifier of the ion.
        time_scale : float
            a > 0: the Na⁺ response is slowed by this factor (rise time ∝ a).
        gain : float
            g > 0: force gain relative to Na⁺.
        decay_free_fraction : float
            β in [0, 1]: weight of the monotonic (non-decaying) branch.
        resistance_scale : float
            Factor on every resistance of the Na⁺ film circuit (capacitances unchanged).
        tau0 : float
            Time constant of the monotonic branch at a = 1 [s].

        Examples
        --------
        >>> slow = IonModel.from_parameters("slowNa", time_scale=3.0, gain=1.0,
        ...                                 decay_free_fraction=0.0)
        >>> len(slow.p1_den)
        4
        """
        a = check_positive("time_scale", time_scale)
        g = check_positive("gain", gain)
        beta = check_range("decay_free_fraction", decay_free_fraction, 0.0, 1.0)
        tau = check_positive("tau0", tau0, "s")
        num, den = _p1_from_parameters(a, g, beta, tau)
        return cls(
            name=name,
            p1_num=num,
            p1_den=den,
            circuit=_CIRCUIT_NA.scaled(resistance_scale),
            time_scale=a,
            gain=g,
            decay_free_fraction=beta,
            tau0=tau,
            label=label,
            provenance=tuple((provenance or {}).items()),
        )

    @classmethod
    def from_transfer_functions(
        cls,
        name: str,
        P1: object,
        P2: object | None = None,
        *,
        circuit: FilmCircuit | None = None,
        provenance: str = "user model",
        label: str = "",
    ) -> IonModel:
        """Build an ion from continuous SISO transfer functions (e.g. an identified model).

        Parameters
        ----------
        P1 : control.TransferFunction
            Voltage [V] → generated force [N], chapter sign convention (negative DC gain).
        P2 : control.TransferFunction, optional
            Force [N] → displacement [m]; default: Eq. (8.1)'s P2.
        circuit : FilmCircuit, optional
            Film circuit; default: the Na⁺ estimate.
        provenance : str
            Where the model comes from (stored for P1 and P2).
        """
        p1n, p1d = _siso_coeffs("P1", P1)
        p2n, p2d = _P2_REF if P2 is None else _siso_coeffs("P2", P2)
        return cls(
            name=name,
            p1_num=p1n,
            p1_den=p1d,
            p2_num=p2n,
            p2_den=p2d,
            circuit=circuit or _CIRCUIT_NA,
            label=label,
            provenance=(("P1", provenance), ("P2", provenance if P2 is not None else "chapter")),
        )

    @classmethod
    def from_physics(cls, params: object, *, name: str = "", label: str = "") -> IonModel:
        """Build an ion from film physics (Chen–Tan PNP model, docs/physics.md).

        P1 is the unit force of :func:`ipmc.actuator.physics.unit_p1` reduced to the lowest
        order within 1 % over 0.01–100 Hz; the film circuit is fitted to the exact film
        admittance; P2 stays Eq. (8.1)'s (the unit's mechanics).

        Parameters
        ----------
        params : ipmc.actuator.physics.FilmPhysics
            Film and counterion parameters (e.g. ``FilmPhysics.for_ion("Cs")``).
        name : str
            Identifier (default ``"<ion>_physics"``).
        label : str
            Display label (default ``"<label> (physics)"``).

        Examples
        --------
        >>> from ipmc.actuator.physics import FilmPhysics
        >>> m = IonModel.from_physics(FilmPhysics.for_ion("Na"))
        >>> m.name, m.p1_num[-1] / m.p1_den[-1] < 0
        ('Na_physics', True)
        """
        from ipmc.actuator.physics.params import FilmPhysics
        from ipmc.actuator.physics.route import ion_model_data

        if not isinstance(params, FilmPhysics):
            raise ParameterError(f"from_physics needs a FilmPhysics, got {type(params).__name__}")
        d = ion_model_data(params)
        return cls(
            name=name or f"{params.name}_physics",
            p1_num=d["p1_num"],
            p1_den=d["p1_den"],
            circuit=FilmCircuit(**d["circuit"]),
            label=label or f"{params.label} (physics)",
            provenance=(("P1", d["provenance"]), ("P2", "chapter"), ("circuit", d["provenance"])),
        )

    @property
    def parametric(self) -> bool:
        """True when the model is defined by (a, g, β) and can be mixed by the design rule."""
        return self.time_scale is not None

    def to_file(self, path: object) -> object:
        """Write this model to an ion-model file (``.toml``, or ``.json``), read by :func:`load_ion`.

        The schema is that of the ``actuator/data/ions.toml`` entries (module docstring of
        :func:`load_ion`); floats are written with full precision, so
        ``load_ion(m.to_file(p)) == m``.

        Parameters
        ----------
        path : str or Path
            Output file; ``.json`` writes JSON, anything else TOML. Parent folders are created.

        Returns
        -------
        pathlib.Path

        Examples
        --------
        >>> import tempfile, os
        >>> m = IonModel.from_parameters("slow", time_scale=3.0, gain=1.0, decay_free_fraction=0.2)
        >>> p = m.to_file(os.path.join(tempfile.mkdtemp(), "slow.toml"))
        >>> load_ion(p) == m
        True
        """
        import json
        from pathlib import Path

        p = Path(str(path))
        p.parent.mkdir(parents=True, exist_ok=True)
        doc = _ion_document(self)
        if p.suffix.lower() == ".json":
            p.write_text(json.dumps(doc, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
        else:
            p.write_text(_toml_text(doc), encoding="utf-8")
        return p


def _siso_coeffs(name: str, sys: object) -> tuple[Coeffs, Coeffs]:
    try:
        import control

        tf = control.tf(sys)
        if tf.ninputs != 1 or tf.noutputs != 1 or not tf.isctime(strict=True):
            raise ValueError
        num = np.trim_zeros(np.atleast_1d(np.squeeze(tf.num[0][0])), "f")
        den = np.trim_zeros(np.atleast_1d(np.squeeze(tf.den[0][0])), "f")
    except Exception:  # noqa: BLE001 - any failure means "not a continuous SISO system"
        raise ParameterError(
            f"{name} must be a continuous-time SISO control.TransferFunction, got {sys!r}"
        ) from None
    return tuple(float(c) for c in num / den[0]), tuple(float(c) for c in den / den[0])


def _builtin(name: str, spec: dict) -> IonModel:
    keys = ("time_scale", "gain", "decay_free_fraction", "resistance_scale")
    prov = {k: spec[k]["provenance"] for k in keys}
    return IonModel.from_parameters(
        name,
        label=spec.get("label", name),
        provenance=prov,
        **{k: float(_value(spec[k])) for k in keys},
    )


_BUILTIN: dict[str, IonModel] = {n: _builtin(n, s) for n, s in _DATA["ion"].items()}
_USER: dict[str, IonModel] = {}


def available_ions() -> list[str]:
    """Names of the ions that :func:`get_ion` knows: built-ins first, then registered ones."""
    return [*_BUILTIN, *_USER]


def get_ion(ion: str | IonModel | dict[str, float]) -> IonModel:
    """Resolve an ion name, an ion-model file, an :class:`IonModel` or a composition dict.

    A string that is not a built-in or registered name and ends in ``.toml`` / ``.json`` (or
    names an existing file) is read with :func:`load_ion` (cached per file and modification
    time), so every API and command that takes an ion also takes a measured film's file.
    Composition dicts may use such paths as keys (:func:`mix`).

    Parameters
    ----------
    ion : str, os.PathLike, IonModel or dict of str to float
        A built-in name (``"Na"``, ``"Cs"``, ``"TEA"``), a name registered with
        :func:`register_ion`, a path to an ion-model file (``*.toml`` / ``*.json``), an
        :class:`IonModel` (returned unchanged) or a composition ``{ion: mole fraction}``
        passed to :func:`mix` (fractions in [0, 1], summing to 1).

    Returns
    -------
    IonModel
        The resolved counterion model.

    Raises
    ------
    ParameterError
        An unknown name.
    DataError
        A path that does not exist or a file that fails :func:`load_ion`'s checks.

    Examples
    --------
    >>> get_ion("Na").label
    'Na+'
    >>> get_ion({"Na": 0.5, "TEA": 0.5}).name
    'Na0.5+TEA0.5'
    """
    if isinstance(ion, IonModel):
        return ion
    if isinstance(ion, dict):
        return mix(ion)
    if isinstance(ion, os.PathLike):
        ion = os.fspath(ion)
    if isinstance(ion, str):
        if ion in _USER:
            return _USER[ion]
        if ion in _BUILTIN:
            return _BUILTIN[ion]
        if _is_ion_path(ion):
            return _ion_from_path(ion)
        raise ParameterError(
            f"unknown ion {ion!r}; known ions: {names(available_ions())} "
            "(or a path to an ion-model file, *.toml or *.json)"
        )
    raise ParameterError(
        f"ion must be a name, a path to an ion-model file, an IonModel or a composition dict, "
        f"got {ion!r}"
    )


def register_ion(model: IonModel, *, overwrite: bool = False) -> IonModel:
    """Make ``model`` available by its name wherever an ion name is accepted.

    Built-in names cannot be replaced (register under a new name instead).

    Parameters
    ----------
    model : IonModel
        The model to register under ``model.name``.
    overwrite : bool, default False
        Replace a model already registered under the same name; without it a second
        registration raises :class:`~ipmc.errors.ParameterError`.

    Returns
    -------
    IonModel
        ``model`` itself.

    Raises
    ------
    ParameterError
        ``model`` is not an :class:`IonModel`, its name is a built-in ion, or the name is
        registered already and ``overwrite`` is false.

    Examples
    --------
    >>> m = IonModel.from_parameters("K", time_scale=1.5, gain=1.0, decay_free_fraction=0.0)
    >>> _ = register_ion(m, overwrite=True)
    >>> get_ion("K") is m
    True
    >>> unregister_ion("K")
    """
    if not isinstance(model, IonModel):
        raise ParameterError(f"register_ion needs an IonModel, got {type(model).__name__}")
    if model.name in _BUILTIN:
        raise ParameterError(f"{model.name!r} is a built-in ion; register under another name")
    if model.name in _USER and not overwrite:
        raise ParameterError(f"ion {model.name!r} is registered already; pass overwrite=True")
    _USER[model.name] = model
    return model


def unregister_ion(name: str) -> None:
    """Remove a user-registered ion.

    Parameters
    ----------
    name : str
        Name under which the ion was registered with :func:`register_ion`.

    Raises
    ------
    ParameterError
        ``name`` is not a registered user ion (built-in ions cannot be removed).

    Examples
    --------
    >>> _ = register_ion(IonModel.from_parameters("Rb", time_scale=1.2, gain=1.0,
    ...                                           decay_free_fraction=0.0))
    >>> unregister_ion("Rb")
    >>> "Rb" in available_ions()
    False
    """
    if name not in _USER:
        raise ParameterError(f"{name!r} is not a registered user ion")
    del _USER[name]


def mix(fractions: dict[str, float]) -> IonModel:
    """Model of a film doped with several counterions (mole fractions summing to 1).

    Mixing rule (design.md §3, **estimate**): the time stretch mixes log-linearly
    (``log a = Σ x_i log a_i``), gain and β linearly, and the film conductances additively
    (``1/R = Σ x_i / R_i`` for each resistor). Models given as transfer functions mix as the
    fraction-weighted parallel sum of their P1. A single ion at fraction 1 returns that ion's
    model itself.

    Parameters
    ----------
    fractions : dict of str to float
        Ion name → mole fraction, each in [0, 1], summing to 1 within 1e-9.

    Examples
    --------
    >>> mix({"Na": 1.0}) is get_ion("Na")
    True
    >>> m = mix({"Na": 0.25, "TEA": 0.75})
    >>> round(m.decay_free_fraction, 6)
    0.75
    """
    if not isinstance(fractions, dict):
        raise ParameterError(
            f"fractions must be a dict of ion name to mole fraction, got {fractions!r}"
        )
    check_fractions("fractions", fractions)
    parts = [(get_ion(n), float(x)) for n, x in fractions.items() if float(x) > 0.0]
    if len(parts) == 1:
        return parts[0][0]
    name = "+".join(f"{m.name}{x:.3g}" for m, x in parts)
    composition = tuple((m.name, x) for m, x in parts)
    circuit = _mix_circuit(parts)
    if all(m.parametric for m, _ in parts):
        a = math.exp(math.fsum(x * math.log(m.time_scale) for m, x in parts))  # type: ignore[arg-type]
        g = math.fsum(x * m.gain for m, x in parts)  # type: ignore[operator]
        beta = math.fsum(x * m.decay_free_fraction for m, x in parts)  # type: ignore[operator]
        beta = min(max(beta, 0.0), 1.0)
        tau = math.fsum(x * m.tau0 for m, x in parts)
        num, den = _p1_from_parameters(a, g, beta, tau)
        return IonModel(
            name=name,
            p1_num=num,
            p1_den=den,
            circuit=circuit,
            time_scale=a,
            gain=g,
            decay_free_fraction=beta,
            tau0=tau,
            composition=composition,
            provenance=(("mixture", "estimate: design.md §3 mixing rule"),),
        )
    num, den = np.zeros(1), np.ones(1)
    for m, x in parts:  # weighted parallel sum of the P1s
        num = np.polyadd(np.polymul(num, m.p1_den), x * np.polymul(np.asarray(m.p1_num), den))
        den = np.polymul(den, m.p1_den)
    p2 = parts[0][0]
    if any((m.p2_num, m.p2_den) != (p2.p2_num, p2.p2_den) for m, _ in parts):
        raise ParameterError("cannot mix ion models with different P2 (unit mechanics)")
    return IonModel(
        name=name,
        p1_num=tuple(num),
        p1_den=tuple(den),
        p2_num=p2.p2_num,
        p2_den=p2.p2_den,
        circuit=circuit,
        composition=composition,
        provenance=(("mixture", "estimate: fraction-weighted sum of P1"),),
    )


# -- ion-model files ------------------------------------------------------------------------
ION_FILE_FORMAT = "ipmc-ion"
ION_FILE_VERSION = 1
_COEFF_UNITS = {"P1_num": "N/V", "P1_den": "1", "P2_num": "m/N", "P2_den": "1"}
_PARAM_KEYS = ("time_scale", "gain", "decay_free_fraction")
_CIRCUIT_UNITS = {"R_s": "ohm", "C1": "F", "R2": "ohm", "C2": "F", "R_leak": "ohm"}
_ENTRY_KEYS = {
    "label",
    *_COEFF_UNITS,
    "tau0",
    *_PARAM_KEYS,
    "circuit",
    "composition",
    "provenance",
}
_ION_CACHE: dict[tuple[str, int, int], IonModel] = {}


def _toml_str(s: str) -> str:
    import json

    return json.dumps(str(s), ensure_ascii=False)


def _toml_float(x: float) -> str:
    r = repr(float(x))
    return r if any(c in r for c in ".en") else r + ".0"


def _ion_document(model: IonModel) -> dict:
    """The nested table written by :meth:`IonModel.to_file` (TOML or JSON)."""
    prov = dict(model.provenance)
    coeff_prov = {
        "P1_num": prov.get("P1", ""),
        "P1_den": prov.get("P1", ""),
        "P2_num": prov.get("P2", ""),
        "P2_den": prov.get("P2", ""),
    }
    entry: dict = {"label": model.label}
    for key, unit in _COEFF_UNITS.items():
        attr = key.lower()
        entry[key] = {
            "value": [float(c) for c in getattr(model, attr)],
            "unit": unit,
            "provenance": coeff_prov[key],
        }
    entry["tau0"] = {"value": float(model.tau0), "unit": "s", "provenance": prov.get("tau0", "")}
    for key in _PARAM_KEYS:
        val = getattr(model, key)
        if val is not None:
            entry[key] = {"value": float(val), "unit": "1", "provenance": prov.get(key, "")}
    entry["circuit"] = {
        k: {
            "value": float(getattr(model.circuit, k)),
            "unit": u,
            "provenance": prov.get("circuit", ""),
        }
        for k, u in _CIRCUIT_UNITS.items()
    }
    entry["composition"] = {k: float(x) for k, x in model.composition}
    entry["provenance"] = {str(k): str(v) for k, v in model.provenance}
    return {
        "format": ION_FILE_FORMAT,
        "format_version": ION_FILE_VERSION,
        "ion": {model.name: entry},
    }


def _toml_text(doc: dict) -> str:
    ((name, entry),) = doc["ion"].items()
    head = f"ion.{_toml_str(name)}"
    lines = [
        "# ipmc ion model: one elementary unit (schema of ipmc/actuator/data/ions.toml entries).",
        "# Units are SI. Read with ipmc.actuator.load_ion(path) or pass the path as --ion / ion=.",
        f"format = {_toml_str(doc['format'])}",
        f"format_version = {doc['format_version']}",
        "",
        f"[{head}]",
        f"label = {_toml_str(entry['label'])}",
    ]

    def val(v: object) -> str:
        if isinstance(v, list):
            return "[" + ", ".join(_toml_float(x) for x in v) + "]"
        return _toml_float(v)  # type: ignore[arg-type]

    def item(k: str, e: dict) -> str:
        return (
            f"{k} = {{ value = {val(e['value'])}, unit = {_toml_str(e['unit'])}, "
            f"provenance = {_toml_str(e['provenance'])} }}"
        )

    for k in (*_COEFF_UNITS, "tau0", *_PARAM_KEYS):
        if k in entry:
            lines.append(item(k, entry[k]))
    lines += ["", f"[{head}.circuit]"]
    lines += [item(k, e) for k, e in entry["circuit"].items()]
    lines += ["", f"[{head}.composition]"]
    lines += [f"{_toml_str(k)} = {_toml_float(x)}" for k, x in entry["composition"].items()]
    lines += ["", f"[{head}.provenance]"]
    lines += [f"{_toml_str(k)} = {_toml_str(v)}" for k, v in entry["provenance"].items()]
    return "\n".join(lines) + "\n"


def _is_ion_path(value: str) -> bool:
    from pathlib import Path

    return value.lower().endswith((".toml", ".json")) or Path(value).is_file()


def _bad(fname: str, key: str, problem: str) -> DataError:
    return DataError(f"ion file {fname}: {key}: {problem}")


def _number(fname: str, key: str, x: object) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise _bad(fname, key, f"must be a number, got {x!r}")
    if not math.isfinite(float(x)):
        raise _bad(fname, key, f"must be finite, got {x!r}")
    return float(x)


def _value_entry(fname: str, key: str, e: object, *, vector: bool) -> object:
    if not isinstance(e, dict):
        raise _bad(fname, key, "must be a table { value = …, unit = …, provenance = … }")
    extra = sorted(set(e) - {"value", "unit", "provenance"})
    if extra:
        raise _bad(fname, key, f"unknown key(s) {extra}; allowed: value, unit, provenance")
    if "value" not in e:
        raise _bad(fname, key, "has no value")
    v = e["value"]
    if vector:
        if not isinstance(v, list) or not v:
            raise _bad(fname, key, f"value must be a non-empty list of coefficients, got {v!r}")
        return tuple(_number(fname, f"{key}.value[{i}]", x) for i, x in enumerate(v))
    return _number(fname, f"{key}.value", v)


def _check_tf(fname: str, key: str, num: Coeffs, den: Coeffs) -> None:
    if den[0] == 0.0:
        raise _bad(fname, f"{key}_den", "the leading coefficient is zero")
    if len(np.trim_zeros(np.asarray(num), "f")) > len(den):
        raise _bad(
            fname, f"{key}_num", f"{key} is improper (numerator degree > denominator degree)"
        )
    poles = np.roots(den)
    if poles.size and np.max(poles.real) >= 0.0:
        worst = complex(poles[np.argmax(poles.real)])
        raise _bad(fname, f"{key}_den", f"{key} is unstable (pole at {worst:.4g} rad/s, Re ≥ 0)")


def _ion_from_document(doc: object, fname: str) -> IonModel:
    if not isinstance(doc, dict):
        raise _bad(fname, "(top level)", "must be a table")
    extra = sorted(set(doc) - {"format", "format_version", "ion"})
    if extra:
        raise _bad(
            fname, "(top level)", f"unknown key(s) {extra}; allowed: format, format_version, ion"
        )
    if doc.get("format", ION_FILE_FORMAT) != ION_FILE_FORMAT:
        raise _bad(fname, "format", f"is {doc.get('format')!r}, expected {ION_FILE_FORMAT!r}")
    ver = doc.get("format_version", ION_FILE_VERSION)
    if isinstance(ver, bool) or not isinstance(ver, int) or not 1 <= ver <= ION_FILE_VERSION:
        raise _bad(fname, "format_version", f"is {ver!r}; this ipmc reads 1 … {ION_FILE_VERSION}")
    ions = doc.get("ion")
    if not isinstance(ions, dict) or len(ions) != 1:
        raise _bad(fname, "ion", "missing section: the file must hold exactly one [ion.NAME] table")
    ((name, entry),) = ions.items()
    key0 = f"ion.{name}"
    if not isinstance(entry, dict):
        raise _bad(fname, key0, "must be a table")
    extra = sorted(set(entry) - _ENTRY_KEYS)
    if extra:
        raise _bad(fname, key0, f"unknown key(s) {extra}; allowed: {sorted(_ENTRY_KEYS)}")
    for req in (*_COEFF_UNITS, "circuit"):
        if req not in entry:
            raise _bad(fname, f"{key0}.{req}", "missing section")
    co = {k: _value_entry(fname, f"{key0}.{k}", entry[k], vector=True) for k in _COEFF_UNITS}
    for P in ("P1", "P2"):
        _check_tf(fname, f"{key0}.{P}", co[f"{P}_num"], co[f"{P}_den"])
    circ = entry["circuit"]
    if not isinstance(circ, dict):
        raise _bad(fname, f"{key0}.circuit", "must be a table")
    extra = sorted(set(circ) - set(_CIRCUIT_UNITS))
    if extra:
        raise _bad(
            fname, f"{key0}.circuit", f"unknown key(s) {extra}; allowed: {list(_CIRCUIT_UNITS)}"
        )
    cvals = {}
    for k in _CIRCUIT_UNITS:
        if k not in circ:
            raise _bad(fname, f"{key0}.circuit.{k}", "missing")
        cvals[k] = _value_entry(fname, f"{key0}.circuit.{k}", circ[k], vector=False)
        if cvals[k] < 0 or (cvals[k] == 0 and k != "C1"):  # C1 = 0: no fast branch
            bound = "≥ 0" if k == "C1" else "> 0"
            raise _bad(
                fname,
                f"{key0}.circuit.{k}",
                f"must be {bound} [{_CIRCUIT_UNITS[k]}], got {cvals[k]!r}",
            )
    params = {
        k: _value_entry(fname, f"{key0}.{k}", entry[k], vector=False)
        for k in _PARAM_KEYS
        if k in entry
    }
    if params and len(params) != len(_PARAM_KEYS):
        raise _bad(fname, key0, f"give all of {list(_PARAM_KEYS)} or none")
    tau0 = (
        _value_entry(fname, f"{key0}.tau0", entry["tau0"], vector=False)
        if "tau0" in entry
        else TAU0_S
    )
    comp = entry.get("composition", {})
    if not isinstance(comp, dict):
        raise _bad(fname, f"{key0}.composition", "must be a table of ion name = mole fraction")
    composition = tuple(
        (str(k), _number(fname, f"{key0}.composition.{k}", x)) for k, x in comp.items()
    )
    prov = entry.get("provenance", {})
    if not isinstance(prov, dict) or not all(isinstance(v, str) for v in prov.values()):
        raise _bad(fname, f"{key0}.provenance", "must be a table of key = string")
    label = entry.get("label", "")
    if not isinstance(label, str):
        raise _bad(fname, f"{key0}.label", f"must be a string, got {label!r}")
    try:
        return IonModel(
            name=str(name),
            p1_num=co["P1_num"],
            p1_den=co["P1_den"],
            p2_num=co["P2_num"],
            p2_den=co["P2_den"],
            circuit=FilmCircuit(**cvals),
            time_scale=params.get("time_scale"),
            gain=params.get("gain"),
            decay_free_fraction=params.get("decay_free_fraction"),
            tau0=tau0,
            composition=composition,
            provenance=tuple(prov.items()),
            label=label,
        )
    except ParameterError as exc:
        raise _bad(fname, key0, str(exc)) from None


def load_ion(path: object) -> IonModel:
    """Read an ion-model file (TOML or JSON) written by :meth:`IonModel.to_file`.

    The file holds one ``[ion.NAME]`` table in the schema of ``actuator/data/ions.toml``
    entries: ``P1_num``, ``P1_den``, ``P2_num``, ``P2_den`` (each ``{value, unit,
    provenance}``), optional ``tau0``, ``time_scale``/``gain``/``decay_free_fraction``, a
    ``circuit`` table (``R_s``, ``C1``, ``R2``, ``C2``, ``R_leak``), ``composition`` and a
    ``provenance`` table of strings (for a measured film: source files with SHA-256, sample
    time, orders, held-out fits, date, ipmc version).

    Parameters
    ----------
    path : str or Path
        ``.toml`` or ``.json`` file.

    Raises
    ------
    DataError
        Missing or unreadable file, unknown keys, NaN/inf coefficients, an unstable or improper
        P1/P2, a missing section; the message names the file, the key and the problem.

    Examples
    --------
    >>> import tempfile, os
    >>> p = get_ion("Cs").to_file(os.path.join(tempfile.mkdtemp(), "cs.toml"))
    >>> load_ion(p) == get_ion("Cs")
    True
    """
    import json
    from pathlib import Path

    p = Path(str(path))
    if not p.is_file():
        raise DataError(f"ion file {str(p)!r} does not exist")
    try:
        text = p.read_text(encoding="utf-8")
        if p.suffix.lower() == ".json":
            doc = json.loads(text)
        else:
            doc = tomllib.loads(text)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise DataError(f"ion file {p.name} cannot be parsed: {exc}") from None
    return _ion_from_document(doc, p.name)


def _ion_from_path(value: str) -> IonModel:
    from pathlib import Path

    p = Path(value)
    try:
        st = p.stat()
    except OSError:
        raise DataError(
            f"ion {value!r} looks like a file path but the file does not exist "
            f"(or use a known ion name: {names(available_ions())})"
        ) from None
    key = (str(p.resolve()), st.st_mtime_ns, st.st_size)
    if key not in _ION_CACHE:
        _ION_CACHE[key] = load_ion(p)
    return _ION_CACHE[key]


def _mix_circuit(parts: list[tuple[IonModel, float]]) -> FilmCircuit:
    def conductance_mix(attr: str) -> float:
        return 1.0 / math.fsum(x / getattr(m.circuit, attr) for m, x in parts)

    def mean(attr: str) -> float:
        return math.fsum(x * getattr(m.circuit, attr) for m, x in parts)

    return FilmCircuit(
        R_s=conductance_mix("R_s"),
        C1=mean("C1"),
        R2=conductance_mix("R2"),
        C2=mean("C2"),
        R_leak=conductance_mix("R_leak"),
    )


def provenance_table() -> list[dict[str, str]]:
    """Every parameter of the data file with its value, unit and provenance (for docs/report)."""
    rows = []
    for key, entry in _DATA["reference"].items():
        rows.append(_row("reference", key, entry))
    for key, entry in _DATA["circuit"].items():
        rows.append(_row("circuit (Na+ film)", key, entry))
    for ion, spec in _DATA["ion"].items():
        for key, entry in spec.items():
            if isinstance(entry, dict):
                rows.append(_row(ion, key, entry))
    return rows


def _row(group: str, key: str, entry: dict) -> dict[str, str]:
    return {
        "group": group,
        "parameter": key,
        "value": str(entry["value"]),
        "unit": entry.get("unit", ""),
        "provenance": entry["provenance"],
    }
