"""The sweep engine: grids, store, executors (serial / processes / Dask), resume, faults, CLI.

Reference values: the point functions in tests/_sweep_points.py have closed forms
(y = c x³, dy/dx = 3 c x², n²), so every stored metric is checked against its formula; the
serial executor is the second method the process and Dask executors are compared with.
"""

from __future__ import annotations

import faulthandler
import hashlib
import logging
import math
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import _sweep_points
from _store_checks import rows
from ipmc.cli import main
from ipmc.errors import DataError, IPMCError, MissingDependencyError, ParameterError
from ipmc.sweep import (
    Grid,
    ResultStore,
    export_csv,
    export_parquet,
    load_config,
    load_results,
    point_hash,
    run_sweep,
    store_info,
)

TESTS = Path(__file__).resolve().parent
VOLATILE = ["duration_s", "finished_utc"]  # the only columns allowed to differ by executor


def _table(store: Path) -> pd.DataFrame:
    return load_results(store).drop(columns=VOLATILE)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _write_config(path: Path, body: str) -> Path:
    path.write_text(body, encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------
# Grid
# ---------------------------------------------------------------------------------------------


def test_grid_cartesian_zipped_fixed_order():
    g = Grid(
        {"a": [1, 2], "b": ["u", "v", "w"]},
        zipped=[{"c": [0.1, 0.2], "d": [10, 20]}],
        fixed={"e": True},
    )
    pts = g.points()
    assert len(g) == 2 * 3 * 2 == len(pts)
    assert g.shape == (2, 3, 2)
    assert g.names == ("a", "b", "c", "d", "e")
    # first axis slowest, zipped group last and advancing together
    assert pts[0] == {"a": 1, "b": "u", "c": 0.1, "d": 10, "e": True}
    assert pts[1] == {"a": 1, "b": "u", "c": 0.2, "d": 20, "e": True}
    assert pts[-1] == {"a": 2, "b": "w", "c": 0.2, "d": 20, "e": True}
    assert len({point_hash(p) for p in pts}) == len(pts)
    assert Grid.from_dict(g.to_dict()).points() == pts


def test_grid_range_table_is_linspace_and_geomspace():
    g = Grid({"f": {"start": 0.5, "stop": 3.0, "num": 6}})
    np.testing.assert_allclose([p["f"] for p in g], np.linspace(0.5, 3.0, 6), rtol=0, atol=0)
    g = Grid({"f": {"start": 1.0, "stop": 100.0, "num": 3, "log": True}})
    np.testing.assert_allclose([p["f"] for p in g], [1.0, 10.0, 100.0], rtol=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"axes": {"x": []}}, "axis 'x' is empty"),
        ({"axes": {"x": [1, 2, 1]}}, "repeats the value 1"),
        ({"axes": {"x": [1]}, "zipped": [{"a": [1, 2], "b": [1]}]}, "same length"),
        ({"axes": {"x": [1]}, "zipped": [{"a": [1, 1, 2], "b": [2, 2, 2]}]}, "repeats a row"),
        ({"axes": {"x": [1]}, "fixed": {"x": 2}}, "given twice"),
        ({"axes": {"x": [[1, 2]]}}, "must be a scalar"),
        ({"axes": {"x": [math.nan]}}, "must be finite"),
        ({"axes": {"not a name": [1]}}, "not a valid Python identifier"),
        ({"axes": {"x": {"start": 0, "stop": 1}}}, "start, stop, num"),
        ({"axes": {"x": {"start": 0.0, "stop": 1.0, "num": 3, "log": True}}}, "log range"),
    ],
)
def test_grid_validation(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        Grid(**kwargs)


@settings(max_examples=40, deadline=None)
@given(
    st.dictionaries(
        st.sampled_from(["a", "b", "c", "d"]),
        st.lists(st.integers(-50, 50), min_size=1, max_size=4, unique=True),
        min_size=1,
        max_size=4,
    )
)
def test_grid_size_is_product_and_points_distinct(axes):
    g = Grid(axes)
    pts = g.points()
    assert len(pts) == math.prod(len(v) for v in axes.values())
    assert len(set(g.hashes())) == len(pts)
    for name, values in axes.items():
        # every axis value appears equally often (cartesian product)
        counts = pd.Series([p[name] for p in pts]).value_counts()
        assert set(counts.index) == set(values)
        assert counts.nunique() == 1


# ---------------------------------------------------------------------------------------------
# Running, store, errors
# ---------------------------------------------------------------------------------------------


def test_serial_and_processes_give_same_table_with_analytic_values(tmp_path):
    grid = Grid({"x": [float(v) for v in np.linspace(-2, 2, 9)], "c": [0.5, 2.0]})
    s1 = run_sweep(_sweep_points.cubic, grid, store=tmp_path / "s.sqlite", executor="serial")
    s2 = run_sweep("_sweep_points:cubic", grid, store=tmp_path / "p.sqlite", workers=2)
    assert s1.n_run == s2.n_run == 18 and s2.executor == "processes"
    a, b = _table(tmp_path / "s.sqlite"), _table(tmp_path / "p.sqlite")
    pd.testing.assert_frame_equal(a, b)
    np.testing.assert_allclose(a["y"], a["c"] * a["x"] ** 3, rtol=1e-15)
    np.testing.assert_allclose(a["dy_dx"], 3 * a["c"] * a["x"] ** 2, rtol=1e-15)
    assert list(a.columns[:4]) == ["x", "c", "y", "dy_dx"]
    assert (a["status"] == "ok").all() and (a["error"] == "").all()
    assert a["point_hash"].tolist() == grid.hashes()


def test_raising_points_are_recorded_and_sweep_goes_on(tmp_path):
    store = tmp_path / "e.sqlite"
    s = run_sweep(_sweep_points.odd_fails, {"n": list(range(10))}, store=store, workers=2)
    assert s.counts == {"error": 5, "ok": 5}
    df = load_results(store, traceback=True)
    bad = df[df["n"] % 2 == 1]
    assert (bad["status"] == "error").all()
    assert bad["error"].tolist() == [
        f"ValueError: odd n={n} is not allowed" for n in (1, 3, 5, 7, 9)
    ]
    assert bad["traceback"].str.contains("odd_fails").all()
    assert bad["n_squared"].isna().all()
    good = df[df["n"] % 2 == 0]
    assert (good["status"] == "ok").all()
    assert good["n_squared"].tolist() == [0, 4, 16, 36, 64]
    # errors count as finished unless retried
    assert (
        run_sweep(
            _sweep_points.odd_fails, {"n": list(range(10))}, store=store, executor="serial"
        ).n_run
        == 0
    )
    again = run_sweep(
        _sweep_points.odd_fails,
        {"n": list(range(10))},
        store=store,
        executor="serial",
        retry_errors=True,
    )
    assert again.n_run == 5 and again.counts == {"error": 5}
    assert len(load_results(store)) == 10


def test_bad_returns_and_custom_status(tmp_path):
    run_sweep(
        _sweep_points.returns_array, {"x": [1.0]}, store=tmp_path / "a.sqlite", executor="serial"
    )
    df = load_results(tmp_path / "a.sqlite")
    assert df.loc[0, "status"] == "error"
    assert "metric 'y' must be a scalar" in df.loc[0, "error"]
    run_sweep(
        _sweep_points.returns_list, {"x": [1.0]}, store=tmp_path / "l.sqlite", executor="serial"
    )
    assert "must return a dict" in load_results(tmp_path / "l.sqlite").loc[0, "error"]
    s = run_sweep(
        _sweep_points.falls_below,
        {"x": [-1.0, 0.5]},
        store=tmp_path / "f.sqlite",
        executor="serial",
    )
    assert s.counts == {"fell": 1, "ok": 1}
    df = load_results(tmp_path / "f.sqlite")
    assert df["status"].tolist() == ["fell", "ok"] and df["margin"].tolist() == [-1.0, 0.5]


def test_resume_in_process_skips_finished(tmp_path, monkeypatch):
    log = tmp_path / "calls.log"
    monkeypatch.setenv("IPMC_SWEEP_TEST_LOG", str(log))
    store = tmp_path / "r.sqlite"
    xs = [float(v) for v in range(12)]
    first = run_sweep(_sweep_points.cubic, {"x": xs[:5]}, store=store, executor="serial")
    assert first.n_run == 5
    log.unlink()
    full = run_sweep(_sweep_points.cubic, {"x": xs}, store=store, workers=2)
    assert (full.n_skipped, full.n_run) == (5, 7)
    computed = sorted(float(v) for v in log.read_text().split())
    assert computed == xs[5:]
    df = load_results(store)
    assert df["x"].tolist() == xs and df["point_hash"].is_unique
    np.testing.assert_allclose(df["y"], np.array(xs) ** 3)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.booleans(), min_size=1, max_size=12), st.booleans())
