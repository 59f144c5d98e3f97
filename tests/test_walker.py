"""Tests of ipmc.walker (chapter §8.4; design.md §6).

References:
* Goswami, Thuilot & Espiau (1998), "A study of the passive gait of a compass-like biped
  robot: symmetry and chaos", IJRR 17(12): a = b = 0.5 m, m = 5 kg, m_h = 10 kg, slope 3° —
  the stable period-1 gait just after impact is (their signs flipped to ours)
  θ_st = −0.2187, θ_sw = 0.3234 rad, ω_st = 1.0918, ω_sw = 0.3772 rad/s; period doubling as
  the slope grows.
* Conservation laws (energy in the swing phase, angular momentum across the impact).
* Second method: the same equations written plainly and integrated by scipy's DOP853.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from ipmc.actuator import LinearActuator
from ipmc.errors import ConvergenceError, ParameterError
from ipmc.walker import (
    Passive,
    SquareWave,
    StanceAngleSwitch,
    StrideMap,
    WalkerParams,
    build_coupling,
    find_gait,
    simulate_walk,
)
from ipmc.walker import dynamics as dyn
from ipmc.walker._reference import simulate_reference
from ipmc.walker.simulate import build_model, run_kernel

GOSWAMI_3DEG = (0.3234 + 0.2187, 1.0918, 0.3772)  # hip angle, stance rate, swing rate


@pytest.fixture(scope="module")
def act():
    return LinearActuator(ion="Na", n_parallel=4, n_series=3)


@pytest.fixture(scope="module")
def chapter_gait(act):
    return find_gait(WalkerParams.chapter(), act, SquareWave(period=0.44, amplitude=2.5))


# -- parameters and drives ------------------------------------------------------------------
def test_presets():
    # chapter §8.4 / §8.4.3 (5 g legs, 10 g hip, a = b = 50 mm, r_h = 4 mm), the experimental
    # walker of §8.4.2.1 (l = 99.8 mm, r_h = 11.3 mm, 32.1 g hip), Goswami et al. (1998)
    p = WalkerParams.chapter()
    assert (p.m_leg, p.m_hip, p.a, p.b, p.l, p.r_hip, p.r_foot, p.g) == (
        0.005,
        0.01,
        0.05,
        0.05,
        0.1,
        0.004,
        0.0,
        9.81,
    )
    e = WalkerParams.chapter_experimental()
    assert e.l == pytest.approx(0.0998) and e.r_hip == 0.0113 and e.m_hip == 0.0321
    g = WalkerParams.goswami()
    assert (g.m_leg, g.m_hip, g.l, g.r_hip) == (5.0, 10.0, 1.0, 0.0)
    import json

    assert WalkerParams.from_dict(json.loads(json.dumps(e.to_dict()))) == e
    with pytest.raises(ParameterError, match="unknown walker parameter"):
        WalkerParams.from_dict({"mass": 1.0})


@pytest.mark.parametrize(
    "kw, word",
    [
        (dict(m_leg=-1.0), "m_leg"),
        (dict(a=0.0), "a"),
        (dict(l=0.2), r"a \+ b"),
        (dict(slope=math.pi / 2), "slope"),
        (dict(slope=-0.1), "slope"),
        (dict(r_foot=0.1), "r_foot"),
        (dict(r_hip=-1e-3), "r_hip"),
    ],
)
def test_bad_params(kw, word):
    with pytest.raises(ParameterError, match=word):
        WalkerParams.chapter(**kw)


@pytest.mark.parametrize(
    "make, word",
    [
        (lambda: SquareWave(period=0.0, amplitude=2.5), "period"),
        (lambda: SquareWave(period=0.4, amplitude=3.5), "electrolysis"),
        (lambda: SquareWave(period=0.4, amplitude=2.5, bias=1.0), "electrolysis"),
        (lambda: SquareWave(period=0.4, amplitude=2.5, duty=1.0), "duty"),
        (lambda: StanceAngleSwitch(angle=2.0, amplitude=2.5), "angle"),
        (lambda: StanceAngleSwitch(angle=0.0, amplitude=-4.0), "electrolysis"),
    ],
)
def test_bad_drives(make, word):
    with pytest.raises(ParameterError, match=word):
        make()


def test_bad_calls(act):
    p = WalkerParams.chapter()
    with pytest.raises(ParameterError, match="drive"):
        simulate_walk(p, act, "square")
    with pytest.raises(ParameterError, match="coupling"):
        simulate_walk(p, act, Passive(), coupling="rigid")
    with pytest.raises(ParameterError, match="x0"):
        simulate_walk(p, act, Passive(), x0=[0.1, 0.2])
    with pytest.raises(ParameterError, match="actuator"):
        simulate_walk(WalkerParams.goswami(), None, SquareWave(period=1.0, amplitude=2.0))
    with pytest.raises(ParameterError, match="n_steps"):
        simulate_walk(p, act, Passive(), n_steps=0)


def test_square_wave_levels():
    w = SquareWave(period=0.4, amplitude=2.0, duty=0.25, bias=0.5, phase=0.5)
    assert w.voltage(0.0) == pytest.approx(-1.5)  # cycle fraction 0.5 ≥ duty
    assert w.voltage(0.25) == pytest.approx(2.5)  # fraction 0.125 < duty
    assert not w.symmetric and SquareWave(period=0.4, amplitude=2.0).symmetric


# -- coupling -------------------------------------------------------------------------------
def test_coupling_inverse_compliance(act):
    """Full coupling: α s² + β s + γ + R/N equals 1/G(s) at several frequencies."""
    c = build_coupling(act, "full")
    G = act.compliance_tf
    n1, n2 = c.n_p1, c.n_force
    A2 = c.A[n1:n2, n1:n2]
    B2 = c.By[n1:n2]
    C2 = -c.Cf[n1:n2]
    for w in (0.0, 1.0, 10.0, 300.0):
        s = 1j * w
        inv = (
            c.alpha * s**2
            + c.beta * s
            + c.gamma
            + C2 @ np.linalg.solve(s * np.eye(n2 - n1) - A2, B2)
        )
        assert inv == pytest.approx(1.0 / complex(G(s)), rel=1e-8)
    # effective mass: (n_p/n_s)/3.49e3 kg (the s² coefficient of P2's numerator)
    assert c.alpha == pytest.approx((4 / 3) / 3.49e3, rel=1e-9)
    assert build_coupling(act, "impedance").gamma == pytest.approx(act.stiffness, rel=1e-12)


# -- conservation laws ----------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_swing_equations_match_goswami(seed):
    """Point feet, no actuator: our accelerations equal Goswami et al.'s (1998) swing equations
    M q̈ + N q̇ + g = 0 with q = [θ_ns, θ_s] (their signs are ours flipped; the equations are
    odd in the angles, so they hold in our convention as written)."""
    p = WalkerParams.goswami(slope=0.05)
    mech = build_model(p, None, Passive()).mech
    rng = np.random.default_rng(seed)
    th_s, th_ns = rng.uniform(-0.5, 0.5, 2)
    w_s, w_ns = rng.uniform(-2.0, 2.0, 2)
    m, mh, a, b, l, g = p.m_leg, p.m_hip, p.a, p.b, p.l, p.g
    c, sn = math.cos(th_s - th_ns), math.sin(th_s - th_ns)
    M = np.array([[m * b**2, -m * l * b * c], [-m * l * b * c, (mh + m) * l**2 + m * a**2]])
    N = np.array([[0.0, m * l * b * sn * w_s], [-m * l * b * sn * w_ns, 0.0]])
    G = np.array([m * b * math.sin(th_ns), -(mh * l + m * a + m * l) * math.sin(th_s)]) * g
    qdd = np.linalg.solve(M, -N @ np.array([w_ns, w_s]) - G)
    a1, a2 = dyn.accelerations(th_s, th_ns, w_s, w_ns, 0.0, mech)
    assert (a2, a1) == pytest.approx(tuple(qdd), rel=1e-12)


def _swing_energy_drift(params, actuator, coupling="full", dt_factor=0.002):
    model = build_model(
        params, actuator, Passive(), coupling=coupling, dt=dt_factor * params.time_scale
    )
    s0 = np.zeros(4 + model.coupling.n + 3)
    s0[:4] = [params.slope - 0.2, params.slope + 0.2, 1.2 / params.time_scale, 0.0]
    from ipmc.walker.simulate import _rest_filter

    _rest_filter(model, s0)
    out = run_kernel(model, s0, 0.0, 1, 0.5 * params.time_scale, record=True)
    rec = out[6][: out[7]]
    s_end = out[2]
    mech = model.mech
    n = model.coupling.n

    def energy(th1, th2, w1, w2):
        return dyn.kinetic_energy(th1, th2, w1, w2, mech) + dyn.potential_energy(th1, th2, mech)

    e0 = energy(*rec[0, 1:5])
    e1 = energy(*s_end[:4])
    work = s_end[5 + n] - s0[5 + n]
    scale = params.total_mass * params.g * float(params.l)
    return abs(e1 - e0 - work) / scale


@pytest.mark.parametrize("r_foot", [0.0, 0.3])
def test_energy_conserved_passive_swing(r_foot):
    p = WalkerParams.goswami(slope=math.radians(3.0), r_foot=r_foot)
    assert _swing_energy_drift(p, None) < 1e-9


@pytest.mark.parametrize("coupling", ["full", "impedance"])
def test_energy_balance_with_actuator(act, coupling):
    """dE/dt = τ φ̇: E − W_actuator is conserved (the spring and filter forces are in τ)."""
    assert _swing_energy_drift(WalkerParams.chapter(), act, coupling, 0.001) < 1e-9


def _momenta(params, th1, th2, w1, w2, fixed: int):
    """Angular momentum of the whole robot about foot 2, and of leg 1 about the hip.

    Point feet; ``fixed`` = 1 (before impact: foot 1 on the ground) or 2 (after impact).
    Angles and rates are absolute, so the two kinematics differ only by which foot is still.
    """
    m, mh, b, l = params.m_leg, params.m_hip, params.b, params.l
    e1 = np.array([math.sin(th1), math.cos(th1)])  # foot → hip direction of each leg
    e2 = np.array([math.sin(th2), math.cos(th2)])
    d1 = np.array([math.cos(th1), -math.sin(th1)])  # d(e)/dθ
    d2 = np.array([math.cos(th2), -math.sin(th2)])
    foot2 = np.zeros(2)
    hip = foot2 + l * e2
    vh = l * w1 * d1 if fixed == 1 else l * w2 * d2
    pm1, vm1 = hip - b * e1, vh - b * w1 * d1
    pm2, vm2 = hip - b * e2, vh - b * w2 * d2

    def cross(r, v):
        return r[0] * v[1] - r[1] * v[0]

    L_contact = (
        mh * cross(hip - foot2, vh) + m * cross(pm1 - foot2, vm1) + m * cross(pm2 - foot2, vm2)
    )
    L_leg_hip = m * cross(pm1 - hip, vm1)  # about the hip point, absolute velocity
    return L_contact, L_leg_hip


def test_impact_conserves_angular_momentum():
    """Goswami et al.'s impact law: whole robot about the new contact, old stance leg about the
    hip (point masses, no actuator inertia)."""
    p = WalkerParams.goswami(slope=math.radians(3.0))
    model = build_model(p, None, Passive())
    th1, th2, w1, w2 = p.slope + 0.27, p.slope - 0.27, 1.49, 1.81
    w1p, w2p, lam = dyn.impact(th1, th2, w1, w2, model.mech)
    L0 = _momenta(p, th1, th2, w1, w2, fixed=1)
    L1 = _momenta(p, th1, th2, w1p, w2p, fixed=2)
    assert L1[0] == pytest.approx(L0[0], rel=1e-12)
    assert L1[1] == pytest.approx(L0[1], rel=1e-12)
    assert lam > 0  # the ground pushes
    # the trailing foot lifts off: its velocity after impact has a positive normal component
    vfoot1 = p.l * w2p * np.array([math.cos(th2), -math.sin(th2)]) - p.l * w1p * np.array(
        [math.cos(th1), -math.sin(th1)]
    )
    assert vfoot1 @ np.array([math.sin(p.slope), math.cos(p.slope)]) > 0


# -- passive gaits (Goswami et al. 1998) ----------------------------------------------------
def test_goswami_period_one_gait():
    g = find_gait(WalkerParams.goswami(slope=math.radians(3.0)), None, Passive())
    assert g.state == pytest.approx(GOSWAMI_3DEG, abs=1.5e-3)
    assert g.stable and g.spectral_radius < 0.7
    # second method for the period: scipy's DOP853 from the fixed point to the next heel strike
    smap = g.stride_map
    s0, t0 = smap.kernel_state(g.state)
    out = simulate_reference(
        smap.model, smap.drive, np.r_[s0], t0, 1, t0 + 5.0, record=False, return_raw=True
    )
    assert out[4] == 1 and out[1] - t0 == pytest.approx(g.step_period, abs=1e-6)
    # 0.734 s is our own value (docs/walker.md §7), a regression guard, not a published number
    assert g.step_period == pytest.approx(0.734, abs=2e-3)
    # passive: impact loss = potential energy released = M g (step length) sin γ
    p = WalkerParams.goswami(slope=math.radians(3.0))
    assert g.impact_loss == pytest.approx(
        p.total_mass * p.g * g.step_length * math.sin(p.slope), rel=1e-6
    )


def test_goswami_period_doubling():
    """Period-1 at 4.0°, period-2 at 4.6° (Goswami et al.: period doubling as the slope grows)."""
    x0 = None
    distinct = {}
    for sd in (3.0, 3.5, 4.0, 4.3, 4.6):
        r = simulate_walk(
            WalkerParams.goswami(slope=math.radians(sd)), None, Passive(), x0=x0, n_steps=300
        )
        assert not r.fell
        distinct[sd] = len(np.unique(np.round(r.steps["hip_angle_rad"].to_numpy()[-16:], 4)))
        x0 = r.final_state[:4]
    assert distinct[4.0] == 1 and distinct[4.6] == 2


def test_dynamic_similarity():
    """The chapter's walker is Goswami's × 0.1 (length) × 1e-3 (mass): same angles, t × √0.1."""
    gg = find_gait(WalkerParams.goswami(slope=math.radians(3.0)), None, Passive())
    gc = find_gait(WalkerParams.chapter(slope=math.radians(3.0)), None, Passive())
    k = math.sqrt(0.1)
    assert gc.state[0] == pytest.approx(gg.state[0], abs=1e-8)
    assert gc.state[1] * k == pytest.approx(gg.state[1], rel=1e-7)
    assert gc.step_period / gg.step_period == pytest.approx(k, rel=1e-7)


# -- second method (scipy) ------------------------------------------------------------------
def test_fixed_point_matches_scipy(act, chapter_gait):
    g = chapter_gait
    smap = g.stride_map
    s0, t0 = smap.kernel_state(g.state)
    out = simulate_reference(
        smap.model, smap.drive, np.r_[s0], t0, 1, t0 + 5.0, record=False, return_raw=True
    )
    q = smap.section_state(out[2], out[1], out[3])
    assert np.abs(smap.residual(g.state, q)[:4]).max() < 1e-6


def test_round_feet_gait_matches_scipy_and_energy():
    """Round feet (r_f = 0.1 l): the passive gait's impact loss equals the potential energy
    released per step, and scipy's plain integration returns to our fixed point."""
    p = WalkerParams.goswami(slope=math.radians(3.0), r_foot=0.1)
    g = find_gait(p, None, Passive())
    assert g.stable
    assert g.impact_loss == pytest.approx(
        p.total_mass * p.g * g.step_length * math.sin(p.slope), rel=1e-6
    )
    smap = g.stride_map
    s0, t0 = smap.kernel_state(g.state)
    out = simulate_reference(
        smap.model, smap.drive, np.r_[s0], t0, 1, t0 + 5.0, record=False, return_raw=True
    )
    q = smap.section_state(out[2], out[1], out[3])
    assert np.abs(smap.residual(g.state, q)).max() < 1e-6


