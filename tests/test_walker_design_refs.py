"""Fast references for the design search (ipmc.walker.design), issue 16 under issue 20.

Each test pins one documented behaviour of the design module against a value worked out by
hand from the documentation (the module docstring, OBJECTIVES and the docstrings): bounds
that are 0.2–5× the chapter's values, the merit of a design on which nothing walks, the
strictness of "wider", the unit ratio to the chapter's 12 units, the refusals of bad files
and bad arguments, and what a search reports about candidates read back from its store. The
search tests use cheap synthetic point functions through the same code path (differential
evolution → one run_sweep per generation → store) as tests/test_walker_design.py.
"""

from __future__ import annotations

import math

import pytest

import _design_points
from ipmc.errors import DataError, ParameterError
from ipmc.walker import WalkerParams
from ipmc.walker.design import (
    CHAPTER_DESIGN,
    MAX_UNITS,
    WalkerDesign,
    _merit,
    default_bounds,
    design_for_doping,
    evaluate_design,
    load_bounds,
)

# narrow bounds around the synthetic optimum: one small population per generation
SMALL = {
    "r_hip": (0.008, 0.012),
    "n_parallel": (5, 7),
    "n_series": (1, 3),
    "m_leg": (0.0015, 0.0025),
    "m_hip": (0.015, 0.025),
    "a": (0.07, 0.09),
    "b": (0.02, 0.04),
}


def test_default_bounds_are_a_fifth_to_five_times_the_chapter_values():
    # docstring: "0.2–5× the chapter's values (unit counts 1 to 5×)", foot radius 0–25 mm
    b = default_bounds()
    assert "r_foot" not in b  # point feet unless asked
    assert b["r_hip"] == pytest.approx((0.2 * 4e-3, 5 * 4e-3))
    assert b["m_leg"] == pytest.approx((1e-3, 25e-3))
    assert b["n_parallel"] == (1, 20) and b["n_series"] == (1, 15)
    assert default_bounds(foot=True)["r_foot"] == (0.0, 0.025)


def _range_scores(**kw):
    # equal speed ranges: both ions 0.01–0.03 m/s (max/min = 3)
    return _design_points.scores(**{"speed_min_1_m_per_s": 0.01, **kw})


def test_range_objective_asks_for_a_strictly_wider_range():
    # OBJECTIVES["range"]: the second ion's speed range must be *wider* than the first's; two
    # equal ranges (both max/min = 3) are infeasible: merit log 3 + tie − 1, by hand with
    # tie = 0.05 · ½ (3 + 3) / (2 · 13) (the tie-breaker over df, as documented in _merit)
    df, n = 0.25, 13
    m, feasible = _merit(_range_scores(), "range", df, n)
    assert not feasible
    assert m == pytest.approx(math.log(3.0) + 0.05 * 0.5 * 6 / 26 - 1.0)
    # one per cent wider is feasible, with no penalty
    m2, f2 = _merit(_range_scores(speed_max_2_m_per_s=0.0303), "range", df, n)
    assert f2 and m2 == pytest.approx(math.log(3.03) + 0.05 * 0.5 * 6 / 26)


def test_merit_of_a_design_on_which_nothing_walks_is_in_frequency_steps():
    # The printed 5 g walker at 1.0, 1.25 and 1.5 Hz: no 1:1 gait of either ion (the Fig. 8.17
    # finding reproduced in tests/test_walker_design.py at 1.5 Hz). With no stable gait the
    # band is empty, the fraction faster is undefined (counted 0) and "more power" false, so
    # the module docstring's ranking gives merit = −df (1 + 10 · 0.9 + 1) = −11 df, with df the
    # grid step (1.5 − 1.0) / 2 = 0.25 Hz.
    c = CHAPTER_DESIGN
    args = (c["r_hip"], 4, 3, c["m_leg"], c["m_hip"], c["a"], c["b"])
    out = evaluate_design(*args, f_lo_hz=1.0, f_hi_hz=1.5, n_freq=3)
    assert out["n_stable_1"] == 0 and out["n_stable_2"] == 0  # the premise
    assert out["n_shared_band"] == 0 and out["shared_band_width_hz"] == 0.0
    assert out["merit"] == pytest.approx(-11 * 0.25) and out["loss"] == pytest.approx(2.75)
    assert out["feasible"] is False
    assert not any(isinstance(v, str) for v in out.values())  # ion names dropped
    # a single frequency has no step: the merit counts it as 1 Hz (evaluate_design docstring)
    one = evaluate_design(*args, f_lo_hz=1.0, f_hi_hz=1.5, n_freq=1)
    assert one["n_stable_1"] + one["n_not_entrained_1"] + one["n_fell_1"] == 1
    assert one["merit"] == pytest.approx(-11.0)


