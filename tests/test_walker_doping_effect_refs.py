"""Fast references for the doping-effect measure (ipmc.walker.doping_effect), issue 16 / 20.

(1) The scores against hand-made tables, re-derived with plain arithmetic from the module
docstring's definitions (the shared stable band, "faster" and "more power" by more than 1 %,
the ratios over the band, the speed range on stable gaits, "doping-effective" at ≥ 0.5 Hz);
(2) the entrainment test at its documented 2 % boundary; (3) a non-entrained walk and a fall
against the walk from rest computed directly with ipmc.walker.simulate_walk (a second path).
The entrained gaits themselves are checked against find_gait in tests/test_walker_design.py.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from ipmc.actuator import LinearActuator
from ipmc.errors import ParameterError
from ipmc.walker import SquareWave, WalkerParams, simulate_walk
from ipmc.walker.doping_effect import (
    DEFAULT_FREQUENCIES_HZ,
    DopingEffect,
    _entrained,
    doping_effect,
    gait_point,
)

NAN = math.nan
# the grid step 0.25 Hz from 0.7 Hz: 1.2 − 0.7 = 0.49999999999999994 in floating point, a band
# the documented "≥ 0.5 Hz" must accept (three grid points, two steps of 0.25 Hz)
ROWS = [
    # ion, f [Hz], status, speed [m/s], power [W]
    ("Na", 0.45, "unstable", 0.028, 2.9),
    ("Na", 0.7, "stable", 0.030, 3.0),
    ("Na", 0.95, "stable", 0.032, 3.3),
    ("Na", 1.2, "stable", 0.034, 3.6),
    ("Na", 1.45, "fell", NAN, NAN),
    ("Na", 1.7, "not_entrained", 0.027, 3.9),
    ("Cs", 0.45, "stable", 0.019, 0.9),
    ("Cs", 0.7, "stable", 0.020, 1.0),
    ("Cs", 0.95, "stable", 0.021, 1.1),
    ("Cs", 1.2, "stable", 0.022, 1.2),
    ("Cs", 1.45, "stable", 0.025, 1.5),
    ("Cs", 1.7, "stable", 0.026, 1.6),
    ("TEA", 0.7, "stable", 0.001, 0.1),  # a third ion: in the table, not in the scores
]


def _effect(rows):
    t = pd.DataFrame(rows, columns=["ion", "frequency_hz", "status", "speed_m_per_s", "power_w"])
    return DopingEffect(
        params=WalkerParams.chapter(),
        n_parallel=4,
        n_series=3,
        ions=("Na", "Cs", "TEA"),
        frequencies_hz=tuple(sorted(set(t["frequency_hz"]))),
        amplitude_v=2.5,
        table=t,
    )


def test_scores_of_a_hand_made_table():
    s = _effect(ROWS).scores()
    # shared stable band: 0.7–1.2 Hz (Na unstable at 0.45, fell at 1.45)
    assert _effect(ROWS).shared_band() == (0.7, 0.95, 1.2)
    assert (s["shared_band_lo_hz"], s["shared_band_hi_hz"], s["n_shared_band"]) == (0.7, 1.2, 3)
    assert s["shared_band_width_hz"] == pytest.approx(0.5)
    assert s["fraction_first_faster"] == 1.0
    assert s["mean_speed_ratio"] == pytest.approx(
        (0.030 / 0.020 + 0.032 / 0.021 + 0.034 / 0.022) / 3
    )
    assert s["mean_power_ratio"] == pytest.approx(3.0)
    assert s["first_more_power_everywhere"] is True
    assert s["doping_effective"] is True  # 0.49999999999999994 Hz counts as 0.5 Hz
    # counts per status and the speed range / mean power over each ion's stable gaits
    assert (s["n_stable_1"], s["n_unstable_1"], s["n_fell_1"], s["n_not_entrained_1"]) == (
        3,
        1,
        1,
        1,
    )
    assert (s["n_stable_2"], s["n_unstable_2"], s["n_fell_2"], s["n_not_entrained_2"]) == (
        6,
        0,
        0,
        0,
    )
    assert (s["speed_min_1_m_per_s"], s["speed_max_1_m_per_s"]) == (0.030, 0.034)
    assert (s["speed_min_2_m_per_s"], s["speed_max_2_m_per_s"]) == (0.019, 0.026)
    assert s["mean_power_1_w"] == pytest.approx((3.0 + 3.3 + 3.6) / 3)
    assert s["mean_power_2_w"] == pytest.approx((0.9 + 1.0 + 1.1 + 1.2 + 1.5 + 1.6) / 6)
    assert (s["first_ion"], s["second_ion"]) == ("Na", "Cs")


def test_faster_and_more_power_need_more_than_one_per_cent():
    # at 0.95 Hz Na is only 0.5 % faster and draws only 0.5 % more power than Cs
    rows = [r for r in ROWS if r[:2] != ("Na", 0.95)] + [("Na", 0.95, "stable", 0.021105, 1.1055)]
    s = _effect(rows).scores()
    assert s["fraction_first_faster"] == pytest.approx(2 / 3)
    assert s["first_more_power_everywhere"] is False
    assert s["mean_power_ratio"] == pytest.approx((3.0 + 1.005 + 3.0) / 3)
    assert s["doping_effective"] is False
    # 2 % more at 0.95 Hz is "more" again
    rows = [r for r in ROWS if r[:2] != ("Na", 0.95)] + [("Na", 0.95, "stable", 0.02142, 1.122)]
    s = _effect(rows).scores()
    assert s["fraction_first_faster"] == 1.0 and s["first_more_power_everywhere"] is True


def test_scores_with_no_shared_band_are_undefined_not_zero():
    rows = [r for r in ROWS if r[0] != "Na" or r[2] != "stable"]
    s = _effect(rows).scores()
    assert s["n_shared_band"] == 0 and s["shared_band_width_hz"] == 0.0
    for k in ("fraction_first_faster", "mean_speed_ratio", "mean_power_ratio"):
        assert math.isnan(s[k]), k
    assert math.isnan(s["shared_band_lo_hz"]) and math.isnan(s["shared_band_hi_hz"])
    assert math.isnan(s["speed_min_1_m_per_s"]) and math.isnan(s["mean_power_1_w"])
    assert s["first_more_power_everywhere"] is False and s["doping_effective"] is False
    # a single shared frequency is a band of width 0 (module docstring)
    # (Na falls at 0.95 Hz: two runs of one frequency, 0.7 Hz and 1.2 Hz; the first is kept)
    one = [r for r in ROWS if r[:2] != ("Na", 0.95)] + [("Na", 0.95, "fell", NAN, NAN)]
    s1 = _effect(one).scores()
    assert s1["n_shared_band"] == 1 and s1["shared_band_width_hz"] == 0.0
    assert s1["shared_band_lo_hz"] == s1["shared_band_hi_hz"] == 0.7
    assert s1["mean_speed_ratio"] == pytest.approx(0.030 / 0.020)


def test_entrainment_is_two_steps_per_drive_period_within_two_per_cent():
    # module docstring: entrained when |2 T_step − T_drive| < 2 % of T_drive
    assert _entrained(0.2525, 0.5)  # 1 % off
    assert _entrained(0.2549, 0.5)  # 1.96 % off
    assert not _entrained(0.2551, 0.5)  # 2.04 % off
    assert not _entrained(0.2449, 0.5)
    assert not _entrained(0.5, 0.5)  # one step per drive period: 1:2, not 1:1
    assert not _entrained(math.nan, 0.5)


def test_default_frequencies_are_one_to_four_hz_every_quarter():
    assert DEFAULT_FREQUENCIES_HZ == tuple(1.0 + 0.25 * k for k in range(13))


def test_a_non_entrained_point_is_the_walk_from_rest():
    # the printed 5 g walker at 1 Hz has no 1:1 gait (Fig. 8.17 finding); its point is the
    # 40-step walk from rest, whose summary gives speed, step and mean electrical power
    p = WalkerParams.chapter()
    act = LinearActuator(ion="Na", n_parallel=4, n_series=3)
    row, gait = gait_point(p, act, 1.0, 2.5)
    assert row["status"] == "not_entrained" and gait is None
    ref = simulate_walk(p, act, SquareWave(period=1.0, amplitude=2.5), n_steps=40).summary()
    assert not ref["fell"]
    assert row["speed_m_per_s"] == pytest.approx(ref["speed_m_per_s"], rel=1e-12)
    assert row["step_length_m"] == pytest.approx(ref["step_length_m"], rel=1e-12)
    assert row["step_period_s"] == pytest.approx(ref["step_period_s"], rel=1e-12)
    assert row["power_w"] == pytest.approx(ref["mean_power_w"], rel=1e-12)
    # cost of transport P / (M g v), M = m_hip + 2 m_leg = 20 g
    v = ref["speed_m_per_s"]
    assert row["cost_of_transport"] == pytest.approx(ref["mean_power_w"] / (0.020 * 9.81 * v))
    assert math.isnan(row["spectral_radius"])
    assert 0 < len(row["gait_note"]) <= 300 and row["gait_note"].startswith("ConvergenceError")


def test_a_fall_has_no_speed_no_power_and_says_why():
    # a 20 mm pulley throws the 5 g walker off the ground at once (negative normal force)
    p = WalkerParams.chapter(r_hip=0.02)
    e = doping_effect(p, 4, 3, amplitude_v=0.8, frequencies=(1.0,))
    assert e.amplitude_v == 0.8  # 0 < 0.8 V ≤ 3 V is accepted
    for ion in ("Na", "Cs"):
        act = LinearActuator(ion=ion, n_parallel=4, n_series=3)
        ref = simulate_walk(p, act, SquareWave(period=1.0, amplitude=0.8), n_steps=40).summary()
        assert ref["fell"] and np.isfinite(ref["mean_power_w"])  # the walk has a power ...
        row = e.table.set_index("ion").loc[ion]
        assert row["status"] == "fell"
        for k in ("speed_m_per_s", "step_length_m", "step_period_s", "power_w"):
            assert math.isnan(row[k]), k  # ... a fall reports none: it is not a gait
        assert math.isnan(row["cost_of_transport"])
        assert row["gait_note"].endswith(f"; fell: {ref['fall_reason']}")
    with pytest.raises(ParameterError, match="amplitude_v"):
        doping_effect(p, 4, 3, amplitude_v=0.0, frequencies=(1.0,))
    with pytest.raises(ParameterError, match="frequencies"):
        doping_effect(p, 4, 3, frequencies=())
    with pytest.raises(ParameterError, match="params"):
        doping_effect({"m_leg": 0.005}, 4, 3)


def test_continuation_finds_the_gait_that_settling_from_rest_misses():
    # gait_point docstring: a neighbouring frequency's gait starts Newton's method. The 1 g
    # walker (Na⁺) at 2.35 Hz falls when settled from rest, but the 2.3 Hz gait leads to a
    # stable gait entrained 1:1, i.e. two steps per drive period 1 / 2.35 s
    light = WalkerParams.chapter(m_leg=0.001)
    act = LinearActuator(ion="Na", n_parallel=4, n_series=3)
    row0, g0 = gait_point(light, act, 2.3, 2.5)
    assert row0["status"] == "stable"
    cold, _ = gait_point(light, act, 2.35, 2.5)
    assert cold["status"] == "fell"
    warm, g = gait_point(light, act, 2.35, 2.5, guess=g0)
    assert warm["status"] == "stable" and warm["spectral_radius"] < 1
    assert 2 * warm["step_period_s"] == pytest.approx(1 / 2.35, rel=1e-6)
    assert warm["speed_m_per_s"] == pytest.approx(g.step_length / g.step_period, rel=1e-9)


def test_a_long_note_is_capped_at_300_characters():
    # the 8 mm-pulley walker at 3.75 Hz: Newton's method fails (a long message with the state)
    # and the walk from rest falls; the note is cut to the documented 300 characters
    p = WalkerParams.chapter(r_hip=0.008)
    row, _ = gait_point(p, LinearActuator(ion="Na", n_parallel=4, n_series=3), 3.75, 2.5)
    assert row["status"] == "fell"
    assert len(row["gait_note"]) == 300
    assert row["gait_note"].startswith("ConvergenceError: fixed_point")
    assert "; fell: " in row["gait_note"]