def test_callable_drive_equals_square_wave(act):
    p = WalkerParams.chapter()
    w = SquareWave(period=0.44, amplitude=2.5)
    r1 = simulate_walk(p, act, w, n_steps=6)
    r2 = simulate_walk(p, act, lambda t, state: w.voltage(t), n_steps=6)
    assert r2.steps["t_impact_s"].to_numpy() == pytest.approx(
        r1.steps["t_impact_s"].to_numpy(), abs=1e-6
    )


# -- actuated gaits -------------------------------------------------------------------------
def test_chapter_clock_gait_stable(chapter_gait):
    g = chapter_gait
    assert g.stable and np.all(np.abs(g.eigenvalues) < 1.0)
    assert g.step_period == pytest.approx(0.22, abs=1e-9)  # entrained: half the stride
    assert 5e-3 < g.step_length < 12e-3  # design.md: 8–10 mm steps at ≈ 0.45 s
    # on a periodic level gait the actuator's work per step equals the impact loss
    assert g.actuator_work == pytest.approx(g.impact_loss, rel=1e-6)


def test_gait_electrical_power_is_the_circuit_steady_state(act, chapter_gait):
    # Independent reference: the circuit does not see the mechanics, so on the entrained
    # gait it is driven by the ±2.5 V, 0.44 s square wave alone; its steady-state mean power
    # is the Fourier series Σ_k odd ½ b_k² Re Y(jkω), b_k = 4A/(πk) (Y the array's
    # admittance; the direct term De·A² summed exactly since mean v² = A²).
    g = chapter_gait
    Y = act.admittance_tf
    num, den = np.asarray(Y.num[0][0], float), np.asarray(Y.den[0][0], float)
    amp, period = 2.5, 0.44
    k = np.arange(1, 200_001, 2)
    jw = 2j * np.pi * k / period
    de = num[0] / den[0] if num.size == den.size else 0.0
    yk = np.polyval(num, jw) / np.polyval(den, jw)
    p_ref = amp**2 * de + float(np.sum(0.5 * (4 * amp / (np.pi * k)) ** 2 * (yk.real - de)))
    assert g.step_period * 2 == pytest.approx(period, rel=1e-9)  # entrained: stride = drive
    assert g.electrical_energy / g.step_period == pytest.approx(p_ref, rel=1e-6)
    # Second method: a walk on the gait whose circuit starts at rest settles on the same
    # energy per step (the slow circuit pole −2.9/s decays × 0.53 per 0.22 s step).
    import dataclasses

    cold = dataclasses.replace(g, circuit=None)
    e = simulate_walk(WalkerParams.chapter(), act, g.stride_map.drive, x0=cold, n_steps=60)
    e = e.steps["electrical_energy_j"].to_numpy()
    assert e[0] > 1.1 * g.electrical_energy  # the charging transient of a cold start
    assert e[-1] == pytest.approx(g.electrical_energy, rel=1e-9)
    # and a walk started on the gait is periodic from its first step
    hot = simulate_walk(WalkerParams.chapter(), act, g.stride_map.drive, x0=g, n_steps=4)
    np.testing.assert_allclose(hot.steps["electrical_energy_j"], g.electrical_energy, rtol=1e-9)


