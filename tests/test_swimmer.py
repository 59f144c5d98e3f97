"""Tests of ipmc.swimmer (chapter §8.5, design.md §8).

Independent references used here:
* the second-order small-amplitude displacement of Purcell's three-link swimmer in RFT,
  derived symbolically in a different formulation (ipmc.swimmer.theory, docs/swimmer.md §5);
* conservation of the total momentum of body + fluid without drag, and the energy balance;
* a plain-NumPy re-implementation of the equations (rhs_numpy) and scipy's solve_ivp;
* the ion models' ordering (Na+ fastest, TEA+ slowest; chapter §8.2.2.3 / §8.5.2).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ipmc.drives import JointFunction, Sine, SquareWave, TravellingWave
from ipmc.errors import DataError, ParameterError
from ipmc.swimmer import (
    StokesRFT,
    StripTheory,
    SwimmerParams,
    build_model,
    simulate_stroke,
    simulate_swim,
)
from ipmc.swimmer.dynamics import (
    HAVE_NUMBA,
    body_fluid_angular_momentum,
    body_fluid_momentum,
    integrate,
    rhs_numpy,
    rhs_plain,
)
from ipmc.swimmer.simulate import cycle_window
from ipmc.swimmer.theory import purcell_displacement

# Under NUMBA_DISABLE_JIT=1 (.ci/run) the kernels run as plain Python, ~10³× slower: the
# tests below that integrate long or stiff runs are left to the compiled run.
needs_jit = pytest.mark.skipif(not HAVE_NUMBA, reason="long run; too slow without numba JIT")

P = SwimmerParams.chapter()
CHAPTER = TravellingWave.chapter()  # ±2.5 V, 2 s square waves, 0.25 cycle (90°) lag
NO_DRAG = StripTheory(drag_coefficient=0.0, skin_friction=False)


@pytest.fixture(scope="module")
def chapter_runs():
    """The chapter's drive (±2.5 V, 2 s, 90°) for the three ions, 30 s each."""
    return {ion: simulate_swim(P, CHAPTER, ions=ion, duration=30.0) for ion in ("Na", "Cs", "TEA")}


# --------------------------------------------------------------------------- parameters


def test_chapter_preset():
    assert P.n_links == 3 and P.n_joints == 2
    assert P.total_length == pytest.approx(0.120)  # chapter §8.5.1: 120 mm
    assert sum(P.link_masses) == pytest.approx(0.6e-3)  # 0.6 g
    # EI/l: 0.2 GPa · 2 mm · (0.2 mm)^3 / 12 / 10 mm
    assert P.joint_stiffness == pytest.approx(0.2e9 * 2e-3 * (200e-6) ** 3 / 12 / 10e-3)
    # strip added mass ½ρπh² per metre: 2.26 g per 40 mm link with a 6 mm fin (design.md §8)
    am = StripTheory().coefficients(P)["added_mass_per_length"][0] * 0.04
    assert am == pytest.approx(0.5 * 1000 * math.pi * 0.006**2 * 0.04)


@pytest.mark.parametrize(
    "changes",
    [
        {"link_lengths": ()},
        {"link_lengths": (0.04,)},
        {"link_lengths": (0.04, 0.0)},
        {"fin_depth": -1e-3},
        {"fin_depth": 0.0},
        {"total_mass": 0.0},
        {"free_length": 30e-3},  # longer than the 20 mm ribbon
        {"modulus": -1.0},
        {"water_viscosity": float("nan")},
    ],
)
def test_bad_parameters(changes):
    with pytest.raises(ParameterError):
        SwimmerParams.chapter(**changes)


def test_params_round_trip():
    import json

    p = SwimmerParams.chapter(fin_depth=5e-3, link_lengths=(0.03, 0.05, 0.03))
    assert SwimmerParams.from_dict(json.loads(json.dumps(p.to_dict()))) == p
    with pytest.raises(ParameterError, match="unknown"):
        SwimmerParams.from_dict({"fins": 2})


