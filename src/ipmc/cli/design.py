"""``ipmc design walker …``: search walker designs on which doping is effective (§8.4.3)."""

from __future__ import annotations

from pathlib import Path

import typer

from ipmc.cli._common import echo_json, info, save_plot, use_agg, write_run_json
from ipmc.errors import ParameterError


def register(app: typer.Typer) -> None:
    group = typer.Typer(
        help="Design robots for a purpose (issue 16: walkers for the doping effect).",
        no_args_is_help=True,
    )
    group.command("walker")(walker)
    app.add_typer(group, name="design")


def walker(
    objective: str = typer.Option(
        "doping",
        help="doping: max shared stable band [Hz] s.t. first ion faster ≥ 90 % and more "
        "power; range: max speed range of the second ion s.t. wider and at lower power.",
    ),
    bounds: Path | None = typer.Option(
        None, help="TOML file with [bounds] name = [low, high] (SI); default 0.2–5× chapter."
    ),
    budget: int = typer.Option(600, help="Maximum candidate evaluations."),
    popsize: int = typer.Option(8, help="Population size per design variable (scipy)."),
    seed: int = typer.Option(20261212, help="Seed of the optimiser."),
    ions: str = typer.Option("Na,Cs", help="First and second counterion, comma-separated."),
    workers: int | None = typer.Option(None, min=1, help="Worker processes."),
    scheduler: str | None = typer.Option(None, help="Dask scheduler address (tcp://…)."),
    executor: str | None = typer.Option(None, help="processes, serial or dask."),
    store: Path = typer.Option(
        Path("design.sqlite"), help="SQLite store of the candidates (resume: run again)."
    ),
    out: Path = typer.Option(Path("design.toml"), help="Write the best design here (TOML)."),
    csv: Path | None = typer.Option(None, help="Write every candidate evaluated here (CSV)."),
    plot: Path | None = typer.Option(None, help="Write the best merit vs evaluations (PNG)."),
    progress: bool = typer.Option(False, help="Show a progress bar per generation."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Search walker designs (differential evolution over the sweep engine)."""
    from ipmc.walker.design import design_for_doping, load_bounds

    ion_list = tuple(i.strip() for i in ions.split(",") if i.strip())
    if len(ion_list) != 2:
        raise ParameterError(f"--ions must name two counterions, got {ions!r}")
    b = load_bounds(bounds) if bounds is not None else None
    res = design_for_doping(
        b,
        objective=objective,
        budget=budget,
        popsize=popsize,
        seed=seed,
        ions=ion_list,
        executor=executor,
        workers=workers,
        scheduler=scheduler,
        store=store,
        progress=progress,
    )
    res.best.to_file(out)
    record = {
        "objective": objective,
        "bounds": str(bounds) if bounds else None,
        "budget": budget,
        "popsize": popsize,
        "ions": ions,
        "store": str(store),
    }
    write_run_json(out.parent, "design walker", record, seed=seed, name=out.stem)
    info(f"wrote {out}")
    if csv is not None:
        csv.parent.mkdir(parents=True, exist_ok=True)
        res.to_pandas().to_csv(csv, index=False)
    if plot is not None:
        use_agg()
        save_plot(res.plot().figure, plot)
    s = res.summary()
    if json_out:
        echo_json(s)
    else:
        best = s.pop("best")
        for k, v in {
            **s,
            **{k: v for k, v in best.items() if k not in ("scores", "provenance")},
            **best["scores"],
        }.items():
            typer.echo(f"{k:32s} {v:.6g}" if isinstance(v, float) else f"{k:32s} {v}")
