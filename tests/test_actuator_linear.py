"""LinearActuator and ActuatorResponse against analytic results and scipy.signal.

Every reference here is computed independently of ``ipmc.actuator.linear``: closed-form
responses of first- and second-order systems, scipy.signal.lsim on transfer functions built
from Eq. (8.1)'s printed coefficients, and circuit laws.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from ipmc.actuator import LinearActuator
from ipmc.actuator.linear import ActuatorResponse
from ipmc.errors import DataError, ParameterError

# Eq. (8.1) as printed in the chapter (SI units, design.md §3).
P1_NUM = [-1.50e-3, -1.09e-2, -3.93e-2]
P1_DEN = [1.0, 6.13, 32.3, 71.2]
P2_NUM = [-3.49e3, -1.23e6, -3.81e6]
P2_DEN = [1.0, 7.19, 6.49e4, 4.14e5, 1.33e6]


def _response(t: np.ndarray, y: np.ndarray, current=None, voltage=None) -> ActuatorResponse:
    zeros = np.zeros_like(t)
    i = zeros if current is None else current
    v = zeros if voltage is None else voltage
    return ActuatorResponse(
        time=t, voltage=v, load=zeros, displacement=y, force=zeros, current=i, power=v * i
    )


# -- ActuatorResponse.summary against closed forms -------------------------------------


def test_rise_time_of_a_first_order_response_is_tau_ln9():
    # 10-90 % rise time of 1 - exp(-t/tau) is tau*ln(9) (textbook); over a finite record the
    # peak is p = 1 - exp(-T/tau), and the levels 0.1p, 0.9p give tau*ln((1-0.1p)/(1-0.9p)).
    tau = 0.37
    t = np.linspace(0.0, 12 * tau, 200_001)
    s = _response(t, 1e-3 * (1 - np.exp(-t / tau))).summary()
    p = 1 - math.exp(-12.0)
    assert s["rise_time_s"] == pytest.approx(
        tau * math.log((1 - 0.1 * p) / (1 - 0.9 * p)), rel=1e-7
    )
    assert s["rise_time_s"] == pytest.approx(tau * math.log(9.0), rel=1e-4)


def test_rise_time_starts_from_the_initial_value_not_zero():
    # An offset start (a preloaded actuator) must not change the 10-90 % time.
    tau = 0.2
    t = np.linspace(0.0, 20 * tau, 40_001)
    s = _response(t, 5e-3 + 2e-3 * (1 - np.exp(-t / tau))).summary()
    assert s["rise_time_s"] == pytest.approx(tau * math.log(9.0), rel=1e-6)


def test_peak_time_and_decay_fraction_of_t_exp_minus_t():
    # y = t e^{-t}: peak e^{-1} at t = 1; on [0, 4] the final value is 4 e^{-4}, so the
    # decay fraction is (e^-1 - 4e^-4)/e^-1 = 1 - 4 e^{-3}.
    t = np.linspace(0.0, 4.0, 400_001)
    s = _response(t, t * np.exp(-t)).summary()
    assert s["time_to_peak_s"] == pytest.approx(1.0, abs=1e-5)
    assert s["peak_displacement_m"] == pytest.approx(math.exp(-1.0), rel=1e-10)
    assert s["final_displacement_m"] == pytest.approx(4 * math.exp(-4.0), rel=1e-10)
    assert s["decay_fraction"] == pytest.approx(1 - 4 * math.exp(-3.0), rel=1e-9)


def test_monotonic_response_has_zero_decay_and_flat_response_zero_rise():
    t = np.linspace(0.0, 1.0, 101)
    mono = _response(t, t**2).summary()
    assert mono["decay_fraction"] == 0.0
    flat = _response(t, np.full_like(t, 2e-3)).summary()
    assert flat["decay_fraction"] == 0.0
    assert flat["rise_time_s"] == 0.0


def test_mean_power_is_energy_over_duration_on_a_grid_not_starting_at_zero():
    # Constant 2 V and a current ramp 0.1 + 0.05 t on [3, 7] s: energy = ∫ v i dt
    # = 2 (0.1·4 + 0.025 (49 - 9)) = 2.8 J, mean power 2.8 / 4 = 0.7 W (exact for linear i).
    t = np.linspace(3.0, 7.0, 4001)
    s = _response(t, np.zeros_like(t), current=0.1 + 0.05 * t, voltage=np.full_like(t, 2.0))
    summary = s.summary()
    assert summary["energy_j"] == pytest.approx(2.8, rel=1e-12)
    assert summary["mean_power_w"] == pytest.approx(0.7, rel=1e-12)
    assert summary["mean_power_w"] == pytest.approx(summary["energy_j"] / 4.0, rel=1e-12)


def test_peak_current_keeps_its_sign():
    t = np.linspace(0.0, 1.0, 11)
    i = np.array([0.0, -0.3, -0.1, 0.2, 0.1, 0, 0, 0, 0, 0, 0])
    assert _response(t, np.zeros_like(t), current=i).summary()["peak_current_a"] == -0.3


def test_negative_excursion_peak_is_the_extreme():
    # Negative voltage: contraction becomes extension; the peak is the most negative value.
    t = np.linspace(0.0, 4.0, 40_001)
    s = _response(t, -t * np.exp(-t)).summary()
    assert s["peak_displacement_m"] == pytest.approx(-math.exp(-1.0), rel=1e-9)
    assert s["decay_fraction"] == pytest.approx(1 - 4 * math.exp(-3.0), rel=1e-6)


def test_to_pandas_columns_carry_units_and_data():
    t = np.linspace(0.0, 1.0, 5)
    df = _response(t, 2 * t, current=t, voltage=np.ones_like(t)).to_pandas()
    assert list(df.columns) == [
        "time_s",
        "voltage_v",
        "load_n",
        "displacement_m",
        "force_n",
        "current_a",
        "power_w",
    ]
    np.testing.assert_array_equal(df["displacement_m"], 2 * t)
    np.testing.assert_array_equal(df["power_w"], t)


# -- the array against scipy.signal on Eq. (8.1) -----------------------------------------


@pytest.mark.parametrize(("n_p", "n_s"), [(1, 1), (3, 2)])
def test_step_displacement_and_force_match_lsim_of_eq_8_1(n_p, n_s):
    act = LinearActuator(ion="Na", n_parallel=n_p, n_series=n_s)
    r = act.step(voltage=2.0, duration=3.0, dt=1e-3)
    # displacement = n_s P2 P1 v, active force = -n_p P1 v (design.md §3 sign convention)
    num = np.polymul(P2_NUM, P1_NUM) * n_s
    den = np.polymul(P2_DEN, P1_DEN)
    _, y, _ = signal.lsim((num, den), np.full(r.time.size, 2.0), r.time)
    _, f, _ = signal.lsim((-n_p * np.array(P1_NUM), P1_DEN), np.full(r.time.size, 2.0), r.time)
    assert np.max(np.abs(r.displacement - y)) < 1e-6 * np.max(np.abs(y))
    assert np.max(np.abs(r.force - f)) < 1e-6 * np.max(np.abs(f))


def test_load_response_is_the_compliance_times_the_load():
    # Zero voltage, a 1 mN step load on 2 parallel × 3 series units: y = -(n_s/n_p) P2 · (-f)
    # → contraction reduced by f·(n_s/n_p)·|P2(0)| at steady state; check the whole transient.
    act = LinearActuator(ion="Na", n_parallel=2, n_series=3)
    t = np.arange(0.0, 4.0, 1e-3)
    r = act.simulate(t, 0.0, 1e-3)
    _, y, _ = signal.lsim((1.5 * np.array(P2_NUM), P2_DEN), np.full(t.size, 1e-3), t)
    assert np.max(np.abs(r.displacement - y)) < 1e-6 * np.max(np.abs(y))
    assert np.all(r.current == 0.0)
    assert act.stiffness == pytest.approx(-(2 / 3) * P2_DEN[-1] / P2_NUM[-1], rel=1e-12)


def test_preloaded_actuator_starts_in_equilibrium():
    act = LinearActuator(ion="Na")
    r = act.step(voltage=0.0, load=2e-3, duration=1.0, preloaded=True)
    expected = 2e-3 * P2_NUM[-1] / P2_DEN[-1]  # P2(0)·f: the load stretches the unit
    np.testing.assert_allclose(r.displacement, expected, rtol=1e-9)


def test_current_matches_the_film_circuit_impedance():
    # One unit = 4 films (FILMS_PER_UNIT) in parallel, each R_s → [C1 ∥ (R2 + C2) ∥ R_leak]
    # (design.md §3 values). Reference: scipy lsim of 4/Z(s) built from circuit laws.
    R_s, C1, R2, C2, R_leak = 15.0, 1e-3, 100.0, 3e-3, 500.0
    # Y_par(s) = s C1 + s C2 / (1 + s R2 C2) + 1/R_leak ; Z = R_s + 1/Y_par
    ypar_num = np.polyadd(
        np.polyadd(np.polymul([C1, 0.0], [R2 * C2, 1.0]), [C2, 0.0]),
        np.array([R2 * C2, 1.0]) / R_leak,
    )
    ypar_den = np.array([R2 * C2, 1.0])
    # Y = 1/Z = ypar_num / (R_s ypar_num + ypar_den)
    y_den = np.polyadd(R_s * ypar_num, ypar_den)
    act = LinearActuator(ion="Na", n_parallel=2, n_series=1)
    r = act.step(voltage=1.5, duration=2.0, dt=1e-3)
    _, i, _ = signal.lsim((8 * ypar_num, y_den), np.full(r.time.size, 1.5), r.time)
    assert np.max(np.abs(r.current - i)) < 1e-6 * np.max(np.abs(i))
    # the first sample after the step draws v/R_s per film (chapter §8.2.2.1)
    assert r.current[0] == pytest.approx(8 * 1.5 / R_s, rel=1e-9)


def test_static_helpers_match_dc_gains():
    act = LinearActuator(ion="Na", n_parallel=4, n_series=3)
    k1 = P1_NUM[-1] / P1_DEN[-1]
    k2 = P2_NUM[-1] / P2_DEN[-1]
    assert act.blocked_force(2.5) == pytest.approx(-4 * k1 * 2.5, rel=1e-12)
    assert act.free_displacement(2.5) == pytest.approx(3 * k1 * k2 * 2.5, rel=1e-12)
    assert act.stiffness == pytest.approx(-(4 / 3) / k2, rel=1e-12)


# -- validation -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_parallel": 0}, "n_parallel"),
        ({"n_series": 0}, "n_series"),
        ({"n_parallel": 1.5}, "n_parallel"),
        ({"voltage_limit": 0.0}, "voltage_limit"),
        ({"voltage_limit": -1.0}, "voltage_limit"),
        ({"ion": "Xx"}, "unknown ion"),
    ],
)
def test_bad_array_parameters_are_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        LinearActuator(**kwargs)


def test_voltage_beyond_the_limit_is_refused_or_clipped():
    act = LinearActuator()
    with pytest.raises(ParameterError, match="voltage"):
        act.step(voltage=3.5, duration=0.1)
    r = act.step(voltage=3.5, duration=0.1, clip=True)
    assert np.all(r.voltage == 3.0)
    low = LinearActuator(voltage_limit=1.0)
    with pytest.raises(ParameterError, match="voltage"):
        low.step(voltage=1.5, duration=0.1)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"duration": 0.0}, "duration"),
        ({"duration": -1.0}, "duration"),
        ({"dt": 0.0}, "dt"),
        ({"dt": 2.0, "duration": 1.0}, "dt"),
    ],
)
def test_bad_step_timing_is_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        LinearActuator().step(**kwargs)


def test_bad_time_histories_are_refused():
    act = LinearActuator()
    with pytest.raises(DataError):
        act.simulate([0.0, 0.2, 0.1], 1.0)
    with pytest.raises(DataError):
        act.simulate([0.0, 0.1, 0.2], [1.0, np.nan, 1.0])
    with pytest.raises(DataError):
        act.simulate([0.0, 0.1, 0.2], [1.0, 1.0])
    with pytest.raises((DataError, ParameterError)):
        act.simulate([0.0, 0.1, 0.2], 1.0, initial_load=float("nan"))


def test_rise_time_on_coarse_records_interpolates_between_samples():
    # Linear ramps: the 10 % and 90 % crossings interpolate linearly, so on t = [0, 1, 2],
    # y = [0, 0.5, 1] they are 0.2 s and 1.8 s (rise 1.6 s); on two samples 0.1 s and 0.9 s.
    three = _response(np.array([0.0, 1.0, 2.0]), np.array([0.0, 0.5, 1.0])).summary()
    assert three["rise_time_s"] == pytest.approx(1.6, rel=1e-12)
    two = _response(np.array([0.0, 1.0]), np.array([0.0, 1.0])).summary()
    assert two["rise_time_s"] == pytest.approx(0.8, rel=1e-12)


def test_mean_power_over_a_record_shorter_than_one_second():
    # 0.5 s record, v = 1 V, i = 2 t: energy = ∫ 2t dt = 0.25 J, mean = 0.5 W.
    t = np.linspace(10.0, 10.5, 501)
    s = _response(t, np.zeros_like(t), current=2 * (t - 10.0), voltage=np.ones_like(t))
    assert s.summary()["mean_power_w"] == pytest.approx(0.5, rel=1e-12)
    # a single sample has no duration: its power is the mean
    one = _response(np.array([0.0]), np.zeros(1), current=np.array([0.3]), voltage=np.ones(1))
    assert one.summary()["mean_power_w"] == pytest.approx(0.3)


def test_a_biproper_p1_passes_its_feedthrough_to_force_and_displacement():
    # A user film with P1 = -1e-3 (s + 2)/(s + 1) has a direct term -1e-3 N/V: at the step
    # the force jumps to -n_p·(-1e-3)·v at once. Reference: scipy lsim of -n_p·P1.
    import control

    from ipmc.actuator import IonModel

    s = control.tf("s")
    film = IonModel.from_transfer_functions("biproper", -1e-3 * (s + 2) / (s + 1))
    act = LinearActuator(ion=film, n_parallel=2)
    r = act.step(voltage=1.0, duration=2.0, dt=1e-3)
    assert r.force[0] == pytest.approx(2e-3, rel=1e-12)
    _, f, _ = signal.lsim((2e-3 * np.array([1.0, 2.0]), [1.0, 1.0]), np.ones(r.time.size), r.time)
    assert np.max(np.abs(r.force - f)) < 1e-9
    # closed form: the step response of (s + 2)/(s + 1) is 2 - exp(-t)
    np.testing.assert_allclose(r.force, 2e-3 * (2 - np.exp(-r.time)), rtol=1e-9)


def test_repr_shows_the_parameters_not_the_derived_model():
    assert repr(LinearActuator(ion="Na", n_parallel=2)) == (
        "LinearActuator(ion='Na', n_parallel=2, n_series=1, voltage_limit=3.0, allow_extreme=False)"
    )


def test_a_step_that_would_store_too_many_samples_is_refused_up_front():
    # issue 14: actuator step --duration 1e9 asked for TiBs; 10 s at 1 ms is 10 001 samples.
    # A fixed record_every whose rows exceed max_samples is refused with the numbers (and the
    # smallest stride that fits: ceil(10 001 / 10 000) rows → every 2nd); None decimates.
    act = LinearActuator()
    with pytest.raises(
        ParameterError, match="10,001 steps.*10,001 samples > max_samples = 10,000.*≥ 2"
    ):
        act.step(voltage=1.0, duration=10.0, dt=1e-3, record_every=1, max_samples=10_000)
    assert act.step(voltage=1.0, duration=10.0, dt=1e-3, max_samples=10_001).time.size == 10_001
    auto = act.step(voltage=1.0, duration=10.0, dt=1e-3, max_samples=10_000)
    assert auto.record_every == 2 and auto.time.size == (10_001 - 1) // 2 + 1


def test_unit_counts_beyond_buildable_need_allow_extreme_and_say_so():
    # 10⁴ units of a 5.18 mm stroke are a 52 m actuator (MAX_UNITS); the hint names the way out
    with pytest.raises(ParameterError, match=r"\[1, 10000\].*allow_extreme=True"):
        LinearActuator(n_series=10_001)
    assert LinearActuator(n_series=10_001, allow_extreme=True).free_displacement(1.0) > 0
    with pytest.raises(ParameterError, match="must be an integer") as info:
        LinearActuator(n_parallel=1.5)
    assert "allow_extreme" not in str(info.value)  # a fraction is no "too many" case


def test_step_max_samples_two_is_the_smallest_record():
    # duration = dt gives the two samples t = 0 and t = dt: the smallest record allowed
    act = LinearActuator()
    r = act.step(voltage=1.0, duration=0.1, dt=0.1, max_samples=2)
    assert r.time.tolist() == pytest.approx([0.0, 0.1], abs=1e-15)
    with pytest.raises(ParameterError, match="max_samples"):
        act.step(voltage=1.0, duration=0.1, dt=0.1, max_samples=1)
