"""The walker's compiled kernels against independent references (issue 20's survivors).

References:
* ``ipmc.walker._reference`` — the contact force from Newton's second law on the masses'
  *positions* (second differences), the impact from the conservation of angular momentum
  about the new contact point and of the old stance leg's momentum about the hip
  (Goswami, Thuilot & Espiau 1998, §3, generalised to round feet); none of it calls the
  kernels.
* Statics: at rest the ground carries the whole weight, N = (m_h + 2m)·g·cos γ.
* Bookkeeping identities: the per-step work/energy columns add up to the kernel's running
  integrals and to the trapezoidal integral of the recorded power.

Everything here also runs with ``NUMBA_DISABLE_JIT=1`` (the kernels as plain Python).
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from ipmc.actuator import LinearActuator
from ipmc.errors import ParameterError
from ipmc.walker import (
    Passive,
    SquareWave,
    StanceAngleSwitch,
    WalkerParams,
    find_gait,
    simulate_walk,
)
from ipmc.walker import _reference as ref
from ipmc.walker import dynamics as dyn
from ipmc.walker._model import _kernel_buffers, build_model, default_x0, run_batch, run_kernel


def _py(f):
    """The plain-Python function behind a numba dispatcher (itself under NUMBA_DISABLE_JIT)."""
    return getattr(f, "py_func", f)


@pytest.fixture(scope="module")
def act():
    return LinearActuator(ion="Na", n_parallel=4, n_series=3)


def _models(act):
    """Point feet and round feet, with and without the actuator's effective mass."""
    return [
        build_model(WalkerParams.goswami(slope=math.radians(3.0)), None, Passive()),
        build_model(WalkerParams.goswami(slope=0.05, r_foot=0.3), None, Passive()),
        build_model(
            WalkerParams.chapter(r_foot=0.02, slope=0.03),
            act,
            SquareWave(period=0.44, amplitude=2.5),
        ),
    ]


def _random_states(rng, p, n=5):
    ts = p.time_scale
    for _ in range(n):
        th1, th2 = rng.uniform(-0.4, 0.4, 2)
        w1, w2 = rng.uniform(-3.0, 3.0, 2) / ts
        a1, a2 = rng.uniform(-20.0, 20.0, 2) / ts**2
        yield th1, th2, w1, w2, a1, a2


# -- contact force ---------------------------------------------------------------------------
@pytest.mark.parametrize("slope", [0.0, 0.05, 0.3])
def test_normal_force_at_rest_is_the_weight(slope):
    # statics: no velocity, no acceleration -> N = (m_h + 2 m) g cos γ, whatever the angles
    p = WalkerParams.goswami(slope=slope, r_foot=0.2)
    m = build_model(p, None, Passive())
    for th1, th2 in [(0.0, 0.0), (0.2, -0.3), (-0.1, 0.25)]:
        nf = dyn.normal_force(np.array([th1, th2, 0.0, 0.0]), 0.0, 0.0, m.mech)
        assert nf == pytest.approx(p.total_mass * p.g * math.cos(slope), rel=1e-12)


def test_upright_walker_on_level_ground_is_in_equilibrium():
    # θ1 = θ2 = 0 on level ground is an equilibrium: the kernel's own accelerations vanish
    # and its contact force is the weight (m_h + 2 m) g
    p = WalkerParams.goswami(slope=0.0)
    m = build_model(p, None, Passive())
    a1, a2 = dyn.accelerations(0.0, 0.0, 0.0, 0.0, 0.0, m.mech)
    assert (a1, a2) == (0.0, 0.0)
    nf = dyn.normal_force(np.zeros(4), a1, a2, m.mech)
    assert nf == pytest.approx(p.total_mass * p.g, rel=1e-14)


def test_normal_force_matches_newtons_law_on_positions(act):
    rng = np.random.default_rng(20)
    for m in _models(act):
        for th1, th2, w1, w2, a1, a2 in _random_states(rng, m.params):
            s = np.array([th1, th2, w1, w2])
            nk = dyn.normal_force(s, a1, a2, m.mech)
            nr = ref.plain_normal_force(s, a1, a2, m.mech)
            assert nk == pytest.approx(nr, rel=1e-8)


