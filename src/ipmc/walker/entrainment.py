"""Entrainment map: where a clock-driven square wave sustains a stable gait (beyond §8.4.1).

For every (period, amplitude) of a :class:`~ipmc.walker.drives.SquareWave`, look for a
period-1 gait (one step per half cycle, i.e. entrained) with :func:`~ipmc.walker.gait.find_gait`,
by numerical continuation along the period axis (the gait found at the neighbouring period
is the next Newton start, in both directions) with a fall-back to settling from the default
starts; also record whether the walker, started from rest at the default state, ends up
walking entrained (last four step periods within 0.1 % of T/2 and hip angles within 0.1 % of
each other after ``walk_steps`` steps; such a walk also seeds Newton's method). A plain loop: continuation is sequential along each amplitude row.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ipmc._validate import as_1d, check_int
from ipmc.errors import ConvergenceError
from ipmc.walker.drives import SquareWave
from ipmc.walker.gait import find_gait
from ipmc.walker.map import StrideMap
from ipmc.walker.simulate import simulate_walk

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["EntrainmentMap", "entrainment_map", "entrainment_point"]


@dataclass(frozen=True, slots=True, kw_only=True)
class EntrainmentMap:
    """Result of :func:`entrainment_map`.

    ``table`` has one row per (period, amplitude): ``period_s``, ``amplitude_v``,
    ``gait_found``, ``stable``, ``spectral_radius``, ``step_period_s``, ``step_length_m``,
    ``speed_m_per_s``, ``electrical_power_w``, ``walks_from_rest``.
    """

    table: pd.DataFrame
    coupling: str

    def to_pandas(self) -> pd.DataFrame:
        return self.table.copy()

    def max_stable_period(self, amplitude: float) -> float:
        """Longest period [s] with a stable gait at ``amplitude`` [V] (nan if none)."""
        t = self.table
        sel = t[np.isclose(t["amplitude_v"], amplitude) & t["stable"]]
        return float(sel["period_s"].max()) if len(sel) else float("nan")

    def summary(self) -> dict[str, float]:
        t = self.table
        return {
            "points": len(t),
            "stable_points": int(t["stable"].sum()),
            "walks_from_rest_points": int(t["walks_from_rest"].sum()),
        }

    def plot(self, ax=None, mark: tuple[float, float] | None = None):
        """Speed of stable gaits over period × amplitude; ``mark`` a (period, amplitude)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.5, 4.5))
        t = self.table
        st = t[t["stable"]]
        un = t[t["gait_found"] & ~t["stable"]]
        no = t[~t["gait_found"]]
        ax.scatter(no["period_s"], no["amplitude_v"], marker="x", c="0.7", label="no gait")
        ax.scatter(
            un["period_s"],
            un["amplitude_v"],
            marker="o",
            facecolors="none",
            edgecolors="k",
            label="unstable gait",
        )
        sc = ax.scatter(
            st["period_s"],
            st["amplitude_v"],
            c=st["speed_m_per_s"] * 1e3,
            cmap="viridis",
            s=40,
            label="stable gait",
        )
        wk = t[t["walks_from_rest"]]
        ax.scatter(
            wk["period_s"], wk["amplitude_v"], marker=".", c="r", s=8, label="walks from rest"
        )
        ax.figure.colorbar(sc, ax=ax, label="speed [mm/s]")
        if mark is not None:
            ax.scatter(
                [mark[0]],
                [mark[1]],
                marker="*",
                s=250,
                c="orange",
                edgecolors="k",
                label="chapter's point",
                zorder=5,
            )
        ax.set_xlabel("drive period (stride) [s]")
        ax.set_ylabel("amplitude [V]")
        ax.legend(fontsize=7, loc="lower left")
        return ax


def _gait_row(g, T, A):
    return {
        "period_s": T,
        "amplitude_v": A,
        "gait_found": True,
        "stable": bool(g.stable),
        "spectral_radius": g.spectral_radius,
        "step_period_s": g.step_period,
        "step_length_m": g.step_length,
        "speed_m_per_s": g.speed,
        "electrical_power_w": g.electrical_energy / g.step_period,
    }


def _empty_row(T, A):
    nan = float("nan")
    return {
        "period_s": T,
        "amplitude_v": A,
        "gait_found": False,
        "stable": False,
        "spectral_radius": nan,
        "step_period_s": nan,
        "step_length_m": nan,
        "speed_m_per_s": nan,
        "electrical_power_w": nan,
    }


def _try(params, actuator, T, A, coupling, guess):
    drive = SquareWave(period=T, amplitude=A)
    smap = StrideMap(params, actuator, drive, coupling=coupling)
    if guess is not None:
        try:
            return find_gait(params, actuator, drive, guess=guess, stride_map=smap)
        except ConvergenceError:
            pass
    try:
        return find_gait(params, actuator, drive, stride_map=smap)
    except ConvergenceError:
        return None


