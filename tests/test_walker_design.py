"""Doping-effect measure, design search and design files (issue 16, parts 1–2).

References: (1) the measure against gaits computed by hand with ipmc.walker.find_gait and the
scores re-derived from them with plain arithmetic; (2) the search against the known optimum
of a cheap synthetic bowl (tests/_design_points.py) run through the same code path
(differential evolution → one run_sweep per generation → store); (3) resume: a logged point
function shows that an interrupted search recomputes nothing and ends where an uninterrupted
one does; (4) a design file round-trips exactly; (5) the shipped design's recorded scores are
re-derived from scratch.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import _design_points
from ipmc.actuator import LinearActuator
from ipmc.errors import DataError, ParameterError
from ipmc.walker import SquareWave, WalkerParams, find_gait
from ipmc.walker.design import (
    DEFAULT_BOUNDS,
    MAX_UNITS,
    WalkerDesign,
    design_for_doping,
    shipped_design,
)
from ipmc.walker.doping_effect import doping_effect

LIGHT = WalkerParams.chapter(m_leg=0.001)  # 1 g legs: stable gaits of both ions at 2–2.25 Hz


def test_doping_effect_matches_hand_computed_gaits():
    freqs = (2.0, 2.25)
    e = doping_effect(LIGHT, 4, 3, frequencies=freqs)
    hand = {}
    for ion in ("Na", "Cs"):
        act = LinearActuator(ion=ion, n_parallel=4, n_series=3)
        for f in freqs:
            g = find_gait(LIGHT, act, SquareWave(period=1 / f, amplitude=2.5))
            # entrained 1:1: a stride (two steps) per drive period
            assert 2 * g.step_period == pytest.approx(1 / f, rel=1e-6)
            hand[ion, f] = g
    t = e.table.set_index(["ion", "frequency_hz"])
    for (ion, f), g in hand.items():
        row = t.loc[(ion, f)]
        assert row["status"] == ("stable" if g.spectral_radius < 1 else "unstable")
        assert row["spectral_radius"] == pytest.approx(g.spectral_radius, rel=1e-6)
        assert row["speed_m_per_s"] == pytest.approx(g.speed, rel=1e-9)
        assert row["step_length_m"] == pytest.approx(g.step_length, rel=1e-9)
        p = g.electrical_energy / g.step_period
        assert row["power_w"] == pytest.approx(p, rel=1e-9)
        # cost of transport P / (M g v) with M = m_hip + 2 m_leg = 12 g
        assert row["cost_of_transport"] == pytest.approx(p / (0.012 * 9.81 * g.speed), rel=1e-9)
    s = e.scores()
    stable = all(g.stable for g in hand.values())
    assert stable  # both ions walk stably at both frequencies (the premise of the scores)
    assert s["shared_band_width_hz"] == pytest.approx(0.25)
    v = {k: g.speed for k, g in hand.items()}
    p = {k: g.electrical_energy / g.step_period for k, g in hand.items()}
    faster = [v["Na", f] > 1.01 * v["Cs", f] for f in freqs]
    assert s["fraction_first_faster"] == pytest.approx(np.mean(faster))
    assert s["mean_speed_ratio"] == pytest.approx(np.mean([v["Na", f] / v["Cs", f] for f in freqs]))
    assert s["mean_power_ratio"] == pytest.approx(np.mean([p["Na", f] / p["Cs", f] for f in freqs]))
    assert s["first_more_power_everywhere"] is all(p["Na", f] > 1.01 * p["Cs", f] for f in freqs)
    assert s["speed_min_2_m_per_s"] == pytest.approx(min(v["Cs", f] for f in freqs))
    assert s["speed_max_1_m_per_s"] == pytest.approx(max(v["Na", f] for f in freqs))
    # a 0.25 Hz band is narrower than the 0.5 Hz the criterion asks: not doping-effective
    assert s["doping_effective"] is False


def test_falls_and_non_entrained_walks_are_kept_apart():
    # the printed 5 g walker: no 1:1 gait at 1.5 Hz; a walk from rest decides fell/not entrained
    e = doping_effect(WalkerParams.chapter(), 4, 3, frequencies=(1.5,))
    row = e.table.iloc[0]
    assert row["status"] in ("not_entrained", "fell")
    if row["status"] == "fell":
        assert math.isnan(row["speed_m_per_s"])  # a fall has no speed, never 0
    s = e.scores()
    assert s["n_shared_band"] == 0 and s["shared_band_width_hz"] == 0.0
    assert math.isnan(s["speed_min_1_m_per_s"])  # no stable gait: no entrained speed range
    assert s["n_stable_1"] + s["n_unstable_1"] + s["n_not_entrained_1"] + s["n_fell_1"] == 1


def test_doping_effect_validates():
    with pytest.raises(ParameterError, match="frequencies"):
        doping_effect(LIGHT, 4, 3, frequencies=(2.0, 1.0))
    with pytest.raises(ParameterError, match="amplitude_v"):
        doping_effect(LIGHT, 4, 3, amplitude_v=3.5)
    with pytest.raises(ParameterError, match="two counterions"):
        doping_effect(LIGHT, 4, 3, ions=("Na",))


def test_search_finds_known_optimum_of_synthetic_objective():
    s = design_for_doping(
        budget=1400, popsize=10, seed=3, executor="serial", evaluate=_design_points.synthetic
    )
    x = s.best.variables()
    for k, v in _design_points.OPTIMUM.items():
        if k in ("n_parallel", "n_series"):
            assert x[k] == v, k  # integrality: the exact unit counts
        else:
            assert abs(x[k] - v) < 0.05 * _design_points.SCALE[k], (k, x[k], v)
    assert s.best.scores["loss"] < 1e-2
    # nothing above MAX_UNITS was simulated: such candidates are ranked without a call
    h = s.history
    big = h["n_parallel"] * h["n_series"] > MAX_UNITS
    assert (h.loc[big, "merit"] <= -1e3).all()
    assert s.n_computed == int((~big).sum()) - int(h[~big].duplicated("candidate").sum())


def test_interrupted_search_resumes_without_recomputing(tmp_path, monkeypatch):
    log = tmp_path / "log.txt"
    monkeypatch.setenv("IPMC_DESIGN_TEST_LOG", str(log))
    monkeypatch.setenv("IPMC_DESIGN_TEST_STOP_AFTER", "100")
    kw = dict(budget=280, popsize=5, seed=7, executor="serial")
    fn = "_design_points:synthetic_interruptible"
    with pytest.raises(KeyboardInterrupt):
        design_for_doping(store=tmp_path / "s.sqlite", evaluate=fn, **kw)
    assert len(log.read_text().splitlines()) == 100
    monkeypatch.setenv("IPMC_DESIGN_TEST_STOP_AFTER", "0")
    resumed = design_for_doping(store=tmp_path / "s.sqlite", evaluate=fn, **kw)
    lines = log.read_text().splitlines()
    assert len(lines) == len(set(lines))  # no candidate was computed twice
    assert resumed.n_computed == len(lines) - 100
    # and it ends exactly where an uninterrupted search ends
    log.unlink()
    fresh = design_for_doping(store=tmp_path / "f.sqlite", evaluate=fn, **kw)
    assert fresh.best.variables() == resumed.best.variables()
    assert fresh.n_computed == len(lines)
    # re-running the finished search computes nothing
    again = design_for_doping(store=tmp_path / "f.sqlite", evaluate=fn, **kw)
    assert again.n_computed == 0 and again.best.variables() == fresh.best.variables()


def test_search_validates_bounds():
    with pytest.raises(ParameterError, match="unknown design variable"):
        design_for_doping({**DEFAULT_BOUNDS, "tail": (0, 1)}, budget=100)
    with pytest.raises(ParameterError, match="n_parallel"):
        design_for_doping({**DEFAULT_BOUNDS, "n_parallel": (0.5, 4)}, budget=100)
    with pytest.raises(ParameterError, match="objective"):
        design_for_doping(objective="fastest", budget=100)


def test_design_file_round_trips(tmp_path):
    d = WalkerDesign(
        params=WalkerParams(m_leg=0.0012345, m_hip=0.0211, a=0.0713, b=0.0321, r_hip=0.00912),
        n_parallel=7,
        n_series=2,
        scores={"shared_band_width_hz": 0.75, "doping_effective": True, "n_shared_band": 4},
        provenance={"seed": 5, "method": "differential evolution", "frequencies_hz": [1.0, 4.0]},
    )
    back = WalkerDesign.from_file(d.to_file(tmp_path / "d.toml"))
    assert back == d
    assert back.params == d.params  # every float exactly (repr round trip)
    assert back.scores == d.scores and back.provenance == d.provenance
    a = back.actuator("Cs")
    ref = LinearActuator(ion="Cs", n_parallel=7, n_series=2)
    assert a.n_parallel == 7 and a.n_series == 2 and a.ion == "Cs"
    assert np.allclose(a.compliance_tf.num[0][0], ref.compliance_tf.num[0][0])
    bad = tmp_path / "bad.toml"
    bad.write_text("[walker]\nm_leg = 0.005\n")
    with pytest.raises(DataError, match="actuator"):
        WalkerDesign.from_file(bad)
    with pytest.raises(DataError, match="does not exist"):
        WalkerDesign.from_file(tmp_path / "missing.toml")


def test_shipped_design_scores_rederived_from_scratch():
    d = shipped_design()
    prov = d.provenance
    assert {"seed", "budget", "date_utc", "method", "objective"} <= set(prov)
    lo, hi, n = prov["frequencies_hz"]
    freqs = tuple(float(f) for f in np.round(np.linspace(lo, hi, int(n)), 6))
    e = doping_effect(d.params, d.n_parallel, d.n_series, ions=prov["ions"], frequencies=freqs)
    s = e.scores()
    for k in ("shared_band_width_hz", "n_shared_band", "n_stable_1", "n_stable_2"):
        assert s[k] == d.scores[k], k
    for k in ("fraction_first_faster", "mean_speed_ratio", "mean_power_ratio"):
        assert s[k] == pytest.approx(d.scores[k], rel=1e-6), k
    assert s["doping_effective"] == d.scores["doping_effective"]


def _cli(args):
    from ipmc.cli import main

    with pytest.raises(SystemExit) as exc:
        main(args)
    return exc.value.code


def test_cli_walk_accepts_a_design_file(tmp_path, capsys):
    import json

    d = WalkerDesign(params=LIGHT, n_parallel=4, n_series=3).to_file(tmp_path / "d.toml")
    code = _cli(
        ["walk", "--params", str(d), "--drive", "square:period=0.5", "--find-gait", "--json"]
    )
    assert code in (0, None)
    out = json.loads(capsys.readouterr().out)
    g = find_gait(
        LIGHT,
        LinearActuator(ion="Na", n_parallel=4, n_series=3),
        SquareWave(period=0.5, amplitude=2.5),
    )
    assert out["spectral_radius"] == pytest.approx(g.spectral_radius, rel=1e-9)
    assert _cli(["walk", "--params", str(tmp_path / "missing.toml")]) == 1
    assert "does not exist" in capsys.readouterr().err


def test_cli_walk_mission(tmp_path, capsys):
    import json

    from ipmc.doping import simulate_mission

    d = WalkerDesign(params=LIGHT, n_parallel=4, n_series=3).to_file(tmp_path / "d.toml")
    m = tmp_path / "m.toml"
    m.write_text(
        'film_ion = "Na"\nfrequency_hz = 2.0\nupdate_s = 1200.0\ndesign = "d.toml"\n'
        '[[phase]]\nkind = "bath"\nbath = "Cs"\nminutes = 20\n',
        encoding="utf-8",
    )
    assert _cli(["walk", "--mission", str(m), "--json", "--csv", str(tmp_path / "m.csv")]) in (
        0,
        None,
    )
    out = json.loads(capsys.readouterr().out)
    ref = simulate_mission(
        WalkerDesign.from_file(d),
        "Na",
        [{"kind": "bath", "minutes": 20, "bath": "Cs"}],
        frequency_hz=2.0,
        update_s=1200.0,
    ).summary()
    assert out["x_Cs_final"] == pytest.approx(ref["x_Cs_final"], rel=1e-12)
    assert (tmp_path / "m.csv").is_file() and (
        tmp_path / "m.run.json"
    ).is_file()  # <output-stem>.run.json


def test_cli_design_walker_rejects_bad_input(tmp_path, capsys):
    assert _cli(["design", "walker", "--ions", "Na", "--out", str(tmp_path / "d.toml")]) == 1
    assert "--ions" in capsys.readouterr().err
    b = tmp_path / "b.toml"
    b.write_text("[bounds]\nr_hip = [0.002, 0.001]\n", encoding="utf-8")
    assert _cli(["design", "walker", "--bounds", str(b), "--out", str(tmp_path / "d.toml")]) == 1
    assert "bounds" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_design_walker_small_real_search(tmp_path, capsys):
    # one population (7 candidates) of the real objective in narrow bounds around the 1 g
    # chapter walker, whose 2–2.25 Hz band of both ions is known (test above)
    b = tmp_path / "b.toml"
    b.write_text(
        "[bounds]\nr_hip = [0.004, 0.004]\nn_parallel = [4, 4]\nn_series = [3, 3]\n"
        "m_leg = [0.001, 0.001]\nm_hip = [0.01, 0.01]\na = [0.05, 0.05]\nb = [0.05, 0.05]\n",
        encoding="utf-8",
    )
    out = tmp_path / "best.toml"
    code = _cli(
        [
            "design",
            "walker",
            "--bounds",
            str(b),
            "--budget",
            "7",
            "--popsize",
            "1",
            "--executor",
            "serial",
            "--store",
            str(tmp_path / "s.sqlite"),
            "--out",
            str(out),
            "--json",
        ]
    )
    assert code in (0, None)
    d = WalkerDesign.from_file(out)
    assert d.params == LIGHT and (d.n_parallel, d.n_series) == (4, 3)
    assert d.scores["shared_band_width_hz"] == pytest.approx(0.25)


def test_objectives_rank_as_documented():
    from ipmc.walker.design import _merit

    df, n = 0.25, 13
    ok, feas = _merit(_design_points.scores(), "doping", df, n)
    assert feas and ok == pytest.approx(0.5 + 0.5 * df * 6 / 26 + 0.25 * df)
    # a constraint broken: ranked below a feasible band of the same width, not dropped
    slow, feas2 = _merit(_design_points.scores(fraction_first_faster=0.8), "doping", df, n)
    assert not feas2 and slow < ok - df
    cheap, feas3 = _merit(_design_points.scores(first_more_power_everywhere=False), "doping", df, n)
    assert not feas3 and cheap < slow
    # the tie-breaker never outweighs one band step
    wider, _ = _merit(
        _design_points.scores(shared_band_width_hz=0.75, n_stable_1=0, n_stable_2=0),
        "doping",
        df,
        n,
    )
    assert wider > ok
    # range: log(max/min) of the second ion, feasible when wider than the first's and cheaper
    r, f = _merit(_design_points.scores(), "range", df, n)
    assert f and r == pytest.approx(math.log(3.0) + 0.05 * 0.5 * 6 / 26)
    r2, f2 = _merit(_design_points.scores(mean_power_2_w=3.0), "range", df, n)
    assert not f2 and r2 == pytest.approx(r - 1.0)
