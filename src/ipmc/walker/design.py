"""Design for doping: search walker designs on which the counterion matters (§8.4.3).

The chapter warns that the doping effect on walking "may not exist if the parameters of the
robot are not designed properly". :func:`design_for_doping` searches the design space —
hip pulley radius ``r_hip``, units in parallel and in series (integers, at most
:data:`MAX_UNITS` in total), leg mass, hip mass, ``a`` and ``b`` (optionally the foot
radius) — for walkers whose :func:`~ipmc.walker.doping_effect.doping_effect` scores best,
with the chapter's ±2.5 V square wave on level ground.

Optimiser: :func:`scipy.optimize.differential_evolution`. It was chosen over Optuna because
(1) its ``workers`` argument accepts a map-like callable, so each *generation* is handed to
us as one batch, which we evaluate as one zipped :class:`~ipmc.sweep.Grid` through
:func:`ipmc.sweep.run_sweep` (serial, local processes or a Dask cluster, with the SQLite
store); (2) ``integrality`` handles the unit counts; (3) it is seeded and deterministic, so
re-running an interrupted search regenerates the same populations and every candidate
already in the store is read back, not recomputed — the store *is* the resumable study,
with no second database; (4) scipy is already a dependency. ``polish`` is off (a gradient
polish would evaluate outside the sweep engine, and the objective is piecewise constant).

Objectives (``objective=``, documented in :data:`OBJECTIVES`):

* ``"doping"`` — maximise the width [Hz] of the shared stable band (both ions on stable
  entrained period-1 gaits) subject to "first ion faster at ≥ 90 % of the band" and "first
  ion draws more power at every frequency of the band". Infeasible candidates are ranked
  below every feasible one with a band of the same width; small tie-breakers (fewer than one
  frequency step in total) reward stable gaits of either ion so the search is guided out of
  regions where nothing walks.
* ``"range"`` — the chapter's 1 g-leg claim: maximise the speed range (max/min over stable
  gaits) of the *second* ion subject to "second ion's range wider than the first's" and "its
  mean power lower".

A design is *doping-effective* (reported, never relaxed) when the shared band is ≥ 0.5 Hz
wide, the first ion is faster at ≥ 90 % of it and draws more power at every frequency of it.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import tempfile
import time
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ipmc._validate import check_int
from ipmc.actuator import LinearActuator
from ipmc.errors import DataError, ParameterError
from ipmc.walker.doping_effect import DEFAULT_FREQUENCIES_HZ, doping_effect
from ipmc.walker.params import WalkerParams

__all__ = [
    "CHAPTER_DESIGN",
    "DEFAULT_BOUNDS",
    "DesignSearch",
    "MAX_UNITS",
    "OBJECTIVES",
    "WalkerDesign",
    "default_bounds",
    "design_for_doping",
    "evaluate_design",
    "shipped_design",
]

MAX_UNITS = 48
"""At most this many units in the hip actuator (n_parallel × n_series)."""
CHAPTER_DESIGN = {
    "r_hip": 4e-3,
    "n_parallel": 4,
    "n_series": 3,
    "m_leg": 5e-3,
    "m_hip": 10e-3,
    "a": 0.05,
    "b": 0.05,
    "r_foot": 0.0,
}
"""The chapter's walker of §8.4.3 (SI: m, kg; unit counts)."""
VARIABLES = ("r_hip", "n_parallel", "n_series", "m_leg", "m_hip", "a", "b", "r_foot")
INTEGER = {"n_parallel", "n_series"}
UNITS = {"r_hip": "m", "m_leg": "kg", "m_hip": "kg", "a": "m", "b": "m", "r_foot": "m"}


def default_bounds(*, foot: bool = False) -> dict[str, tuple[float, float]]:
    """Default bounds: 0.2–5× the chapter's values (unit counts 1 to 5×, product ≤ 48).

    Parameters
    ----------
    foot : bool
        Also vary the foot radius, 0–25 mm (the chapter's is 0: point feet).

    Examples
    --------
    >>> b = default_bounds()
    >>> b["r_hip"], b["n_parallel"]
    ((0.0008, 0.02), (1, 20))
    """
    out: dict[str, tuple[float, float]] = {}
    for k in VARIABLES:
        v = CHAPTER_DESIGN[k]
        if k in INTEGER:
            out[k] = (1, int(5 * v))
        elif k == "r_foot":
            if foot:
                out[k] = (0.0, 0.025)
        else:
            out[k] = (round(0.2 * v, 12), round(5.0 * v, 12))
    return out


