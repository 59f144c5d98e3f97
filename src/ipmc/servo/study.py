"""One closed-loop servo study: design, "true" plant and run — what ``ipmc servo`` computes.

:func:`servo_study` designs the LQ servo for an actuator (:func:`~ipmc.servo.design_lq_servo`),
builds the plant it is run against (:meth:`ServoPlant.from_actuator
<ipmc.servo.ServoPlant.from_actuator>`: gain mismatch, unmodelled slow mode) and simulates
the loop (:func:`~ipmc.servo.simulate_servo`); :class:`ServoStudy` holds the three and
merges the design's and the run's summaries (chapter §8.3.4, Figs. 8.10–8.11).
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from ipmc.servo.design import ServoDesign, design_lq_servo
from ipmc.servo.plant import ServoPlant
from ipmc.servo.simulate import ServoResult, simulate_servo

__all__ = ["ServoStudy", "servo_study"]


@dataclass(frozen=True, slots=True, kw_only=True)
class ServoStudy:
    """A servo design and its closed-loop run, from :func:`servo_study`.

    Attributes
    ----------
    design : ServoDesign
        The LQ servo with observer (designed for the nominal actuator).
    plant : ServoPlant
        The "true" plant of the run.
    result : ServoResult
        The closed-loop time series.
    """

    design: ServoDesign
    plant: ServoPlant
    result: ServoResult

    def summary(self) -> dict[str, float | int | bool]:
        """The design's scalars (:meth:`ServoDesign.summary`), then the run's
        (:meth:`ServoResult.summary`); ``mean_power_w`` is the electrical power v·i
        averaged over the whole run, ``energy_j`` its integral.

        Examples
        --------
        >>> s = servo_study("Na", "step:0.001", 2.0).summary()
        >>> s["n_states"], bool(s["peak_voltage_v"] <= 3.0)
        (7, True)
        """
        return {**self.design.summary(), **self.result.summary()}

    def to_pandas(self) -> pd.DataFrame:
        """The run's time series (:meth:`ServoResult.to_pandas`)."""
        return self.result.to_pandas()

    def plot(self, ax=None):
        """Contraction and reference over voltage (:meth:`ServoResult.plot`); the two axes."""
        return self.result.plot(ax)


def servo_study(
    actuator: object = "Na",
    reference: object = "step:0.002",
    duration: float = 20.0,
    *,
    dt: float = 1e-3,
    observer: str = "kalman",
    gain_mismatch: float = 1.0,
    slow_mode_fraction: float = 0.0,
    slow_mode_time_constant: float = 20.0,
    noise: float = 0.0,
    seed: int | None = 0,
    anti_windup: bool = True,
    record_every: int | None = None,
) -> ServoStudy:
    """Design the LQ servo for ``actuator`` and run it against a perturbed copy of it.

    Parameters
    ----------
    actuator : ipmc.actuator.LinearActuator or str
        The actuator (or an ion name for one unit) the servo is designed for.
    reference : float, str, Reference or callable
        Reference contraction [m] (see :func:`~ipmc.servo.simulate_servo`), e.g.
        ``"step:0.002"``, ``"square:0.002:4.0"``.
    duration : float
        Simulated time [s], > 0.
    dt : float
        Controller sample time [s], in [1e-5, 0.1].
    observer : {"kalman", "poles"}
        Observer design (see :func:`~ipmc.servo.design_lq_servo`).
    gain_mismatch : float
        True plant gain / design model gain, in [0.01, 100] (0.8: −20 %).
    slow_mode_fraction : float
        Unmodelled slow mode of the true plant: relaxation fraction α in [0, 0.9].
    slow_mode_time_constant : float
        Its time constant τ [s], > 0.
    noise : float
        Measurement noise standard deviation [m], ≥ 0.
    seed : int or None
        Seed of the measurement noise.
    anti_windup : bool
        Conditional integration while saturated.
    record_every : int, optional
        Keep every ``record_every``-th controller sample of the time series (see
        :func:`~ipmc.servo.simulate_servo`; default None: every sample up to its
        ``max_samples``, then every 2nd, 4th, …).

    Returns
    -------
    ServoStudy

    Warns
    -----
    UnreachableReferenceWarning
        If the reference leaves the static range of the design model (see
        :func:`~ipmc.servo.simulate_servo`).

    Examples
    --------
    >>> st = servo_study("Na", "step:0.002", 5.0, gain_mismatch=0.8)
    >>> bool(st.summary()["steady_state_error_rel"] < 1e-3)
    True
    """
    design = design_lq_servo(actuator, dt=dt, observer=observer)
    plant = ServoPlant.from_actuator(
        actuator,
        gain=gain_mismatch,
        slow_mode_fraction=slow_mode_fraction,
        slow_mode_time_constant=slow_mode_time_constant,
    )
    result = simulate_servo(
        design,
        plant,
        reference,
        duration,
        noise=noise,
        seed=seed,
        anti_windup=anti_windup,
        record_every=record_every,
    )
    return ServoStudy(design=design, plant=plant, result=result)
