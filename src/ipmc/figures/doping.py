"""Figure 8.23: doping progress of a still and an exercised TEA⁺ film in a Na⁺ bath (§8.6)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ipmc.actuator import LinearActuator
from ipmc.doping import bath, chapter_protocol, peak_current, simulate_redoping
from ipmc.figures._style import PALETTE, legend_outside, letter_panels, sequential
from ipmc.figures.registry import FigureContext, FigureOutput, figure

TIMES_MIN = (0, 10, 30, 60, 120, 180)
VOLTAGE = 2.0  # V, §8.6.1


@figure(
    "fig8_23",
    title="Doping progress: still vs exercised TEA+ film in a Na+ bath (2.0 V step current)",
    claim="In a Na+ bath the peak current of a TEA+ film's 2.0 V step grows with time from "
    "TEA+-like to Na+-like values; bending the film speeds this up, so that the still film at "
    "180 min matches the exercised film at 30 min.",
    ions="route",
)
def fig8_23(ctx: FigureContext) -> FigureOutput:
    duration, dt = (1.0, 2e-3) if ctx.quick else (3.0, 1e-3)
    fig, ax = plt.subplots(
        1, 3, figsize=(13.5, 4.2), gridspec_kw={"width_ratios": [1, 1, 1.25], "wspace": 0.35}
    )
    ax[1].sharey(ax[0])
    shades = sequential(len(TIMES_MIN))
    src = ctx.ions  # the exchange kinetics use ion names; only the films' models follow the route
    rows, prof_rows, numbers = [], [], {}
    runs = {}
    for exercised, u in ((False, 0.0), (True, 1.0)):
        res = simulate_redoping("TEA", "Na", chapter_protocol(exercise=u, times_min=TIMES_MIN))
        runs[exercised] = res
        panel = ax[1] if exercised else ax[0]
        for m in TIMES_MIN:
            t = res.time_at_bath_time(60.0 * m)
            act = LinearActuator(ion=src.model(res.composition_at(t)))
            step = act.step(VOLTAGE, duration=duration, dt=dt)
            peak = step.summary()["peak_current_a"]
            rows.append({"time_min": float(m), "exercised": exercised, "peak_current_a": peak})
            prof_rows.append(
                pd.DataFrame(
                    {
                        "time_min": float(m),
                        "exercised": exercised,
                        "time_s": step.time,
                        "current_a": step.current,
                    }
                )
            )
            panel.plot(
                step.time, step.current * 1e3, color=shades[TIMES_MIN.index(m)], label=f"{m} min"
            )
            key = "exercised" if exercised else "still"
            numbers[f"peak_current_a_{key}_{m}min"] = peak
            numbers[f"x_Na_{key}_{m}min"] = res.composition_at(t).get("Na", 0.0)
        panel.set_title(f"{'exercised (±1 V, 0.5 s)' if exercised else 'still'} film")
        panel.set_xlabel("time after the step [s]")
        panel.set_ylabel("current [mA]")
    # one legend for the two step-response panels, outside the data (they share colours)
    handles, labels = ax[0].get_legend_handles_labels()
    ax[0].legend(
        handles,
        labels,
        title="time in the bath (both panels)",
        ncol=6,
        loc="upper left",
        bbox_to_anchor=(0.0, -0.2),
        columnspacing=1.0,
        handlelength=1.5,
    )
    data = pd.DataFrame(rows)

    # (b) peak current against bath time: dense first-order curve, markers, diffusion model
    dense = np.linspace(0.0, 180.0, 37 if ctx.quick else 91)
    for exercised, u, color in ((False, 0.0, PALETTE[0]), (True, 1.0, PALETTE[1])):
        res = simulate_redoping("TEA", "Na", [bath(180, exercise=u)])
        ax[2].plot(
            dense,
            [
                peak_current(src.composition(res.composition_at(60 * m)), VOLTAGE, duration=0.01)
                for m in dense
            ],
            color=color,
            label=f"{'exercised' if exercised else 'still'} (first order)",
        )
        sub = data[data["exercised"] == exercised]
        ax[2].plot(
            sub["time_min"],
            sub["peak_current_a"],
            "o",
            color=color,
            label=f"{'exercised' if exercised else 'still'} (step simulated)",
        )
        dif = simulate_redoping(
            "TEA", "Na", chapter_protocol(exercise=u, times_min=TIMES_MIN), model="diffusion"
        )
        dpk = [
            peak_current(
                src.composition(dif.composition_at(dif.time_at_bath_time(60 * m))),
                VOLTAGE,
                duration=0.01,
            )
            for m in TIMES_MIN
        ]
        ax[2].plot(
            TIMES_MIN,
            dpk,
            "s--",
            color=color,
            alpha=0.6,
            mfc="none",
            label=f"{'exercised' if exercised else 'still'} (diffusion, with rinses)",
        )
        key = "exercised" if exercised else "still"
        numbers[f"diffusion_peak_current_a_{key}_180min"] = dpk[-1]
        numbers[f"diffusion_peak_current_a_{key}_30min"] = dpk[2]
    pk_tea = peak_current(src.composition("TEA"), VOLTAGE, duration=0.01)
    pk_na = peak_current(src.composition("Na"), VOLTAGE, duration=0.01)
    for level, name in ((pk_tea, "pure TEA+"), (pk_na, "pure Na+")):
        ax[2].axhline(level, color="grey", lw=0.8, ls=":")
        # labelled beyond the right edge of the axes: never on a marker or a curve
        ax[2].annotate(
            name,
            xy=(1.0, level),
            xycoords=("axes fraction", "data"),
            xytext=(4, 0),
            textcoords="offset points",
            va="center",
            fontsize=8,
            color="dimgrey",
            annotation_clip=False,
        )
    ax[2].set_xlabel("time in the Na+ bath [min]")
    ax[2].set_ylabel("peak current [A]")
    ax[2].set_title("peak current of the 2.0 V step")
    legend_outside(ax[2], "below", ncol=2)
    letter_panels(ax)
    fig.suptitle("Fig. 8.23 — redoping TEA+ → Na+, still vs exercised", y=1.02)

    still180 = numbers["peak_current_a_still_180min"]
    ex30 = numbers["peak_current_a_exercised_30min"]
    numbers["peak_current_a_TEA"] = pk_tea
    numbers["peak_current_a_Na"] = pk_na
    numbers["still180_vs_exercised30_rel_diff"] = (ex30 - still180) / still180
    d_still = numbers["diffusion_peak_current_a_still_180min"]
    d_ex = numbers["diffusion_peak_current_a_exercised_30min"]
    numbers["diffusion_still180_vs_exercised30_rel_diff"] = (d_ex - d_still) / d_still
    # the chapter's observable: the peak current climbs from TEA+-like to Na+-like values
    seq = np.array([numbers[f"peak_current_a_exercised_{m}min"] for m in TIMES_MIN])
    rises = bool(pk_na > 1.05 * pk_tea and np.all(np.diff(seq) >= 0))
    numbers["peak_current_rises_tea_to_na"] = rises
    note = (
        "First-order kinetics with γ = 5 (fixed by the chapter's 180 min ↔ 30 min datum) and "
        "k_still = 1/360 min⁻¹ (estimate): the peak current "
        f"{'rises monotonically' if rises else 'goes'} from the TEA+ "
        f"value {pk_tea:.3f} A to {numbers['peak_current_a_exercised_180min']:.3f} A "
        f"(exercised) and {still180:.3f} A (still) at 180 min, towards Na+ {pk_na:.3f} A. "
        f"The still-180/exercised-30 match ({100 * numbers['still180_vs_exercised30_rel_diff']:+.2g} %) "
        "is exact by construction of γ, not a prediction. The 1-D interdiffusion model run "
        "through the same protocol (10 min pure-water rinses before each measurement) gives "
        f"{100 * numbers['diffusion_still180_vs_exercised30_rel_diff']:+.2g} %. The chapter's "
        "absolute currents are not printed (one unit of four films here)."
    )
    if not rises:
        note += (
            f" The peak current does NOT rise from TEA+ to Na+ here (TEA+ {pk_tea:.3f} A, Na+ "
            f"{pk_na:.3f} A)."
        )
        if src.route == "physics":
            note += (
                " The physics films' first sample after the step is the spike through the "
                "geometric capacitance C1, limited by the contact resistance R_s alone, which "
                "does not depend on the ion (the ion shows ~10 ms later, fig_physics_ions)."
            )
    if src.route == "physics":
        note += (
            " Physics route: each film's step response is that of the physics ions "
            "(IonModel.from_physics, mixtures by the fraction-weighted sum of P1 and additive "
            "conductances); the exchange kinetics and the interdiffusion model are the same "
            "as on the estimated route."
        )
    return FigureOutput(
        fig=fig,
        data=data,
        numbers=numbers,
        verdict="reproduced qualitatively" if rises else "differs",
        note=note,
        extra_data={"fig8_23_profiles": pd.concat(prof_rows, ignore_index=True)},
    )
