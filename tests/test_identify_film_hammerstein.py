"""``ipmc actuator identify --hammerstein`` on a nonlinear plant (issue 13).

The "measured" records come from a plant that is not a built-in ion, with a static
large-deformation map at P2's input (a Hammerstein plant, chapter §8.3.3), a PRBS voltage
experiment and a multi-level load experiment (a static map needs many levels). Independent
reference: the true plant's step response simulated with ``scipy.signal.lsim`` (P1, then the
static map, then P2), not with ipmc's simulators.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import scipy.signal as sps

from _cli_inprocess import cli as _cli
from ipmc.actuator import IonModel, load_ion

pytestmark = pytest.mark.usefixtures("one_blas_thread")

TRUE = IonModel.from_parameters(
    "film_true", time_scale=1.6, gain=1.15, decay_free_fraction=0.25, resistance_scale=1.5
)


def _true_step(volts: float, nonlinearity, duration_s: float = 5.0, dt_s: float = 1e-3):
    """Peak displacement [m] and its time [s] of the true plant, by scipy.signal.lsim."""
    t = np.arange(round(duration_s / dt_s) + 1) * dt_s
    p1 = sps.lti(TRUE.p1_num, TRUE.p1_den)  # V → N, chapter sign
    p2 = sps.lti(TRUE.p2_num, TRUE.p2_den)  # N → m
    _, f1, _ = sps.lsim(p1, np.full(t.size, volts), t)
    _, y, _ = sps.lsim(p2, nonlinearity(f1), t)
    k = int(np.argmax(np.abs(y)))
    return float(y[k]), float(t[k])


def test_hammerstein_film_from_a_multilevel_load_record(tmp_path, capsys):
    from ipmc.identify import multilevel, synthetic_experiment
    from ipmc.identify.procedure import large_deformation

    truth = TRUE.to_file(tmp_path / "truth.toml")
    nl = large_deformation()  # f_s = 3 mN, q = 0.1: 14 % / 34 % softer at ±3 mN
    N = 12_000
    v = synthetic_experiment("voltage", N, seed=0, ion=str(truth), nonlinearity=nl, amplitude=1.0)
    f = synthetic_experiment(
        "load",
        N,
        seed=1,
        ion=str(truth),
        nonlinearity=nl,
        load=multilevel(N, 20, -1.5e-3, 1.5e-3, seed=3),
    )
    V, L = tmp_path / "V.csv", tmp_path / "L.csv"
    pd.DataFrame({"time_s": v.time, "voltage_v": v.u[:, 0], "displacement_m": v.y[:, 0]}).to_csv(
        V, index=False
    )
    pd.DataFrame({"time_s": f.time, "load_n": f.u[:, 0], "displacement_m": f.y[:, 0]}).to_csv(
        L, index=False
    )
    film = tmp_path / "film.toml"
    code, out, err = _cli(
        ["actuator", "identify", "--voltage", str(V), "--load", str(L), "--name", "nlfilm",
         "--out", str(film), "--horizon", "128", "--hammerstein", "--json"],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    s = json.loads(out)
    # The far zero of the load fit (beyond the 3142 rad/s Nyquist frequency) is dropped: P2
    # has the true plant's relative degree 2 and P2⁻¹ is stable, so P1 comes from filtering.
    assert s["relative_degree_P2_after"] == 2 and s["p1_filtered"]
    prov = dict(load_ion(film).provenance)
    # The plant is a Hammerstein plant: the static map must beat the linear P2 on held-out data.
    lin, ham = float(prov["fit_P2_holdout_percent"]), float(prov["hammerstein_P2_holdout_percent"])
    assert ham > lin + 3.0, (lin, ham)
    # The film is the linear P1, P2: it must reproduce the true (nonlinear) plant where the
    # static map is linear to < 1 % (0.25 V: forces ≈ 0.2 mN ≪ f_s).
    code, out, err = _cli(
        ["actuator", "step", "--ion", str(film), "--voltage", "0.25", "--json"], capsys
    )
    assert code == 0, err
    got = json.loads(out)
    peak, t_peak = _true_step(0.25, nl)
    assert got["peak_displacement_m"] == pytest.approx(peak, rel=0.02)
    assert got["time_to_peak_s"] == pytest.approx(t_peak, rel=0.02)
