"""Fig. 8.17 (chapter §8.4.3): the doping-effect point function, the claim checks, the figure.

References: (1) the walk's electrical power against a second method — the free actuator
(ipmc.actuator.LinearActuator.simulate, no walker) under the same square wave, as the chapter
states that "the input current for the actuator is almost irrelevant to the walking
pattern"; (2) walk_point against a direct simulate_walk call with the chapter's setup;
(3) the claim checks against hand-built tables whose answers are known; (4) the sweep's table
is the same on local processes as serially.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from ipmc.actuator import LinearActuator
from ipmc.errors import ParameterError
from ipmc.figures.doping_walk import CSV_COLUMNS, chapter_claims, doping_walk_table
from ipmc.walker import SquareWave, WalkerParams, simulate_walk
from ipmc.walker.doping_sweep import walk_point


def _free_actuator_power(ion: str, frequency_hz: float, cycles: int = 40) -> float:
    """Mean v·i [W] of the 4 × 3 array alone under ±2.5 V, over the last half of the cycles."""
    act = LinearActuator(ion=ion, n_parallel=4, n_series=3)
    period = 1.0 / frequency_hz
    t = np.arange(0.0, cycles * period, period / 400)
    v = np.where((t / period) % 1.0 < 0.5, 2.5, -2.5)
    res = act.simulate(t, v)
    return float(np.mean(res.power[t >= (cycles // 2) * period]))


@pytest.mark.parametrize(("ion", "frequency_hz"), [("Na", 3.5), ("Cs", 2.0), ("TEA", 1.0)])
def test_walk_power_equals_free_actuator_power(ion, frequency_hz):
    # §8.4.3: the current hardly depends on the walking pattern, so the electrical power of a
    # walk must equal the free actuator's within a few % (the walk averages over whole
    # steps, not whole drive cycles, and the legs' motion adds a small back-EMF).
    walk = walk_point(ion=ion, leg_mass_kg=0.005, frequency_hz=frequency_hz)
    ref = _free_actuator_power(ion, frequency_hz)
    assert walk["power_w"] == pytest.approx(ref, rel=0.06)


def test_walk_point_matches_direct_simulation():
    out = walk_point(ion="Cs", leg_mass_kg=0.005, frequency_hz=2.5, n_strides=10, start="rest")
    assert out["started_on"] == "rest" and out["gait_found"] is False
    params = dataclasses.replace(WalkerParams.chapter(), m_leg=0.005)
    res = simulate_walk(
        params,
        LinearActuator(ion="Cs", n_parallel=4, n_series=3),
        SquareWave(period=0.4, amplitude=2.5),
        n_steps=20,
    )
    s = res.summary()
    assert out["n_steps"] == s["n_steps"]
    assert out["fell"] is bool(s["fell"])
    assert out["status"] == ("fell" if s["fell"] else "ok")
    # 20 steps completed, so walk_point must report the summary's averages (an `if` here
    # would skip the comparison whenever the averaging silently changed)
    assert out["averaged_over"] == "second half of the steps"
    assert out["speed_m_per_s"] == s["speed_m_per_s"]
    assert out["power_w"] == s["mean_power_w"]
    # speed is distance over time: bounded by a step length per step period
    assert 0 <= out["speed_m_per_s"] < 1.0


def test_walk_point_validates():
    with pytest.raises(ParameterError, match="frequency_hz"):
        walk_point(ion="Na", leg_mass_kg=0.005, frequency_hz=0.0)
    with pytest.raises(ParameterError, match="amplitude_v"):
        walk_point(ion="Na", leg_mass_kg=0.005, frequency_hz=2.0, amplitude_v=3.5)
    with pytest.raises(ParameterError, match="leg_mass_kg"):
        walk_point(ion="Na", leg_mass_kg=-1.0, frequency_hz=2.0)
    with pytest.raises(ParameterError, match="start must be"):
        walk_point(ion="Na", leg_mass_kg=0.005, frequency_hz=2.0, start="gate")


def test_walk_started_on_a_stable_gait_keeps_the_gaits_speed():
    # Second method: the period-1 gait's speed from the stride map's fixed point
    # (ipmc.walker.find_gait) against the average speed of the 60-step walk started on it.
    # m = 1 g, Na⁺, 2 Hz lies in the entrainment band of the current walker model.
    from ipmc.walker import find_gait

    out = walk_point(ion="Na", leg_mass_kg=0.001, frequency_hz=2.0)
    assert out["started_on"] == "gait" and out["gait_stable"], out["gait_note"]
    params = dataclasses.replace(WalkerParams.chapter(), m_leg=0.001)
    gait = find_gait(
        params,
        LinearActuator(ion="Na", n_parallel=4, n_series=3),
        SquareWave(period=0.5, amplitude=2.5),
    )
    assert out["fell"] is False and out["entrained"] is True
    assert out["speed_m_per_s"] == pytest.approx(gait.speed, rel=1e-3)
    # and its power is that of the free actuator under the same drive (chapter §8.4.3)
    assert out["power_w"] == pytest.approx(_free_actuator_power("Na", 2.0), rel=0.05)


def _table(rows):
    return pd.DataFrame(rows, columns=CSV_COLUMNS)


def test_claim_checks_on_known_tables():
    f = [1.0, 2.0, 3.0]
    rows = []
    for k, fr in enumerate(f):  # Na faster and hungrier than Cs at 5 g
        rows.append(("Na", 0.005, fr, 0.030 + 0.001 * k, 3.0, False))
        rows.append(("Cs", 0.005, fr, 0.020, 2.0, False))
        rows.append(("Na", 0.001, fr, 0.0, 3.0, True))
        rows.append(("Cs", 0.001, fr, 0.010 * (k + 1), 1.0, False))  # span 3×, low power
    c = chapter_claims(_table(rows))
    assert all(v["holds"] for v in c.values() if "holds" in v)
    assert c["extra_na_faster_same_frequency_1g"]["n_frequencies_both_walk"] == 0
    assert c["na_higher_top_speed"]["top_speed_na_m_per_s"] == pytest.approx(0.032)
    assert c["cs_wide_range_low_power_1g"]["speed_span_max_over_min"] == pytest.approx(3.0)
    # the opposite world: Cs faster, Na cheaper, Cs falls at 1 g
    flipped = [
        (
            ion,
            m,
            fr,
            (0.02 if ion == "Na" else 0.03),
            (1.0 if ion == "Na" else 2.0),
            m == 0.001 and ion == "Cs",
        )
        for ion, m, fr, *_ in rows
    ]
    c = chapter_claims(_table(flipped))
    assert not any(v["holds"] for v in c.values() if "holds" in v)
    # a fallen fast walk does not count as a top speed
    rows2 = [
        ("Na", 0.005, 1.0, 0.05, 3.0, True),
        ("Na", 0.005, 2.0, 0.01, 3.0, False),
        ("Cs", 0.005, 1.0, 0.02, 2.0, False),
        ("Cs", 0.005, 2.0, 0.02, 2.0, False),
    ]
    assert not chapter_claims(_table(rows2))["na_higher_top_speed"]["holds"]


def test_sweep_table_same_on_processes_as_serial(tmp_path):
    kw = {"ions": ("Na", "TEA"), "leg_masses_kg": (0.005,), "n_freq": 3, "n_strides": 4}
    a = doping_walk_table(executor="serial", store=tmp_path / "s.sqlite", **kw)
    b = doping_walk_table(executor="processes", workers=2, store=tmp_path / "p.sqlite", **kw)
    drop = ["duration_s", "finished_utc"]
    pd.testing.assert_frame_equal(a.drop(columns=drop), b.drop(columns=drop))
    assert len(a) == 6 and set(a["status"]) <= {"ok", "fell"}


def test_fig8_17_quick(quick_report, quick_record):
    # the figure of the shared ``reproduce --quick`` run (conftest.py)
    rec = quick_record("fig8_17")
    assert rec.ok, rec.error
    df = pd.read_csv(quick_report / "fig8_17.csv")
    assert list(df.columns) == CSV_COLUMNS
    # every walk is kept, fallen or not: 3 ions × 2 masses × 13 frequencies
    assert len(df) == 3 * 2 * 13
    assert set(df["ion"]) == {"Na", "Cs", "TEA"}
    assert set(df["leg_mass_kg"]) == {0.005, 0.001}
    assert df["fell"].dtype == bool
    assert np.isclose(df["frequency_hz"].min(), 1.0) and np.isclose(df["frequency_hz"].max(), 4.0)
    assert (df["power_w"] > 0).all() and (df["speed_m_per_s"] >= 0).all()
    # one CSV row recomputed by calling walk_point directly (same quick horizon of 15
    # strides): a plumbing check that the sweep stores what the point function returns —
    # the same code, so not a second method; the physics checks are the power tests above
    row = df[(df["ion"] == "TEA") & (df["leg_mass_kg"] == 0.005)].iloc[4]
    direct = walk_point(
        ion="TEA", leg_mass_kg=0.005, frequency_hz=row["frequency_hz"], n_strides=15
    )
    assert row["speed_m_per_s"] == pytest.approx(direct["speed_m_per_s"], rel=1e-12)
    assert row["power_w"] == pytest.approx(direct["power_w"], rel=1e-12)
    # power ordering follows the free actuator's at each frequency (Na⁺ > Cs⁺ > TEA⁺)
    p = df[df["leg_mass_kg"] == 0.005].pivot(index="frequency_hz", columns="ion", values="power_w")
    ref = {ion: _free_actuator_power(ion, 2.5) for ion in ("Na", "Cs", "TEA")}
    assert ref["Na"] > ref["Cs"] > ref["TEA"]
    assert ((p["Na"] > p["Cs"]) & (p["Cs"] > p["TEA"])).all()
    numbers = rec.numbers
    assert set(numbers["claims"]) == {
        "na_faster_same_frequency",
        "na_higher_top_speed",
        "na_more_power",
        "cs_wide_range_low_power_1g",
    }
    assert numbers["claims"]["na_more_power"] is True
    assert rec.verdict in ("reproduced qualitatively", "differs")
    assert "Fallen walks are marked" in rec.note
    assert (quick_report / "fig8_17.png").stat().st_size > 10_000
    walks = pd.read_csv(quick_report / "fig8_17_walks.csv")
    assert {"fall_reason", "n_steps", "entrained", "status", "started_on"} <= set(walks.columns)


def test_cli_sweep_of_the_walker_from_toml(tmp_path):
    from ipmc.cli import main
    from ipmc.sweep import load_results

    cfg = tmp_path / "fig8_17.toml"
    cfg.write_text(
        """
