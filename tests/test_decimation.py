"""Long simulations at bounded memory: ``record_every`` / ``max_samples`` (issue 14).

The actuator step (:meth:`ipmc.actuator.LinearActuator.step`), the LQ servo
(:func:`ipmc.servo.simulate_servo`) and the redoping run (:func:`ipmc.doping.simulate_redoping`)
integrate at their full step and store every ``record_every``-th sample, with the walker's
vocabulary (:func:`ipmc.walker.simulate_walk`). Each is checked against a second method, the
same run stored at every sample: the decimated series must be that series sampled every k
(bit for bit, the same integrator), and its summary must equal the full run's (peak, final,
energy: computed at the full rate while streaming). A fixed ``record_every`` whose rows exceed
``max_samples`` is refused up front with the numbers; the memory a long run holds is
measured with ``tracemalloc`` against a bound derived from ``max_samples`` and the block
length, below what the full-length series would need.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from ipmc import _lti
from ipmc._validate import record_stride
from ipmc.actuator import LinearActuator
from ipmc.actuator.linear import STEP_BLOCK
from ipmc.errors import ParameterError

F8 = 8  # bytes per float64


def peak_bytes(fn):
    """``(result, peak bytes)`` of ``fn()`` measured by tracemalloc (numpy reports to it)."""
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        out = fn()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return out, peak


# --------------------------------------------------------------------------- the shared rule


def test_stride_rule_matches_its_definition():
    # rows(k) = #{0, k, 2k, … < n} = (n − 1) // k + 1, counted by brute force here;
    # None: the smallest power of two whose rows fit (the walker's automatic decimation).
    n, cap = 1000, 77
    rows = {k: len(range(0, n, k)) for k in range(1, n + 1)}
    auto = record_stride(n, None, cap, what="a run")
    assert rows[auto] <= cap and rows[auto // 2] > cap and auto & (auto - 1) == 0
    smallest = min(k for k in rows if rows[k] <= cap)
    with pytest.raises(ParameterError, match=rf"{rows[smallest - 1]} samples.*≥ {smallest}"):
        record_stride(n, smallest - 1, cap, what="a run")
    assert record_stride(n, smallest, cap, what="a run") == smallest
    with pytest.raises(ParameterError, match="record_every = 0"):
        record_stride(n, 0, cap, what="a run")


def test_streamed_lti_equals_one_call_and_ignores_the_blocking():
    # DStream over blocks of any length is the same recursion as one dsim call (the
    # second method; equal to rounding), and bit for bit the same whatever the blocking.
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 4))
    A /= 1.1 * np.max(np.abs(np.linalg.eigvals(A)))
    B, C, D = rng.normal(size=(4, 2)), rng.normal(size=(3, 4)), rng.normal(size=(3, 2))
    u = rng.normal(size=(20_001, 2))
    for x0 in (None, rng.normal(size=4)):
        ref = _lti.dsim(A, B, C, D, u, x0)
        got = {}
        for block in (999, 8192, u.shape[0]):
            s = _lti.DStream(A, B, C, D, x0, n_samples=u.shape[0])
            parts = [s(u[a : a + block]) for a in range(0, u.shape[0], block)]
            got[block] = np.concatenate(parts)
        np.testing.assert_allclose(got[999], ref, rtol=0, atol=1e-12 * np.abs(ref).max())
        np.testing.assert_array_equal(got[999], got[8192])
        np.testing.assert_array_equal(got[999], got[u.shape[0]])


# --------------------------------------------------------------------------- actuator


ACT_KEYS = (
    "peak_displacement_m",
    "time_to_peak_s",
    "final_displacement_m",
    "decay_fraction",
    "peak_current_a",
    "mean_power_w",
    "energy_j",
)


@pytest.mark.parametrize("preloaded", [False, True])
def test_actuator_decimated_step_is_the_full_step_every_k(preloaded):
    # 30 001 samples span three block boundaries (STEP_BLOCK = 8192).
    act = LinearActuator(ion="Na", n_parallel=2, n_series=3)
    kw = dict(voltage=2.5, load=0.01, duration=3.0, dt=1e-4, preloaded=preloaded)
    full = act.step(**kw, record_every=1)
    assert full.time.size == 30_001 > 3 * STEP_BLOCK
    for k in (7, 1000):
        dec = act.step(**kw, record_every=k)
        assert dec.record_every == k
        for name in ("time", "displacement", "force", "current", "power", "voltage", "load"):
            np.testing.assert_array_equal(getattr(dec, name), getattr(full, name)[::k])
        s_full, s_dec = full.summary(), dec.summary()
        for key in ACT_KEYS:
            assert s_dec[key] == pytest.approx(s_full[key], rel=1e-12, abs=1e-300), key
        # the rise time is interpolated on the stored samples: within their spacing
        assert abs(s_dec["rise_time_s"] - s_full["rise_time_s"]) <= k * kw["dt"]


def test_actuator_energy_is_the_integral_of_the_power():
    # independent check of the streamed energy: ∫ v i dt = v ∫ i dt = v × charge, the charge
    # from the admittance's own step response integrated by the trapezoid rule.
    act = LinearActuator(ion="Cs")
    dec = act.step(2.0, duration=6.0, dt=1e-4, record_every=50)
    full = act.step(2.0, duration=6.0, dt=1e-4, record_every=1)
    charge = np.trapezoid(full.current, full.time)
    assert dec.summary()["energy_j"] == pytest.approx(2.0 * charge, rel=1e-12)


def test_actuator_storage_refused_with_the_numbers_then_fits_with_record_every():
    act = LinearActuator()
    # 100 s at 1 ms: 100 001 samples; every 10th is 10 001 rows > 5 000.
    n = 100_001
    with pytest.raises(ParameterError) as info:
        act.step(2.5, duration=100.0, dt=1e-3, record_every=10, max_samples=5_000)
    msg = str(info.value)
    smallest = min(k for k in range(1, n) if len(range(0, n, k)) <= 5_000)
    assert f"{n:,} steps" in msg and f"{len(range(0, n, 10)):,} samples" in msg
    assert "max_samples = 5,000" in msg and f"record_every ≥ {smallest}" in msg
    ok = act.step(2.5, duration=100.0, dt=1e-3, record_every=smallest, max_samples=5_000)
    assert ok.time.size == len(range(0, n, smallest)) <= 5_000
    # without record_every the run is decimated automatically (a power of two)
    auto = act.step(2.5, duration=100.0, dt=1e-3, max_samples=5_000)
    assert auto.record_every == 32 and auto.time.size == len(range(0, n, 32))


def test_actuator_long_step_holds_memory_bounded_by_max_samples():
    # 20 × max_samples samples. What the run may hold: the stored rows (7 float columns:
    # time, voltage, load, displacement, force, current, power) plus one block of
    # STEP_BLOCK samples in flight (inputs 2, outputs 3, time 1, and the modal filters:
    # a complex input and output per mode, 2 × 2 floats), twice over for temporaries.
    # A series stored in full would need 7 floats × 20 × max_samples: far above the bound.
    max_samples = 20_000
    n = 20 * max_samples
    act = LinearActuator()
    n_modes = act.state_space().A.shape[0]
    bound = F8 * (7 * max_samples + 2 * STEP_BLOCK * (2 + 3 + 1 + 4 * n_modes))
    assert 7 * F8 * n > 2 * bound  # the test can fail: full storage breaks the bound
    act.step(2.5, duration=1.0, dt=0.01)  # warm-up (imports, caches) outside the measurement
    res, peak = peak_bytes(
        lambda: act.step(2.5, duration=(n - 1) * 1e-4, dt=1e-4, max_samples=max_samples)
    )
    assert res.time.size <= max_samples and res.time[-1] > 0.99 * (n - 1) * 1e-4
    assert peak < bound, (peak, bound)


# --------------------------------------------------------------------------- servo

SERVO_FULL_RATE = (
    "rms_error_m",
    "peak_voltage_v",
    "final_voltage_v",
    "saturation_fraction",
    "saturated_at_end",
    "peak_current_a",
    "mean_power_w",
    "energy_j",
)
SERVO_SERIES = (
    "time",
    "reference",
    "displacement",
    "measurement",
    "estimated_displacement",
    "voltage",
    "control",
    "integrator",
    "saturated",
    "current",
    "power",
)


@pytest.fixture(scope="module")
def servo_design():
    from ipmc.servo import design_lq_servo

    return design_lq_servo("Na")


@pytest.mark.parametrize("reference", ["square:0.001:4", "square:0.004:4"])
def test_servo_decimated_run_is_the_full_run_every_k(servo_design, reference):
    # 9 s at 1 ms: 9 001 samples over three blocks; noisy (seeded) and, for the 4 mm
    # square (beyond the static range), saturated: the anti-windup branch is exercised.
    import warnings

    from ipmc.servo import simulate_servo
    from ipmc.servo.simulate import BLOCK

    kw = dict(reference=reference, duration=9.0, noise=2e-6, seed=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        full = simulate_servo(servo_design, **kw, record_every=1)
        assert full.time.size == 9_001 > 2 * BLOCK
        for k in (3, 250):
            dec = simulate_servo(servo_design, **kw, record_every=k)
            assert dec.record_every == k and dec.full_rate is not None
            for name in SERVO_SERIES:
                np.testing.assert_array_equal(getattr(dec, name), getattr(full, name)[::k])
            s_full, s_dec = full.summary(), dec.summary()
            for key in SERVO_FULL_RATE:
                assert s_dec[key] == pytest.approx(s_full[key], rel=1e-12), key
    assert 0 < s_full["saturation_fraction"] < 1 or reference.endswith("0.001:4")


def test_servo_storage_refused_with_the_numbers_then_fits(servo_design):
    from ipmc.servo import simulate_servo

    n = 3_001  # 3 s at 1 ms
    with pytest.raises(ParameterError) as info:
        simulate_servo(servo_design, None, "step:0.001", 3.0, record_every=2, max_samples=1_000)
    msg = str(info.value)
    smallest = min(k for k in range(1, n) if len(range(0, n, k)) <= 1_000)
    assert f"{n:,} steps" in msg and f"{len(range(0, n, 2)):,} samples" in msg
    assert "max_samples = 1,000" in msg and f"record_every ≥ {smallest}" in msg
    ok = simulate_servo(
        servo_design, None, "step:0.001", 3.0, record_every=smallest, max_samples=1_000
    )
    assert ok.time.size == len(range(0, n, smallest))
    auto = simulate_servo(servo_design, None, "step:0.001", 3.0, max_samples=1_000)
    assert auto.record_every == 4 and auto.time.size == len(range(0, n, 4))


def test_servo_long_run_holds_memory_bounded_by_max_samples(servo_design, monkeypatch):
    # A run of 10 × max_samples samples against a short run of two blocks (the fixed cost:
    # design matrices, modal forms, the block in flight). The long run may hold more only
    # by its stored rows: 11 columns (one bool, counted as a float) × max_samples, twice
    # over for slack. Stored in full it would hold 11 × (n − n_short) floats more, far
    # beyond. The block is shrunk to 64 samples (a module constant) so that a short run
    # already dwarfs it (tracemalloc slows the per-sample loop ≈ 20×).
    import ipmc.servo.simulate as servo_sim

    monkeypatch.setattr(servo_sim, "BLOCK", 64)
    max_samples = 200
    n, n_short = 10 * max_samples, 2 * 64
    h = servo_design.dt
    allowed = 2 * 11 * F8 * max_samples
    assert 11 * F8 * (n - n_short) > 2 * allowed  # full-length storage breaks the bound

    def run(n_samples):
        return servo_sim.simulate_servo(
            servo_design, None, "square:0.001:2", (n_samples - 1) * h, max_samples=max_samples
        )

    run(n_short)  # warm-up (imports, caches) outside the measurements
    short, peak_short = peak_bytes(lambda: run(n_short))
    res, peak = peak_bytes(lambda: run(n))
    assert short.record_every == 1 and res.record_every == 16
    assert res.time.size <= max_samples
    assert peak - peak_short < allowed, (peak, peak_short, allowed)


# --------------------------------------------------------------------------- redoping

REDOPING_SERIES = ("time", "bath_time", "fractions", "exercise", "segment")


def stored_mask(res_full, k):
    """Rows a stride-k run keeps: sample index ≡ 0 (mod k), and every segment's last."""
    g = np.arange(res_full.time.size)
    seg = res_full.segment
    last = np.r_[seg[1:] != seg[:-1], True]
    last[0] = res_full.time.size == 1
    return (g % k == 0) | last


