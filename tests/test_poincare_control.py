"""Control beyond the chapter: controllable basin, two-input Γ, gated LQR, receding horizon.

References: closed-form reachable sets of a scalar affine map with a bounded input; a second
construction of the switching-angle derivative (two walkers built with the switching angle as
a *drive parameter*, not through the per-step input path); the sets computed on the walker
itself for the "open loop loses, receding horizon recovers" start.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ipmc import poincare as pc
from ipmc.errors import DataError, ParameterError
from ipmc.poincare import (
    GatedFeedback,
    LinearFeedback,
    LinearReturnMap,
    OpenLoop,
    RecedingHorizon,
    basin,
    controllable_basin,
    dlqr,
    simulate,
)


# --------------------------------------------------------------------------------------------
# toy maps with closed-form answers
# --------------------------------------------------------------------------------------------
def _toy():
    # q1⁺ = 0.9 q1 + u, q2⁺ = 0.5 q2, falls when |q⁺| > 1 in a component
    return LinearReturnMap(np.diag([0.9, 0.5]), np.array([[1.0], [0.0]]), fall_radius=1.0)


def test_controllable_basin_closed_form_and_nesting():
    m = _toy()
    xs = np.linspace(-2.0, 2.0, 11)
    kw = dict(q_star=[0, 0], half_width=(2.0, 0.01), n_steps=120, tol=1e-3)
    b_open = basin(m, OpenLoop(0.0), (0, 1), (11, 1), **kw)
    # open loop: the first step must stay inside, |0.9 q| ≤ 1
    assert b_open.converged[:, 0].tolist() == (np.abs(xs) <= 1 / 0.9).tolist()
    b1 = controllable_basin(m, (0, 1), (11, 1), u_star=0.0, inputs=[-0.5, 0.0, 0.5], depth=1, **kw)
    # one corrective step of |u| ≤ 0.5: |0.9 q − 0.5| ≤ 1 ⇔ |q| ≤ 1.5/0.9; afterwards |q| ≤ 1
    # and the open loop converges: X_1 = {|q| ≤ 1.667} exactly (the extreme input is optimal)
    assert b1.converged[:, 0].tolist() == (np.abs(xs) <= 1.5 / 0.9).tolist()
    assert np.all(b1.converged >= b_open.converged)
    b0 = controllable_basin(m, (0, 1), (11, 1), u_star=0.0, inputs=[-0.5, 0.0, 0.5], depth=0, **kw)
    assert np.array_equal(b0.converged, b_open.converged)  # K = 0 is the open loop
    # a coarser input set gives a subset (nested grids → nested sets)
    b_coarse = controllable_basin(m, (0, 1), (11, 1), u_star=0.0, inputs=[0.0], depth=1, **kw)
    assert np.array_equal(b_coarse.converged, b_open.converged)


def test_controllable_basin_through_the_sweep_engine_matches(tmp_path):
    m = _toy()
    kw = dict(q_star=[0, 0], half_width=(2.0, 0.5), n_steps=60, tol=1e-2, u_star=0.0, depth=2)
    serial = controllable_basin(m, (0, 1), (9, 3), inputs=[-0.5, 0.0, 0.5], **kw)
    par = controllable_basin(
        m,
        (0, 1),
        (9, 3),
        inputs=[-0.5, 0.0, 0.5],
        executor="processes",
        workers=2,
        store=str(tmp_path / "c.sqlite"),
        **kw,
    )
    assert np.array_equal(par.converged, serial.converged)
    assert np.array_equal(par.steps, serial.steps)
    with pytest.raises(ParameterError, match="depth"):
        controllable_basin(m, (0, 1), (3, 3), inputs=[0.0], **{**kw, "depth": -1})


def test_gated_feedback_and_receding_horizon_toy():
    # unstable q⁺ = 1.5 q + u, |u| ≤ 0.5: recoverable iff |q| < 1 (b u_max / (a − 1))
    m = LinearReturnMap(np.array([[1.5]]), np.array([[1.0]]), fall_radius=4.0)
    K, S, _ = dlqr(m.Phi, m.Gamma, np.eye(1), 1.0)
    lqr = LinearFeedback(K=K, q_star=[0.0], u_star=0.0, u_min=-0.5, u_max=0.5)
    g = pc.gate_feedback(m, lqr, S, n_samples=4, n_steps=20)
    # the gate ends where the linear input reaches the limit: |K q| = 0.5 (within bisection)
    q_sat = 0.5 / K[0, 0]
    assert np.sqrt(g.level / S[0, 0]) == pytest.approx(q_sat, rel=0.05)
    assert np.sqrt(g.level / S[0, 0]) <= q_sat * (1 + 1e-12)
    mpc = RecedingHorizon(
        pmap=m,
        warm_start=lqr,
        S=S,
        Q=np.eye(1),
        R=np.eye(1),
        candidates=np.array([[-0.5], [0.0], [0.5]]),
        horizon=2,
        gate=g,
        lookahead=60,
    )
    tr = simulate(m, mpc, [0.95], 80, q_star=[0.0])
    assert not tr.fell and tr.dq_norm[-1] < 1e-6  # H = 2 steps, then the saturated LQR
    tr_open = simulate(m, OpenLoop(0.0), [0.95], 80, q_star=[0.0])
    assert tr_open.fell
    with pytest.raises(ParameterError, match="level"):
        GatedFeedback(feedback=lqr, S=S, level=float("nan"))


# --------------------------------------------------------------------------------------------
# the receding horizon never loses an open-loop start (a property, checked on grids)
# --------------------------------------------------------------------------------------------
def _spiral(rho: float, angle: float, fall: float) -> LinearReturnMap:
    """q⁺ = ρ R(angle) q + [1, 0.3]ᵀ u, falling outside |q_i| ≤ fall (a stable, slow spiral)."""
    c, s = np.cos(angle), np.sin(angle)
    Phi = rho * np.array([[c, -s], [s, c]])
    return LinearReturnMap(Phi, np.array([[1.0], [0.3]]), fall_radius=fall)


def _mpc(m, tail_K, u_max, *, horizon=2, replan_every=1, gate=True, tol=1e-2, n=60):
    K = np.atleast_2d(tail_K)
    lqr = LinearFeedback(K=K, q_star=[0.0, 0.0], u_star=0.0, u_min=-u_max, u_max=u_max)
    S = np.eye(2)
    g = GatedFeedback(feedback=lqr, S=S, level=0.05) if gate else None
    C = np.array([[-u_max], [0.0], [u_max]])
    rh = RecedingHorizon(
        pmap=m,
        warm_start=lqr,
        S=S,
        Q=np.eye(2),
        R=np.eye(1),
        candidates=C,
        horizon=horizon,
        gate=g,
        tol=tol,
        lookahead=n,
        replan_every=replan_every,
    )
    return rh, C


def _check_never_loses(m, rh, C, *, half=1.2, grid=7, tol=1e-2, n=60):
    """The three set relations the docstring proves, on a grid of starts."""
    kw = dict(q_star=[0.0, 0.0], half_width=(half, half), n_steps=n, tol=tol)
    b_open = basin(m, OpenLoop(0.0), (0, 1), (grid, grid), **kw)
    b_mpc = basin(m, rh, (0, 1), (grid, grid), **kw)
    b_ctrl = controllable_basin(
        m, (0, 1), (grid, grid), u_star=0.0, inputs=C, depth=rh.horizon, tail=rh.tails[0], **kw
    )
    # every start the open loop brings to T is brought there, in at most as many steps
    assert np.all(b_mpc.converged[b_open.converged])
    assert np.all(b_mpc.steps[b_open.converged] <= b_open.steps[b_open.converged])
    # and every start of the controllable basin X_K (same inputs, K = H, same tail)
    assert np.all(b_mpc.converged[b_ctrl.converged])
    assert np.all(b_mpc.steps[b_ctrl.converged] <= b_ctrl.steps[b_ctrl.converged])
    return b_open, b_mpc, b_ctrl


def test_receding_horizon_contains_open_loop_and_controllable_basins_grid():
    m = _spiral(0.8, 0.8, 1.0)
    kw = dict(q_star=[0.0, 0.0], half_width=(1.4, 1.4), n_steps=60, tol=1e-2)
    # a good tail (the LQR of the linear map, gated) and a deliberately destabilising one
    K, _, _ = dlqr(m.Phi, m.Gamma, np.eye(2), 1.0)
    for tail_K, gate, replan in ((K, True, 1), (-3.0 * K, False, 0)):
        rh, C = _mpc(m, tail_K, 0.4, gate=gate, replan_every=replan)
        b_open, b_mpc, _ = _check_never_loses(m, rh, C, half=1.4)
        assert 0 < b_open.fraction < 1  # the open loop loses part of the window
        if gate:  # the MPC gains starts and converges faster (medians over the open basin)
            assert b_mpc.converged.sum() > b_open.converged.sum()
            s_open, s_mpc = b_open.steps[b_open.converged], b_mpc.steps[b_open.converged]
            assert np.median(s_mpc) < np.median(s_open)
        else:  # the destabilising law alone loses open-loop starts: the guarantee is real
            b_bad = basin(m, rh.warm_start, (0, 1), (7, 7), **kw)
            assert np.sum(b_open.converged & ~b_bad.converged) > 0.5 * b_open.converged.sum()


@settings(max_examples=5, deadline=None, derandomize=True)
@given(
    rho=st.floats(0.6, 0.9),
    angle=st.floats(0.0, 1.0),
    u_max=st.floats(0.05, 0.4),
    gain=st.floats(-3.0, 1.0),
    horizon=st.integers(1, 2),
    replan_every=st.integers(0, 2),
)
def test_receding_horizon_never_loses_an_open_loop_start_property(
    rho, angle, u_max, gain, horizon, replan_every
):
    m = _spiral(rho, angle, 1.0)
    K, _, _ = dlqr(m.Phi, m.Gamma, np.eye(2), 1.0)
    rh, C = _mpc(m, gain * K, u_max, horizon=horizon, replan_every=replan_every, gate=gain > 0)
    _check_never_loses(m, rh, C, half=1.4, grid=5)


def test_receding_horizon_plan_and_validation():
    m = _spiral(0.9, 0.4, 1.0)
    K, _, _ = dlqr(m.Phi, m.Gamma, np.eye(2), 1.0)
    rh, C = _mpc(m, K, 0.2)
    assert rh.n_plans == 1 + 2 * (1 + 3 + 9)  # open loop + two tails × Σ 3^d
    # in T: nothing to plan; outside every window: no plan (the first step falls)
    assert rh.plan(np.array([0.001, 0.0]))[1] == 0
    inputs, steps = rh.plan(np.array([5.0, 5.0]))
    assert steps is None and inputs.tolist() == [[0.0]]
    # a plan's inputs, replayed open loop on the map, reach T at its arrival step (not earlier)
    q0 = np.array([0.8, -0.5])
    inputs, steps = rh.plan(q0)
    x = q0
    for t, u in enumerate(inputs):
        assert np.all(np.abs(u) <= 0.2 + 1e-12)
        assert np.linalg.norm(x) >= 1e-2 or t == 0
        x = m.step(x, u)
    assert steps == inputs.shape[0] and np.linalg.norm(x) < 1e-2
    lqr = rh.warm_start
    kw = dict(pmap=m, warm_start=lqr, S=np.eye(2), Q=np.eye(2), R=np.eye(1), candidates=C)
    with pytest.raises(ParameterError, match="replan_every"):
        RecedingHorizon(**kw, replan_every=-1)
    with pytest.raises(ParameterError, match="components"):
        RecedingHorizon(**kw, components=(2,))
    with pytest.raises(ParameterError, match="tol"):
        RecedingHorizon(**kw, tol=0.0)
    with pytest.raises(ParameterError, match="lookahead"):
        RecedingHorizon(**kw, lookahead=0)


def test_controller_basins_through_the_sweep_engine_match_serial(tmp_path):
    m = _spiral(0.9, 0.4, 1.0)
    K, _, _ = dlqr(m.Phi, m.Gamma, np.eye(2), 1.0)
    rh, _ = _mpc(m, K, 0.2)
    kw = dict(q_star=[0.0, 0.0], half_width=(1.2, 1.2), n_steps=60, tol=1e-2)
    for ctrl in (rh, rh.gate):
        serial = basin(m, ctrl, (0, 1), (5, 4), **kw)
        par = basin(
            m,
            ctrl,
            (0, 1),
            (5, 4),
            executor="processes",
            workers=2,
            store=str(tmp_path / f"{type(ctrl).__name__}.sqlite"),
            **kw,
        )
        assert np.array_equal(par.converged, serial.converged)
        assert np.array_equal(par.fell, serial.fell)
        assert np.array_equal(par.steps, serial.steps)


# --------------------------------------------------------------------------------------------
# the walker
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def walker():
    from ipmc.walker.feedback import CHAPTER_COMPONENTS, chapter_experimental_map, design_feedback

    d = design_feedback(chapter_experimental_map(), limit_steps=5)
    g = d.gated(n_samples=8, n_steps=20)
    lim = d.limits.limits
    kw = dict(
        q_star=d.q_star,
        half_width=(2 * lim[0], 2 * lim[1]),
        n_steps=300,
        tol=1e-3,
        components=CHAPTER_COMPONENTS,
    )
    b_open = basin(d.stride_map, d.open_loop, (0, 1), (7, 7), **kw)
    U = np.array([[-3.0], [-2.5], [0.0], [3.0]])
    b_ctrl = controllable_basin(
        d.stride_map, (0, 1), (7, 7), u_star=d.u_star_inputs, inputs=U, depth=2, tail=g, **kw
    )
    return d, g, b_open, b_ctrl


def test_controllable_basin_contains_the_open_loop_basin(walker):
    _, _, b_open, b_ctrl = walker
    assert 0 < b_open.fraction < 1
    assert np.all(b_ctrl.converged[b_open.converged])  # X_K ⊇ open-loop basin
    assert b_ctrl.area >= b_open.area


def test_receding_horizon_recovers_a_start_open_loop_loses(walker):
    from ipmc.walker.feedback import CHAPTER_COMPONENTS

    d, g, b_open, b_ctrl = walker
    gained = np.argwhere(b_ctrl.converged & ~b_open.converged)
    assert gained.size, "the controllable basin should exceed the open loop on this grid"
    a, b = gained[0]
    q0 = d.q_star.copy()
    q0[0] += b_open.axis_i[a]
    q0[1] += b_open.axis_j[b]
    kw = dict(q_star=d.q_star, stop_tol=1e-3, components=CHAPTER_COMPONENTS)
    tr_open = simulate(d.stride_map, d.open_loop, q0, 300, **kw)
    assert tr_open.fell or tr_open.dq_norm[-1] >= 1e-3
    mpc = d.receding_horizon(horizon=2, levels=3, gate=g, lookahead=300, replan_every=0)
    tr = simulate(d.stride_map, mpc, q0, 300, **kw)
    assert not tr.fell and tr.dq_norm[-1] < 1e-3
    assert np.all(np.abs(tr.u[:, 0]) <= 3.0 + 1e-12)


def test_receding_horizon_reaches_open_loop_starts_no_later_on_the_walker(walker):
    from ipmc.walker.feedback import CHAPTER_COMPONENTS

    d, g, b_open, _ = walker
    # the three open-loop starts that converge slowest (the hardest for the guarantee)
    idx = np.argwhere(b_open.converged)
    slowest = idx[np.argsort(b_open.steps[b_open.converged])[-3:]]
    mpc = d.receding_horizon(horizon=2, levels=3, gate=g, lookahead=300, replan_every=0)
    kw = dict(q_star=d.q_star, stop_tol=1e-3, components=CHAPTER_COMPONENTS)
    for a, b in slowest:
        q0 = d.q_star.copy()
        q0[0] += b_open.axis_i[a]
        q0[1] += b_open.axis_j[b]
        tr = simulate(d.stride_map, mpc, q0, 300, **kw)
        assert not tr.fell
        assert tr.steps_to_converge(1e-3) <= b_open.steps[a, b]


@pytest.mark.slow
def test_receding_horizon_basin_contains_controllable_and_open_basins_on_the_walker(walker):
    from ipmc.walker.feedback import CHAPTER_COMPONENTS

    d, g, b_open, b_ctrl = walker
    lim = d.limits.limits
    kw = dict(
        q_star=d.q_star,
        half_width=(2 * lim[0], 2 * lim[1]),
        n_steps=300,
        tol=1e-3,
        components=CHAPTER_COMPONENTS,
    )
    # the fixture's controllable basin: inputs {−3, −2.5, 0, 3} V, K = 2, tail the gated LQR
    mpc = d.receding_horizon(horizon=2, levels=3, gate=g, lookahead=300, replan_every=0)
    assert mpc.candidates.ravel().tolist() == [-3.0, -2.5, 0.0, 3.0]
    b_mpc = basin(d.stride_map, mpc, (0, 1), (7, 7), **kw)
    assert np.all(b_mpc.converged[b_open.converged])
    assert np.all(b_mpc.steps[b_open.converged] <= b_open.steps[b_open.converged])
    assert np.all(b_mpc.converged[b_ctrl.converged])
    assert np.all(b_mpc.steps[b_ctrl.converged] <= b_ctrl.steps[b_ctrl.converged])


def test_gated_lqr_is_lqr_inside_and_open_loop_outside(walker):
    d, g, _, _ = walker
    assert g.level > 0
    # inside: a deviation at 1 % of the gate's level gives exactly the LQR input
    z = np.zeros(d.q_star.size)
    z[0] = 1.0
    dq = z * np.sqrt(0.01 * g.level / (z @ d.S @ z))
    q_in = d.q_star + dq
    assert g.active(q_in)
    assert np.array_equal(g(q_in, 0), d.controller(q_in, 0))
    assert not np.allclose(g(q_in, 0), d.u_star_inputs)  # the feedback does act there
    # outside: twice the gate's radius (V = 4 × level) gives u* although the LQR would act
    q_out = d.q_star + 20.0 * dq
    assert not g.active(q_out)
    assert np.array_equal(g(q_out, 0), d.u_star_inputs)
    assert not np.allclose(d.controller(q_out, 0), d.u_star_inputs)


def test_two_input_gamma_against_switching_angle_finite_difference():
    from ipmc.walker.drives import StanceAngleSwitch
    from ipmc.walker.feedback import chapter_experimental_map, design_feedback
    from ipmc.walker.map import StrideMap

    m2 = chapter_experimental_map(inputs="amplitude+angle")
    d = design_feedback(m2, limit_steps=3)
    assert d.K.shape == (2, m2.dim)
    assert d.closed_loop_spectral_radius < 1.0
    # second construction: the angle as the drive's (model-wide) parameter, ±h
    h = 1e-4
    kw = dict(coupling="full")
    mp = StrideMap(m2.params, m2.actuator, StanceAngleSwitch(angle=h, amplitude=-2.5), **kw)
    mm = StrideMap(m2.params, m2.actuator, StanceAngleSwitch(angle=-h, amplitude=-2.5), **kw)
    fd = (mp.step(d.q_star) - mm.step(d.q_star)) / (2 * h)
    assert np.allclose(d.lin.Gamma[:, 1], fd, rtol=1e-4, atol=1e-9 * np.max(np.abs(fd)))
    # the amplitude column equals the one-input design's Γ
    d1 = design_feedback(chapter_experimental_map(), limit_steps=3)
    assert np.allclose(d.lin.Gamma[:, 0], d1.lin.Gamma[:, 0], rtol=1e-6)
    with pytest.raises(ParameterError, match="angle_range"):
        m2.step(d.q_star, [-2.5, 0.2])
    with pytest.raises(ParameterError, match="StanceAngleSwitch"):
        from ipmc.walker import Passive, WalkerParams

        StrideMap(WalkerParams.goswami(), None, Passive(), inputs="amplitude+angle")


# --------------------------------------------------------------------------------------------
# the gate's level against closed forms; the controller's memory (fast, for mutation runs)
# --------------------------------------------------------------------------------------------
Q0, U0 = 0.7, 0.2  # a fixed point away from the origin (catches sign errors in q − q*)


def _scalar_lqr(a=1.5, u_max=0.5, fall=None):
    m = LinearReturnMap(
        np.array([[a]]), np.array([[1.0]]), q_star=[Q0], u_star=U0, fall_radius=fall
    )
    K, S, _ = dlqr(m.Phi, m.Gamma, np.eye(1), 1.0)
    lo, hi = (None, None) if u_max is None else (U0 - u_max, U0 + u_max)
    return m, K, S, LinearFeedback(K=K, q_star=[Q0], u_star=U0, u_min=lo, u_max=hi)


def test_gate_level_closed_forms():
    m, K, S, lqr = _scalar_lqr()
    # saturation: c_sat = (u_max / K)² S; three doublings from c_sat / 2³ all pass, so the
    # search ends at c_sat / 2 without bisecting (every level below c_sat is valid here)
    c_sat = (0.5 / K[0, 0]) ** 2 * S[0, 0]
    g = pc.gate_feedback(m, lqr, S, n_samples=3, max_doublings=3, bisections=0)
    assert g.level == pytest.approx(c_sat / 2, rel=1e-12)
    g4 = pc.gate_feedback(m, lqr, S, n_samples=3, max_doublings=40, bisections=0)
    # 20 doublings from c_sat / 2²⁰ reach c_sat itself (the input just at its limit is
    # admissible); the next doubling passes c_sat, and no bisection is asked for
    assert g4.level == pytest.approx(c_sat, rel=1e-12)
    # falls instead of saturation: no input limits, q falls when |q⁺| > 1; the closed loop
    # q⁺ = (a − K) q leaves first from the ellipsoid's edge: |q| ≤ 1/(a − K)
    m2, K2, S2, lqr2 = _scalar_lqr(a=1.5, u_max=None, fall=1.0)
    g2 = pc.gate_feedback(m2, lqr2, S2, n_samples=3, bisections=12)
    q_edge = np.sqrt(g2.level / S2[0, 0])
    assert q_edge == pytest.approx(1.0 / (1.5 - K2[0, 0]), rel=2e-3)
    assert q_edge <= 1.0 / (1.5 - K2[0, 0])
    # a fall radius that even the closed loop's first step at the smallest level violates
    m3, K3, S3, lqr3 = _scalar_lqr(a=1.5, u_max=0.5, fall=1e-9)
    assert pc.gate_feedback(m3, lqr3, S3, n_samples=2).level == 0.0
    for kw in ({"n_samples": 0}, {"n_steps": 0}, {"max_doublings": 0}, {"bisections": -1}):
        with pytest.raises(ParameterError):
            pc.gate_feedback(m, lqr, S, **kw)


def test_gated_feedback_switches_at_its_level():
    _, K, S, lqr = _scalar_lqr()
    d_edge = np.array([0.2])
    g = GatedFeedback(feedback=lqr, S=S, level=float(d_edge @ S @ d_edge))  # |δq| ≤ 0.2
    q_in, q_edge, q_out = Q0 + np.array([0.1]), Q0 + d_edge, Q0 + np.array([0.2 + 1e-9])
    assert g.active(q_edge) and not g.active(q_out)
    assert g(q_in, 0) == pytest.approx(U0 - K[0, 0] * 0.1)
    assert g(q_out, 0).tolist() == [U0]
    g0 = GatedFeedback(feedback=lqr, S=S, level=0.0)  # a zero level is allowed: q* only
    assert g0.active(np.array([Q0])) and not g0.active(np.array([Q0 + 1e-12]))
    assert g.q_star.tolist() == [Q0] and g.u_star.tolist() == [U0]
    with pytest.raises(DataError, match="S"):
        GatedFeedback(feedback=lqr, S=np.eye(2), level=1.0)
    with pytest.raises(ParameterError, match="level"):
        GatedFeedback(feedback=lqr, S=S, level=-1.0)


def test_receding_horizon_memory_and_target_components(monkeypatch):
    m = _spiral(0.8, 0.8, 1.0)
    K, _, _ = dlqr(m.Phi, m.Gamma, np.eye(2), 1.0)
    rh, C = _mpc(m, K, 0.4, replan_every=0)
    q0 = np.array([0.9, -0.6])
    u0 = rh(q0, 0)
    q1 = m.step(q0, u0)
    inputs, steps = rh.plan(q0)
    assert np.array_equal(u0, inputs[0])
    # the remembered plan is keyed by the predicted next state and holds the rest of the plan
    assert set(rh._memory) == {pc._memory_key(q1)}
    feasible, rest, states = rh._memory[pc._memory_key(q1)]
    assert feasible and np.array_equal(rest, inputs[1:]) and np.allclose(states[0], q1, atol=1e-14)
    # k > 0 follows a remembered plan; k = 0 (a new run) ignores it
    fake = (True, np.array([[0.123], [0.0]]), np.vstack([q1, q1]))
    rh._memory[pc._memory_key(q1)] = fake
    assert rh(q1, 1).tolist() == [0.123]
    rh._memory[pc._memory_key(q1)] = fake
    assert rh(q1, 0).tolist() != [0.123]
    # without a feasible plan the open loop is applied and remembered along its path: the
    # unstable mode q1⁺ = 1.05 q1 is not reachable by u, so no plan exists, and the open loop
    # survives 14 steps (0.5 · 1.05^k > 1 first at k = 15; the 15th step falls)
    mu = LinearReturnMap(np.diag([1.05, 0.5]), np.array([[0.0], [1.0]]), fall_radius=1.0)
    lqr_u = LinearFeedback(K=[[0.0, 0.3]], q_star=[0.0, 0.0], u_star=0.0, u_min=-1, u_max=1)
    ru = RecedingHorizon(
        pmap=mu,
        warm_start=lqr_u,
        S=np.eye(2),
        Q=np.eye(2),
        R=np.eye(1),
        candidates=C,
        tol=1e-2,
        lookahead=60,
        horizon=1,
    )
    far = np.array([0.5, 0.0])
    assert ru.plan(far)[1] is None
    assert ru(far, 0).tolist() == [0.0]
    feasible, rest, states = ru._memory[pc._memory_key(mu.step(far, 0.0))]
    # 15 inputs (the 15th falls) minus the one applied
    assert not feasible and rest.shape == (14, 1) and not np.any(rest)
    n_search = []
    orig = RecedingHorizon._search
    monkeypatch.setattr(
        RecedingHorizon, "_search", lambda self, q, n: n_search.append(n) or orig(self, q, n)
    )
    tr = simulate(mu, ru, far, 40, q_star=[0.0, 0.0])
    assert tr.fell and tr.fell_at_step == 14 and n_search == [60]  # one search, then u*
    monkeypatch.undo()
    # the memory is bounded
    monkeypatch.setattr(pc, "_MEMORY_LIMIT", 1)
    rh._memory.clear()
    rh._memory[b"x"] = fake
    rh(q0, 0)
    assert len(rh._memory) == 1 and b"x" not in rh._memory
    # the target set on chosen components; matrices given as lists / scalars are converted
    rc = RecedingHorizon(
        pmap=m,
        warm_start=rh.warm_start,
        S=[[1.0, 0.0], [0.0, 1.0]],
        Q=np.eye(2),
        R=1.0,
        candidates=C,
        tol=1e-2,
        components=[0],
        lookahead=60,
    )
    assert rc.R.shape == (1, 1) and isinstance(rc.S, np.ndarray) and rc.components == (0,)
    assert rc.in_target(np.array([0.001, 0.5])) and not rh.in_target(np.array([0.001, 0.5]))
    assert rc.plan(q0)[1] <= steps
    # in T the first tail policy (the gated LQR) acts
    q_t = np.array([0.004, 0.0])
    assert np.array_equal(rh(q_t, 3), rh.tails[0](q_t, 3))


class _StepOnly:
    """The same map without ``step_many``: the point-by-point path of every search."""

    def __init__(self, m):
        self.m, self.state_names = m, m.state_names

    def step(self, q, u=None):
        return self.m.step(q, u)


def test_searches_without_a_batch_map_match_the_batch_path():
    m = _spiral(0.8, 0.8, 1.0)
    K, _, _ = dlqr(m.Phi, m.Gamma, np.eye(2), 1.0)
    rh, C = _mpc(m, K, 0.4, replan_every=0)
    from dataclasses import replace

    rh1 = replace(rh, pmap=_StepOnly(m))
    kw = dict(q_star=[0.0, 0.0], half_width=(1.4, 1.4), n_steps=60, tol=1e-2)
    b = basin(m, rh, (0, 1), (5, 5), **kw)
    b1 = basin(_StepOnly(m), rh1, (0, 1), (5, 5), **kw)
    assert np.array_equal(b.converged, b1.converged) and np.array_equal(b.fell, b1.fell)
    assert np.array_equal(b.steps, b1.steps)
    ck = dict(kw, u_star=0.0, inputs=C, depth=2, tail=rh.tails[0])
    c = controllable_basin(m, (0, 1), (5, 5), **ck)
    c1 = controllable_basin(_StepOnly(m), (0, 1), (5, 5), **ck)
    assert np.array_equal(c.converged, c1.converged) and np.array_equal(c.steps, c1.steps)
    assert c.converged.sum() > basin(m, OpenLoop(0.0), (0, 1), (5, 5), **kw).converged.sum()
    # the search's plan starts at q and its states follow the map under its inputs
    ok, inputs, states = rh._search(np.array([0.9, -0.6]), 60)
    assert ok and states[0].tolist() == [0.9, -0.6] and states.shape[0] == inputs.shape[0] + 1
    assert np.allclose(m.step(states[0], inputs[0]), states[1], atol=1e-15)


def test_controllable_basin_with_no_steps_left_for_the_tail():
    # n_steps = depth = 1: a start is in X_1 iff one input puts it in T (|q⁺| < tol) or the
    # open loop does; q⁺ = 0.9 q + u on q1, q2 = 0 stays 0
    m = _toy()
    xs = np.linspace(-1.0, 1.0, 21)
    U = np.array([-0.5, 0.0, 0.5])
    kw = dict(q_star=[0, 0], half_width=(1.0, 0.01), n_steps=1, tol=0.15)
    b = controllable_basin(m, (0, 1), (21, 1), u_star=0.0, inputs=U, depth=1, **kw)
    want = np.array([np.any(np.abs(0.9 * x + U) < 0.15) for x in xs])
    assert b.converged[:, 0].tolist() == want.tolist()
    assert b.steps[b.converged].tolist() == np.where(np.abs(xs) < 0.15, 0, 1)[want].tolist()


def test_receding_horizon_defaults_and_matrix_checks():
    m = _spiral(0.8, 0.8, 1.0)
    K, _, _ = dlqr(m.Phi, m.Gamma, np.eye(2), 1.0)
    lqr = LinearFeedback(K=K, q_star=[0.0, 0.0], u_star=0.0, u_min=-0.4, u_max=0.4)
    kw = dict(pmap=m, warm_start=lqr, Q=np.eye(2), R=np.eye(1), candidates=[[-0.4], [0.4]])
    rh = RecedingHorizon(S=np.eye(2), **kw)
    # the default target is the basin's default criterion; H = 2; every step re-planned
    import inspect

    basin_defaults = inspect.signature(basin).parameters
    assert rh.tol == basin_defaults["tol"].default and rh.components is None
    assert rh.horizon == 2 and rh.replan_every == 1 and rh.lookahead == 400
    assert rh.tails == (lqr,)
    with pytest.raises(DataError, match="S must be"):
        RecedingHorizon(S=np.eye(3), **kw)
    with pytest.raises(DataError, match="candidates"):
        RecedingHorizon(S=np.eye(2), **{**kw, "candidates": np.zeros((0, 1))})


class _OneSidedFall:
    """q⁺ = q* + a δq + δu (scalar), falling only when δq⁺ > r (an asymmetric map)."""

    state_names = ("q1",)

    def __init__(self, a, r):
        self.a, self.r = a, r

    def step(self, q, u=None):
        dq = self.a * (float(q[0]) - Q0) + (0.0 if u is None else float(np.ravel(u)[0]) - U0)
        return None if dq > self.r else np.array([Q0 + dq])


def test_gate_samples_the_side_its_directions_point_to():
    m, K, S, lqr = _scalar_lqr(a=1.5, u_max=None)
    pmap = _OneSidedFall(1.5, 0.3)
    side = {s: float(pc._ellipsoid_samples(S, 1, s)[0, 0]) for s in range(8)}
    up = next(s for s, z in side.items() if z > 0)
    down = next(s for s, z in side.items() if z < 0)
    # sampled towards the fall: the closed loop δq⁺ = (a − K) δq falls past r/(a − K)
    g_up = pc.gate_feedback(pmap, lqr, S, n_samples=1, seed=up, bisections=12)
    edge = 0.3 / (1.5 - K[0, 0])
    assert np.sqrt(g_up.level / S[0, 0]) == pytest.approx(edge, rel=2e-3)
    # sampled away from it: nothing fails below the search's ceiling
    g_down = pc.gate_feedback(pmap, lqr, S, n_samples=1, seed=down, bisections=12)
    assert g_down.level > 100 * g_up.level


def test_controllable_basin_uses_the_sweep_engine_only_when_asked(tmp_path, monkeypatch):
    import ipmc.sweep

    m = _toy()
    kw = dict(q_star=[0, 0], half_width=(2.0, 0.5), n_steps=60, tol=1e-2, u_star=0.0, depth=1)
    ref = controllable_basin(m, (0, 1), (5, 3), inputs=[-0.5, 0.0, 0.5], **kw)
    store = tmp_path / "c.sqlite"
    via = controllable_basin(m, (0, 1), (5, 3), inputs=[-0.5, 0.0, 0.5], store=str(store), **kw)
    assert store.exists() and np.array_equal(via.converged, ref.converged)

    def refuse(*a, **k):
        raise AssertionError("the default path must not go through the sweep engine")

    monkeypatch.setattr(ipmc.sweep, "run_sweep", refuse)
    again = controllable_basin(m, (0, 1), (5, 3), inputs=[-0.5, 0.0, 0.5], **kw)
    assert np.array_equal(again.steps, ref.steps)
