"""``ipmc reproduce --quick`` end to end, and its report opened in a real browser.

The report is built once per test session by the ``quick_report`` fixture (conftest.py) and
shared with the figure tests of every topic. The browser test drives Debian's headless Chromium
through selenium and is skipped, with the reason, where Chromium, its driver or selenium is
absent (``.ci/run`` installs them).
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from ipmc.figures import load_all

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")


def test_quick_reproduce_writes_every_figure(quick_report):
    registry = load_all()
    summary = json.loads((quick_report / "summary.json").read_text())
    assert summary["quick"] is True and summary["failed"] == []
    assert set(summary["figures"]) == set(registry)
    for fig_id, spec in registry.items():
        assert (quick_report / f"{fig_id}.png").stat().st_size > 1000, fig_id
        df = pd.read_csv(quick_report / f"{fig_id}.csv")
        assert len(df) > 0, fig_id
        assert set(spec.columns) <= set(df.columns), (fig_id, spec.columns, list(df.columns))
        entry = summary["figures"][fig_id]
        assert entry["verdict"] in {"reproduced", "reproduced qualitatively", "differs", "new"}
        # issue 19: every record states its ion route; the default run is the estimated one
        expected = {"route": "estimated", "none": "not applicable"}.get(spec.ions)
        assert entry["ion_model"] == (expected or "both (estimated and physics)"), fig_id
        assert entry["numbers"], f"{fig_id} reports no key numbers"
    assert (quick_report / "report.html").exists() and (quick_report / "run.json").exists()


def _driver():
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
    if not (CHROMIUM.exists() and CHROMEDRIVER.exists()):
        pytest.skip("Debian's chromium and chromium-driver are not installed")
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
    ):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=opts)


def test_report_renders_in_headless_chromium(quick_report, tmp_path):
    driver = _driver()
    try:
        driver.set_page_load_timeout(60)
        driver.get((quick_report / "report.html").resolve().as_uri())
        images = driver.execute_script(
            "return Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth]);"
        )
        registry = load_all()
        assert len(images) == len(registry)
        for alt, complete, width in images:
            assert complete and width > 0, f"image {alt} did not load"
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        assert errors == [], errors
        sections = driver.execute_script("return document.querySelectorAll('h2[id]').length;")
        assert sections >= len(registry)
        driver.save_screenshot(str(tmp_path / "report.png"))
    finally:
        driver.quit()


def test_report_is_self_contained(quick_report):
    html = (quick_report / "report.html").read_text()
    assert "src='http" not in html and 'src="http' not in html
    assert html.count("data:image/png;base64,") == len(load_all())


@pytest.mark.skipif(shutil.which("ipmc") is None, reason="console script not installed")
def test_console_script_version():
    proc = subprocess.run(["ipmc", "--version"], capture_output=True, text=True, timeout=60)
    import ipmc

    # The installed distribution's version (importlib.metadata), as `ipmc --version` prints it.
    assert proc.returncode == 0 and proc.stdout.strip() == ipmc.__version__


# --- issue 19: `--ion-model physics` --------------------------------------------------------


def _physics_rise_times(duration_s: float) -> dict[str, float]:
    """Rise times of the 2.5 V step of each physics ion, built here straight from
    ``IonModel.from_physics`` (not through the files the CLI writes)."""
    from ipmc.actuator import IonModel, LinearActuator
    from ipmc.actuator.physics import FilmPhysics

    return {
        ion: LinearActuator(ion=IonModel.from_physics(FilmPhysics.for_ion(ion)))
        .step(2.5, duration=duration_s, dt=1e-3)
        .summary()["rise_time_s"]
        for ion in ("Na", "Cs", "TEA")
    }


def test_reproduce_ion_model_physics_changes_fig8_06_as_the_physics_predicts(tmp_path):
    from typer.testing import CliRunner

    from ipmc.actuator import LinearActuator
    from ipmc.cli import app

    runner = CliRunner()
    base = ["reproduce", "--quick", "--no-warmup", "--out", str(tmp_path), "--only"]
    est = runner.invoke(app, [*base, "fig8_04,fig8_06"])
    assert est.exit_code == 0, est.output
    before = json.loads((tmp_path / "summary.json").read_text())["figures"]
    phys = runner.invoke(app, [*base, "fig8_06", "--ion-model", "physics"])
    assert phys.exit_code == 0, phys.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    after = summary["figures"]
    # the record of each figure says its route; fig8_04 (the Na+ Eq. 8.1 unit) uses none
    assert after["fig8_06"]["ion_model"] == "physics"
    assert before["fig8_06"]["ion_model"] == "estimated"
    assert after["fig8_04"]["ion_model"] == "not applicable"
    assert json.loads((tmp_path / "fig8_06.record.json").read_text())["ion_model"] == "physics"
    assert summary["ion_model"] == "physics" and summary["mixed_ion_models"] == {}
    # second method: the physics ions' step responses computed here, independently of the
    # CLI's ion files, give the figure's rise times (quick: 10 s horizon), and the physics
    # predicts the Fig. 8.6 order Na < Cs < TEA
    ref = _physics_rise_times(10.0)
    for ion, t_r in ref.items():
        assert after["fig8_06"]["numbers"][f"rise_time_s_{ion}"] == pytest.approx(t_r, rel=1e-9)
    assert ref["Na"] < ref["Cs"] < ref["TEA"]
    # ... and they differ from the estimated route, whose numbers are those of ions.toml
    for ion in ("Cs", "TEA"):
        est_rise = LinearActuator(ion=ion).step(2.5, duration=10.0, dt=1e-3).summary()
        assert before["fig8_06"]["numbers"][f"rise_time_s_{ion}"] == pytest.approx(
            est_rise["rise_time_s"], rel=1e-9
        )
        assert abs(ref[ion] / est_rise["rise_time_s"] - 1) > 0.05, ion
    html = (tmp_path / "report.html").read_text()
    assert "Ion models:</b> physics" in html and "Ion models:</b> not applicable" in html
    assert sorted(p.name for p in (tmp_path / "ions").iterdir()) == sorted(
        f"{i}_physics{kind}.toml" for i in ("Na", "Cs", "TEA") for kind in ("", "_robot")
    )
    run = json.loads((tmp_path / "run.json").read_text())["parameters"]
    assert run["ion_model"] == "physics" and run["ion_files"]["Na"] == "Na_physics.toml"


def test_reproduce_unknown_ion_model_is_one_clear_line(tmp_path, capsys):
    from ipmc.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--no-warmup", "--out", str(tmp_path), "--ion-model", "guess"])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert "--ion-model must be one of estimated, physics, got 'guess'" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_report_flags_a_folder_mixing_ion_routes(tmp_path):
    # a partial run with another --ion-model keeps the other figures: the report must say so
    from ipmc.figures.registry import FigureRecord
    from ipmc.figures.report import mixed_ion_routes, write_report, write_summary

    load_all()  # the registry says which figures follow a route

    def rec(fig_id, route):
        return FigureRecord(
            id=fig_id, title=fig_id, claim="", ok=True, seconds=0.0, ion_model=route
        )

    same = [rec("fig8_04", "not applicable"), rec("fig8_06", "physics"), rec("fig8_23", "physics")]
    assert mixed_ion_routes(same) == {}
    mixed = [*same[:2], rec("fig8_23", "estimated"), rec("fig_physics_ions", "both")]
    assert mixed_ion_routes(mixed) == {"physics": ["fig8_06"], "estimated": ["fig8_23"]}
    # an old record of a routed figure (no ion_model) was computed before routes existed
    assert mixed_ion_routes([same[1], rec("fig8_21", "")]) == {
        "physics": ["fig8_06"],
        "not recorded": ["fig8_21"],
    }
    write_summary(tmp_path, mixed, quick=True, ion_model="estimated")
    doc = json.loads((tmp_path / "summary.json").read_text())
    assert doc["mixed_ion_models"] == {"physics": ["fig8_06"], "estimated": ["fig8_23"]}
    assert doc["ion_models"]["fig8_04"] == "not applicable"
    html = write_report(tmp_path, mixed, quick=True, ion_model="estimated").read_text()
    assert "mixed ion routes" in html and "physics: fig8_06; estimated: fig8_23" in html
    clean = write_report(tmp_path, same, quick=True, ion_model="physics").read_text()
    assert "mixed ion routes" not in clean


@pytest.mark.slow
def test_fig8_23_physics_peak_current_is_the_contact_resistance_spike(tmp_path):
    # physics route: a 2 V step first draws V/R_s through every film's C1 (the biproper
    # admittance's direct term), so the "peak current" of Fig. 8.23 is 4 V / R_s of each
    # physics ion -- nearly the same for TEA+ and Na+ -- and the chapter's rise is not seen
    from typer.testing import CliRunner

    from ipmc.actuator import IonModel
    from ipmc.actuator.physics import FilmPhysics
    from ipmc.cli import app

    res = CliRunner().invoke(
        app,
        ["reproduce", "--quick", "--no-warmup", "--out", str(tmp_path), "--only", "fig8_23"]
        + ["--ion-model", "physics"],
    )
    assert res.exit_code == 0, res.output
    entry = json.loads((tmp_path / "summary.json").read_text())["figures"]["fig8_23"]
    assert entry["ion_model"] == "physics"
    for ion in ("Na", "TEA"):
        r_s = IonModel.from_physics(FilmPhysics.for_ion(ion)).circuit.R_s
        assert entry["numbers"][f"peak_current_a_{ion}"] == pytest.approx(4 * 2.0 / r_s, rel=1e-3)
    assert entry["numbers"]["peak_current_rises_tea_to_na"] is False
    assert entry["verdict"] == "differs"
