"""Figures of walking control on the Poincaré map (chapter §8.4.2.3, Fig. 8.16; a new basin figure).

* ``fig8_16`` — open loop vs LQR from the same deviated start: angles, δq1 on the section per
  step, input voltage.
* ``fig_basin`` — basins of attraction on 2-D slices of the section: open loop, the
  controllable basin (an inner approximation of what any admissible per-step input sequence
  can recover), the LQR, the gated LQR and the receding-horizon controller (the chapter
  leaves the basin for future work).
"""

from __future__ import annotations

import pandas as pd

from ipmc.figures.registry import FigureContext, FigureOutput, figure


def _design():
    from ipmc.walker.feedback import chapter_experimental_map, design_feedback

    return design_feedback(chapter_experimental_map())


@figure(
    "fig8_16",
    title="Feedback control on the Poincaré map vs open loop",
    claim=(
        "With the LQR gain applied once per step to the drive voltage, a walker started off its "
        "gait converges back faster than under the open-loop input."
    ),
)
def fig8_16(ctx: FigureContext) -> FigureOutput:
    import matplotlib.pyplot as plt

    from ipmc.walker.feedback import closed_loop_walk, compare_runs

    d = _design()
    n_steps = 200 if ctx.quick else 400
    cmp = compare_runs(d, n_steps=n_steps)
    df = cmp.to_pandas()
    n_show = 30
    walk_lqr = closed_loop_walk(d.stride_map, _head(cmp.lqr, n_show))
    walk_ol = closed_loop_walk(d.stride_map, _head(cmp.open, n_show))

    fig, ax = plt.subplots(3, 1, figsize=(7.5, 8.5))
    ax[0].plot(walk_lqr.time, walk_lqr.leg_a_angle, label="leg A, LQR")
    ax[0].plot(walk_lqr.time, walk_lqr.leg_b_angle, label="leg B, LQR")
    ax[0].plot(walk_ol.time, walk_ol.leg_a_angle, "k:", lw=0.8, label="leg A, open loop")
    ax[0].set_xlabel("time [s]")
    ax[0].set_ylabel("leg angle [rad]")
    ax[0].legend(fontsize=7, ncol=3)
    ax[0].set_title(f"(a) first {n_show} steps")
    ax[1].plot(df["step"], df["dq1_open"], "o-", ms=2, label="open loop")
    ax[1].plot(df["step"], df["dq1_lqr"], "s-", ms=2, label="LQR")
    ax[1].axhline(0.0, color="0.6", lw=0.5)
    ax[1].set_xlabel("step k")
    ax[1].set_ylabel("δq1 [rad]")
    ax[1].set_title("(b) hip-angle deviation on the section")
    ax[1].set_xlim(0, min(n_steps, 2 * max(10, _last_step(cmp))))
    ax[1].legend(fontsize=8)
    ax[2].plot(walk_lqr.time, walk_lqr.voltage, label="LQR (open-loop + feedback)")
    ax[2].plot(walk_ol.time, walk_ol.voltage, "k:", lw=0.8, label="open loop")
    ax[2].set_xlabel("time [s]")
    ax[2].set_ylabel("input voltage [V]")
    ax[2].set_title("(c) input voltage")
    ax[2].legend(fontsize=8)
    fig.tight_layout()

    s = cmp.summary()
    angles = pd.DataFrame(
        {
            "time_s": walk_lqr.time,
            "leg_a_angle_rad": walk_lqr.leg_a_angle,
            "leg_b_angle_rad": walk_lqr.leg_b_angle,
            "voltage_v": walk_lqr.voltage,
        }
    ).iloc[::5]
    numbers = {
        "open_loop_spectral_radius": d.open_loop_spectral_radius,
        "closed_loop_spectral_radius": d.closed_loop_spectral_radius,
        "steps_to_converge_open": s["steps_to_converge_open"],
        "steps_to_converge_lqr": s["steps_to_converge_lqr"],
        "dq1_initial_rad": float(cmp.dq0[0]),
        "K": d.K.ravel().tolist(),
        "r": d.r,
        "jacobian_agreement": d.lin.agreement,
    }
    faster = 0 <= s["steps_to_converge_lqr"] < s["steps_to_converge_open"] or (
        s["steps_to_converge_open"] < 0 <= s["steps_to_converge_lqr"]
    )
    note = (
        f"Ours (experimental robot, state-switched {d.u_star:+g} V input switched at mid-stance, "
        f"{d.q_star.size}-D section incl. the actuator's states): ρ(Φ) = "
        f"{d.open_loop_spectral_radius:.3f} open loop, "
        f"{d.closed_loop_spectral_radius:.3f} with LQR (r = {d.r:g}); from δq1 = "
        f"{cmp.dq0[0]:.2g} rad, ‖δq‖ < {cmp.tol:g} after {s['steps_to_converge_lqr']} steps "
        f"with LQR vs {s['steps_to_converge_open']} open loop. The chapter's printed Φ (ρ = 0.71) "
        "and F are not ours and are mutually inconsistent (docs/poincare.md)."
    )
    return FigureOutput(
        fig=fig,
        data=df,
        numbers=numbers,
        verdict="reproduced qualitatively" if faster else "differs",
        note=note,
        extra_data={"fig8_16_angles": angles},
    )