def test_resume_property_each_point_computed_once(first_mask, second_full):
    """Property: over any sequence of partial runs, every point is computed exactly once."""
    import tempfile

    xs = [float(i) for i in range(len(first_mask))]
    first = [x for x, m in zip(xs, first_mask, strict=True) if m] or xs[:1]
    with tempfile.TemporaryDirectory() as tmp:
        store, log = Path(tmp) / "p.sqlite", Path(tmp) / "log"
        old = os.environ.get("IPMC_SWEEP_TEST_LOG")
        os.environ["IPMC_SWEEP_TEST_LOG"] = str(log)
        try:
            run_sweep(_sweep_points.cubic, {"x": first}, store=store, executor="serial")
            if not second_full:  # an intermediate partial run over another subset
                run_sweep(_sweep_points.cubic, {"x": xs[::2]}, store=store, executor="serial")
            run_sweep(_sweep_points.cubic, {"x": xs}, store=store, executor="serial")
        finally:
            if old is None:
                del os.environ["IPMC_SWEEP_TEST_LOG"]
            else:
                os.environ["IPMC_SWEEP_TEST_LOG"] = old
        computed = sorted(float(v) for v in log.read_text().split())
        assert computed == xs
        assert load_results(store)["x"].tolist() == xs


def test_interrupted_cli_sweep_resumes_without_recomputing(tmp_path, monkeypatch):
    """SIGINT (Ctrl-C) to a running `ipmc sweep run`, then resume: nothing finished is redone."""
    # 160 points of 50 ms on 2 workers: ≈ 4 s of sweep, so that the interrupt sent once 6 rows
    # are stored lands mid-sweep (with 40 points a fast start-up let the sweep finish first)
    n = 160
    cfg = _write_config(
        tmp_path / "slow.toml",
        f"""
[sweep]
function = "_sweep_points:cubic"
store = "slow.sqlite"
executor = "processes"
workers = 2

[grid]
x = {[float(i) for i in range(n)]}

[fixed]
delay_s = 0.05
""",
    )
    store = tmp_path / "slow.sqlite"
    log1 = tmp_path / "run1.log"
    env = dict(
        os.environ,
        IPMC_SWEEP_TEST_LOG=str(log1),
        PYTHONPATH=os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]),
    )
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "from ipmc.cli import main; main()",
            "sweep",
            "run",
            str(cfg),
            "--no-progress",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a shell's background job starts with SIGINT ignored, and the child would inherit it:
        # give it the default disposition, as in a terminal (Python then raises KeyboardInterrupt)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 60
        while rows(store) < 6 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err
    with ResultStore(store) as st:
        kept = {h for h in st.finished()}
    assert 6 <= len(kept) < n, "the interrupt must land mid-sweep"
    kept_x = set(load_results(store)["x"])

    log2 = tmp_path / "run2.log"
    monkeypatch.setenv("IPMC_SWEEP_TEST_LOG", str(log2))
    s = load_config(cfg).run(workers=2)
    assert s.n_skipped == len(kept) and s.n_run == n - len(kept)
    recomputed = [float(v) for v in log2.read_text().split()]
    assert len(recomputed) == n - len(kept)  # each missing point once
    assert not kept_x & set(recomputed)  # no finished point recomputed
    df = load_results(store)
    assert sorted(df["x"]) == [float(i) for i in range(n)] and df["point_hash"].is_unique
    np.testing.assert_allclose(df["y"], df["x"] ** 3)