def test_experimental_switched_gait_stable(act):
    g = find_gait(
        WalkerParams.chapter_experimental(), act, StanceAngleSwitch(angle=0.0, amplitude=-2.5)
    )
    assert g.stable and np.all(np.abs(g.eigenvalues) < 1.0)
    assert g.actuator_work == pytest.approx(g.impact_loss, rel=1e-6)
    assert 0.4 < 2 * g.step_period < 0.6
    # the gait's electrical energy per step is the settled one (second method: a walk on
    # the gait whose circuit starts at rest, after its transient has decayed)
    import dataclasses

    cold = dataclasses.replace(g, circuit=None)
    r = simulate_walk(g.stride_map.params, act, g.stride_map.drive, x0=cold, n_steps=60)
    assert r.steps["electrical_energy_j"].iloc[-1] == pytest.approx(g.electrical_energy, rel=1e-8)


def test_full_and_impedance_agree(act):
    w = SquareWave(period=0.44, amplitude=2.5)
    gf = find_gait(WalkerParams.chapter(), act, w, coupling="full")
    gi = find_gait(WalkerParams.chapter(), act, w, coupling="impedance")
    assert abs(gf.step_length - gi.step_length) / gi.step_length < 0.10


def test_guess_from_other_coupling(act):
    """Continuation across couplings: the impedance gait at 0.445 s seeds the full model's."""
    w = SquareWave(period=0.445, amplitude=2.5)
    gi = find_gait(WalkerParams.chapter(), act, w, coupling="impedance")
    gf = find_gait(WalkerParams.chapter(), act, w, guess=gi, coupling="full")
    assert gf.stable and gf.step_period == pytest.approx(0.2225, abs=1e-9)
    assert abs(gf.step_length - gi.step_length) / gi.step_length < 0.10


