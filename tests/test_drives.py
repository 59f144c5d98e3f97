"""Shared drive vocabulary (``ipmc.drives``) and the shared RK4 step (``ipmc._rk4``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from ipmc._rk4 import make_rk4_step
from ipmc.drives import (
    Callable,
    Constant,
    JointFunction,
    Sine,
    SquareWave,
    Step,
    TravellingWave,
)
from ipmc.errors import DataError, ParameterError


@njit(cache=True)
def _oscillator(y, u, pack, dy):
    """Undamped oscillator ẍ = −ω² x + u (ω = pack[0])."""
    dy[0] = y[1]
    dy[1] = -(pack[0] ** 2) * y[0] + u


_step = make_rk4_step(_oscillator)


def _run(h: float, n: int) -> np.ndarray:
    y, k1, out, work = np.array([1.0, 0.0]), np.empty(2), np.empty(2), np.empty((4, 2))
    for _ in range(n):
        _oscillator(y, 0.0, (2.0,), k1)
        _step(y, k1, h, 0.0, 0.0, (2.0,), work, out)
        y[:] = out
    return y


def test_rk4_step_is_fourth_order():
    # Exact solution x = cos(ω t), v = −ω sin(ω t); the global error of classical RK4 is O(h⁴)
    # (Hairer, Nørsett & Wanner, Solving ODEs I, §II.3), so halving h divides it by ≈ 16.
    T = 1.0
    err = []
    for n in (20, 40, 80):
        y = _run(T / n, n)
        err.append(math.hypot(y[0] - math.cos(2.0 * T), y[1] + 2.0 * math.sin(2.0 * T)))
    ratios = [err[0] / err[1], err[1] / err[2]]
    assert all(14.0 < r < 18.0 for r in ratios), ratios


def test_rk4_step_input_stages():
    # ẋ = u with u = 1 on the first half-step and 3 at the midpoint and end: RK4 weights give
    # x(h) = h (1 + 2·3 + 2·3 + 3) / 6 = 16 h / 6 (the quadrature of the stage inputs).
    @njit
    def integrator(y, u, pack, dy):
        dy[0] = u

    step = make_rk4_step(integrator)
    out = np.empty(1)
    step(np.zeros(1), np.array([1.0]), 0.3, 3.0, 3.0, (), np.empty((4, 1)), out)
    assert abs(out[0] - 0.3 * 16.0 / 6.0) < 1e-15


# --------------------------------------------------------------------------- voltage laws

finite_t = st.floats(-1e3, 1e3, allow_nan=False)
amplitudes = st.floats(-3.0, 3.0, allow_nan=False)
periods = st.floats(1e-3, 1e3, allow_nan=False)
phases = st.floats(0.0, 0.999, allow_nan=False)


def _laws():
    return st.one_of(
        st.builds(
            SquareWave,
            amplitude=st.floats(-2.0, 2.0),
            period=periods,
            phase=phases,
            duty=st.floats(0.01, 0.99),
            bias=st.floats(-1.0, 1.0),
        ),
        st.builds(Sine, amplitude=st.floats(-2.0, 2.0), period=periods, phase=phases),
        st.builds(Constant, amplitude=amplitudes),
        st.builds(Step, amplitude=st.floats(-2.0, 2.0), delay=st.floats(0.0, 10.0)),
        st.just(Callable(np.cos, period=2 * math.pi)),
    )


@settings(max_examples=60, deadline=None)
@given(law=_laws(), t=st.lists(finite_t, min_size=1, max_size=20))
def test_voltage_vectorised_equals_scalar_loop(law, t):
    # The same law evaluated on an array and one time at a time: identical floats.
    v = law.voltage(np.asarray(t))
    loop = [law.voltage(x) for x in t]
    assert all(isinstance(x, float) for x in loop)
    assert v.shape == (len(t),)
    assert v.tolist() == loop
    assert law(np.asarray(t)).tolist() == loop  # law(t) is law.voltage(t)


@settings(max_examples=60, deadline=None)
@given(
    a=st.floats(0.1, 3.0),
    T=periods,
    phase=phases,
    duty=st.sampled_from([0.25, 0.5, 0.75]),
    n=st.sampled_from([8, 40, 400]),
)
def test_square_wave_mean_over_a_period(a, T, phase, duty, n):
    # Midpoint samples of one whole period: the fraction at the high level is exactly `duty`
    # (n·duty is an integer here), so the mean is A(2·duty − 1) — 0 for the symmetric wave.
    w = SquareWave(amplitude=a, period=T, phase=phase, duty=duty)
    t = (np.arange(n) + 0.5) / n * T
    # the samples at the two edges may round across them; skip the ones within 1e-9 cycle
    x = np.mod(t / T + phase, 1.0)
    far = (np.abs(x - duty) > 1e-9) & (np.abs(x) > 1e-9) & (np.abs(x - 1.0) > 1e-9)
    if far.all():
        assert w.voltage(t).mean() == pytest.approx(a * (2 * duty - 1), abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(a=st.floats(0.1, 3.0), T=periods, phase=phases)
def test_sine_mean_over_a_period_is_zero(a, T, phase):
    # Σ_k sin(2π(k/n + φ)) = 0 for n ≥ 2 equispaced samples of a whole period.
    t = np.arange(64) / 64 * T
    assert Sine(amplitude=a, period=T, phase=phase).voltage(t).mean() == pytest.approx(
        0.0, abs=1e-12
    )


@settings(max_examples=40, deadline=None)
@given(
    law=st.one_of(
        st.builds(SquareWave, amplitude=st.floats(0.5, 3.0), period=st.floats(0.1, 10.0)),
        st.builds(Sine, amplitude=st.floats(0.5, 3.0), period=st.floats(0.1, 10.0)),
    ),
    n=st.integers(1, 6),
    lag=st.floats(-1.0, 1.0),
    t=st.lists(st.floats(0.0, 100.0), min_size=1, max_size=10),
)
def test_travelling_wave_lag(law, n, lag, t):
    # Definition: joint j is the base law delayed by j·lag periods.
    w = TravellingWave(base=law, n_joints=n, lag=lag)
    ta = np.asarray(t)
    v = w.voltage(ta)
    assert v.shape == (ta.size, n)
    for j in range(n):
        np.testing.assert_array_equal(v[:, j], law.voltage(ta - (lag * law.period) * j))


def test_travelling_wave_chapter_quarter_period():
    # Chapter §8.5.1: 90° = a quarter period (0.5 s of 2 s) between the joints.
    w = TravellingWave.chapter()
    t = np.array([0.1, 0.6, 1.1, 1.6])
    v = w(t)
    np.testing.assert_array_equal(v[:, 0], [2.5, 2.5, -2.5, -2.5])
    np.testing.assert_array_equal(v[:, 1], [-2.5, 2.5, 2.5, -2.5])


def test_square_wave_matches_main_formulas():
    # The walker's law on main: c = (t/T + phase) mod 1, bias ± A by c < duty; the swimmer's:
    # A·sq(2π t/T − j·φ); doping's: A if (t/T mod 1) < 0.5. Written out here independently.
    t = np.linspace(-3.0, 7.0, 1001) + 1e-7
    w = SquareWave(amplitude=2.0, period=0.4, phase=0.3, duty=0.25, bias=0.5)
    c = np.mod(t / 0.4 + 0.3, 1.0)
    np.testing.assert_array_equal(w.voltage(t), 0.5 + np.where(c < 0.25, 2.0, -2.0))
    tw = TravellingWave(base=SquareWave(amplitude=2.5, period=2.0), n_joints=3, lag=0.25)
    x = 2 * math.pi * t[:, None] / 2.0 - np.arange(3)[None, :] * math.radians(90.0)
    np.testing.assert_array_equal(tw(t), np.where(np.mod(x, 2 * math.pi) < math.pi, 2.5, -2.5))


@pytest.mark.parametrize(
    "make, word",
    [
        (lambda: SquareWave(amplitude=3.5, period=1.0), "electrolysis"),
        (lambda: SquareWave(amplitude=2.5, period=1.0, bias=1.0), "electrolysis"),
        (lambda: SquareWave(amplitude=1.0, period=0.0), "period"),
        (lambda: SquareWave(amplitude=1.0, period=1.0, phase=1.0), "phase"),
        (lambda: SquareWave(amplitude=1.0, period=1.0, duty=0.0), "duty"),
        (lambda: Sine(amplitude=math.nan, period=1.0), "amplitude"),
        (lambda: Step(amplitude=1.0, delay=-1.0), "delay"),
        (lambda: Callable(3.0), "callable"),
        (lambda: TravellingWave(base=Constant(amplitude=1.0), lag=0.25), "periodic"),
        (lambda: TravellingWave(base=Constant(amplitude=1.0), n_joints=0, lag=0.0), "n_joints"),
        (lambda: TravellingWave(base=SquareWave(amplitude=1.0, period=1.0), lag=1.5), "lag"),
        (lambda: TravellingWave(base=np.sin), "base"),
    ],
)
def test_bad_laws(make, word):
    with pytest.raises(ParameterError, match=word):
        make()


def test_callable_law_checks_its_output():
    assert Callable(lambda t: 2.0).voltage([0.0, 1.0]).tolist() == [2.0, 2.0]  # broadcast
    with pytest.raises(DataError, match="shape"):
        Callable(lambda t: np.zeros(3)).voltage([0.0, 1.0])
    with pytest.raises(DataError, match="non-finite"):
        Callable(lambda t: t / 0.0).voltage([0.0])
    with pytest.raises(DataError, match="shape"):
        JointFunction(lambda t: np.zeros((t.size, 3)), n_joints=2).voltage([0.0])


def test_step_and_constant():
    # A step at delay d: bias before, bias + amplitude from d on (right-continuous).
    s = Step(amplitude=1.5, delay=2.0, bias=-0.5)
    assert s.voltage([1.999, 2.0, 5.0]).tolist() == [-0.5, 1.0, 1.0]
    assert s.period is None and Constant(amplitude=1.0).period is None


def test_lag_and_phase_are_one_convention():
    # A lag of one joint equals a phase of the base law: joint 1 of lag ℓ is the base law with
    # phase (−ℓ mod 1), both cycle fractions.
    base = SquareWave(amplitude=1.0, period=0.8)
    t = np.linspace(0, 4, 401) + 1e-6
    v1 = TravellingWave(base=base, lag=0.25).voltage(t)[:, 1]
    shifted = SquareWave(amplitude=1.0, period=0.8, phase=0.75)
    np.testing.assert_array_equal(v1, shifted.voltage(t))


# --------------------------------------------------------------------------- deprecated names


def test_swimmer_aliases_warn_and_equal_the_new_drives():
    from ipmc import swimmer

    t = np.linspace(0.0, 6.0, 601) + 1e-7
    with pytest.warns(DeprecationWarning, match="TravellingWave"):
        old = swimmer.SquareWave(amplitude=2.0, period=1.5, phase_deg=-45.0, n_joints=3)
    new = TravellingWave(base=SquareWave(amplitude=2.0, period=1.5), n_joints=3, lag=-0.125)
    assert old == new
    np.testing.assert_array_equal(old(t), new(t))
    with pytest.warns(DeprecationWarning, match="Sine"):
        old_s = swimmer.SineWave(amplitude=1.0, period=4.0, phase_deg=90.0)
    assert old_s == TravellingWave(base=Sine(amplitude=1.0, period=4.0), lag=0.25)
    with pytest.warns(DeprecationWarning, match="JointFunction"):
        old_c = swimmer.CallableDrive(lambda t: np.zeros((t.size, 2)), n_joints=2)
    assert isinstance(old_c, JointFunction)


def test_doping_drive_alias_warns_and_equals_exercise_drive():
    from ipmc.doping import Drive, ExerciseDrive, Segment, exercise_intensity

    with pytest.warns(DeprecationWarning, match="ExerciseDrive"):
        old = Drive(amplitude=2.0, period=0.5)
    new = ExerciseDrive(amplitude=2.0, period=0.5)
    t = np.linspace(0, 2, 201) + 1e-7
    np.testing.assert_array_equal(old.voltage(t), new.voltage(t))
    # doping on main: A where (t/T mod 1) < 0.5, else −A
    np.testing.assert_array_equal(new.voltage(t), np.where(np.mod(t / 0.5, 1.0) < 0.5, 2.0, -2.0))
    assert Segment(duration=1.0, drive=old).drive == new
    # the shared law is accepted as an exercise drive and gives the same intensity
    law = SquareWave(amplitude=2.0, period=0.5)
    assert exercise_intensity(law, "TEA") == exercise_intensity(new, "TEA")
    with pytest.raises(ParameterError, match="symmetric"):
        ExerciseDrive.from_law(SquareWave(amplitude=2.0, period=0.5, duty=0.3))


def test_walker_takes_the_shared_square_wave():
    from ipmc.walker import SquareWave as WalkerSquare
    from ipmc.walker.drives import as_drive

    shared = SquareWave(amplitude=2.5, period=0.44, phase=0.1)
    w = as_drive(shared)
    assert isinstance(w, WalkerSquare) and isinstance(w, SquareWave)
    assert w.encode()[1].tolist() == [0.44, 2.5, 0.5, 0.0, 0.1, 0.0]
    t = np.linspace(0, 2, 101)
    np.testing.assert_array_equal(w.voltage(t), shared.voltage(t))
    # any other shared law becomes a callable (t, state) -> V
    f = as_drive(Sine(amplitude=1.0, period=4.0))
    assert f(1.0, np.zeros(4)) == pytest.approx(1.0)


# --------------------------------------------------------------------------- storage limits


def test_actuator_step_refused_up_front():
    # issue 14: `actuator step --duration 1e9` asked for 1e12 samples; refused with numbers
    # (its compute time, max_steps; its storage, max_samples, with a fixed record_every).
    from ipmc.actuator import LinearActuator

    with pytest.raises(ParameterError, match=r"1e\+12 steps.*max_steps = 1,000,000,000"):
        LinearActuator().step(2.5, duration=1e9)
    r = LinearActuator().step(2.5, duration=1.0, dt=0.01, max_samples=101)
    assert r.time.size == 101
    with pytest.raises(ParameterError, match="max_samples = 100"):
        LinearActuator().step(2.5, duration=1.0, dt=0.01, record_every=1, max_samples=100)
