"""Physics route to the counterion models: PNP film and Chen–Tan transfer functions.

:class:`ipmc.actuator.physics.source.IonSource` chooses between the estimated and the physics
ions (``ipmc reproduce --ion-model``); it is not re-exported here, because it builds ion models
(``ipmc.actuator.ions``), which import this package.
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

__all__ = [
    "BAND_HZ",
    "FilmPhysics",
    "RationalModel",
    "film_admittance",
    "hindered_diffusivity",
    "physics_ions",
    "polymer_admittance_area",
    "polymer_moment_area",
    "reduce",
    "talbot_step",
    "unit_admittance",
    "unit_p1",
    "vector_fit",
]
