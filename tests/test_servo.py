"""Tests of ipmc.servo: LQ servo with observer and N⁻¹ compensation (chapter §8.3.4).

Independent references: scipy's Riccati solvers (LQ and Kalman gains), the separation
principle (closed-loop poles = regulator ∪ observer poles), python-control's discrete
forced response of the closed loop, the static inverse of the plant (integral action), the
actuator's own simulation (current), exact cancellation N⁻¹∘N, and analytic static limits.
"""

from __future__ import annotations

import json
import warnings

import control
import numpy as np
import pandas as pd
import pytest
import scipy.linalg as sla
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from ipmc.actuator import LinearActuator
from ipmc.errors import DataError, IdentificationError, ParameterError
from ipmc.servo import (
    Compensation,
    Reference,
    ServoPlant,
    StaticMap,
    UnreachableReferenceWarning,
    design_lq_servo,
    simulate_servo,
)
from ipmc.servo.plant import actuator_ss

# Static gain of the Na⁺ unit, P(0) = P2(0)·P1(0) = (−2.865 m/N)(−5.52e-4 N/V) (Eq. 8.1).
NA_DC_GAIN = 1.5811966714539e-3  # m/V
MONOTONE = StaticMap(coefficients=(0.0, 1.0, 0.0, -0.025))  # N' = 1 − 0.075 x² > 0 on ±3 V
NON_MONOTONE = StaticMap(coefficients=(0.0, 1.0, 0.0, -0.2))  # N' < 0 for |x| > 1.29 V


@pytest.fixture(scope="module")
def design():
    return design_lq_servo("Na")


# -- design ---------------------------------------------------------------------------------
def test_design_is_stable_discrete(design):
    assert design.dt == 1e-3
    assert np.max(np.abs(design.regulator_poles)) < 1.0
    assert np.max(np.abs(design.observer_poles)) < 1.0
    # Separation principle: the assembled closed loop has exactly both pole sets.
    cl = np.sort_complex(np.linalg.eigvals(design.closed_loop().A))
    expected = np.sort_complex(np.r_[design.regulator_poles, design.observer_poles])
    np.testing.assert_allclose(cl, expected, atol=1e-7)


def test_dc_gain_of_model_matches_eq_8_1(design):
    assert design.dc_gain == pytest.approx(NA_DC_GAIN, rel=1e-10)
    lo, hi = design.output_range
    assert hi == pytest.approx(3.0 * NA_DC_GAIN, rel=1e-10) and lo == -hi


def test_lq_gain_matches_scipy_dare(design):
    # Second method: solve the augmented discrete Riccati equation with scipy directly.
    Ad, Bd, Cd = design.model_d.A, design.model_d.B, design.model_d.C
    n, h = design.n_states, design.dt
    Aa = np.block([[Ad, np.zeros((n, 1))], [h * Cd, np.ones((1, 1))]])
    Ba = np.vstack([Bd, [[0.0]]])
    P = sla.solve_discrete_are(Aa, Ba, design.Q, np.array([[design.R]]))
    K = np.linalg.solve(design.R + Ba.T @ P @ Ba, Ba.T @ P @ Aa)[0]
    np.testing.assert_allclose(np.r_[design.K, design.Ki], K, rtol=1e-6, atol=1e-9)


def test_kalman_gain_matches_scipy_dare(design):
    Ad, Bd, Cd = design.model_d.A, design.model_d.B, design.model_d.C
    qn, rn = 0.1**2, 1e-5**2  # the defaults process_noise, measurement_noise
    P = sla.solve_discrete_are(Ad.T, Cd.T, qn * Bd @ Bd.T, np.array([[rn]]))
    L = Ad @ P @ Cd.T / (Cd @ P @ Cd.T + rn)  # predictor-form gain
    np.testing.assert_allclose(design.L, L[:, 0], rtol=1e-5, atol=1e-12 * np.abs(L).max())


def test_pole_placement_observer():
    poles = np.array([-20, -25, -30, -35, -40, -45 + 10j, -45 - 10j])
    d = design_lq_servo("Na", observer="poles", observer_poles=poles)
    np.testing.assert_allclose(
        np.sort_complex(d.observer_poles), np.sort_complex(np.exp(poles * d.dt)), atol=1e-9
    )
    d0 = design_lq_servo("Na", observer="poles")  # default placement
    assert np.max(np.abs(d0.observer_poles)) < 1.0


