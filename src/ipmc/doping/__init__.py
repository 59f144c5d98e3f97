"""Redoping: counterion exchange with exercise, partial doping, doping planner (§8.6).

* :class:`ExchangeKinetics` — first-order exchange ``x' = k (x_eq − x)``,
  ``k = k_still (1 + γ u)`` (design.md §9).
* :class:`InterdiffusionModel` — optional 1-D interdiffusion across the film thickness.
* Schedules: :class:`Segment`, :func:`bath`, :func:`rinse`, :func:`chapter_protocol`,
  :class:`ExerciseDrive` (``Drive``: deprecated alias), :func:`exercise_intensity`.
* :func:`simulate_redoping` → :class:`RedopingResult` (compositions over time,
  ``actuator_at(t)``, ``ion_model_at(t)``, ``peak_current_at(t)``);
  :func:`redoping_study` → :class:`RedopingStudy`: one bath and the peak currents at the
  chapter's measurement times (what ``ipmc dope simulate`` prints).
* Partial doping of distributed actuators (Fig. 8.22b): :func:`partial_doping`,
  :func:`simulate_partial_swimmer`, :func:`simulate_doped_walker`.
* Doping planner: :func:`plan_doping`, :class:`Mission`, :class:`Phase`; tables from the
  robots: :func:`ipmc.doping.tables.speed_power_table`.
* Redoping during a walking mission: :func:`simulate_mission` → :class:`MissionResult`
  (:class:`MissionPhase`, :func:`load_mission`).

Layering: ``ipmc.doping`` sits above the robots (it imports :mod:`ipmc.walker`,
:mod:`ipmc.swimmer` and :mod:`ipmc.sweep`; they never import it): docs/architecture.md.

Examples
--------
>>> from ipmc.doping import simulate_redoping, bath
>>> r = simulate_redoping("TEA", "Na", [bath(180)])
>>> round(r.summary()["x_Na"], 4)
0.3935
"""

from ipmc.doping.diffusion import DEFAULT_D_NA, InterdiffusionModel
from ipmc.doping.kinetics import (
    DEFAULT_EXERCISE_GAIN,
    DEFAULT_K_STILL,
    REFERENCE_CONCENTRATION,
    ExchangeKinetics,
)
from ipmc.doping.mission import MissionPhase, MissionResult, load_mission, simulate_mission
from ipmc.doping.partial import (
    PartialDoping,
    partial_doping,
    simulate_doped_walker,
    simulate_partial_swimmer,
)
from ipmc.doping.planner import ActuatorDoping, Mission, Phase, PlanResult, plan_doping
from ipmc.doping.schedule import (
    REFERENCE_DRIVE,
    Drive,
    ExerciseDrive,
    Segment,
    bath,
    chapter_protocol,
    exercise_intensity,
    rinse,
)
from ipmc.doping.simulate import (
    MEASUREMENT_VOLTAGE,
    RedopingResult,
    peak_current,
    simulate_redoping,
)
from ipmc.doping.study import CHAPTER_TIMES_MIN, RedopingStudy, redoping_study

__all__ = [
    "ActuatorDoping",
    "Mission",
    "MissionPhase",
    "MissionResult",
    "load_mission",
    "simulate_mission",
    "PartialDoping",
    "Phase",
    "PlanResult",
    "partial_doping",
    "plan_doping",
    "simulate_doped_walker",
    "simulate_partial_swimmer",
    "CHAPTER_TIMES_MIN",
    "DEFAULT_D_NA",
    "DEFAULT_EXERCISE_GAIN",
    "DEFAULT_K_STILL",
    "MEASUREMENT_VOLTAGE",
    "REFERENCE_CONCENTRATION",
    "REFERENCE_DRIVE",
    "Drive",
    "ExerciseDrive",
    "ExchangeKinetics",
    "InterdiffusionModel",
    "RedopingResult",
    "RedopingStudy",
    "Segment",
    "bath",
    "chapter_protocol",
    "exercise_intensity",
    "peak_current",
    "redoping_study",
    "rinse",
    "simulate_redoping",
]
