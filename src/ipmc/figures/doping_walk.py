"""Fig. 8.17: the doping effect on walking (chapter §8.4.3), computed with the sweep engine.

The study: the chapter's walker driven open-loop by a ±2.5 V rectangular input through a
4 × 3 array, with every unit doped with Na⁺, Cs⁺ (and, beyond the chapter, TEA⁺), for leg
masses m = 5 g and 1 g, over a range of input frequencies: (a) average walking speed against
frequency, (b) average speed against average electrical power. Every (ion, mass, frequency)
is one point of :func:`ipmc.walker.doping_sweep.walk_point`, run by
:func:`ipmc.sweep.run_sweep` (local processes, or Dask when a scheduler is given). Gaits that
fall are kept and marked.

The chapter's claims are checked against our numbers (``numbers["claims"]``) and the verdict
follows from them; nothing is tuned to match.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from ipmc.figures.registry import FigureContext, FigureOutput, figure

__all__ = [
    "FREQUENCIES_HZ",
    "chapter_claims",
    "doping_walk_table",
    "fig8_17",
    "fig8_17_designed",
    "fig_mission",
]

IONS = ("Na", "Cs", "TEA")
LEG_MASSES_KG = (0.005, 0.001)
FREQUENCIES_HZ = (1.0, 4.0)
"""Range of input frequencies [Hz]: the chapter's walker strides in ≈ 0.42–0.48 s (≈ 2.1–2.4
Hz), so 1–4 Hz brackets it on both sides."""
N_FREQ, N_FREQ_QUICK = 25, 13
N_STRIDES, N_STRIDES_QUICK = 30, 15
CSV_COLUMNS = ["ion", "leg_mass_kg", "frequency_hz", "speed_m_per_s", "power_w", "fell"]
MARGIN = 0.01  # a speed or power is "higher" only when it is more than 1 % higher


def doping_walk_table(
    *,
    ions: tuple[str, ...] = IONS,
    leg_masses_kg: tuple[float, ...] = LEG_MASSES_KG,
    n_freq: int = N_FREQ,
    n_strides: int = N_STRIDES,
    workers: int | None = None,
    scheduler: str | None = None,
    executor: str | None = None,
    store: str | Path | None = None,
) -> pd.DataFrame:
    """Run the Fig. 8.17 sweep and return the tidy result table (one row per walk).

    Parameters
    ----------
    ions, leg_masses_kg : tuple
        Counterions and leg masses m [kg].
    n_freq : int
        Frequencies, evenly spaced over :data:`FREQUENCIES_HZ` [Hz].
    n_strides : int
        Strides per walk.
    workers, scheduler, executor : optional
        Passed to :func:`ipmc.sweep.run_sweep`.
    store : path, optional
        Keep the SQLite store here (resumable); default: a temporary one, deleted after.

    Examples
    --------
    >>> df = doping_walk_table(ions=("Na",), leg_masses_kg=(0.005,), n_freq=2, n_strides=2,
    ...                        executor="serial")
    >>> df[["ion", "frequency_hz"]].values.tolist()
    [['Na', 1.0], ['Na', 4.0]]
    """
    from ipmc.sweep import Grid, load_results, run_sweep

    grid = Grid(
        {
            "ion": list(ions),
            "leg_mass_kg": list(leg_masses_kg),
            "frequency_hz": {"start": FREQUENCIES_HZ[0], "stop": FREQUENCIES_HZ[1], "num": n_freq},
        },
        fixed={"n_strides": n_strides},
    )
    fn = "ipmc.walker.doping_sweep:walk_point"
    kw = {"workers": workers, "scheduler": scheduler, "executor": executor}
    if store is not None:
        run_sweep(fn, grid, store=store, **kw)
        return load_results(store)
    with tempfile.TemporaryDirectory(prefix="ipmc-fig8_17-") as tmp:
        path = Path(tmp) / "fig8_17.sqlite"
        run_sweep(fn, grid, store=path, **kw)
        return load_results(path)


def _walking(df: pd.DataFrame, ion: str, mass: float) -> pd.DataFrame:
    d = df[(df["ion"] == ion) & np.isclose(df["leg_mass_kg"], mass)]
    return d.sort_values("frequency_hz")


def chapter_claims(df: pd.DataFrame) -> dict[str, dict[str, object]]:
    """Check the chapter's four claims of §8.4.3 on a result table.

    Returns, per claim, ``holds`` (bool) and the numbers it was decided on. "Higher" means
    more than 1 % higher; fallen walks are left out of speed comparisons.

    Examples
    --------
    >>> t = pd.DataFrame({"ion": ["Na", "Cs"] * 2, "leg_mass_kg": [0.005] * 2 + [0.001] * 2,
    ...                   "frequency_hz": [1.0] * 4, "speed_m_per_s": [0.03, 0.02, 0.0, 0.0],
    ...                   "power_w": [2.0, 1.0, 2.0, 1.0], "fell": [False, False, True, True]})
    >>> chapter_claims(t)["na_faster_same_frequency"]["holds"]
    True
    """
    out: dict[str, dict[str, object]] = {}
    na, cs = _walking(df, "Na", 0.005), _walking(df, "Cs", 0.005)
    both = pd.merge(na, cs, on="frequency_hz", suffixes=("_na", "_cs"))
    ok = both[~both["fell_na"].astype(bool) & ~both["fell_cs"].astype(bool)]
    faster = ok["speed_m_per_s_na"] > (1 + MARGIN) * ok["speed_m_per_s_cs"]
    frac = float(faster.mean()) if len(ok) else math.nan
    out["na_faster_same_frequency"] = {
        "claim": "m = 5 g: at the same input frequency Na⁺ walks faster than Cs⁺",
        "holds": bool(len(ok) > 0 and frac > 0.5),
        "fraction_of_frequencies": frac,
        "n_frequencies_both_walk": len(ok),
    }
    top_na = float(na.loc[~na["fell"].astype(bool), "speed_m_per_s"].max())
    top_cs = float(cs.loc[~cs["fell"].astype(bool), "speed_m_per_s"].max())
    out["na_higher_top_speed"] = {
        "claim": "m = 5 g: Na⁺ reaches the higher top speed",
        "holds": bool(top_na > (1 + MARGIN) * top_cs),
        "top_speed_na_m_per_s": top_na,
        "top_speed_cs_m_per_s": top_cs,
    }
    more = both["power_w_na"] > (1 + MARGIN) * both["power_w_cs"]
    out["na_more_power"] = {
        "claim": "m = 5 g: Na⁺ draws more electrical power than Cs⁺",
        "holds": bool(len(both) > 0 and more.all()),
        "fraction_of_frequencies": float(more.mean()) if len(both) else math.nan,
        "power_ratio_na_cs_median": float((both["power_w_na"] / both["power_w_cs"]).median())
        if len(both)
        else math.nan,
    }
    cs1, na1 = _walking(df, "Cs", 0.001), _walking(df, "Na", 0.001)
    cs1_ok = cs1[~cs1["fell"].astype(bool)]
    na1_ok = na1[~na1["fell"].astype(bool)]
    span = (
        float(cs1_ok["speed_m_per_s"].max() / cs1_ok["speed_m_per_s"].min())
        if len(cs1_ok) and cs1_ok["speed_m_per_s"].min() > 0
        else math.nan
    )
    p_cs1 = float(cs1_ok["power_w"].mean()) if len(cs1_ok) else math.nan
    p_na1 = float(na1_ok["power_w"].mean()) if len(na1_ok) else math.nan
    out["cs_wide_range_low_power_1g"] = {
        "claim": "m = 1 g: Cs⁺ walks over a wide range of speeds at low power",
        # wide: the fastest walking Cs⁺ gait is ≥ 1.5× the slowest (at ≥ 2 frequencies);
        # low power: less than Na⁺'s walking gaits at 1 g draw on average
        "holds": bool(len(cs1_ok) >= 2 and span >= 1.5 and not p_cs1 >= p_na1),
        "n_frequencies_cs_walks": len(cs1_ok),
        "walking_fraction_cs": float(len(cs1_ok) / len(cs1)) if len(cs1) else math.nan,
        "speed_span_max_over_min": span,
        "mean_power_cs_w": p_cs1,
        "mean_power_na_w": p_na1,
    }
    both1 = pd.merge(na1_ok, cs1_ok, on="frequency_hz", suffixes=("_na", "_cs"))
    out["extra_na_faster_same_frequency_1g"] = {
        "claim": "(not the chapter's) m = 1 g: at the same frequency Na⁺ walks faster than Cs⁺",
        "fraction_of_frequencies": float(
            (both1["speed_m_per_s_na"] > (1 + MARGIN) * both1["speed_m_per_s_cs"]).mean()
        )
        if len(both1)
        else math.nan,
        "n_frequencies_both_walk": len(both1),
    }
    return out


def _span(x: pd.Series) -> str:
    lo, hi = float(x.min()), float(x.max())
    return f"{lo:.3g}" if lo == hi else f"{lo:.3g}–{hi:.3g}"


def _kinds(d: pd.DataFrame) -> dict[str, np.ndarray]:
    """Masks of the walk kinds: entrained (1:1 with the drive), not entrained, fell."""
    fell = d["fell"].astype(bool).to_numpy()
    ent = d.get("entrained", pd.Series(False, index=d.index)).astype(bool).to_numpy() & ~fell
    return {"entrained": ent, "not_entrained": ~ent & ~fell, "fell": fell}


def _letter(ax, k: int) -> None:
    """Prefix the panel's title with its letter, (a), (b), … (once per panel)."""
    title = ax.get_title()
    ax.set_title("")
    ax.set_title(f"({'abcdefgh'[k]}) {title}", loc="left", fontsize=10)