def entrainment_map(
    params,
    actuator,
    periods: object,
    amplitudes: object,
    *,
    coupling: str = "full",
    walk_steps: int = 60,
    progress: bool = False,
) -> EntrainmentMap:
    """Stable entrained gaits over a grid of square-wave periods [s] × amplitudes [V].

    Examples
    --------
    >>> from ipmc.walker import WalkerParams
    >>> from ipmc.actuator import LinearActuator
    >>> em = entrainment_map(WalkerParams.chapter(), LinearActuator(n_parallel=4, n_series=3),
    ...                      [0.43, 0.44], [2.5], walk_steps=10)
    >>> em.table["stable"].tolist()
    [True, True]
    """
    P = np.sort(as_1d("periods", periods))
    A = as_1d("amplitudes", amplitudes)
    check_int("walk_steps", walk_steps, 0)
    rows = []
    for a in A:
        found: dict[int, object] = {}
        # ascending, then descending continuation
        for order in (range(P.size), range(P.size - 1, -1, -1)):
            prev = None
            for i in order:
                g = found.get(i)
                if g is None:
                    g = _try(
                        params,
                        actuator,
                        float(P[i]),
                        float(a),
                        coupling,
                        None if prev is None else prev.state,
                    )
                    if g is not None and (i not in found or (g.stable and not found[i].stable)):
                        found[i] = g
                prev = found.get(i, prev if prev is not None else None) if g is not None else None
        for i, T in enumerate(P):
            walks = False
            drive = SquareWave(period=float(T), amplitude=float(a))
            if walk_steps > 0:
                r = simulate_walk(params, actuator, drive, n_steps=walk_steps, coupling=coupling)
                if not r.fell:
                    last = r.steps["period_s"].to_numpy()[-4:]
                    hip = r.steps["hip_angle_rad"].to_numpy()[-4:]
                    walks = bool(
                        np.all(np.abs(last - 0.5 * T) < 1e-3 * T)
                        and np.ptp(hip) < 1e-3 * np.abs(hip).max()
                    )
                if walks and found.get(i) is None:
                    # the walk settled on a gait Newton missed: start Newton from it
                    smap = StrideMap(params, actuator, drive, coupling=coupling)
                    sigma = 1.0 if r.n_steps % 2 == 0 else -1.0
                    q = smap.section_state(r.final_state, r.end_time, sigma)
                    try:
                        found[i] = find_gait(params, actuator, drive, guess=q, stride_map=smap)
                    except ConvergenceError:
                        pass
            g = found.get(i)
            row = (
                _gait_row(g, float(T), float(a))
                if g is not None
                else _empty_row(float(T), float(a))
            )
            row["walks_from_rest"] = walks
            rows.append(row)
    import pandas as pd  # lazily (start-up)

    return EntrainmentMap(table=pd.DataFrame(rows), coupling=coupling)


PRESETS = {
    "chapter": "chapter",
    "chapter-experimental": "chapter_experimental",
    "chapter_experimental": "chapter_experimental",
    "goswami": "goswami",
}


def entrainment_point(
    period_s: float,
    amplitude_v: float,
    *,
    preset: str = "chapter",
    ion: str = "Na",
    n_parallel: int = 4,
    n_series: int = 3,
    coupling: str = "full",
    walk_steps: int = 60,
) -> dict[str, float]:
    """One point of the entrainment map, for the sweep engine (``ipmc.sweep``).

    ``fn(**point) -> dict of scalars``: importable, pure, no continuation (each point starts
    from the default starts and from its own walk), so it can miss gaits with small basins
    that :func:`entrainment_map`'s continuation finds. Returns the map's columns except the
    two grid parameters.

    Examples
    --------
    >>> r = entrainment_point(0.44, 2.5, walk_steps=0)
    >>> r["stable"], round(r["step_length_m"] * 1e3, 1)
    (True, 8.1)
    """
    from ipmc.actuator import LinearActuator
    from ipmc.errors import ParameterError
    from ipmc.walker.params import WalkerParams

    key = PRESETS.get(str(preset))
    if key is None:
        raise ParameterError(f"preset must be one of {sorted(set(PRESETS))}, got {preset!r}")
    params = getattr(WalkerParams, key)()
    act = LinearActuator(ion=ion, n_parallel=n_parallel, n_series=n_series)
    em = entrainment_map(
        params, act, [period_s], [amplitude_v], coupling=coupling, walk_steps=walk_steps
    )
    row = em.table.iloc[0].to_dict()
    row.pop("period_s")
    row.pop("amplitude_v")
    return {k: (bool(v) if isinstance(v, (bool, np.bool_)) else float(v)) for k, v in row.items()}