DEFAULT_BOUNDS = default_bounds()
OBJECTIVES = {
    "doping": "max shared stable band width [Hz] s.t. first ion faster ≥ 90 % and more power",
    "range": "max speed range (max/min) of the second ion s.t. wider than first's, lower power",
}


def _freqs(f_lo_hz: float, f_hi_hz: float, n_freq: int) -> tuple[float, ...]:
    return tuple(float(f) for f in np.round(np.linspace(f_lo_hz, f_hi_hz, int(n_freq)), 6))


def _merit(s: Mapping[str, object], objective: str, df: float, n_freq: int) -> tuple[float, bool]:
    """(merit to maximise, feasible) of the scores ``s`` under ``objective``."""
    n1, n2 = int(s["n_stable_1"]), int(s["n_stable_2"])
    tie = 0.5 * df * (n1 + n2) / (2 * n_freq)  # < df/2: never outweighs one band step
    if objective == "doping":
        w = float(s["shared_band_width_hz"])
        frac = float(s["fraction_first_faster"])
        frac = 0.0 if not math.isfinite(frac) else frac
        feasible = bool(
            int(s["n_shared_band"]) > 0 and frac >= 0.9 and s["first_more_power_everywhere"]
        )
        merit = w + tie + (0.25 * df if int(s["n_shared_band"]) else 0.0)
        if not feasible:
            merit -= df * (
                1.0
                + 10.0 * max(0.0, 0.9 - frac)
                + (0.0 if s["first_more_power_everywhere"] else 1.0)
            )
        return merit, feasible
    if objective == "range":

        def span(k):
            lo, hi = float(s[f"speed_min_{k}_m_per_s"]), float(s[f"speed_max_{k}_m_per_s"])
            return math.log(hi / lo) if math.isfinite(lo) and lo > 0 and hi > 0 else 0.0

        r1, r2 = span(1), span(2)
        p1, p2 = float(s["mean_power_1_w"]), float(s["mean_power_2_w"])
        feasible = bool(n2 >= 2 and r2 > r1 and math.isfinite(p1) and math.isfinite(p2) and p2 < p1)
        merit = r2 + tie / df * 0.05
        if not feasible:
            merit -= 1.0
        return merit, feasible
    raise ParameterError(f"objective must be one of {sorted(OBJECTIVES)}, got {objective!r}")


def evaluate_design(
    r_hip: float,
    n_parallel: int,
    n_series: int,
    m_leg: float,
    m_hip: float,
    a: float,
    b: float,
    r_foot: float = 0.0,
    *,
    objective: str = "doping",
    ions: str = "Na,Cs",
    amplitude_v: float = 2.5,
    f_lo_hz: float = DEFAULT_FREQUENCIES_HZ[0],
    f_hi_hz: float = DEFAULT_FREQUENCIES_HZ[-1],
    n_freq: int = len(DEFAULT_FREQUENCIES_HZ),
) -> dict[str, object]:
    """Score one candidate design (the sweep point function of :func:`design_for_doping`).

    Parameters
    ----------
    r_hip : float
        Hip pulley radius [m].
    n_parallel, n_series : int
        Units of the actuator in parallel / in series.
    m_leg, m_hip : float
        Leg point mass and hip mass [kg].
    a, b : float
        Foot-to-leg-mass and hip-to-leg-mass distances [m].
    r_foot : float
        Foot radius [m].
    objective : {"doping", "range"}
        See :data:`OBJECTIVES`.
    ions : str
        Comma-separated counterions (first, second).
    amplitude_v : float
        Square-wave amplitude [V].
    f_lo_hz, f_hi_hz : float
        Frequency range [Hz].
    n_freq : int
        Frequencies, evenly spaced. The merit's frequency step ``df`` is the grid step
        ``(f_hi_hz - f_lo_hz) / (n_freq - 1)``; a single frequency (``n_freq = 1``, which
        :func:`design_for_doping` refuses) counts as ``df = 1`` Hz.

    Returns
    -------
    dict
        The :meth:`DopingEffect.scores` (strings dropped), ``merit`` (to maximise),
        ``loss`` (= −merit), ``feasible``.

    Examples
    --------
    >>> out = evaluate_design(0.004, 4, 3, 0.001, 0.01, 0.05, 0.05, f_lo_hz=2.0,
    ...                       f_hi_hz=2.25, n_freq=2)
    >>> out["shared_band_width_hz"], out["feasible"]
    (0.25, True)
    """
    params = WalkerParams(
        m_leg=float(m_leg),
        m_hip=float(m_hip),
        a=float(a),
        b=float(b),
        r_hip=float(r_hip),
        r_foot=float(r_foot),
    )
    freqs = _freqs(f_lo_hz, f_hi_hz, n_freq)
    e = doping_effect(
        params,
        int(n_parallel),
        int(n_series),
        ions=tuple(i.strip() for i in ions.split(",")),
        amplitude_v=amplitude_v,
        frequencies=freqs,
    )
    s = e.scores()
    df = (freqs[-1] - freqs[0]) / max(len(freqs) - 1, 1) if len(freqs) > 1 else 1.0
    merit, feasible = _merit(s, objective, df, len(freqs))
    out = {k: v for k, v in s.items() if not isinstance(v, str)}
    out.update(merit=float(merit), loss=float(-merit), feasible=bool(feasible))
    return out


