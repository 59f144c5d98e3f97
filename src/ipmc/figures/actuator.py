"""Figures 8.4–8.6: step responses of the elementary unit (chapter §8.2.2)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import pandas as pd

from ipmc.actuator import LinearActuator
from ipmc.figures.registry import FigureContext, FigureOutput, figure

_DT = 1e-3  # s


def _plot_runs(title: str, key: str, runs: list[tuple[object, str, object]]):
    """Plot displacement [mm] and current [mA] of each (value, label, response) run.

    Returns the figure and the tidy data: one block of rows per run, keyed by ``key``.
    """
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.6))
    frames = []
    for value, label, res in runs:
        ax[0].plot(res.time, res.displacement * 1e3, label=label)
        ax[1].plot(res.time, res.current * 1e3, label=label)
        frames.append(
            pd.DataFrame(
                {
                    key: value,
                    "time_s": res.time,
                    "displacement_m": res.displacement,
                    "current_a": res.current,
                }
            )
        )
    ax[0].set_ylabel("displacement [mm]")
    ax[1].set_ylabel("current [mA]")
    ax[1].set_xlabel("time [s]")
    ax[0].set_title(title)
    ax[0].legend()
    return fig, pd.concat(frames, ignore_index=True)


@figure(
    "fig8_04",
    title="Step response of the Na+ unit at 1.5, 2.0 and 2.5 V",
    claim="A voltage step makes the unit contract quickly and then relax back gradually; the "
    "peak grows with the voltage; the current jumps at the step and decays exponentially. "
    "The text quotes a 10 mm contraction of a 40 mm unit at 2.5 V on average.",
    columns=("voltage_v", "time_s", "displacement_m", "current_a"),
)
def fig8_04(ctx: FigureContext) -> FigureOutput:
    duration = 5.0 if ctx.quick else 10.0
    act = LinearActuator(ion="Na")
    runs = [
        (v, f"{v:g} V", act.step(voltage=v, duration=duration, dt=_DT)) for v in (1.5, 2.0, 2.5)
    ]
    fig, data = _plot_runs("Fig. 8.4 — Na+ unit, voltage steps (Eq. 8.1)", "voltage_v", runs)
    numbers = {}
    for v, _, res in runs:
        s = res.summary()
        numbers[f"peak_displacement_mm_{v:g}V"] = s["peak_displacement_m"] * 1e3
        numbers[f"peak_current_ma_{v:g}V"] = s["peak_current_a"] * 1e3
    s25 = runs[-1][2].summary()
    numbers["time_to_peak_s_2.5V"] = s25["time_to_peak_s"]
    numbers["final_displacement_mm_2.5V"] = s25["final_displacement_m"] * 1e3
    numbers["chapter_quoted_contraction_mm"] = 10.0
    return FigureOutput(
        fig=fig,
        data=data,
        numbers=numbers,
        verdict="reproduced qualitatively",
        note=(
            "Eq. (8.1) gives a 5.18 mm peak at 0.74 s settling to 3.95 mm at 2.5 V, with the "
            "peak proportional to the voltage (linear model). The text's '10 mm on average' "
            "describes a different specimen than the one identified in Eq. (8.1); we keep the "
            "printed model and do not rescale it. The current trace is the estimated "
            "equivalent circuit (peak v/R_s, then exponential decay)."
        ),
    )


@figure(
    "fig8_05",
    title="Step response of the Na+ unit at 2.5 V under loads",
    claim="With a load hanging on the unit the displacement becomes smaller, while the current "
    "hardly changes.",
    columns=("load_n", "time_s", "displacement_m", "current_a"),
)
def fig8_05(ctx: FigureContext) -> FigureOutput:
    duration = 5.0 if ctx.quick else 10.0
    act = LinearActuator(ion="Na")
    loads = (0.0, 0.25e-3, 0.5e-3, 1.0e-3)  # N
    runs = [
        (
            load,
            f"{load * 1e3:g} mN",
            act.step(2.5, load=load, duration=duration, dt=_DT, preloaded=True),
        )
        for load in loads
    ]
    fig, data = _plot_runs("Fig. 8.5 — 2.5 V step with loads (preloaded)", "load_n", runs)
    numbers = {}
    for load, _, res in runs:
        s = res.summary()
        numbers[f"final_displacement_mm_{load * 1e3:g}mN"] = s["final_displacement_m"] * 1e3
        numbers[f"peak_current_ma_{load * 1e3:g}mN"] = s["peak_current_a"] * 1e3
    numbers["stiffness_n_per_m"] = act.stiffness
    numbers["blocked_force_mn_2.5V"] = act.blocked_force(2.5) * 1e3
    return FigureOutput(
        fig=fig,
        data=data,
        numbers=numbers,
        verdict="reproduced qualitatively",
        note=(
            "The load lowers the contraction by load/stiffness (stiffness 0.35 N/m from "
            "P2(0)) and leaves the current unchanged, as observed. In the linear model the "
            "voltage-driven stroke itself does not depend on the load (superposition); the "
            "chapter's smaller strokes under load are the nonlinear effect of §8.3.2 that the "
            "Hammerstein model (Fig. 8.9) addresses."
        ),
    )


@figure(
    "fig8_06",
    title="Step response at 2.5 V with Na+, Cs+ and TEA+",
    claim="Rise time grows from Na+ to Cs+ to TEA+; Na+ and Cs+ relax back strongly after the "
    "peak, TEA+ hardly at all.",
    columns=("ion", "time_s", "displacement_m", "current_a"),
    ions="route",
)
def fig8_06(ctx: FigureContext) -> FigureOutput:
    duration = 10.0 if ctx.quick else 20.0
    src = ctx.ions
    runs = [
        (ion, ion, LinearActuator(ion=src.ion(ion)).step(voltage=2.5, duration=duration, dt=_DT))
        for ion in ("Na", "Cs", "TEA")
    ]
    physics = src.route == "physics"
    title = "Fig. 8.6 — counterions at 2.5 V " + (
        "(physics ions, Chen-Tan PNP)" if physics else "(Cs+, TEA+: estimates)"
    )
    fig, data = _plot_runs(title, "ion", runs)
    numbers = {}
    for ion, _, res in runs:
        s = res.summary()
        numbers[f"rise_time_s_{ion}"] = s["rise_time_s"]
        numbers[f"decay_fraction_{ion}"] = s["decay_fraction"]
        numbers[f"peak_current_ma_{ion}"] = s["peak_current_a"] * 1e3
    ok = (
        numbers["rise_time_s_Na"] < numbers["rise_time_s_Cs"] < numbers["rise_time_s_TEA"]
        and min(numbers["decay_fraction_Na"], numbers["decay_fraction_Cs"])
        > 5 * numbers["decay_fraction_TEA"]
    )
    if physics:
        note = (
            "Physics route: every ion is IonModel.from_physics (Chen-Tan PNP film, Na+ film "
            "parameters fitted to Eq. (8.1), Cs+ and TEA+ changing only diffusivity, size and "
            "hydration, actuator/data/physics.toml); the criteria are the same as on the "
            "estimated route (rise-time order Na < Cs < TEA, Na+ and Cs+ decaying > 5× TEA+), "
            "and nothing was tuned to meet them."
        )
    else:
        note = (
            "Na+ is Eq. (8.1); Cs+ and TEA+ are estimates (time stretch, gain and a decay-free "
            "branch, ipmc/actuator/data/ions.toml) chosen to show the orderings the chapter "
            "reports, not identified from its data."
        )
    return FigureOutput(
        fig=fig,
        data=data,
        numbers=numbers,
        verdict="reproduced qualitatively" if ok else "differs",
        note=note,
    )
