"""``ipmc sweep …``: run a parameter sweep from a TOML file, inspect and export its store (§10).

``ipmc sweep run CONFIG.toml`` evaluates the configured point function over the grid on
local processes (default), serially, or on a Dask cluster (``--scheduler tcp://host:port``),
writing every finished point to the SQLite store at once; running it again resumes. A rich
progress bar (points done, failures, ETA) is shown on stderr when it is a terminal.
Ctrl-C stops the sweep (exit code 130) with every finished point kept.
"""

from __future__ import annotations

import sys
from enum import StrEnum
from pathlib import Path

import typer

from ipmc.cli._common import echo_json, info, write_run_json


class Executor(StrEnum):
    serial = "serial"
    processes = "processes"
    dask = "dask"


def register(app: typer.Typer) -> None:
    group = typer.Typer(
        help="Parameter sweeps (local processes or Dask) with a resumable SQLite store.",
        no_args_is_help=True,
    )
    group.command("run")(run)
    group.command("status")(status)
    group.command("export")(export)
    app.add_typer(group, name="sweep")


def run(
    config: Path = typer.Argument(
        ..., help="Sweep configuration (a TOML file with sweep, grid, zip and fixed tables)."
    ),
    store: Path | None = typer.Option(None, "--store", help="Result store (overrides the config)."),
    workers: int | None = typer.Option(
        None, "--workers", min=1, help="Worker processes (capped at the CPU count)."
    ),
    oversubscribe: bool = typer.Option(
        False, "--oversubscribe", help="Allow more workers than CPUs (a warning says so)."
    ),
    max_points: int | None = typer.Option(
        None, "--max-points", min=1, help="Largest grid accepted (default 10000000)."
    ),
    scheduler: str | None = typer.Option(
        None, "--scheduler", help="Dask scheduler address, e.g. tcp://10.0.0.5:8786."
    ),
    executor: Executor | None = typer.Option(
        None,
        "--executor",
        case_sensitive=False,
        help="serial, processes (default) or dask (default when --scheduler is given).",
    ),
    timeout: float | None = typer.Option(
        None, "--timeout", min=0.1, help="Seconds to wait for the Dask scheduler [s] (default 20)."
    ),
    retry_errors: bool = typer.Option(
        False, "--retry-errors", help="Recompute points stored with status 'error'."
    ),
    progress: bool | None = typer.Option(
        None, "--progress/--no-progress", help="Progress bar (default: when stderr is a terminal)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the run summary as JSON."),
) -> None:
    """Run (or resume) the sweep described in CONFIG."""
    from ipmc.sweep import load_config

    _warnings_as_lines()
    cfg = load_config(config)
    executor = executor.value if executor is not None else None
    if progress is None:
        progress = sys.stderr.isatty()
    if scheduler is not None and executor is None:
        executor = "dask"
    target = store if store is not None else cfg.store
    try:
        summary = cfg.run(
            store=target,
            workers=workers,
            scheduler=scheduler,
            executor=executor,
            retry_errors=retry_errors or None,
            progress=progress,
            timeout=timeout,
            max_points=max_points,
            oversubscribe=oversubscribe or None,
        )
    except KeyboardInterrupt:
        info(f"interrupted: finished points are kept in {target}; run the same command to resume")
        raise typer.Exit(130) from None
    write_run_json(
        Path(target).parent,
        "sweep run",
        {
            "config": str(config),
            "store": str(target),
            "function": cfg.function,
            "executor": summary.executor,
            "workers": workers,
            "scheduler": scheduler,
            "max_points": max_points,
            "oversubscribe": oversubscribe,
            "grid": cfg.grid.to_dict(),
        },
        name=Path(target).stem,
    )
    out = summary.summary()
    if json_out:
        echo_json(out)
    else:
        for key, value in out.items():
            typer.echo(
                f"{key:12s} {value:.4g}" if isinstance(value, float) else f"{key:12s} {value}"
            )
    failed = summary.counts.get("error", 0)
    if failed:
        info(f"{failed} point(s) raised; see the error column (ipmc sweep export {target} --csv …)")


def status(
    store: Path = typer.Argument(..., help="Result store (SQLite) of a sweep."),
    json_out: bool = typer.Option(False, "--json", help="Print as JSON."),
) -> None:
    """How far a sweep got: points stored per status, compute time, function."""
    from ipmc.sweep import store_info

    info_ = store_info(store)
    if json_out:
        echo_json(info_)
        return
    total = info_["grid_points"]
    done = info_["n_points"]
    typer.echo(f"store        {info_['store']}")
    typer.echo(f"function     {info_['function']}")
    typer.echo(f"parameters   {', '.join(info_['parameters'])}")
    typer.echo(f"points       {done}" + (f" of {total} in the last grid" if total else ""))
    for key, n in info_["counts"].items():
        typer.echo(f"  {key:10s} {n}")
    typer.echo(f"compute_s    {info_['compute_s']:.4g}")
    typer.echo(f"created_utc  {info_['created_utc']}")
    typer.echo(f"last_utc     {info_['last_finished_utc']}")


def export(
    store: Path = typer.Argument(..., help="Result store (SQLite) of a sweep."),
    csv: Path | None = typer.Option(None, "--csv", help="Write the tidy table here (CSV)."),
    parquet: Path | None = typer.Option(
        None, "--parquet", help="Write the tidy table here (Parquet, needs pyarrow)."
    ),
    traceback: bool = typer.Option(False, "--traceback", help="Include the traceback column."),
    salvage: bool = typer.Option(
        False, "--salvage", help="Export the rows still readable from a damaged store."
    ),
) -> None:
    """Export the results as one tidy table (one row per point); the store is only read."""
    from ipmc.sweep import load_results
    from ipmc.sweep.store import _write_table

    if csv is None and parquet is None:
        raise typer.BadParameter("give --csv OUT and/or --parquet OUT")
    # read once (read-only), fail on a bad store before writing anything
    df = load_results(store, traceback=traceback, salvage=salvage)
    if salvage:
        info(f"salvaged {len(df)} readable point(s) from {store}")
    if csv is not None:
        _write_table(df, csv, "csv")
        info(f"wrote {csv}")
    if parquet is not None:
        _write_table(df, parquet, "parquet")
        info(f"wrote {parquet}")


def _warnings_as_lines() -> None:
    """Show Python warnings (e.g. workers capped at the CPU count) as one 'warning:' line."""
    import warnings

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        typer.echo(f"warning: {message}", err=True)  # one line, never wrapped

    warnings.showwarning = show