def _legend(ax, ions) -> None:
    """The ion legend of a panel (colour, line and marker per ion), small, where data are not."""
    from matplotlib.lines import Line2D

    from ipmc.walker.doping_effect import ion_style

    handles = [
        Line2D(
            [], [], color=ion_style(i)[0], ls=ion_style(i)[1], marker=ion_style(i)[2], label=f"{i}⁺"
        )
        for i in ions
    ]
    ax.legend(handles=handles, loc="best", fontsize=7, framealpha=0.8)


def _kinds_legend(fig, kinds) -> None:
    """One figure legend for the walk kinds (marker fill), below the panels."""
    from matplotlib.lines import Line2D

    style = {
        "entrained": dict(marker="o", label="entrained gait (joined)"),
        "stable": dict(marker="o", label="stable entrained gait (joined)"),
        "unstable": dict(marker="o", mfc="none", label="unstable entrained gait"),
        "not_entrained": dict(marker="o", mfc="none", ms=4, label="not entrained (own rhythm)"),
        "not_entrained_dot": dict(marker=".", label="not entrained (own rhythm)"),
        "fell": dict(marker="x", label="fell: no speed (rug at the axis)"),
    }
    handles = [Line2D([], [], color="0.3", ls="none", **style[k]) for k in kinds]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)


