"""Start-up of the command line (issue 15): light ``--help``, numba's cache folder, warm-up."""

from __future__ import annotations

import importlib
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ipmc._numba_cache import numba_cache_dir, user_cache_dir

SRC = Path(__file__).resolve().parents[1] / "src"
HEAVY = ("matplotlib", "numba", "scipy.integrate", "pandas", "dask", "control", "scipy.signal")


def _python(code: str, env: dict | None = None) -> subprocess.CompletedProcess:
    full_env = dict(os.environ, PYTHONPATH=str(SRC), **(env or {}))
    return subprocess.run(
        [sys.executable, "-c", code], env=full_env, capture_output=True, text=True, timeout=120
    )


def test_every_help_imports_nothing_heavy():
    # Every command's --help in one process: the modules loaded afterwards are the union of
    # what any help needs. None of the heavy libraries may be among them.
    code = f"""
import json, sys
from ipmc.cli import app, main
import typer
root = typer.main.get_command(app)
paths = [[]]
for name, cmd in root.commands.items():
    paths.append([name])
    for sub in getattr(cmd, "commands", {{}}):
        paths.append([name, sub])
codes = {{}}
for p in paths:
    try:
        main([*p, "--help"])
    except SystemExit as e:
        codes[" ".join(p)] = e.code
heavy = [m for m in {HEAVY!r} if m in sys.modules]
print(json.dumps({{"codes": codes, "heavy": heavy}}))
"""
    proc = _python(code)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert len(out["codes"]) > 10  # root, every topic and sub-command
    assert set(out["codes"].values()) == {0}, out["codes"]
    assert out["heavy"] == []