@pytest.mark.parametrize("ion", ["Cs", "TEA", {"Na": 0.3, "TEA": 0.7}])
def test_every_ion_drives_the_walker(ion):
    """Any ion or mixture: the run completes or falls as a result, with a positive current."""
    a = LinearActuator(ion=ion, n_parallel=4, n_series=3)
    r = simulate_walk(WalkerParams.chapter(), a, SquareWave(period=0.44, amplitude=2.5), n_steps=6)
    assert r.n_steps >= 1 and r.summary()["mean_power_w"] > 0


def test_no_gait_at_chapter_point(act):
    """design.md §6: at 0.48 s / 2.5 V the clock drive sustains no stable gait."""
    r = simulate_walk(
        WalkerParams.chapter(), act, SquareWave(period=0.48, amplitude=2.5), n_steps=80
    )
    assert r.fell


# -- falls ----------------------------------------------------------------------------------
def test_falls_are_results(act):
    p = WalkerParams.chapter()
    r = simulate_walk(p, act, Passive(), x0=[-0.05, 0.05, 15.0, 0.0], n_steps=5)
    assert r.fell and r.fall_reason == "negative normal force (flight)" and r.fall_time < 0.01
    r = simulate_walk(p, None, Passive(), x0=[0.0, 0.0, 0.0, 0.0], n_steps=5)
    assert r.fell and r.fall_reason == "no heel strike within the time bound"
    # no strike: the run ends at the default per-step bound max_step_time = 20·√(l/g)
    # (ipmc.walker.simulate.build_model)
    assert r.fall_time == pytest.approx(20 * p.time_scale, abs=5e-3)
    r = simulate_walk(p, None, Passive(), x0=[-0.05, 0.05, 0.05, 0.0], n_steps=5)
    assert r.fell and r.summary()["fell"] is True


