"""Tests of ipmc.poincare (generic return-map tools; chapter §8.4.2.2, Eqs 8.2–8.6).

References: the chapter's printed Φ, Γ (Eqs 8.5–8.6), Q, r and F (§8.4.2.3); design.md §7 for the
gain K that scipy and slycot both give for them; scipy.linalg.solve_discrete_are as a second
method; analytic Jacobians / fixed points / basins of toy maps.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from ipmc import poincare as pc
from ipmc.errors import ConvergenceError, DataError, ParameterError
from ipmc.poincare import (
    LinearFeedback,
    LinearReturnMap,
    OpenLoop,
    Push,
    ReturnMap,
    basin,
    dlqr,
    fixed_point,
    linearize,
    simulate,
    spectral_radius,
    stability_limits,
    weights_from_limits,
)

# Chapter Eqs (8.5), (8.6) and the weights/gain of §8.4.2.3, as printed.
PHI = np.array(
    [
        [2.82e0, -3.94e-1, 3.73e-2],
        [1.30e1, -1.59e0, 1.55e-1],
        [-1.44e0, 7.10e-1, -2.29e-2],
    ]
)
GAMMA = np.array([[9.25e-3], [5.42e-2], [4.26e-2]])
Q_CH = np.diag([3.42e5, 9.61e3, 8.73e1])
R_CH = 1.0
F_CH = np.array([[7.76e1, -1.02e2, 9.80e-1]])
# design.md §7: scipy and slycot agree on this K (δu = −K δq) for the printed data.
K_DESIGN = np.array([267.94, -35.42, 3.396])


def dare_residual(A, B, Q, R, S):
    """AᵀSA − S − AᵀSB (R + BᵀSB)⁻¹ BᵀSA + Q, written out independently of the library."""
    G = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    return A.T @ S @ A - S - A.T @ S @ B @ G + Q


# --------------------------------------------------------------------------------------------
# The chapter's printed matrices
# --------------------------------------------------------------------------------------------
class TestPrintedMatrices:
    def test_dare_residual_and_closed_loop_stability(self):
        K, S, E = dlqr(PHI, GAMMA, Q_CH, R_CH)
        res = dare_residual(PHI, GAMMA, Q_CH, np.array([[R_CH]]), S)
        assert np.linalg.norm(res) / np.linalg.norm(S) <= 1e-9
        assert np.allclose(S, S.T, rtol=1e-10)
        assert np.min(np.linalg.eigvalsh(S)) > 0
        acl = PHI - GAMMA @ K
        assert spectral_radius(acl) < 1.0
        # E are the closed-loop eigenvalues eig(Φ − ΓK)
        assert np.allclose(np.sort_complex(E), np.sort_complex(np.linalg.eigvals(acl)))
        # the LQR closed loop contracts faster than the (already stable) open loop
        assert spectral_radius(acl) < spectral_radius(PHI)

    def test_gain_against_scipy_dare_and_design_value(self):
        K, S, _ = dlqr(PHI, GAMMA, Q_CH, R_CH)
        X = scipy.linalg.solve_discrete_are(PHI, GAMMA, Q_CH, np.array([[R_CH]]))
        K_scipy = np.linalg.solve(R_CH + GAMMA.T @ X @ GAMMA, GAMMA.T @ X @ PHI)
        assert np.allclose(S, X, rtol=1e-8)
        assert np.allclose(K, K_scipy, rtol=1e-8)
        # design.md §7 (scipy and slycot agree): K = [267.94, −35.42, 3.396]
        assert np.allclose(K.ravel(), K_DESIGN, rtol=5e-4)

    def test_printed_F_does_not_stabilise_printed_Phi(self):
        # The chapter writes δu = F δq; python-control's convention is δu = −K δq. Under either
        # reading, the printed F destabilises the printed Φ (design.md §7 quotes 3.97 / 5.50).
        rho_plus = spectral_radius(PHI + GAMMA @ F_CH)  # δu = +F δq (chapter's text)
        rho_minus = spectral_radius(PHI - GAMMA @ F_CH)  # F read as K (δu = −F δq)
        assert rho_plus > 1.0 and rho_minus > 1.0
        assert rho_plus == pytest.approx(3.97, abs=0.01)
        assert rho_minus == pytest.approx(5.50, abs=0.01)
        # and F is not the LQR gain for the printed data under either sign
        K, _, _ = dlqr(PHI, GAMMA, Q_CH, R_CH)
        assert not np.allclose(K, F_CH, rtol=0.1)
        assert not np.allclose(K, -F_CH, rtol=0.1)

    def test_printed_F_explained_by_exponent_typo_and_input_scale(self):
        # Hypothesis (docs/poincare.md): the printed F₂ = −1.02e2 is a misprint of −1.02e1, and F
        # was computed with an input matrix c·Γ (u in another unit). Fitting the ONE number c
        # to F₁ = 77.6 must then reproduce F₂ and F₃ to their printed three digits.
        from scipy.optimize import brentq

        c = brentq(lambda c: dlqr(PHI, c * GAMMA, Q_CH, R_CH)[0][0, 0] - F_CH[0, 0], 1.0, 10.0)
        Kc = dlqr(PHI, c * GAMMA, Q_CH, R_CH)[0].ravel()
        assert 3.4 < c < 3.6
        assert Kc[1] == pytest.approx(-10.2, rel=5e-3)  # printed −1.02e2: exponent off by one
        assert Kc[2] == pytest.approx(F_CH[0, 2], rel=5e-3)
        # with that reading, F applied as δu = −F δq stabilises the printed Φ, Γ·c
        F_fixed = np.array([[77.6, -10.2, 0.98]])
        assert spectral_radius(PHI - c * GAMMA @ F_fixed) < 1.0

    def test_printed_cycle_is_stable_and_controllable(self):
        # "Assume the cycle is stable and the pair (Φ, Γ) is controllable" (§8.4.2.2)
        lam = np.linalg.eigvals(PHI)
        # eigenvalues against the roots of the characteristic polynomial from trace/minors/det
        c1 = -np.trace(PHI)
        c2 = 0.5 * (np.trace(PHI) ** 2 - np.trace(PHI @ PHI))
        c3 = -np.linalg.det(PHI)
        assert np.allclose(np.sort_complex(np.roots([1, c1, c2, c3])), np.sort_complex(lam))
        assert spectral_radius(PHI) < 1.0
        assert np.linalg.matrix_rank(control.ctrb(PHI, GAMMA)) == 3

    def test_chapter_Q_corresponds_to_limits(self):
        q_f = 1.0 / np.sqrt(np.diag(Q_CH))  # the stability limits the chapter's Q implies
        assert np.allclose(weights_from_limits(q_f), Q_CH, rtol=1e-12)
        assert q_f[0] == pytest.approx(1.71e-3, rel=1e-3)  # ≈ 0.1° of hip angle

    def test_printed_linear_model_closed_loop_run(self):
        K, _, _ = dlqr(PHI, GAMMA, Q_CH, R_CH)
        m = LinearReturnMap(PHI, GAMMA)
        ctrl = LinearFeedback(K=K, q_star=np.zeros(3), u_star=0.0)
        dq0 = np.array([1e-3, -0.01, 0.02])
        tr = simulate(m, ctrl, dq0, 40)
        acl = PHI - GAMMA @ K
        expect = [np.linalg.matrix_power(acl, k) @ dq0 for k in range(41)]
        assert np.allclose(tr.q, expect, atol=1e-14)
        ol = simulate(m, OpenLoop(0.0), dq0, 40, q_star=np.zeros(3))
        assert tr.steps_to_converge(1e-5) < ol.steps_to_converge(1e-5)


# --------------------------------------------------------------------------------------------
# dlqr in general
# --------------------------------------------------------------------------------------------
def test_dlqr_scalar_analytic():
    # scalar DARE s = a²s − a²s²b²/(r + b²s) + q with a = 2, b = q = r = 1: s = 2 + √5
    K, S, E = dlqr(np.array([[2.0]]), np.array([[1.0]]), np.array([[1.0]]), 1.0)
    s = 2.0 + np.sqrt(5.0)
    assert S[0, 0] == pytest.approx(s, rel=1e-12)
    assert K[0, 0] == pytest.approx(2.0 * s / (1.0 + s), rel=1e-12)
    assert E[0] == pytest.approx(2.0 - K[0, 0], rel=1e-12)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(2, 4),
    r=st.floats(1e-3, 1e3),
)
def test_dlqr_property_random_systems(seed, n, r):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, 1))
    Q = np.diag(rng.uniform(0.1, 10.0, n))
    # uncontrollable draws are skipped with assume() (a bare `return` would count as a pass)
    assume(np.linalg.matrix_rank(control.ctrb(A, B), tol=1e-8) == n)
    K, S, E = dlqr(A, B, Q, r)
    res = dare_residual(A, B, Q, np.array([[r]]), S)
    # relative to the size of the equation's terms (random A can be ill-conditioned: the worst of
    # 3000 random cases reached 4e-8; a wrong S gives O(1))
    scale = np.linalg.norm(Q) + np.linalg.norm(A.T @ S @ A) + np.linalg.norm(S)
    assert np.linalg.norm(res) <= 1e-6 * scale
    assert spectral_radius(A - B @ K) < 1.0


def test_dlqr_errors():
    with pytest.raises(DataError, match="Gamma"):
        dlqr(PHI, np.ones((2, 1)), Q_CH, 1.0)
    with pytest.raises(ParameterError, match="r must be positive"):
        dlqr(PHI, GAMMA, Q_CH, -1.0)
    with pytest.raises(ParameterError, match="Q must be symmetric"):
        dlqr(PHI, GAMMA, -Q_CH, 1.0)
    # an unstable mode Γ cannot reach: not stabilisable
    with pytest.raises(ConvergenceError, match="stabilis"):
        dlqr(np.diag([2.0, 0.5]), np.array([[0.0], [1.0]]), np.eye(2), 1.0)


# --------------------------------------------------------------------------------------------
# Toy maps with analytic Jacobians / fixed points
# --------------------------------------------------------------------------------------------
class Toy:
    """q⁺ = [0.6 sin q1 + 0.3 q2 u, 0.5 q1² + 0.4 q2 e^{−u} + 0.2 u]; analytic Jacobians."""

    state_names = ("a_rad", "b_rad_per_s")

    def __init__(self, noise: float = 0.0, jitter: float = 0.0):
        self.noise = noise
        self.jitter = jitter
        self.calls = 0

    def step(self, q, u):
        self.calls += 1
        out = np.array(
            [
                0.6 * np.sin(q[0]) + 0.3 * q[1] * u,
                0.5 * q[0] ** 2 + 0.4 * q[1] * np.exp(-u) + 0.2 * u,
            ]
        )
        if self.noise:
            # deterministic "integrator noise": round to a grid of size noise
            out = np.round(out / self.noise) * self.noise
        if self.jitter:
            # deterministic pseudo-random error of size jitter, different for every input
            seed = abs(hash((q[0], q[1], float(u)))) % 2**32
            out = out + self.jitter * np.random.default_rng(seed).uniform(-1, 1, 2)
        return out

    @staticmethod
    def jac(q, u):
        Phi = np.array([[0.6 * np.cos(q[0]), 0.3 * u], [q[0], 0.4 * np.exp(-u)]])
        Gamma = np.array([[0.3 * q[1]], [-0.4 * q[1] * np.exp(-u) + 0.2]])
        return Phi, Gamma


def test_toy_is_a_return_map():
    assert isinstance(Toy(), ReturnMap)
    assert isinstance(LinearReturnMap(PHI, GAMMA), ReturnMap)


def test_fixed_point_and_linearize_toy_analytic():
    u = 0.7
    fp = fixed_point(Toy(), u, [0.2, 0.2])
    q = fp.q
    assert np.allclose(Toy().step(q, u), q, atol=1e-12)
    assert fp.residual <= 1e-10
    # the fixed point satisfies the two scalar equations independently:
    # q2 = (0.5 q1² + 0.2u)/(1 − 0.4e^{−u}) and q1 = 0.6 sin q1 + 0.3 q2 u
    q2 = (0.5 * q[0] ** 2 + 0.2 * u) / (1 - 0.4 * np.exp(-u))
    assert q[1] == pytest.approx(q2, rel=1e-10)
    assert q[0] == pytest.approx(0.6 * np.sin(q[0]) + 0.3 * q2 * u, rel=1e-10)
    lin = linearize(Toy(), q, u)
    Phi, Gamma = Toy.jac(q, u)
    assert np.allclose(lin.Phi, Phi, rtol=1e-8, atol=1e-10)
    assert np.allclose(lin.Gamma, Gamma, rtol=1e-8, atol=1e-10)
    assert lin.agreement < 1e-5  # the check: two step sizes agree to 1e-5 relative
    assert np.allclose(lin.richardson_Phi, Phi, rtol=1e-8, atol=1e-10)
    assert lin.spectral_radius == pytest.approx(spectral_radius(Phi), rel=1e-8)


def test_linearize_noisy_map_picks_a_larger_step():
    # with noise 1e-11 the tiniest steps are ruined by noise; the checked step stays accurate
    q, u = np.array([0.3, 0.4]), 0.5
    lin = linearize(Toy(noise=1e-11), q, u)
    Phi, Gamma = Toy.jac(q, u)
    assert np.allclose(lin.Phi, Phi, rtol=1e-5, atol=1e-6)
    assert np.allclose(lin.Gamma, Gamma, rtol=1e-5, atol=1e-6)
    assert np.all(lin.steps > 1e-6 * 0.3)
    # the same with pseudo-random errors of 1e-12 (an adaptive integrator's error)
    lin = linearize(Toy(jitter=1e-12), q, u)
    assert np.allclose(lin.Phi, Phi, rtol=1e-5, atol=1e-6)
    assert lin.agreement < 1e-5
    # far too noisy: the two step sizes cannot agree to 1e-5 and linearize says so
    with pytest.raises(ConvergenceError, match="agree only to"):
        linearize(Toy(noise=1e-4), q, u)
    assert linearize(Toy(noise=1e-4), q, u, tol=None).agreement > 1e-5


def test_fixed_point_failures_name_the_residual():
    shift = LinearReturnMap(np.eye(2), np.zeros((2, 1)), q_star=[0.0, 0.0])

    class NoFixedPoint:
        state_names = ("x", "y")

        def step(self, q, u):
            return shift.step(q, 0.0) + 1.0  # q⁺ = q + 1: no fixed point

    with pytest.raises(ConvergenceError, match="residual"):
        fixed_point(NoFixedPoint(), 0.0, [0.0, 0.0], max_iter=5)
    falls = LinearReturnMap(np.eye(2) * 0.5, np.zeros(2), q_star=[1.0, 1.0], fall_radius=0.1)
    with pytest.raises(ConvergenceError, match="falls"):
        fixed_point(falls, 0.0, [3.0, 3.0])


# --------------------------------------------------------------------------------------------
# Stability limits, simulation, pushes, basins
# --------------------------------------------------------------------------------------------
def test_stability_limits_analytic():
    # diag(0.5, −0.8) with fall radii (0.2, 0.4): the first step binds, q_f = R/|φ|
    m = LinearReturnMap(
        np.diag([0.5, -0.8]), np.zeros(2), q_star=[1.0, 2.0], fall_radius=[0.2, 0.4]
    )
    lim = stability_limits(m, m.q_star, 0.0, n_steps=6, rtol=1e-7)
    assert np.allclose(lim.limits, [0.4, 0.5], rtol=1e-6)
    assert np.allclose(lim.positive, lim.negative, rtol=1e-6)
    Q = weights_from_limits(lim)
    assert np.allclose(np.diag(Q), [1 / 0.4**2, 1 / 0.5**2], rtol=1e-5)
    assert list(lim.to_pandas().columns) == ["state", "limit", "limit_positive", "limit_negative"]

    # asymmetric: an extra fall region only for q1 > 1.3 (one-sided limit 0.3)
    class Asym:
        state_names = ("x", "y")

        def step(self, q, u):
            return None if q[0] > 1.3 else m.step(q, u)

    lim2 = stability_limits(Asym(), m.q_star, 0.0, n_steps=3, rtol=1e-7)
    assert lim2.positive[0] == pytest.approx(0.3, rel=1e-6)
    assert lim2.negative[0] == pytest.approx(0.4, rel=1e-6)
    assert lim2.limits[0] == pytest.approx(0.3, rel=1e-6)
    # never falls along an axis: inf
    never = LinearReturnMap(np.diag([0.5, 0.5]), np.zeros(2), q_star=[1.0, 1.0])
    assert np.all(np.isinf(stability_limits(never, never.q_star, 0.0, n_steps=2).limits))


def test_simulate_push_and_fall():
    m = LinearReturnMap(np.array([[0.5]]), np.array([[1.0]]), fall_radius=1.0)
    tr = simulate(m, OpenLoop(0.0), [0.8], 6, q_star=[0.0], pushes=[Push(at_step=3, dq=[0.5])])
    expect = [0.8, 0.4, 0.2, 0.1 + 0.5, 0.3, 0.15, 0.075]
    assert np.allclose(tr.q[:, 0], expect)
    assert not tr.fell
    tr2 = simulate(m, OpenLoop(0.0), [0.5], 6, q_star=[0.0], pushes=[Push(at_step=2, dq=[1.8])])
    # after step 2 the state is 0.125 + 1.8 = 1.925; the next step lands at 0.9625 < 1: survives.
    # A push of 2.5 instead lands at 1.3125 > 1: a fall during step 2 (the third step).
    assert not tr2.fell
    tr3 = simulate(m, OpenLoop(0.0), [0.5], 6, q_star=[0.0], pushes=[Push(at_step=2, dq=[2.5])])
    assert tr3.fell and tr3.fell_at_step == 2 and tr3.q.shape == (3, 1)
    assert tr3.steps_to_converge() is None
    df = tr.to_pandas()
    assert {"step", "q1", "d_q1", "dq_norm", "u"} <= set(df.columns)


def test_linear_feedback_saturation():
    c = LinearFeedback(K=[[10.0, 0.0]], q_star=[0.0, 0.0], u_star=2.5, u_min=0.0, u_max=3.0)
    assert c(np.array([0.01, 0.0]), 0)[0] == pytest.approx(2.4)
    assert c(np.array([-0.1, 0.0]), 0)[0] == 3.0
    assert c(np.array([1.0, 0.0]), 0)[0] == 0.0
    with pytest.raises(ParameterError, match="u_min"):
        LinearFeedback(K=[[1.0]], q_star=[0.0], u_star=0.0, u_min=1.0, u_max=0.0)


def test_basin_open_loop_contraction_analytic():
    # diag(0.5, 0.8), fall radius 1: converges iff |δ1| ≤ 2 and |δ2| ≤ 1.25
    m = LinearReturnMap(np.diag([0.5, 0.8]), np.zeros(2), fall_radius=1.0)
    b = basin(
        m, OpenLoop(0.0), (0, 1), (41, 41), q_star=[0, 0], half_width=(4, 2.5), n_steps=60, tol=1e-3
    )
    I, J = np.meshgrid(b.axis_i, b.axis_j, indexing="ij")
    expect = (np.abs(I) <= 2 + 1e-12) & (np.abs(J) <= 1.25 + 1e-12)
    assert np.array_equal(b.converged, expect)
    assert np.array_equal(b.fell, ~expect)
    assert b.area == pytest.approx(4.0 * 2.5, rel=0.15)  # true area 4 × 2.5 within grid resolution
    df = b.to_pandas()
    assert len(df) == 41 * 41 and {"d_q1", "d_q2", "converged", "fell"} <= set(df.columns)


def test_basin_lqr_with_saturation_analytic():
    # q1⁺ = 1.5 q1 + u (unstable), q2⁺ = 0.5 q2; |u| ≤ 0.5. Open loop: only δ1 = 0 converges.
    # Saturated feedback can hold |q1| < b·u_max/(a − 1) = 1 (beyond, even full input loses).
    m = LinearReturnMap(np.diag([1.5, 0.5]), np.array([[1.0], [0.0]]), fall_radius=5.0)
    K, _, _ = dlqr(m.Phi, m.Gamma, np.eye(2), 1.0)
    ctrl = LinearFeedback(K=K, q_star=[0, 0], u_star=0.0, u_min=-0.5, u_max=0.5)
    kw = dict(q_star=[0, 0], half_width=(2.0, 1.0), n_steps=80, tol=1e-6)
    b_lqr = basin(m, ctrl, (0, 1), (21, 5), **kw)
    b_ol = basin(m, OpenLoop(0.0), (0, 1), (21, 5), **kw)
    conv_rows = np.abs(b_lqr.axis_i) < 1.0 - 1e-9
    assert np.array_equal(b_lqr.converged, np.repeat(conv_rows[:, None], 5, axis=1))
    assert np.array_equal(b_ol.converged.any(axis=1), np.abs(b_ol.axis_i) < 1e-12)
    assert b_lqr.area > b_ol.area
    # a process pool gives the same answer
    b_par = basin(m, ctrl, (0, 1), (21, 5), workers=2, **kw)
    assert np.array_equal(b_par.converged, b_lqr.converged)


def test_basin_and_limits_errors():
    m = LinearReturnMap(np.diag([0.5, 0.8]), np.zeros(2))
    with pytest.raises(ParameterError, match="slice"):
        basin(m, OpenLoop(0.0), (0, 0), (3, 3), q_star=[0, 0])
    with pytest.raises(ParameterError, match="grid"):
        basin(m, OpenLoop(0.0), (0, 1), (0, 3), q_star=[0, 0])
    with pytest.raises(ParameterError, match="q_star"):
        basin(m, OpenLoop(0.0), (0, 1), (3, 3))
    with pytest.raises(ParameterError, match="signs"):
        stability_limits(m, [0, 0], 0.0, signs=(2,))
    with pytest.raises(ParameterError, match="limits must be > 0"):
        weights_from_limits([0.0, 1.0])


class _PerPoint:
    """The same map without ``step_many``: basin takes the per-point path."""

    def __init__(self, m):
        self.m = m
        self.state_names = m.state_names

    def step(self, q, u):
        return self.m.step(q, u)


def test_basin_through_the_sweep_engine_matches_serial(tmp_path):
    # q1⁺ = 1.5 q1 + u, |u| ≤ 0.5 under LQR: recoverable iff |q1| < b·u_max/(a − 1) = 1
    from _closed_form_basin import GRID, XS, closed_form_case
    from _closed_form_basin import KW as kw

    m, ctrl = closed_form_case()
    serial = basin(m, ctrl, (0, 1), GRID, **kw)
    assert serial.converged[:, 2].tolist() == (np.abs(XS) < 1.0).tolist()
    store = tmp_path / "b.sqlite"
    par = basin(m, ctrl, (0, 1), GRID, executor="processes", workers=2, store=store, **kw)
    for a in ("converged", "fell", "steps"):
        assert np.array_equal(getattr(par, a), getattr(serial, a))
    # the per-point path (no step_many) gives the same table, and a resumed store too
    per = basin(_PerPoint(m), ctrl, (0, 1), GRID, **kw)
    for a in ("converged", "fell", "steps"):
        assert np.array_equal(getattr(per, a), getattr(serial, a))
    again = basin(m, ctrl, (0, 1), GRID, executor="serial", store=store, **kw)
    assert np.array_equal(again.steps, serial.steps)
    # a store of another basin (other n_steps) is not read as this one
    other = basin(m, ctrl, (0, 1), GRID, executor="serial", store=store, **{**kw, "n_steps": 3})
    # in 3 steps only the start at q* itself is within 1e-6
    assert other.converged.sum() == 1 < serial.converged.sum()


def test_simulate_components_measure_only_those():
    m = LinearReturnMap(np.diag([0.5, 0.9]), np.zeros(2))
    tr = simulate(m, OpenLoop(0.0), [1.0, 1.0], 5, q_star=[0, 0], components=[0])
    assert np.allclose(tr.dq_norm, 0.5 ** np.arange(6))
    with pytest.raises(ParameterError, match="components"):
        simulate(m, OpenLoop(0.0), [1.0, 1.0], 5, components=[2])


# -- batch inputs (Controller.many) ---------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(1, 6),
    m=st.integers(1, 2),
)
def test_linear_feedback_many_equals_row_by_row(seed, n, m):
    # second method: __call__ on each row (saturation included)
    rng = np.random.default_rng(seed)
    dim = 3
    K = rng.normal(size=(m, dim))
    c = pc.LinearFeedback(
        K=K, q_star=rng.normal(size=dim), u_star=rng.normal(size=m), u_min=-0.5, u_max=0.7
    )
    Q = rng.normal(size=(n, dim))
    rows = np.array([c(q, 0) for q in Q])
    np.testing.assert_array_equal(c.many(Q, 0), rows)
    assert np.all(c.many(Q, 0) <= 0.7) and np.all(c.many(Q, 0) >= -0.5)
    np.testing.assert_array_equal(pc.OpenLoop(c.u_star).many(Q, 0), np.tile(c.u_star, (n, 1)))


class _RowOnly:
    """The same controller without ``many``: the basin's row-by-row path."""

    def __init__(self, c):
        self.c = c

    def __call__(self, q, k):
        return self.c(q, k)


def test_basin_with_batch_inputs_equals_row_by_row():
    # a saturating LQR on an unstable linear map with falls: the batch path (many) and the
    # row-by-row path give the same table point for point
    m = pc.LinearReturnMap(np.diag([1.3, 0.6]), np.array([[1.0], [0.2]]), fall_radius=1.5)
    K, _, _ = pc.dlqr(m.Phi, m.Gamma, np.eye(2), 1.0)
    c = pc.LinearFeedback(K=K, q_star=[0.0, 0.0], u_star=0.0, u_min=-0.3, u_max=0.3)
    kw = dict(q_star=[0.0, 0.0], half_width=(1.4, 1.4), n_steps=60)
    a = pc.basin(m, c, (0, 1), (9, 7), **kw)
    b = pc.basin(m, _RowOnly(c), (0, 1), (9, 7), **kw)
    for f in ("converged", "fell", "steps"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    # the saturation matters here: some starts converge, some fall
    assert 0 < a.converged.sum() < a.converged.size and a.fell.any()