def test_bad_drive_and_ions():
    with pytest.raises(ParameterError, match="electrolysis"):
        SquareWave(amplitude=3.5, period=2.0)
    with pytest.raises(ParameterError, match="electrolysis"):
        simulate_swim(drive=JointFunction(lambda t: 4.0 + 0 * t[:, None] * [1, 1]), duration=1)
    with pytest.raises(ParameterError, match="2 joints"):
        simulate_swim(ions=["Na", "Na", "Na"], duration=1)
    with pytest.raises(ParameterError, match="unknown ion"):
        simulate_swim(ions="Xx", duration=1)
    with pytest.raises(ParameterError):
        simulate_swim(duration=-1.0)
    with pytest.raises(ParameterError, match="n_joints"):
        simulate_swim(drive=TravellingWave.chapter(3), duration=1)
    with pytest.raises(DataError):
        simulate_swim(drive=JointFunction(lambda t: np.zeros((t.size, 3))), duration=1)
    with pytest.raises(ParameterError):
        StokesRFT(c_n=0.0)


def test_square_wave_phase():
    d = TravellingWave(base=SquareWave(amplitude=2.0, period=4.0), lag=0.25)
    v = d(np.array([0.5, 1.5, 2.5, 3.5]))
    # joint 2 lags joint 1 by a quarter period (1 s)
    assert v[:, 0].tolist() == [2.0, 2.0, -2.0, -2.0]
    assert v[:, 1].tolist() == [-2.0, 2.0, 2.0, -2.0]
    s = TravellingWave(base=Sine(amplitude=1.0, period=4.0), lag=0.25)(np.array([1.0, 2.0]))
    np.testing.assert_allclose(s, [[1.0, 0.0], [0.0, 1.0]], atol=1e-12)


def test_cycle_window():
    t = np.arange(0, 6001) * 0.01
    i0, i1, n = cycle_window(t, 2.0)
    # the documented rule: skip max(2 periods, 25 % of 60 s) = 15 s, rounded up to whole 2 s
    # cycles = 16 s; then (60 − 16) / 2 = 22 whole cycles
    assert (t[i0], t[i1], n) == (pytest.approx(16.0), pytest.approx(60.0), 22)
    with pytest.raises(ParameterError):
        cycle_window(np.linspace(0, 1, 11), 2.0)


# --------------------------------------------------------------------------- equations