def test_redoping_decimated_run_is_the_full_run_every_k():
    # the chapter's protocol (baths with exercise, 10 min rinses) at dt = 5 s: 5 761 samples
    # over 10 segments; stride 7 and 100 keep every k-th sample plus each segment's end.
    from ipmc.doping import simulate_redoping
    from ipmc.doping.schedule import chapter_protocol

    sched = chapter_protocol(exercise=0.5)
    full = simulate_redoping("TEA", "Na", sched, dt=5.0, record_every=1)
    for k in (7, 100):
        dec = simulate_redoping("TEA", "Na", sched, dt=5.0, record_every=k)
        keep = stored_mask(full, k)
        assert dec.record_every == k and dec.time.size == int(keep.sum())
        for name in REDOPING_SERIES:
            np.testing.assert_array_equal(getattr(dec, name), getattr(full, name)[keep])
        # every figure of the summary is the full run's (the final sample is a segment end;
        # max_sum_error is taken over every sample while streaming)
        assert dec.summary() == full.summary()
        for bt in (600.0, 1800.0, 7200.0):  # exact: each rinse's ends are stored
            assert dec.time_at_bath_time(bt) == full.time_at_bath_time(bt)


def test_redoping_diffusion_decimated_run_reads_the_same_integration():
    # the BDF steps do not depend on the output times, so the stored profiles are the full
    # run's at the kept samples, exactly
    from ipmc.doping import InterdiffusionModel, simulate_redoping
    from ipmc.doping.schedule import bath, rinse

    sched = [bath(30.0, "Na", exercise=1.0), rinse(10.0), bath(20.0, "Na")]
    kw = dict(model="diffusion", diffusion=InterdiffusionModel(n_cells=8), dt=30.0)
    full = simulate_redoping("TEA", "Na", sched, **kw, record_every=1)
    dec = simulate_redoping("TEA", "Na", sched, **kw, record_every=4)
    keep = stored_mask(full, 4)
    assert 3 < dec.time.size == int(keep.sum()) < full.time.size
    for name in (*REDOPING_SERIES, "profiles"):
        np.testing.assert_array_equal(getattr(dec, name), getattr(full, name)[keep])


