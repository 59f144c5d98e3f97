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
from ipmc.actuator.physics import FilmPhysics, film_admittance, unit_admittance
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