def test_closed_loop_unit_dc_gain(design):
    # Integral action: r → y has static gain exactly 1.
    assert float(design.closed_loop().dcgain()) == pytest.approx(1.0, abs=1e-9)


def test_gain_margin_predicts_instability(design):
    # Independent check of the margin: scale the plant by the margin ±1 %.
    gm = design.gain_margin
    assert 1.5 < gm < 20 and design.phase_margin_deg > 20

    assert _closed_loop_radius(design, 0.99 * gm) < 1.0 < _closed_loop_radius(design, 1.01 * gm)
    # ... and no lower limit: stable for every plant gain factor in (0, GM).
    for k in np.r_[np.logspace(-3, 0, 13), np.linspace(1.0, 0.99 * gm, 13)]:
        assert _closed_loop_radius(design, k) < 1.0


def _closed_loop_radius(design, k):
    """Largest closed-loop pole radius with the plant gain scaled by ``k``."""
    c = design.controller()
    Ad, Bd, Cd = design.model_d.A, design.model_d.B, design.model_d.C * k
    A = np.block([[Ad, Bd @ c.C], [c.B[:, 1:] @ Cd, c.A]])
    return np.max(np.abs(np.linalg.eigvals(A)))


def test_design_rejects_bad_options():
    with pytest.raises(ParameterError, match="dt"):
        design_lq_servo("Na", dt=0.5)
    with pytest.raises(ParameterError, match="observer"):
        design_lq_servo("Na", observer="magic")
    with pytest.raises(ParameterError, match="R"):
        design_lq_servo("Na", R=-1.0)
    with pytest.raises(ParameterError, match="voltage_limit"):
        design_lq_servo("Na", voltage_limit=4.0)
    with pytest.raises(ParameterError, match="observer_poles"):
        design_lq_servo("Na", observer="poles", observer_poles=[-1.0, -2.0])
    with pytest.raises(ParameterError, match="plant"):
        design_lq_servo(42)


# -- simulation -----------------------------------------------------------------------------
def test_simulation_matches_closed_loop_forced_response(design):
    # Small step, no saturation: the loop simulation equals python-control's forced response.
    res = simulate_servo(design, None, "step:0.0005", 3.0)
    assert res.summary()["saturation_fraction"] == 0.0
    fr = control.forced_response(design.closed_loop(), T=res.time, U=res.reference)
    np.testing.assert_allclose(res.displacement, np.ravel(fr.outputs), atol=1e-12)


@pytest.mark.parametrize("gain", [0.8, 1.0, 1.2])
def test_step_tracking_with_gain_mismatch(design, gain):
    step = 2e-3
    plant = ServoPlant.from_actuator("Na", gain=gain)
    s = simulate_servo(design, plant, step, 20.0).summary()
    # Linear closed loop with the mismatched plant: all poles inside the unit circle.
    assert _closed_loop_radius(design, gain) < 1.0
    assert s["steady_state_error_rel"] <= 1e-3
    # Integral action finds the static inverse of the *true* plant: v = r / (gain·P(0)).
    assert s["final_voltage_v"] == pytest.approx(step / (gain * NA_DC_GAIN), rel=1e-3)
    assert s["peak_voltage_v"] <= 3.0
    assert 0.05 < s["rise_time_s"] < 1.0


def test_voltage_never_exceeds_limit(design):
    ref = Reference(kind="square", amplitude=4.5e-3, period=4.0)
    res = simulate_servo(design, None, ref, 8.0, noise=2e-5, seed=3, anti_windup=False)
    assert np.max(np.abs(res.voltage)) <= 3.0
    assert res.summary()["saturation_fraction"] > 0.05  # it really does saturate


def test_anti_windup_reduces_overshoot(design):
    on = simulate_servo(design, None, 4e-3, 6.0, anti_windup=True).summary()
    off = simulate_servo(design, None, 4e-3, 6.0, anti_windup=False).summary()
    assert on["saturation_fraction"] > 0 and off["saturation_fraction"] > 0
    assert on["overshoot"] < off["overshoot"]
    assert off["overshoot"] - on["overshoot"] > 0.1  # 8.5 % vs 37 % measured
    for s in (on, off):
        assert s["steady_state_error_rel"] <= 1e-3


