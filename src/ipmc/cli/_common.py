"""Helpers shared by the CLI command modules: output, run records, option checks.

Conventions (design.md §2): data to stdout or files, messages to stderr; exit code 0 on
success, 1 on a domain failure (one clear line, traceback only with ``--debug``), 2 on usage.

Every command that writes files checks every output path *before* it computes anything
(:func:`check_outputs`) and writes its provenance beside each output as
``<output-stem>.run.json`` (:func:`write_outputs`), so it never overwrites the ``run.json`` of
another command (e.g. of an ``ipmc reproduce`` folder).

This module imports nothing heavy at import time (``ipmc --help`` stays fast): matplotlib
and pandas are imported inside the functions that need them.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

import typer

import ipmc
from ipmc import _json
from ipmc.errors import ParameterError

if TYPE_CHECKING:
    from rich.console import Console


@cache
def _stderr_console() -> Console:
    from rich.console import Console  # lazily: a --json run never prints through rich

    return Console(stderr=True)


class _LazyConsole:
    """``rich.console.Console(stderr=True)``, created on first use (start-up, issue 15)."""

    def __getattr__(self, name: str) -> object:
        return getattr(_stderr_console(), name)


err_console = _LazyConsole()

#: Suffixes accepted per output kind.
SUFFIXES: dict[str, tuple[str, ...]] = {
    "csv": (".csv",),
    "plot": (".png", ".pdf", ".svg"),
    "animate": (".gif",),
    "store": (".sqlite", ".db", ".sqlite3"),
    "json": (".json",),
}


# -- printing ------------------------------------------------------------------------------
def echo_json(obj: object) -> None:
    """Print ``obj`` as JSON on stdout (integers stay integers, NaN/inf become null)."""
    typer.echo(_json.dumps(obj))


def echo_summary(summary: dict, *, width: int = 30) -> None:
    """Print a summary as aligned ``key value`` lines (floats with 6 significant digits)."""
    for key, value in summary.items():
        if isinstance(value, float):
            typer.echo(f"{key:{width}s} {value:.6g}")
        else:
            typer.echo(f"{key:{width}s} {value}")


def info(message: str) -> None:
    """A message for the user on stderr (rich markup allowed)."""
    err_console.print(message)


def stderr_is_terminal() -> bool:
    """Whether stderr is an interactive terminal (progress bars only then)."""
    return err_console.is_terminal


def use_agg() -> None:
    """Select the non-interactive matplotlib backend (the CLI never opens windows)."""
    import matplotlib

    matplotlib.use("Agg", force=True)


# -- option checks ---------------------------------------------------------------------------
def finite(name: str, *, allow_inf: bool = False) -> Callable[[float | None], float | None]:
    """A typer ``callback`` refusing NaN (and ±inf unless ``allow_inf``) for option ``name``.

    Use it as ``typer.Option(..., callback=finite("--tol"))``; the error is a usage error
    (exit code 2) naming the option and the value.
    """

    def check(value: float | None) -> float | None:
        if value is None:
            return value
        if math.isnan(value) or (not allow_inf and math.isinf(value)):
            allowed = "a number (inf allowed)" if allow_inf else "a finite number"
            raise typer.BadParameter(f"{name} must be {allowed}, got {value!r}")
        return value

    return check


def check_record_every(record_every: int | None) -> None:
    """``--record-every`` must be None (automatic decimation) or an integer ≥ 1."""
    if record_every is not None and record_every < 1:
        from ipmc.errors import ParameterError

        raise ParameterError(f"--record-every must be an integer ≥ 1, got {record_every}")


def check_finite_options(**values: float | None) -> None:
    """Raise :class:`ParameterError` if any of ``values`` is NaN or ±inf (name = keyword)."""
    for name, value in values.items():
        if value is not None and isinstance(value, float) and not math.isfinite(value):
            flag = "--" + name.replace("_", "-")
            raise ParameterError(f"{flag} must be a finite number, got {value!r}")


def parse_key_values(text: str, what: str) -> dict[str, float]:
    """``"a=1,b=2"`` → ``{"a": 1.0, "b": 2.0}``; refuses duplicates, NaN/inf and non-numbers."""
    kw: dict[str, float] = {}
    if not text.strip():
        return kw
    for item in text.split(","):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise ParameterError(f"{what} option {item!r} must look like key=value")
        if key in kw:
            raise ParameterError(f"{what} option {key!r} is given twice in {text!r}")
        try:
            number = float(value)
        except ValueError:
            raise ParameterError(f"{what} option {key!r} must be a number, got {value!r}") from None
        if not math.isfinite(number):
            raise ParameterError(f"{what} option {key!r} must be a finite number, got {value!r}")
        kw[key] = number
    return kw


def resolve_workers(workers: int | None, *, oversubscribe: bool = False) -> int | None:
    """Validate ``--workers``: ``None`` (the default) or an integer ≥ 1, capped at the CPU count.

    The sweep engine's rule (:func:`ipmc.sweep.executors.resolve_workers`), so every command
    caps alike; above the CPU count the value is lowered to it with a warning, shown as one
    stderr line, unless ``oversubscribe``.
    """
    if workers is None:
        return None
    import warnings

    from ipmc.sweep.executors import resolve_workers as engine_rule

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        n = engine_rule(workers, oversubscribe, what="--workers")
    for w in caught:
        info(f"[yellow]warning:[/yellow] {w.message}")
    return n


def split_ids(values: Iterable[str] | None) -> list[str] | None:
    """``["a,b", "c"]`` → ``["a", "b", "c"]``: ``--only a,b`` and repeated ``--only`` both work."""
    if not values:
        return None
    out: list[str] = []
    for value in values:
        for part in value.split(","):
            part = part.strip()
            if part and part not in out:
                out.append(part)
    return out or None


# -- output paths ------------------------------------------------------------------------------
def can_create_in(folder: Path) -> bool:
    """Whether a file can really be created in ``folder`` (a probe file, removed at once).

    ``os.access`` is not enough: it says yes to root on a read-only mount or in ``/proc``.
    """
    import tempfile

    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".ipmc-probe-"):
            pass
    except OSError:
        return False
    return True


def _writable_dir(folder: Path, option: str, path: Path) -> None:
    if not folder.exists():
        raise ParameterError(f"{option} {path}: the folder {folder} does not exist")
    if not folder.is_dir():
        raise ParameterError(f"{option} {path}: {folder} is not a folder")
    if not can_create_in(folder):
        raise ParameterError(f"{option} {path}: the folder {folder} is not writable")


def check_output_file(path: Path | None, kind: str, option: str | None = None) -> None:
    """Check an output file before any computation.

    Its folder must exist and be writable, ``path`` must not be a folder (or an existing file
    we cannot overwrite), and its suffix must be one of :data:`SUFFIXES` ``[kind]``.
    """
    if path is None:
        return
    option = option or f"--{kind}"
    allowed = SUFFIXES[kind]
    if path.is_dir():
        raise ParameterError(
            f"{option} {path} is a folder; give a file name ending in {allowed[0]}"
        )
    if path.suffix.lower() not in allowed:
        raise ParameterError(
            f"{option} {path} must end in {' or '.join(allowed)}, got {path.suffix or 'no suffix'!r}"
        )
    _writable_dir(path.parent if str(path.parent) else Path("."), option, path)
    if path.exists() and not os.access(path, os.W_OK):
        raise ParameterError(f"{option} {path} exists and is not writable")


def check_output_dir(path: Path, option: str = "--out") -> None:
    """Check an output folder before any computation: a folder (or creatable), writable."""
    if path.exists():
        if not path.is_dir():
            raise ParameterError(f"{option} {path} is a file, not a folder")
        if not can_create_in(path):
            raise ParameterError(f"{option} {path}: the folder is not writable")
        return
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise ParameterError(f"{option} {path}: {parent} is a file, not a folder")
    if not can_create_in(parent):
        raise ParameterError(f"{option} {path}: cannot create it, {parent} is not writable")


def check_outputs(**paths: Path | None) -> None:
    """Check every output option (keyword = kind: csv, plot, animate, store, json)."""
    for kind, path in paths.items():
        check_output_file(path, kind)


# -- run records and outputs ------------------------------------------------------------------
def run_record(command: str, parameters: dict, seed: int | None = None) -> dict:
    """The provenance record of a run: ipmc version, command, parameters, seed, time."""
    return {
        "ipmc_version": ipmc.__version__,
        "command": command,
        "parameters": _json.jsonable(parameters),
        "seed": seed,
        "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "python": sys.version.split()[0],
    }


def write_run_json(
    folder: Path, command: str, parameters: dict, seed: int | None = None, *, name: str = "run"
) -> Path:
    """Write ``<name>.run.json`` (or ``run.json`` for ``name="run"``) into ``folder``.

    ``ipmc reproduce`` owns its folder's ``run.json``; every other command names its record
    after its output (``fig.png`` → ``fig.run.json``) so records never overwrite each other.
    """
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / ("run.json" if name == "run" else f"{name}.run.json")
    path.write_text(_json.dumps(run_record(command, parameters, seed)), encoding="utf-8")
    return path


def save_plot(fig, path: Path) -> None:
    """Save a matplotlib figure and close it."""
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def write_outputs(
    command: str,
    parameters: dict,
    *,
    seed: int | None = None,
    csv: Path | None = None,
    table: Callable[[], object] | None = None,
    extra_csv: dict[str, Callable[[], object]] | None = None,
    plot: Path | None = None,
    figure: Callable[[], object] | None = None,
    animate: Path | None = None,
    animation: Callable[[Path], None] | None = None,
) -> list[Path]:
    """Write the requested outputs of one command and a ``<stem>.run.json`` beside each.

    Parameters
    ----------
    command, parameters, seed
        What goes into the provenance record.
    csv, table
        CSV path and a callable returning the DataFrame to write there.
    extra_csv
        Suffix (``"_steps"``) → callable returning a further DataFrame, written beside ``csv``.
    plot, figure
        Image path and a callable returning the matplotlib figure.
    animate, animation
        GIF path and a callable writing the animation to it.

    Returns
    -------
    list of Path
        Every file written.
    """
    written: list[Path] = []
    if csv is not None and table is not None:
        table().to_csv(csv, index=False)
        written.append(csv)
        for suffix, more in (extra_csv or {}).items():
            extra = csv.with_name(csv.stem + suffix + ".csv")
            more().to_csv(extra, index=False)
            written.append(extra)
        written.append(write_run_json(csv.parent, command, parameters, seed, name=csv.stem))
    if plot is not None and figure is not None:
        use_agg()
        save_plot(figure(), plot)
        written.append(plot)
        written.append(write_run_json(plot.parent, command, parameters, seed, name=plot.stem))
    if animate is not None and animation is not None:
        use_agg()
        animation(animate)
        written.append(animate)
        written.append(write_run_json(animate.parent, command, parameters, seed, name=animate.stem))
        info(f"wrote {animate}")
    return written
