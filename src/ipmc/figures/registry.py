"""Registry of figure producers and the ``reproduce`` runner (issue: reproduction report).

A figure producer is a function of a :class:`FigureContext` returning a
:class:`FigureOutput`; :func:`figure` registers it under a chapter-style id (``fig8_04``)
or a new name (``fig_passive``). :func:`run_figures` calls each producer, writes
``<id>.png`` and ``<id>.csv`` (plus any extra tables), and collects the key numbers for
``summary.json`` and ``report.html``. A producer that raises is reported, not fatal.

Examples
--------
>>> from ipmc.figures.registry import figure, FigureOutput, REGISTRY
>>> @figure("fig_demo", title="Demo", claim="Nothing is claimed.")
... def _demo(ctx):
...     import pandas as pd
...     return FigureOutput(data=pd.DataFrame({"x_s": [0.0]}), numbers={"n": 1})
>>> "fig_demo" in REGISTRY
True
>>> del REGISTRY["fig_demo"]
"""

from __future__ import annotations

import json
import logging
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from ipmc._json import dumps, jsonable
from ipmc.actuator.physics.source import NOT_APPLICABLE, IonSource
from ipmc.errors import DataError, ParameterError

__all__ = [
    "REGISTRY",
    "FigureContext",
    "FigureOutput",
    "FigureRecord",
    "FigureSpec",
    "figure",
    "load_records",
    "run_figures",
]

#: Suffix of each figure's own record, written beside its PNG/CSV (``fig8_04.record.json``).
RECORD_SUFFIX = ".record.json"

log = logging.getLogger(__name__)

VERDICTS = ("reproduced", "reproduced qualitatively", "differs", "new")

#: How a figure uses counterion models (``figure(..., ions=...)``): ``none`` — no per-ion
#: model; ``route`` — its Na/Cs/TEA come from ``FigureContext.ions``; ``both`` — it shows
#: the estimated and the physics ions side by side whatever the route.
ION_USES = ("none", "route", "both")
#: What ``both`` figures record as their ``ion_model``.
BOTH_ROUTES = "both (estimated and physics)"


@dataclass(frozen=True, slots=True, kw_only=True)
class FigureContext:
    """What a producer may use: where to write, how thorough to be, how to parallelise.

    Attributes
    ----------
    out_dir : Path
        Output folder (exists).
    quick : bool
        Coarser sweeps and shorter horizons (``ipmc reproduce --quick``, ≤ 3 min in all).
    workers : int or None
        Worker processes for sweeps (None: the sweep engine's default).
    scheduler : str or None
        Dask scheduler address for sweeps, if any.
    seed : int
        Seed for every random number the figure draws.
    ions : IonSource
        The route by which the per-ion figures turn ``"Na"``, ``"Cs"``, ``"TEA"`` into ion
        models (``ipmc reproduce --ion-model``): the estimated ``ions.toml`` entries (default)
        or the physics ions (:class:`~ipmc.actuator.physics.source.IonSource`).
    """

    out_dir: Path
    quick: bool = False
    workers: int | None = None
    scheduler: str | None = None
    seed: int = 0
    ions: IonSource = field(default_factory=IonSource)


@dataclass(frozen=True, slots=True, kw_only=True)
class FigureOutput:
    """What a producer returns.

    Attributes
    ----------
    fig : matplotlib.figure.Figure or None
        Written as ``<id>.png`` (and closed).
    data : pandas.DataFrame
        The data behind the plot, tidy, unit-suffixed columns; written as ``<id>.csv``.
    numbers : dict
        Key scalars (JSON-serialisable) for ``summary.json`` and the report.
    verdict : str
        One of ``reproduced``, ``reproduced qualitatively``, ``differs`` or ``new``.
    note : str
        One or two sentences: what our model gives against the chapter, and why it differs.
    extra_data : dict of str to DataFrame
        Further tables, written as ``<key>.csv``.
    """

    data: pd.DataFrame
    fig: object | None = None
    numbers: dict = field(default_factory=dict)
    verdict: str = "reproduced"
    note: str = ""
    extra_data: dict[str, pd.DataFrame] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ParameterError(f"verdict must be one of {VERDICTS}, got {self.verdict!r}")