[sweep]
function = "ipmc.walker.doping_sweep:walk_point"
executor = "serial"

[grid]
ion = ["Na", "Cs"]
frequency_hz = [2.0, 3.0]

[fixed]
leg_mass_kg = 0.005
n_strides = 3
""",
        encoding="utf-8",
    )
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "run", str(cfg), "--json"])
    assert exc.value.code in (0, None)
    df = load_results(tmp_path / "fig8_17.sqlite")
    assert df[["ion", "frequency_hz"]].values.tolist() == [
        ["Na", 2.0],
        ["Na", 3.0],
        ["Cs", 2.0],
        ["Cs", 3.0],
    ]
    direct = walk_point(ion="Cs", leg_mass_kg=0.005, frequency_hz=3.0, n_strides=3)
    assert df.loc[3, "power_w"] == direct["power_w"]
    assert df.loc[3, "status"] == direct["status"]


@pytest.mark.parametrize("module", ["ipmc.walker.doping_sweep", "ipmc.figures.doping_walk"])
def test_docstring_examples(module):
    import doctest
    import importlib

    mod = importlib.import_module(module)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0 and res.attempted > 0, res


def test_fig8_17_plot_keeps_falls_and_free_walks_off_the_lines():
    # a hand-built table: Na entrained at 1, 2, 4 Hz, fell at 3 Hz, not entrained at 5 Hz
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ipmc.figures.doping_walk import _plot

    f = [1.0, 2.0, 3.0, 4.0, 5.0]
    df = pd.DataFrame(
        {
            "ion": ["Na"] * 5 + ["Cs"] * 5,
            "leg_mass_kg": [0.005] * 10,
            "frequency_hz": f * 2,
            "speed_m_per_s": [0.01, 0.02, 0.005, 0.03, 0.025] + [0.01] * 5,
            "power_w": [1.0] * 5 + [0.5] * 5,
            "fell": [False, False, True, False, False] + [False] * 5,
            "entrained": [True, True, False, True, False] + [True] * 5,
        }
    )
    fig = _plot(df)
    ax_a, ax_b = fig.axes[:2]
    lines = [ln for ln in ax_a.get_lines() if ln.get_linestyle() not in ("None", "none", "")]
    na = lines[0]
    y = np.asarray(na.get_ydata(), float)
    # the line is broken (NaN) at the fall and at the walk that is not entrained
    assert np.isnan(y[2]) and np.isnan(y[4])
    assert y[[0, 1, 3]] == pytest.approx([10.0, 20.0, 30.0])
    for k, ax in enumerate(fig.axes):
        assert ax.get_title(loc="left").startswith(f"({'ab'[k]}) ")  # one letter per panel
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert labels == ["Na⁺", "Cs⁺"]  # the ion legend on every panel
    kinds = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("fell" in k for k in kinds) and any("not entrained" in k for k in kinds)
    plt.close(fig)