def _plot(df: pd.DataFrame):
    """Fig. 8.17: per leg mass, speed vs frequency and speed vs power; walks of three kinds.

    Entrained walks are filled markers joined by a line only between adjacent entrained
    frequencies; walks that are not entrained are open markers, never joined; falls are
    crosses on a rug under the axis (a fall has no average speed), never on a line.
    """
    import matplotlib.pyplot as plt

    from ipmc.walker.doping_effect import ion_style

    masses = sorted(df["leg_mass_kg"].unique(), reverse=True)
    ions = list(df["ion"].unique())
    fig, axes = plt.subplots(len(masses), 2, figsize=(11, 4.6 * len(masses)), squeeze=False)
    k = 0
    for row, mass in zip(axes, masses, strict=True):
        for ion in ions:
            d = _walking(df, ion, mass)
            color, ls, marker = ion_style(ion)
            kinds = _kinds(d)
            v = (d["speed_m_per_s"] * 1e3).to_numpy(float)
            f = d["frequency_hz"].to_numpy(float)
            p = d["power_w"].to_numpy(float)
            ent = kinds["entrained"]
            row[0].plot(f, np.where(ent, v, np.nan), ls=ls, color=color, lw=1.2)
            for ax, x in ((row[0], f), (row[1], p)):
                ax.plot(x[ent], v[ent], marker, color=color, ms=6, ls="none")
                ne = kinds["not_entrained"]
                ax.plot(x[ne], v[ne], marker, mfc="none", color=color, ms=5, ls="none")
                fl = kinds["fell"]
                ax.plot(
                    x[fl],
                    np.full(fl.sum(), 0.02),
                    "x",
                    color=color,
                    ms=6,
                    ls="none",
                    transform=ax.get_xaxis_transform(),
                )
        row[0].set_xlabel("input frequency [Hz]")
        row[1].set_xlabel("average electrical power [W]")
        row[0].set_title(f"m = {mass * 1e3:g} g: speed vs input frequency")
        row[1].set_title(f"m = {mass * 1e3:g} g: speed vs average power")
        for ax in row:
            ax.set_ylabel("average speed [mm/s]")
            ax.grid(alpha=0.3)
            _letter(ax, k)
            _legend(ax, ions)
            k += 1
    _kinds_legend(fig, ("entrained", "not_entrained", "fell"))
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig


