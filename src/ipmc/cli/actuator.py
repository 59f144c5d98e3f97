"""``ipmc actuator …``: step responses of the linear actuator (chapter §8.2.2)."""

from __future__ import annotations

from pathlib import Path

import typer

from ipmc.cli._common import (
    check_finite_options,
    check_outputs,
    check_record_every,
    echo_json,
    echo_summary,
    write_outputs,
)


def register(app: typer.Typer) -> None:
    group = typer.Typer(help="The IPMC linear actuator (chapter §8.2).", no_args_is_help=True)
    group.command("step")(step)
    group.command("ions")(ions)
    from ipmc.cli.actuator_identify import identify_film  # issue 13: a measured film

    group.command("identify")(identify_film)
    app.add_typer(group, name="actuator")


def step(
    ion: str = typer.Option("Na", help="Counterion: Na, Cs, TEA, or a registered one."),
    voltage: float = typer.Option(2.5, help="Step voltage [V], |v| ≤ 3.0 V."),
    load: float = typer.Option(0.0, help="Load [N], positive resisting contraction."),
    parallel: int = typer.Option(1, "--parallel", help="Units in parallel (force ×n), 1–10⁴."),
    series: int = typer.Option(1, "--series", help="Units in series (displacement ×n), 1–10⁴."),
    duration: float = typer.Option(5.0, help="Simulated time [s]."),
    dt: float = typer.Option(1e-3, help="Sample time [s]."),
    clip: bool = typer.Option(False, help="Clip the voltage at the electrolysis limit."),
    record_every: int | None = typer.Option(
        None,
        "--record-every",
        help="Keep every N-th sample of the time series (N ≥ 1; default: every sample up to "
        "2·10⁶ rows, then every 2nd, 4th, …). The summary is computed at the full rate.",
    ),
    allow_extreme: bool = typer.Option(
        False, "--allow-extreme", help="Accept more than 10⁴ units in series or parallel."
    ),
    plot: Path | None = typer.Option(None, help="Write a PNG plot here (.png/.pdf/.svg)."),
    csv: Path | None = typer.Option(None, help="Write the time series here (.csv)."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Step response: displacement, force and current for a voltage step."""
    check_finite_options(voltage=voltage, load=load, duration=duration, dt=dt)
    check_outputs(csv=csv, plot=plot)
    check_record_every(record_every)
    from ipmc.actuator import LinearActuator

    act = LinearActuator(ion=ion, n_parallel=parallel, n_series=series, allow_extreme=allow_extreme)
    res = act.step(
        voltage=voltage,
        load=load,
        duration=duration,
        dt=dt,
        clip=clip,
        record_every=record_every,
    )
    params = {
        "ion": ion,
        "voltage_v": voltage,
        "load_n": load,
        "n_parallel": parallel,
        "n_series": series,
        "duration_s": duration,
        "dt_s": dt,
        "clip": clip,
        "record_every": res.record_every,
        "allow_extreme": allow_extreme,
    }

    def figure():
        ax = res.plot()
        ax[0].set_title(f"{ion}, {voltage:g} V step, load {load:g} N")
        return ax[0].figure

    write_outputs("actuator step", params, csv=csv, table=res.to_pandas, plot=plot, figure=figure)
    summary = res.summary()
    if json_out:
        echo_json(summary)
    else:
        echo_summary(summary, width=24)


def ions(
    physics: bool = typer.Option(
        False,
        "--physics",
        help="Also build each tabulated ion from film physics (Chen-Tan PNP model) and list "
        "both routes side by side (2.5 V step, 20 s).",
    ),
) -> None:
    """List the known counterions with their parameters."""
    from ipmc.actuator import available_ions, get_ion

    for name in available_ions():
        m = get_ion(name)
        typer.echo(
            f"{name:6s} {m.label:6s} time_scale={m.time_scale} gain={m.gain} "
            f"decay_free_fraction={m.decay_free_fraction} R_s={m.circuit.R_s:g} ohm"
        )
    if physics:
        _ions_physics()


def _ions_physics() -> None:
    """Estimated (design.md §3) and physics routes per ion: 2.5 V step of one unit, 20 s."""
    from ipmc.actuator import IonModel, LinearActuator, available_ions
    from ipmc.actuator.physics import FilmPhysics, physics_ions

    typer.echo("")
    typer.echo(
        f"{'ion':5s} {'route':9s} {'D [m2/s]':>9s} {'rise [s]':>8s} {'peak [mm]':>9s} "
        f"{'t_peak [s]':>10s} {'decay':>6s} {'i_peak [A]':>10s} {'i_10ms [A]':>10s} "
        f"{'power [mW]':>10s}"
    )
    for name in physics_ions():
        params = FilmPhysics.for_ion(name)
        routes = [("physics", IonModel.from_physics(params), f"{params.diffusivity_m2_s:9.2e}")]
        if name in available_ions():
            routes.insert(0, ("estimate", name, f"{'':9s}"))
        for route, ion, dcol in routes:
            res = LinearActuator(ion=ion).step(2.5, duration=20.0, dt=2e-3)
            s = res.summary()
            i10 = float(res.current[5])  # 10 ms: after the spike through the geometric C1
            typer.echo(
                f"{name:5s} {route:9s} {dcol} {s['rise_time_s']:8.3f} "
                f"{s['peak_displacement_m'] * 1e3:9.3f} {s['time_to_peak_s']:10.2f} "
                f"{s['decay_fraction']:6.3f} {s['peak_current_a']:10.3f} {i10:10.3f} "
                f"{s['mean_power_w'] * 1e3:10.2f}"
            )
