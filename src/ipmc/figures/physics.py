"""Physics-route counterions against the estimated ones (issue 19, docs/physics.md)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import pandas as pd

from ipmc.actuator import IonModel, LinearActuator
from ipmc.actuator.physics import FilmPhysics, physics_ions
from ipmc.figures.registry import FigureContext, FigureOutput, figure


@figure(
    "fig_physics_ions",
    title="Counterions from film physics (Chen-Tan PNP) vs the estimated ion models",
    claim="Fig. 8.6: the rise time grows Na+ < Cs+ < TEA+; the response decays strongly after "
    "its peak for Na+ and Cs+ and hardly for TEA+. Here Na+ film parameters are fitted to "
    "Eq. (8.1); Cs+ and TEA+ change only their diffusivity, size and hydration (literature "
    "values or documented estimates).",
    columns=("ion", "route", "time_s", "displacement_m", "current_a"),
    ions="both",
)
def fig_physics_ions(ctx: FigureContext) -> FigureOutput:
    duration = 10.0 if ctx.quick else 30.0
    dt = 2e-3
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.6))
    frames, numbers = [], {}
    for k, name in enumerate(physics_ions()):
        phys = IonModel.from_physics(FilmPhysics.for_ion(name))
        for route, ion, style in (("estimate", name, "--"), ("physics", phys, "-")):
            res = LinearActuator(ion=ion).step(2.5, duration=duration, dt=dt)
            s = res.summary()
            color = f"C{k}"
            ax[0].plot(
                res.time, res.displacement * 1e3, style, color=color, label=f"{name} {route}"
            )
            ax[1].plot(res.time, res.current * 1e3, style, color=color)
            frames.append(
                pd.DataFrame(
                    {
                        "ion": name,
                        "route": route,
                        "time_s": res.time,
                        "displacement_m": res.displacement,
                        "current_a": res.current,
                    }
                )
            )
            for key in ("rise_time_s", "decay_fraction", "peak_current_a"):
                numbers[f"{key}_{name}_{route}"] = float(s[key])
            numbers[f"peak_displacement_mm_{name}_{route}"] = s["peak_displacement_m"] * 1e3
            # after the sub-millisecond spike through the geometric capacitance C1
            numbers[f"current_at_10ms_a_{name}_{route}"] = float(res.current[int(0.01 / dt)])
    ax[0].set_ylabel("displacement [mm]")
    ax[1].set_ylabel("current [mA]")
    ax[1].set_xlabel("time [s]")
    ax[0].set_title("2.5 V step: physics (solid) vs estimate (dashed)")
    ax[0].legend(fontsize=7, ncol=2)
    r = {n: numbers[f"rise_time_s_{n}_physics"] for n in physics_ions()}
    d = {n: numbers[f"decay_fraction_{n}_physics"] for n in physics_ions()}
    i = {n: numbers[f"current_at_10ms_a_{n}_physics"] for n in physics_ions()}
    numbers["physics_rise_order_na_cs_tea"] = bool(r["Na"] < r["Cs"] < r["TEA"])
    numbers["physics_decay_tea_below_1pct"] = bool(d["TEA"] < 0.01)
    numbers["physics_decay_cs_over_na"] = d["Cs"] / d["Na"] if d["Na"] else 0.0
    numbers["physics_current_10ms_order_na_cs_tea"] = bool(i["Na"] > i["Cs"] > i["TEA"])
    note = (
        f"Physics rise times Na {r['Na']:.2f} s, Cs {r['Cs']:.2f} s, TEA {r['TEA']:.2f} s "
        f"(order {'as' if numbers['physics_rise_order_na_cs_tea'] else 'NOT as'} in Fig. 8.6); "
        f"decay after the peak Na {d['Na']:.2f}, Cs {d['Cs']:.2f}, TEA {d['TEA']:.3f} (Cs decays "
        f"less than Na, the chapter says both strongly); current 10 ms after the step Na "
        f"{i['Na']:.3f} A, Cs {i['Cs']:.3f} A, TEA {i['TEA']:.3f} A (bulk resistance ∝ 1/D, "
        "Porfiri 2008); the sub-ms spike through the geometric capacitance is set by the "
        "fitted contact resistance and is the same for every ion."
    )
    return FigureOutput(
        fig=fig,
        data=pd.concat(frames, ignore_index=True),
        numbers=numbers,
        verdict="new",
        note=note,
    )