def test_unreachable_reference_warns_and_flags(design):
    beyond = 1.05 * 3.0 * NA_DC_GAIN
    with pytest.warns(UnreachableReferenceWarning, match="outside the static range"):
        res = simulate_servo(design, None, beyond, 5.0)
    s = res.summary()
    assert s["reference_unreachable"] is True and s["saturated_at_end"] is True
    assert s["final_voltage_v"] == 3.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnreachableReferenceWarning)
        s2 = simulate_servo(design, None, 0.95 * 3.0 * NA_DC_GAIN, 5.0).summary()
    assert s2["reference_unreachable"] is False


def test_slow_mode_makes_voltage_creep(design):
    alpha = 0.3
    nominal = simulate_servo(design, None, 2e-3, 20.0).summary()
    slow = ServoPlant.from_actuator("Na", slow_mode_fraction=alpha, slow_mode_time_constant=20.0)
    creep = simulate_servo(design, slow, 2e-3, 20.0).summary()
    assert abs(nominal["voltage_drift_v_per_s"]) < 1e-5
    assert creep["voltage_drift_v_per_s"] > 5e-3
    # With a faster slow mode the loop settles: v → r / (P(0)·(1 − α)) (static analysis).
    fast = ServoPlant.from_actuator("Na", slow_mode_fraction=alpha, slow_mode_time_constant=1.0)
    s = simulate_servo(design, fast, 2e-3, 40.0).summary()
    assert s["final_voltage_v"] == pytest.approx(2e-3 / (NA_DC_GAIN * (1 - alpha)), rel=1e-3)


def test_noise_is_seeded_and_has_the_given_size(design):
    a = simulate_servo(design, None, 1e-3, 2.0, noise=1e-5, seed=7)
    b = simulate_servo(design, None, 1e-3, 2.0, noise=1e-5, seed=7)
    c = simulate_servo(design, None, 1e-3, 2.0, noise=1e-5, seed=8)
    np.testing.assert_array_equal(a.displacement, b.displacement)
    assert not np.array_equal(a.displacement, c.displacement)
    assert np.std(a.measurement - a.displacement) == pytest.approx(1e-5, rel=0.05)


def test_current_matches_actuator_simulation(design):
    res = simulate_servo(design, None, 2e-3, 2.0)
    ref = LinearActuator(ion="Na").simulate(res.time, res.voltage)
    np.testing.assert_allclose(res.current, ref.current, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.power, res.voltage * res.current)
    np.testing.assert_allclose(res.displacement, ref.displacement, atol=1e-12)


def test_result_table_and_summary_keys(design):
    res = simulate_servo(design, None, "sine:0.001:2", 4.0)
    df = res.to_pandas()
    assert {"time_s", "reference_m", "displacement_m", "voltage_v", "current_a"} <= set(df)
    s = res.summary()
    assert np.isnan(s["rise_time_s"]) and np.isnan(s["steady_state_error_rel"])  # no step
    assert s["rms_error_m"] < 1e-3


def test_simulate_rejects_bad_input(design):
    with pytest.raises(ParameterError, match="design"):
        simulate_servo("nope")
    with pytest.raises(ParameterError, match="noise"):
        simulate_servo(design, noise=-1.0)
    with pytest.raises(ParameterError, match="dt"):
        simulate_servo(design, dt=2e-3)
    with pytest.raises(ParameterError, match="gain"):
        ServoPlant.from_actuator("Na", gain=0.0)
    with pytest.raises(ParameterError, match="slow_mode_fraction"):
        ServoPlant.from_actuator("Na", slow_mode_fraction=1.5)