# -- return map ------------------------------------------------------------------------------
def test_stride_map_is_pure_and_controllable(act, chapter_gait):
    smap = chapter_gait.stride_map
    q = chapter_gait.state
    a = smap.step(q)
    b = smap.step(q.copy())
    assert np.array_equal(a, b)
    assert smap.residual(q, a) == pytest.approx(np.zeros(q.size), abs=1e-8)
    up = smap.step(q, u=2.6)
    assert not np.allclose(up[:3], a[:3], atol=1e-6)  # u acts
    assert smap.state_names[:4] == ("hip_angle", "stance_rate", "swing_rate", "drive_phase")
    assert smap.nominal_u == 2.5
    assert smap.step(np.r_[0.5, 100.0, 0.0, q[3:]]) is None  # flight: a fall is None
    clone = pickle.loads(pickle.dumps(smap))
    assert np.array_equal(clone.step(q), a)
    with pytest.raises(ParameterError):
        smap.step(q, u=4.0)


def test_find_gait_failure_has_residual(act):
    with pytest.raises(ConvergenceError, match="residual|fell"):
        find_gait(WalkerParams.chapter(), act, SquareWave(period=0.48, amplitude=2.5), max_iter=3)


def test_summary_and_tables(act):
    r = simulate_walk(
        WalkerParams.chapter(), act, SquareWave(period=0.44, amplitude=2.5), n_steps=12
    )
    s = r.summary()
    for key in (
        "speed_m_per_s",
        "mean_power_w",
        "fell",
        "mechanical_power_w",
        "cost_of_transport",
        "step_length_m",
    ):
        assert key in s
    assert s["speed_m_per_s"] == pytest.approx(s["step_length_m"] / s["step_period_s"], rel=1e-9)
    assert s["mean_power_w"] > 0 and not s["fell"]
    df = r.to_pandas()
    assert {"time_s", "voltage_v", "current_a", "hip_torque_n_m"} <= set(df.columns)
    assert len(r.steps) == 12
    pickle.loads(pickle.dumps(SquareWave(period=0.44, amplitude=2.5)))
    pickle.loads(pickle.dumps(WalkerParams.chapter()))