def test_ctrl_c_in_serial_sweep_keeps_finished_points(tmp_path):
    store = tmp_path / "i.sqlite"
    xs = [1.0, 2.0, 3.0, 4.0]
    with pytest.raises(KeyboardInterrupt):
        run_sweep(_sweep_points.interrupted_at, {"x": xs}, store=store, executor="serial")
    assert load_results(store)["x"].tolist() == [1.0, 2.0]  # finished before the interrupt
    s = run_sweep(
        _sweep_points.interrupted_at, {"x": [1.0, 2.0, 4.0]}, store=store, executor="serial"
    )
    assert (s.n_skipped, s.n_run) == (2, 1)


def test_unknown_and_missing_parameters_leave_no_store(tmp_path):
    store = tmp_path / "x.sqlite"
    with pytest.raises(ParameterError, match=r"unknown parameter\(s\) 'z'.*accepts: x, c, delay_s"):
        run_sweep(_sweep_points.cubic, {"x": [1.0], "z": [2]}, store=store)
    with pytest.raises(ParameterError, match=r"needs parameter\(s\) 'x'"):
        run_sweep(_sweep_points.cubic, {"c": [1.0]}, store=store)
    with pytest.raises(ParameterError, match="reserved"):
        run_sweep(_sweep_points.cubic, {"x": [1.0], "status": ["a"]}, store=store)
    with pytest.raises(ParameterError, match="executor must be one of"):
        run_sweep(_sweep_points.cubic, {"x": [1.0]}, store=store, executor="threads")
    with pytest.raises(ParameterError, match="workers must be an integer"):
        run_sweep(_sweep_points.cubic, {"x": [1.0]}, store=store, workers=0)
    with pytest.raises(ParameterError, match="cannot be sent to worker processes"):
        run_sweep(lambda x: {"y": x}, {"x": [1.0]}, store=store, executor="processes")
    assert not store.exists()