def test_kernel_matches_plain_numpy():
    """Compiled rhs vs the independent NumPy formulation (explicit ∂M/∂θ_k)."""
    model = build_model(P, StripTheory(), ["Na", "TEA"])
    rng = np.random.default_rng(1)
    for _ in range(5):
        y = model.initial_state() + rng.normal(size=model.state_size)
        y[5:10] *= 1e-5  # momenta of the right size
        v = rng.uniform(-2.5, 2.5, 2)
        dy, _ = model.rhs(y, v)
        ref = rhs_numpy(model, y, v)
        np.testing.assert_allclose(dy, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
        np.testing.assert_allclose(rhs_plain(model, y, v), ref, rtol=1e-10,
                                   atol=1e-12 * np.abs(ref).max())  # fmt: skip


@needs_jit
def test_rk4_matches_solve_ivp():
    """Fixed-step RK4 trajectory vs scipy DOP853 (rtol 1e-10) on the plain NumPy equations."""
    from scipy.integrate import solve_ivp

    drive = TravellingWave(base=Sine(amplitude=2.5, period=2.0))
    r = simulate_swim(P, drive, duration=3.0, output_dt=0.05)
    model = build_model(P, StripTheory(), "Na")
    sol = solve_ivp(
        lambda t, y: rhs_plain(model, y, drive(np.array([t]))[0]),
        (0.0, 3.0), model.initial_state(), method="DOP853", rtol=1e-10, atol=1e-14,
        t_eval=r.time,
    )  # fmt: skip
    assert sol.success
    np.testing.assert_allclose(r.nodes[:, 0, 0], sol.y[0], atol=1e-9)  # head x [m]
    np.testing.assert_allclose(r.headings, sol.y[2:5].T, atol=1e-8)


@needs_jit
def test_momentum_conserved_without_drag():
    """Added mass only: body + fluid momentum, recomputed from positions and velocities, stays
    at its initial value (zero from rest, and a non-zero value given initially)."""
    r = simulate_swim(P, CHAPTER, fluid=NO_DRAG, duration=8.0, output_dt=0.05)
    Pm = body_fluid_momentum(P, NO_DRAG, r.headings, r.qdot)
    body_scale = np.abs(r.qdot[:, :2]).max() * P.total_mass
    assert np.abs(r.head[-1] - r.head[0]).max() > 1e-3  # it does move
    assert np.abs(Pm).max() <= 1e-9 * body_scale
    # start with a push: p_x = 1e-6 kg m/s
    model = build_model(P, NO_DRAG, "Na")
    y0 = model.initial_state()
    y0[model.nq] = 1e-6
    h, n = 2e-3, 2000
    V = np.full((n + 1, 2), 2.5)
    Y, QD, nv = integrate(model, y0, h, n, 25, V, V[:-1].copy(), V[1:].copy())
    assert nv == Y.shape[0]
    Pm = body_fluid_momentum(P, NO_DRAG, Y[:, 2:5], QD)
    np.testing.assert_allclose(Pm[:, 0], 1e-6, rtol=1e-9)
    np.testing.assert_allclose(Pm[:, 1], 0.0, atol=1e-9 * 1e-6)


@needs_jit
def test_angular_momentum_conserved_without_drag():
    """Rotation invariance (Noether): body + fluid angular momentum about the origin is
    conserved without drag. Not enforced by the state variables (unlike p_x, p_y), so it checks
    the ∂M/∂θ terms; start with a push and a spin so that it is far from zero."""
    model = build_model(P, NO_DRAG, "Na")
    y0 = model.initial_state()
    y0[model.nq : model.nq + 5] = [1e-6, -5e-7, 2e-9, -1e-9, 3e-9]
    h, n = 2e-3, 3000
    t = np.arange(n + 1) * h
    drive = CHAPTER
    V = drive(t + 1e-9)
    Y, QD, nv = integrate(model, y0, h, n, 10, V, drive(t[:-1] + h / 2), drive(t[1:] - 1e-9))
    assert nv == Y.shape[0]
    H = body_fluid_angular_momentum(P, NO_DRAG, Y[:, :2], Y[:, 2:5], QD)
    scale = np.abs(Y[:, model.nq + 2 : model.nq + 5]).max() + 0.1 * 1e-6
    assert abs(H[0]) > 1e-3 * scale
    assert np.abs(H - H[0]).max() <= 1e-9 * scale
    # and drag breaks it (the check can fail)
    Yd, QDd, _ = integrate(
        build_model(P, StripTheory(), "Na"), y0, h, n, 10, V,
        drive(t[:-1] + h / 2), drive(t[1:] - 1e-9),
    )  # fmt: skip
    Hd = body_fluid_angular_momentum(P, NO_DRAG, Yd[:, :2], Yd[:, 2:5], QDd)
    assert np.abs(Hd - Hd[0]).max() > 1e-3 * scale


@needs_jit
@pytest.mark.parametrize(
    "fluid", [NO_DRAG, StripTheory(), StokesRFT()], ids=["ideal", "strip", "stokes"]
)
def test_energy_balance(fluid):
    """ΔT + ΔV_spring = actuator work − damping loss + fluid work (fluid work ≤ 0)."""
    r = simulate_swim(P, CHAPTER, fluid=fluid, duration=6.0)
    lhs = r.kinetic_energy + r.elastic_energy - r.kinetic_energy[0] - r.elastic_energy[0]
    rhs = r.actuator_work - r.damping_loss + r.fluid_work
    scale = np.abs(r.actuator_work).max() + r.damping_loss[-1]
    assert np.abs(lhs - rhs).max() <= 1e-7 * scale
    assert r.fluid_work[-1] <= 0.0
    if fluid is NO_DRAG:
        assert r.fluid_work[-1] == 0.0


# --------------------------------------------------------------------------- Stokes validation

RFT = StokesRFT(c_n=2.0, c_t=1.0)  # c_n = 2 c_t (slender-body ratio)


@needs_jit
@pytest.mark.parametrize(
    ("lengths", "phase"),
    [((0.04, 0.04, 0.04), 90.0), ((0.04, 0.04, 0.04), 45.0), ((0.03, 0.05, 0.03), 90.0)],
)
def test_purcell_small_amplitude(lengths, phase):
    """Net displacement per cycle vs the second-order theory; the error shrinks as ε²."""
    p = SwimmerParams.chapter(link_lengths=lengths)
    errs = []
    for eps in (0.02, 0.04):
        d = simulate_stroke(p, amplitude=eps, lag=phase / 360.0, fluid=RFT, steps_per_cycle=300)
        got = d.displacement_per_cycle()[-1, 0]
        ref = purcell_displacement(lengths[1], lengths[0], 2.0, 1.0, eps, phase)
        errs.append(abs(got / ref - 1.0))
    assert errs[0] < 5e-4
    assert errs[1] < 2e-3
    assert errs[1] / errs[0] == pytest.approx(4.0, rel=0.35)  # O(ε²) correction


@needs_jit
@settings(max_examples=15, deadline=None)
@given(
    ratio=st.floats(1.2, 5.0),
    arm=st.floats(0.5, 2.0),
    phase=st.floats(20.0, 160.0),
)
def test_purcell_theory_property(ratio, arm, phase):
    """Any c_n/c_t > 1, arm/central ratio and phase: simulation → theory at ε = 0.02."""
    lengths = (0.04 * arm, 0.04, 0.04 * arm)
    p = SwimmerParams.chapter(link_lengths=lengths)
    f = StokesRFT(c_n=ratio, c_t=1.0)
    d = simulate_stroke(p, amplitude=0.02, lag=phase / 360.0, fluid=f, steps_per_cycle=200)
    ref = purcell_displacement(0.04, 0.04 * arm, ratio, 1.0, 0.02, phase)
    assert d.displacement_per_cycle()[-1, 0] == pytest.approx(ref, rel=2e-3)


@needs_jit
def test_purcell_symmetries():
    base = simulate_stroke(amplitude=0.1, lag=0.25, fluid=RFT).displacement_per_cycle()[-1]
    assert base[0] > 0  # head→tail bending wave: towards the head
    rev = simulate_stroke(amplitude=0.1, lag=-0.25, fluid=RFT).displacement_per_cycle()[-1]
    assert rev[0] == pytest.approx(-base[0], rel=1e-9)
    inphase = simulate_stroke(amplitude=0.1, lag=0.0, fluid=RFT).displacement_per_cycle()
    assert np.abs(inphase).max() < 1e-12 * abs(base[0]) / 1e-3 + 1e-14
    iso = simulate_stroke(amplitude=0.1, fluid=StokesRFT(c_n=1.0, c_t=1.0))
    assert np.abs(iso.displacement_per_cycle()).max() < 1e-12
    for T in (0.1, 10.0):
        d = simulate_stroke(amplitude=0.1, period=T, fluid=RFT).displacement_per_cycle()[-1]
        np.testing.assert_allclose(d, base, rtol=1e-9, atol=1e-15)


@needs_jit
def test_stokes_torque_driven_matches_prescribed_stroke():
    """Second method for the inertia-free dynamics: replaying the joint angles of a
    moment-driven Stokes run as a prescribed stroke gives the same body motion."""
    from scipy.interpolate import CubicSpline

    r = simulate_swim(
        P,
        TravellingWave(base=Sine(amplitude=2.5, period=2.0)),
        fluid=StokesRFT(),
        duration=4.0,
        output_dt=1e-3,
    )
    spl = CubicSpline(r.time, r.joint_angles, axis=0)
    d = simulate_stroke(
        P, period=2.0, cycles=2, steps_per_cycle=2000, fluid=StokesRFT(),
        angles=lambda t: (spl(t), spl(t, 1)),
    )  # fmt: skip
    np.testing.assert_allclose(d.nodes, r.nodes, atol=1e-9)


@needs_jit
def test_divergence_is_a_result_and_auto_step_avoids_it():
    """A stiff swimmer (no joint damping, tiny Stokes drag): a too-long step diverges — reported
    as ok=False, and summary() refuses with ConvergenceError; the automatic step (bounded by the
    fastest eigenvalue of the linearised model) stays stable."""
    from ipmc.errors import ConvergenceError

    p = SwimmerParams.chapter(joint_damping=0.0)
    f = StokesRFT(c_n=1e-5, c_t=5e-6)
    bad = simulate_swim(p, fluid=f, duration=0.2, dt=1e-3)
    assert not bad.ok and "non-finite" in bad.failure
    with pytest.raises(ConvergenceError):
        bad.summary()
    good = simulate_swim(p, fluid=f, duration=0.2)
    # the step is output_dt / k: not longer than the bound, up to rounding (1e-9 relative)
    assert good.ok and good.dt <= (1.0 + 1e-9) / build_model(p, f).fastest_rate()


@pytest.mark.parametrize(
    ("dt", "h"), [(6.7e-3, 5e-3), (4e-3, 10e-3 / 3), (5e-3, 5e-3), (0.02, 0.01)]
)
def test_step_is_never_longer_than_asked(dt, h):
    """The RK4 step divides the output interval (10 ms here) and is not longer than ``dt``:
    rounding the ratio to the nearest whole number took 10 ms for a 6.7 ms bound."""
    r = simulate_swim(P, CHAPTER, duration=0.05, dt=dt)
    assert r.dt == pytest.approx(h, rel=1e-12) and r.dt <= dt


@needs_jit
def test_stokes_torque_driven_runs():
    r = simulate_swim(P, CHAPTER, fluid=StokesRFT(), duration=6.0)
    assert r.ok and np.all(r.kinetic_energy == 0.0)
    assert abs(r.summary()["speed_m_per_s"]) < 1e-2


# --------------------------------------------------------------------------- chapter behaviour


@needs_jit
def test_chapter_drive_head_first_and_ordering(chapter_runs):
    s = {k: r.summary() for k, r in chapter_runs.items()}
    for ion in s:
        assert chapter_runs[ion].ok
    v = {k: s[k]["speed_m_per_s"] for k in s}
    pw = {k: s[k]["power_w"] for k in s}
    assert 1e-3 < v["Na"] < 1e-1  # mm/s to cm/s, head first
    assert v["Na"] > v["Cs"] > v["TEA"] > 0
    assert pw["Na"] > pw["Cs"] > pw["TEA"] > 0
    assert 100 < s["Na"]["reynolds"] < 3000  # strip-theory regime
    assert abs(s["Na"]["lateral_drift_m_per_s"]) < 0.01 * v["Na"]
    # energy per distance = power / speed
    assert s["Na"]["energy_per_distance_j_per_m"] == pytest.approx(pw["Na"] / v["Na"])
    # mean electrical power vs the periodic steady state of the film circuit, from the Fourier
    # series of the ±A square wave: P = Σ_j Σ_{k odd} ½ (4A/πk)² Re Y(jkω)
    from ipmc.actuator import get_ion

    num, den = get_ion("Na").circuit.admittance_coeffs
    k = np.arange(1, 400001, 2)
    Y = np.polyval(num, 1j * k * math.pi) / np.polyval(den, 1j * k * math.pi)  # ω = π rad/s
    ref = 2 * np.sum(0.5 * (4 * 2.5 / (math.pi * k)) ** 2 * Y.real)
    assert pw["Na"] == pytest.approx(ref, rel=1e-4)


@needs_jit
def test_strip_theory_phase_symmetry(chapter_runs):
    """Reversing the phase reverses the swim; in-phase joints do not swim.

    −90° is the mirror image of +90° with joint 1's square wave shifted by half a period, so the
    steady swim is exactly reversed and only the decayed start-up transient differs."""
    v = chapter_runs["Na"].summary()["speed_m_per_s"]
    rev = simulate_swim(P, TravellingWave(base=CHAPTER.base, lag=-0.25), duration=30.0).summary()
    assert rev["speed_m_per_s"] == pytest.approx(-v, rel=1e-4)
    zero = simulate_swim(P, TravellingWave(base=CHAPTER.base, lag=0.0), duration=30.0).summary()
    assert abs(zero["speed_m_per_s"]) < 1e-6 * v


@needs_jit
def test_per_joint_ions(chapter_runs):
    """Partial doping: one ion per joint; {"Na": 1.0} is Na itself (design.md §3)."""
    same = simulate_swim(P, CHAPTER, ions=[{"Na": 1.0}, "Na"], duration=30.0)
    np.testing.assert_array_equal(same.nodes, chapter_runs["Na"].nodes)
    mixed = simulate_swim(P, CHAPTER, ions=["Na", "TEA"], duration=30.0)
    assert mixed.ions == ("Na", "TEA")
    v = mixed.summary()["speed_m_per_s"]
    # one slow joint: slower than all-Na, and a different moment on each joint
    assert v < chapter_runs["Na"].summary()["speed_m_per_s"]
    assert not np.allclose(mixed.moments[:, 0], mixed.moments[:, 1])
    half = simulate_swim(P, CHAPTER, ions={"Na": 0.5, "TEA": 0.5}, duration=10.0)
    assert half.ions == ("Na0.5+TEA0.5",) * 2


@needs_jit
def test_any_ion_model_works(chapter_runs):
    """An identified model given as transfer functions equal to Eq. (8.1) swims exactly like
    the built-in Na+; a registered ion and a three-ion mixture work too."""
    import control

    from ipmc.actuator import IonModel, get_ion

    na = get_ion("Na")
    ident = IonModel.from_transfer_functions(
        "identified", control.tf(list(na.p1_num), list(na.p1_den)), circuit=na.circuit
    )
    r = simulate_swim(P, CHAPTER, ions=ident, duration=30.0)
    np.testing.assert_allclose(r.nodes, chapter_runs["Na"].nodes, atol=1e-12)
    three = simulate_swim(P, ions={"Na": 0.2, "Cs": 0.3, "TEA": 0.5}, duration=10.0)
    assert three.ok and three.summary()["speed_m_per_s"] > 0


@needs_jit
def test_result_tables(chapter_runs):
    r = chapter_runs["Na"]
    df = r.to_pandas()
    for c in ("time_s", "head_x_m", "head_y_m", "joint1_rad", "joint2_rad", "v1_v", "v2_v",
              "i1_a", "power_w"):  # fmt: skip
        assert c in df.columns
    assert len(df) == r.time.size
    # nodes are consistent with the link lengths
    seg = np.linalg.norm(np.diff(r.nodes, axis=1), axis=-1)
    np.testing.assert_allclose(seg, 0.04, rtol=1e-12)


# --------------------------------------------------------------------------- figures and CLI


@needs_jit
def test_figures_quick(quick_report, quick_record):
    # the figures of the shared ``reproduce --quick`` run (conftest.py)
    rec = quick_record("fig8_19")
    assert rec.ok, rec.error
    df = pd.read_csv(quick_report / "fig8_19.csv")
    assert list(df.columns) == ["time_s", "head_x_m", "head_y_m", "joint1_rad", "joint2_rad",
                                "v1_v", "v2_v"]  # fmt: skip
    assert rec.numbers["head_first"] and rec.numbers["speed_mm_per_s"] > 1.0
    rec = quick_record("fig8_21")
    assert rec.ok, rec.error
    df = pd.read_csv(quick_report / "fig8_21.csv")
    assert set(df["ion"]) == {"Na", "Cs", "TEA"}
    assert {"frequency_hz", "speed_m_per_s", "power_w", "energy_per_distance_j_per_m"} <= set(df)
    assert rec.numbers["speed_order_na_cs_tea"] and rec.numbers["power_order_na_cs_tea"]
    assert rec.numbers["low_power_region_only_tea"]
    rec = quick_record("fig_swimmer_purcell")
    assert rec.ok, rec.error
    assert rec.numbers["ratio_at_smallest_amplitude"] == pytest.approx(1.0, abs=1e-4)
    assert rec.numbers["max_abs_in_phase_m"] < 1e-12


@needs_jit
def test_cli(tmp_path):
    import json

    from typer.testing import CliRunner

    from ipmc.cli import app

    runner = CliRunner()
    res = runner.invoke(app, ["swim", "--duration", "6", "--json", "--csv",
                              str(tmp_path / "s.csv"), "--animate", str(tmp_path / "s.gif"),
                              "--ion", "Na,Cs"])  # fmt: skip
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["speed_m_per_s"] > 0
    assert (tmp_path / "s.gif").stat().st_size > 1000
    assert (tmp_path / "s.run.json").exists()
    assert "head_x_m" in pd.read_csv(tmp_path / "s.csv").columns
    res = runner.invoke(app, ["swim", "--duration", "4", "--json", "--ion", "Na=0.5+TEA=0.5,Na"])
    assert res.exit_code == 0, res.output
    from ipmc.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["swim", "--amplitude", "3.5", "--duration", "2"])
    assert exc.value.code == 1