# -- properties -----------------------------------------------------------------------------
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=8, deadline=None)
@given(
    half=st.floats(0.05, 0.35),
    w1=st.floats(0.5, 1.5),
    w2=st.floats(-1.0, 1.0),
    rf=st.floats(0.0, 0.5),
)
def test_energy_conserved_property(half, w1, w2, rf):
    """Passive swing from any (reasonable) start conserves energy, point or round feet."""
    p = WalkerParams.goswami(slope=math.radians(2.0), r_foot=rf)
    model = build_model(p, None, Passive(), dt=0.002 * p.time_scale)
    s0 = np.zeros(7)
    s0[:4] = [p.slope - half, p.slope + half, w1, w2]
    out = run_kernel(model, s0, 0.0, 1, 0.3 * p.time_scale, record=False)
    s1 = out[2]
    mech = model.mech

    def energy(s):
        return dyn.kinetic_energy(s[0], s[1], s[2], s[3], mech) + dyn.potential_energy(
            s[0], s[1], mech
        )

    # the check must run: in this range the swing reaches the horizon with no strike or fall
    # (an `if` here would let a wrongly reported fall pass silently)
    assert out[0] == dyn.MAX_TIME and out[4] == 0, (out[0], out[4])
    assert abs(energy(s1) - energy(s0)) < 1e-9 * p.total_mass * p.g * p.l


def test_stride_map_is_step_map_squared(act, chapter_gait):
    """For a half-wave symmetric drive the two-step (stride) map's multipliers are the squares
    of the one-step map's (the stride map is the step map composed with itself)."""
    g2 = find_gait(WalkerParams.chapter(), act, SquareWave(period=0.44, amplitude=2.5), steps=2)
    assert g2.spectral_radius == pytest.approx(chapter_gait.spectral_radius**2, rel=1e-5)
    assert g2.step_length == pytest.approx(chapter_gait.step_length, rel=1e-7)
    # the settled circuit does not depend on how the orbit is cut: same energy per step
    assert g2.electrical_energy == pytest.approx(chapter_gait.electrical_energy, rel=1e-7)
    # asymmetric drives need the stride map
    with pytest.raises(ParameterError, match="steps=2"):
        StrideMap(
            WalkerParams.chapter(), act, SquareWave(period=0.44, amplitude=2.4, bias=0.1), steps=1
        )
