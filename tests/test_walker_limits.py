"""Bounded memory and physics sanity of the walker (issue 14).

References: the storage arithmetic (rows × 12 columns × 8 bytes; the kernel's step bound
(max_time − t0)/dt + 4 n_steps + 16), the presets' own masses and lengths (chapter §8.4,
Goswami et al. 1998), and the undecimated run as the second method for the decimated one.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from ipmc.errors import ParameterError
from ipmc.walker import Passive, WalkerParams, simulate_walk
from ipmc.walker.params import LENGTH_RANGE_M, MASS_RANGE_KG

GOSWAMI = WalkerParams.goswami(slope=math.radians(3.0))


def test_default_walk_records_every_step():
    r = simulate_walk(GOSWAMI, None, Passive(), n_steps=4)
    # every integrator step of 0.02·√(l/g) (plus event landings): no decimation
    assert np.median(np.diff(r.time)) == pytest.approx(0.02 * GOSWAMI.time_scale, rel=1e-9)


def test_decimated_series_spans_the_walk_and_keeps_the_step_table():
    full = simulate_walk(GOSWAMI, None, Passive(), n_steps=20)
    small = simulate_walk(GOSWAMI, None, Passive(), n_steps=20, max_samples=300)
    assert 150 <= small.time.size <= 300
    # the per-step table and the summary are not decimated
    assert small.steps.equals(full.steps)
    assert small.summary()["speed_m_per_s"] == full.summary()["speed_m_per_s"]
    # uniform decimation of the same samples: every kept sample is one of the full run's
    idx = np.searchsorted(full.time, small.time)
    assert np.array_equal(full.time[idx], small.time)
    assert np.array_equal(full.stance_angle[idx], small.stance_angle)
    # uniform thinning: the kept samples are evenly spread over the whole walk (the same index
    # stride at the start and at the end), not the first samples kept and the rest dropped
    stride = np.diff(idx)
    q = stride.size // 4
    assert np.median(stride[:q]) == np.median(stride[-q:])
    # exactly every k-th integrator step from the first, k a power of 2 (halving keeps rows
    # 0, 2, 4, …; no row lost at a halving)
    assert idx[0] == 0 and np.all(stride == stride[0])
    assert stride[0] & (stride[0] - 1) == 0
    assert small.time[-1] >= full.time[-1] - 2 * np.median(np.diff(small.time))
    assert small.time[-1] > full.time[-1] - 0.05 * (full.time[-1] - full.time[0])


def test_fixed_record_every():
    full = simulate_walk(GOSWAMI, None, Passive(), n_steps=3)
    r = simulate_walk(GOSWAMI, None, Passive(), n_steps=3, record_every=5)
    assert np.array_equal(r.time, full.time[::5][: r.time.size])
    assert r.time.size == -(-full.time.size // 5)


def test_oversized_recording_is_refused_up_front():
    # 100 000 steps of Goswami's walker: max_time = 30·√(l/g) per step, dt = 0.02·√(l/g)
    # -> up to 1500·100 000 + 4·100 000 + 16 = 150 400 016 integrator steps
    with pytest.raises(ParameterError, match=r"150,400,016 steps.*max_samples = 1,000,000"):
        simulate_walk(GOSWAMI, None, Passive(), n_steps=100_000, record_every=1)
    # 10⁷ steps: the per-step table alone is 10⁷ × 13 × 8 bytes = 992 MiB > 512 MiB
    with pytest.raises(ParameterError, match=r"would store 1,0\d\d MiB"):
        simulate_walk(GOSWAMI, None, Passive(), n_steps=10_000_000)
    with pytest.raises(ParameterError, match="record_every"):
        simulate_walk(GOSWAMI, None, Passive(), n_steps=3, record_every=0)
    with pytest.raises(ParameterError, match="max_samples"):
        simulate_walk(GOSWAMI, None, Passive(), n_steps=3, max_samples=1)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("m_leg", 1e3 * 10.0 * 1.01),  # beyond 10³ × the heaviest preset mass
        ("m_hip", 1e-3 * 5e-3 * 0.5),  # below 10⁻³ × the lightest
        ("a", 600.0),
        ("b", 1e-5),
        ("g", 1e4),
    ],
)
def test_absurd_walkers_are_refused_unless_allowed(field, value):
    base = WalkerParams.goswami().to_dict()
    base.pop("l")
    base[field] = value
    with pytest.raises(ParameterError, match=rf"{field} = .*allow_extreme=True"):
        WalkerParams(**base)
    p = WalkerParams(**base, allow_extreme=True)
    assert getattr(p, field) == value


def test_presets_lie_inside_the_buildable_ranges():
    for p in (WalkerParams.chapter(), WalkerParams.chapter_experimental(), WalkerParams.goswami()):
        assert MASS_RANGE_KG[0] * 1e3 <= min(p.m_leg, p.m_hip)
        assert max(p.m_leg, p.m_hip) * 1e3 <= MASS_RANGE_KG[1] * 1.0001
        assert LENGTH_RANGE_M[0] * 1e3 <= min(p.a, p.b) * 1.0001
        assert max(p.a, p.b) * 1e3 <= LENGTH_RANGE_M[1] * 1.0001


def test_hip_pulley_larger_than_the_leg_is_refused():
    with pytest.raises(ParameterError, match="r_hip = 0.2 m"):
        WalkerParams.chapter(r_hip=0.2)
    assert WalkerParams.chapter(r_hip=0.2, allow_extreme=True).r_hip == 0.2
    with pytest.raises(ParameterError, match="allow_extreme must be"):
        WalkerParams.from_dict({**WalkerParams.chapter().to_dict(), "allow_extreme": "yes"})


@pytest.mark.slow
def test_hundred_thousand_steps_stay_below_one_gigabyte():
    """Issue 14: ``ipmc walk --steps 100000`` peaked at 15.3 GB; now < 1 GB with its summary."""
    code = (
        "import json, resource, sys\n"
        "from ipmc.cli import main\n"
        "sys.argv = ['ipmc', 'walk', '--preset', 'goswami', '--drive', 'passive',"
        " '--steps', '100000', '--json']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print('RSS', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=1200, check=False
    )
    assert out.returncode == 0, out.stderr
    rss_kb = int(out.stderr.split("RSS")[-1].split()[0])
    assert rss_kb < 1024**2, f"peak RSS {rss_kb / 1024:.0f} MB"
    assert '"n_steps": 100000' in out.stdout


def test_clock_drive_switches_land_on_integrator_steps():
    # The kernel steps exactly onto each switch of a ±V square wave (rising edges at n·T,
    # falling edges at (n + duty)·T): every edge inside the walk is a recorded sample time.
    from ipmc.actuator import LinearActuator
    from ipmc.walker import SquareWave

    params = WalkerParams.chapter()
    drive = SquareWave(period=0.44, amplitude=2.5)
    r = simulate_walk(params, LinearActuator(ion="Na", n_parallel=4, n_series=3), drive, n_steps=6)
    edges = np.arange(1, int(r.time[-1] / 0.22)) * 0.22  # duty 0.5: an edge every T/2
    nearest = np.abs(r.time[None, :] - edges[:, None]).min(axis=1)
    assert edges.size >= 4
    assert np.all(nearest < 1e-9), nearest


def test_recorded_actuator_displacement_is_the_hip_pulley_times_the_inter_leg_angle():
    # the coupling's kinematics (docs/walker.md): contraction y = r_h ψ, ψ = θ_A − θ_B the
    # inter-leg angle of the physical legs (the record is in the stance/swing frame, σ = ±1)
    from ipmc.actuator import LinearActuator
    from ipmc.walker import SquareWave

    p = WalkerParams.chapter()
    r = simulate_walk(
        p,
        LinearActuator(n_parallel=4, n_series=3),
        SquareWave(period=0.44, amplitude=2.5),
        n_steps=2,
    )
    psi = (r.stance_angle - r.swing_angle) * r.stance_leg
    np.testing.assert_allclose(r.actuator_displacement, p.r_hip * psi, rtol=1e-12, atol=1e-15)
    assert np.ptp(r.actuator_displacement) > 0