@figure(
    "fig8_17",
    title="Doping effect on bipedal walking: speed vs input frequency and vs power",
    claim=(
        "With the same ±2.5 V open-loop input, Na⁺ walks faster than Cs⁺ at the same frequency, "
        "reaches a higher top speed and draws more power; with 1 g legs Cs⁺ walks over a wide "
        "range of speeds at low power."
    ),
    columns=tuple(CSV_COLUMNS),
    ions="route",
)
def fig8_17(ctx: FigureContext) -> FigureOutput:
    """Fig. 8.17 (chapter §8.4.3): 3 ions × 2 leg masses × frequencies, one walk each.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = fig8_17(FigureContext(out_dir=pathlib.Path(tempfile.mkdtemp()), quick=True))
    ... # doctest: +SKIP
    >>> list(out.data.columns)  # doctest: +SKIP
    ['ion', 'leg_mass_kg', 'frequency_hz', 'speed_m_per_s', 'power_w', 'fell']
    """
    n_freq = N_FREQ_QUICK if ctx.quick else N_FREQ
    n_strides = N_STRIDES_QUICK if ctx.quick else N_STRIDES
    # The whole sweep is ≈ 1.5 s of work (≈ 10 ms per walk): serial unless the report was
    # given --workers or --scheduler, since starting worker processes costs more than that.
    executor = None if (ctx.workers or ctx.scheduler) else "serial"
    src = ctx.ions  # each grid point carries its ion's identifier on the route
    full = doping_walk_table(
        ions=tuple(src.ion(i, robot=True) for i in IONS),
        n_freq=n_freq,
        n_strides=n_strides,
        workers=ctx.workers,
        scheduler=ctx.scheduler,
        executor=executor,
    )
    full = src.plain(full)
    full["fell"] = full["fell"].astype(bool)
    data = full[CSV_COLUMNS].reset_index(drop=True)
    claims = chapter_claims(full)
    numbers: dict[str, object] = {
        "n_walks": len(full),
        "n_strides": n_strides,
        "frequency_range_hz": list(FREQUENCIES_HZ),
    }
    gait_rows = full["started_on"] == "gait"
    for (ion, mass), d in full.groupby(["ion", "leg_mass_kg"]):
        ok = d[~d["fell"]]
        g = d[gait_rows.loc[d.index] & ~d["fell"]]
        numbers[f"{ion}_{mass * 1e3:g}g"] = {
            "top_speed_mm_per_s": float(ok["speed_m_per_s"].max() * 1e3) if len(ok) else None,
            "min_speed_mm_per_s": float(ok["speed_m_per_s"].min() * 1e3) if len(ok) else None,
            "mean_power_w": float(d["power_w"].mean()),
            "n_fell": int(d["fell"].sum()),
            "n_on_period1_gait": int(len(g)),
            "period1_gait_frequencies_hz": [round(float(x), 4) for x in g["frequency_hz"]],
        }
    main = {k: v for k, v in claims.items() if "holds" in v}
    numbers["claims"] = {k: v["holds"] for k, v in main.items()}
    numbers["claim_details"] = claims
    held = [k for k, v in main.items() if v["holds"]]
    failed = [k for k, v in main.items() if not v["holds"]]
    verdict = "reproduced qualitatively" if not failed else "differs"
    c = claims
    rest_walks = full[~full["fell"] & ~gait_rows & np.isclose(full["leg_mass_kg"], 0.005)]
    own_step = float(rest_walks["step_period_s"].median()) if len(rest_walks) else math.nan
    numbers["step_period_of_walks_from_rest_5g_s"] = own_step
    gaits = ", ".join(
        f"{ion} {mass * 1e3:g} g at {_span(d['frequency_hz'])} Hz"
        for (ion, mass), d in full[gait_rows & ~full["fell"]].groupby(["ion", "leg_mass_kg"])
    )
    note = (
        f"Ours (m = 5 g): Na⁺ draws {c['na_more_power']['power_ratio_na_cs_median']:.2f}× "
        f"Cs⁺'s power (median over frequencies); top speeds Na⁺ "
        f"{c['na_higher_top_speed']['top_speed_na_m_per_s'] * 1e3:.1f} vs Cs⁺ "
        f"{c['na_higher_top_speed']['top_speed_cs_m_per_s'] * 1e3:.1f} mm/s; Na⁺ is faster at "
        f"the same frequency at {c['na_faster_same_frequency']['fraction_of_frequencies']:.0%} "
        f"of the frequencies where both walk. m = 1 g: Cs⁺ walks at "
        f"{c['cs_wide_range_low_power_1g']['n_frequencies_cs_walks']} frequencies, speeds "
        f"spanning {c['cs_wide_range_low_power_1g']['speed_span_max_over_min']:.2f}×, at "
        f"{c['cs_wide_range_low_power_1g']['mean_power_cs_w']:.2f} W vs Na⁺'s "
        f"{c['cs_wide_range_low_power_1g']['mean_power_na_w']:.2f} W. "
        f"Chapter claims that hold: {', '.join(held) or 'none'}; that do not: "
        f"{', '.join(failed) or 'none'}. "
        f"Period-1 (entrained) gaits exist only for {gaits or 'no point'}; elsewhere the 5 g "
        f"walker walks from rest at its own step period ({own_step:.3f} s median) whatever the "
        "drive frequency, because the actuator's hip torque is ≈ 1 % of the legs' gravity "
        "torque; so the ion changes mainly the current drawn. Fallen walks are marked ×, not "
        "dropped."
    )
    if src.route == "physics":
        note += (
            " Physics route: the ions are IonModel.from_physics (Chen-Tan PNP film), their "
            "sub-ms circuit branch residualized for the walker's fixed RK4 step "
            "(ions/*_physics_robot.toml)."
        )
    extra = full.drop(
        columns=["ipmc_version", "point_hash", "finished_utc", "error"], errors="ignore"
    )
    return FigureOutput(
        fig=_plot(full),
        data=data,
        numbers=numbers,
        verdict=verdict,
        note=note,
        extra_data={"fig8_17_walks": extra},
    )


