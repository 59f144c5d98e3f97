"""Cheap synthetic point functions for the design tests (importable by workers), and a
hand-made score table for the merit tests (:func:`scores`).

``synthetic`` has a known optimum (``OPTIMUM``) inside the default bounds; every evaluation
can be logged (one line appended to the file named by IPMC_DESIGN_TEST_LOG) so a test can
tell which candidates were really computed.
"""

from __future__ import annotations

import os

OPTIMUM = {
    "r_hip": 0.01,
    "n_parallel": 6,
    "n_series": 2,
    "m_leg": 0.002,
    "m_hip": 0.02,
    "a": 0.08,
    "b": 0.03,
}
SCALE = {
    "r_hip": 0.02,
    "n_parallel": 20,
    "n_series": 15,
    "m_leg": 0.025,
    "m_hip": 0.05,
    "a": 0.25,
    "b": 0.25,
}


def synthetic(
    r_hip,
    n_parallel,
    n_series,
    m_leg,
    m_hip,
    a,
    b,
    r_foot=0.0,
    *,
    objective="doping",
    ions="Na,Cs",
    f_lo_hz=1.0,
    f_hi_hz=4.0,
    n_freq=13,
) -> dict:
    """Loss = Σ ((x − x*)/scale)²: a bowl whose minimum 0 is at OPTIMUM; logged."""
    x = {
        "r_hip": r_hip,
        "n_parallel": n_parallel,
        "n_series": n_series,
        "m_leg": m_leg,
        "m_hip": m_hip,
        "a": a,
        "b": b,
    }
    path = os.environ.get("IPMC_DESIGN_TEST_LOG")
    if path:
        with open(path, "a", encoding="utf-8") as fh:
            fh.write(f"{sorted(x.items())!r}\n")
    loss = sum(((x[k] - OPTIMUM[k]) / SCALE[k]) ** 2 for k in OPTIMUM)
    return {"loss": loss, "merit": -loss, "feasible": True}


def synthetic_interruptible(
    r_hip,
    n_parallel,
    n_series,
    m_leg,
    m_hip,
    a,
    b,
    r_foot=0.0,
    *,
    objective="doping",
    ions="Na,Cs",
    f_lo_hz=1.0,
    f_hi_hz=4.0,
    n_freq=13,
) -> dict:
    """As :func:`synthetic`, but raises KeyboardInterrupt (a Ctrl-C) once the log holds
    IPMC_DESIGN_TEST_STOP_AFTER lines."""
    stop = int(os.environ.get("IPMC_DESIGN_TEST_STOP_AFTER", "0"))
    path = os.environ.get("IPMC_DESIGN_TEST_LOG")
    if stop and path and os.path.exists(path):
        with open(path, encoding="utf-8") as fh:
            if sum(1 for _ in fh) >= stop:
                raise KeyboardInterrupt
    return synthetic(r_hip, n_parallel, n_series, m_leg, m_hip, a, b, r_foot)


def scores(**kw: object) -> dict[str, object]:
    """A design's scores as ``evaluate_design`` reports them, by hand: both ions walk 3
    stable frequencies, a 0.5 Hz shared band where the first ion is faster and costs more;
    speed ranges 0.02–0.03 and 0.01–0.03 m/s, mean powers 2 and 1 W; ``kw`` overrides."""
    base = dict(
        n_stable_1=3,
        n_stable_2=3,
        shared_band_width_hz=0.5,
        n_shared_band=3,
        fraction_first_faster=1.0,
        first_more_power_everywhere=True,
        speed_min_1_m_per_s=0.02,
        speed_max_1_m_per_s=0.03,
        speed_min_2_m_per_s=0.01,
        speed_max_2_m_per_s=0.03,
        mean_power_1_w=2.0,
        mean_power_2_w=1.0,
    )
    return {**base, **kw}