# -- design file ------------------------------------------------------------------------


def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "nan"
        return repr(f)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return json.dumps(str(v), ensure_ascii=False)


@dataclass(frozen=True, slots=True, kw_only=True)
class WalkerDesign:
    """A walker design: :class:`WalkerParams` plus the hip actuator's units.

    Attributes
    ----------
    params : WalkerParams
        Geometry and masses (SI).
    n_parallel, n_series : int
        Units of the hip actuator.
    scores : dict
        Doping-effect scores recorded with the design (may be empty).
    provenance : dict
        How the design was found (method, seed, budget, date, …).

    Examples
    --------
    >>> d = WalkerDesign(params=WalkerParams.chapter(), n_parallel=4, n_series=3)
    >>> d.actuator("Cs").n_parallel, d.actuator("Cs").ion
    (4, 'Cs')
    """

    params: WalkerParams
    n_parallel: int
    n_series: int
    scores: dict = field(default_factory=dict, compare=False)
    provenance: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.params, WalkerParams):
            raise ParameterError(f"params must be a WalkerParams, got {type(self.params).__name__}")
        check_int("n_parallel", self.n_parallel, 1)
        check_int("n_series", self.n_series, 1)

    @classmethod
    def chapter(cls) -> WalkerDesign:
        """The printed design of §8.4.3 (4 × 3 units, r_h = 4 mm, 5 g legs)."""
        return cls(params=WalkerParams.chapter(), n_parallel=4, n_series=3)

    @classmethod
    def from_variables(cls, x: Mapping[str, float], **kw: object) -> WalkerDesign:
        """A design from the search variables (``r_hip``, ``n_parallel``, … as in VARIABLES)."""
        p = WalkerParams.chapter(
            **{k: float(x[k]) for k in ("r_hip", "m_leg", "m_hip", "a", "b", "r_foot") if k in x}
        )
        return cls(params=p, n_parallel=int(x["n_parallel"]), n_series=int(x["n_series"]), **kw)

    def variables(self) -> dict[str, float]:
        """The design as search variables (SI; counts as ints)."""
        p = self.params
        return {
            "r_hip": p.r_hip,
            "n_parallel": int(self.n_parallel),
            "n_series": int(self.n_series),
            "m_leg": p.m_leg,
            "m_hip": p.m_hip,
            "a": p.a,
            "b": p.b,
            "r_foot": p.r_foot,
        }

    def actuator(self, ion: str | Mapping[str, float] = "Na") -> LinearActuator:
        """The hip actuator of this design doped with ``ion`` (name or composition)."""
        return LinearActuator(ion=ion, n_parallel=int(self.n_parallel), n_series=int(self.n_series))

    def ratios_to_chapter(self) -> dict[str, float]:
        """Each design variable divided by the chapter's, and ``n_units`` over its 12.

        ``r_foot`` is left out: the chapter's is 0 (point feet), so it has no ratio.
        """
        v = self.variables()
        out = {k: v[k] / CHAPTER_DESIGN[k] for k in VARIABLES if CHAPTER_DESIGN[k]}
        out["n_units"] = v["n_parallel"] * v["n_series"] / 12
        return out

    def to_toml(self) -> str:
        """The design file text: ``[walker]`` (WalkerParams, SI), ``[actuator]``, ``[scores]``,
        ``[provenance]``."""
        lines = ["# ipmc walker design file (SI units: m, kg, rad, m/s²)", "[walker]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in self.params.to_dict().items()]
        lines += [
            "",
            "[actuator]",
            f"n_parallel = {int(self.n_parallel)}",
            f"n_series = {int(self.n_series)}",
        ]
        for name, table in (("scores", self.scores), ("provenance", self.provenance)):
            if table:
                lines += ["", f"[{name}]"]
                lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
        return "\n".join(lines) + "\n"

    def to_file(self, path: str | Path) -> Path:
        """Write :meth:`to_toml` to ``path`` (parents created); return the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.to_toml(), encoding="utf-8")
        return path

    @classmethod
    def from_toml(cls, text: str, source: str = "<string>") -> WalkerDesign:
        """Parse a design file's text (see :meth:`to_toml`)."""
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise DataError(f"{source}: not a valid TOML design file: {exc}") from None
        if "walker" not in doc or "actuator" not in doc:
            raise DataError(f"{source}: a design file needs [walker] and [actuator] tables")
        act = doc["actuator"]
        bad = sorted(set(act) - {"n_parallel", "n_series"})
        if bad or "n_parallel" not in act or "n_series" not in act:
            raise DataError(
                f"{source}: [actuator] must hold exactly n_parallel and n_series, got {sorted(act)}"
            )
        return cls(
            params=WalkerParams.from_dict(doc["walker"]),
            n_parallel=act["n_parallel"],
            n_series=act["n_series"],
            scores=dict(doc.get("scores", {})),
            provenance=dict(doc.get("provenance", {})),
        )

    @classmethod
    def from_file(cls, path: str | Path) -> WalkerDesign:
        """Load a design file (TOML; see :meth:`to_toml`).

        Examples
        --------
        >>> import tempfile, pathlib
        >>> p = WalkerDesign.chapter().to_file(pathlib.Path(tempfile.mkdtemp()) / "d.toml")
        >>> WalkerDesign.from_file(p) == WalkerDesign.chapter()
        True
        """
        path = Path(path)
        if not path.is_file():
            raise DataError(f"design file {str(path)!r} does not exist")
        return cls.from_toml(path.read_text(encoding="utf-8"), source=str(path))

    def summary(self) -> dict[str, object]:
        """Design (SI), unit counts, scores and provenance (JSON-ready)."""
        return {
            **{f"{k}_{UNITS[k]}" if k in UNITS else k: v for k, v in self.variables().items()},
            "n_units": int(self.n_parallel * self.n_series),
            "scores": dict(self.scores),
            "provenance": dict(self.provenance),
        }


def shipped_design() -> WalkerDesign:
    """The design found by the search shipped with the package (``walker/data/designed.toml``).

    Its ``provenance`` says how it was found (objective, seed, budget, date); a test
    re-derives its scores from scratch.
    """
    from importlib.resources import files

    text = files("ipmc.walker").joinpath("data/designed.toml").read_text(encoding="utf-8")
    return WalkerDesign.from_toml(text, source="ipmc/walker/data/designed.toml")


# -- the search ---------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True)
class DesignSearch:
    """Result of :func:`design_for_doping`.

    Attributes
    ----------
    history : pandas.DataFrame
        Every candidate evaluated (design variables, scores, ``merit``, ``feasible``), in
        evaluation order of the generations; ``cached`` says whether it came from the store.
    best : WalkerDesign
        The best design (feasible first, then merit), with scores and provenance.
    objective : str
        The objective searched (``"doping"`` or ``"range"``, :data:`OBJECTIVES`).
    bounds : dict
        Bounds name → (low, high) of the design variables that were varied (SI).
    n_evaluations : int
        Distinct candidates evaluated (simulated or read from the store).
    n_computed : int
        Candidates simulated in this call (the rest came from the store).
    n_generations : int
        Generations of differential evolution evaluated (one :func:`ipmc.sweep.run_sweep`
        each).
    elapsed_s : float
        Wall time [s].
    seed : int
        Seed of the optimiser (``design_for_doping(seed=...)``).
    """

    history: pd.DataFrame = field(repr=False)
    best: WalkerDesign
    objective: str
    bounds: dict
    n_evaluations: int
    n_computed: int
    n_generations: int
    elapsed_s: float
    seed: int

    def top(self, n: int = 5) -> pd.DataFrame:
        """The ``n`` best distinct candidates (feasible first, then merit)."""
        h = self.history.drop_duplicates("candidate")
        return h.sort_values(["feasible", "merit"], ascending=[False, False]).head(n)

    def summary(self) -> dict[str, object]:
        """Best design, its scores, counts and time (JSON-ready)."""
        return {
            "objective": self.objective,
            "seed": int(self.seed),
            "n_evaluations": int(self.n_evaluations),
            "n_computed": int(self.n_computed),
            "n_generations": int(self.n_generations),
            "elapsed_s": float(self.elapsed_s),
            "n_feasible": int(self.history.drop_duplicates("candidate")["feasible"].sum()),
            "best": self.best.summary(),
        }

    def to_pandas(self) -> pd.DataFrame:
        """The evaluation history (a copy)."""
        return self.history.copy()

    def plot(self, ax=None):
        """Best merit so far against evaluations."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 4))
        m = self.history["merit"].to_numpy(float)
        ax.plot(np.arange(1, m.size + 1), np.maximum.accumulate(m), "-")
        ax.set_xlabel("candidate evaluations")
        ax.set_ylabel(f"best merit ({self.objective})")
        ax.grid(alpha=0.3)
        return ax


def _check_bounds(bounds: Mapping[str, Sequence[float]] | None) -> dict[str, tuple[float, float]]:
    b = dict(DEFAULT_BOUNDS if bounds is None else bounds)
    bad = sorted(set(b) - set(VARIABLES))
    if bad:
        raise ParameterError(f"unknown design variable(s) {bad}; allowed: {list(VARIABLES)}")
    out = {}
    for k in VARIABLES:
        if k not in b:
            if k == "r_foot":
                continue
            raise ParameterError(f"bounds must give {k!r} (allowed: {list(VARIABLES)})")
        lo, hi = (float(v) for v in b[k])
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi < lo or lo < 0:
            raise ParameterError(f"bounds[{k!r}] = ({lo:g}, {hi:g}) must satisfy 0 ≤ low ≤ high")
        if k in INTEGER:
            if lo < 1 or lo != int(lo) or hi != int(hi):
                raise ParameterError(f"bounds[{k!r}] = ({lo:g}, {hi:g}) must be integers ≥ 1")
        elif k != "r_foot" and lo <= 0:
            raise ParameterError(f"bounds[{k!r}] low = {lo:g} {UNITS[k]} must be > 0")
        out[k] = (lo, hi)
    return out


def load_bounds(path: str | Path) -> dict[str, tuple[float, float]]:
    """Bounds from a TOML file: ``[bounds]`` with ``name = [low, high]`` (SI)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"bounds file {str(path)!r} does not exist")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise DataError(f"{path}: not valid TOML: {exc}") from None
    table = doc.get("bounds", doc)
    return _check_bounds({k: tuple(v) for k, v in table.items()})


