"""``ipmc dope …``: redoping a film (chapter §8.6) and planning the doping for a mission."""

from __future__ import annotations

from pathlib import Path

import typer

from ipmc.cli._common import (
    check_finite_options,
    check_outputs,
    check_record_every,
    echo_json,
    write_outputs,
    write_run_json,
)


def register(app: typer.Typer) -> None:
    group = typer.Typer(
        help="Counterion exchange with exercise and doping plans (chapter §8.6).",
        no_args_is_help=True,
    )
    group.command("simulate")(simulate)
    group.command("plan")(plan)
    app.add_typer(group, name="dope")


def simulate(
    film: str = typer.Option("TEA", help="Initial counterion of the film (Na, Cs, TEA, …)."),
    bath: str = typer.Option("Na", help="Counterion of the bath."),
    minutes: float = typer.Option(180.0, help="Time in the bath [min]."),
    exercise: float = typer.Option(
        0.0, help="Exercise intensity u (0 still, 1 = the chapter's ±1 V, 0.5 s drive)."
    ),
    model: str = typer.Option("first_order", help="Exchange model: first_order or diffusion."),
    concentration: float | None = typer.Option(
        None, "--concentration-mol-per-m3", help="Bath concentration [mol/m³] (default 500)."
    ),
    voltage: float = typer.Option(2.0, help="Measurement step voltage [V] (§8.6.1: 2.0 V)."),
    record_every: int | None = typer.Option(
        None,
        "--record-every",
        help="Keep every N-th composition sample (N ≥ 1; the bath's end always kept; default: "
        "every sample up to 2·10⁶ rows, then every 2nd, 4th, …).",
    ),
    csv: Path | None = typer.Option(None, help="Write the composition history here (CSV)."),
    plot: Path | None = typer.Option(None, help="Write a PNG of the fractions here."),
    json_out: bool = typer.Option(False, "--json", help="Print the results as JSON."),
) -> None:
    """Composition and 2.0 V step peak current of a film in a bath, still or exercised.

    One call of ipmc.doping.redoping_study; the rows are the chapter's measurement times
    (0, 10, 30, 60, 120, 180 min) within the bath and its end.
    """
    check_finite_options(
        minutes=minutes,
        exercise=exercise,
        concentration_mol_per_m3=concentration,
        voltage=voltage,
    )
    check_record_every(record_every)
    check_outputs(csv=csv, plot=plot)
    from ipmc._validate import check_positive
    from ipmc.doping import redoping_study

    check_positive("minutes", minutes, "min")
    study = redoping_study(
        film,
        bath,
        60.0 * minutes,
        exercise=exercise,
        model=model,
        concentration=concentration,
        voltage=voltage,
        record_every=record_every,
    )
    params = study.parameters

    def figure():
        ax = study.plot()
        ax.set_title(f"{film} film in a {bath} bath, u = {exercise:g}")
        return ax.figure

    write_outputs("dope simulate", params, csv=csv, table=study.to_pandas, plot=plot, figure=figure)
    if json_out:
        echo_json(study.summary())
        return
    header = ["time_min", *[f"x_{i}" for i in study.result.ions], "peak_current_a"]
    typer.echo("  ".join(f"{h:>14s}" for h in header))
    for row in study.rows:
        typer.echo("  ".join(f"{row[h]:14.6g}" for h in header))


def plan(
    mission: Path = typer.Argument(..., help="Mission file (TOML), see docs/doping.md."),
    json_out: bool = typer.Option(False, "--json", help="Print the plan as JSON."),
) -> None:
    """Choose per-actuator compositions and an exercise schedule for a mission."""
    from ipmc.doping.planner import load_mission_file, plan_doping

    spec = load_mission_file(mission)
    result = plan_doping(**spec)
    out = result.to_dict()
    write_run_json(mission.parent, "dope plan", {"mission": str(mission)}, name=mission.stem)
    if json_out:
        echo_json(out)
        return
    typer.echo(result.report())
