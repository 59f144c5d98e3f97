"""One walker run and, optionally, its periodic gait: what ``ipmc walk`` computes (§8.4).

:func:`walk_study` simulates the walker (:func:`~ipmc.walker.simulate.simulate_walk`) and,
if asked, finds its gait (:func:`~ipmc.walker.gait.find_gait`), optionally starting the walk
on it; :class:`WalkStudy` holds both and names their quantities apart in one summary:

* plain keys (``speed_m_per_s``, ``electrical_power_w``, ``mechanical_power_w``, …) always
  average the *simulated walk* over its steps after the first half (the transient from the
  start is left out), with or without a gait: distance / time, electrical energy ∫ v·i dt /
  time, net actuator work / time;
* ``gait_*`` keys are exact values of the *periodic gait* per step or per step period:
  ``gait_electrical_power_w`` = electrical energy per step / step period on the settled gait
  (circuit on its periodic orbit), ``gait_mechanical_power_w`` = actuator work per step /
  step period.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ipmc._validate import check_int
from ipmc.errors import ParameterError
from ipmc.walker import gait as _gait
from ipmc.walker.gait import Gait
from ipmc.walker.params import WalkerParams
from ipmc.walker.simulate import WalkResult, simulate_walk

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["DEPRECATED_KEYS", "WalkStudy", "walk_study"]

DEPRECATED_KEYS = {
    "mean_power_w": "electrical_power_w",
    "impact_loss_j": "gait_impact_loss_j",
    "actuator_work_j": "gait_actuator_work_j",
}
"""Summary keys kept one release under their old names (old name → new name)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class WalkStudy:
    """A simulated walk and (optionally) the gait, from :func:`walk_study`.

    Attributes
    ----------
    walk : WalkResult
        The simulated walk.
    gait : Gait or None
        The periodic gait (None unless asked for).
    from_gait : bool
        Whether the walk started on the gait.
    """

    walk: WalkResult
    gait: Gait | None = None
    from_gait: bool = False

    def summary(self) -> dict[str, object]:
        """The walk's averages, then the gait's (``gait_*``); JSON-ready.

        Walk keys are those of :meth:`WalkResult.summary` (averages over the steps after the
        first half) plus ``electrical_power_w`` (the walk's mean electrical power v·i [W]).
        With a gait: ``gait_speed_m_per_s``, ``gait_step_period_s``, ``gait_step_length_m``,
        ``gait_electrical_power_w`` (electrical energy per step / step period, settled
        circuit), ``gait_mechanical_power_w`` (actuator work per step / step period),
        ``gait_impact_loss_j``, ``gait_actuator_work_j`` (per step), ``eigenvalues_abs``,
        ``spectral_radius``, ``stable``, ``residual``, ``u_v``, ``state``. Deprecated keys
        (:data:`DEPRECATED_KEYS`, kept one release) are listed under ``deprecated_keys``
        (old name → new name).

        Examples
        --------
        >>> import math
        >>> from ipmc.walker import Passive
        >>> st = walk_study(WalkerParams.goswami(slope=math.radians(3.0)), None, Passive(),
        ...                 n_steps=6, find_gait=True)
        >>> s = st.summary()
        >>> s["n_steps"], round(s["gait_step_period_s"], 3), s["deprecated_keys"]["mean_power_w"]
        (6, 0.734, 'electrical_power_w')
        """
        out: dict[str, object] = dict(self.walk.summary())
        out["electrical_power_w"] = out["mean_power_w"]
        deprecated = ["mean_power_w"]
        if self.gait is not None:
            g = self.gait.summary()
            out.update(
                {
                    "gait_speed_m_per_s": g["speed_m_per_s"],
                    "gait_step_period_s": g["step_period_s"],
                    "gait_step_length_m": g["step_length_m"],
                    "gait_electrical_power_w": g["electrical_power_w"],
                    "gait_mechanical_power_w": g["mechanical_power_w"],
                    "gait_impact_loss_j": g["impact_loss_j"],
                    "gait_actuator_work_j": g["actuator_work_j"],
                    "eigenvalues_abs": g["eigenvalues_abs"],
                    "spectral_radius": g["spectral_radius"],
                    "stable": g["stable"],
                    "residual": g["residual"],
                    "u_v": g["u_v"],
                    "state": g["state"],
                    "impact_loss_j": g["impact_loss_j"],
                    "actuator_work_j": g["actuator_work_j"],
                }
            )
            deprecated += ["impact_loss_j", "actuator_work_j"]
        out["deprecated_keys"] = {k: DEPRECATED_KEYS[k] for k in deprecated}
        return out

    def to_pandas(self) -> pd.DataFrame:
        """The walk's time series (:meth:`WalkResult.to_pandas`)."""
        return self.walk.to_pandas()

    @property
    def steps(self) -> pd.DataFrame:
        """The walk's per-step table (one row per heel strike)."""
        return self.walk.steps

    def plot(self, ax=None):
        """Leg angles and voltage against time (:meth:`WalkResult.plot`); returns the axes."""
        return self.walk.plot(ax)


def walk_study(
    params: WalkerParams,
    actuator: object | None = None,
    drive: object = None,
    *,
    n_steps: int = 20,
    coupling: str = "full",
    find_gait: bool = False,
    from_gait: bool = False,
) -> WalkStudy:
    """Simulate the walker and, if asked, find its periodic gait: ``ipmc walk``.

    Parameters
    ----------
    params : WalkerParams
        Geometry, masses, slope [SI].
    actuator : ipmc.actuator.LinearActuator or None
        The hip actuator; None (or ``params.r_hip == 0``): none.
    drive : SquareWave, StanceAngleSwitch or Passive
        Voltage input (see :mod:`ipmc.walker.drives`).
    n_steps : int
        Heel strikes to simulate, ≥ 1.
    coupling : {"full", "impedance"}
        Actuator model at the hip (:mod:`ipmc.walker.coupling`).
    find_gait : bool
        Also find the periodic gait (:func:`~ipmc.walker.gait.find_gait`).
    from_gait : bool
        Start the walk on the gait (implies ``find_gait``), circuit states included.

    Returns
    -------
    WalkStudy

    Raises
    ------
    ConvergenceError
        No gait found (with ``find_gait`` or ``from_gait``).

    Examples
    --------
    >>> from ipmc.actuator import LinearActuator
    >>> from ipmc.walker import SquareWave
    >>> st = walk_study(WalkerParams.chapter(), LinearActuator(n_parallel=4, n_series=3),
    ...                 SquareWave(period=0.44, amplitude=2.5), n_steps=8, from_gait=True)
    >>> s = st.summary()
    >>> abs(s["electrical_power_w"] / s["gait_electrical_power_w"] - 1) < 1e-6
    True
    """
    check_int("n_steps", n_steps, 1)
    if not isinstance(find_gait, bool) or not isinstance(from_gait, bool):
        raise ParameterError("find_gait and from_gait must be True or False")
    gait = (
        _gait.find_gait(params, actuator, drive, coupling=coupling)
        if (find_gait or from_gait)
        else None
    )
    walk = simulate_walk(
        params,
        actuator,
        drive,
        x0=gait if from_gait else None,
        n_steps=n_steps,
        coupling=coupling,
    )
    return WalkStudy(walk=walk, gait=gait, from_gait=from_gait)
