"""``ipmc reproduce``: every chapter figure the model can produce, with a report."""

from __future__ import annotations

from pathlib import Path

import typer

from ipmc.cli._common import (
    check_output_dir,
    info,
    resolve_workers,
    split_ids,
    stderr_is_terminal,
    write_run_json,
)
from ipmc.errors import ParameterError


def register(app: typer.Typer) -> None:
    app.command("reproduce")(reproduce)


def reproduce(
    quick: bool = typer.Option(
        False, "--quick", help="Coarser sweeps, shorter horizons (≤ 3 min)."
    ),
    out: Path = typer.Option(
        Path("ipmc-out"),
        "--out",
        help="Output folder. A folder holding an earlier run is merged into: the figures "
        "asked for are recomputed, report.html and summary.json list every figure present.",
    ),
    only: list[str] | None = typer.Option(
        None, "--only", help="Figure id(s) to produce: --only fig8_04,fig8_06 or repeated."
    ),
    workers: int | None = typer.Option(
        None, "--workers", help="Worker processes for sweeps (≥ 1, at most the CPU count)."
    ),
    oversubscribe: bool = typer.Option(
        False, "--oversubscribe", help="Allow --workers above the CPU count."
    ),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Dask scheduler address."),
    seed: int = typer.Option(0, "--seed", help="Seed for synthetic data and noise."),
    warm: bool = typer.Option(
        True, "--warmup/--no-warmup", help="Compile the numba kernels first (ipmc warmup)."
    ),
    ion_model: str = typer.Option(
        "estimated",
        "--ion-model",
        help="Counterion models of the per-ion figures (Figs 8.6, 8.17, 8.21, 8.23, the "
        "designed walker, the mission): 'estimated' (ions.toml) or 'physics' "
        "(IonModel.from_physics, written to OUT/ions/). Each figure's record says which.",
    ),
) -> None:
    """Reproduce the chapter's results into OUT: <fig>.png/.csv, summary.json, report.html."""
    workers = resolve_workers(workers, oversubscribe=oversubscribe)
    from ipmc.actuator.physics.source import ION_MODELS, IonSource

    if ion_model not in ION_MODELS:
        raise ParameterError(
            f"--ion-model must be one of {', '.join(ION_MODELS)}, got {ion_model!r}"
        )
    check_output_dir(out)
    ids = split_ids(only)
    from ipmc.figures import load_all
    from ipmc.figures.registry import FigureContext, load_records, run_figures, select

    load_all()
    specs = select(ids)  # unknown ids fail here, before any work
    out.mkdir(parents=True, exist_ok=True)
    if warm:
        from ipmc.cli.warmup import print_progress, warmup

        res = warmup(print_progress, workers=workers)
        for name, message in res.failed.items():
            info(f"[yellow]warning:[/yellow] warm-up task {name} failed: {message}")
    from ipmc.figures.report import write_report, write_summary

    ions = IonSource.physics(out / "ions") if ion_model == "physics" else IonSource()
    ctx = FigureContext(
        out_dir=out, quick=quick, workers=workers, scheduler=scheduler, seed=seed, ions=ions
    )
    width = max(6, *(len(s.id) for s in specs))
    info(f"{'figure':{width}s}  {'verdict':26s} {'time':>8s}")
    from rich.progress import Progress

    with Progress(transient=True, disable=not stderr_is_terminal()) as progress:
        task = progress.add_task("figures", total=len(specs))

        def done(rec):
            progress.advance(task)
            status = rec.verdict if rec.ok else "FAILED"
            info(f"{rec.id:{width}s}  {status:26s} {rec.seconds:6.1f} s")
            if not rec.ok:
                info(f"{'':{width}s}  [red]{rec.error.splitlines()[0]}[/red]")

        fresh = run_figures(ctx, [s.id for s in specs], on_done=done)
    records = load_records(out, fresh)
    write_summary(out, records, quick=quick, ion_model=ion_model)
    report = write_report(out, records, quick=quick, ion_model=ion_model)
    write_run_json(
        out,
        "reproduce",
        {
            "quick": quick,
            "only": ids,
            "workers": workers,
            "scheduler": scheduler,
            "ion_model": ion_model,
            "ion_files": ions.summary()["files"],
            "recomputed": [r.id for r in fresh],
            "figures_in_report": [r.id for r in records],
        },
        seed=seed,
    )
    failed = [r.id for r in fresh if not r.ok]
    kept = len(records) - len(fresh)
    info(f"wrote {report}" + (f" ({kept} earlier figure(s) kept)" if kept else ""))
    if failed:
        info(f"[red]failed figures: {', '.join(failed)}[/red]")
        raise typer.Exit(1)