def test_dead_worker_process_is_a_clear_error_finished_points_kept(tmp_path):
    store = tmp_path / "dead.sqlite"
    with pytest.raises(IPMCError, match="worker process died unexpectedly"):
        run_sweep(_sweep_points.dies_at, {"x": [1.0, 2.0, 3.0]}, store=store, workers=1)
    # the points before the crash are stored; the rest runs on resume (serially here)
    kept = set(load_results(store)["x"]) if store.exists() else set()
    assert kept <= {1.0, 2.0}
    s = run_sweep(_sweep_points.dies_at, {"x": [1.0, 2.0]}, store=store, executor="serial")
    assert s.n_skipped == len(kept) and len(load_results(store)) == 2


def test_point_function_workers_cannot_load_is_a_clear_error(tmp_path):
    store = tmp_path / "nl.sqlite"
    with pytest.raises(IPMCError, match="cannot import the point function's module"):
        run_sweep(_sweep_points.NotImportable(), {"x": [1.0, 2.0]}, store=store, workers=1)
    assert rows(store) == 0  # nothing recorded as a (skippable) error


def test_store_guards(tmp_path):
    store = tmp_path / "g.sqlite"
    run_sweep(_sweep_points.cubic, {"x": [1.0]}, store=store, executor="serial")
    before = _digest(store)
    with pytest.raises(ParameterError, match="holds results of '_sweep_points:cubic'"):
        run_sweep(_sweep_points.odd_fails, {"n": [1]}, store=store, executor="serial")
    assert _digest(store) == before
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database at all" * 10)
    with pytest.raises(DataError, match="not an ipmc sweep store .not an SQLite file"):
        load_results(junk)
    other = tmp_path / "other.sqlite"
    con = sqlite3.connect(other)
    con.execute("CREATE TABLE t (a)")
    con.commit()
    con.close()
    with pytest.raises(DataError, match="not an ipmc sweep store"):
        load_results(other)
    with pytest.raises(DataError, match="no sweep store"):
        store_info(tmp_path / "missing.sqlite")
    assert not (tmp_path / "missing.sqlite").exists()


def test_exports(tmp_path, monkeypatch):
    store = tmp_path / "x.sqlite"
    run_sweep(_sweep_points.cubic, {"x": [1.0, 2.0]}, store=store, executor="serial")
    out = export_csv(store, tmp_path / "out" / "x.csv")
    back = pd.read_csv(out)
    assert back["y"].tolist() == [1.0, 8.0] and back["status"].tolist() == ["ok", "ok"]
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # as if pyarrow were not installed
    with pytest.raises(MissingDependencyError, match=r"pip install 'ipmc\[parquet\]'"):
        export_parquet(store, tmp_path / "x.parquet")
    assert not (tmp_path / "x.parquet").exists()