def _last_step(cmp) -> int:
    """Steps the slower run needs to converge (for the plot range)."""
    s = [k for k in (cmp.steps_to_converge_open, cmp.steps_to_converge_lqr) if k is not None]
    return max(s) if s else 50


def _head(tr, n: int):
    """The first ``n`` steps of a trajectory (for the time-domain replay)."""
    from dataclasses import replace

    k = min(n, tr.u.shape[0])
    return replace(tr, q=tr.q[: k + 1], u=tr.u[:k], dq_norm=tr.dq_norm[: k + 1])


@figure(
    "fig_basin",
    title="Basins on the Poincaré section: open loop, controllable basin and controllers",
    claim=(
        "Feedback on the Poincaré map is meant to enlarge the basin of attraction of the gait "
        "(the chapter's motivation; its analysis is left for future work there)."
    ),
)
def fig_basin(ctx: FigureContext) -> FigureOutput:
    import matplotlib.pyplot as plt
    import numpy as np

    from ipmc.walker.feedback import (
        chapter_experimental_map,
        compare_basins,
        design_feedback,
    )

    d = _design()
    d2 = design_feedback(chapter_experimental_map(inputs="amplitude+angle"))
    grid = 7 if ctx.quick else 15
    controllers = ("lqr", "gated-lqr", "mpc")
    # (design, slice, K = H): the amplitude on three slices, amplitude + switching angle on one
    rows = [(d, (0, 1), 2)] if ctx.quick else [(d, (0, 1), 2), (d, (0, 2), 2), (d, (1, 2), 2)]
    rows.append((d2, (0, 1), 1))
    comps = [
        compare_basins(
            dd,
            grid=grid,
            slice=sl,
            controllers=controllers,
            depth=k,
            horizon=k,
            workers=ctx.workers,
            scheduler=ctx.scheduler,
        )
        for dd, sl, k in rows
    ]
    names = list(comps[0].basins)
    fig, axes = plt.subplots(
        len(rows),
        len(names),
        figsize=(2.6 * len(names), 2.5 * len(rows) + 0.6),
        squeeze=False,
        sharey="row",
    )
    for r, c in enumerate(comps):
        c.plot(axes=axes[r])
        for a in axes[r][1:]:
            a.set_ylabel("")
        tag = "amplitude" if rows[r][0].n_inputs == 1 else "amplitude + angle"
        axes[r][0].set_ylabel(f"[{tag}, K = H = {rows[r][2]}]\n" + axes[r][0].get_ylabel())
    fig.suptitle(
        "blue: converges, light grey: neither (still walking, not yet converged), "
        "vermillion: falls",
        fontsize=9,
    )
    fig.tight_layout()
    frames, numbers = [], {"grid": grid, "controllers": list(controllers)}
    lines = []
    for (dd, sl, k), c in zip(rows, comps, strict=True):
        df = c.to_pandas()
        ni, nj = (dd.stride_map.state_names[q] for q in sl)
        df = df.rename(columns={f"d_{ni}": "d_i", f"d_{nj}": "d_j"})
        inp = "amplitude" if dd.n_inputs == 1 else "amplitude+angle"
        df.insert(0, "inputs", inp)
        df.insert(0, "slice", f"{ni}/{nj}")
        frames.append(df)
        tag = f"{ni}_{nj}" + ("" if dd.n_inputs == 1 else "_two_inputs")
        s = c.summary()
        for key, v in s.items():
            if key not in ("grid", "tol"):
                numbers[f"{key}__{tag}"] = v
        op = c.basins["open"]
        for name in ("gated-lqr", "mpc"):
            b = c.basins[name]
            both = op.converged & b.converged
            numbers[f"median_steps_open_basin_{name.replace('-', '_')}__{tag}"] = (
                float(np.median(b.steps[both])) if both.any() else None
            )
        numbers[f"median_steps_open_basin_open__{tag}"] = (
            float(np.median(op.steps[op.converged])) if op.converged.any() else None
        )
        lines.append(
            f"{ni} × {nj} ({inp}, K = H = {k}): areas open {s['basin_area_open']:.3g}, "
            f"controllable {s['basin_area_controllable']:.3g}, LQR {s['basin_area_lqr']:.3g}, "
            f"gated LQR {s['basin_area_gated_lqr']:.3g}, receding horizon "
            f"{s['basin_area_mpc']:.3g} ({100 * s['fraction_of_controllable_mpc']:.0f} % of "
            f"the controllable area); {s['n_first_step_falls']} of the "
            f"{s['n_outside_controllable']} starts outside the controllable basin fall in the "
            "first step under every admissible input."
        )
    data = pd.concat(frames, ignore_index=True)

    def contains_open(k: str) -> bool:  # point by point, on every slice
        return all(bool(np.all(c.basins[k].converged[c.basins["open"].converged])) for c in comps)

    numbers["mpc_contains_open_pointwise"] = contains_open("mpc")
    numbers["gated_lqr_contains_open_pointwise"] = contains_open("gated-lqr")
    numbers["mpc_contains_controllable_pointwise"] = all(
        bool(np.all(c.basins["mpc"].converged[c.basins["controllable"].converged])) for c in comps
    )
    never_shrinks = all(
        c.basins[k].area >= c.basins["open"].area for c in comps for k in ("gated-lqr", "mpc")
    )
    best = max(
        (min(c.summary()[f"fraction_of_controllable_{k}"] for c in comps), k)
        for k in ("lqr", "gated_lqr", "mpc")
    )
    numbers["best_controller"] = best[1]
    numbers["best_min_fraction_of_controllable"] = best[0]
    numbers["gated_and_mpc_never_shrink"] = bool(never_shrinks)
    note = (
        f"Slices ±2× the stability limits, {grid}×{grid} grid, convergence to ‖δq‖ < "
        f"{comps[0].tol:g} within 400 steps; controllable basin: K corrective steps over "
        "the admissible inputs (amplitudes −3, −2.5, 0, 3 V; with two inputs also the "
        "switching angles −0.04, 0, 0.04 rad), then the gated LQR (an inner approximation); "
        "receding horizon: H = K corrective steps over the same inputs, then the gated LQR "
        "or the LQR, earliest arrival in the gait neighbourhood. "
        + " ".join(lines)
        + f" The best controller ({best[1]}) reaches {100 * best[0]:.0f} % of the "
        "controllable area on every slice shown. "
        + (
            "The gated LQR's and the receding horizon's areas are ≥ the open loop's on every slice"
            if never_shrinks
            else "A controller's area is below the open loop's on some slice"
        )
        + (
            "; the receding horizon contains the open-loop and the controllable basin point "
            "by point (as its construction guarantees on the nominal map)."
            if numbers["mpc_contains_open_pointwise"]
            and numbers["mpc_contains_controllable_pointwise"]
            else "; the receding horizon misses an open-loop or controllable start somewhere."
        )
        + " The ungated LQR's saturated corrections far from the gait lose starts "
        "(docs/poincare.md §4)."
    )
    enlarges = any(
        c.basins[k].area > c.basins["open"].area for c in comps for k in ("gated-lqr", "mpc")
    )
    verdict = "reproduced qualitatively" if never_shrinks and enlarges else "differs"
    return FigureOutput(fig=fig, data=data, numbers=numbers, verdict=verdict, note=note)


__all__ = ["fig8_16", "fig_basin"]
