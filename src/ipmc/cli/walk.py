"""``ipmc walk …``: the IPMC-driven compass-gait walker (chapter §8.4)."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from ipmc.cli._common import (
    check_finite_options,
    check_outputs,
    echo_json,
    echo_summary,
    parse_key_values,
    write_outputs,
)
from ipmc.errors import ParameterError

PRESETS = ("chapter", "chapter-experimental", "goswami")


def register(app: typer.Typer) -> None:
    app.command("walk")(walk)


def parse_drive(spec: str):
    """``square:period=0.44,amplitude=2.5`` | ``switched:angle=0,amplitude=2.5`` | ``passive``."""
    from ipmc.walker import Passive, SquareWave, StanceAngleSwitch

    kind, _, rest = spec.partition(":")
    kind = kind.strip().lower()
    kw = parse_key_values(rest, "--drive")
    allowed = {
        "square": ("period", "amplitude", "duty", "bias", "phase"),
        "switched": ("angle", "amplitude"),
        "passive": (),
    }
    if kind not in allowed:
        raise ParameterError(f"--drive must start with square, switched or passive, got {kind!r}")
    bad = [k for k in kw if k not in allowed[kind]]
    if bad:
        raise ParameterError(
            f"unknown {kind} drive option(s) {', '.join(bad)}; allowed: {', '.join(allowed[kind]) or 'none'}"
        )
    if kind == "square":
        kw.setdefault("period", 0.44)
        kw.setdefault("amplitude", 2.5)
        return SquareWave(**kw)
    if kind == "switched":
        return StanceAngleSwitch(**kw)
    return Passive()


def walk(
    preset: str = typer.Option("chapter", help="Walker: chapter, chapter-experimental or goswami."),
    slope_deg: float | None = typer.Option(
        None, "--slope-deg", help="Ground slope [deg] (preset's by default)."
    ),
    drive: str = typer.Option(
        "square:period=0.44,amplitude=2.5",
        help="square:period=S,amplitude=V[,duty=,bias=,phase=] | switched:angle=RAD,amplitude=V "
        "| passive (each key at most once)",
    ),
    ion: str = typer.Option(
        "Na", help="Counterion of the actuator: Na, Cs, TEA or a registered one."
    ),
    parallel: int = typer.Option(4, "--parallel", help="Units in parallel, 1–10⁴."),
    series: int = typer.Option(3, "--series", help="Units in series, 1–10⁴."),
    coupling: str = typer.Option("full", help="Actuator coupling: full or impedance."),
    steps: int = typer.Option(
        20,
        help="Heel strikes to simulate. speed_m_per_s (distance / time), electrical_power_w "
        "(∫ v·i dt / time) and mechanical_power_w (net actuator work / time) average the "
        "steps after the first half of them, with or without --find-gait.",
    ),
    find_gait_: bool = typer.Option(
        False,
        "--find-gait",
        help="Also find the periodic gait: adds gait_speed_m_per_s (step length / step "
        "period), gait_electrical_power_w (electrical energy per step / step period, on the "
        "exact gait with the actuator circuit settled), gait_mechanical_power_w (actuator "
        "work per step / step period) and the eigenvalues. The plain keys speed_m_per_s, "
        "electrical_power_w (v·i) and mechanical_power_w (actuator work / time) always "
        "average the simulated walk over its second half.",
    ),
    from_gait: bool = typer.Option(
        False, "--from-gait", help="Start the simulation on the gait (implies --find-gait)."
    ),
    allow_extreme: bool = typer.Option(
        False,
        "--allow-extreme",
        help="Accept physically extreme values (more than 10⁴ units, masses far from the presets).",
    ),
    plot: Path | None = typer.Option(
        None, help="Write a PNG plot of angles and voltage here (.png/.pdf/.svg)."
    ),
    csv: Path | None = typer.Option(
        None, help="Write the time series here (.csv; the step table beside it as *_steps.csv)."
    ),
    animate: Path | None = typer.Option(None, help="Write an animated GIF here (.gif)."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    params_file: Path | None = typer.Option(
        None,
        "--params",
        help="Design file (TOML, ipmc.walker.WalkerDesign): walker [SI] and actuator units; "
        "replaces --preset, --parallel and --series.",
    ),
    mission: Path | None = typer.Option(
        None,
        help="Mission file (TOML): walk while the actuator is redoped "
        "(ipmc.doping.simulate_mission); prints the mission summary.",
    ),
) -> None:
    """Simulate the walker (and optionally find its gait): one call of ipmc.walker.walk_study.

    Plain keys average the simulated walk over its second half; gait_* keys are the
    periodic gait's (per step or per step period). Deprecated keys (kept one release) are
    named under deprecated_keys.
    """
    check_finite_options(slope_deg=slope_deg)
    check_outputs(csv=csv, plot=plot, animate=animate)
    if mission is not None:
        _mission(mission, params_file, csv, plot, json_out)
        return
    key = preset.lower().replace("_", "-")
    if key not in PRESETS:
        raise ParameterError(f"--preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    drv = parse_drive(drive)
    import dataclasses

    from ipmc.walker import WalkerParams, walk_study

    factory = {
        "chapter": WalkerParams.chapter,
        "chapter-experimental": WalkerParams.chapter_experimental,
        "goswami": WalkerParams.goswami,
    }[key]
    params = factory() if slope_deg is None else factory(slope=math.radians(slope_deg))
    if params_file is not None:
        from ipmc.walker import WalkerDesign

        design = WalkerDesign.from_file(params_file)
        params, parallel, series, key = design.params, design.n_parallel, design.n_series, "file"
        if slope_deg is not None:
            params = dataclasses.replace(params, slope=math.radians(slope_deg))
    if allow_extreme and "allow_extreme" in {f.name for f in dataclasses.fields(params)}:
        params = dataclasses.replace(params, allow_extreme=True)
    act = None
    if params.r_hip != 0.0:  # a walker without a hip actuator needs no actuator model
        from ipmc.actuator import LinearActuator

        act = LinearActuator(
            ion=ion, n_parallel=parallel, n_series=series, allow_extreme=allow_extreme
        )
    record = {
        "preset": key,
        "slope_deg": math.degrees(params.slope),
        "drive": drive,
        "ion": ion,
        "n_parallel": parallel,
        "n_series": series,
        "coupling": coupling,
        "steps": steps,
        "from_gait": from_gait,
        "allow_extreme": allow_extreme,
    }
    study = walk_study(
        params,
        act,
        drv,
        n_steps=steps,
        coupling=coupling,
        find_gait=find_gait_,
        from_gait=from_gait,
    )
    res = study.walk

    def figure():
        return res.plot()[0].figure

    def animation(path: Path) -> None:
        from ipmc.walker.animate import animate_walk

        animate_walk(res, path)

    write_outputs(
        "walk",
        record,
        csv=csv,
        table=res.to_pandas,
        extra_csv={"_steps": lambda: res.steps},
        plot=plot,
        figure=figure,
        animate=animate,
        animation=animation,
    )
    out = study.summary()
    if json_out:
        echo_json(out)
    else:
        echo_summary(out)


def _mission(path: Path, params_file: Path | None, csv, plot, json_out: bool) -> None:
    """``ipmc walk --mission``: one call of ipmc.doping.simulate_mission."""
    from ipmc.doping import load_mission, simulate_mission
    from ipmc.walker import WalkerDesign

    kw = load_mission(path)
    if params_file is not None:
        kw["design"] = WalkerDesign.from_file(params_file)
    res = simulate_mission(**kw)
    record = {"mission": str(path), "params": str(params_file) if params_file else None}
    write_outputs(
        "walk --mission",
        record,
        csv=csv,
        table=res.to_pandas,
        plot=plot,
        figure=lambda: res.plot()[0].figure,
    )
    out = res.summary()
    if json_out:
        echo_json(out)
    else:
        echo_summary(out)