def test_redoping_storage_refused_with_the_numbers_then_fits():
    from ipmc.doping import simulate_redoping
    from ipmc.doping.schedule import bath

    n = 1 + 600  # 600 min at dt = 60 s
    with pytest.raises(ParameterError) as info:
        simulate_redoping("TEA", "Na", [bath(600.0)], dt=60.0, record_every=5, max_samples=50)
    msg = str(info.value)
    assert f"{n:,} steps" in msg and "121 samples > max_samples = 50" in msg  # 0, 5, …, 600
    ok = simulate_redoping("TEA", "Na", [bath(600.0)], dt=60.0, record_every=13, max_samples=50)
    # 0, 13, …, 598 and the end (600): 47 rows
    assert ok.time.size == len(range(0, n, 13)) + 1 == 48
    assert ok.summary()["final_time_s"] == 36_000.0


def test_redoping_long_run_holds_memory_bounded_by_max_samples():
    # 10⁶ samples (a 10⁶ s bath at dt = 1 s) with max_samples = 10⁵, against a short run of
    # two blocks (the fixed cost and the block in flight). The long run may hold more only by
    # its stored rows: time, bath time, exercise, segment and 2 fractions (6 × 8 bytes) ×
    # max_samples, twice over for slack; stored in full it would need 6 × 8 × 10⁶ bytes.
    from ipmc.doping import simulate_redoping
    from ipmc.doping.schedule import Segment
    from ipmc.doping.simulate import BLOCK

    max_samples, n = 100_000, 1_000_000
    n_short = 2 * BLOCK
    allowed = 2 * 6 * F8 * max_samples
    assert 6 * F8 * (n - n_short) > 2 * allowed

    def run(n_samples):
        seg = [Segment(duration=float(n_samples - 1), bath="Na")]
        return simulate_redoping("TEA", "Na", seg, dt=1.0, max_samples=max_samples)

    run(100)  # warm-up
    short, peak_short = peak_bytes(lambda: run(n_short))
    res, peak = peak_bytes(lambda: run(n))
    assert short.record_every == 1 and res.record_every == 16
    assert peak - peak_short < allowed, (peak, peak_short, allowed)