class _GenerationMap:
    """Map-like ``workers`` for differential_evolution: one generation → one run_sweep."""

    def __init__(self, *, names, evaluate, fixed, store, executor, workers, scheduler, progress):
        self.names = names
        self.evaluate = evaluate
        self.fixed = fixed
        self.store = store
        self.kw = {"executor": executor, "workers": workers, "scheduler": scheduler}
        self.progress = progress
        self.records: list[dict] = []
        self.n_computed = 0
        self.n_generations = 0

    def candidate(self, x: np.ndarray) -> dict[str, object]:
        c: dict[str, object] = {}
        for k, v in zip(self.names, x, strict=True):
            c[k] = int(round(float(v))) if k in INTEGER else float(f"{float(v):.9g}")
        return c

    def _invalid(self, c: Mapping[str, object]) -> str:
        if int(c["n_parallel"]) * int(c["n_series"]) > MAX_UNITS:
            return f"{c['n_parallel']} × {c['n_series']} units > {MAX_UNITS}"
        if float(c.get("r_foot", 0.0)) >= float(c["a"]) + float(c["b"]):
            return "r_foot ≥ leg length"
        return ""

    def __call__(self, func: Callable, population) -> list[float]:
        from ipmc.sweep import Grid, load_results, point_hash, run_sweep

        self.n_generations += 1
        cands = [self.candidate(np.asarray(x, float)) for x in population]
        losses: list[float] = [math.nan] * len(cands)
        todo: dict[str, tuple[int, dict]] = {}
        order: list[tuple[int, str]] = []
        for i, c in enumerate(cands):
            why = self._invalid(c)
            if why:  # outside the constraint: ranked last, never simulated
                excess = int(c["n_parallel"]) * int(c["n_series"]) - MAX_UNITS
                losses[i] = 1e3 + max(excess, 0)
                self.records.append(
                    {
                        **c,
                        "merit": -losses[i],
                        "feasible": False,
                        "note": why,
                        "generation": self.n_generations,
                        "cached": False,
                    }
                )
                continue
            key = json.dumps(c, sort_keys=True)
            order.append((i, key))
            todo.setdefault(key, (i, c))
        if todo:
            with_store = Path(self.store)
            done_before = set()
            if with_store.exists():
                from ipmc.sweep import ResultStore

                with ResultStore(with_store) as st:
                    done_before = st.finished()
            zipped = {k: [c[k] for _, c in todo.values()] for k in self.names}
            grid = Grid({}, zipped=[zipped], fixed=self.fixed)
            hashes = dict(zip(todo, (point_hash(p) for p in grid.points()), strict=True))
            summ = run_sweep(
                self.evaluate, grid, store=with_store, progress=self.progress, **self.kw
            )
            self.n_computed += int(summ.n_run)
            table = load_results(with_store).set_index("point_hash")
            for i, key in order:
                h = hashes[key]
                row = table.loc[h]
                if row["status"] != "ok":
                    loss = 1e3  # a candidate that raised (e.g. an invalid combination)
                    rec = {"merit": -loss, "feasible": False, "note": str(row["error"])[:200]}
                else:
                    loss = float(row["loss"])
                    rec = {
                        k: row[k]
                        for k in row.index
                        if k
                        not in (
                            "status",
                            "error",
                            "ipmc_version",
                            "finished_utc",
                            "duration_s",
                            *self.fixed,
                        )
                    }
                    rec["feasible"] = bool(rec.get("feasible"))
                losses[i] = loss
                self.records.append(
                    {
                        **rec,
                        **cands[i],
                        "generation": self.n_generations,
                        "cached": h in done_before,
                    }
                )
        return losses