# -- energies and geometry -------------------------------------------------------------------
def test_energies_and_hip_height_match_the_mass_positions(act):
    """Kinetic energy ½ Σ m v² + ½ α r_h² φ̇² from the masses' velocities, potential energy
    differences g Σ m Δy from their positions, the hip's height from the contact point."""
    rng = np.random.default_rng(25)
    for m in _models(act):
        p = m.params
        en = np.array([math.sin(p.slope), math.cos(p.slope)])
        prev = None
        for th1, th2, w1, w2, _a1, _a2 in _random_states(rng, p):
            ke = dyn.kinetic_energy(th1, th2, w1, w2, m.mech)
            assert ke == pytest.approx(
                ref.plain_kinetic_energy(th1, th2, w1, w2, m.mech), rel=1e-12
            )
            pos = ref.mass_positions(th1, th2, m.mech)
            c1 = pos["hip"] - (p.l - p.r_foot) * np.array([math.sin(th1), math.cos(th1)])
            height = (pos["hip"] - c1) @ en + p.r_foot
            assert dyn.hip_height(th1, m.mech) == pytest.approx(height, rel=1e-12)
            v = dyn.potential_energy(th1, th2, m.mech)
            y = p.g * (p.m_hip * pos["hip"][1] + p.m_leg * (pos["stance"][1] + pos["swing"][1]))
            if prev is not None:
                scale = p.total_mass * p.g * p.l
                assert v - prev[0] == pytest.approx(y - prev[1], abs=1e-12 * scale)
            prev = (v, y)


# -- impact ------------------------------------------------------------------------------------
def test_impact_matches_momentum_balance(act):
    rng = np.random.default_rng(21)
    for m in _models(act):
        for th1, th2, w1, w2, _a1, _a2 in _random_states(rng, m.params):
            k = dyn.impact(th1, th2, w1, w2, m.mech)
            r = ref.plain_impact(th1, th2, w1, w2, m.mech)
            scale = abs(w1) + abs(w2)
            assert k[0] == pytest.approx(r[0], abs=1e-12 * scale)
            assert k[1] == pytest.approx(r[1], abs=1e-12 * scale)
            assert k[2] == pytest.approx(r[2], rel=1e-9, abs=1e-12)


def test_point_foot_impact_is_goswamis_closed_form():
    # Goswami, Thuilot & Espiau (1998), eq. (5)-(6): Q⁺ q̇⁺ = Q⁻ q̇⁻ with (new stance θ_s,
    # new swing θ_ns), half inter-leg angle α = (θ_ns − θ_s)/2 in their frame
    p = WalkerParams.goswami(slope=math.radians(3.0))
    m = build_model(p, None, Passive())
    a, b, l, mm, mh = p.a, p.b, p.l, p.m_leg, p.m_hip
    th1, th2, w1, w2 = -0.2187 + 0.02, 0.3234 - 0.01, 1.2, 0.4  # old stance/swing at impact
    two_alpha = th2 - th1  # their 2α: the inter-leg angle, (old swing) − (old stance)
    c = math.cos(two_alpha)
    q_minus = np.array(
        [[-mm * a * b, -mm * a * b + (mh * l**2 + 2 * mm * a * l) * c], [0, -mm * a * b]]
    )
    q_plus = np.array(
        [
            [mm * b * (b - l * c), mm * l * (l - b * c) + mm * a**2 + mh * l**2],
            [mm * b**2, -mm * b * l * c],
        ]
    )
    # their coordinates are angles from the vertical measured the other way: (θ_ns, θ_s)
    # before the impact = (−θ2, −θ1) of ours; after, the legs swap: (θ_ns⁺, θ_s⁺) = (−θ1, −θ2)
    pre = np.array([-w2, -w1])
    post = np.linalg.solve(q_plus, q_minus @ pre)
    w1p_goswami, w2p_goswami = -post[0], -post[1]
    w1p, w2p, _ = dyn.impact(th1, th2, w1, w2, m.mech)
    assert w1p == pytest.approx(w1p_goswami, rel=1e-12)
    assert w2p == pytest.approx(w2p_goswami, rel=1e-12)


def _mutant(func, old: str, new: str):
    """The plain-Python kernel function with one source edit (a deliberately wrong kernel)."""
    src = inspect.getsource(_py(func))
    assert old in src
    src = "\n".join(ln for ln in src.replace(old, new).splitlines() if not ln.startswith("@"))
    ns = dict(vars(dyn))
    exec(compile(src, f"<mutant of {func.__name__}>", "exec"), ns)
    return ns[func.__name__]


def _walk_steps(model, s0, n_steps):
    """Per-step table of the kernel's plain-Python walk (calls dyn's globals at run time)."""
    out = _py(dyn.walk_kernel)(
        s0.copy(),
        0.0,
        1.0,
        n_steps,
        60.0,
        model.h,
        model.mech,
        model.coupling.A,
        model.coupling.Bv,
        model.coupling.By,
        model.coupling.Cf,
        model.coupling.Ce,
        model.kind,
        model.dp,
        np.zeros(0),
        False,
        1,
        *_kernel_buffers(n_steps, 1),
    )
    assert out[0] == dyn.OK
    return out[5][: out[4]]