# --------------------------------------------------------------------------- command line

HOSTILE = [
    (["actuator", "step", "--record-every", "0"], 1, ["--record-every", "≥ 1", "0"]),
    (["actuator", "step", "--record-every", "-3"], 1, ["--record-every", "-3"]),
    (["actuator", "step", "--record-every", "abc"], 2, ["--record-every"]),
    (["servo", "--record-every", "0"], 1, ["--record-every", "≥ 1", "0"]),
    (["dope", "simulate", "--record-every", "-1"], 1, ["--record-every", "≥ 1", "-1"]),
    # 300 s at 0.1 ms is 3 000 001 samples, every one stored: above 2·10⁶ rows
    (
        ["actuator", "step", "--duration", "300", "--dt", "1e-4", "--record-every", "1"],
        1,
        ["3,000,001 samples", "max_samples = 2,000,000", "record_every ≥ 2"],
    ),
]


@pytest.mark.parametrize(
    ("args", "code", "needles"), HOSTILE, ids=[" ".join(c[0]) for c in HOSTILE]
)
def test_cli_record_every_hostile_is_one_line_and_touches_nothing(tmp_path, args, code, needles):
    from test_cli_hostile import assert_one_line_error, run_cli, snapshot

    before = snapshot(tmp_path)
    assert_one_line_error(run_cli(args, tmp_path), code, *needles)
    assert snapshot(tmp_path) == before


