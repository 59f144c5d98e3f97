"""A film in one bath, still or exercised, and its measured peak current: ``ipmc dope simulate``.

:func:`redoping_study` runs :func:`~ipmc.doping.simulate_redoping` for one bath segment
(chapter §8.6, design.md §9) and samples the chapter's observable, the peak current of the
2.0 V step (§8.6.1, Fig. 8.23), at the chapter's measurement times (0, 10, 30, 60, 120,
180 min) within the bath and at its end; :class:`RedopingStudy` holds both.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import pandas as pd

from ipmc._validate import check_positive
from ipmc.doping.schedule import Segment
from ipmc.doping.simulate import MEASUREMENT_VOLTAGE, RedopingResult, simulate_redoping
from ipmc.errors import ParameterError

__all__ = ["CHAPTER_TIMES_MIN", "RedopingStudy", "redoping_study"]

CHAPTER_TIMES_MIN = (0.0, 10.0, 30.0, 60.0, 120.0, 180.0)
"""Bath times [min] of the chapter's peak-current measurements (Fig. 8.23)."""

PEAK_STEP_DURATION = 0.01
"""Length [s] of the simulated measurement step (the peak comes within it)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RedopingStudy:
    """A redoping run and its peak currents at the measurement times, from
    :func:`redoping_study`.

    Attributes
    ----------
    result : RedopingResult
        The composition history.
    rows : tuple of dict
        One per measurement time: ``time_min``, ``x_<ion>`` (mole fractions),
        ``peak_current_a`` [A] of the ``voltage`` step.
    parameters : dict
        The inputs (``film``, ``bath``, ``minutes``, ``exercise``, ``model``,
        ``concentration_mol_per_m3``, ``voltage_v``).
    """

    result: RedopingResult
    rows: tuple[dict[str, float], ...]
    parameters: dict[str, object]

    def summary(self) -> dict[str, object]:
        """``parameters``, ``rows`` and the run's ``summary`` (:meth:`RedopingResult.summary`).

        Examples
        --------
        >>> s = redoping_study("TEA", "Na", 1800.0).summary()
        >>> [r["time_min"] for r in s["rows"]], round(s["summary"]["x_Na"], 4)
        ([0.0, 10.0, 30.0], 0.08)
        """
        return {
            "parameters": dict(self.parameters),
            "rows": [dict(r) for r in self.rows],
            "summary": self.result.summary(),
        }

    def table(self) -> pd.DataFrame:
        """The measurement rows as a table (``time_min``, ``x_<ion>``…, ``peak_current_a``)."""
        return pd.DataFrame(list(self.rows))

    def to_pandas(self) -> pd.DataFrame:
        """The composition history (:meth:`RedopingResult.to_pandas`)."""
        return self.result.to_pandas()

    def plot(self, ax=None):
        """Mole fractions against time (:meth:`RedopingResult.plot`); returns the axes."""
        return self.result.plot(ax)


def redoping_study(
    film: str | Mapping[str, float] = "TEA",
    bath: str | Mapping[str, float] = "Na",
    duration: float = 10800.0,
    *,
    exercise: float = 0.0,
    model: str = "first_order",
    concentration: float | None = None,
    voltage: float = MEASUREMENT_VOLTAGE,
    times_min: Sequence[float] = CHAPTER_TIMES_MIN,
    record_every: int | None = None,
) -> RedopingStudy:
    """A film in one bath for ``duration``, and its step peak current at the chapter's times.

    Parameters
    ----------
    film : str or dict
        Initial film: an ion name or mole fractions summing to 1.
    bath : str or dict
        The bath: an ion name (at ``concentration``) or a dict ion → mol/m³.
    duration : float
        Time in the bath [s], > 0.
    exercise : float
        Exercise intensity u ≥ 0 (0 still, 1 the chapter's ±1 V, 0.5 s drive).
    model : {"first_order", "diffusion"}
        Exchange model (see :func:`~ipmc.doping.simulate_redoping`).
    concentration : float, optional
        Bath concentration [mol/m³] of a bath given by its ion name (default 500).
    voltage : float
        Measurement step voltage [V] (§8.6.1: 2.0 V).
    times_min : sequence of float
        Measurement times [min]; those within the bath are kept and the bath's end is
        always added.
    record_every : int, optional
        Keep every ``record_every``-th composition sample (see
        :func:`~ipmc.doping.simulate_redoping`; the bath's end is always kept).

    Returns
    -------
    RedopingStudy

    Examples
    --------
    >>> st = redoping_study("TEA", "Na", 10800.0)
    >>> round(st.rows[-1]["x_Na"], 4), round(st.rows[0]["peak_current_a"], 4)  # 1 − e^{−0.5}
    (0.3935, 0.0667)
    """
    duration = check_positive("duration", duration, "s")
    minutes = duration / 60.0
    try:
        wanted = [float(t) for t in times_min]
    except (TypeError, ValueError):
        raise ParameterError(f"times_min must be numbers [min], got {times_min!r}") from None
    if any(not t >= 0.0 for t in wanted):
        raise ParameterError(f"times_min must be ≥ 0 min, got {wanted}")
    seg = Segment(duration=duration, bath=bath, concentration=concentration, exercise=exercise)
    res = simulate_redoping(film, bath, [seg], model=model, record_every=record_every)
    times = sorted({t for t in wanted if t <= minutes} | {minutes})
    rows = []
    for m in times:
        comp = res.composition_at(60.0 * m)
        row: dict[str, float] = {"time_min": m}
        row.update({f"x_{ion}": comp.get(ion, 0.0) for ion in res.ions})
        row["peak_current_a"] = res.peak_current_at(60.0 * m, voltage, duration=PEAK_STEP_DURATION)
        rows.append(row)
    params = {
        "film": film,
        "bath": bath,
        "minutes": minutes,
        "exercise": exercise,
        "model": model,
        "concentration_mol_per_m3": concentration,
        "voltage_v": voltage,
        "record_every": res.record_every,
    }
    return RedopingStudy(result=res, rows=tuple(rows), parameters=params)
