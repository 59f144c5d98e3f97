"""Which models stand for the named counterions: the estimated entries or the physics route.

An :class:`IonSource` is an explicit, frozen value passed to whatever builds per-ion models
(the doping figures of ``ipmc reproduce --ion-model``). It maps a counterion name (``"Na"``,
``"Cs"``, ``"TEA"``) to an *identifier* accepted everywhere an ion is (:func:`get_ion`): the
name itself on the ``estimated`` route (``actuator/data/ions.toml``), or the path of an
ion-model file holding ``IonModel.from_physics(FilmPhysics.for_ion(name))`` on the
``physics`` route. File paths are plain strings, so they travel through sweep grids, worker
processes and stores, and compositions keyed by them mix with :func:`mix`; nothing is
registered globally.

The robot simulations (walker, swimmer) integrate with fixed RK4 steps of milliseconds; the
physics film circuit has a sub-millisecond mode (the geometric capacitance C1 ≈ 2 µF charged
through R_s ≈ 55 Ω) that such a step cannot follow. For them the physics route also writes
``<name>_physics_robot.toml``: the same P1, the circuit with that mode residualized
(singular perturbation, ``C1 = 0``), its largest admittance error over 0.01–100 Hz stated in
the file's provenance (:func:`residualize_fast_branch`). ``ion(name, robot=True)`` picks it.

Examples
--------
>>> src = IonSource()
>>> src.route, src.ion("Cs"), src.composition({"Na": 0.5, "TEA": 0.5})
('estimated', 'Cs', {'Na': 0.5, 'TEA': 0.5})
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ipmc.errors import ParameterError

__all__ = ["ION_MODELS", "NOT_APPLICABLE", "IonSource", "residualize_fast_branch"]

#: The routes an ion source can take (``ipmc reproduce --ion-model``).
ION_MODELS = ("estimated", "physics")
#: What a figure that builds no per-ion model records as its ion route.
NOT_APPLICABLE = "not applicable"

#: The counterions the per-ion figures use (and the physics route tabulates).
DEFAULT_IONS = ("Na", "Cs", "TEA")


def residualize_fast_branch(model, band_hz: tuple[float, float] = (1e-2, 1e2)):
    """``model`` with its film circuit's fast branch C1 removed; (model, max rel. error).

    Singular perturbation of ``v → R_s → [C1 ∥ (R2 + C2) ∥ R_leak]`` for C1 → 0: the node
    voltage becomes algebraic and Y(s) first order. The error is measured on the admittance
    over ``band_hz`` (200 log-spaced points); P1 and P2 are unchanged.

    Parameters
    ----------
    model : IonModel
        An ion model (typically ``IonModel.from_physics``).
    band_hz : (float, float)
        Band [Hz] over which the error is stated.

    Returns
    -------
    (IonModel, float)
        The model named ``<name>_robot`` and max |Y_res/Y − 1| over the band.

    Examples
    --------
    >>> from ipmc.actuator import IonModel
    >>> from ipmc.actuator.physics import FilmPhysics
    >>> m, err = residualize_fast_branch(IonModel.from_physics(FilmPhysics.for_ion("Na")))
    >>> m.circuit.C1, err < 0.2
    (0.0, True)
    """
    import dataclasses

    import numpy as np

    c = model.circuit
    r = dataclasses.replace(c, C1=0.0)

    def err_over(lo: float, hi: float) -> float:
        s = 2j * np.pi * np.logspace(np.log10(lo), np.log10(hi), 200)
        (n1, d1), (n0, d0) = r.admittance_coeffs, c.admittance_coeffs
        y1 = np.polyval(n1, s) / np.polyval(d1, s)
        return float(np.max(np.abs(y1 / (np.polyval(n0, s) / np.polyval(d0, s)) - 1.0)))

    err = err_over(*band_hz)
    prov = dict(model.provenance)
    prov["circuit"] = (
        f"{prov.get('circuit', '')}; fast branch C1 = {c.C1:.3g} F residualized (C1 = 0) for "
        f"fixed-step robot integrators, max rel. admittance error {err:.2g} over "
        f"{band_hz[0]:g}-{band_hz[1]:g} Hz, {err_over(1e-2, 1e1):.2g} over 0.01-10 Hz"
    )
    out = dataclasses.replace(
        model,
        name=f"{model.name}_robot",
        label=f"{model.label} (C1 residualized)",
        circuit=r,
        composition=(),
        provenance=tuple(prov.items()),
    )
    return out, err


@dataclass(frozen=True, slots=True)
class IonSource:
    """The route by which counterion names become ion models.

    Parameters
    ----------
    route : {"estimated", "physics"}
        ``estimated``: the names are used as they are (the ``ions.toml`` entries: Na⁺ is
        Eq. (8.1), Cs⁺ and TEA⁺ the estimated stretch/gain/decay-free models).
        ``physics``: each name stands for the ion-model file in ``files``.
    files : tuple of (str, str)
        ``(name, path)`` pairs: the ion-model file (:meth:`IonModel.to_file`) standing for
        ``name`` on the physics route. Empty on the estimated route.
    robot_files : tuple of (str, str)
        ``(name, path)`` pairs of the same ions with the circuit's fast branch residualized,
        for the fixed-step robot simulations (``ion(name, robot=True)``); physics route only.

    Examples
    --------
    >>> import tempfile
    >>> src = IonSource.physics(tempfile.mkdtemp(), ions=("Na",))
    >>> src.route, src.ion("Na").endswith("Na_physics.toml"), src.names()
    ('physics', True, ('Na',))
    """

    route: str = "estimated"
    files: tuple[tuple[str, str], ...] = ()
    robot_files: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if self.route not in ION_MODELS:
            raise ParameterError(
                f"ion_model must be one of {', '.join(ION_MODELS)}, got {self.route!r}"
            )
        files = tuple((str(n), str(p)) for n, p in self.files)
        robot = tuple((str(n), str(p)) for n, p in self.robot_files)
        object.__setattr__(self, "files", files)
        object.__setattr__(self, "robot_files", robot)
        if self.route == "estimated" and (files or robot):
            raise ParameterError("the estimated ion route takes no ion-model files")
        if robot and {n for n, _ in robot} != {n for n, _ in files}:
            raise ParameterError("IonSource.robot_files must name the same ions as files")
        if self.route == "physics" and not files:
            raise ParameterError("the physics ion route needs the ion-model files (files=...)")
        if len({n for n, _ in files}) != len(files):
            raise ParameterError(f"IonSource.files names an ion twice: {[n for n, _ in files]}")

    @classmethod
    def physics(cls, folder: str | Path, ions: Sequence[str] = DEFAULT_IONS) -> IonSource:
        """Build the physics ions, write them as ion-model files into ``folder``.

        Each ion is ``IonModel.from_physics(FilmPhysics.for_ion(name))``: the Na⁺-calibrated
        film parameters with the ion's literature diffusivity, size and hydration
        (``actuator/data/physics.toml``).

        Parameters
        ----------
        folder : str or Path
            Where ``<name>_physics.toml`` is written (created if missing).
        ions : sequence of str
            Counterions tabulated in ``physics.toml`` (default Na, Cs, TEA).

        Returns
        -------
        IonSource
            ``route="physics"`` with absolute file paths.
        """
        from ipmc.actuator.ions import IonModel
        from ipmc.actuator.physics.params import FilmPhysics

        out = Path(folder).resolve()
        files, robot = [], []
        for name in ions:
            model = IonModel.from_physics(FilmPhysics.for_ion(name))
            files.append((name, str(model.to_file(out / f"{name}_physics.toml"))))
            fast_free, _ = residualize_fast_branch(model)
            robot.append((name, str(fast_free.to_file(out / f"{name}_physics_robot.toml"))))
        return cls("physics", tuple(files), tuple(robot))

    def names(self) -> tuple[str, ...]:
        """The ion names with a physics file (empty on the estimated route)."""
        return tuple(n for n, _ in self.files)

    def ion(self, name: str, *, robot: bool = False) -> str:
        """The identifier standing for counterion ``name`` on this route.

        ``robot=True`` asks for the model a fixed-step robot integrator can follow (on the
        physics route: the fast circuit branch residualized; on the estimated route the
        name itself).

        Raises
        ------
        ParameterError
            On the physics route, a name with no physics file.
        """
        if self.route == "estimated":
            return name
        for n, path in self.robot_files if robot and self.robot_files else self.files:
            if n == name:
                return path
        raise ParameterError(
            f"the physics ion route has no model for {name!r}; it has {', '.join(self.names())}"
        )

    def composition(
        self, comp: Mapping[str, float] | str, *, robot: bool = False
    ) -> dict[str, float]:
        """A composition ``{name: mole fraction}`` (or one name) keyed by this route's ions.

        Examples
        --------
        >>> IonSource().composition("TEA")
        {'TEA': 1.0}
        """
        if isinstance(comp, str):
            comp = {comp: 1.0}
        return {self.ion(n, robot=robot): float(x) for n, x in comp.items()}

    def model(self, ion: Mapping[str, float] | str):
        """The :class:`~ipmc.actuator.IonModel` of a name or a composition on this route.

        Examples
        --------
        >>> IonSource().model({"Na": 1.0}).label
        'Na+'
        """
        from ipmc.actuator.ions import get_ion

        comp = self.composition(ion)
        return get_ion(next(iter(comp))) if len(comp) == 1 else get_ion(comp)

    def name_of(self, ident: str) -> str:
        """Inverse of :meth:`ion`: the counterion name of an identifier (others unchanged).

        Examples
        --------
        >>> IonSource().name_of("Na")
        'Na'
        """
        for n, path in (*self.files, *self.robot_files):
            if ident == path:
                return n
        return ident

    def plain(self, obj: object) -> object:
        """``obj`` with every file path of this route replaced by its ion name.

        Strings (also inside dict keys, lists, tuples) and pandas objects (column names,
        string cells) are rewritten, so tables and summaries keyed by ion identifiers read
        ``Na``/``Cs``/``TEA`` on both routes.

        Examples
        --------
        >>> IonSource().plain({"x_Na": [1.0]})
        {'x_Na': [1.0]}
        """
        if not self.files:
            return obj
        import pandas as pd

        if isinstance(obj, str):
            for n, path in (*self.robot_files, *self.files):
                obj = obj.replace(path, n)
            return obj
        if isinstance(obj, Mapping):
            return {self.plain(k): self.plain(v) for k, v in obj.items()}
        if isinstance(obj, (list, tuple)):
            return type(obj)(self.plain(v) for v in obj)
        if isinstance(obj, pd.DataFrame):
            df = obj.rename(columns=lambda c: self.plain(c) if isinstance(c, str) else c)
            for c in df.columns:
                if not (pd.api.types.is_numeric_dtype(df[c]) or pd.api.types.is_bool_dtype(df[c])):
                    df[c] = df[c].map(lambda v: self.plain(v) if isinstance(v, str) else v)
            return df
        return obj

    def summary(self) -> dict[str, object]:
        """JSON-ready: ``ion_model`` and, on the physics route, the file of each ion."""
        return {
            "ion_model": self.route,
            "files": {n: Path(p).name for n, p in self.files},
            "robot_files": {n: Path(p).name for n, p in self.robot_files},
        }