# -- Fig. 8.17 for a designed walker (issue 16) ------------------------------------------


def _effect_row(row, effect, k: int, label: str) -> int:
    """Two panels of a DopingEffect: speed vs frequency, speed vs power."""
    from ipmc.walker.doping_effect import ion_style, plot_speed_vs_frequency

    t = effect.table
    plot_speed_vs_frequency(row[0], t, effect.ions)
    for ion in effect.ions:
        d = t[t["ion"] == ion]
        color, _, marker = ion_style(ion)
        for status, mfc in (("stable", color), ("unstable", "none")):
            m = d["status"] == status
            row[1].plot(
                d.loc[m, "power_w"],
                d.loc[m, "speed_m_per_s"] * 1e3,
                marker,
                color=color,
                mfc=mfc,
                ms=6,
                ls="none",
            )
        m = d["status"] == "not_entrained"
        row[1].plot(
            d.loc[m, "power_w"], d.loc[m, "speed_m_per_s"] * 1e3, ".", color=color, ls="none"
        )
    row[1].set_xlabel("average electrical power [W]")
    row[1].set_ylabel("average speed [mm/s]")
    row[1].grid(alpha=0.3)
    row[0].set_title(f"{label}: speed vs input frequency")
    row[1].set_title(f"{label}: speed vs power")
    for ax in row:
        _letter(ax, k)
        _legend(ax, effect.ions)
        k += 1
    return k


