"""Tests of ipmc.walker.feedback, the gait-control figures and CLI (chapter §8.4.2.2–8.4.2.3).

References: the gait's eigenvalues (``find_gait``: settling, then one-step central differences
of ``poincare.linearize`` with the walker's scales) as a second estimate of Φ's spectrum; the linear model (I − A)⁻¹ d for the steady offset under a parameter
mismatch; the walker's integrator (continuous run) against the step-by-step map.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from ipmc import poincare as pc
from ipmc.walker.feedback import (
    CHAPTER_COMPONENTS,
    chapter_experimental_map,
    closed_loop_walk,
    compare_basins,
    compare_runs,
    design_feedback,
    make_map,
)


@pytest.fixture(scope="module")
def design():
    return design_feedback(chapter_experimental_map())


def test_phi_matches_gait_eigenvalues(design):
    # the design reuses the gait's linearisation (one solver, one linearisation)
    assert design.gait.linearization is design.lin
    assert design.gait.fixed is design.fixed
    assert isinstance(design.stride_map, pc.ReturnMap)
    # second estimate of the spectrum: the walker's jacobian with a 10× larger step
    from ipmc.walker.gait import jacobian

    J = jacobian(design.stride_map, design.q_star, design.u_star, rel_step=1e-5)
    lam = np.sort(np.abs(design.lin.eigenvalues))[::-1]
    lam_j = np.sort(np.abs(np.linalg.eigvals(J)))[::-1]
    assert lam.size == lam_j.size == len(design.stride_map.state_names)
    assert np.allclose(lam, lam_j, atol=1e-4)
    # third, without differences: a small perturbation iterated on the nonlinear map decays
    # like ρ(Φ)^k (power iteration); the growth ratio over steps 40–80 gives ρ
    q = design.q_star + 1e-6 * np.ones(design.q_star.size) * np.abs(design.q_star)
    dev = []
    for _ in range(80):
        q = design.stride_map.step(q, design.u_star)
        dev.append(np.linalg.norm((q - design.q_star) / np.maximum(np.abs(design.q_star), 1e-3)))
    rho_sim = (dev[79] / dev[39]) ** (1 / 40)
    assert rho_sim == pytest.approx(design.open_loop_spectral_radius, abs=0.01)
    # the check: two finite-difference step sizes agree to 1e-5 relative
    assert design.lin.agreement < 1e-5
    # the fixed point is one: P(q*, u*) = q*
    q1 = design.stride_map.step(design.q_star, design.u_star)
    assert np.max(np.abs(q1 - design.q_star)) < 1e-9


def test_lqr_closed_loop_is_faster(design):
    acl = design.lin.Phi - design.lin.Gamma @ design.K
    assert pc.spectral_radius(acl) == pytest.approx(design.closed_loop_spectral_radius, rel=1e-9)
    assert design.closed_loop_spectral_radius < design.open_loop_spectral_radius < 1.0
    # Q follows the chapter's rule from the stability limits
    assert np.allclose(np.diag(design.Q), 1.0 / design.limits.limits**2)
    # the limits are real: on each side of the hip angle, 0.99x the found limit survives the
    # trial's n_steps and 1.01x falls (the bisection's bracket is 1e-3 relative)
    lim = design.limits
    for sign, edge in ((1, lim.positive[0]), (-1, lim.negative[0])):
        for factor, falls in ((0.99, False), (1.01, True)):
            q = design.q_star.copy()
            q[0] += sign * edge * factor
            tr = pc.simulate(design.stride_map, design.open_loop, q, lim.n_steps)
            assert tr.fell is falls, (sign, factor)
    assert lim.limits[0] == min(lim.positive[0], lim.negative[0])


def test_lqr_converges_in_fewer_steps(design):
    cmp = compare_runs(design, n_steps=300)
    assert not cmp.open.fell and not cmp.lqr.fell
    so, sl = cmp.steps_to_converge_open, cmp.steps_to_converge_lqr
    assert sl is not None and so is not None and sl < so
    df = cmp.to_pandas()
    assert list(df.columns[:4]) == ["step", "dq1_open", "dq1_lqr", "voltage_lqr_v"]
    assert np.nanmax(np.abs(df["voltage_lqr_v"])) <= 3.0
    # convergence is measured on the chapter's three components
    assert np.allclose(
        cmp.lqr.dq_norm, np.linalg.norm((cmp.lqr.q - design.q_star)[:, CHAPTER_COMPONENTS], axis=1)
    )


def test_push_is_rejected_faster(design):
    push = pc.Push(at_step=20, dq=[0.0, 0.01, 0.0])
    cmp = compare_runs(design, [0.0], n_steps=300, pushes=[push])
    assert cmp.open.dq_norm[20] == pytest.approx(0.01, abs=1e-7)  # pushed off the gait at step 20
    assert cmp.steps_to_converge_lqr < cmp.steps_to_converge_open


class _ClosedLoop:
    """The plant under a per-step controller as an autonomous map (for Newton)."""

    def __init__(self, plant, controller):
        self.plant, self.controller = plant, controller
        self.state_names = plant.state_names

    def step(self, q, u):
        return self.plant.step(q, float(self.controller(q, 0)[0]))


def test_mismatch_settles_on_the_newton_fixed_point(design):
    # the plant has a 2 % heavier hip; the controller keeps the nominal design. Both runs must
    # settle on the fixed point Newton finds for the plant under that controller (second method).
    plant = chapter_experimental_map(m_hip=1.02 * design.stride_map.params.m_hip)
    cmp = compare_runs(design, [0.0], n_steps=500, plant=plant)
    assert not cmp.open.fell and not cmp.lqr.fell
    for tr, ctrl in ((cmp.open, design.open_loop), (cmp.lqr, design.controller)):
        fp = pc.fixed_point(_ClosedLoop(plant, ctrl), 0.0, design.q_star)
        assert np.allclose(tr.q[-1][:3], fp.q[:3], atol=1e-6)
    off_open = np.linalg.norm((cmp.open.q[-1] - design.q_star)[:3])
    off_lqr = np.linalg.norm((cmp.lqr.q[-1] - design.q_star)[:3])
    assert off_open > 1e-4  # the mismatch moves the gait
    assert off_lqr < off_open  # feedback reduces the offset (no integral action: not to 0)


def test_time_history_replays_the_map(design):
    cmp = compare_runs(design, n_steps=8)
    walk = closed_loop_walk(design.stride_map, cmp.lqr)
    assert not walk.fell and walk.n_steps == 8
    steps = walk.steps
    assert np.allclose(steps["hip_angle_rad"], cmp.lqr.q[1:, 0], atol=1e-8)
    assert np.allclose(steps["stance_rate_post_rad_per_s"], cmp.lqr.q[1:, 1], atol=1e-7)
    assert np.allclose(steps["swing_rate_post_rad_per_s"], cmp.lqr.q[1:, 2], atol=1e-7)
    # the applied voltage magnitude of step k is the controller's u_k
    v0 = np.abs(walk.voltage[(walk.time > 1e-6) & (walk.time < steps["t_impact_s"].iloc[0] - 1e-6)])
    assert np.allclose(v0, abs(cmp.lqr.u[0, 0]), atol=1e-9)


def test_basin_lqr_does_not_enlarge_it(design):
    # The issue asked to show "LQR basin ≥ open loop"; for our walker it is not so (docs §4).
    # What is true and tested: (1) in the limit of a tiny gain (r = 1e4) the LQR basin is the
    # open-loop basin; (2) with r = 1 and ±3 V the LQR basin is smaller; (3) limiting the
    # feedback's authority to ±0.25 V about u* gives back at least what the ±3 V law loses.
    kw = dict(grid=7, slice=(1, 2), n_steps=300, controllable=False)
    c = compare_basins(design, **kw)
    b_open, b_lqr = c.basins["open"], c.basins["lqr"]
    assert 0.0 < b_open.fraction < 1.0  # the slice reaches beyond the basin
    assert b_lqr.area < b_open.area
    K_tiny, _, _ = pc.dlqr(design.lin.Phi, design.lin.Gamma, design.Q, 1e4)
    tiny = replace(
        design,
        K=K_tiny,
        controller=pc.LinearFeedback(
            K=K_tiny, q_star=design.q_star, u_star=design.u_star, u_min=-3.0, u_max=3.0
        ),
    )
    assert np.max(np.abs(K_tiny)) < 0.02 * np.max(np.abs(design.K))
    b_tiny = compare_basins(tiny, **kw).basins["lqr"]
    assert np.array_equal(b_tiny.converged, b_open.converged)
    b_small = compare_basins(design.with_limits(0.25), **kw).basins["lqr"]
    assert b_small.area >= b_lqr.area


@pytest.mark.slow
def test_basin_fine_grids(design):
    small = design.with_limits(0.25)
    for sl in ((0, 1), (0, 2), (1, 2)):
        c = compare_basins(design, grid=15, slice=sl, controllable=False)
        b_open, b_lqr = c.basins["open"], c.basins["lqr"]
        b_small = compare_basins(small, grid=15, slice=sl, controllable=False).basins["lqr"]
        assert b_lqr.area < b_open.area, sl
        assert b_small.area >= b_lqr.area, sl


def test_make_map_errors():
    from ipmc.errors import ParameterError

    with pytest.raises(ParameterError, match="preset"):
        make_map("nope")
    with pytest.raises(ParameterError, match="u_limits"):
        design_feedback(chapter_experimental_map(), u_limits=(-4.0, 3.0))


def test_figures_quick(quick_report, quick_record):
    # the figures of the shared ``reproduce --quick`` run (conftest.py)
    import pandas as pd

    rec = quick_record("fig8_16")
    assert rec.ok, rec.error
    df = pd.read_csv(quick_report / "fig8_16.csv")
    assert list(df.columns[:4]) == ["step", "dq1_open", "dq1_lqr", "voltage_lqr_v"]
    n = rec.numbers
    assert 0 <= n["steps_to_converge_lqr"] < n["steps_to_converge_open"]
    assert n["closed_loop_spectral_radius"] < n["open_loop_spectral_radius"]
    rec = quick_record("fig_basin")
    assert rec.ok, rec.error
    db = pd.read_csv(quick_report / "fig_basin.csv")
    cols = {"slice", "d_i", "d_j", "converged_open", "converged_controllable", "converged_lqr"}
    assert cols | {"converged_gated_lqr", "converged_mpc"} <= set(db.columns)
    n = rec.numbers
    g = n["grid"]
    assert len(db) == 2 * g * g  # quick: one slice with the amplitude, one with both inputs
    assert sorted(db["inputs"].unique()) == ["amplitude", "amplitude+angle"]
    tag = "hip_angle_stance_rate"
    one = db[db["inputs"] == "amplitude"]
    assert n[f"basin_fraction_lqr__{tag}"] == pytest.approx(one["converged_lqr"].mean())
    # the controllable basin contains the open loop's (by construction, checked on the table);
    # the receding horizon (H = K, same inputs) contains both, point by point, on both rows —
    # the never-shrinking property on the walker's exact map
    assert (db["converged_controllable"] >= db["converged_open"]).all()
    assert (db["converged_mpc"] >= db["converged_controllable"]).all()
    assert n["mpc_contains_open_pointwise"] and n["mpc_contains_controllable_pointwise"]
    assert n["gated_and_mpc_never_shrink"] is True  # areas ≥ the open loop's
    assert n[f"n_first_step_falls__{tag}"] <= n[f"n_outside_controllable__{tag}"]


def test_cli_gait_control_json():
    from typer.testing import CliRunner

    from ipmc.cli import app

    res = CliRunner().invoke(
        app,
        [
            "gait-control",
            "--json",
            "--basin",
            "3",
            "--steps",
            "300",
            "--disturb",
            "initial:0.002",
            "--controller",
            "lqr,gated-lqr",
            "--controller",
            "mpc",
        ],
    )
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    for key in (
        "Phi",
        "Gamma",
        "K",
        "open_loop_spectral_radius",
        "closed_loop_spectral_radius",
        "steps_to_converge_open",
        "steps_to_converge_lqr",
        "basin_area_open",
        "basin_area_lqr",
    ):
        assert key in d
    Phi, Gamma, K = np.array(d["Phi"]), np.array(d["Gamma"])[:, None], np.array(d["K"])[None, :]
    assert d["closed_loop_spectral_radius"] == pytest.approx(pc.spectral_radius(Phi - Gamma @ K))
    assert d["steps_to_converge_lqr"] < d["steps_to_converge_open"]
    assert d["initial_deviation"][0] == 0.002
    # the controllable basin contains the open loop's; each controller is reported
    assert d["basin_area_controllable"] >= d["basin_area_open"]
    for k in ("gated_lqr", "mpc", "lqr"):
        assert d[f"fraction_of_controllable_{k}"] >= 0.0
        assert d[f"basin_area_{k}"] == pytest.approx(
            d[f"fraction_of_controllable_{k}"] * d["basin_area_controllable"]
        )
    assert isinstance(d["n_first_step_falls"], int)


def test_cli_rejects_nan_options():
    from typer.testing import CliRunner

    from ipmc.cli import app

    for opt in ("--tol", "--r", "--du-max"):
        res = CliRunner().invoke(app, ["gait-control", opt, "nan"])
        assert res.exit_code == 2, (opt, res.output)
        assert "finite" in res.output


def test_cli_bad_disturbance():
    from ipmc.cli import main

    with pytest.raises(SystemExit) as e:
        main(["gait-control", "--disturb", "wind:3"])
    assert e.value.code == 1