def test_parquet_export_roundtrip(tmp_path):
    pytest.importorskip("pyarrow", reason="pyarrow is not installed (optional extra 'parquet')")
    store = tmp_path / "x.sqlite"
    run_sweep(_sweep_points.cubic, {"x": [1.0, 2.0]}, store=store, executor="serial")
    pq = export_parquet(store, tmp_path / "x.parquet")
    assert pd.read_parquet(pq)["y"].tolist() == [1.0, 8.0]


def test_progress_bar_runs(tmp_path, capsys):
    s = run_sweep(
        _sweep_points.odd_fails,
        {"n": [0, 1, 2]},
        store=tmp_path / "p.sqlite",
        executor="serial",
        progress=True,
    )
    assert s.counts == {"error": 1, "ok": 2}
    err = capsys.readouterr().err
    assert "3/3" in err and "1 failed" in err


# ---------------------------------------------------------------------------------------------
# Configs and CLI
# ---------------------------------------------------------------------------------------------

GOOD_CONFIG = """
[sweep]
function = "_sweep_points:cubic"
store = "cfg.sqlite"
executor = "serial"

[grid]
x = {start = -1.0, stop = 1.0, num = 5}

[[zip]]
c = [1.0, 2.0]
delay_s = [0.0, 0.0001]
"""


def test_cli_run_status_export(tmp_path, capsys):
    cfg = _write_config(tmp_path / "cfg.toml", GOOD_CONFIG)
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "run", str(cfg), "--json"])
    assert exc.value.code in (0, None)
    store = tmp_path / "cfg.sqlite"
    df = load_results(store)
    assert len(df) == 10
    np.testing.assert_allclose(df["y"], df["c"] * df["x"] ** 3)
    assert (tmp_path / "cfg.run.json").exists()  # <store-stem>.run.json
    assert not (tmp_path / "run.json").exists()
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main(["sweep", "status", str(store)])
    out = capsys.readouterr().out
    assert "points       10 of 10" in out and "ok" in out
    with pytest.raises(SystemExit):
        main(["sweep", "export", str(store), "--csv", str(tmp_path / "e.csv")])
    pd.testing.assert_frame_equal(
        pd.read_csv(tmp_path / "e.csv").drop(columns=VOLATILE + ["error"]),
        df.drop(columns=VOLATILE + ["error"]),
        check_dtype=False,
    )
    # resume through the CLI, with the store overridden: nothing to do
    with pytest.raises(SystemExit):
        main(["sweep", "run", str(cfg), "--store", str(store), "--json"])
    assert '"n_skipped": 10' in capsys.readouterr().out


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("[sweep\nfunction = 1", "is not valid TOML"),
        (
            '[sweep]\nfunction = "_sweep_points:cubic"\n[grid]\nx = [1.0]\nzz = [2]\n',
            "unknown parameter(s) 'zz'",
        ),
        ('[sweep]\nfunction = "_sweep_points:nope"\n[grid]\nx = [1.0]\n', "no attribute 'nope'"),
        ('[sweep]\nfunction = "_sweep_points:cubic"\n[gird]\nx = [1.0]\n', "unknown table(s)"),
        (
            '[sweep]\nfunction = "_sweep_points:cubic"\nstroe = "a"\n[grid]\nx = [1.0]\n',
            "unknown key(s) 'stroe'",
        ),
        ('[sweep]\nfunction = "_sweep_points:cubic"\n[grid]\nx = []\n', "axis 'x' is empty"),
    ],
)
def test_cli_bad_config_exit_1_store_untouched(tmp_path, capsys, body, message):
    store = tmp_path / "keep.sqlite"
    run_sweep(_sweep_points.cubic, {"x": [5.0]}, store=store, executor="serial")
    before = _digest(store)
    cfg = _write_config(tmp_path / "bad.toml", body)
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "run", str(cfg), "--store", str(store)])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and "Traceback" not in err
    assert _digest(store) == before


def test_cli_usage_errors_exit_2(tmp_path):
    cfg = _write_config(tmp_path / "cfg.toml", GOOD_CONFIG)
    for argv in (
        ["sweep", "run", str(cfg), "--executor", "threads"],
        ["sweep", "run", str(cfg), "--workers", "0"],
        ["sweep", "export", str(tmp_path / "cfg.sqlite")],
    ):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2, argv
    assert not (tmp_path / "cfg.sqlite").exists()


