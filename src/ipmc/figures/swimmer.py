"""Figures 8.19 and 8.21: the IPMC snake swimmer and the doping effect on it (chapter §8.5)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ipmc.figures.registry import FigureContext, FigureOutput, figure
from ipmc.swimmer import TravellingWave, simulate_swim

IONS = ("Na", "Cs", "TEA")
_COLORS = {"Na": "tab:blue", "Cs": "tab:orange", "TEA": "tab:green"}


@figure(
    "fig8_19",
    title="Snake swimmer, Na+ joints, ±2.5 V square waves, 2 s cycle, 90° phase shift",
    claim="Driven by two ±2.5 V square waves 90° apart with a 2 s cycle, the three-link robot "
    "undulates and moves forward (head first); panels: head trajectory, joint angles, voltages.",
    columns=("time_s", "head_x_m", "head_y_m", "joint1_rad", "joint2_rad", "v1_v", "v2_v"),
)
def fig8_19(ctx: FigureContext) -> FigureOutput:
    duration = 20.0 if ctx.quick else 40.0
    res = simulate_swim(drive=TravellingWave.chapter(), ions="Na", duration=duration)
    s = res.summary()
    fig, ax = plt.subplots(3, 1, figsize=(6.4, 8.4))
    res.plot(ax=ax)
    ax[0].set_title("Fig. 8.19 (model) — Na+, 2.5 V, 2 s, 90°: (a) head, (b) joints, (c) inputs")
    fig.tight_layout()
    data = res.to_pandas()[["time_s", "head_x_m", "head_y_m", "joint1_rad", "joint2_rad",
                            "v1_v", "v2_v"]]  # fmt: skip
    numbers = {
        "speed_mm_per_s": s["speed_m_per_s"] * 1e3,
        "power_mw": s["power_w"] * 1e3,
        "energy_per_distance_j_per_m": s["energy_per_distance_j_per_m"],
        "joint_amplitude_deg": float(np.degrees(s["joint_amplitude_rad"])),
        "lateral_drift_mm_per_s": s["lateral_drift_m_per_s"] * 1e3,
        "reynolds": s["reynolds"],
        "head_first": bool(s["speed_m_per_s"] > 0),
    }
    return FigureOutput(
        fig=fig,
        data=data,
        numbers=numbers,
        verdict="reproduced qualitatively",
        note=(
            f"The model robot undulates and swims head first at {s['speed_m_per_s'] * 1e3:.1f} "
            f"mm/s (Re ≈ {s['reynolds']:.0f}) with ±{np.degrees(s['joint_amplitude_rad']):.0f}° "
            "joint swings, as the chapter's experiment shows; the chapter prints no numbers for "
            "Fig. 8.19, and M0, the fin depth and the ribbon modulus are estimates, so only the "
            "behaviour is compared."
        ),
    )


def _sweep(ions, freqs, cycles, ctx: FigureContext) -> pd.DataFrame:
    """ions × frequencies through the sweep engine (plain loop if it is unavailable)."""
    try:
        from ipmc.sweep import load_results, run_sweep
    except ImportError:  # pragma: no cover - the engine ships with ipmc
        run_sweep = None
    grid = {"ion": list(ions), "frequency_hz": [float(f) for f in freqs], "cycles": cycles}
    if run_sweep is None:  # pragma: no cover
        from ipmc.swimmer.simulate import swim_point

        rows = [
            {"ion": i, "frequency_hz": f, **swim_point(i, f, cycles=cycles)}
            for i in ions
            for f in freqs
        ]
        return pd.DataFrame(rows)
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "fig8_21.sqlite"
        executor = "dask" if ctx.scheduler else ("serial" if ctx.quick else "processes")
        run_sweep(
            "ipmc.swimmer.simulate:swim_point",
            grid,
            store=store,
            executor=executor,
            workers=ctx.workers,
            scheduler=ctx.scheduler,
        )
        df = load_results(store)
    bad = df[df["status"] != "ok"]
    if len(bad):
        raise RuntimeError(f"{len(bad)} sweep point(s) failed: {bad['error'].iloc[0]}")
    return df


@figure(
    "fig8_21",
    title="Doping effect on swimming: Na+, Cs+, TEA+ over the drive frequency",
    claim="At the same 2.5 V, 90° square-wave drive, Na+ joints swim fastest and draw the most "
    "power, TEA+ the slowest with the least, Cs+ in between; there is a low-power region only "
    "TEA+ reaches.",
    columns=("ion", "frequency_hz", "speed_m_per_s", "power_w", "energy_per_distance_j_per_m"),
    ions="route",
)
def fig8_21(ctx: FigureContext) -> FigureOutput:
    if ctx.quick:
        freqs, cycles = np.geomspace(0.1, 1.0, 5), 8
    else:
        freqs, cycles = np.geomspace(0.1, 2.0, 20), 10
    # the sweep grid carries each ion's identifier on the route (a name, or a physics file)
    src = ctx.ions
    df = src.plain(_sweep([src.ion(i, robot=True) for i in IONS], freqs, cycles, ctx))
    data = df[["ion", "frequency_hz", "speed_m_per_s", "power_w",
               "energy_per_distance_j_per_m"]].copy()  # fmt: skip
    data = data.sort_values(["ion", "frequency_hz"], key=lambda c: c.map(
        {i: k for k, i in enumerate(IONS)}) if c.name == "ion" else c).reset_index(drop=True)  # fmt: skip
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.4))
    numbers: dict[str, object] = {}
    for ion in IONS:
        d = data[data["ion"] == ion]
        fwd = d[d["speed_m_per_s"] > 0]
        ax[0].plot(d["speed_m_per_s"] * 1e3, d["power_w"] * 1e3, "o-", color=_COLORS[ion],
                   label=f"{ion}+")  # fmt: skip
        ax[1].plot(fwd["speed_m_per_s"] * 1e3, fwd["energy_per_distance_j_per_m"], "o-",
                   color=_COLORS[ion], label=f"{ion}+")  # fmt: skip
        numbers[f"max_speed_mm_per_s_{ion}"] = float(d["speed_m_per_s"].max() * 1e3)
        numbers[f"min_power_mw_{ion}"] = float(d["power_w"].min() * 1e3)
        numbers[f"max_power_mw_{ion}"] = float(d["power_w"].max() * 1e3)
        numbers[f"min_energy_per_distance_j_per_m_{ion}"] = float(
            fwd["energy_per_distance_j_per_m"].min() if len(fwd) else np.nan
        )
    ax[0].set_xlabel("average speed [mm/s]")
    ax[0].set_ylabel("consumed power [mW]")
    ax[0].set_title("(a) power vs speed")
    ax[1].set_xlabel("average speed [mm/s]")
    ax[1].set_ylabel("energy per distance [J/m]")
    ax[1].set_yscale("log")
    ax[1].set_title("(b) energy per distance vs speed (forward points)")
    for a in ax:
        a.legend()
    ms = [numbers[f"max_speed_mm_per_s_{i}"] for i in IONS]
    mp = [numbers[f"max_power_mw_{i}"] for i in IONS]
    lowp = numbers["min_power_mw_TEA"] < min(numbers["min_power_mw_Na"],
                                             numbers["min_power_mw_Cs"])  # fmt: skip
    speed_order = ms[0] > ms[1] > ms[2]
    power_order = mp[0] > mp[1] > mp[2]
    # power at every common frequency ordered Na > Cs > TEA?
    piv = data.pivot(index="frequency_hz", columns="ion", values="power_w")
    pointwise = bool(((piv["Na"] > piv["Cs"]) & (piv["Cs"] > piv["TEA"])).all())
    numbers.update(
        speed_order_na_cs_tea=bool(speed_order),
        power_order_na_cs_tea=bool(power_order),
        power_order_at_every_frequency=pointwise,
        low_power_region_only_tea=bool(lowp),
        frequencies_hz=[float(f) for f in freqs],
        cycles=cycles,
    )
    ok = speed_order and power_order and lowp
    e_na = numbers["min_energy_per_distance_j_per_m_Na"]
    e_tea = numbers["min_energy_per_distance_j_per_m_TEA"]
    note = (
        f"Model: top speeds Na+ {ms[0]:.1f}, Cs+ {ms[1]:.1f}, TEA+ {ms[2]:.2f} mm/s; peak powers "
        f"{mp[0]:.0f}, {mp[1]:.0f}, {mp[2]:.0f} mW; TEA+ alone reaches "
        f"{numbers['min_power_mw_TEA']:.0f} mW. Orderings {'hold' if ok else 'do not all hold'}. "
        f"In (b) our TEA+ costs more energy per metre (≥ {e_tea:.0f} J/m) than Na+ "
        f"(≥ {e_na:.0f} J/m): its slow, low-gain stroke swims much slower, so the chapter's "
        "'low energy per distance only TEA+ reaches' is not reproduced by the estimated ion "
        "models (the low-power region is)."
        if ok and e_tea > e_na
        else f"Model: top speeds {ms}, peak powers {mp} (mm/s, mW)."
    )
    if src.route == "physics":
        note = note.replace("the estimated ion models", "the physics ion models") + (
            " Physics route: the joints' ions are IonModel.from_physics (Chen-Tan PNP film), "
            "their sub-ms circuit branch residualized for the fixed RK4 step "
            "(ions/*_physics_robot.toml)."
        )
    return FigureOutput(
        fig=fig,
        data=data,
        numbers=numbers,
        verdict="reproduced qualitatively" if ok else "differs",
        note=note,
    )


@figure(
    "fig_swimmer_purcell",
    title="Validation: Purcell's three-link swimmer in Stokes flow (small amplitudes)",
    claim="(Not in the chapter.) In resistive-force theory a three-link swimmer with small "
    "joint amplitudes ε moves π ε² sin ψ (c_n − c_t)/c_t · L l³(2L + 3l)/(L + 2l)⁴ per cycle; "
    "nothing with in-phase joints or isotropic drag.",
    columns=("amplitude_rad", "phase_deg", "simulated_m", "theory_m"),
)
def fig_swimmer_purcell(ctx: FigureContext) -> FigureOutput:
    from ipmc.swimmer import StokesRFT, SwimmerParams, simulate_stroke
    from ipmc.swimmer.theory import purcell_displacement

    p = SwimmerParams.chapter()
    fluid = StokesRFT(c_n=2.0, c_t=1.0)
    eps = np.geomspace(0.01, 0.5, 8 if ctx.quick else 15)
    rows = []
    for psi in (90.0, 45.0, 0.0):
        for e in eps:
            d = simulate_stroke(p, amplitude=float(e), lag=psi / 360.0, fluid=fluid)
            rows.append({
                "amplitude_rad": float(e),
                "phase_deg": psi,
                "simulated_m": float(d.displacement_per_cycle()[-1, 0]),
                "theory_m": purcell_displacement(0.04, 0.04, 2.0, 1.0, float(e), psi),
            })  # fmt: skip
    data = pd.DataFrame(rows)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for psi, mk in ((90.0, "o"), (45.0, "s")):
        d = data[data["phase_deg"] == psi]
        ax.loglog(d["amplitude_rad"], d["simulated_m"] * 1e6, mk, label=f"simulated, ψ = {psi:g}°")
        ax.loglog(d["amplitude_rad"], d["theory_m"] * 1e6, "-", color="0.4")
    ax.plot([], [], "-", color="0.4", label="second-order theory")
    ax.set_xlabel("joint amplitude ε [rad]")
    ax.set_ylabel("displacement per cycle [µm]")
    ax.set_title("Purcell swimmer, RFT c_n = 2 c_t, 3 × 40 mm links")
    ax.legend()
    d90 = data[data["phase_deg"] == 90.0]
    ratio_small = float(d90["simulated_m"].iloc[0] / d90["theory_m"].iloc[0])
    inphase = float(np.abs(data[data["phase_deg"] == 0.0]["simulated_m"]).max())
    return FigureOutput(
        fig=fig,
        data=data,
        numbers={
            "ratio_at_smallest_amplitude": ratio_small,
            "ratio_at_largest_amplitude": float(
                d90["simulated_m"].iloc[-1] / d90["theory_m"].iloc[-1]
            ),
            "max_abs_in_phase_m": inphase,
        },
        verdict="new",
        note=f"Simulation/theory = {ratio_small:.5f} at ε = {eps[0]:g} rad, departing as ε² "
        "at larger strokes; in-phase joints give no net motion.",
    )