def test_user_numba_cache_dir_is_never_overridden(tmp_path):
    assert numba_cache_dir(env={"NUMBA_CACHE_DIR": str(tmp_path)}, package_dir="/proc") == str(
        tmp_path
    )
    proc = _python(
        "import os, ipmc.walker; print(os.environ['NUMBA_CACHE_DIR'])",
        env={"NUMBA_CACHE_DIR": str(tmp_path / "mine")},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == str(tmp_path / "mine")


def test_writable_package_keeps_numbas_default(tmp_path):
    assert numba_cache_dir(env={}, package_dir=tmp_path) is None


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc (read-only)")
def test_read_only_package_caches_under_the_user_cache_dir(tmp_path):
    # /proc stands for a read-only package folder (no file can be created there, even by root)
    env = {"XDG_CACHE_HOME": str(tmp_path)}
    got = numba_cache_dir(env=env, package_dir="/proc")
    assert got == str(user_cache_dir(env))
    if sys.platform.startswith("linux"):
        assert got == str(tmp_path / "ipmc" / "numba")
    assert Path(got).is_dir()


@pytest.mark.slow
def test_warmup_fills_an_empty_cache_and_later_runs_load_it(tmp_path):
    # Cold: `ipmc warmup` compiles into the empty NUMBA_CACHE_DIR; warm: a second warm-up
    # loads every kernel from it, so it must be much faster than the first (no compilation).
    env = dict(os.environ, PYTHONPATH=str(SRC), NUMBA_CACHE_DIR=str(tmp_path))
    cmd = [sys.executable, "-m", "ipmc", "warmup", "--json", "--quiet"]
    cold = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
    assert cold.returncode == 0, cold.stderr[-3000:]
    first = json.loads(cold.stdout)
    assert first["n_failed_tasks"] == 0 and first["cache_dir"] == str(tmp_path)
    assert list(tmp_path.rglob("*.nbi")), "no numba index written"
    warm = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
    second = json.loads(warm.stdout)
    assert second["total_s"] < 0.5 * first["total_s"], (first, second)
    # on a machine with ≥ 2 CPUs the cold run compiled its families in parallel processes;
    # what they wrote to the cache concurrently is complete: one process loads it all
    # quickly too
    seq = subprocess.run(cmd + ["--workers", "1"], env=env, capture_output=True, text=True)
    third = json.loads(seq.stdout)
    assert third["n_failed_tasks"] == 0 and third.keys() == first.keys()
    assert third["total_s"] < 0.5 * first["total_s"], (first, third)


def test_parallel_warmup_runs_every_task_of_the_sequential_one():
    # The families in spawned worker processes report the same tasks, in the same order, as
    # the list the sequential warm-up runs; the progress callback sees each task once.
    from ipmc.cli.warmup import FAMILIES, warmup

    expected = [name for make in FAMILIES.values() for name, _ in make()]
    seen: list[tuple[str, int, int]] = []
    res = warmup(lambda name, i, n: seen.append((name, i, n)), workers=2)
    assert res.failed == {}
    assert list(res.seconds) == expected
    assert sorted(i for _, i, _ in seen) == list(range(len(expected)))
    assert sorted(name for name, _, _ in seen) == sorted(expected)
    assert {n for _, _, n in seen} == {len(expected)}


def test_warmup_workers_refused_below_one():
    from ipmc.cli.warmup import warmup
    from ipmc.errors import ParameterError

    with pytest.raises(ParameterError, match=r"workers = 0 is outside the allowed range \[1"):
        warmup(workers=0)


# -- a warm walk loads only what it uses ---------------------------------------------------
WALK_ARGS = ["walk", "--preset", "goswami", "--slope-deg", "3", "--drive", "passive"]
WALK_ARGS += ["--find-gait", "--json"]
#: Not needed by `ipmc walk ... --find-gait --json`: plotting, the cluster, the tables (the
#: per-step DataFrame is built on first access only), the control and ODE/optimiser parts
#: of scipy, the design search, the sweep engine, and rich (nothing is printed through it).
NOT_FOR_WALK = tuple(m for m in HEAVY if m != "numba") + (
    "pyarrow",
    "distributed",
    "scipy.optimize",
    "rich",
    "ipmc.actuator",  # the passive Goswami walker has no hip actuator
    "ipmc.sweep",
    "ipmc.walker.design",
    "ipmc.walker.doping_effect",
    "ipmc.walker.entrainment",
)


def test_walk_find_gait_json_imports_only_what_it_needs():
    # The CLI entry runs in-process in a fresh interpreter; afterwards sys.modules holds every
    # module the command loaded. numba must be among them (the kernel ran: the check can fail).
    code = f"""
import contextlib, io, json, sys
from ipmc.cli import main
buf = io.StringIO()
with contextlib.redirect_stdout(buf):
    try:
        main({WALK_ARGS!r})
    except SystemExit as e:
        code = e.code
loaded = [m for m in {NOT_FOR_WALK!r} if m in sys.modules]
print(json.dumps({{"code": code, "loaded": loaded, "numba": "numba" in sys.modules,
                  "summary": json.loads(buf.getvalue())}}))
"""
    proc = _python(code)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["code"] == 0
    assert out["numba"] is True
    assert out["loaded"] == []
    # Second route to the same numbers: the public API in this process, through the same
    # JSON writer (the lazy per-step table must not change a single printed digit).
    from ipmc import _json
    from ipmc.walker import Passive, WalkerParams, walk_study

    params = WalkerParams.goswami(slope=math.radians(3.0))
    study = walk_study(params, None, Passive(), n_steps=20, find_gait=True)
    assert out["summary"] == json.loads(_json.dumps(study.summary()))


def test_walker_package_loads_its_submodules_on_first_use():
    code = """
import json, sys
import ipmc.walker as w
before = sorted(m for m in sys.modules if m.startswith("ipmc.walker."))
homes = {}
for name in w.__all__:
    obj = getattr(w, name)
    homes[name] = getattr(obj, "__module__", None) or type(obj).__name__
design = w.design.__name__  # a submodule as an attribute, as before the lazy loading
try:
    w.no_such_name
    missing = "no error"
except AttributeError as exc:
    missing = str(exc)
print(json.dumps({"before": before, "homes": homes, "design": design, "missing": missing,
                  "dir_ok": set(w.__all__) <= set(dir(w))}))
"""
    # the function `doping_effect` shares its name with its submodule: loading the submodule
    # first (through the design module) must leave the package's name the function
    shadow = """
import ipmc.walker.design
from ipmc.walker import doping_effect
import ipmc.walker
print(callable(doping_effect), ipmc.walker.doping_effect is doping_effect,
      doping_effect.__module__)
"""
    proc = _python(shadow)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.split() == ["True", "True", "ipmc.walker.doping_effect"]
    proc = _python(code)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["before"] == []
    assert out["design"] == "ipmc.walker.design"
    assert "no_such_name" in out["missing"]
    assert out["dir_ok"]
    # each class/function resolves to the object defined in (or re-exported by) its module
    import ipmc.walker as w

    for name in w.__all__:
        home = importlib.import_module(f"ipmc.walker.{w._HOME[name]}")
        assert getattr(w, name) is getattr(home, name), name
    assert out["homes"]["DesignSearch"] == "ipmc.walker.design"
    assert out["homes"]["simulate_walk"] == "ipmc.walker.simulate"


def _pandas_summary(r, skip=None) -> dict:
    """The walk summary computed the way it was before the lazy table: pandas reductions on
    ``r.steps`` (Series.sum/mean skip NaN), an independent route to the same scalars."""
    st = r.steps
    n = len(st)
    k0 = n // 2 if skip is None else min(int(skip), n)
    w = st.iloc[k0:]
    dur = float(w["period_s"].sum())
    nan = float("nan")
    speed = float(w["length_m"].sum()) / dur if dur > 0 else nan
    mg = r.params.total_mass * r.params.g
    p_el = float(w["electrical_energy_j"].sum()) / dur if dur > 0 else nan
    p_mech = float(w["actuator_work_j"].sum()) / dur if dur > 0 else nan
    return {
        "n_steps": n,
        "distance_m": float(st["length_m"].sum()),
        "speed_m_per_s": speed,
        "step_period_s": float(w["period_s"].mean()) if len(w) else nan,
        "step_length_m": float(w["length_m"].mean()) if len(w) else nan,
        "mean_power_w": p_el,
        "mechanical_power_w": p_mech,
        "impact_loss_w": float(w["impact_loss_j"].sum()) / dur if dur > 0 else nan,
        "cost_of_transport": p_el / (mg * speed) if speed and speed > 0 else nan,
    }


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def test_walk_summary_without_pandas_equals_the_pandas_reductions():
    import dataclasses
    import pickle

    from ipmc.actuator import LinearActuator
    from ipmc.walker import SquareWave, WalkerParams, simulate_walk
    from ipmc.walker import dynamics as dyn

    r = simulate_walk(
        WalkerParams.chapter(),
        LinearActuator(n_parallel=4, n_series=3),
        SquareWave(period=0.44, amplitude=2.5),
        n_steps=9,
    )
    # the table: a step column, then the kernel's columns, `switched` as bool; built once
    assert list(r.steps.columns) == ["step", *dyn.STEP_COLS]
    assert r.steps["switched"].dtype == bool
    assert r.steps["step"].tolist() == list(range(9))
    assert np.array_equal(r.steps[list(dyn.STEP_COLS)].to_numpy(float), r.step_table)
    assert r.steps is r.steps and r.n_steps == 9
    # NaN cells (a column the kernel left undefined) are skipped by pandas; so by summary()
    holey = r.step_table.copy()
    holey[[1, 6], dyn.STEP_COLS.index("electrical_energy_j")] = np.nan
    holey[:, dyn.STEP_COLS.index("impact_loss_j")] = np.nan
    for res in (r, dataclasses.replace(r, step_table=holey)):
        for skip in (None, 0, 3, 8, 9, 20):
            ours, ref = res.summary(skip), _pandas_summary(res, skip)
            assert all(_same(ours[k], ref[k]) for k in ref), (skip, ours, ref)
    # one release of the old constructor argument: steps=DataFrame warns and round-trips
    fields = {f.name: getattr(r, f.name) for f in dataclasses.fields(r) if f.init}
    del fields["step_table"]
    with pytest.warns(DeprecationWarning, match="step_table"):
        old = type(r)(steps=r.steps, **fields)
    assert old.steps is r.steps and np.array_equal(old.step_table, r.step_table)
    clone = pickle.loads(pickle.dumps(r))
    assert clone.steps.equals(r.steps)
    pairs = zip(clone.summary().values(), r.summary().values(), strict=True)
    assert all(_same(a, b) if isinstance(a, float) else a == b for a, b in pairs)
