"""A measured film in every robot (issue 13): ion-model files and ``ipmc actuator identify``.

References: the true plant that made the "measured" records (an IonModel that is not a built-in
ion), simulated by the actuator model; exact equality for the file round trip.
"""

from __future__ import annotations

import json

import pandas as pd
import pytest

from _cli_inprocess import cli as _cli
from ipmc.actuator import IonModel, LinearActuator, get_ion, load_ion, mix
from ipmc.errors import DataError

pytestmark = pytest.mark.usefixtures("one_blas_thread")

TRUE = IonModel.from_parameters(
    "film_true", time_scale=1.6, gain=1.15, decay_free_fraction=0.25, resistance_scale=1.5
)


@pytest.mark.parametrize("ext", ["toml", "json"])
@pytest.mark.parametrize("which", ["Na", "Cs", "TEA", "mix", "tf", "true", "tau0"])
def test_ion_file_round_trip_is_exact(which, ext, tmp_path):
    import control

    models = {
        "mix": mix({"Na": 0.3, "TEA": 0.7}),
        "tf": IonModel.from_transfer_functions(
            "mine", control.tf([-1e-3, -2e-2], [1.0, 3.0, 5.0]), label="my film"
        ),
        "true": TRUE,
        # a reference time constant other than the default: the file must carry it
        "tau0": IonModel.from_parameters(
            "own_tau", time_scale=1.2, gain=1.0, decay_free_fraction=0.0, tau0=0.37
        ),
    }
    m = models.get(which) or get_ion(which)
    p = m.to_file(tmp_path / f"m.{ext}")
    back = load_ion(p)
    assert back == m
    assert back.tau0 == m.tau0
    assert get_ion(str(p)) == m  # a path wherever a name is accepted
    assert mix({str(p): 0.5, "Na": 0.5}).composition[0][0] == m.name


def _edit_and_load(tmp_path, edit, ext="toml"):
    import tomllib

    p = TRUE.to_file(tmp_path / f"good.{ext}")
    doc = tomllib.loads(p.read_text()) if ext == "toml" else json.loads(p.read_text())
    edit(doc["ion"]["film_true"], doc)
    q = tmp_path / "bad.json"
    q.write_text(json.dumps(doc))
    with pytest.raises(DataError) as exc:
        load_ion(q)
    return str(exc.value)


@pytest.mark.parametrize(
    "edit, key, problem",
    [
        (lambda e, d: e.__setitem__("colour", "red"), "ion.film_true", "unknown key"),
        (lambda e, d: d.__setitem__("colour", "red"), "(top level)", "unknown key(s) ['colour']"),
        (
            lambda e, d: e["circuit"].__setitem__("L", {"value": 1e-3, "unit": "H"}),
            "film_true.circuit",
            "unknown key(s) ['L']",
        ),
        (
            lambda e, d: e["P1_num"].__setitem__("value", [float("nan")]),
            "P1_num.value[0]",
            "finite",
        ),
        (lambda e, d: e["P2_den"].__setitem__("value", [1.0, -1.0, 5.0]), "P2_den", "unstable"),
        (lambda e, d: e["P1_num"].__setitem__("value", [1.0] * 9), "P1_num", "improper"),
        (lambda e, d: e.pop("circuit"), "circuit", "missing section"),
        (lambda e, d: e["circuit"]["R_s"].__setitem__("value", float("inf")), "R_s", "finite"),
        (lambda e, d: d.__setitem__("format_version", 9), "format_version", "reads"),
        (lambda e, d: e.__setitem__("label", 3), "label", "must be a string"),
        (lambda e, d: e.__setitem__("provenance", {"P1": 1}), "provenance", "string"),
    ],
)
def test_ion_file_validation_names_file_key_and_problem(tmp_path, edit, key, problem):
    msg = _edit_and_load(tmp_path, edit)
    assert "bad.json" in msg and key in msg and problem in msg, msg


def test_missing_ion_path_is_a_data_error(tmp_path):
    with pytest.raises(DataError, match="does not exist"):
        get_ion(str(tmp_path / "nope.toml"))


def test_measured_film_from_two_csv_files_drives_every_robot(tmp_path, capsys):
    # "Measured" records from a plant that is not a built-in ion (30 dB noise on displacement,
    # the current as the actuator model draws it), identified through the CLI; the film file
    # must reproduce the true plant's step (peak displacement and its time within 2 %) and run
    # the walker and the swimmer.
    from ipmc.identify import synthetic_experiment

    truth = TRUE.to_file(tmp_path / "truth.toml")
    N = 8000
    v = synthetic_experiment("voltage", N, seed=0, ion=str(truth))
    f = synthetic_experiment("load", N, seed=1, ion=str(truth))
    cur = LinearActuator(ion=TRUE).simulate(v.time, v.u[:, 0]).current
    V, L = tmp_path / "V.csv", tmp_path / "L.csv"
    pd.DataFrame(
        {"time_s": v.time, "voltage_v": v.u[:, 0], "displacement_m": v.y[:, 0], "current_a": cur}
    ).to_csv(V, index=False)
    pd.DataFrame({"time_s": f.time, "load_n": f.u[:, 0], "displacement_m": f.y[:, 0]}).to_csv(
        L, index=False
    )
    film = tmp_path / "film.toml"
    code, out, err = _cli(
        ["actuator", "identify", "--voltage", str(V), "--load", str(L), "--name", "myfilm",
         "--out", str(film), "--horizon", "128", "--json"],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    s = json.loads(out)
    assert s["circuit_measured"] and s["fit_P2_holdout_percent"] > 90
    m = load_ion(film)
    prov = dict(m.provenance)
    for k in (
        "voltage_data",
        "load_data",
        "dt_s",
        "order_P",
        "fit_P_holdout_percent",
        "date_utc",
        "ipmc_version",
    ):
        assert k in prov, k
    assert "sha256" in prov["voltage_data"]
    # the circuit is recovered from the current (noise-free): R_s = 1.5 × 15 Ω
    assert m.circuit.R_s == pytest.approx(22.5, rel=1e-3)

    def step(ion):
        code, out, err = _cli(["actuator", "step", "--ion", ion, "--json"], capsys)
        assert code == 0, err
        return json.loads(out)

    want, got = step(str(truth)), step(str(film))
    assert got["peak_displacement_m"] == pytest.approx(want["peak_displacement_m"], rel=0.02)
    assert got["time_to_peak_s"] == pytest.approx(want["time_to_peak_s"], rel=0.02)
    code, out, err = _cli(["walk", "--ion", str(film), "--steps", "2", "--json"], capsys)
    assert code == 0, err
    code, out, err = _cli(["swim", "--ion", str(film), "--duration", "2", "--json"], capsys)
    assert code == 0, err


def test_bad_film_inputs_one_line(tmp_path, capsys):
    p = TRUE.to_file(tmp_path / "nan.toml")
    p.write_text(p.read_text().replace("P1_num = { value = [", "P1_num = { value = [nan, ", 1))
    for args, msg in (
        (["actuator", "step", "--ion", str(tmp_path / "missing.toml")], "does not exist"),
        (["actuator", "step", "--ion", str(p)], "finite"),
        (["walk", "--ion", str(tmp_path / "missing.toml"), "--steps", "1"], "does not exist"),
    ):
        code, out, err = _cli(args, capsys)
        assert code == 1, (args, err)
        assert err.startswith("error: ") and msg in err and err.count("\n") == 1, err
