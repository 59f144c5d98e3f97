"""Physics route to the counterion models: PNP film and Chen–Tan transfer functions.

:class:`IonSource` chooses between the estimated and the physics ions (``ipmc reproduce
--ion-model``).
"""

from ipmc.actuator.physics.chen_tan import (
    BAND_HZ,
    RationalModel,
    film_admittance,
    polymer_admittance_area,
    polymer_moment_area,
    reduce,
    talbot_step,
    unit_admittance,
    unit_p1,
    vector_fit,
)
from ipmc.actuator.physics.params import FilmPhysics, hindered_diffusivity, physics_ions
from ipmc.actuator.physics.source import IonSource, residualize_fast_branch

__all__ = [
    "BAND_HZ",
    "FilmPhysics",
    "IonSource",
    "RationalModel",
    "film_admittance",
    "hindered_diffusivity",
    "physics_ions",
    "polymer_admittance_area",
    "polymer_moment_area",
    "reduce",
    "residualize_fast_branch",
    "talbot_step",
    "unit_admittance",
    "unit_p1",
    "vector_fit",
]