@pytest.mark.slow
def test_rederive_second_order_theory():
    sp = pytest.importorskip("sympy")
    coef = __import__("ipmc.swimmer.theory", fromlist=["x"]).derive_second_order()
    L, l_, cn, ct = sp.symbols("L l c_n c_t", positive=True)
    expected = L * l_**3 * (2 * L + 3 * l_) * (cn - ct) / (ct * (L + 2 * l_) ** 4)
    assert sp.simplify(coef - expected) == 0


# --------------------------------------------------------------------------- drives, limits


# speed_m_per_s of simulate_swim(duration=6.0) (chapter robot, drive and Na+) on main at
# a90c182, before the drive vocabulary and the shared RK4 step (the old
# ipmc.swimmer.SquareWave and the kernel's 23-argument rhs): a regression reference.
MAIN_SPEED_6S = 0.009285933635298595


def test_deprecated_square_wave_same_speed_as_travelling_wave():
    import ipmc.swimmer as sw

    with pytest.warns(DeprecationWarning, match="TravellingWave"):
        old = sw.SquareWave(amplitude=2.5, period=2.0, phase_deg=90.0)
    v_old = simulate_swim(P, old, duration=6.0).summary()["speed_m_per_s"]
    v_new = simulate_swim(P, CHAPTER, duration=6.0).summary()["speed_m_per_s"]
    assert v_old == pytest.approx(v_new, rel=1e-12, abs=0)
    assert v_new == pytest.approx(MAIN_SPEED_6S, rel=1e-12, abs=0)


