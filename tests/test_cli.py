"""The command line: actuator commands, reproduce, and error handling."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from ipmc.cli import app, main

runner = CliRunner()


def test_actuator_step_json():
    res = runner.invoke(app, ["actuator", "step", "--ion", "Na", "--voltage", "2.5", "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    # design.md §3: 5.18 mm peak from Eq. (8.1).
    assert summary["peak_displacement_m"] == pytest.approx(5.18e-3, rel=0.01)


def test_actuator_step_files(tmp_path):
    csv, png = tmp_path / "s.csv", tmp_path / "s.png"
    res = runner.invoke(
        app,
        [
            "actuator",
            "step",
            "--ion",
            "TEA",
            "--parallel",
            "4",
            "--series",
            "3",
            "--csv",
            str(csv),
            "--plot",
            str(png),
        ],
    )
    assert res.exit_code == 0, res.output
    df = pd.read_csv(csv)
    assert {"time_s", "displacement_m", "current_a"} <= set(df.columns)
    assert png.stat().st_size > 1000
    # provenance beside each output, named after it: never over another command's run.json
    assert json.loads((tmp_path / "s.run.json").read_text())["parameters"]["ion"] == "TEA"
    assert not (tmp_path / "run.json").exists()


def test_domain_error_is_one_line_exit_1(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["actuator", "step", "--voltage", "3.5"])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "electrolysis limit" in err and "Traceback" not in err


def test_usage_error_exit_2():
    res = runner.invoke(app, ["actuator", "step", "--voltage", "abc"])
    assert res.exit_code == 2


def test_reproduce_only_actuator_figures(tmp_path):
    res = runner.invoke(
        app,
        ["reproduce", "--quick", "--no-warmup", "--out", str(tmp_path)]
        + ["--only", "fig8_04", "--only", "fig8_06"],
    )
    assert res.exit_code == 0, res.output
    for name in (
        "fig8_04.png",
        "fig8_04.csv",
        "fig8_06.csv",
        "summary.json",
        "report.html",
        "run.json",
    ):
        assert (tmp_path / name).exists(), name
    html = (tmp_path / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 2
    # the progress table: the verdict column starts at the same place on every line
    lines = [ln for ln in res.output.splitlines() if ln.startswith(("figure", "fig8_"))]
    assert len(lines) == 3 and len({ln.index(ln.split()[1]) for ln in lines}) == 1


def test_reproduce_partial_run_merges_into_the_folder(tmp_path):
    # issue 14: `--only F` on a folder holding a run recomputes F and keeps every other figure
    # in summary.json and report.html (each figure's record is kept beside its files).
    base = ["reproduce", "--quick", "--no-warmup", "--out", str(tmp_path)]
    first = runner.invoke(app, [*base, "--only", "fig8_04,fig8_06"])  # comma-separated ids
    assert first.exit_code == 0, first.output
    before = json.loads((tmp_path / "summary.json").read_text())
    assert set(before["figures"]) == {"fig8_04", "fig8_06"}
    png04 = (tmp_path / "fig8_04.png").read_bytes()
    second = runner.invoke(app, [*base, "--only", "fig8_06"])
    assert second.exit_code == 0, second.output
    after = json.loads((tmp_path / "summary.json").read_text())
    assert set(after["figures"]) == {"fig8_04", "fig8_06"}
    assert after["figures"]["fig8_04"]["numbers"] == before["figures"]["fig8_04"]["numbers"]
    assert (tmp_path / "fig8_04.png").read_bytes() == png04  # not recomputed
    assert after["figures"]["fig8_06"]["time_utc"] >= before["figures"]["fig8_06"]["time_utc"]
    html = (tmp_path / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 2
    assert (tmp_path / "fig8_04.record.json").is_file()
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["parameters"]["recomputed"] == ["fig8_06"]
    assert run["parameters"]["figures_in_report"] == ["fig8_04", "fig8_06"]


def test_report_tables_are_html_with_rounded_numbers_and_units():
    from ipmc.figures.report import _numbers_table, split_unit

    table = _numbers_table({"peak_displacement_m": 0.0051812345678, "n_states": 7})
    assert "<thead>" in table and "{" not in table
    assert "0.005181" in table and "0.0051812345678" not in table  # 4 significant digits
    assert "<td>m</td>" in table and ">7<" in table
    assert split_unit("speed_m_per_s") == ("speed", "m/s")
    assert split_unit("phase_margin_deg") == ("phase margin", "°")
    assert split_unit("peak_current_a_still_10min") == ("peak current (still, 10min)", "A")


def test_walk_json_names_walk_and_gait_quantities_apart():
    # issue 18: the plain keys average the simulated walk, the gait_* keys are the gait's.
    # Second method: a walk started on the gait (--from-gait) must average to the gait's own
    # speed and electrical power (a periodic orbit repeats exactly; tolerance for the
    # kernel's event location only).
    args = ["walk", "--from-gait", "--steps", "8", "--json"]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["speed_m_per_s"] == pytest.approx(out["gait_speed_m_per_s"], rel=1e-4)
    assert out["mechanical_power_w"] == pytest.approx(out["gait_mechanical_power_w"], rel=1e-3)
    assert out["mean_power_w"] == out["electrical_power_w"]  # deprecated alias, one release
    assert isinstance(out["n_steps"], int)


def test_walk_on_the_gait_averages_the_gaits_electrical_power():
    # Same second method as above for the electrical power (v·i averaged over the steps):
    # the gait's circuit states start on their periodic orbit (Gait.circuit), so neither
    # side holds a charging transient (it was 1.277 vs 1.118 J per step before).
    r = runner.invoke(app, ["walk", "--from-gait", "--steps", "8", "--json"])
    out = json.loads(r.stdout)
    assert out["electrical_power_w"] == pytest.approx(out["gait_electrical_power_w"], rel=1e-4)
