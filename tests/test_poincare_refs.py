"""Independent references for ipmc.poincare's core (issue: mutation-tested core modules).

References: python-control's ``dlqr`` (a peer package, called directly here with the full
matrices) for multi-input LQR; the closed-form fixed point and Jacobians of hand-made maps;
Newton's known divergence on arctan from |x₀| > 1.3917 (the root of 2x = (1 + x²) arctan x),
which makes the full Newton step overshoot; one ``pytest.raises`` per validation branch.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from ipmc.errors import ConvergenceError, DataError, ParameterError
from ipmc.poincare import (
    LinearReturnMap,
    dlqr,
    fixed_point,
    linearize,
    stability_limits,
    weights_from_limits,
)


# --------------------------------------------------------------------------------------------
# dlqr with several inputs, against python-control
# --------------------------------------------------------------------------------------------
def _system(seed: int = 3):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(3, 3))
    B = rng.normal(size=(3, 2))
    Q = np.diag([2.0, 0.5, 1.0])
    return A, B, Q


def test_dlqr_two_inputs_full_R_matches_python_control():
    A, B, Q = _system()
    R = np.array([[2.0, 0.7], [0.7, 0.5]])  # full (non-diagonal) input weight
    K, S, E = dlqr(A, B, Q, R)
    K_ref, S_ref, E_ref = control.dlqr(A, B, Q, R)
    assert np.allclose(K, K_ref, rtol=1e-9, atol=1e-12)
    assert np.allclose(S, S_ref, rtol=1e-9, atol=1e-12)
    assert np.allclose(np.sort_complex(E), np.sort_complex(E_ref), rtol=1e-9)
    # R[0,0]·I would give another gain: the full matrix must be used
    K_diag, _, _ = control.dlqr(A, B, Q, R[0, 0] * np.eye(2))
    assert not np.allclose(K, K_diag, rtol=1e-3)


def test_dlqr_two_inputs_scalar_r_is_r_times_identity():
    A, B, Q = _system()
    K, S, _ = dlqr(A, B, Q, 0.3)
    K_ref, S_ref, _ = control.dlqr(A, B, Q, 0.3 * np.eye(2))
    assert K.shape == (2, 3)
    assert np.allclose(K, K_ref, rtol=1e-9, atol=1e-12)
    assert np.allclose(S, S_ref, rtol=1e-9, atol=1e-12)


def test_dlqr_vector_gamma_is_one_column():
    A, B, Q = _system()
    b = B[:, 0]  # 1-D Γ
    K, S, _ = dlqr(A, b, Q, 1.5)
    K_ref, S_ref, _ = control.dlqr(A, b.reshape(3, 1), Q, np.array([[1.5]]))
    assert K.shape == (1, 3)
    assert np.allclose(K, K_ref, rtol=1e-9, atol=1e-12)
    assert np.allclose(S, S_ref, rtol=1e-9, atol=1e-12)


def test_dlqr_validation_branches():
    A, B, Q = _system()
    with pytest.raises(DataError, match="Phi must be a finite square"):
        dlqr(np.ones((2, 3)), B, Q, 1.0)
    with pytest.raises(DataError, match="Phi must be a finite square"):
        dlqr(np.full((3, 3), np.nan), B, Q, 1.0)
    with pytest.raises(DataError, match="Gamma must have 3 rows"):
        dlqr(A, np.ones((2, 2)), Q, 1.0)
    with pytest.raises(DataError, match="Gamma must have 3 rows"):
        dlqr(A, np.array([[np.inf, 0], [0, 0], [0, 0]]), Q, 1.0)
    with pytest.raises(DataError, match="Q must be a finite 3×3"):
        dlqr(A, B, np.eye(2), 1.0)
    with pytest.raises(ParameterError, match="Q must be symmetric"):
        dlqr(A, B, Q + np.triu(np.ones((3, 3)), 1), 1.0)  # not symmetric
    with pytest.raises(DataError, match="r must be a scalar or a 2×2"):
        dlqr(A, B, Q, np.eye(3))
    with pytest.raises(DataError, match="r must be a scalar or a 2×2"):
        dlqr(A, B, Q, np.array([[1.0, 0.0], [0.0, np.nan]]))
    with pytest.raises(ParameterError, match="r must be positive definite"):
        dlqr(A, B, Q, np.array([[1.0, 0.0], [0.0, 0.0]]))
    with pytest.raises(ParameterError, match="r must be positive definite"):
        dlqr(A, B, Q, np.array([[1.0, 0.5], [0.0, 1.0]]))  # not symmetric
    # semi-definite Q (a zero eigenvalue) is allowed; a slightly negative one is not
    dlqr(A, B, np.diag([1.0, 0.0, 1.0]), 1.0)
    with pytest.raises(ParameterError, match="Q must be symmetric positive semi"):
        dlqr(A, B, np.diag([1.0, -1e-6, 1.0]), 1.0)


# --------------------------------------------------------------------------------------------
# fixed_point: a map whose full Newton step overshoots
# --------------------------------------------------------------------------------------------
class ArctanMap:
    """q⁺ = q − arctan(q − c): F(q) = −arctan(q − c), the unique fixed point q* = c.

    Undamped Newton on arctan diverges from |q₀ − c| > 1.3917 (the full step overshoots to
    the other side, further out); a halved step brings the residual down.
    """

    state_names = ("x",)

    def __init__(self, c: float = 1.5):
        self.c = c
        self.calls = 0

    def step(self, q, u):
        self.calls += 1
        return np.array([q[0] - np.arctan(q[0] - self.c) + 0.0 * u])


def test_undamped_newton_would_overshoot_on_this_map():
    # one full Newton step from x0 = c + 3: x1 = x0 − (1 + 9)·arctan(3) → |x1 − c| > 3
    x0 = 3.0
    x1 = x0 - (1 + x0**2) * np.arctan(x0)
    assert abs(x1) > x0


def test_fixed_point_damped_newton_converges_from_far():
    m = ArctanMap(1.5)
    fp = fixed_point(m, 0.0, [4.5], tol=1e-12)
    assert fp.q[0] == pytest.approx(1.5, abs=1e-11)
    assert fp.residual <= 1e-12 * 4.5
    # the iteration count of a damped then quadratic Newton: more than the 4–5 of a close start
    close = fixed_point(ArctanMap(1.5), 0.0, [1.6], tol=1e-12)
    assert close.iterations < fp.iterations


def test_fixed_point_trust_radius_and_accept():
    # a trust radius of 0.2 scaled units (scale 1): each step moves at most 0.2
    fp = fixed_point(ArctanMap(1.5), 0.0, [4.5], scale=1.0, max_step=0.2, accept=4.0)
    assert fp.q[0] == pytest.approx(1.5, abs=1e-9)
    assert fp.iterations >= 3.0 / 0.2 - 1  # 3 units at ≤ 0.2 per step
    # no halving allowed and an overshooting full step: Newton cannot proceed
    with pytest.raises(ConvergenceError, match="no Newton step reduces"):
        fixed_point(ArctanMap(1.5), 0.0, [4.5], max_halvings=0)


def test_fixed_point_residual_scale_and_forward_differences():
    # linear map q⁺ = A q + b: the fixed point (I − A)⁻¹ b exactly (one Newton step)
    A = np.array([[0.5, 0.2], [0.0, 0.3]])
    b = np.array([1.0, 2.0])
    m = LinearReturnMap(A, np.zeros((2, 1)), q_star=np.linalg.solve(np.eye(2) - A, b))
    ref = np.linalg.solve(np.eye(2) - A, b)
    for method in ("central", "forward"):
        fp = fixed_point(m, 0.0, [0.0, 0.0], method=method, residual_scale=[1e-3, 1.0])
        assert np.allclose(fp.q, ref, rtol=1e-9)
        assert fp.residual <= 1e-10
        assert fp.iterations <= 2  # one exact step, one more for the difference error


def test_fixed_point_settle_project_difference():
    # a phase map: x⁺ = (x + 0.5·sin(2π(x − 0.25))/2π) mod 1, fixed points 0.25 (stable), 0.75
    class Phase:
        state_names = ("phase",)

        def step(self, q, u):
            return np.array([(q[0] + 0.5 * np.sin(2 * np.pi * (0.25 - q[0])) / (2 * np.pi)) % 1])

    def diff(a, b):
        return (b - a + 0.5) % 1.0 - 0.5

    fp = fixed_point(
        Phase(),
        0.0,
        [0.95],
        settle=20,
        difference=diff,
        project=lambda q: q % 1.0,
        scale=1.0,
        residual_scale=1.0,
    )
    assert fp.q[0] == pytest.approx(0.25, abs=1e-10)


def test_fixed_point_validation_branches():
    m = ArctanMap()
    for kw, pat in (
        ({"tol": 0.0}, "tol"),
        ({"max_iter": 0}, "max_iter"),
        ({"rel_step": -1.0}, "rel_step"),
        ({"max_halvings": -1}, "max_halvings"),
        ({"settle": -1}, "settle"),
        ({"max_step": 0.0}, "max_step"),
        ({"accept": -2.0}, "accept"),
        ({"method": "backward"}, "method"),
        ({"scale": 0.0}, "scale must be > 0"),
        ({"scale": np.nan}, "scale must be > 0"),
        ({"residual_scale": -1.0}, "residual_scale must be > 0"),
    ):
        with pytest.raises(ParameterError, match=pat):
            fixed_point(m, 0.0, [2.0], **kw)
    with pytest.raises(ParameterError, match="u must be a finite"):
        fixed_point(m, np.nan, [2.0])
    with pytest.raises(ParameterError, match="u must be a finite"):
        fixed_point(m, np.zeros((2, 2)), [2.0])
    with pytest.raises(DataError, match="guess must be numeric"):
        fixed_point(m, 0.0, ["a"])
    with pytest.raises(DataError, match="guess must have shape 1-D"):
        fixed_point(m, 0.0, [[1.0]])
    with pytest.raises(DataError, match="guess must be finite"):
        fixed_point(m, 0.0, [np.inf])
    falls = LinearReturnMap(np.array([[2.0]]), np.zeros(1), fall_radius=1.0)
    with pytest.raises(ConvergenceError, match="settling"):
        fixed_point(falls, 0.0, [0.9], settle=3)
    # a map that never converges in max_iter (tolerance unreachable): the last residual named
    with pytest.raises(ConvergenceError, match="did not converge in 1 iterations"):
        fixed_point(ArctanMap(), 0.0, [4.5], max_iter=1)


# --------------------------------------------------------------------------------------------
# linearize: several inputs, options, validation
# --------------------------------------------------------------------------------------------
class TwoInput:
    """q⁺ = [q1 q2 + u1², sin q1 + u1 u2]; Φ = [[q2, q1], [cos q1, 0]], Γ = [[2u1, 0], [u2, u1]]."""

    state_names = ("a", "b")

    def step(self, q, u):
        u = np.atleast_1d(u)
        return np.array([q[0] * q[1] + u[0] ** 2, np.sin(q[0]) + u[0] * u[1]])


def test_linearize_two_inputs_analytic():
    q, u = np.array([0.4, -0.7]), np.array([0.9, -1.3])
    lin = linearize(TwoInput(), q, u)
    assert np.allclose(lin.Phi, [[-0.7, 0.4], [np.cos(0.4), 0.0]], rtol=1e-8, atol=1e-10)
    assert np.allclose(lin.Gamma, [[1.8, 0.0], [-1.3, 0.9]], rtol=1e-8, atol=1e-10)
    assert lin.summary()["n_inputs"] == 2
    only = linearize(TwoInput(), q, u, inputs=False)
    assert only.Gamma.shape == (2, 0)
    assert np.allclose(only.Phi, lin.Phi)


def test_linearize_wrapped_difference():
    # a phase component near the wrap: plain differences see a jump of ≈ 1, the wrapped ones
    # the true slope 1 (x⁺ = x + 0.3 mod 1 at x = 0.7 − tiny)
    class Shift:
        state_names = ("phase",)

        def step(self, q, u):
            return np.array([(q[0] + 0.3) % 1.0])

    q = [0.7 - 1e-9]
    lin = linearize(Shift(), q, 0.0, difference=lambda a, b: (b - a + 0.5) % 1 - 0.5, inputs=False)
    assert lin.Phi[0, 0] == pytest.approx(1.0, rel=1e-6)


def test_linearize_validation_branches():
    m = TwoInput()
    with pytest.raises(ParameterError, match="rel_steps must name"):
        linearize(m, [0.4, 0.1], [1.0, 1.0], rel_steps=())
    with pytest.raises(ParameterError, match="rel_steps"):
        linearize(m, [0.4, 0.1], [1.0, 1.0], rel_steps=(1e-3, 0.0))
    with pytest.raises(ParameterError, match="u_scale must be > 0"):
        linearize(m, [0.4, 0.1], [1.0, 1.0], u_scale=-1.0)
    falls = LinearReturnMap(np.eye(1), np.zeros(1), fall_radius=1e-12)
    with pytest.raises(ConvergenceError, match="falls for every trial step in q\\[0\\]"):
        linearize(falls, [0.0], 0.0)


# --------------------------------------------------------------------------------------------
# stability_limits: every branch
# --------------------------------------------------------------------------------------------
def test_stability_limits_infinite_and_one_sign():
    # q⁺ = 0.5 q never falls in q2: limit inf up to max_perturbation; only + searched: − is nan
    m = LinearReturnMap(np.diag([0.5, 0.5]), np.zeros(2), fall_radius=[0.2, np.inf])
    lim = stability_limits(m, [0, 0], 0.0, n_steps=3, signs=(1,), max_perturbation=[1.0, 8.0])
    assert lim.positive[0] == pytest.approx(0.4, rel=2e-3)
    assert np.isinf(lim.positive[1])
    assert np.all(np.isnan(lim.negative))
    assert lim.limits[0] == pytest.approx(0.4, rel=2e-3)
    # weights: 1/q_f², zero weight where the limit is infinite
    assert np.allclose(np.diag(weights_from_limits(lim)), [1 / lim.limits[0] ** 2, 0.0])
    assert lim.summary() == {"limit_q1": lim.limits[0], "limit_q2": np.inf}


def test_stability_limits_bracket_width_and_controller():
    m = LinearReturnMap(np.array([[2.0]]), np.array([[1.0]]), fall_radius=1.0)
    # open loop doubles δ each step: survives 4 steps iff 2⁴ δ ≤ 1 → 1/16
    lim = stability_limits(m, [0.0], 0.0, n_steps=4, rtol=1e-9)
    assert lim.limits[0] == pytest.approx(1 / 16, rel=1e-8)
    # feedback u = −1.5 q makes it q⁺ = 0.5 q
    lim_c = stability_limits(
        m, [0.0], 0.0, n_steps=4, rtol=1e-9, controller=lambda q, k: -1.5 * q, max_perturbation=10.0
    )
    # the only constraint is the first step, |0.5 δ| ≤ 1 → δ ≤ 2
    assert lim_c.limits[0] == pytest.approx(2.0, rel=1e-8)


def test_stability_limits_validation_branches():
    m = LinearReturnMap(np.diag([0.5, 0.5]), np.zeros(2), fall_radius=1.0)
    with pytest.raises(ParameterError, match="n_steps"):
        stability_limits(m, [0, 0], 0.0, n_steps=0)
    with pytest.raises(ParameterError, match="rtol"):
        stability_limits(m, [0, 0], 0.0, rtol=0.0)
    with pytest.raises(ParameterError, match="signs"):
        stability_limits(m, [0, 0], 0.0, signs=())
    with pytest.raises(ParameterError, match="initial ≤ max_perturbation"):
        stability_limits(m, [0, 0], 0.0, initial=0.0)
    with pytest.raises(ParameterError, match="initial ≤ max_perturbation"):
        stability_limits(m, [0, 0], 0.0, initial=1.0, max_perturbation=0.5)
    # the unperturbed start falls (|0.5·3| > 1): refused before searching
    with pytest.raises(ConvergenceError, match="already fails"):
        stability_limits(m, [3.0, 0.0], 0.0)


# --------------------------------------------------------------------------------------------
# documented defaults and edges the tests above do not reach (mutation survivors)
# --------------------------------------------------------------------------------------------
def test_fixed_point_checks_scale_even_when_the_guess_is_already_the_fixed_point():
    m = LinearReturnMap(np.array([[0.5]]), np.zeros(1), q_star=[1.0])
    assert fixed_point(m, 0.0, [1.0]).iterations == 0  # F(q*) = 0: no Newton step taken
    with pytest.raises(ParameterError, match="scale must be > 0"):
        fixed_point(m, 0.0, [1.0], scale=0.0)


def test_fixed_point_max_halvings_counts_the_halvings_tried():
    # ArctanMap(1.5) from 4.5: d = 3, Newton step δq = −(1 + d²)·arctan d = −12.49; a shortened
    # step λ·δq reduces |arctan(d + λ δq)| below arctan 3 iff |3 − 12.49 λ| < 3, i.e. λ < 0.480:
    # λ = 1 and 1/2 fail, λ = 1/4 (two halvings) is the first accepted step
    assert abs(3 - 0.5 * 10 * np.arctan(3.0)) > 3 > abs(3 - 0.25 * 10 * np.arctan(3.0))
    fp = fixed_point(ArctanMap(1.5), 0.0, [4.5], max_halvings=2, tol=1e-12)
    assert fp.q[0] == pytest.approx(1.5, abs=1e-11)
    with pytest.raises(ConvergenceError, match="no Newton step reduces"):
        fixed_point(ArctanMap(1.5), 0.0, [4.5], max_halvings=1)


def test_fixed_point_accepts_a_slight_increase_after_seven_halvings():
    # q⁺ = q/2 (F = −q/2, Newton step −q exact) with a projection that reflects every trial
    # point about the guess 1: the trial 1 − λ lands on 1 + λ, residual (1 + λ)/2 > 1/2 for
    # every λ. The documented rule accepts, after 7 halvings (λ = 1/128), a residual below
    # 1.5 × the current one: (1 + 1/128)/2 = 0.50390625
    m = LinearReturnMap(np.array([[0.5]]), np.zeros(1))

    def reflect(q):
        return 2.0 - q

    with pytest.raises(ConvergenceError, match="residual ‖P.q.−q‖∞ = 0.504 "):
        fixed_point(m, 0.0, [1.0], project=reflect, max_iter=1, max_halvings=7)
    with pytest.raises(
        ConvergenceError, match=r"no Newton step reduces the residual .‖P.q.−q‖∞ = 0.5\)"
    ):
        fixed_point(m, 0.0, [1.0], project=reflect, max_iter=1, max_halvings=6)


class _Recording:
    """Wraps a map and records every state it is stepped from."""

    def __init__(self, inner):
        self.inner = inner
        self.state_names = inner.state_names
        self.starts = []

    def step(self, q, u):
        self.starts.append(np.array(q, dtype=float))
        return self.inner.step(q, u)


def test_stability_limits_default_first_trial_is_1e_3_of_the_scale():
    # documented default: initial = 1e-3 × scale of q* (here |q*| = 50 → δ₁ = 0.05)
    m = _Recording(LinearReturnMap(np.array([[0.5]]), np.zeros(1), q_star=[50.0], fall_radius=1.0))
    lim = stability_limits(m, [50.0], 0.0, n_steps=1, signs=(1,), rtol=1e-9)
    assert m.starts[0][0] == 50.0  # the unperturbed check first
    assert m.starts[1][0] - 50.0 == pytest.approx(0.05, rel=1e-12)
    assert m.starts[2][0] - 50.0 == pytest.approx(0.10, rel=1e-12)  # then doubled
    assert lim.limits[0] == pytest.approx(2.0, rel=1e-8)  # |0.5 δ| ≤ 1


@pytest.mark.parametrize(("radius", "finite"), [(900.0, True), (1500.0, False)])
def test_stability_limits_default_largest_trial_is_1e3_of_the_scale(radius, finite):
    # q⁺ = q (deviation kept): falls iff δ > radius; δ is tried up to 1e3 × |q*| = 1000
    m = LinearReturnMap(np.array([[1.0]]), np.zeros(1), q_star=[1.0], fall_radius=radius)
    lim = stability_limits(m, [1.0], 0.0, n_steps=1, signs=(1,), rtol=1e-9)
    if finite:
        assert lim.limits[0] == pytest.approx(radius, rel=1e-8)
    else:
        assert np.isinf(lim.limits[0])


def test_stability_limits_initial_equal_to_max_perturbation_is_allowed():
    # "0 < initial ≤ max_perturbation": equality is a valid one-point search range
    m = LinearReturnMap(np.array([[1.0]]), np.zeros(1), fall_radius=0.3)
    lim = stability_limits(m, [0.0], 0.0, n_steps=1, initial=0.5, max_perturbation=0.5, rtol=1e-9)
    assert lim.limits[0] == pytest.approx(0.3, rel=1e-8)
    lim = stability_limits(m, [0.0], 0.0, n_steps=1, initial=0.2, max_perturbation=0.2)
    assert np.isinf(lim.limits[0])


def test_dlqr_accepts_nested_lists_and_a_flat_gamma_list():
    # array_like inputs (as printed in the chapter): the same gain as python-control's
    A, B, Q = _system()
    K, S, _ = dlqr(A.tolist(), B.tolist(), Q.tolist(), 0.7)
    K_ref, S_ref, _ = control.dlqr(A, B, Q, 0.7 * np.eye(2))
    assert np.allclose(K, K_ref, rtol=1e-9, atol=1e-12)
    assert np.allclose(S, S_ref, rtol=1e-9, atol=1e-12)
    K1, _, _ = dlqr(A.tolist(), B[:, 0].tolist(), Q.tolist(), 0.7)
    K1_ref, _, _ = control.dlqr(A, B[:, :1], Q, 0.7)
    assert K1.shape == (1, 3) and np.allclose(K1, K1_ref, rtol=1e-9, atol=1e-12)