# -- references -----------------------------------------------------------------------------
def test_reference_kinds(tmp_path):
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.5])
    np.testing.assert_allclose(Reference.parse("step:0.002:1").sample(t), [0, 0, 2e-3, 2e-3, 2e-3])
    np.testing.assert_allclose(
        Reference.parse("square:0.001:2").sample(t), [1e-3, 1e-3, -1e-3, -1e-3, 1e-3]
    )
    np.testing.assert_allclose(Reference.parse("sine:0.001:2").sample([0.5]), [1e-3])
    p = tmp_path / "ref.csv"
    pd.DataFrame({"time_s": [0.0, 1.0, 2.0], "reference_m": [0.0, 2e-3, 1e-3]}).to_csv(p)
    np.testing.assert_allclose(
        Reference.parse(f"csv:{p}").sample([0.5, 1.5, 9.0]), [1e-3, 1.5e-3, 1e-3]
    )
    stair = Reference.from_csv(p, interpolation="previous")
    np.testing.assert_allclose(stair.sample([0.5, 1.5]), [0.0, 2e-3])
    with pytest.raises(ParameterError, match="cannot parse"):
        Reference.parse("ramp:1")
    bad = tmp_path / "bad.csv"
    pd.DataFrame({"t": [0.0, 1.0]}).to_csv(bad)
    with pytest.raises(DataError, match="reference_m"):
        Reference.from_csv(bad)


# -- compensation ---------------------------------------------------------------------------
def test_inverse_roundtrip_on_range():
    c = Compensation(map=MONOTONE)
    x = np.linspace(-3.0, 3.0, 10001)
    assert c.check_roundtrip(x) <= 1e-6
    assert c.roundtrip_error <= 1e-6
    assert c.upper == pytest.approx(3.0 - 0.025 * 27)  # N(3) = 2.325


@settings(max_examples=30, deadline=None)
@given(c1=st.floats(0.2, 3.0), c3=st.floats(-0.02, 0.2), x=st.floats(-3.0, 3.0))
def test_inverse_roundtrip_property(c1, c3, x):
    # N(x) = 0.1 + c1 x + c3 x³ has N' = c1 + 3 c3 x², strictly positive on ±3 V when
    # c1 > 0 and c1 + 27 c3 > 0.
    assume(c1 + 27 * c3 > 0.05)
    n = StaticMap(coefficients=(0.1, c1, 0.0, c3))
    assert n.monotone
    assert abs(float(n.inverse(n.nonlinearity(x))) - x) <= 1e-6


def test_non_monotone_map_is_refused():
    with pytest.raises(IdentificationError, match="not monotone"):
        Compensation(map=NON_MONOTONE)
    with pytest.raises(IdentificationError, match="not monotone"):
        design_lq_servo("Na", compensation=NON_MONOTONE)
    with pytest.raises(IdentificationError, match="not monotone"):
        NON_MONOTONE.inverse(0.1)
    with pytest.raises(ParameterError, match="nonlinearity"):
        Compensation(map=object())


def test_compensation_cancels_the_static_map():
    # N⁻¹·K in front of P·N (Fig. 8.10) is exactly the linear loop: same trajectory, even
    # through saturation, when the linear loop saturates at the image N(±3 V) = ±2.325.
    G = actuator_ss(LinearActuator(ion="Na"))
    d_lin = design_lq_servo(G, voltage_limit=2.325)
    d_comp = design_lq_servo(G, compensation=MONOTONE)
    hammer = ServoPlant(linear=G, nonlinearity=MONOTONE.nonlinearity)
    ref = 1.5e-3
    lin = simulate_servo(d_lin, G, ref, 5.0)
    comp = simulate_servo(d_comp, hammer, ref, 5.0)
    assert lin.summary()["saturation_fraction"] > 0.0
    np.testing.assert_array_equal(comp.saturated, lin.saturated)
    # (to the N⁻¹ lookup table's measured error, ≤ 1e-7 V here)
    assert d_comp.compensation.table_error < 1e-6
    np.testing.assert_allclose(comp.displacement, lin.displacement, atol=1e-9)
    np.testing.assert_allclose(MONOTONE.nonlinearity(comp.voltage), lin.voltage, atol=1e-6)
    # The reachable range shrinks to P(0)·N(±3 V).
    assert d_comp.output_range[1] == pytest.approx(NA_DC_GAIN * 2.325, rel=1e-9)