def test_cli_actuator_step_record_every_stores_every_kth_and_sums_at_full_rate(tmp_path):
    import json

    import pandas as pd

    from test_cli_hostile import run_cli

    args = ["actuator", "step", "--duration", "10", "--dt", "1e-4", "--record-every", "100"]
    proc = run_cli([*args, "--csv", "s.csv", "--json"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = json.loads(proc.stdout)
    table = pd.read_csv(tmp_path / "s.csv")
    assert len(table) == len(range(0, 100_001, 100))
    assert table["time_s"].iloc[1] == pytest.approx(0.01, rel=1e-12)
    full = LinearActuator().step(2.5, duration=10.0, dt=1e-4, record_every=1).summary()
    for key in ACT_KEYS:
        assert got[key] == pytest.approx(full[key], rel=1e-12), key


def test_cli_servo_and_dope_record_every_store_every_kth_with_full_rate_summaries(tmp_path):
    import json

    import pandas as pd

    from ipmc.doping import redoping_study
    from ipmc.servo import servo_study
    from test_cli_hostile import run_cli

    # servo: 5 s at 1 ms = 5001 samples, every 10th kept; the full-rate run is the reference
    proc = run_cli(
        ["servo", "--duration", "5", "--record-every", "10", "--csv", "s.csv", "--json"], tmp_path
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = json.loads(proc.stdout)
    assert len(pd.read_csv(tmp_path / "s.csv")) == len(range(0, 5001, 10))
    full = servo_study("Na", "step:0.002", 5.0, record_every=1).summary()
    for key in ("rms_error_m", "mean_power_w", "energy_j"):
        assert got[key] == pytest.approx(full[key], rel=1e-12), key
    # dope: the rows at the chapter's times are the same with and without decimation
    proc = run_cli(
        ["dope", "simulate", "--minutes", "180", "--record-every", "7", "--json"], tmp_path
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = json.loads(proc.stdout)["rows"]
    ref = redoping_study("TEA", "Na", 10800.0, record_every=1).rows
    assert [r["time_min"] for r in rows] == [r["time_min"] for r in ref]
    assert rows[-1]["x_Na"] == pytest.approx(ref[-1]["x_Na"], rel=1e-12)