def test_deprecated_stroke_phase_deg():
    with pytest.warns(DeprecationWarning, match="lag"):
        old = simulate_stroke(amplitude=0.1, phase_deg=45.0, fluid=RFT, steps_per_cycle=100)
    new = simulate_stroke(amplitude=0.1, lag=0.125, fluid=RFT, steps_per_cycle=100)
    np.testing.assert_allclose(old.centroid, new.centroid, rtol=0, atol=1e-15)
    with pytest.raises(ParameterError, match="not both"):
        simulate_stroke(lag=0.1, phase_deg=36.0)


def test_chunked_integration_is_seamless(monkeypatch):
    # The drive is sampled and integrated in chunks (bounded memory); a chunk of a few
    # samples must reproduce the single-chunk run bit for bit (same steps, same arithmetic).
    import ipmc.swimmer.simulate as sim

    one = simulate_swim(P, CHAPTER, duration=3.0)
    monkeypatch.setattr(sim, "_CHUNK_STEPS", 7)
    many = simulate_swim(P, CHAPTER, duration=3.0)
    np.testing.assert_array_equal(one.time, many.time)
    np.testing.assert_array_equal(one.nodes, many.nodes)
    np.testing.assert_array_equal(one.electrical_energy, many.electrical_energy)
    np.testing.assert_array_equal(one.voltages, many.voltages)


