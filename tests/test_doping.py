"""Redoping (ipmc.doping, chapter §8.6, design.md §9).

Every test compares against an independent reference: the closed-form first-order solution
vs scipy's ODE solver, Fick's series solution for the slab, the circuit's analytic peak
current, conservation laws, a continuous optimum computed with scipy for the planner.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar
from typer.testing import CliRunner

from ipmc.actuator import LinearActuator, get_ion
from ipmc.doping import (
    DEFAULT_EXERCISE_GAIN,
    DEFAULT_K_STILL,
    REFERENCE_DRIVE,
    ExchangeKinetics,
    ExerciseDrive,
    InterdiffusionModel,
    Segment,
    bath,
    chapter_protocol,
    exercise_intensity,
    peak_current,
    rinse,
    simulate_redoping,
)
from ipmc.doping.partial import partial_doping
from ipmc.doping.planner import Mission, Phase, exercise_power, load_mission_file, plan_doping
from ipmc.errors import DataError, ParameterError

MIN = 60.0
TIMES = (0, 10, 30, 60, 120, 180)


def _peaks(res):
    return [res.peak_current_at(res.time_at_bath_time(m * MIN), duration=0.01) for m in TIMES]


def _analytic_peak(x_na: float, v: float = 2.0) -> float:
    # Peak current = v / R_s of the mixed circuit × 4 films (the D term of the admittance);
    # the mixing rule adds conductances: 1/R_s = x_Na/R_Na + x_TEA/R_TEA (ions.toml:
    # R_s(Na) = 15 Ω, TEA resistance scale 8 → 120 Ω).
    return 4 * v * (x_na / 15.0 + (1 - x_na) / 120.0)


# -- kinetics ----------------------------------------------------------------------------------
def test_defaults_follow_design_and_chapter_datum():
    # design.md §9: k_still = 1/360 min⁻¹ (estimate); γ from "still at 180 min = exercised at
    # 30 min" (§8.6.1): k·180 = k(1+γ)·30 → γ = 5.
    assert DEFAULT_K_STILL == pytest.approx(1.0 / (360 * 60), rel=1e-15)
    assert DEFAULT_EXERCISE_GAIN == pytest.approx(180.0 / 30.0 - 1.0)
    kin = ExchangeKinetics()
    assert kin.rate(1.0) / kin.rate(0.0) == pytest.approx(6.0, rel=1e-14)


def test_first_order_matches_scipy_ode_with_time_varying_exercise():
    # Three ions, a mixed bath, u(t) varying: closed form exp(−∫k dt) vs RK45 on x' = k(x_eq − x).
    kin = ExchangeKinetics(selectivity=(("Cs", 2.0),))
    bath_ = {"Na": 300.0, "Cs": 100.0}
    x0 = {"TEA": 0.7, "Na": 0.3}

    def u(t):
        return 1.0 + 0.8 * math.sin(2 * math.pi * t / 3000.0)

    T = 5400.0
    got = kin.evolve(x0, bath_, T, u=u)
    xe = kin.equilibrium(bath_)
    # mass action with K_Cs = 2: x_Cs = 2·100/(300 + 200) = 0.4
    assert xe["Cs"] == pytest.approx(0.4, rel=1e-14)
    ions = ["TEA", "Na", "Cs"]
    xeq = np.array([xe.get(i, 0.0) for i in ions])

    def rhs(t, y):
        return kin.k_still * (1 + kin.exercise_gain * u(t)) * (xeq - y)

    sol = solve_ivp(rhs, (0, T), [x0.get(i, 0.0) for i in ions], rtol=1e-11, atol=1e-13)
    for j, ion in enumerate(ions):
        assert got[ion] == pytest.approx(sol.y[j, -1], abs=1e-9)
    assert math.fsum(got.values()) == pytest.approx(1.0, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    x_na=st.floats(0.0, 1.0),
    c_na=st.floats(1.0, 1000.0),
    c_cs=st.floats(0.0, 1000.0),
    minutes=st.lists(st.floats(0.0, 600.0), min_size=1, max_size=4),
    u=st.floats(0.0, 3.0),
)
def test_fractions_always_sum_to_one(x_na, c_na, c_cs, minutes, u):
    film = {"Na": x_na, "TEA": 1.0 - x_na}
    segs = []
    for i, m in enumerate(minutes):
        segs.append(bath(m, {"Na": c_na, "Cs": c_cs}, exercise=u) if i % 2 == 0 else rinse(m))
    res = simulate_redoping(film, None, segs, dt=600.0)
    assert np.abs(res.fractions.sum(axis=1) - 1.0).max() <= 1e-12
    assert (res.fractions >= -1e-15).all()


def test_rinse_freezes_composition_exactly():
    res = simulate_redoping("TEA", "Na", [bath(30), rinse(10), bath(0)])
    t_end_bath = 30 * MIN
    np.testing.assert_array_equal(res.fractions_at(t_end_bath), res.fractions_at(40 * MIN))
    assert res.bath_time[-1] == pytest.approx(30 * MIN)


# -- the chapter's observable (Fig. 8.23) -------------------------------------------------------
def test_peak_current_rises_monotonically_and_exercise_is_faster():
    still = simulate_redoping("TEA", "Na", chapter_protocol(exercise=0.0))
    moved = simulate_redoping("TEA", "Na", chapter_protocol(exercise=1.0))
    ps, pm = np.array(_peaks(still)), np.array(_peaks(moved))
    tea, na = peak_current("TEA", duration=0.01), peak_current("Na", duration=0.01)
    assert tea == pytest.approx(_analytic_peak(0.0), rel=1e-9)  # 1/15 A
    assert na == pytest.approx(_analytic_peak(1.0), rel=1e-9)  # 8/15 A
    assert ps[0] == pytest.approx(tea, rel=1e-9) and pm[0] == pytest.approx(tea, rel=1e-9)
    assert (np.diff(ps) > 0).all() and (np.diff(pm) > 0).all()
    assert (pm[1:] > ps[1:]).all()
    assert (pm < na).all()
    # each measured value is the analytic circuit peak of the first-order composition
    for m, p in zip(TIMES, pm, strict=True):
        x = 1 - math.exp(-DEFAULT_K_STILL * 6 * m * MIN)
        assert p == pytest.approx(_analytic_peak(x), rel=1e-9)


@pytest.mark.parametrize("gamma, within", [(5.0, True), (4.0, False), (6.0, False)])
def test_still_180_matches_exercised_30(gamma, within):
    # Chapter §8.6.1: the still film at 180 min = the exercised film at 30 min. With the
    # first-order model this is exact in composition when γ = 5 (that is how γ was chosen);
    # the observable (2.0 V step peak current through ipmc.actuator.mix) must then agree
    # within 2 %, and must NOT for γ = 4 or 6 — the check can fail.
    kin = ExchangeKinetics(exercise_gain=gamma)
    still = simulate_redoping("TEA", "Na", chapter_protocol(exercise=0.0), kinetics=kin)
    moved = simulate_redoping("TEA", "Na", chapter_protocol(exercise=1.0), kinetics=kin)
    p180 = still.peak_current_at(still.time_at_bath_time(180 * MIN))
    p30 = moved.peak_current_at(moved.time_at_bath_time(30 * MIN))
    assert (abs(p30 - p180) / p180 <= 0.02) is within
    if gamma == 5.0:
        assert p30 == pytest.approx(p180, rel=1e-9)


def test_exercise_from_drive():
    assert exercise_intensity(REFERENCE_DRIVE, "TEA") == 1.0
    # linear actuator: u ∝ amplitude (second drive, same period)
    assert exercise_intensity(ExerciseDrive(amplitude=2.5, period=0.5), "TEA") == pytest.approx(
        2.5, rel=1e-9
    )
    # a drive too fast for the film bends it less
    assert exercise_intensity(ExerciseDrive(amplitude=1.0, period=0.1), "TEA") < 1.0
    # a segment with a drive ≡ the same segment with its u
    d = ExerciseDrive(amplitude=1.5, period=1.0)
    u = exercise_intensity(d, "TEA")
    a = simulate_redoping("TEA", "Na", [Segment(duration=1800.0, drive=d)])
    b = simulate_redoping("TEA", "Na", [Segment(duration=1800.0, exercise=u)])
    np.testing.assert_allclose(a.fractions[-1], b.fractions[-1], rtol=0, atol=1e-15)


def test_reversibility_returns_to_the_tea_model():
    # TEA → Na then Na → TEA (exercised, long enough for e^{-44}) recovers the TEA model.
    res = simulate_redoping(
        "TEA", None, [bath(1000, "Na", exercise=3.0), bath(1000, "TEA", exercise=3.0)]
    )
    mid = res.composition_at(1000 * MIN)
    assert mid["Na"] == pytest.approx(1.0, abs=1e-12)
    end = res.composition_at(2000 * MIN)
    assert end["TEA"] == pytest.approx(1.0, abs=1e-12)
    ref = LinearActuator(ion="TEA").step(2.0, duration=3.0).summary()
    got = res.actuator_at(2000 * MIN).step(2.0, duration=3.0).summary()
    for key in ("peak_displacement_m", "final_displacement_m", "peak_current_a", "energy_j"):
        assert got[key] == pytest.approx(ref[key], rel=1e-9)
    assert res.ion_model_at(0.0) is get_ion("TEA")


# -- diffusion model ---------------------------------------------------------------------------
def test_diffusion_equal_diffusivities_matches_fick_series():
    # D_Na = D_TEA = D: interdiffusion is linear Fick diffusion, slab of thickness L with both
    # faces at x = 1 (Crank, Mathematics of Diffusion, Eq. 4.18):
    # M(t) = 1 − Σ 8/((2n+1)²π²) exp(−(2n+1)²π² D t / L²).
    D, L = 3e-13, 200e-6
    m = InterdiffusionModel(n_cells=80, diffusivity=(("Na", D), ("TEA", D)))
    t = np.array([0.0, 1200.0, 3600.0, 10800.0])
    run = m.evolve(m.uniform([1.0, 0.0]), ("TEA", "Na"), [0.0, 1.0], t[-1], times=t)
    got = m.mean(run.profiles)[:, 1]
    n = np.arange(200)
    k = (2 * n + 1) ** 2 * math.pi**2
    ref = [1 - np.sum(8 / k * np.exp(-k * D * tt / L**2)) for tt in t]
    np.testing.assert_allclose(got[1:], ref[1:], rtol=5e-3)


def test_diffusion_conserves_ions():
    m = InterdiffusionModel()
    ions = ("TEA", "Na", "Cs")
    run = m.evolve(
        m.uniform([1.0, 0.0, 0.0]),
        ions,
        [0.0, 0.6, 0.4],
        5400.0,
        rate_factor=6.0,
        times=np.linspace(0, 5400.0, 7),
    )
    # every cell: Σ_i x_i = 1
    assert np.abs(run.profiles.sum(axis=2) - 1).max() < 1e-12
    # every ion: content − uptake through the faces is constant (relative to the film)
    content = run.profiles.sum(axis=1) * m.dz - run.uptake
    assert np.abs(content - content[0]).max() / m.thickness < 1e-9
    # rinse (faces closed): each ion's content is constant and the profile evens out
    rin = m.evolve(run.profiles[-1], ions, None, 3600.0)
    tot = rin.profiles.sum(axis=1) * m.dz
    assert np.abs(tot - tot[0]).max() / m.thickness < 1e-9
    assert np.ptp(rin.profiles[-1][:, 1]) < np.ptp(rin.profiles[0][:, 1])


def test_diffusion_calibration_and_chapter_protocol():
    # The default diffusivities are calibrated to the first-order composition at 180 min still.
    res = simulate_redoping("TEA", "Na", [bath(180)], model="diffusion")
    assert res.summary()["x_Na"] == pytest.approx(1 - math.exp(-0.5), rel=2e-3)
    assert res.summary()["max_sum_error"] < 1e-12
    # Without rinses, exercise only rescales time (all D × 6): 30 min exercised = 180 min still.
    ex = simulate_redoping("TEA", "Na", [bath(30, exercise=1.0)], model="diffusion")
    assert ex.summary()["x_Na"] == pytest.approx(res.summary()["x_Na"], rel=1e-6)
    # With the chapter's 10 min rinses the profile relaxes between baths, which the two
    # films see for different fractions of their exchange: the match is no longer exact.
    s = simulate_redoping("TEA", "Na", chapter_protocol(0.0), model="diffusion")
    e = simulate_redoping("TEA", "Na", chapter_protocol(1.0), model="diffusion")
    p_s = s.peak_current_at(s.time_at_bath_time(180 * MIN), duration=0.01)
    p_e = e.peak_current_at(e.time_at_bath_time(30 * MIN), duration=0.01)
    assert 0.0 < abs(p_e - p_s) / p_s < 0.1
    assert (np.diff(_peaks(s)) > 0).all() and (np.diff(_peaks(e)) > 0).all()


# -- errors ------------------------------------------------------------------------------------
def test_bad_input_gives_clear_errors():
    with pytest.raises(ParameterError, match="unknown ion 'Kx'"):
        simulate_redoping("TEA", "Kx", 60.0)
    with pytest.raises(ParameterError, match="Segment.duration"):
        Segment(duration=-1.0)
    with pytest.raises(ParameterError, match="exercise intensity u"):
        ExchangeKinetics().rate(-1.0)
    with pytest.raises(ParameterError, match="model must be one of"):
        simulate_redoping("TEA", "Na", 60.0, model="pde")
    with pytest.raises(ParameterError, match="unknown schedule key"):
        Segment.from_dict({"minutes": 1, "foo": 2})
    with pytest.raises(ParameterError, match="electrolysis|outside the allowed range"):
        ExerciseDrive(amplitude=4.0)
    with pytest.raises(ParameterError, match="outside the simulated span"):
        simulate_redoping("TEA", "Na", 60.0).composition_at(1e6)


# -- partial doping ----------------------------------------------------------------------------
def test_partial_doping_compositions():
    res = partial_doping("TEA", "Na", 3600.0, {"joint1": 1.0, "joint2": 0.0})
    c = res.compositions
    k = DEFAULT_K_STILL
    assert c["joint1"]["Na"] == pytest.approx(1 - math.exp(-6 * k * 3600), rel=1e-12)
    assert c["joint2"]["Na"] == pytest.approx(1 - math.exp(-k * 3600), rel=1e-12)
    assert set(res.to_pandas()["actuator"]) == {"joint1", "joint2"}


def test_partially_doped_swimmer_lies_between_uniform_ones():
    from ipmc.doping.partial import simulate_partial_swimmer

    res = partial_doping("TEA", "Na", 3600.0, {"joint1": 1.0, "joint2": 0.0})
    c = res.compositions
    part = simulate_partial_swimmer(res, duration=12.0).summary()
    hi = simulate_partial_swimmer([c["joint1"]] * 2, duration=12.0).summary()
    lo = simulate_partial_swimmer([c["joint2"]] * 2, duration=12.0).summary()
    assert lo["speed_m_per_s"] < part["speed_m_per_s"] < hi["speed_m_per_s"]
    assert lo["power_w"] < part["power_w"] < hi["power_w"]


# -- planner -----------------------------------------------------------------------------------
# Second method for the tables: an analytic robot, speed = A(x)·f, power = P0(x) + B(x)·f².
def _A(x):
    return 1e-3 * (1 + 9 * x)  # m/s per Hz


def _P(x, f):
    return 5e-3 * (1 + 9 * x) + 1e-3 * (1 + 4 * x) * f**2  # W


XS = np.round(np.arange(0, 1.0001, 0.05), 10)
FS = np.round(np.arange(0.2, 2.0001, 0.05), 10)


def _analytic_table():
    rows = [
        {"x_actuator": x, "frequency_hz": f, "speed_m_per_s": _A(x) * f, "power_w": _P(x, f)}
        for x in XS
        for f in FS
    ]
    return pd.DataFrame(rows)


V1, T1, T2 = 6e-3, 600.0, 3600.0


def _mission_energy(x):
    # phase 1 at speed V1: f = V1/A(x); phase 2 minimum energy: the slowest tabulated f.
    return T1 * _P(x, V1 / _A(x)) + T2 * _P(x, FS[0])


def test_planner_beats_single_ion_and_matches_continuous_optimum():
    mission = Mission(phases=(Phase(duration=T1, speed=V1), Phase(duration=T2)))
    plan = plan_doping(mission, _analytic_table())
    # continuous optimum over x ∈ [x_min, 1], x_min = 2/9 from A(x)·f_max ≥ V1
    x_min = (V1 / FS[-1] / 1e-3 - 1) / 9
    opt = minimize_scalar(
        _mission_energy, bounds=(x_min, 1.0), method="bounded", options={"xatol": 1e-10}
    )
    assert plan.composition["actuator"] == pytest.approx(0.25)  # first grid point ≥ 2/9
    assert plan.total_energy == pytest.approx(_mission_energy(0.25), rel=1e-5)
    assert opt.fun <= plan.total_energy <= 1.1 * opt.fun
    # TEA cannot reach 6 mm/s; Na as built can but costs more
    assert plan.single_ion["TEA"] == math.inf
    assert plan.single_ion["Na"] == pytest.approx(_mission_energy(1.0), rel=1e-5)
    assert plan.total_energy < min(plan.single_ion.values())
    # feasibility: every phase's operating point meets its requirement
    p = plan.phases
    assert p.loc[0, "speed_m_per_s"] >= V1 * (1 - 1e-12)
    assert p.loc[0, "frequency_hz"] == pytest.approx(V1 / _A(0.25), rel=1e-9)
    # no bath limit → the still bath does it, no exercise energy; bath time −ln(0.75)/k
    d = plan.doping[0]
    assert d.exercise == 0.0 and plan.doping_energy == 0.0
    assert d.bath_time == pytest.approx(-math.log(0.75) / DEFAULT_K_STILL, rel=1e-12)


def test_planner_exercise_schedule_reproduces_the_composition():
    mission = Mission(
        phases=(Phase(duration=T1, speed=V1), Phase(duration=T2)), max_bath_time=30 * MIN
    )
    plan = plan_doping(mission, _analytic_table())
    d = plan.doping[0]
    assert d.bath_time <= 30 * MIN * (1 + 1e-12) and 0 < d.exercise <= 3.0
    # independent check: simulate the planned bath with its exercise → the target fraction
    res = simulate_redoping("TEA", "Na", [Segment(duration=d.bath_time, exercise=d.exercise)])
    assert res.summary()["x_Na"] == pytest.approx(d.fraction, rel=1e-12)
    # exercise energy: simulate the ±u V drive on one unit at the path's compositions and
    # integrate the power over the bath (trapezoid in time), per film (a unit has 4)
    ts = np.linspace(0.0, d.bath_time, 9)
    act_p = []
    for t in ts:
        act = LinearActuator(ion=res.composition_at(t))
        tt = np.arange(8 * 200 + 1) * (0.5 / 200)
        r = act.simulate(tt, ExerciseDrive(amplitude=d.exercise, period=0.5).voltage(tt))
        act_p.append(np.trapezoid(r.power[1200:], tt[1200:]) / (tt[-1] - tt[1200]) / 4)
    ref = np.trapezoid(act_p, ts) * mission.films_per_actuator
    assert plan.doping_energy == pytest.approx(ref, rel=0.02)
    # and the plan is still no more expensive than the best single-ion robot
    assert plan.total_energy <= min(plan.single_ion.values())


def test_planner_shared_bath_two_actuators():
    # two actuators, the speed depends on the sum of their doping; shared bath
    rows = []
    for x1 in (0.0, 0.25, 0.5):
        for x2 in (0.0, 0.25, 0.5):
            for f in (0.5, 1.0):
                rows.append(
                    {
                        "x_a": x1,
                        "x_b": x2,
                        "frequency_hz": f,
                        "speed_m_per_s": 1e-3 * (1 + 4 * x1 + x2) * f,
                        "power_w": 1e-2 * (1 + x1 + x2) * f,
                    }
                )
    mission = Mission(
        phases=(Phase(duration=100.0, speed=1.5e-3),),
        actuators=("a", "b"),
        shared_bath=True,
        max_exercise=3.0,
    )
    plan = plan_doping(mission, pd.DataFrame(rows))
    ds = {d.actuator: d for d in plan.doping}
    assert ds["a"].bath_time == pytest.approx(ds["b"].bath_time)
    if plan.composition["a"] != plan.composition["b"]:
        low = min(ds.values(), key=lambda d: d.fraction)
        assert low.exercise == pytest.approx(0.0, abs=1e-12)
    for d in plan.doping:  # each actuator's exercise reproduces its fraction
        x = ExchangeKinetics().evolve("TEA", "Na", d.bath_time, u=d.exercise)["Na"]
        assert x == pytest.approx(d.fraction, rel=1e-12)
    # an undoped actuator cannot share the bath with a doped one
    bad = plan.alternatives
    mixed = bad[(bad["x_a"] > 0) & (bad["x_b"] == 0)]
    assert not mixed["feasible"].any()


def test_planner_infeasible_and_bad_table():
    mission = Mission(phases=(Phase(duration=10.0, speed=1.0),))
    with pytest.raises(ParameterError, match="no composition"):
        plan_doping(mission, _analytic_table())
    with pytest.raises(DataError, match="lacks column"):
        plan_doping(mission, _analytic_table().drop(columns=["power_w"]))


def test_exercise_power_orders_ions():
    # Na+ films conduct best, so exercising them costs most (design.md §3 circuit)
    assert exercise_power({"Na": 1.0}) > exercise_power({"Cs": 1.0}) > exercise_power({"TEA": 1.0})


# -- figure and CLI ----------------------------------------------------------------------------
def test_fig8_23_quick(tmp_path):
    import ipmc.figures.doping  # noqa: F401  (registers fig8_23 without the other topics)
    from ipmc.figures.registry import FigureContext
    from ipmc.figures.registry import select as select_figs

    (spec,) = select_figs(["fig8_23"])
    out = spec.producer(FigureContext(out_dir=tmp_path, quick=True))
    assert list(out.data.columns) == ["time_min", "exercised", "peak_current_a"]
    assert len(out.data) == 2 * len(TIMES)  # still and exercised at 0, 10, …, 180 min
    prof = out.extra_data["fig8_23_profiles"]
    assert {"time_min", "exercised", "time_s", "current_a"} <= set(prof.columns)
    assert out.numbers["still180_vs_exercised30_rel_diff"] == pytest.approx(0.0, abs=1e-9)
    for key in ("still", "exercised"):
        sub = out.data[out.data["exercised"] == (key == "exercised")]
        assert (np.diff(sub["peak_current_a"]) > 0).all()


runner = CliRunner()


def test_cli_simulate_json():
    from ipmc.cli import app

    res = runner.invoke(
        app,
        [
            "dope",
            "simulate",
            "--film",
            "TEA",
            "--bath",
            "Na",
            "--minutes",
            "180",
            "--exercise",
            "1.0",
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    last = data["rows"][-1]
    assert last["time_min"] == 180
    assert last["x_Na"] == pytest.approx(1 - math.exp(-3.0), rel=1e-12)
    assert last["peak_current_a"] == pytest.approx(_analytic_peak(1 - math.exp(-3.0)), rel=1e-9)


def test_cli_errors_are_one_line(capsys):
    from ipmc.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["dope", "simulate", "--bath", "Kx"])
    assert exc.value.code == 1
    assert "unknown ion 'Kx'" in capsys.readouterr().err


def test_cli_plan(tmp_path):
    from ipmc.cli import app

    _analytic_table().to_csv(tmp_path / "table.csv", index=False)
    (tmp_path / "mission.toml").write_text(
        'robot = "walker"\nfilm_ion = "TEA"\ndopant = "Na"\ntable = "table.csv"\n'
        f"[[phase]]\nspeed_m_per_s = {V1}\nduration_s = {T1}\n"
        f'[[phase]]\nobjective = "minimum_energy"\nduration_s = {T2}\n',
        encoding="utf-8",
    )
    spec = load_mission_file(tmp_path / "mission.toml")
    # walker default: the chapter's actuator has 4 × 3 units (§8.4, Fig. 8.13) of four
    # films each (§8.2.1) = 48 films
    assert spec["mission"].films_per_actuator == 4 * 3 * 4
    res = runner.invoke(app, ["dope", "plan", str(tmp_path / "mission.toml"), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["composition"] == {"actuator": 0.25}
    assert out["summary"]["total_energy_j"] <= out["summary"]["best_single_ion_energy_j"]
    assert (tmp_path / "mission.run.json").exists()
    res = runner.invoke(app, ["dope", "plan", str(tmp_path / "mission.toml")])
    assert res.exit_code == 0 and "doping plan" in res.stdout


def test_speed_power_table_from_swimmer():
    from ipmc.doping.tables import speed_power_table

    tab = speed_power_table("swimmer", fractions=[0.0, 1.0], frequencies_hz=[0.5], duration=6.0)
    assert list(tab.columns) == [
        "x_joint1",
        "x_joint2",
        "frequency_hz",
        "speed_m_per_s",
        "power_w",
        "fell",
    ]
    assert len(tab) == 4
    na = tab[(tab.x_joint1 == 1) & (tab.x_joint2 == 1)].iloc[0]
    tea = tab[(tab.x_joint1 == 0) & (tab.x_joint2 == 0)].iloc[0]
    # §8.5: Na+ swims faster and uses more power than TEA+
    assert na.speed_m_per_s > tea.speed_m_per_s and na.power_w > tea.power_w


def test_doped_walker_power_between_pure_ions():
    from ipmc.doping.tables import speed_power_table

    tab = speed_power_table("walker", fractions=[0.0, 0.5, 1.0], frequencies_hz=[2.0], n_steps=8)
    assert list(tab.columns) == ["x_actuator", "frequency_hz", "speed_m_per_s", "power_w", "fell"]
    p = tab.set_index("x_actuator")["power_w"]
    # the electrical branch conducts ∝ Σ x_i / R_i: a half-doped actuator draws between the two
    assert p[0.0] < p[0.5] < p[1.0]
    assert not tab["fell"].any()


def test_planner_on_the_swimmer_table():
    from ipmc.doping.tables import speed_power_table

    tab = speed_power_table(
        "swimmer", fractions=[0.0, 0.5, 1.0], frequencies_hz=[0.25, 0.5], duration=8.0
    )
    na = tab[(tab.x_joint1 == 1) & (tab.x_joint2 == 1)]
    need = 0.5 * float(na["speed_m_per_s"].max())
    mission = Mission(
        phases=(Phase(duration=600.0, speed=need), Phase(duration=1800.0)),
        actuators=("joint1", "joint2"),
        robot="swimmer",
        films_per_actuator=1.0,
    )
    plan = plan_doping(mission, tab)
    assert plan.total_energy <= min(plan.single_ion.values())
    assert plan.phases.loc[0, "speed_m_per_s"] >= need * (1 - 1e-12)
    # the chosen composition's tabulated rows really reach the required speed
    rows = tab[
        (tab.x_joint1 == plan.composition["joint1"]) & (tab.x_joint2 == plan.composition["joint2"])
    ]
    assert rows["speed_m_per_s"].max() >= need


def test_mission_file_builds_the_table_from_the_swimmer(tmp_path):
    (tmp_path / "m.toml").write_text(
        'robot = "swimmer"\n[build]\nfractions = [0.0, 1.0]\nfrequencies_hz = [0.5]\n'
        "duration_s = 4.0\n[[phase]]\nduration_min = 10\n",
        encoding="utf-8",
    )
    spec = load_mission_file(tmp_path / "m.toml")
    assert len(spec["table"]) == 4
    plan = plan_doping(**spec)
    # a "minimum energy" phase picks the least-power moving point of the table
    moving = spec["table"][spec["table"]["speed_m_per_s"] > 0]
    assert plan.phases.loc[0, "power_w"] == pytest.approx(moving["power_w"].min())
    assert plan.total_energy == pytest.approx(600.0 * moving["power_w"].min())


def test_long_schedule_refused_up_front():
    # issue 14: `dope --minutes 1e12` asked for 1e12 stored compositions (a MemoryError);
    # now refused before any work, with the numbers.
    with pytest.raises(ParameterError, match=r"1e\+12 steps.*max_steps = 1,000,000,000"):
        simulate_redoping("TEA", "Na", [bath(1e12, "Na")])
    # a long schedule at a coarser dt is fine; the stored sample count is as documented
    r = simulate_redoping("TEA", "Na", [bath(600.0, "Na"), rinse(10.0)], dt=600.0)
    assert r.time.size == 1 + 60 + 1  # Σ ceil(duration / dt) + 1
    with pytest.raises(ParameterError, match="601 samples > max_samples = 10"):
        simulate_redoping("TEA", "Na", [bath(600.0, "Na")], dt=60.0, record_every=1, max_samples=10)
