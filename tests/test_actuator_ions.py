"""Counterion models and the mixing rule, against evaluations written from design.md §3.

The references evaluate the printed Eq. (8.1) coefficients with numpy.polyval and build the
design.md §3 formulas directly (time stretch, decay-free branch, mixing rules, circuit laws),
so they share no code with ``ipmc.actuator.ions``.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources

import control
import numpy as np
import pytest

from ipmc.actuator import IonModel, get_ion, mix
from ipmc.actuator.ions import (
    FilmCircuit,
    available_ions,
    provenance_table,
    register_ion,
    unregister_ion,
)
from ipmc.errors import ParameterError

P1_NUM = [-1.50e-3, -1.09e-2, -3.93e-2]  # Eq. (8.1), chapter
P1_DEN = [1.0, 6.13, 32.3, 71.2]
K0 = P1_NUM[-1] / P1_DEN[-1]  # P1_Na(0) = -5.52e-4 N/V
TAU0 = 0.26  # design.md §3: τ0 ≈ 0.26 s
W = np.logspace(-2, 2, 41)  # rad/s


def p1_na(s):
    return np.polyval(P1_NUM, s) / np.polyval(P1_DEN, s)


def p1_design(s, a, g, beta, tau0=TAU0):
    """design.md §3: P1_X(s) = g[(1-β) P1_Na(a s) + β P1_Na(0)/(a τ0 s + 1)]."""
    return g * ((1 - beta) * p1_na(a * s) + beta * K0 / (a * tau0 * s + 1))


def freq(model: IonModel, s):
    return np.polyval(model.p1_num, s) / np.polyval(model.p1_den, s)


@pytest.fixture
def user_ions():
    made = [
        IonModel.from_parameters("tX", time_scale=1.0, gain=0.5, decay_free_fraction=0.0),
        IonModel.from_parameters("tY", time_scale=1.0, gain=2.0, decay_free_fraction=0.0),
        IonModel.from_parameters("tZ", time_scale=4.0, gain=1.3, decay_free_fraction=0.4),
    ]
    for m in made:
        register_ion(m, overwrite=True)
    yield made
    for m in made:
        unregister_ion(m.name)


@pytest.mark.parametrize(
    ("a", "g", "beta"),
    [(1.0, 1.0, 0.0), (3.0, 1.0, 0.0), (2.0, 0.9, 0.0), (8.0, 1.0, 1.0), (3.0, 1.7, 0.35)],
)
def test_from_parameters_is_the_design_formula(a, g, beta):
    m = IonModel.from_parameters("p", time_scale=a, gain=g, decay_free_fraction=beta)
    s = 1j * W
    np.testing.assert_allclose(freq(m, s), p1_design(s, a, g, beta), rtol=1e-10)
    # DC gain g·P1_Na(0) whatever a and β (both branches have gain P1_Na(0))
    assert freq(m, 0.0) == pytest.approx(g * K0, rel=1e-12)


def test_builtin_ions_follow_their_data_file():
    data = tomllib.loads(
        resources.files("ipmc.actuator").joinpath("data/ions.toml").read_text("utf-8")
    )
    s = 1j * W
    for name, spec in data["ion"].items():
        a, g, beta = (
            float(spec[k]["value"]) for k in ("time_scale", "gain", "decay_free_fraction")
        )
        np.testing.assert_allclose(freq(get_ion(name), s), p1_design(s, a, g, beta), rtol=1e-9)
    # Na+ is Eq. (8.1) verbatim
    np.testing.assert_allclose(get_ion("Na").p1_num, P1_NUM)
    np.testing.assert_allclose(get_ion("Na").p1_den, P1_DEN)


def test_mixed_gain_is_the_fraction_weighted_sum(user_ions):
    # design.md §3: gains mix linearly; with a = 1, β = 0 for both, P1_mix = (Σ x g) P1_Na.
    m = mix({"tX": 0.3, "tY": 0.7})
    g = 0.3 * 0.5 + 0.7 * 2.0
    assert m.gain == pytest.approx(g, rel=1e-14)
    np.testing.assert_allclose(freq(m, 1j * W), g * p1_na(1j * W), rtol=1e-10)


def test_mixed_time_scale_is_log_linear_and_beta_linear(user_ions):
    m = mix({"tX": 0.25, "tZ": 0.75})
    a = math.exp(0.25 * math.log(1.0) + 0.75 * math.log(4.0))
    g = 0.25 * 0.5 + 0.75 * 1.3
    beta = 0.75 * 0.4
    assert m.time_scale == pytest.approx(a, rel=1e-14)
    assert m.decay_free_fraction == pytest.approx(beta, rel=1e-14)
    np.testing.assert_allclose(freq(m, 1j * W), p1_design(1j * W, a, g, beta), rtol=1e-10)
    assert dict(m.composition) == {"tX": 0.25, "tZ": 0.75}


def test_mixed_circuit_adds_conductances_and_averages_capacitances():
    na, tea = get_ion("Na").circuit, get_ion("TEA").circuit
    m = mix({"Na": 0.4, "TEA": 0.6}).circuit
    for attr in ("R_s", "R2", "R_leak"):
        expected = 1.0 / (0.4 / getattr(na, attr) + 0.6 / getattr(tea, attr))
        assert getattr(m, attr) == pytest.approx(expected, rel=1e-14)
    for attr in ("C1", "C2"):
        assert getattr(m, attr) == pytest.approx(
            0.4 * getattr(na, attr) + 0.6 * getattr(tea, attr), rel=1e-14
        )


def test_transfer_function_models_mix_as_the_weighted_parallel_sum():
    s = control.tf("s")
    a = IonModel.from_transfer_functions("tfA", -1e-3 / (s + 2))
    b = IonModel.from_transfer_functions("tfB", -4e-3 / (s**2 + 3 * s + 5))
    for m in (a, b):
        register_ion(m, overwrite=True)
    try:
        m = mix({"tfA": 0.2, "tfB": 0.8})
        jw = 1j * W
        expected = 0.2 * (-1e-3 / (jw + 2)) + 0.8 * (-4e-3 / (jw**2 + 3 * jw + 5))
        np.testing.assert_allclose(freq(m, jw), expected, rtol=1e-10)
        assert not m.parametric
    finally:
        unregister_ion("tfA")
        unregister_ion("tfB")


def test_mixing_different_mechanics_is_refused():
    s = control.tf("s")
    a = IonModel.from_transfer_functions("mA", -1e-3 / (s + 2))
    b = IonModel.from_transfer_functions("mB", -1e-3 / (s + 2), -2.0 / (s**2 + s + 1))
    for m in (a, b):
        register_ion(m, overwrite=True)
    try:
        with pytest.raises(ParameterError, match="P2"):
            mix({"mA": 0.5, "mB": 0.5})
    finally:
        unregister_ion("mA")
        unregister_ion("mB")


def test_single_ion_at_fraction_one_and_zero_fractions_dropped():
    assert mix({"Cs": 1.0}) is get_ion("Cs")
    assert mix({"Cs": 1.0, "Na": 0.0}) is get_ion("Cs")


def test_composition_defaults_to_the_model_itself_and_keeps_an_explicit_one():
    m = IonModel(name="q", p1_num=(1.0,), p1_den=(1.0, 1.0))
    assert m.composition == (("q", 1.0),)
    assert m.label == "q"
    explicit = IonModel(
        name="q2", p1_num=(1.0,), p1_den=(1.0, 1.0), composition=(("Na", 0.5), ("Cs", 0.5))
    )
    assert explicit.composition == (("Na", 0.5), ("Cs", 0.5))
    assert get_ion({"Na": 0.5, "Cs": 0.5}).composition == (("Na", 0.5), ("Cs", 0.5))


def test_film_circuit_admittance_matches_circuit_laws():
    c = FilmCircuit(R_s=15.0, C1=1e-3, R2=100.0, C2=3e-3, R_leak=500.0)
    num, den = c.admittance_coeffs
    for s in 1j * W:
        ypar = s * c.C1 + 1.0 / (c.R2 + 1.0 / (s * c.C2)) + 1.0 / c.R_leak
        expected = 1.0 / (c.R_s + 1.0 / ypar)
        assert np.polyval(num, s) / np.polyval(den, s) == pytest.approx(expected, rel=1e-12)
    assert c.dc_conductance == pytest.approx(1 / 515.0, rel=1e-15)
    k = c.scaled(2.5)
    assert (k.R_s, k.R2, k.R_leak, k.C1, k.C2) == (37.5, 250.0, 1250.0, 1e-3, 3e-3)


def test_resistance_scale_scales_every_resistor():
    m = IonModel.from_parameters(
        "rs", time_scale=1.0, gain=1.0, decay_free_fraction=0.0, resistance_scale=3.0
    )
    na = get_ion("Na").circuit
    assert (m.circuit.R_s, m.circuit.R2, m.circuit.R_leak) == pytest.approx(
        (3 * na.R_s, 3 * na.R2, 3 * na.R_leak)
    )
    assert (m.circuit.C1, m.circuit.C2) == (na.C1, na.C2)


def test_registry_round_trip_and_refusals():
    m = IonModel.from_parameters("tK", time_scale=1.5, gain=1.0, decay_free_fraction=0.0)
    register_ion(m, overwrite=True)
    try:
        assert get_ion("tK") is m
        assert "tK" in available_ions()
        assert available_ions()[:3] == ["Na", "Cs", "TEA"]
        with pytest.raises(ParameterError, match="registered already"):
            register_ion(m)
    finally:
        unregister_ion("tK")
    assert "tK" not in available_ions()
    with pytest.raises(ParameterError, match="not a registered"):
        unregister_ion("tK")
    with pytest.raises(ParameterError, match="built-in"):
        register_ion(IonModel.from_parameters("Na", time_scale=1, gain=1, decay_free_fraction=0))
    with pytest.raises(ParameterError, match="IonModel"):
        register_ion("Na")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"name": ""}, "name"),
        ({"name": "   "}, "name"),
        ({"p1_num": (float("nan"),)}, "p1_num"),
        ({"p1_num": ()}, "p1_num"),
        ({"p1_den": (0.0, 1.0)}, "p1_den"),
        ({"p2_den": (0.0, 1.0, 1.0)}, "p2_den"),
        ({"p1_num": (1.0, 1.0, 1.0)}, "proper"),
        ({"p2_num": (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)}, "proper"),
        ({"tau0": 0.0}, "tau0"),
    ],
)
def test_bad_ion_models_are_refused(kwargs, match):
    base = {"name": "bad", "p1_num": (1.0,), "p1_den": (1.0, 1.0)}
    with pytest.raises(ParameterError, match=match):
        IonModel(**{**base, **kwargs})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"time_scale": 0.0}, "time_scale"),
        ({"gain": -1.0}, "gain"),
        ({"decay_free_fraction": 1.5}, "decay_free_fraction"),
        ({"decay_free_fraction": -0.1}, "decay_free_fraction"),
        ({"tau0": 0.0}, "tau0"),
        ({"resistance_scale": 0.0}, "resistance_scale"),
    ],
)
def test_bad_design_parameters_are_refused(kwargs, match):
    base = {"time_scale": 1.0, "gain": 1.0, "decay_free_fraction": 0.0}
    with pytest.raises(ParameterError, match=match):
        IonModel.from_parameters("bad", **{**base, **kwargs})


@pytest.mark.parametrize(
    "value",
    [
        12,
        None,
        ["Na"],
        control.tf([1.0], [1.0, 1.0], 0.1),
        control.tf([[[1.0]], [[1.0]]], [[[1.0, 1.0]], [[1.0, 2.0]]]),
    ],
)
def test_transfer_functions_must_be_continuous_siso(value):
    with pytest.raises(ParameterError, match="P1 must be a continuous-time SISO"):
        IonModel.from_transfer_functions("bad", value)


@pytest.mark.parametrize(
    ("fractions", "match"),
    [
        ({}, "at least one"),
        ({"Na": 0.5, "Cs": 0.4}, "sum to 1"),
        ({"Na": 1.2, "Cs": -0.2}, "fractions"),
        ({"Na": 0.5, "Xx": 0.5}, "unknown ion"),
        ([("Na", 1.0)], "dict"),
    ],
)
def test_bad_compositions_are_refused(fractions, match):
    with pytest.raises(ParameterError, match=match):
        mix(fractions)


def test_get_ion_resolves_names_models_and_compositions():
    na = get_ion("Na")
    assert get_ion(na) is na
    assert get_ion({"Na": 1.0}) is na
    with pytest.raises(ParameterError, match="unknown ion 'Xx'; known ions: 'Na', 'Cs', 'TEA'"):
        get_ion("Xx")
    with pytest.raises(ParameterError, match="ion must be"):
        get_ion(3.0)  # type: ignore[arg-type]


def test_provenance_table_has_a_row_per_data_entry():
    data = tomllib.loads(
        resources.files("ipmc.actuator").joinpath("data/ions.toml").read_text("utf-8")
    )
    n = len(data["reference"]) + len(data["circuit"])
    n += sum(1 for spec in data["ion"].values() for v in spec.values() if isinstance(v, dict))
    rows = provenance_table()
    assert len(rows) == n
    assert all(r["provenance"] for r in rows)
    assert {r["group"] for r in rows} >= {"reference", "circuit (Na+ film)", "Na", "Cs", "TEA"}


@pytest.mark.parametrize("attr", ["R_s", "C1", "R2", "C2", "R_leak"])
def test_film_circuit_elements_must_be_positive(attr):
    good = {"R_s": 15.0, "C1": 1e-3, "R2": 100.0, "C2": 3e-3, "R_leak": 500.0}
    # C1 may be 0 (no fast branch, issue 19); every element must be ≥ 0, the others > 0
    with pytest.raises(ParameterError, match=f"FilmCircuit.{attr}"):
        FilmCircuit(**{**good, attr: -1e-3 if attr == "C1" else 0.0})


def test_film_circuit_without_fast_branch_is_the_c1_to_zero_limit():
    # C1 = 0: Y(s) = 1 / (R_s + [R_leak ∥ (R2 + 1/(s C2))]), first order (hand-derived)
    c = FilmCircuit(R_s=15.0, C1=0.0, R2=100.0, C2=3e-3, R_leak=500.0)
    num, den = c.admittance_coeffs
    assert len(num) == len(den) == 2
    for s in (0.1j, 3.0j, 100.0j):
        zb = c.R2 + 1.0 / (s * c.C2)
        y = 1.0 / (c.R_s + 1.0 / (1.0 / c.R_leak + 1.0 / zb))
        assert np.polyval(num, s) / np.polyval(den, s) == pytest.approx(y, rel=1e-12)
    tiny = FilmCircuit(R_s=15.0, C1=1e-12, R2=100.0, C2=3e-3, R_leak=500.0)
    n2, d2 = tiny.admittance_coeffs
    assert np.polyval(n2, 3j) / np.polyval(d2, 3j) == pytest.approx(
        np.polyval(num, 3j) / np.polyval(den, 3j), rel=1e-8
    )


def test_biproper_models_are_accepted():
    # proper includes biproper (equal degrees): a direct feedthrough is physical for a film.
    m = IonModel(name="bp", p1_num=(1.0, 2.0), p1_den=(1.0, 1.0))
    assert freq(m, 0.0) == 2.0
    m2 = IonModel(
        name="bp2", p1_num=(1.0,), p1_den=(1.0, 1.0), p2_num=(1.0, 1.0), p2_den=(1.0, 3.0)
    )
    assert m2.p2_num == (1.0, 1.0)


def test_fractions_given_as_text_are_refused_in_one_line():
    # issue 14: mix({"Na": "0.5", ...}) raised a raw TypeError
    with pytest.raises(ParameterError, match=r"fractions\['Na'\] must be a number.*'0.5'"):
        mix({"Na": "0.5", "Cs": "0.5"})


# -- mutation survivors of ions.py (seed 0, n 40): each pins one documented behaviour ------------


def _p1(m, s):
    """P1 of an ion model at the Laplace points ``s``."""
    return np.polyval(m.p1_num, s) / np.polyval(m.p1_den, s)


def test_time_stretch_of_two_is_a_stretch_not_the_sodium_shortcut():
    # design.md §3: P1_X(s) = P1_Na(a s) for g = 1, β = 0; a = 2 exactly must not fall into
    # the a = 1 shortcut that returns Eq. (8.1) itself
    na = get_ion("Na")
    x = IonModel.from_parameters("x2", time_scale=2.0, gain=1.0, decay_free_fraction=0.0)
    s = 1j * np.array([0.3, 1.0, 5.0])

    np.testing.assert_allclose(_p1(x, s), _p1(na, 2.0 * s), rtol=1e-9)
    assert np.max(np.abs(_p1(x, s) - _p1(na, s))) > 1e-5


def test_from_physics_refuses_anything_but_film_physics():
    with pytest.raises(ParameterError, match="from_physics needs a FilmPhysics, got str"):
        IonModel.from_physics("Na")


def test_transfer_functions_with_an_unspecified_timebase_are_refused():
    # dt = None is "unspecified", not continuous time: refused like a discrete system
    tf = control.tf([-1e-3], [1.0, 3.0], None)
    with pytest.raises(ParameterError, match="continuous-time SISO"):
        IonModel.from_transfer_functions("u", tf)


def test_a_path_object_is_accepted_wherever_a_name_is(tmp_path):
    import pathlib

    p = get_ion("Cs").to_file(tmp_path / "cs.toml")
    assert get_ion(pathlib.Path(p)) == get_ion(str(p)) == get_ion("Cs")


def test_transfer_function_coefficients_are_normalised_to_a_monic_denominator():
    # the same system written with a leading coefficient 2: the same (monic) coefficients
    a = IonModel.from_transfer_functions(
        "a", control.tf([-1e-3], [1.0, 3.0]), control.tf([-2e-3, 0.0], [1.0, 4.0])
    )
    b = IonModel.from_transfer_functions(
        "b", control.tf([-2e-3], [2.0, 6.0]), control.tf([-6e-3, 0.0], [3.0, 12.0])
    )
    assert (a.p1_num, a.p1_den, a.p2_num, a.p2_den) == (b.p1_num, b.p1_den, b.p2_num, b.p2_den)
    assert a.p1_den[0] == 1.0 and a.p1_num == (-1e-3,)


def test_a_gain_of_two_scales_sodium_and_is_not_the_sodium_shortcut():
    # design.md §3: P1_X = g·P1_Na for a = 1, β = 0; g = 2 exactly must not return Eq. (8.1)
    na = get_ion("Na")
    x = IonModel.from_parameters("g2", time_scale=1.0, gain=2.0, decay_free_fraction=0.0)
    s = 1j * np.array([0.3, 1.0, 5.0])

    np.testing.assert_allclose(_p1(x, s), 2.0 * _p1(na, s), rtol=1e-9)