def test_storage_and_step_limits_refused_up_front():
    # issue 14: `swim --period 1e-9` asked for 1.2e13 RK4 steps (and their voltages) at once
    fast = TravellingWave(base=SquareWave(amplitude=2.5, period=1e-9))
    with pytest.raises(ParameterError, match=r"1\.2e\+13 steps.*max_steps = 200000000"):
        simulate_swim(P, fast, duration=60.0)
    with pytest.raises(ParameterError, match=r"6e\+06 samples.*max_samples = 1000000"):
        simulate_swim(P, CHAPTER, duration=6e4, max_samples=1_000_000)
    with pytest.raises(ParameterError, match="max_samples"):
        simulate_swim(P, CHAPTER, duration=6.0, max_samples=0)


@needs_jit
def test_drive_faster_than_the_samples_keeps_whole_periods():
    # period 4 ms < output_dt 10 ms: one sample every 2 whole periods (8 ms), so the samples
    # all fall at the same phase of the drive (joint 1 just after its rising edge: +A).
    drive = TravellingWave(base=SquareWave(amplitude=1.0, period=4e-3))
    r = simulate_swim(P, drive, duration=0.2, output_dt=0.01)
    assert r.time[1] == pytest.approx(8e-3, rel=1e-12)
    assert np.all(r.voltages[:, 0] == 1.0)