@dataclass(frozen=True, slots=True)
class FigureSpec:
    """A registered producer with its title and the chapter's claim (in our words)."""

    id: str
    title: str
    claim: str
    producer: Callable[[FigureContext], FigureOutput]
    order: float
    columns: tuple[str, ...] = ()
    ions: str = "none"

    def ion_model(self, ctx: FigureContext) -> str:
        """The ion route this figure uses in ``ctx``: a route name, or ``not applicable``."""
        if self.ions == "route":
            return ctx.ions.route
        return BOTH_ROUTES if self.ions == "both" else NOT_APPLICABLE


@dataclass(frozen=True, slots=True, kw_only=True)
class FigureRecord:
    """Outcome of one producer in a :func:`run_figures` call."""

    id: str
    title: str
    claim: str
    ok: bool
    seconds: float
    files: tuple[str, ...] = ()
    numbers: dict = field(default_factory=dict)
    verdict: str = ""
    note: str = ""
    error: str = ""
    quick: bool | None = None
    time_utc: str = ""
    ion_model: str = ""

    def to_json(self) -> dict:
        """The JSON form written to ``summary.json`` and ``<id>.record.json``."""
        return {
            "title": self.title,
            "claim": self.claim,
            "ok": self.ok,
            "verdict": self.verdict,
            "note": self.note,
            "numbers": self.numbers,
            "files": list(self.files),
            "seconds": round(self.seconds, 3),
            "error": self.error,
            "quick": self.quick,
            "time_utc": self.time_utc,
            "ion_model": self.ion_model,
        }

    @classmethod
    def from_json(cls, fig_id: str, doc: dict) -> FigureRecord:
        """Inverse of :meth:`to_json` (for the records of an earlier run in the same folder)."""
        try:
            return cls(
                id=fig_id,
                title=str(doc.get("title", "")),
                claim=str(doc.get("claim", "")),
                ok=bool(doc["ok"]),
                seconds=float(doc.get("seconds", 0.0)),
                files=tuple(doc.get("files", ())),
                numbers=dict(doc.get("numbers") or {}),
                verdict=str(doc.get("verdict", "")),
                note=str(doc.get("note", "")),
                error=str(doc.get("error", "")),
                quick=doc.get("quick"),
                time_utc=str(doc.get("time_utc", "")),
                ion_model=str(doc.get("ion_model", "")),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(f"figure record of {fig_id} is malformed: {exc}") from None

    def write(self, out_dir: Path) -> Path:
        """Write this record as ``<out_dir>/<id>.record.json``."""
        path = out_dir / f"{self.id}{RECORD_SUFFIX}"
        path.write_text(dumps(self.to_json()), encoding="utf-8")
        return path


REGISTRY: dict[str, FigureSpec] = {}


def _order_key(fig_id: str) -> float:
    # fig8_04 → 4.0; new figures (fig_xxx) after the chapter's.
    tail = fig_id.removeprefix("fig8_")
    return float(tail) if tail.isdigit() else 100.0


def figure(
    fig_id: str,
    *,
    title: str,
    claim: str,
    columns: tuple[str, ...] = (),
    ions: str = "none",
) -> Callable:
    """Decorator registering a producer under ``fig_id``.

    ``columns`` are the CSV columns the figure promises (checked when it runs).

    Parameters
    ----------
    fig_id : str
        Figure id: ``fig8_NN`` for a chapter figure (ordered by ``NN``) or ``fig_<name>`` for
        a new one (ordered after the chapter's). It names the output files ``<id>.png`` /
        ``<id>.csv``; registering an id again replaces the earlier producer.
    title : str
        Human-readable title shown in ``report.html`` and ``summary.json``.
    claim : str
        The chapter's claim the figure checks, in our words (shown beside the verdict).
    columns : tuple of str, default ()
        Columns the producer's ``FigureOutput.data`` must contain; a missing one makes the
        figure fail when it runs. Empty means no check.
    ions : {"none", "route", "both"}, default "none"
        How the figure uses counterion models: ``route`` when it builds its ions through
        ``ctx.ions`` (so ``--ion-model`` changes it), ``both`` when it compares the two
        routes itself, ``none`` when it uses no per-ion model. Recorded as ``ion_model``.

    Returns
    -------
    Callable
        A decorator that registers a producer ``fn(ctx: FigureContext) -> FigureOutput``
        and returns ``fn`` unchanged.

    Raises
    ------
    ParameterError
        ``fig_id`` starts with neither ``fig8_`` nor ``fig_``, or ``ions`` is not one of
        :data:`ION_USES`.

    Examples
    --------
    >>> import pandas as pd
    >>> @figure("fig_doc", title="Doc", claim="None.", columns=("x_s",))
    ... def _doc(ctx):
    ...     return FigureOutput(data=pd.DataFrame({"x_s": [0.0]}))
    >>> REGISTRY["fig_doc"].columns
    ('x_s',)
    >>> del REGISTRY["fig_doc"]
    """
    if not (fig_id.startswith("fig8_") or fig_id.startswith("fig_")):
        raise ParameterError(f"figure id must look like 'fig8_04' or 'fig_name', got {fig_id!r}")
    if ions not in ION_USES:
        raise ParameterError(f"figure ions must be one of {ION_USES}, got {ions!r}")

    def deco(fn: Callable[[FigureContext], FigureOutput]) -> Callable:
        REGISTRY[fig_id] = FigureSpec(
            fig_id, title, claim, fn, _order_key(fig_id), tuple(columns), ions
        )
        return fn

    return deco


def select(only: Iterable[str] | None = None) -> list[FigureSpec]:
    """Registered figures in chapter order, optionally restricted to ``only`` (ids)."""
    specs = sorted(REGISTRY.values(), key=lambda s: (s.order, s.id))
    if not only:
        return specs
    wanted = [part.strip() for w in only for part in w.split(",") if part.strip()]
    if not wanted:
        return specs
    unknown = [w for w in wanted if w not in REGISTRY]
    if unknown:
        raise ParameterError(
            f"unknown figure id(s) {', '.join(unknown)}; known: {', '.join(s.id for s in specs)}"
        )
    return [s for s in specs if s.id in wanted]


def run_one(spec: FigureSpec, ctx: FigureContext) -> FigureRecord:
    """Run one producer, write its files, and never raise for a failing figure."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    t0 = time.perf_counter()
    stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    from ipmc.figures._style import style

    try:
        with style():
            out = spec.producer(ctx)
        missing = [c for c in spec.columns if c not in out.data.columns]
        if missing:
            raise ParameterError(f"figure {spec.id} data lacks the columns {missing}")
        files = []
        if out.fig is not None:
            png = ctx.out_dir / f"{spec.id}.png"
            out.fig.savefig(png, dpi=110, bbox_inches="tight")
            plt.close(out.fig)
            files.append(png.name)
        csv = ctx.out_dir / f"{spec.id}.csv"
        out.data.to_csv(csv, index=False)
        files.append(csv.name)
        for key, df in out.extra_data.items():
            extra = ctx.out_dir / f"{key}.csv"
            df.to_csv(extra, index=False)
            files.append(extra.name)
        return FigureRecord(
            id=spec.id,
            title=spec.title,
            claim=spec.claim,
            ok=True,
            seconds=time.perf_counter() - t0,
            files=tuple(files),
            numbers=jsonable(out.numbers),
            verdict=out.verdict,
            note=out.note,
            quick=ctx.quick,
            time_utc=stamp,
            ion_model=spec.ion_model(ctx),
        )
    except Exception as exc:  # noqa: BLE001 - a failing figure is reported, the rest go on
        log.error("figure %s failed: %s", spec.id, exc)
        plt.close("all")
        return FigureRecord(
            id=spec.id,
            title=spec.title,
            claim=spec.claim,
            ok=False,
            seconds=time.perf_counter() - t0,
            error=f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=6)}",
            quick=ctx.quick,
            time_utc=stamp,
            ion_model=spec.ion_model(ctx),
        )


def run_figures(
    ctx: FigureContext,
    only: Iterable[str] | None = None,
    *,
    on_done: Callable[[FigureRecord], None] | None = None,
) -> list[FigureRecord]:
    """Run the selected producers in chapter order; ``on_done`` is called after each.

    Each figure's record is written beside its files as ``<id>.record.json`` (so a later
    partial run in the same folder can rebuild the report from every figure present, see
    :func:`load_records`). A producer that raises gives a record with ``ok=False`` and the
    error; the other figures still run.

    Parameters
    ----------
    ctx : FigureContext
        Run settings passed to every producer; ``ctx.out_dir`` is created if missing and
        receives every file.
    only : iterable of str, optional
        Figure ids to run (each item may itself be a comma-separated list). None or empty
        runs every registered figure.
    on_done : callable, optional
        Called as ``on_done(record)`` after each figure (e.g. a progress display). None
        calls nothing.

    Returns
    -------
    list of FigureRecord
        One record per figure run, in chapter order.

    Raises
    ------
    ParameterError
        An id in ``only`` is not registered.
    """
    ctx.out_dir.mkdir(parents=True, exist_ok=True)
    records = []
    for spec in select(only):
        rec = run_one(spec, ctx)
        rec.write(ctx.out_dir)
        records.append(rec)
        if on_done is not None:
            on_done(rec)
    return records


def load_records(out_dir: Path, fresh: Iterable[FigureRecord] = ()) -> list[FigureRecord]:
    """Every figure record in ``out_dir``, the ``fresh`` ones replacing older ones, in order.

    Records come from the ``<id>.record.json`` files beside each figure and, for a folder
    written before those existed, from its ``summary.json``. Figures no longer registered are
    kept (their files are still there). The order is the chapter's.

    Parameters
    ----------
    out_dir : Path
        A ``reproduce`` output folder.
    fresh : iterable of FigureRecord
        Records of the figures just computed.

    Returns
    -------
    list of FigureRecord
        One per figure present.
    """
    found: dict[str, FigureRecord] = {}
    summary = out_dir / "summary.json"
    if summary.is_file():
        try:
            doc = json.loads(summary.read_text(encoding="utf-8"))
            figures = doc.get("figures", {}) if isinstance(doc, dict) else {}
        except (OSError, ValueError):
            figures = {}
        for fig_id, entry in figures.items():
            if isinstance(entry, dict):
                try:
                    found[fig_id] = FigureRecord.from_json(fig_id, entry)
                except DataError:
                    log.warning("ignoring the malformed entry %s of %s", fig_id, summary)
    for path in sorted(out_dir.glob(f"*{RECORD_SUFFIX}")):
        fig_id = path.name.removesuffix(RECORD_SUFFIX)
        try:
            found[fig_id] = FigureRecord.from_json(
                fig_id, json.loads(path.read_text(encoding="utf-8"))
            )
        except (OSError, ValueError, DataError) as exc:
            log.warning("ignoring the unreadable figure record %s: %s", path, exc)
    for rec in fresh:
        found[rec.id] = rec
    return sorted(found.values(), key=lambda r: (_order_key(r.id), r.id))


#: Kept for code that imported the private name; use :func:`ipmc._json.jsonable`.
_jsonable = jsonable