def test_cli_missing_store_exit_1(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "status", str(tmp_path / "nope.sqlite")])
    assert exc.value.code == 1 and "no sweep store" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# Dask
# ---------------------------------------------------------------------------------------------


def test_missing_dask_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed → ImportError
    with pytest.raises(MissingDependencyError, match=r"pip install 'ipmc\[dask\]'"):
        run_sweep(_sweep_points.cubic, {"x": [1.0]}, store=tmp_path / "d.sqlite", executor="dask")
    assert not (tmp_path / "d.sqlite").exists()


@pytest.fixture(scope="module")
def by_value():
    """Ship tests/_sweep_points.py to Dask workers by value (they need not import tests/)."""
    pytest.importorskip(
        "distributed", reason="dask.distributed is not installed (pip install 'ipmc[dask]')"
    )
    import cloudpickle

    cloudpickle.register_pickle_by_value(_sweep_points)
    faulthandler.dump_traceback_later(240, exit=True)  # never hang CI: dump stacks and exit
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()
        cloudpickle.unregister_pickle_by_value(_sweep_points)


@pytest.fixture(scope="module")
def dask_cluster(by_value):
    import distributed

    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        protocol="tcp",
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
    )
    client = distributed.Client(cluster, timeout=30)
    try:
        yield cluster, client
    finally:
        client.close()
        cluster.close()


def test_dask_cluster_gives_same_table_as_serial(dask_cluster, tmp_path):
    cluster, _ = dask_cluster
    assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
    grid = Grid({"n": list(range(12))})
    run_sweep(_sweep_points.odd_fails, grid, store=tmp_path / "s.sqlite", executor="serial")
    s = run_sweep(
        _sweep_points.odd_fails,
        grid,
        store=tmp_path / "d.sqlite",
        scheduler=cluster.scheduler_address,
        timeout=30,
    )
    assert s.executor == "dask" and s.counts == {"error": 6, "ok": 6}
    pd.testing.assert_frame_equal(_table(tmp_path / "s.sqlite"), _table(tmp_path / "d.sqlite"))


def test_dask_worker_sigkill_mid_sweep_every_point_once(dask_cluster, tmp_path):
    cluster, client = dask_cluster
    n = 40
    xs = [float(i) for i in range(n)]
    grid = Grid({"x": xs}, fixed={"delay_s": 0.08})
    store = tmp_path / "k.sqlite"
    killed: dict = {}
    # set when run_sweep is over, however it ended: a sweep that fails early must not leave the
    # thread behind to kill a worker of the shared cluster during a later test
    stop = threading.Event()

    def killer() -> None:
        deadline = time.monotonic() + 60
        while rows(store) < 4 and time.monotonic() < deadline and not stop.is_set():
            time.sleep(0.01)
        if stop.is_set():
            return
        pids = client.run(os.getpid)  # {worker address: pid}
        killed["rows_before"] = rows(store)
        killed["pid"] = sorted(pids.values())[0]
        os.kill(killed["pid"], signal.SIGKILL)

    th = threading.Thread(target=killer, daemon=True)
    th.start()
    try:
        s = run_sweep(
            _sweep_points.cubic, grid, store=store, scheduler=cluster.scheduler_address, timeout=30
        )
    finally:
        stop.set()
        th.join(30)
    assert "pid" in killed and killed["rows_before"] < n, killed
    assert s.n_run == n
    con = sqlite3.connect(store)
    total, distinct = con.execute(
        "SELECT COUNT(*), COUNT(DISTINCT point_hash) FROM points"
    ).fetchone()
    con.close()
    assert total == distinct == n
    df = load_results(store)
    assert sorted(df["x"]) == xs and (df["status"] == "ok").all()
    np.testing.assert_allclose(df["y"], df["x"] ** 3)


