"""LQ servo control of the IPMC actuator (chapter §8.3.4, Figs. 8.10–8.11, design.md §5).

* :func:`design_lq_servo` → :class:`ServoDesign`: discrete LQ gain with integral action
  (python-control ``lqr(..., integral_action=...)``) and a Kalman or pole-placement observer,
  designed for the LTI part of the actuator model.
* :class:`Compensation`: ``N⁻¹`` in front of a Hammerstein plant ``P·N`` (Fig. 8.10), refused
  where ``N`` is not invertible; :class:`StaticMap` is a known polynomial map for tests and
  what-if studies; any object with ``nonlinearity``/``inverse`` (e.g.
  ``ipmc.identify.Hammerstein``) works.
* :func:`simulate_servo` → :class:`ServoResult`: the discrete controller against a continuous
  plant (:class:`ServoPlant`: gain mismatch, unmodelled slow mode, static map), saturation at
  the electrolysis limit with anti-windup, references (:class:`Reference`), seeded noise.
* :func:`servo_study` → :class:`ServoStudy`: design, perturbed plant and run in one call
  (what ``ipmc servo`` prints).

Examples
--------
>>> from ipmc.servo import design_lq_servo, simulate_servo, ServoPlant
>>> d = design_lq_servo("Na")
>>> res = simulate_servo(d, ServoPlant.from_actuator("Na", gain=0.8), "step:0.002", 5.0)
>>> bool(res.summary()["steady_state_error_rel"] < 1e-3)
True
"""

from ipmc.servo.compensation import Compensation, StaticMap, StaticNonlinearity
from ipmc.servo.design import ServoDesign, design_lq_servo
from ipmc.servo.plant import ServoPlant
from ipmc.servo.reference import Reference
from ipmc.servo.simulate import ServoResult, UnreachableReferenceWarning, simulate_servo
from ipmc.servo.study import ServoStudy, servo_study

__all__ = [
    "Compensation",
    "Reference",
    "ServoDesign",
    "ServoPlant",
    "ServoResult",
    "ServoStudy",
    "StaticMap",
    "StaticNonlinearity",
    "UnreachableReferenceWarning",
    "design_lq_servo",
    "servo_study",
    "simulate_servo",
]