def _rounded(d: dict, digits: int = 4) -> dict:
    out = {}
    for key, v in d.items():
        if isinstance(v, float) and math.isfinite(v):
            out[key] = float(f"{v:.{digits}g}")
        elif isinstance(v, float):
            out[key] = None
        else:
            out[key] = v
    return out


def _design_for_figure(ctx: FigureContext):
    from ipmc.walker.design import design_for_doping, shipped_design

    shipped = shipped_design()
    if ctx.quick:
        return shipped, "shipped with the package (walker/data/designed.toml)"
    pv = shipped.provenance
    lo, hi, n = pv["frequencies_hz"]
    search = design_for_doping(
        objective=str(pv["objective"]),
        budget=int(pv["budget"]),
        popsize=int(pv["popsize"]),
        seed=int(pv["seed"]),
        ions=tuple(pv["ions"]),
        frequencies=(float(lo), float(hi), int(n)),
        workers=ctx.workers,
        scheduler=ctx.scheduler,
        store=ctx.out_dir / "fig8_17_designed_search.sqlite",
    )
    return search.best, (
        f"searched now: {search.n_evaluations} candidates, {search.n_computed} computed, "
        f"{search.elapsed_s:.0f} s"
    )


@figure(
    "fig8_17_designed",
    title="Doping effect on walking: the printed walker vs a walker designed for doping",
    claim=(
        "'The design of the robot is important for the doping to be effective for walking' "
        "(§8.4.3): a designed walker on which Na⁺ walks faster and draws more power than Cs⁺ "
        "over a band of input frequencies."
    ),
    columns=("design", "ion", "frequency_hz", "status", "speed_m_per_s", "power_w"),
    ions="route",
)
def fig8_17_designed(ctx: FigureContext) -> FigureOutput:
    """Fig. 8.17 for the printed design and for the design found by the search (issue 16).

    Full mode runs :func:`ipmc.walker.design_for_doping` with the shipped design's seed and
    budget; ``--quick`` loads the shipped design (its scores are re-derived in the tests).
    The design used is written beside the figure as ``fig8_17_designed.toml``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = fig8_17_designed(FigureContext(out_dir=pathlib.Path(tempfile.mkdtemp()),
    ...                        quick=True))  # doctest: +SKIP
    """
    import matplotlib.pyplot as plt

    from ipmc.walker.design import WalkerDesign
    from ipmc.walker.doping_effect import doping_effect

    design, how = _design_for_figure(ctx)
    design.to_file(ctx.out_dir / "fig8_17_designed.toml")
    pv = design.provenance
    lo, hi, n = pv.get("frequencies_hz", [1.0, 4.0, 13])
    freqs = tuple(float(f) for f in np.round(np.linspace(lo, hi, int(n)), 6))
    ions = tuple(pv.get("ions", ("Na", "Cs")))
    printed = WalkerDesign.chapter()
    src = ctx.ions
    effects = {}
    for name, d in (("printed", printed), ("designed", design)):
        e = doping_effect(
            d.params,
            d.n_parallel,
            d.n_series,
            ions=[src.ion(i, robot=True) for i in ions],
            frequencies=freqs,
        )
        effects[name] = dataclasses.replace(e, ions=ions, table=src.plain(e.table))
    fig, axes = plt.subplots(2, 2, figsize=(11, 9.5))
    k = _effect_row(axes[0], effects["printed"], 0, "printed walker (§8.4.3)")
    _effect_row(axes[1], effects["designed"], k, "designed walker")
    _kinds_legend(fig, ("stable", "unstable", "not_entrained_dot", "fell"))
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    frames = []
    for name, e in effects.items():
        t = e.table[["ion", "frequency_hz", "status", "speed_m_per_s", "power_w"]].copy()
        t.insert(0, "design", name)
        frames.append(t)
    data = pd.concat(frames, ignore_index=True)
    sp, sd = effects["printed"].scores(), effects["designed"].scores()
    v = design.variables()
    ratios = design.ratios_to_chapter()
    numbers = {
        "printed_scores": _rounded(sp),
        "designed_scores": _rounded(sd),
        "designed_variables": _rounded({k2: v[k2] for k2 in v}),
        "designed_over_chapter": _rounded(ratios, 3),
        "design_source": how,
        "provenance": {k2: pv[k2] for k2 in pv if k2 != "bounds"},
    }
    moved = ", ".join(f"{k2} ×{r:.2g}" for k2, r in ratios.items())

    def verdict_of(s):
        return (
            f"band {s['shared_band_width_hz']:.2f} Hz ({s['n_shared_band']} frequencies), "
            f"{s['first_ion']}⁺ faster at {_pct(s['fraction_first_faster'])} of it, power "
            f"ratio {_num(s['mean_power_ratio'])}, stable gaits {s['n_stable_1']} "
            f"{s['first_ion']}⁺ / {s['n_stable_2']} {s['second_ion']}⁺ of {len(freqs)}"
        )

    eff = "is" if sd["doping_effective"] else "is NOT"
    note = (
        f"Printed walker: {verdict_of(sp)} — "
        f"{'doping-effective' if sp['doping_effective'] else 'not doping-effective'}. "
        f"Designed walker ({how}): {verdict_of(sd)} — it {eff} doping-effective by the "
        "unrelaxed criteria (shared stable band ≥ 0.5 Hz, first ion faster at ≥ 90 % of it, "
        f"more power everywhere in it). Design vs chapter: {moved}; "
        f"{design.n_parallel} × {design.n_series} units. The design is in "
        "fig8_17_designed.toml."
    )
    if src.route == "physics":
        note += (
            " Physics route: the gaits are evaluated with the physics ions "
            "(IonModel.from_physics, sub-ms circuit branch residualized for the fixed-step "
            "walker); the design itself was searched with the estimated ions."
        )
    return FigureOutput(
        fig=fig,
        data=data,
        numbers=numbers,
        verdict="new",
        note=note,
        extra_data={
            "fig8_17_designed_gaits": pd.concat(
                [e.table.assign(design=nm) for nm, e in effects.items()], ignore_index=True
            )
        },
    )


