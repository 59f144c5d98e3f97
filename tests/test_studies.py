"""The one-call study functions behind the thin CLI (issue 18): servo_study, walk_study,
redoping_study, and the walker's settled-circuit power (StrideMap.periodic_circuit).

References: each study against its parts called by hand (the composition it claims), with
non-default options so that a misrouted argument changes the numbers; closed forms where
they exist (first-order exchange, design.md §9).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ipmc.errors import ParameterError


def test_servo_study_is_design_plant_and_run_composed():
    from ipmc.actuator import LinearActuator
    from ipmc.servo import ServoPlant, design_lq_servo, servo_study, simulate_servo

    act = LinearActuator(ion="Cs", n_series=2)
    kw = dict(gain_mismatch=0.8, slow_mode_fraction=0.3, slow_mode_time_constant=5.0)
    st = servo_study(
        act, "square:0.001:1.0", 2.0, dt=2e-3, observer="poles", noise=1e-6, seed=1,
        anti_windup=False, **kw,
    )  # fmt: skip
    design = design_lq_servo(act, dt=2e-3, observer="poles")
    plant = ServoPlant.from_actuator(
        act, gain=0.8, slow_mode_fraction=0.3, slow_mode_time_constant=5.0
    )
    res = simulate_servo(
        design, plant, "square:0.001:1.0", 2.0, noise=1e-6, seed=1, anti_windup=False
    )
    assert st.summary() == pytest.approx({**design.summary(), **res.summary()}, nan_ok=True)
    np.testing.assert_array_equal(st.to_pandas()["voltage_v"], res.voltage)
    assert st.plant.gain == 0.8 and st.design.observer == "poles" and st.design.dt == 2e-3
    assert isinstance(st.summary()["n_states"], int)


def test_redoping_study_rows_follow_the_first_order_solution():
    from ipmc.doping import DEFAULT_EXERCISE_GAIN, DEFAULT_K_STILL, peak_current, redoping_study

    st = redoping_study("TEA", "Na", 75 * 60.0, exercise=1.0, times_min=(0.0, 20.0, 90.0))
    assert [r["time_min"] for r in st.rows] == [0.0, 20.0, 75.0]  # 90 min is past the bath
    k = DEFAULT_K_STILL * (1 + DEFAULT_EXERCISE_GAIN)  # design.md §9: rate × 6 when exercised
    for row in st.rows:
        x = -math.expm1(-k * 60.0 * row["time_min"])
        assert row["x_Na"] == pytest.approx(x, rel=1e-9, abs=1e-15)
        assert row["x_TEA"] + row["x_Na"] == pytest.approx(1.0, rel=1e-12)
        comp = {"TEA": row["x_TEA"], "Na": row["x_Na"]}
        assert row["peak_current_a"] == pytest.approx(peak_current(comp, duration=0.01), rel=1e-9)
    assert list(st.table().columns) == ["time_min", "x_TEA", "x_Na", "peak_current_a"]
    assert st.summary()["summary"]["final_time_s"] == 4500.0
    with pytest.raises(ParameterError, match="duration"):
        redoping_study("TEA", "Na", 0.0)
    with pytest.raises(ParameterError, match="times_min"):
        redoping_study("TEA", "Na", 60.0, times_min=(-1.0,))


def test_walk_study_composes_find_gait_and_simulate_walk():
    from ipmc.walker import Passive, WalkerParams, find_gait, simulate_walk, walk_study

    p = WalkerParams.goswami(slope=math.radians(3.0))
    st = walk_study(p, None, Passive(), n_steps=5, from_gait=True)
    g = find_gait(p, None, Passive())
    w = simulate_walk(p, None, Passive(), x0=g, n_steps=5)
    s = st.summary()
    assert s["speed_m_per_s"] == w.summary()["speed_m_per_s"]
    assert s["gait_speed_m_per_s"] == g.speed
    assert s["gait_mechanical_power_w"] == g.actuator_work / g.step_period
    assert s["electrical_power_w"] == s["mean_power_w"]  # deprecated alias, one release
    # on a passive gait the walk from the gait repeats it: its speed is the gait's
    assert s["speed_m_per_s"] == pytest.approx(g.speed, rel=1e-6)
    assert "gait_speed_m_per_s" not in walk_study(p, None, Passive(), n_steps=2).summary()
    with pytest.raises(ParameterError, match="n_steps"):
        walk_study(p, None, Passive(), n_steps=0)


def test_periodic_circuit_checks_its_input():
    from ipmc.actuator import LinearActuator
    from ipmc.walker import Passive, SquareWave, StrideMap, WalkerParams

    smap = StrideMap(
        WalkerParams.chapter(),
        LinearActuator(n_parallel=4, n_series=3),
        SquareWave(period=0.44, amplitude=2.5),
    )
    assert smap.n_circuit == 2  # the array admittance is second order (poles −79, −2.9 1/s)
    q = np.zeros(smap.dim)
    q[:3] = [0.08, 0.65, 0.63]
    with pytest.raises(ParameterError, match="circuit must be 2 finite values"):
        smap.step_info(q, circuit=[0.0])
    with pytest.raises(ParameterError, match="'periodic'"):
        smap.step_info(q, circuit="settled")
    passive = StrideMap(WalkerParams.goswami(slope=math.radians(3.0)), None, Passive())
    assert passive.n_circuit == 0 and passive.periodic_circuit([0.5421, 1.0918, 0.3772]).size == 0