def test_a_wrong_kernel_impact_is_caught_by_the_reference(monkeypatch):
    """Round feet: the kernel's walk agrees with scipy + the independent impact; the same walk
    with the round-foot term mutated (rf·ω1 -> rf/ω1) does not."""
    p = WalkerParams.goswami(slope=math.radians(3.0), r_foot=0.1)
    g = find_gait(p, None, Passive())
    model = g.stride_map.model
    s0, _t0 = g.stride_map.kernel_state(g.state)
    ref_out = ref.simulate_reference(
        model, Passive(), s0.copy(), 0.0, 2, 60.0, record=False, return_raw=True
    )
    ref_table = ref_out[5][:2]
    cols = [1, 7, 8]  # impact time, post-impact rates

    good = _walk_steps(model, s0, 2)
    assert np.abs(good[:, cols] - ref_table[:, cols]).max() < 1e-6

    monkeypatch.setattr(dyn, "impact", _mutant(dyn.impact, "rf * w1 * et_x", "rf / w1 * et_x"))
    bad = _walk_steps(model, s0, 2)
    assert np.abs(bad[:, cols] - ref_table[:, cols]).max() > 1e-3


def test_a_wrong_kernel_contact_force_is_caught_by_the_reference(act, monkeypatch):
    m = _models(act)[2]
    wrong = _mutant(dyn.normal_force, "fx * sg + fy", "-fx * sg + fy")
    rng = np.random.default_rng(22)
    worst = 0.0
    for th1, th2, w1, w2, a1, a2 in _random_states(rng, m.params):
        s = np.array([th1, th2, w1, w2])
        nr = ref.plain_normal_force(s, a1, a2, m.mech)
        worst = max(worst, abs(wrong(s, a1, a2, m.mech) - nr) / abs(nr))
    assert worst > 1e-3


# -- the state-switched drive re-arms every step -----------------------------------------------
@pytest.mark.parametrize("angle", [0.0, 0.01])
def test_stance_angle_switch_fires_on_every_step(act, angle):
    """Chapter §8.4.2.1: in every step the voltage (stance/swing frame) starts at −u and flips
    to +u when θ_st crosses the switching angle — on every step of a multi-step walk (a
    non-zero angle checks the crossing is measured from that angle, not from 0)."""
    drive = StanceAngleSwitch(angle=angle, amplitude=-2.5)
    p = WalkerParams.chapter_experimental()
    g = find_gait(p, act, drive)
    r = simulate_walk(p, act, drive, x0=g, n_steps=8)
    assert not r.fell and r.n_steps == 8
    assert r.steps["switched"].all()
    v_rel = r.voltage * r.stance_leg  # voltage in the stance/swing frame
    for _, row in r.steps.iterrows():
        inside = (r.time >= row["t_start_s"]) & (r.time < row["t_impact_s"])
        v = v_rel[inside]
        th = r.stance_angle[inside]
        flips = np.flatnonzero(np.diff(np.sign(v)) != 0)
        assert v[0] == pytest.approx(-drive.amplitude) and v[-1] == pytest.approx(drive.amplitude)
        assert flips.size == 1  # exactly one switch per step
        i = flips[0] + 1
        assert th[i - 1] <= angle + 1e-9 and th[i] >= angle - 1e-9  # where θ_st crosses it


# -- per-step bookkeeping ------------------------------------------------------------------------
def test_per_step_energy_columns_sum_to_the_time_series(act):
    """Σ per-step actuator work and electrical energy = the kernel's running integrals and the
    trapezoidal integral of the recorded power (impedance coupling: 5 actuator states)."""
    p = WalkerParams.chapter()
    r = simulate_walk(
        p, act, SquareWave(period=0.44, amplitude=2.5), n_steps=6, coupling="impedance"
    )
    na = 5
    assert r.final_state.size == 4 + na + 3
    st = r.steps
    assert st["actuator_work_j"].sum() == pytest.approx(r.final_state[5 + na], rel=1e-12)
    assert st["electrical_energy_j"].sum() == pytest.approx(r.final_state[4 + na], rel=1e-12)
    t_end = st["t_impact_s"].iloc[-1]
    mask = r.time <= t_end
    pm = r.hip_torque * (r.stance_rate - r.swing_rate)
    w_trap = np.trapezoid(pm[mask], r.time[mask])
    # the voltage is constant on every integrator interval (the kernel lands on the switches)
    # and the current has a feedthrough De·v: trapezoid of v_k·i with i at the interval's end
    # taken at the interval's own voltage
    de = build_model(p, act, Passive(), coupling="impedance").mech[dyn.DE]
    v, i, t = r.voltage[mask], r.current[mask], r.time[mask]
    i_end = i[1:] - de * (v[1:] - v[:-1])
    e_trap = float(np.sum(v[:-1] * 0.5 * (i[:-1] + i_end) * np.diff(t)))
    # the record has no pre-impact sample, so the trapezoid of the mechanical power spans each
    # impact's rate jump once: O(h) per step (1.8e-3 here); the electrical power is continuous
    assert st["actuator_work_j"].sum() == pytest.approx(w_trap, rel=5e-3)
    assert st["electrical_energy_j"].sum() == pytest.approx(e_trap, rel=2e-3)