def test_hammerstein_model_integration():
    from ipmc.identify import hammerstein as hm  # in-package: a broken import must fail
    from ipmc.identify._sim import discrete_matrices, dsim

    G = actuator_ss(LinearActuator(ion="Na"))
    levels = np.linspace(-3.0, 3.0, 41)[np.random.default_rng(1).permutation(41)]
    u = np.r_[0.0, np.repeat(levels, 300)]
    y = dsim(*discrete_matrices(G, 1e-3), MONOTONE.nonlinearity(u))[:, 0]
    h = hm.Hammerstein(hm.GaussianPolynomial(n_centers=7, degree=3), linear=G).fit(u, y, 1e-3)
    d = design_lq_servo(h)  # the Hammerstein model supplies both P and N⁻¹
    assert d.compensation is not None and d.compensation.roundtrip_error <= 1e-6
    true = ServoPlant(linear=G, nonlinearity=MONOTONE.nonlinearity)
    s = simulate_servo(d, true, 2e-3, 10.0).summary()
    assert s["steady_state_error_rel"] <= 1e-3 and s["peak_voltage_v"] <= 3.0
    # A Hammerstein fitted to a non-monotone N is refused (its monotone range is too short).
    y2 = dsim(*discrete_matrices(G, 1e-3), NON_MONOTONE.nonlinearity(u))[:, 0]
    h2 = hm.Hammerstein(hm.GaussianPolynomial(n_centers=7, degree=3), linear=G).fit(u, y2, 1e-3)
    with pytest.raises(IdentificationError, match="N⁻¹"):
        design_lq_servo(h2)


# -- figure and CLI -------------------------------------------------------------------------
def test_fig8_11_quick(tmp_path):
    from ipmc.figures.registry import FigureContext
    from ipmc.figures.servo import fig8_11

    out = fig8_11(FigureContext(out_dir=tmp_path, quick=True))
    assert {"run", "time_s", "reference_m", "displacement_m", "voltage_v"} <= set(out.data)
    assert set(out.data["run"]) == {
        "model",
        "slow_mode",
        "anti_windup",
        "no_anti_windup",
        "hammerstein",
        "linear_design",
    }
    n = out.numbers
    assert n["max_closed_loop_pole_radius"] < 1.0
    assert n["peak_voltage_v"] <= 3.0
    assert n["voltage_drift_v_per_s_slow_mode"] > 10 * abs(n["voltage_drift_v_per_s_model"])
    assert n["overshoot_anti_windup"] < n["overshoot_no_anti_windup"]
    # With N at P2's input, N⁻¹ at the voltage input changes the tracking little (measured:
    # RMS error within 1 % for this map); integral action removes the static error.
    rms_h, rms_l = n["rms_error_m_hammerstein"], n["rms_error_m_linear_design"]
    assert abs(rms_h - rms_l) < 0.01 * rms_l  # measured: 0.09 %
    assert n["steady_state_error_rel_hammerstein"] < 1e-3
    # Static stroke of P2·N·P1 at 3 V, P2(0)·N(P1(0)·3 V), typed independently of the code:
    # P1(0), P2(0) from Eq. (8.1)'s printed coefficients; N(f) = f_s tanh(f/f_s) + q f²/f_s
    # with the documented defaults f_s = 3 mN, q = 0.1 (identify.procedure.large_deformation).
    f = (-3.93e-2 / 71.2) * 3.0
    stroke = (-3.81e6 / 1.33e6) * (3e-3 * np.tanh(f / 3e-3) + 0.1 * f**2 / 3e-3)
    assert n["true_nonlinear_output_max_m"] == pytest.approx(stroke, rel=1e-12)
    import matplotlib.pyplot as plt

    plt.close(out.fig)


def test_cli_servo(tmp_path):
    from typer.testing import CliRunner

    from ipmc.cli import app

    runner = CliRunner()
    csv = tmp_path / "servo.csv"
    png = tmp_path / "servo.png"
    r = runner.invoke(
        app,
        [
            "servo",
            "--ion",
            "Na",
            "--reference",
            "step:0.002",
            "--duration",
            "3",
            "--json",
            "--csv",
            str(csv),
            "--plot",
            str(png),
        ],
    )
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["peak_voltage_v"] <= 3.0 and s["reference_unreachable"] is False
    assert csv.is_file() and png.is_file() and (tmp_path / (csv.stem + ".run.json")).is_file()
    assert len(pd.read_csv(csv)) == 3001
    r2 = runner.invoke(app, ["servo", "--reference", "step:0.006", "--duration", "2", "--json"])
    assert r2.exit_code == 0
    assert json.loads(r2.stdout)["reference_unreachable"] is True