def design_for_doping(
    bounds: Mapping[str, Sequence[float]] | None = None,
    *,
    objective: str = "doping",
    budget: int = 600,
    popsize: int = 6,
    seed: int = 1,
    ions: Sequence[str] = ("Na", "Cs"),
    frequencies: tuple[float, float, int] = (
        DEFAULT_FREQUENCIES_HZ[0],
        DEFAULT_FREQUENCIES_HZ[-1],
        len(DEFAULT_FREQUENCIES_HZ),
    ),
    executor: str | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    store: str | Path | None = None,
    progress: bool = False,
    evaluate: str | Callable = "ipmc.walker.design:evaluate_design",
) -> DesignSearch:
    """Search walker designs for the doping effect (differential evolution over run_sweep).

    Parameters
    ----------
    bounds : dict name → (low, high), optional
        Bounds of the design variables (SI; ``n_parallel``/``n_series`` integers); default
        :data:`DEFAULT_BOUNDS` (0.2–5× the chapter's values). Give ``r_foot`` to vary the
        foot radius. At most :data:`MAX_UNITS` units in total (candidates above are ranked
        last without being simulated).
    objective : {"doping", "range"}
        See :data:`OBJECTIVES` and the module docstring.
    budget : int
        Maximum candidate evaluations (population size × generations), ≥ one population.
    popsize : int
        Population size as a multiple of the number of variables (scipy's ``popsize``).
    seed : int
        Seed of the optimiser (reproducible; also makes resume exact).
    ions : sequence of str
        First and second counterion compared.
    frequencies : (low [Hz], high [Hz], count)
        Frequency grid of the measure.
    executor, workers, scheduler
        Passed to :func:`ipmc.sweep.run_sweep` (one call per generation).
    store : path, optional
        SQLite store of the candidates: re-running the same search with the same store
        resumes without recomputing a finished candidate. Default: a temporary file.
    progress : bool
        Show the sweep engine's progress bar per generation.
    evaluate : str or callable
        The point function (``"module:function"``) scoring a candidate; it takes the design
        variables and the keywords ``objective``, ``ions``, ``f_lo_hz``, ``f_hi_hz``,
        ``n_freq`` and returns ``loss`` (to minimise), ``merit`` and ``feasible``.

    Returns
    -------
    DesignSearch

    Examples
    --------
    >>> s = design_for_doping(  # doctest: +SKIP
    ...     budget=42, executor="serial", seed=1)
    >>> s.best.params  # doctest: +SKIP
    """
    from scipy.optimize import differential_evolution

    if objective not in OBJECTIVES:
        raise ParameterError(f"objective must be one of {sorted(OBJECTIVES)}, got {objective!r}")
    b = _check_bounds(bounds)
    names = tuple(b)
    check_int("popsize", popsize, 1)
    pop = popsize * len(names)
    check_int("budget", budget, pop)
    f_lo, f_hi, n_freq = frequencies
    if not (0 < float(f_lo) < float(f_hi)) or int(n_freq) < 2:
        raise ParameterError(
            f"frequencies = {frequencies} must be (low > 0 Hz, high > low Hz, count ≥ 2)"
        )
    ions = tuple(str(i) for i in ions)
    fixed = {
        "objective": objective,
        "ions": ",".join(ions),
        "f_lo_hz": float(f_lo),
        "f_hi_hz": float(f_hi),
        "n_freq": int(n_freq),
    }
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="ipmc-design-") as tmp:
        st = Path(store) if store is not None else Path(tmp) / "design.sqlite"
        gmap = _GenerationMap(
            names=names,
            evaluate=evaluate,
            fixed=fixed,
            store=st,
            executor=executor,
            workers=workers,
            scheduler=scheduler,
            progress=progress,
        )
        maxiter = max(budget // pop - 1, 0)
        differential_evolution(
            lambda x: math.nan,  # never called: the map-like ``workers`` evaluates
            bounds=[b[k] for k in names],
            maxiter=maxiter,
            popsize=popsize,
            tol=1e-9,
            rng=np.random.default_rng(seed),
            polish=False,
            init="latinhypercube",
            updating="deferred",
            workers=gmap,
            integrality=[k in INTEGER for k in names],
        )
    hist = pd.DataFrame(gmap.records)
    hist["candidate"] = [
        json.dumps({k: _plain(r[k]) for k in names}, sort_keys=True) for r in gmap.records
    ]
    uniq = hist.drop_duplicates("candidate")
    top = uniq.sort_values(["feasible", "merit"], ascending=[False, False]).iloc[0]
    score_keys = [
        c
        for c in uniq.columns
        if c not in (*names, "candidate", "generation", "cached", "note", "point_hash")
    ]
    scores = {k: _plain(top[k]) for k in score_keys if k in top and _plain(top[k]) is not None}
    for k, v in scores.items():  # counts come back from the store as floats
        if k.startswith("n_") and isinstance(v, float) and math.isfinite(v) and v == int(v):
            scores[k] = int(v)
    elapsed = time.perf_counter() - t0
    prov = {
        "method": "scipy.optimize.differential_evolution (best1bin, latinhypercube, "
        "updating=deferred, polish=False) over ipmc.sweep.run_sweep",
        "objective": objective,
        "seed": int(seed),
        "budget": int(budget),
        "popsize": int(popsize),
        "n_evaluations": len(uniq),
        "n_generations": gmap.n_generations,
        "frequencies_hz": [float(f_lo), float(f_hi), int(n_freq)],
        "ions": list(ions),
        "bounds": json.dumps({k: list(v) for k, v in b.items()}),
        "elapsed_s": round(elapsed, 1),
        "date_utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    best = WalkerDesign.from_variables({k: top[k] for k in names}, scores=scores, provenance=prov)
    return DesignSearch(
        history=hist,
        best=best,
        objective=objective,
        bounds=b,
        n_evaluations=len(uniq),
        n_computed=gmap.n_computed,
        n_generations=gmap.n_generations,
        elapsed_s=elapsed,
        seed=int(seed),
    )


def _plain(v: object) -> object:
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    if v is None or (isinstance(v, str)):
        return v
    return None