def _pct(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{x:.0%}"


def _num(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{x:.2f}"


@figure(
    "fig_mission",
    title="Redoping during a walking mission: a Na⁺ walker switched to Cs⁺ in a bath",
    claim=(
        "(not in the chapter) Redoping in a robot: walking in a Cs⁺ bath exercises the film "
        "and switches the walker from fast Na⁺ to frugal Cs⁺ walking faster than standing "
        "in the bath."
    ),
    columns=("mission", "t_start_s", "t_end_s", "kind", "status", "speed_m_per_s", "power_w"),
    ions="route",
)
def fig_mission(ctx: FigureContext) -> FigureOutput:
    """Mission of the shipped designed walker: walk (Na⁺), Cs⁺ bath, rinse, walk (issue 16).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = fig_mission(FigureContext(out_dir=pathlib.Path(tempfile.mkdtemp()),
    ...                   quick=True))  # doctest: +SKIP
    """
    import matplotlib.pyplot as plt

    from ipmc.doping import simulate_mission
    from ipmc.walker.design import shipped_design

    design = shipped_design()
    s = design.scores
    lo, hi = s.get("shared_band_lo_hz"), s.get("shared_band_hi_hz")
    f = 0.5 * (lo + hi) if lo is not None and hi is not None and math.isfinite(lo) else 2.0
    f = float(np.round(f * 4) / 4)  # a frequency of the measure's 0.25 Hz grid
    bath_min = 120.0
    update = 1200.0 if ctx.quick else 600.0
    results = {}
    src = ctx.ions  # the film and bath ions are identifiers on the route (names or files)
    for name, exercised in (("exercised", True), ("still", False)):
        phases = [
            {"kind": "walk", "minutes": 10, "label": "walk, Na⁺"},
            {
                "kind": "bath",
                "minutes": bath_min,
                "bath": src.ion("Cs", robot=True),
                "exercised": exercised,
            },
            {"kind": "rinse", "minutes": 10},
            {"kind": "walk", "minutes": 10, "label": "walk after redoping"},
        ]
        r = simulate_mission(
            design, src.ion("Na", robot=True), phases, frequency_hz=f, update_s=update
        )
        results[name] = (src.plain(r.table), src.plain(r.summary()))
    fig, axes = plt.subplots(3, 1, figsize=(8, 8.5), sharex=True)
    colors = {"exercised": "#0072B2", "still": "#D55E00"}
    for name, (t, _) in results.items():
        tm = 0.5 * (t["t_start_s"] + t["t_end_s"]).to_numpy() / 60.0
        moving = (t["walking"] & (t["status"] != "fell")).to_numpy()
        axes[0].plot(tm, t["x_Cs"], "-", color=colors[name], label=f"Cs⁺ fraction, bath {name}")
        axes[1].plot(
            tm,
            np.where(moving, t["speed_m_per_s"] * 1e3, np.nan),
            ".-",
            color=colors[name],
            label=f"bath {name}",
        )
        axes[2].plot(
            tm,
            np.where(moving, t["power_w"], np.nan),
            ".-",
            color=colors[name],
            label=f"bath {name}",
        )
        fl = (t["status"] == "fell").to_numpy()
        axes[1].plot(
            tm[fl],
            np.full(fl.sum(), 0.02),
            "x",
            color=colors[name],
            ls="none",
            transform=axes[1].get_xaxis_transform(),
            label=f"fell ({name})",
        )
    axes[0].set_ylabel("Cs⁺ mole fraction")
    axes[1].set_ylabel("speed [mm/s]")
    axes[2].set_ylabel("electrical power [W]")
    axes[2].set_xlabel("mission time [min]")
    axes[0].set_title("composition of the actuator")
    axes[1].set_title("walking speed (stable gaits; walking phases only)")
    axes[2].set_title("electrical power while walking")
    for k, ax in enumerate(axes):
        ax.grid(alpha=0.3)
        _letter(ax, k)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.tight_layout()
    data = pd.concat([t.assign(mission=nm) for nm, (t, _) in results.items()], ignore_index=True)
    cols = ["mission", "t_start_s", "t_end_s", "kind", "status", "speed_m_per_s", "power_w"]
    se, ss = results["exercised"][1], results["still"][1]
    numbers = {
        "frequency_hz": f,
        "bath_minutes": bath_min,
        "exercised": _rounded(se),
        "still": _rounded(ss),
    }
    xe, xs = se.get("x_Cs_final", math.nan), ss.get("x_Cs_final", math.nan)
    te = se.get("switch_time_exercised_estimate_Cs_s", math.nan)
    tst = se.get("switch_time_still_Cs_s", math.nan)
    note = (
        f"Designed walker at {f:g} Hz, Na⁺ film, {bath_min:g} min in a Cs⁺ bath: walking in "
        f"the bath ends at x_Cs = {xe:.2f}, standing still at {xs:.2f}. Speed "
        f"{se['first_speed_m_per_s'] * 1e3:.1f} → {se['last_speed_m_per_s'] * 1e3:.1f} mm/s, "
        f"power {se['first_power_w']:.2f} → {se['last_power_w']:.2f} W (exercised). Time to "
        f"90 % Cs⁺: {_minutes(te)} walking in the bath (extrapolated at its mean rate when "
        f"not reached) vs {_minutes(tst)} still (first-order kinetics "
        "of ipmc.doping; the exercise gain is the chapter-anchored estimate)."
    )
    if src.route == "physics":
        note += (
            " Physics route: the walker's film is the physics Na⁺/Cs⁺ mixture "
            "(IonModel.from_physics, sub-ms circuit branch residualized for the fixed-step "
            "walker); the exchange kinetics are those of the estimated route."
        )
    return FigureOutput(
        fig=fig,
        data=data[cols],
        numbers=numbers,
        verdict="new",
        note=note,
        extra_data={"fig_mission_table": data},
    )


def _minutes(t_s: float) -> str:
    return "not reached in the bath" if not math.isfinite(t_s) else f"{t_s / 60:.0f} min"