def test_legacy_no_numba_variable_warns():
    import os
    import subprocess
    import sys

    env = dict(os.environ, IPMC_NO_NUMBA="1")
    out = subprocess.run(
        [sys.executable, "-W", "error::DeprecationWarning", "-c", "import ipmc.swimmer"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode != 0 and "NUMBA_DISABLE_JIT" in out.stderr


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs the numba JIT")
def test_kinematic_rhs_reuses_the_assembly_of_the_dynamic_model():
    """Issue 15, one specialisation per kernel: the kinematic right-hand side passes
    ``_assemble`` a non-literal flag, so it shares the specialisation the dynamic model's
    Python call compiles (a literal ``False`` typed as ``Literal[bool](False)`` compiled a
    second one); and both give the same resistance matrix."""
    import numba

    from ipmc.swimmer import dynamics as sd

    model = build_model(P, StokesRFT(), "Na")
    q = np.array([0.01, -0.02, 0.3, 0.1, -0.2])
    R = model.mass_matrix(q)
    before = set(sd._assemble.signatures)
    pk = model.pack
    fresh = numba.njit(cache=False)(sd._kin_rhs.py_func)  # typed in this process, uncached
    dy = np.empty(4)
    phi, phid = np.diff(q[2:]), np.array([0.7, -0.4])
    fresh(q[:3].copy(), phi, phid, dy, pk.L, pk.mu, pk.am, pk.cn, pk.ct, pk.xg, pk.wg)
    assert len(before) == 1 and set(sd._assemble.signatures) == before
    # Stokes flow: the free body's rates leave no net force or moment (R q̇ sums to zero over
    # x, y and the link headings), and the joints' power into the fluid is q̇ᵀ R q̇
    qd = np.concatenate([dy[:3], dy[2] + np.cumsum(phid)])
    f = R @ qd
    scale = np.abs(R).max() * np.abs(qd).max()
    assert abs(f[0]) < 1e-12 * scale and abs(f[1]) < 1e-12 * scale
    assert abs(f[2:].sum()) < 1e-12 * scale
    assert dy[3] == pytest.approx(qd @ R @ qd, rel=1e-12) and dy[3] > 0