def test_dask_ctrl_c_keeps_finished_points_then_resumes(dask_cluster, tmp_path):
    cluster, _ = dask_cluster
    n = 30
    xs = [float(i) for i in range(n)]
    grid = Grid({"x": xs}, fixed={"delay_s": 0.05})
    store = tmp_path / "c.sqlite"

    # A SIGINT that arrives after run_sweep is over (the sweep failed early, or finished first)
    # must fail this test, not abort the whole pytest session: while the test runs, SIGINT
    # raises KeyboardInterrupt only while the sweep is in progress ("armed"), and the thread
    # stops waiting once the sweep is over.
    armed, stop = threading.Event(), threading.Event()

    def on_sigint(signum, frame):
        if armed.is_set():
            raise KeyboardInterrupt

    def press_ctrl_c() -> None:
        deadline = time.monotonic() + 60
        while rows(store) < 4 and time.monotonic() < deadline and not stop.is_set():
            time.sleep(0.01)
        if not stop.is_set():
            os.kill(os.getpid(), signal.SIGINT)  # KeyboardInterrupt in the main thread

    previous = signal.signal(signal.SIGINT, on_sigint)
    th = threading.Thread(target=press_ctrl_c, daemon=True)
    try:
        armed.set()
        th.start()
        with pytest.raises(KeyboardInterrupt):
            run_sweep(
                _sweep_points.cubic,
                grid,
                store=store,
                scheduler=cluster.scheduler_address,
                timeout=30,
            )
    finally:
        armed.clear()
        stop.set()
        th.join(10)
        time.sleep(0.05)  # a signal sent just before stop is handled here, by on_sigint
        signal.signal(signal.SIGINT, previous)
    kept = rows(store)
    assert 4 <= kept < n
    s = run_sweep(
        _sweep_points.cubic, grid, store=store, scheduler=cluster.scheduler_address, timeout=30
    )
    assert (s.n_skipped, s.n_run) == (kept, n - kept)
    df = load_results(store)
    assert sorted(df["x"]) == xs and df["point_hash"].is_unique
    np.testing.assert_allclose(df["y"], df["x"] ** 3)


def test_dask_workers_cannot_load_function_clear_error(dask_cluster, tmp_path):
    cluster, _ = dask_cluster
    store = tmp_path / "nl.sqlite"
    with pytest.raises(IPMCError, match="Dask workers could not run the point function"):
        run_sweep(
            _sweep_points.NotImportable(),
            {"x": [1.0, 2.0]},
            store=store,
            scheduler=cluster.scheduler_address,
            timeout=30,
        )
    assert rows(store) == 0


def test_dask_own_local_cluster(by_value, tmp_path):
    grid = Grid({"x": [0.5, 1.5, 2.5]}, fixed={"c": 3.0})
    run_sweep(_sweep_points.cubic, grid, store=tmp_path / "s.sqlite", executor="serial")
    s = run_sweep(
        _sweep_points.cubic,
        grid,
        store=tmp_path / "d.sqlite",
        executor="dask",
        workers=2,
        timeout=30,
    )
    assert s.executor == "dask" and s.n_run == 3
    pd.testing.assert_frame_equal(_table(tmp_path / "s.sqlite"), _table(tmp_path / "d.sqlite"))


def test_unreachable_scheduler_clear_error_store_untouched(tmp_path, capsys):
    pytest.importorskip("distributed", reason="dask.distributed is not installed")
    store = tmp_path / "u.sqlite"
    with pytest.raises(
        ParameterError, match="cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'"
    ):
        run_sweep(
            _sweep_points.cubic, {"x": [1.0]}, store=store, scheduler="tcp://127.0.0.1:9", timeout=1
        )
    assert not store.exists()
    cfg = _write_config(tmp_path / "cfg.toml", GOOD_CONFIG)
    with pytest.raises(SystemExit) as exc:
        main(
            [
                "sweep",
                "run",
                str(cfg),
                "--executor",
                "dask",
                "--scheduler",
                "tcp://127.0.0.1:9",
                "--timeout",
                "1",
            ]
        )
    assert exc.value.code == 1
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
    assert not (tmp_path / "cfg.sqlite").exists()


@pytest.mark.parametrize(
    "module",
    [
        "ipmc.sweep",
        "ipmc.sweep.grid",
        "ipmc.sweep.store",
        "ipmc.sweep.executors",
        "ipmc.sweep.run",
        "ipmc.sweep.demo",
    ],
)
def test_docstring_examples(module):
    import doctest
    import importlib

    mod = importlib.import_module(module)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0 and res.attempted > 0, res