def test_weights_and_matrix_q():
    d = design_lq_servo("Na")
    n = d.n_states
    C = d.model_d.C
    # A matrix Q equal to the default output weight gives the same gains.
    dq = design_lq_servo("Na", Q=1e6 * C.T @ C)
    np.testing.assert_allclose(np.r_[dq.K, dq.Ki], np.r_[d.K, d.Ki], rtol=1e-6)
    # A heavier input weight gives a smaller integral gain and a slower loop.
    slow = design_lq_servo("Na", R=10.0)
    assert abs(slow.Ki) < abs(d.Ki) and slow.crossover_rad_s < d.crossover_rad_s
    with pytest.raises(ParameterError, match="integral_weight"):
        design_lq_servo("Na", integral_weight=0.0)
    with pytest.raises(ParameterError, match="Q must"):
        design_lq_servo("Na", Q=np.eye(n + 1))
    # an indefinite Q is refused, a rank-one one (eigenvalues ±eps·‖Q‖ from rounding) is not
    with pytest.raises(ParameterError, match="semi-definite"):
        design_lq_servo("Na", Q=np.diag(np.r_[1.0, -1e-6 * np.ones(n - 1)]))


def test_discrete_lti_block_is_converted_back():
    # A Hammerstein model identified by N4SID carries a discrete LTI block; the servo brings
    # it back to continuous time by the inverse ZOH. Reference: the original continuous model.
    from ipmc.servo.plant import balanced

    G = actuator_ss(LinearActuator(ion="Na"))
    back = balanced(control.sample_system(G, 1e-3, method="zoh"))
    assert back.dt == 0
    np.testing.assert_allclose(np.sort_complex(back.poles()), np.sort_complex(G.poles()), rtol=1e-8)
    assert float(back.dcgain()) == pytest.approx(NA_DC_GAIN, rel=1e-8)


def test_plant_with_block_before_the_map():
    # y = P2[N(P1 v)] with N = identity is the linear actuator, up to the sample-and-hold of
    # P1's output (O(dt)); with N at the input (no pre) the open loop is exact.
    act = LinearActuator(ion="Na")
    t = np.arange(3001) * 1e-3
    v = np.where(t < 1.5, 2.5, -1.0)
    exact = act.simulate(t, v).displacement
    lin = ServoPlant.from_actuator(act).open_loop(t, v)
    # Round-off of the modal ZOH simulator (ipmc._lti.dsim): eps·cond(V), ≈1e-9 of the peak.
    np.testing.assert_allclose(lin, exact, atol=1e-9 * np.max(np.abs(exact)))
    split = ServoPlant(pre=act.unit.P1, nonlinearity=lambda f: f, linear=act.unit.P2)
    held = split.open_loop(t, v)
    assert np.max(np.abs(held - exact)) < 0.01 * np.max(np.abs(exact))
    # The closed loop uses the same discretisation as open_loop.
    d = design_lq_servo("Na")
    res = simulate_servo(d, split, 2e-3, 3.0)
    np.testing.assert_allclose(split.open_loop(res.time, res.voltage), res.displacement, atol=1e-12)


def _result(t, r, y, v=None):
    from ipmc.servo import ServoResult

    v = np.zeros_like(t) if v is None else v
    z = np.zeros_like(t)
    return ServoResult(
        time=t,
        reference=r,
        displacement=y,
        measurement=y,
        estimated_displacement=y,
        voltage=v,
        control=v,
        integrator=z,
        saturated=np.zeros(t.size, bool),
        current=z,
        power=z,
        voltage_limit=3.0,
        anti_windup=True,
        reference_unreachable=False,
        output_range=(-1.0, 1.0),
    )


