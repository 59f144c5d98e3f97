"""``ipmc servo``: LQ servo position control of the actuator (chapter §8.3.4)."""

from __future__ import annotations

import warnings
from pathlib import Path

import typer

from ipmc.cli._common import (
    check_finite_options,
    check_outputs,
    check_record_every,
    echo_json,
    echo_summary,
    info,
    write_outputs,
)
from ipmc.errors import ParameterError


def register(app: typer.Typer) -> None:
    app.command("servo")(servo)


def servo(
    ion: str = typer.Option("Na", help="Counterion: Na, Cs, TEA, or a registered one."),
    reference: str = typer.Option(
        "step:0.002",
        help="Reference contraction in m: step:AMPLITUDE(:DELAY), "
        "square:AMPLITUDE:PERIOD(:OFFSET), sine:AMPLITUDE:PERIOD(:OFFSET) or csv:PATH "
        "(columns time_s, reference_m); SI units (m, s).",
    ),
    duration: float = typer.Option(20.0, help="Simulated time in s."),
    dt: float = typer.Option(1e-3, help="Controller sample time in s."),
    series: int = typer.Option(1, "--series", help="Units in series (stroke ×n), 1–10⁴."),
    observer: str = typer.Option("kalman", help="Observer: kalman or poles."),
    gain_mismatch: float = typer.Option(
        1.0, help="True plant gain / design model gain (e.g. 0.8 for −20 %)."
    ),
    slow_mode_fraction: float = typer.Option(
        0.0, help="Unmodelled slow mode of the true plant: relaxation fraction α in [0, 0.9]."
    ),
    slow_mode_tau: float = typer.Option(
        20.0, "--slow-mode-tau-s", help="Time constant of the slow mode in s."
    ),
    noise: float = typer.Option(
        0.0, "--noise-m", help="Measurement noise standard deviation in m."
    ),
    seed: int = typer.Option(0, help="Seed of the measurement noise."),
    anti_windup: bool = typer.Option(True, help="Conditional integration while saturated."),
    record_every: int | None = typer.Option(
        None,
        "--record-every",
        help="Keep every N-th controller sample of the time series (N ≥ 1; default: every "
        "sample up to 2·10⁶ rows, then every 2nd, 4th, …). The summary is computed at the "
        "full rate.",
    ),
    allow_extreme: bool = typer.Option(
        False, "--allow-extreme", help="Accept more than 10⁴ units in series."
    ),
    plot: Path | None = typer.Option(None, help="Write a PNG plot here (.png/.pdf/.svg)."),
    csv: Path | None = typer.Option(None, help="Write the time series here (.csv)."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Closed-loop position control: LQ servo with observer, saturation at 3 V.

    One call of ipmc.servo.servo_study; prints the design's and the run's summary
    (mean_power_w: electrical power v·i averaged over the whole run; energy_j its integral).
    """
    check_finite_options(
        duration=duration,
        dt=dt,
        gain_mismatch=gain_mismatch,
        slow_mode_fraction=slow_mode_fraction,
        slow_mode_tau_s=slow_mode_tau,
        noise_m=noise,
    )
    check_reference(reference)
    check_record_every(record_every)
    check_outputs(csv=csv, plot=plot)
    from ipmc.actuator import LinearActuator
    from ipmc.servo import UnreachableReferenceWarning, servo_study

    act = LinearActuator(ion=ion, n_series=series, allow_extreme=allow_extreme)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UnreachableReferenceWarning)
        study = servo_study(
            act,
            reference,
            duration,
            dt=dt,
            observer=observer,
            gain_mismatch=gain_mismatch,
            slow_mode_fraction=slow_mode_fraction,
            slow_mode_time_constant=slow_mode_tau,
            noise=noise,
            seed=seed,
            anti_windup=anti_windup,
            record_every=record_every,
        )
    for w in caught:
        if issubclass(w.category, UnreachableReferenceWarning):
            info(f"[yellow]warning:[/yellow] {w.message}")
    params = {
        "ion": ion,
        "reference": reference,
        "duration_s": duration,
        "dt_s": dt,
        "n_series": series,
        "observer": observer,
        "gain_mismatch": gain_mismatch,
        "slow_mode_fraction": slow_mode_fraction,
        "slow_mode_tau_s": slow_mode_tau,
        "noise_m": noise,
        "anti_windup": anti_windup,
        "record_every": study.result.record_every,
        "allow_extreme": allow_extreme,
    }

    def figure():
        ax = study.plot()
        ax[0].set_title(f"{ion}, LQ servo, reference {reference}")
        return ax[0].figure

    write_outputs(
        "servo", params, seed=seed, csv=csv, table=study.to_pandas, plot=plot, figure=figure
    )
    summary = study.summary()
    if json_out:
        echo_json(summary)
    else:
        echo_summary(summary, width=28)


def check_reference(reference: str) -> None:
    """Refuse NaN/inf numbers and ``key=value`` forms in a ``--reference`` string up front.

    The grammar is positional (``square:A:PERIOD[:OFFSET]``), so a key can never be given
    twice; a ``key=value`` item is a mistake and is named as such.
    """
    kind, _, rest = reference.strip().partition(":")
    if kind.lower() == "csv" or not rest:
        return
    for item in rest.split(":"):
        if "=" in item:
            raise ParameterError(
                f"--reference {reference!r}: the fields are positional "
                f"(e.g. square:0.002:4.0), not key=value ({item!r})"
            )
        try:
            value = float(item)
        except ValueError:
            continue  # Reference.parse names the bad field
        if value != value or value in (float("inf"), float("-inf")):
            raise ParameterError(
                f"--reference {reference!r}: every number must be finite, got {item!r}"
            )