def test_ratios_to_chapter_count_units_against_the_chapters_twelve():
    # 4 × 3 = 12 units in the chapter; 8 × 3 = 24 is twice that; r_hip 10 mm / 4 mm = 2.5
    assert WalkerDesign.chapter().ratios_to_chapter() == pytest.approx(
        {"r_hip": 1.0, "n_parallel": 1.0, "n_series": 1.0, "m_leg": 1.0, "m_hip": 1.0}
        | {"a": 1.0, "b": 1.0, "n_units": 1.0}
    )
    d = WalkerDesign(params=WalkerParams.chapter(r_hip=0.01), n_parallel=8, n_series=3)
    r = d.ratios_to_chapter()
    assert r["n_units"] == pytest.approx(2.0)
    assert r["r_hip"] == pytest.approx(2.5) and r["n_parallel"] == pytest.approx(2.0)
    assert d.summary()["n_units"] == 24


def test_design_file_actuator_table_must_hold_exactly_the_two_counts():
    text = WalkerDesign.chapter().to_toml()
    assert WalkerDesign.from_toml(text) == WalkerDesign.chapter()
    extra = text.replace("n_series = 3", "n_series = 3\nn_total = 12")
    with pytest.raises(DataError, match="exactly n_parallel and n_series"):
        WalkerDesign.from_toml(extra, source="extra.toml")
    missing = text.replace("n_series = 3", "")
    with pytest.raises(DataError, match="exactly n_parallel and n_series"):
        WalkerDesign.from_toml(missing)
    with pytest.raises(DataError, match="not a valid TOML"):
        WalkerDesign.from_toml("[walker\n")


def test_load_bounds_reads_a_file_and_refuses_bad_ones(tmp_path):
    good = tmp_path / "b.toml"
    good.write_text(
        "[bounds]\n" + "".join(f"{k} = [{lo!r}, {hi!r}]\n" for k, (lo, hi) in SMALL.items()),
        encoding="utf-8",
    )
    assert load_bounds(good) == {k: (float(lo), float(hi)) for k, (lo, hi) in SMALL.items()}
    bad = tmp_path / "bad.toml"
    bad.write_text("[bounds]\nr_hip = [0.001\n", encoding="utf-8")
    with pytest.raises(DataError, match="not valid TOML"):
        load_bounds(bad)
    with pytest.raises(DataError, match="does not exist"):
        load_bounds(tmp_path / "missing.toml")


def test_search_refuses_bad_population_and_budget():
    with pytest.raises(ParameterError, match="popsize"):
        design_for_doping(popsize=0, budget=100)
    # one population of 7 variables × 2 is 14 candidates: a budget of 13 cannot hold it
    with pytest.raises(ParameterError, match="budget"):
        design_for_doping(popsize=2, budget=13)
    with pytest.raises(ParameterError, match="frequencies"):
        design_for_doping(frequencies=(2.0, 1.0, 5), budget=100)


def _counting(r_hip, n_parallel, n_series, m_leg, m_hip, a, b, r_foot=0.0, **kw):
    """The synthetic bowl plus integer counts, as evaluate_design returns them."""
    out = _design_points.synthetic(r_hip, n_parallel, n_series, m_leg, m_hip, a, b, r_foot)
    return {**out, "n_stable_1": int(n_parallel), "n_shared_band": 3}


def test_search_history_flags_candidates_read_from_the_store(tmp_path):
    # up to 20 × 3 = 60 units: some candidates exceed MAX_UNITS and are ranked unsimulated
    bounds = {**SMALL, "n_parallel": (5, 20), "n_series": (1, 3)}
    kw = dict(bounds=bounds, budget=28, popsize=2, seed=5, executor="serial", evaluate=_counting)
    first = design_for_doping(store=tmp_path / "s.sqlite", **kw)
    h = first.to_pandas()
    assert h.equals(first.history) and h is not first.history  # a copy
    h["merit"] = 0.0
    assert not (first.history["merit"] == 0.0).all()
    # the first generation finds an empty store: nothing in it is cached
    assert not first.history.loc[first.history["generation"] == 1, "cached"].any()
    # the same search again: every simulated candidate comes from the store, none recomputed
    again = design_for_doping(store=tmp_path / "s.sqlite", **kw)
    big = again.history["n_parallel"] * again.history["n_series"] > MAX_UNITS
    assert big.any()  # the premise of the int check below: a count column with gaps (NaN)
    assert again.n_computed == 0
    assert again.history.loc[~big, "cached"].all() and not again.history.loc[big, "cached"].any()
    assert again.best.variables() == first.best.variables()
    # the gaps make the count columns floats; the design's scores hold the counts as ints
    # (the developers' guide: summaries report counts as ints)
    s = first.best.scores
    assert type(s["n_stable_1"]) is int and s["n_stable_1"] == first.best.n_parallel
    assert type(s["n_shared_band"]) is int and s["n_shared_band"] == 3
    assert first.best.n_parallel * first.best.n_series <= MAX_UNITS