def test_summary_metrics_against_analytic_responses():
    t = np.arange(200001) * 1e-4  # 20 s
    tau, r0 = 0.5, 2e-3
    # First order: rise 10→90 % = τ ln 9, settling (2 %) = τ ln 50, no overshoot.
    s = _result(t, np.full(t.size, r0), r0 * (1 - np.exp(-t / tau))).summary()
    assert s["rise_time_s"] == pytest.approx(tau * np.log(9), rel=1e-3)
    assert s["settling_time_s"] == pytest.approx(tau * np.log(50), rel=1e-3)
    assert s["overshoot"] == 0.0
    # Second order, ζ = 0.3: overshoot exp(−πζ/√(1−ζ²)) (= 0.3723).
    zeta, wn = 0.3, 6.0
    wd = wn * np.sqrt(1 - zeta**2)
    y = r0 * (
        1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t))
    )
    s = _result(t, np.full(t.size, r0), y).summary()
    assert s["overshoot"] == pytest.approx(np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2)), rel=1e-4)
    # Delayed step to +2 mm then to −1 mm: relative error refers to the 3 mm change.
    r = np.where(t < 1.0, 0.0, np.where(t < 10.0, r0, -1e-3))
    y = r + 3e-6  # a constant 3 µm offset
    s = _result(t, r, y).summary()
    assert s["steady_state_error_m"] == pytest.approx(3e-6, rel=1e-9)
    assert s["steady_state_error_rel"] == pytest.approx(1e-3, rel=1e-9)
    # Voltage drift: the slope of a ramp over the second half.
    s = _result(t, r, y, v=0.01 * t).summary()
    assert s["voltage_drift_v_per_s"] == pytest.approx(0.01, rel=1e-9)


def test_discrete_block_without_continuous_equivalent():
    # An identified discrete block with a pole on the negative real axis (as N4SID may give)
    # stays discrete; the servo is then designed and run at its sample time.
    from ipmc.servo.plant import balanced

    h = 1e-3
    Gd = control.sample_system(actuator_ss(LinearActuator(ion="Na")), h, method="zoh")
    Hz = control.tf([1.3], [1.0, 0.3], h)  # pole at z = −0.3, unit static gain
    block = control.ss(Gd * Hz)
    assert balanced(block).dt == h
    d = design_lq_servo(block, dt=h)
    assert np.max(np.abs(d.regulator_poles)) < 1 and np.max(np.abs(d.observer_poles)) < 1
    assert d.dc_gain == pytest.approx(NA_DC_GAIN, rel=1e-9)
    with pytest.raises(ParameterError, match="discrete-time at dt"):
        design_lq_servo(block, dt=2e-3)
    plant = ServoPlant(linear=block)
    s = simulate_servo(d, plant, 2e-3, 10.0).summary()
    assert s["steady_state_error_rel"] <= 1e-3 and s["peak_voltage_v"] <= 3.0
    # Open loop against python-control's discrete forced response.
    t = np.arange(2001) * h
    v = np.where(t < 1.0, 2.0, 0.5)
    ref = np.ravel(control.forced_response(block, T=t, U=v).outputs)
    np.testing.assert_allclose(plant.open_loop(t, v), ref, atol=1e-12)


def test_long_run_refused_up_front(design):
    # issue 14: a run beyond max_steps (1e9 s at the design's 1 ms sample time = 1e12
    # samples) is refused before any work, with the numbers; so is a fixed record_every
    # whose stored rows exceed max_samples (1 s at 1 ms: 1 001 rows > 100).
    h = design.dt
    with pytest.raises(ParameterError, match=r"1e\+12 steps.*max_steps = 100,000,000"):
        simulate_servo(design, reference="step:0.002", duration=1e12 * h)
    with pytest.raises(ParameterError, match="1,001 samples > max_samples = 100"):
        simulate_servo(
            design, reference="step:0.002", duration=1.0, record_every=1, max_samples=100
        )


def test_square_and_sine_references_are_the_shared_laws():
    # A square/sine reference switches where ipmc.drives' laws of the same period do
    # (the shared shapes), scaled to metres.
    from ipmc.drives import Sine, SquareWave

    t = np.linspace(0.0, 12.0, 1201) + 1e-9
    sq = Reference.parse("square:0.002:4").sample(t)
    np.testing.assert_array_equal(sq, 0.002 * SquareWave(amplitude=1.0, period=4.0).voltage(t))
    sn = Reference.parse("sine:0.001:3").sample(t)
    np.testing.assert_allclose(
        sn, 0.001 * Sine(amplitude=1.0, period=3.0).voltage(t), rtol=0, atol=1e-18
    )
