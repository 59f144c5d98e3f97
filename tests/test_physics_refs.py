"""Fast independent references for the physics route (issue 19; mutation testing, issue 20).

Each test checks a number of ``ipmc.actuator.physics`` against a published value, an analytic
limit or a conservation law, with the source in a comment. They run in well under a second
each, so the mutation runs of params.py, chen_tan.py and pnp.py can afford them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ipmc import ParameterError
from ipmc.actuator.physics import (
    FilmPhysics,
    film_admittance,
    polymer_admittance_area,
    polymer_moment_area,
    unit_admittance,
    unit_p1,
    vector_fit,
)
from ipmc.actuator.physics.params import (
    FARADAY_C_MOL,
    GAS_CONSTANT_J_MOL_K,
    hindered_diffusivity,
    physics_provenance,
    renkin_hindrance,
    stokes_radius_m,
)

NA = FilmPhysics.for_ion("Na")
BOLTZMANN_J_K = 1.380649e-23  # CODATA 2018 (exact)
ELEMENTARY_CHARGE_C = 1.602176634e-19  # CODATA 2018 (exact)


# --- params.py -------------------------------------------------------------------------------


@pytest.mark.parametrize(("d_aq", "radius_angstrom"), [(1.334e-9, 1.84), (2.056e-9, 1.19)])
def test_stokes_radius_matches_robinson_stokes(d_aq, radius_angstrom):
    # Robinson & Stokes, Electrolyte Solutions (2nd ed.), Stokes radii at 25 °C:
    # Na+ 1.84 Å, Cs+ 1.19 Å (from the same limiting conductivities as physics.toml)
    assert stokes_radius_m(d_aq) == pytest.approx(radius_angstrom * 1e-10, rel=0.01)


def test_renkin_hindrance_published_polynomial_and_its_limits():
    # Renkin (1954), J. Gen. Physiol. 38, 225: H = (1-λ)²(1 - 2.104λ + 2.09λ³ - 0.95λ⁵),
    # evaluated by hand at λ = 0.6: 0.16 × (1 - 1.2624 + 0.45144 - 0.073872) = 0.01842688
    assert renkin_hindrance(0.6) == pytest.approx(0.01842688, rel=1e-9)
    assert renkin_hindrance(0.0) == 1.0  # a point ion is not hindered
    # small-λ slope dH/dλ(0) = -2 - 2.104 = -4.104
    eps = 1e-6
    assert (renkin_hindrance(eps) - 1.0) / eps == pytest.approx(-4.104, rel=1e-4)
    for bad in (1.0, 1.5, -0.1):  # an ion as large as the channel (or larger) cannot enter
        with pytest.raises(ParameterError, match="radius ratio"):
            renkin_hindrance(bad)


def test_hindered_diffusivity_of_the_reference_ion_is_its_membrane_value():
    # identity: the reference ion itself gets back the measured membrane diffusivity
    d = hindered_diffusivity(2.056e-9, 2.056e-9, 2.6e-11, 5e-10)
    assert d == pytest.approx(2.6e-11, rel=1e-12)
    # and a larger ion (lower aqueous D) is hindered more than in proportion to D_aq
    d_big = hindered_diffusivity(1.028e-9, 2.056e-9, 2.6e-11, 5e-10)
    assert d_big < 0.5 * 2.6e-11


def test_derived_film_quantities_from_their_definitions():
    # thermal voltage kT/e (CODATA constants, independent of R and F)
    assert NA.thermal_voltage_v == pytest.approx(
        BOLTZMANN_J_K * NA.temperature_k / ELEMENTARY_CHARGE_C, rel=1e-8
    )
    # Debye length with kT/e and the anion charge density e N_A C⁻ (Porfiri 2008, Eq. 9)
    rho = ELEMENTARY_CHARGE_C * 6.02214076e23 * NA.anion_concentration_mol_m3
    lam = math.sqrt(NA.permittivity_f_m * BOLTZMANN_J_K * NA.temperature_k / ELEMENTARY_CHARGE_C)
    assert NA.debye_length_m == pytest.approx(lam / math.sqrt(rho), rel=1e-8)
    # Nernst–Einstein conductivity σ = F² D C⁻/(RT) and K = D/λ² (Chen & Tan 2008)
    sigma = (
        FARADAY_C_MOL**2
        * NA.diffusivity_m2_s
        * NA.anion_concentration_mol_m3
        / (GAS_CONSTANT_J_MOL_K * NA.temperature_k)
    )
    assert NA.conductivity_s_m == pytest.approx(sigma, rel=1e-10)
    assert NA.rate_k_1_s == pytest.approx(NA.diffusivity_m2_s / NA.debye_length_m**2, rel=1e-12)
    assert NA.area_m2 == pytest.approx(NA.length_m * NA.width_m, rel=1e-15)
    # swelling share of the hydration water, by hand for Na+ (r = 1.02 Å, n_h = 4.5):
    # V_ion = 4/3 π r³ N_A = 2.6770e-6 m³/mol, V_w = 4.5 × 1.807e-5 = 8.1315e-5 m³/mol
    assert NA.swelling_water_fraction == pytest.approx(8.1315e-5 / (8.1315e-5 + 2.6770e-6), 1e-4)
    assert FilmPhysics.for_ion("TEA").swelling_water_fraction == 0.0  # no hydration water
    s = NA.summary()
    assert s["debye_length_m"] == NA.debye_length_m and s["label"] == "Na+"
    assert "provenance" not in s and s["films_per_unit"] == 4


def test_labels_and_overrides():
    assert NA.label == "Na+"  # from physics.toml
    bare = NA.with_(label="")
    assert bare.label == "Na"  # an empty label falls back to the name
    thick = FilmPhysics.for_ion("Na", thickness_m=2e-4)
    assert thick.thickness_m == 2e-4 and thick.diffusivity_m2_s == NA.diffusivity_m2_s
    with pytest.raises(ParameterError, match="no parameter"):
        NA.with_(viscosity=1.0)


@pytest.mark.parametrize(
    ("field", "value", "ok"),
    [
        ("contact_resistance_ohm", 0.0, True),  # an ideal clamp is allowed
        ("hydration_number", 0.0, True),
        ("contact_resistance_ohm", -1.0, False),
        ("water_relaxation_fraction", 1.0, True),
        ("water_relaxation_fraction", 1.01, False),
        ("water_relaxation_fraction", -0.01, False),
        ("temperature_k", 0.0, False),
        ("permittivity_f_m", -1e-3, False),
    ],
)
def test_parameter_ranges(field, value, ok):
    if ok:
        assert getattr(NA.with_(**{field: value}), field) == value
    else:
        with pytest.raises(ParameterError, match=field):
            NA.with_(**{field: value})


def test_unit_is_four_films_in_parallel():
    # chapter §8.2.1: one elementary unit is four films driven in parallel
    s = 2j * np.pi * np.array([0.01, 1.0, 100.0])
    assert np.allclose(unit_admittance(NA, s), 4 * film_admittance(NA, s), rtol=1e-14)
    two = NA.with_(films_per_unit=2)
    assert np.allclose(unit_admittance(two, s), 2 * film_admittance(NA, s), rtol=1e-14)


def test_provenance_covers_every_tabulated_number():
    rows = physics_provenance()
    ions = {r["group"] for r in rows} - {"film"}
    assert ions == {"Na", "Cs", "TEA"}
    kinds = ("literature", "estimate", "chapter", "fitted")
    assert all(r["provenance"].startswith(kinds) for r in rows)
    # 4 ion parameters per ion (D, radius, hydration, aqueous D)
    assert sum(r["group"] == "Cs" for r in rows) == 4


# --- chen_tan.py -----------------------------------------------------------------------------


def test_complex_tanh_and_sech_agree_with_numpy_and_do_not_overflow():
    from ipmc.actuator.physics.chen_tan import _sech, _tanh

    z = np.array([0.3 + 0.2j, -1.5 + 4.0j, 5.0 - 1.0j, -19.0 + 0.5j])
    assert np.allclose(_tanh(z), np.tanh(z), rtol=1e-14, atol=0)
    assert np.allclose(_sech(z), 1 / np.cosh(z), rtol=1e-12, atol=0)
    # beyond |Re z| = 20, tanh is ±1 to double precision and sech underflows to 0
    big = np.array([25.0 + 3.0j, -25.0 - 3.0j, 1e4 + 0j, -800.0 + 0j])
    assert np.array_equal(_tanh(big), np.array([1, -1, 1, -1], complex))
    assert np.all(np.isfinite(_sech(big))) and np.max(np.abs(_sech(big))) < 1e-10


def test_unit_p1_uniform_moment_limit_of_a_perfect_electrode():
    # R_sheet → 0: the polymer sees V_f everywhere; a cantilever under a uniform moment M has
    # the blocked tip force F = (3/L³) ∫₀ᴸ (L - z) M dz = 1.5 M / L (Euler–Bernoulli)
    p = NA.with_(sheet_resistance_ohm=1e-9)
    s = 2j * np.pi * np.array([0.05, 2.0, 40.0])
    y_poly = p.width_m * (polymer_admittance_area(p, s) + 1 / p.through_resistance_ohm_m2)
    vf = 1 / (1 + p.contact_resistance_ohm * y_poly * p.length_m)
    moment = p.width_m * polymer_moment_area(p, s) * vf
    ref = -p.force_per_moment_factor * 1.5 * moment / p.length_m
    assert np.allclose(unit_p1(p, s, relaxation=False), ref, rtol=1e-6)
    # the film admittance of the same limit: the polymer + leak behind the contact resistance
    y_ref = y_poly * p.length_m / (1 + p.contact_resistance_ohm * y_poly * p.length_m)
    assert np.allclose(film_admittance(p, s), y_ref, rtol=1e-6)


def test_back_relaxation_factor_of_the_hydration_water():
    # Nemat-Nasser & Wu (2003) factor 1 - φ f_r/(τ_w s + 1): at DC 1 - φ f_r, at high
    # frequency 1 (the water has no time to move)
    s = np.array([1e-7j, 2j * np.pi * 0.3, 1e7j])
    ratio = unit_p1(NA, s) / unit_p1(NA, s, relaxation=False)
    phi = NA.swelling_water_fraction * NA.water_relaxation_fraction
    assert ratio == pytest.approx(1 - phi / (NA.water_relaxation_time_s * s + 1), rel=1e-12)
    assert ratio[0].real == pytest.approx(1 - phi, rel=1e-6)
    assert abs(ratio[-1] - 1) < 1e-5
    assert unit_p1(NA, 1e-7j)[0].real < 0  # chapter sign: the unit contracts


def test_polymer_admittance_is_blocking_and_moment_dc_is_finite():
    # blocking electrodes: no DC current through the polymer, Y_a(s) ~ s C_dl as s → 0
    for s in (1e-6j, 1e-8j):
        y = polymer_admittance_area(NA, s)[0]
        assert abs(y / s - NA.permittivity_f_m / (2 * NA.debye_length_m)) < 1e-3 * abs(y / s)
    # DC moment (Chen & Tan Eq. 16 at s = 0): α₀ κ_e (h - λ tanh(h/λ)) / (λ tanh(h/λ))
    h, lam = NA.thickness_m / 2, NA.debye_length_m
    ref = NA.coupling_v * NA.permittivity_f_m * (h - lam * math.tanh(h / lam))
    ref /= lam * math.tanh(h / lam)
    assert polymer_moment_area(NA, 1e-9j)[0].real == pytest.approx(ref, rel=1e-6)


def test_rational_model_coefficients_from_poles_and_residues():
    from ipmc.actuator.physics import RationalModel

    # 1/(s+1) - 1/(s+2) = 1/((s+1)(s+2)) = 1/(s² + 3s + 2)
    m = RationalModel(np.array([-1.0 + 0j, -2.0 + 0j]), np.array([1.0 + 0j, -1.0 + 0j]), 0.0, 0.0)
    num, den = m.coeffs()
    assert num == pytest.approx((1.0,), abs=1e-12) and den == pytest.approx((1.0, 3.0, 2.0))
    assert m.order == 2
    # a conjugate pair plus a direct term: 0.5 + (1+2j)/(s+1-3j) + (1-2j)/(s+1+3j)
    #   = 0.5 + (2s + 2 - 12)/(s² + 2s + 10) → num 0.5 s² + 3 s - 5
    c = RationalModel(np.array([-1 + 3j, -1 - 3j]), np.array([1 + 2j, 1 - 2j]), 0.5, 0.0)
    num, den = c.coeffs()
    assert num == pytest.approx((0.5, 3.0, -5.0)) and den == pytest.approx((1.0, 2.0, 10.0))
    s = np.array([0.7j, 3.0 + 1.0j])
    assert c(s) == pytest.approx(np.polyval(num, s) / np.polyval(den, s), rel=1e-12)


def test_vector_fit_with_complex_poles_and_custom_weights():
    poles = np.array([-0.5 + 8j, -0.5 - 8j, -40.0])
    res = np.array([3 - 1j, 3 + 1j, 20.0])
    s = 2j * np.pi * np.logspace(-2, 2, 150)
    f = np.sum(res / (s[:, None] - poles), 1)
    m = vector_fit(s, f, 3, weight=np.ones(s.size))
    assert m.max_rel_error < 1e-8
    assert np.sort_complex(m.poles) == pytest.approx(np.sort_complex(poles), rel=1e-7)
    assert abs(m.d) < 1e-8
    # no relocation: the starting poles stay (log-spaced real, one per decade of the band)
    m0 = vector_fit(s, f, 3, iterations=0)
    wmin, wmax = abs(s.imag).min(), abs(s.imag).max()
    assert m0.poles.real == pytest.approx(-np.logspace(np.log10(wmin), np.log10(wmax), 3))
    with pytest.raises(ParameterError, match="order"):
        vector_fit(s, f, 0)


def test_reduce_finds_the_true_order_and_refuses_when_it_cannot():
    from ipmc.actuator.physics import reduce
    from ipmc.errors import ConvergenceError

    def h(s):
        return 5.0 / ((s + 1.0) * (s + 50.0))  # exactly second order

    m = reduce(h, tol=1e-6, max_order=5)
    assert m.order == 2 and m.max_rel_error < 1e-6
    assert np.sort(m.poles.real) == pytest.approx([-50.0, -1.0], rel=1e-6)
    with pytest.raises(ConvergenceError, match="order 1"):
        reduce(h, tol=1e-6, max_order=1)
    with pytest.raises(ParameterError, match="tol"):
        reduce(h, tol=0.0)


def test_talbot_step_of_a_first_order_lag_and_its_bad_input():
    from ipmc.actuator.physics import talbot_step

    t = np.array([0.05, 1.0, 4.0])
    # step response of 2/(s + 2): 1 - e^{-2t}
    assert talbot_step(lambda s: 2.0 / (s + 2.0), t) == pytest.approx(1 - np.exp(-2 * t), 1e-8)
    assert talbot_step(lambda s: 2.0 / (s + 2.0), 1.0, terms=64) == pytest.approx(
        1 - math.exp(-2.0), rel=1e-7
    )
    with pytest.raises(ParameterError, match="times > 0"):
        talbot_step(lambda s: 1 / (s + 1), np.array([0.0, 1.0]))
    with pytest.raises(ParameterError, match="terms"):
        talbot_step(lambda s: 1 / (s + 1), 1.0, terms=3)


def test_chen_tan_ok_refuses_a_debye_length_comparable_to_the_thickness():
    from ipmc.actuator.physics.chen_tan import chen_tan_ok

    chen_tan_ok(NA)  # λ_D ≈ nm against a ~0.2 mm film
    # λ_D ∝ 1/sqrt(C⁻): choose C⁻ so that λ_D is exactly thickness/4, then a bit above
    c_edge = NA.anion_concentration_mol_m3 * (NA.debye_length_m / (NA.thickness_m / 4)) ** 2
    with pytest.raises(ParameterError, match="Debye length"):
        chen_tan_ok(NA.with_(anion_concentration_mol_m3=c_edge * 0.999))
    chen_tan_ok(NA.with_(anion_concentration_mol_m3=c_edge * 1.01))


# --- pnp.py (a coarse mesh: 64 cells, every test well under a second) ------------------------


@pytest.fixture(scope="module")
def coarse():
    from ipmc.actuator.physics.pnp import PNPFilm

    return PNPFilm(NA, first_cell_debye=0.25, growth=1.3, max_cell_fraction=0.05)


def test_bernoulli_function_and_its_derivative():
    from ipmc.actuator.physics.pnp import _bern, _dbern

    # B(x) = x/(e^x - 1); expm1 is exact to rounding, so it is the reference away from 0;
    # at |x| < 1e-4 the code uses the series 1 - x/2 + x²/12 (the next term is O(x⁴))
    x = np.array([-30.0, -2.0, -1e-3, 5e-5, -5e-5, 1e-3, 0.7, 40.0])
    assert _bern(x) == pytest.approx(x / np.expm1(x), rel=1e-13)
    assert _bern(np.array([0.0]))[0] == 1.0
    assert _bern(x) == pytest.approx(_bern(-x) - x, rel=1e-12, abs=1e-14)  # B(−x) = B(x) + x
    # B'(x) by central differences, also across the series branch
    xs = np.array([-3.0, -2e-5, 3e-5, 0.5, 6.0])
    eps = 1e-6
    fd = (_bern(xs + eps) - _bern(xs - eps)) / (2 * eps)
    assert _dbern(xs, _bern(xs), _bern(-xs)) == pytest.approx(fd, rel=1e-6)


def test_jacobian_is_the_derivative_of_the_right_hand_side(coarse):
    # second method: central finite differences of rhs, at a perturbed state and V ≠ 0
    rng = np.random.default_rng(0)
    u = 1 + 0.05 * rng.standard_normal(coarse.n)
    for v in (0.3, -1.2):
        jac = coarse.jac(u, v)
        eps = 1e-7
        fd = np.column_stack(
            [
                (coarse.rhs(u + eps * e, v) - coarse.rhs(u - eps * e, v)) / (2 * eps)
                for e in np.eye(coarse.n)
            ]
        )
        assert np.max(np.abs(jac - fd)) < 1e-6 * np.max(np.abs(fd))
    # rhs accepts a batch (k, n) and conserves the cation content: Σ du/dt Δx = 0
    batch = np.vstack([u, 2 - u])
    f = coarse.rhs(batch, 0.4)
    assert f.shape == (2, coarse.n)
    assert np.abs(f @ coarse.dx).max() < 1e-12 * np.abs(f).max() * NA.thickness_m


def test_small_signal_model_against_chen_tan_and_its_own_linearisation(coarse):
    f_hz = np.array([0.1, 1.0, 10.0])
    s = 2j * np.pi * f_hz
    y, m = coarse.frequency_response(f_hz)
    # the coarse mesh is within 1 % of the exact Chen–Tan functions
    assert np.max(np.abs(y / polymer_admittance_area(NA, s) - 1)) < 0.01
    assert np.max(np.abs(m / polymer_moment_area(NA, s) - 1)) < 0.01
    # the state space is the Jacobian at rest plus ∂f/∂V, here by finite differences
    a, b, cq, cm = coarse.linear_state_space()
    assert np.allclose(a, coarse.jac(np.ones(coarse.n), 0.0))
    eps = 1e-6
    fd = (coarse.rhs(np.ones(coarse.n), eps) - coarse.rhs(np.ones(coarse.n), -eps)) / (2 * eps)
    assert b == pytest.approx(fd, rel=1e-6, abs=1e-7 * np.abs(fd).max())
    # a 1 mV sine through the full nonlinear solver has the same fundamental
    q_v, m_v = coarse.sine_response(1e-3, 10.0, periods=4)
    assert abs(q_v * s[2] / y[2] - 1) < 2e-3
    assert abs(m_v / m[2] - 1) < 2e-3
    with pytest.raises(ParameterError, match="amplitude_v"):
        coarse.sine_response(3.5, 1.0)


def test_step_outputs_against_the_debye_capacitance(coarse):
    # 10 mV (0.39 V_T): after 5 s the layers are charged to C_dl V with C_dl = κ_e/(2 λ_D)
    r = coarse.step(0.01, 5.0, t_eval=np.array([1e-3, 0.5, 5.0]))
    c_dl = NA.permittivity_f_m / (2 * NA.debye_length_m)
    s = r.summary()
    assert s["capacitance_f_m2"] == pytest.approx(c_dl, rel=0.015)
    assert s["final_charge_c_m2"] == pytest.approx(0.01 * s["capacitance_f_m2"], rel=1e-12)
    assert s["conservation_error"] < 1e-12 and s["cells"] == coarse.n
    assert s["peak_moment_n"] == pytest.approx(np.max(np.abs(r.moment_n)))
    # the current is dQ/dt: integrating it between outputs gives the charge increase
    fine = coarse.step(0.01, 0.5, t_eval=np.geomspace(1e-4, 0.5, 400))
    dq = np.trapezoid(fine.current_a_m2, fine.t_s)
    assert dq == pytest.approx(fine.charge_c_m2[-1] - fine.charge_c_m2[0], rel=0.01)
    df = r.to_pandas()
    assert list(df.columns) == ["t_s", "charge_c_m2", "current_a_m2", "moment_n"]
    assert df["charge_c_m2"].iloc[-1] == r.charge_c_m2[-1]


def test_step_bad_input_and_one_step_counts(coarse):
    with pytest.raises(ParameterError, match="non-zero"):
        coarse.step(0.0, 1.0)
    with pytest.raises(ParameterError, match="t_eval"):
        coarse.step(0.01, 1.0, t_eval=np.array([0.2, 0.5, 2.0]))  # beyond the duration
    with pytest.raises(ParameterError, match="t_eval"):
        coarse.step(0.01, 1.0, t_eval=np.array([0.5, 0.2]))
    with pytest.raises(ParameterError, match="method"):
        coarse.step(0.01, 1.0, method="euler")
    # one SDIRK2 step of h = t_end: one accepted step, one LU, no rejection
    r = coarse.step(0.01, 1e-9, t_eval=np.array([1e-9]), method="sdirk2", first_step_s=1e-9)
    assert (r.steps, r.rejected, r.lu_count) == (1, 0, 1)


def test_hermite_interpolation_reproduces_cubics():
    from ipmc.actuator.physics.pnp import _hermite

    # cubic Hermite interpolation is exact for cubic polynomials
    def p(t):
        return 2 - 3 * t + 0.5 * t**2 + 1.5 * t**3

    def dp(t):
        return -3 + t + 4.5 * t**2

    t0, t1 = 0.4, 1.1
    for t in (0.4, 0.55, 0.8, 1.1):
        got = _hermite(t0, t1, p(t0), p(t1), dp(t0), dp(t1), t)
        assert got == pytest.approx(p(t), rel=1e-13)


def test_vector_fit_default_weight_is_relative_and_unstable_poles_are_reflected():
    # a non-rational response (√ of a lag): the fit depends on the weights, and the default
    # is the documented relative weight 1/|f|
    s = 2j * np.pi * np.logspace(-2, 2, 120)
    f = 1 / np.sqrt(s + 1.0) / (s + 30.0)
    a = vector_fit(s, f, 4)
    b = vector_fit(s, f, 4, weight=1 / np.abs(f))
    assert np.allclose(np.sort_complex(a.poles), np.sort_complex(b.poles), rtol=1e-12)
    assert a.max_rel_error == pytest.approx(b.max_rel_error, rel=1e-12)
    # data of an unstable lag 1/(s - 2): its magnitude is that of 1/(s + 2); vector fitting
    # reflects the relocated pole into the left half-plane
    u = vector_fit(s, 1 / (s - 2.0), 1)
    assert np.all(u.poles.real < 0)
    assert u.poles[0].real == pytest.approx(-2.0, rel=1e-6)


def test_reduce_fits_and_checks_over_the_band_given_in_hz():
    from ipmc.actuator.physics import reduce

    seen = []

    def h(s):
        seen.append(np.abs(s.imag))
        return 1.0 / (s + 3.0)

    m = reduce(h, band_hz=(0.5, 20.0), tol=1e-6, points=50)
    assert m.order == 1
    fit, chk = seen[0], seen[1]
    assert fit.size == 50 and chk.size == 200  # the check grid is 4× denser
    for grid in (fit, chk):
        assert grid.min() == pytest.approx(2 * np.pi * 0.5, rel=1e-12)
        assert grid.max() == pytest.approx(2 * np.pi * 20.0, rel=1e-12)


def test_debye_layers_comparable_to_the_film_thickness():
    # linear Poisson–Boltzmann (Debye–Hückel) slab with blocking walls at ±h: the layers
    # overlap when λ_D ~ h and the DC capacitance per area is κ_e / (2 λ_D tanh(h/λ_D))
    # (it tends to κ_e/(2λ_D) for thin layers); here λ_D = thickness/5, h/λ_D = 2.5
    c = NA.anion_concentration_mol_m3 * (NA.debye_length_m / (NA.thickness_m / 5)) ** 2
    p = NA.with_(anion_concentration_mol_m3=c)
    h, lam = p.thickness_m / 2, p.debye_length_m
    assert h / lam == pytest.approx(2.5, rel=1e-9)
    s = 1e-6 * p.rate_k_1_s * 1j
    c_low = (polymer_admittance_area(p, s)[0] / s).real
    assert c_low == pytest.approx(p.permittivity_f_m / (2 * lam * math.tanh(h / lam)), rel=1e-5)


def test_graded_mesh_spans_the_film_and_resolves_the_bulk_resistance(coarse):
    # the cells tile [0, 2h] symmetrically, grow geometrically from λ_D/4 at each wall and are
    # capped at 5 % of the thickness
    dx = coarse.dx
    assert np.all(dx > 0) and dx.sum() == pytest.approx(NA.thickness_m, rel=1e-12)
    assert dx == pytest.approx(dx[::-1], rel=1e-12)
    assert dx[0] == pytest.approx(0.25 * NA.debye_length_m, rel=1e-12)
    assert dx[1] == pytest.approx(1.3 * dx[0], rel=1e-12)
    assert dx.max() <= 2 * 0.05 * NA.thickness_m  # the middle cells take the remainder
    assert np.all((coarse.xc > 0) & (coarse.xc < NA.thickness_m))
    # above the double-layer corner the bulk resistance 2h/σ and the geometric capacitance
    # dominate: the Chen–Tan admittance there checks the whole bulk of the mesh
    f_hz = np.array([1e3, 1e5])
    y, _ = coarse.frequency_response(f_hz)
    assert np.max(np.abs(y / polymer_admittance_area(NA, 2j * np.pi * f_hz) - 1)) < 1e-3


# -- calibrate.py (fast references for its mutation runs) ---------------------------------------


def test_reference_targets_are_eq_8_1_and_the_na_circuit_admittance():
    # the Na⁺ film admittance by circuit laws (ions.toml: v → R_s → [C1 ∥ (R2 + C2) ∥ R_leak])
    import tomllib
    from importlib import resources

    from ipmc.actuator.physics.calibrate import reference_targets

    data = tomllib.loads(
        resources.files("ipmc.actuator").joinpath("data/ions.toml").read_text("utf-8")
    )
    c = {k: v["value"] for k, v in data["circuit"].items()}
    tg = reference_targets()
    s = 1j * np.array([0.1, 1.0, 10.0, 100.0])
    z_par = 1.0 / (s * c["C1"] + 1.0 / (c["R2"] + 1.0 / (s * c["C2"])) + 1.0 / c["R_leak"])
    y_ref = 1.0 / (c["R_s"] + z_par)
    num, den = tg["Y_film"]
    np.testing.assert_allclose(np.polyval(num, s) / np.polyval(den, s), y_ref, rtol=1e-12)
    ref = data["reference"]
    assert tg["P1"] == (tuple(ref["P1_num"]["value"]), tuple(ref["P1_den"]["value"]))
    assert tg["P2"] == (tuple(ref["P2_num"]["value"]), tuple(ref["P2_den"]["value"]))


def test_calibration_reports_the_errors_of_the_parameters_it_returns():
    # one evaluation from the shipped Na⁺ parameters: the returned film is the start (within the
    # 1e-9 log clip of the bounds) and its error figures equal ones recomputed here from the
    # Chen–Tan P1 and admittance against Eq. (8.1) and the Na⁺ circuit
    from ipmc.actuator.physics.calibrate import CALIBRATED, calibrate_film, reference_targets
    from ipmc.actuator.physics.chen_tan import film_admittance, talbot_step, unit_p1

    cal = calibrate_film(NA, max_nfev=1)
    for k in CALIBRATED:
        assert cal.fitted[k] == pytest.approx(getattr(NA, k), rel=1e-8), k
        assert getattr(cal.params, k) == cal.fitted[k]
    t = np.unique(np.concatenate([np.geomspace(0.02, 1.0, 30), np.linspace(1.0, 10.0, 30)]))
    tg = reference_targets()

    def tf(nd):
        return lambda s: np.polyval(nd[0], s) / np.polyval(nd[1], s)

    p1_ref, i_ref = talbot_step(tf(tg["P1"]), t), talbot_step(tf(tg["Y_film"]), t)
    e1 = (talbot_step(lambda s: unit_p1(cal.params, s), t) - p1_ref) / np.max(np.abs(p1_ref))
    e2 = (talbot_step(lambda s: film_admittance(cal.params, s), t) - i_ref) / np.max(np.abs(i_ref))
    assert cal.p1_step_rms_rel == pytest.approx(np.sqrt(np.mean(e1**2)), rel=1e-9)
    assert cal.p1_step_max_rel == pytest.approx(np.max(np.abs(e1)), rel=1e-9)
    assert cal.current_step_rms_rel == pytest.approx(np.sqrt(np.mean(e2**2)), rel=1e-9)
    assert cal.current_step_max_rel == pytest.approx(np.max(np.abs(e2)), rel=1e-9)
    assert 0.0 < cal.p1_step_rms_rel < 0.06  # the shipped film is the calibrated one
    summ = cal.summary()
    assert isinstance(summ["nfev"], int) and summ["nfev"] >= 1
    assert set(summ) == set(CALIBRATED) | {
        "p1_step_rms_rel",
        "p1_step_max_rel",
        "current_step_rms_rel",
        "current_step_max_rel",
        "nfev",
    }


# the calibration's search range, as docs/physics.md ("Calibration (Na⁺)") documents it
DOCUMENTED_RANGE = {
    "permittivity_f_m": (1e-8, 1e-3),
    "coupling_v": (1e-4, 1e3),
    "sheet_resistance_ohm": (1e-2, 1e3),
    "through_resistance_ohm_m2": (1e-4, 10.0),
    "contact_resistance_ohm": (0.1, 200.0),
    "water_relaxation_time_s": (0.01, 100.0),
    "water_relaxation_fraction": (1e-6, 1.0),
}


@pytest.mark.parametrize("side", ["below", "above"])
def test_calibration_moves_a_start_outside_the_documented_range_just_inside(side):
    from ipmc.actuator.physics.calibrate import CALIBRATED, calibrate_film

    j = 0 if side == "below" else 1
    far = {k: DOCUMENTED_RANGE[k][j] * (0.1 if j == 0 else 10.0) for k in CALIBRATED}
    if j == 1:
        del far["water_relaxation_fraction"]  # a fraction above 1 is refused
    cal = calibrate_film(NA.with_(**far), max_nfev=1)
    for k in far:
        assert cal.fitted[k] == pytest.approx(DOCUMENTED_RANGE[k][j], rel=1e-8), k
