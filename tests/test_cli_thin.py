"""The CLI is a thin layer (issue 18): each command's ``--json`` is exactly the ``summary()``
of the one library call it makes, and every count in it is an integer.

Reference: the library function called directly with the same inputs (the CLI must add,
drop or change nothing), serialised by the same JSON rules (``ipmc._json``).
"""

from __future__ import annotations

import json
import math
import re

import pandas as pd
import pytest
from typer.testing import CliRunner

from ipmc import _json
from ipmc.cli import app

runner = CliRunner()

COUNT_KEY = re.compile(r"^n_|_count$|^count_|^iterations$|^steps$")


def _cli_json(args: list[str]) -> dict:
    r = runner.invoke(app, [*args, "--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def _as_printed(summary: dict) -> dict:
    return json.loads(_json.dumps(summary))


def _counts(obj: object, path: str = "") -> list[tuple[str, object]]:
    """Every (key path, value) whose key names a count, at any depth."""
    found: list[tuple[str, object]] = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            if COUNT_KEY.search(str(k)):
                found.append((f"{path}{k}", v))
            found += _counts(v, f"{path}{k}.")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            found += _counts(v, f"{path}{i}.")
    return found


def _assert_counts_are_ints(out: dict, expected: set[str]) -> None:
    counts = dict(_counts(out))
    assert expected <= set(counts), counts
    bad = {k: v for k, v in counts.items() if type(v) is not int}
    assert not bad, f"counts printed as non-integers: {bad}"


def test_servo_json_is_servo_study_summary():
    from ipmc.actuator import LinearActuator
    from ipmc.servo import servo_study

    args = ["servo", "--duration", "2", "--gain-mismatch", "0.8", "--series", "2"]
    args += ["--reference", "square:0.001:1.0", "--noise-m", "1e-6", "--seed", "3"]
    out = _cli_json(args)
    ref = servo_study(
        LinearActuator(ion="Na", n_series=2),
        "square:0.001:1.0",
        2.0,
        gain_mismatch=0.8,
        noise=1e-6,
        seed=3,
    ).summary()
    assert out == _as_printed(ref)
    _assert_counts_are_ints(out, {"n_states"})
    assert out["n_states"] == 7  # the Na⁺ design model's order (P1 × P2, ServoDesign doc)


def test_walk_json_is_walk_study_summary():
    from ipmc.walker import Passive, WalkerParams, walk_study

    args = ["walk", "--preset", "goswami", "--slope-deg", "3", "--drive", "passive"]
    out = _cli_json([*args, "--steps", "6", "--find-gait"])
    ref = walk_study(
        WalkerParams.goswami(slope=math.radians(3.0)),
        None,
        Passive(),
        n_steps=6,
        find_gait=True,
    ).summary()
    assert out == _as_printed(ref)
    _assert_counts_are_ints(out, {"n_steps"})
    assert out["n_steps"] == 6
    assert out["deprecated_keys"] == {
        "mean_power_w": "electrical_power_w",
        "impact_loss_j": "gait_impact_loss_j",
        "actuator_work_j": "gait_actuator_work_j",
    }


def test_walk_speed_means_one_thing_with_and_without_find_gait(tmp_path):
    # --help: speed_m_per_s = distance / time over the steps after the first half, with or
    # without --find-gait. Independent reference: the per-step table written by --csv.
    args = ["walk", "--preset", "goswami", "--slope-deg", "3", "--drive", "passive"]
    args += ["--steps", "7"]
    plain = _cli_json([*args, "--csv", str(tmp_path / "w.csv")])
    with_gait = _cli_json([*args, "--find-gait"])
    steps = pd.read_csv(tmp_path / "w_steps.csv")
    tail = steps.iloc[len(steps) // 2 :]
    speed = tail["length_m"].sum() / tail["period_s"].sum()
    assert plain["speed_m_per_s"] == pytest.approx(speed, rel=1e-12)
    assert with_gait["speed_m_per_s"] == plain["speed_m_per_s"]
    # the gait's own speed is a different key (a passive walk from the default start is
    # near, not on, Goswami's gait: they agree to the transient only)
    assert "gait_speed_m_per_s" in with_gait and "gait_speed_m_per_s" not in plain
    assert with_gait["gait_speed_m_per_s"] == pytest.approx(speed, rel=0.05)


def test_dope_simulate_json_is_redoping_study_summary():
    from ipmc.doping import redoping_study

    out = _cli_json(["dope", "simulate", "--minutes", "45", "--exercise", "0.5"])
    ref = redoping_study("TEA", "Na", 45 * 60.0, exercise=0.5).summary()
    assert out == _as_printed(ref)
    assert [r["time_min"] for r in out["rows"]] == [0.0, 10.0, 30.0, 45.0]
    _assert_counts_are_ints(out, set())
    # first-order exchange (design.md §9): x_Na = 1 − exp(−k_still (1 + 5u) t)
    from ipmc.doping import DEFAULT_EXERCISE_GAIN, DEFAULT_K_STILL

    k = DEFAULT_K_STILL * (1 + DEFAULT_EXERCISE_GAIN * 0.5)
    assert out["rows"][-1]["x_Na"] == pytest.approx(-math.expm1(-k * 2700.0), rel=1e-9)


def test_gait_control_json_is_study_summary_and_records_sit_beside_outputs(tmp_path):
    from ipmc.walker.feedback import gait_control_study

    csv, plot = tmp_path / "gc.csv", tmp_path / "gc.png"
    out = _cli_json(["gait-control", "--steps", "30", "--csv", str(csv), "--plot", str(plot)])
    ref = gait_control_study("chapter-experimental", n_steps=30).summary()
    assert out == _as_printed(ref)
    _assert_counts_are_ints(out, set())
    # one helper writes the outputs: <stem>.run.json beside each, never a bare run.json
    assert csv.is_file() and plot.is_file()
    assert (tmp_path / "gc.run.json").is_file() and not (tmp_path / "run.json").exists()
    assert len(pd.read_csv(csv)) == 31  # steps 0..30 (the per-step table of the runs)