def test_the_last_step_never_overruns_max_time():
    p = WalkerParams.goswami(slope=math.radians(3.0))
    for max_time in (0.3, 0.5 + 1.2345e-3):
        r = simulate_walk(p, None, Passive(), n_steps=5, max_time=max_time)
        assert not r.fell and r.end_time == pytest.approx(max_time, abs=1e-12)
        assert r.time[-1] <= max_time


# -- batch kernel ----------------------------------------------------------------------------------
def test_batch_kernel_equals_one_call_per_start(act):
    p = WalkerParams.chapter()
    m = build_model(p, act, SquareWave(period=0.44, amplitude=2.5))
    ns = 4 + m.coupling.n + 3
    rng = np.random.default_rng(23)
    s0 = np.zeros((4, ns))
    s0[:, :4] = default_x0(p) + rng.normal(0.0, 0.01, (4, 4))
    s0[3, 2] = 100.0  # this one takes off (flight)
    t0 = rng.uniform(0.0, 0.4, 4)
    amps = rng.uniform(2.0, 3.0, (4, 2))
    tmax = t0 + 5.0
    status, t, s, sigma, k = run_batch(m, s0, t0, 2, tmax, amps=amps)
    for i in range(4):
        one = run_kernel(m, s0[i].copy(), t0[i], 2, tmax[i], amps=amps[i])
        assert (status[i], k[i]) == (one[0], one[4])
        assert t[i] == one[1] and sigma[i] == one[3]
        assert np.array_equal(s[i], one[2])
    assert status[3] == dyn.FALL_FLIGHT


def test_step_many_equals_step(act):
    g = find_gait(WalkerParams.chapter(), act, SquareWave(period=0.44, amplitude=2.5))
    P = g.stride_map
    rng = np.random.default_rng(24)
    Q = g.state + rng.normal(0.0, 1e-3, (5, P.dim)) * np.abs(g.state).clip(1e-3)
    Q[4, 0] = -0.1  # outside the section: a fall
    U = np.array([2.5, 2.6, 2.4, 2.5, 2.5])
    nxt, fell = P.step_many(Q, U[:, None])
    for i in range(5):
        one = P.step(Q[i], U[i])
        assert fell[i] == (one is None)
        if one is not None:
            assert np.array_equal(nxt[i], one)
    assert fell[4] and np.isnan(nxt[4]).all()
    with pytest.raises(ParameterError, match="electrolysis"):
        P.step_many(Q, np.full(5, 3.5))
    with pytest.raises(ParameterError, match="shape"):
        P.step_many(Q[:, :2])


@pytest.mark.skipif(not hasattr(dyn.walk_batch, "py_func"), reason="needs the numba JIT")
def test_batch_kernel_reuses_the_python_callers_specialisation(act, monkeypatch):
    """Issue 15, one specialisation per kernel: walk_batch passes walk_kernel the types a
    Python call gives. With the literals ``False, 1, 1`` numba typed them as
    ``Literal[bool](False)``, ``Literal[int](1)`` and compiled walk_kernel a second time
    (seconds of cold start in every feedback or basin run)."""
    import numba

    m = build_model(WalkerParams.chapter(), act, SquareWave(period=0.44, amplitude=2.5))
    s0 = np.zeros((2, 4 + m.coupling.n + 3))
    s0[:, :4] = default_x0(m.params)
    run_kernel(m, s0[0].copy(), 0.0, 1, 5.0)
    before = set(dyn.walk_kernel.signatures)
    # a fresh, uncached walk_batch, so that its call of walk_kernel is typed in this process
    fresh = numba.njit(cache=False, error_model="numpy")(dyn.walk_batch.py_func)
    monkeypatch.setattr(dyn, "walk_batch", fresh)
    status, *_ = run_batch(m, s0, np.zeros(2), 1, np.full(2, 5.0))
    assert list(status) == [dyn.OK, dyn.OK]
    assert len(before) == 1 and set(dyn.walk_kernel.signatures) == before
