"""The chunked Dask executor (issue 15) and Dask workers that die with their driver (issue 14).

Reference values: y = x³ (closed form) for ``_sweep_points.cubic_pid``; the serial executor is
the second method the Dask tables are compared with. Worker kills are real SIGKILLs.
"""

from __future__ import annotations

import faulthandler
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import _sweep_points
from _store_checks import rows, stored_once
from ipmc.sweep import Grid, load_results, run_sweep

distributed = pytest.importorskip(
    "distributed", reason="dask.distributed is not installed (pip install 'ipmc[dask]')"
)

TESTS = Path(__file__).resolve().parent
ENV = dict(
    os.environ,
    PYTHONPATH=os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]),
    COLUMNS="200",
)
VOLATILE = ["duration_s", "finished_utc", "pid"]


@pytest.fixture(scope="module")
def cluster():
    """A 2-worker LocalCluster on loopback; a task is retried once after its worker dies."""
    import cloudpickle
    import dask

    cloudpickle.register_pickle_by_value(_sweep_points)
    faulthandler.dump_traceback_later(900, exit=True)  # never hang CI (whole module)
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        c = distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            protocol="tcp",
            dashboard_address=None,
            silence_logs=logging.CRITICAL,
        )
    client = distributed.Client(c, timeout=30)
    try:
        yield c, client
    finally:
        client.close()
        c.close()
        faulthandler.cancel_dump_traceback_later()
        cloudpickle.unregister_pickle_by_value(_sweep_points)


def test_worker_killed_mid_chunk_every_point_exactly_once(cluster, tmp_path, monkeypatch):
    """SIGKILL a worker while it is inside a chunk: the chunk is recomputed, nothing doubles."""
    c, client = cluster
    n, batch = 40, 5
    xs = [float(i) for i in range(n)]
    store, log = tmp_path / "k.sqlite", tmp_path / "calls.log"
    monkeypatch.setenv("IPMC_SWEEP_TEST_LOG", str(log))
    client.run(_sweep_points.setenv, "IPMC_SWEEP_TEST_LOG", str(log))
    killed: dict = {}
    stop = threading.Event()

    def killer() -> None:
        # wait for a point that is computed (logged) but not yet stored: its worker is
        # inside a chunk of `batch` points; kill that worker
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not stop.is_set():
            stored = set(load_results(store)["x"]) if rows(store) else set()
            lines = log.read_text().splitlines() if log.exists() else []
            pending: dict[int, set[float]] = {}
            for ln in lines:
                x, pid = float(ln.split()[0]), int(ln.split()[1])
                if x not in stored:
                    pending.setdefault(pid, set()).add(x)
            # a worker with 1 or 2 computed-but-unreturned points is inside a chunk of 5,
            # with ≥ 3 points (≥ 0.3 s) to go: the kill lands before the chunk can finish
            inside = [pid for pid, done in pending.items() if 0 < len(done) <= batch - 3]
            if rows(store) >= batch and inside:
                killed["pid"], killed["x"] = inside[0], set(pending[inside[0]])
                os.kill(killed["pid"], signal.SIGKILL)
                return
            time.sleep(0.005)

    th = threading.Thread(target=killer, daemon=True)
    th.start()
    try:
        s = run_sweep(
            _sweep_points.cubic_pid,
            Grid({"x": xs}, fixed={"delay_s": 0.1}),
            store=store,
            scheduler=c.scheduler_address,
            batch=batch,
            timeout=30,
        )
    finally:
        stop.set()
        th.join(30)
    assert "pid" in killed, "the worker must be killed mid-sweep"
    assert s.n_run == n
    df = stored_once(store, xs)
    np.testing.assert_allclose(df["y"], df["x"] ** 3, rtol=1e-15)
    # the killed chunk's finished points were computed again, elsewhere, and stored once
    computed = [float(ln.split()[0]) for ln in log.read_text().splitlines()]
    for x in killed["x"]:
        assert computed.count(x) >= 2, (x, killed)
    assert not set(df.loc[df["x"].isin(killed["x"]), "pid"]) & {killed["pid"]}


@pytest.mark.slow
def test_point_that_kills_workers_is_an_error_its_chunk_mates_are_kept(cluster, tmp_path):
    """A point that kills every worker it runs on: recorded as KilledWorker; the other points
    of its chunk are split off and computed (each once)."""
    c, _ = cluster
    xs = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    store = tmp_path / "d.sqlite"
    s = run_sweep(
        _sweep_points.dies_at,
        Grid({"x": xs}, fixed={"bad": 3.0}),
        store=store,
        scheduler=c.scheduler_address,
        batch=3,
        timeout=60,
    )
    assert s.counts == {"error": 1, "ok": 5}
    df = stored_once(store, xs)
    bad = df[df["x"] == 3.0].iloc[0]
    assert bad["status"] == "error" and bad["error"].startswith("KilledWorker")
    good = df[df["x"] != 3.0]
    assert (good["status"] == "ok").all() and good["y"].tolist() == [1.0, 2.0, 4.0, 5.0, 6.0]


def test_chunked_dask_table_equals_serial_many_points(cluster, tmp_path):
    """A zipped grid of 3000 points (the basin / design-search path): same table as serial."""
    c, _ = cluster
    rng = np.random.default_rng(7)
    xs = rng.uniform(-2, 2, 3000).round(12).tolist()
    grid = Grid({}, zipped=[{"x": xs, "c": list(range(3000))}])
    run_sweep(_sweep_points.cubic, grid, store=tmp_path / "s.sqlite", executor="serial")
    s = run_sweep(
        _sweep_points.cubic, grid, store=tmp_path / "d.sqlite", scheduler=c.scheduler_address
    )
    assert s.n_run == 3000
    a = load_results(tmp_path / "s.sqlite").drop(columns=["duration_s", "finished_utc"])
    b = load_results(tmp_path / "d.sqlite").drop(columns=["duration_s", "finished_utc"])
    pd.testing.assert_frame_equal(a, b)  # grid order, every value
    np.testing.assert_allclose(b["y"], b["c"] * b["x"] ** 3, rtol=1e-15)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_cli_on_a_cluster_started_by_address(tmp_path):
    """`dask scheduler` + `dask worker` on 127.0.0.1, then `ipmc sweep run --scheduler tcp://…`
    (the remote-cluster recipe of docs/sweep.md, on loopback)."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_spec"]  # noqa: F841 - (documented)
    sched = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "distributed.cli.dask_scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--dashboard-address",
            ":0",
        ],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    worker = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "distributed.cli.dask_worker",
            addr,
            "--nworkers",
            "2",
            "--nthreads",
            "1",
            "--host",
            "127.0.0.1",
            "--no-dashboard",
        ],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        client = distributed.Client(addr, timeout=60)
        client.wait_for_workers(2, timeout=60)
        client.close()
        cfg = tmp_path / "c.toml"
        cfg.write_text(
            '[sweep]\nfunction = "_sweep_points:cubic"\nstore = "r.sqlite"\n'
            "[grid]\nx = { start = -1.0, stop = 1.0, num = 50 }\nc = [1.0, 2.0]\n"
        )
        res = subprocess.run(
            [
                sys.executable,
                "-m",
                "ipmc",
                "sweep",
                "run",
                str(cfg),
                "--scheduler",
                addr,
                "--json",
                "--no-progress",
            ],
            env=ENV,
            capture_output=True,
            text=True,
            timeout=180,
        )
        assert res.returncode == 0, res.stderr
        assert '"executor": "dask"' in res.stdout and '"n_run": 100' in res.stdout
        run_sweep(
            _sweep_points.cubic,
            {"x": {"start": -1.0, "stop": 1.0, "num": 50}, "c": [1.0, 2.0]},
            store=tmp_path / "s.sqlite",
            executor="serial",
        )
        a = load_results(tmp_path / "s.sqlite").drop(columns=["duration_s", "finished_utc"])
        b = load_results(tmp_path / "r.sqlite").drop(columns=["duration_s", "finished_utc"])
        pd.testing.assert_frame_equal(a, b)
    finally:
        for p in (worker, sched):
            p.terminate()
        for p in (worker, sched):
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _descendants(pid: int) -> set[int]:
    out: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                continue
            for k in kids:
                if k not in out:
                    out.add(k)
                    todo.append(k)
    return out


@pytest.mark.slow
def test_sigkilled_driver_takes_its_local_cluster_workers_along(tmp_path):
    """SIGKILL of `ipmc sweep run --executor dask`: no worker of its LocalCluster 5 s later."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        '[sweep]\nfunction = "ipmc.sweep.demo:sleepy"\nstore = "d.sqlite"\nexecutor = "dask"\n'
        "workers = 2\ntimeout = 60\n[grid]\nx = { start = 0.0, stop = 1.0, num = 200 }\n"
        "[fixed]\ndelay_s = 0.1\n"
    )
    driver = subprocess.Popen(
        [sys.executable, "-m", "ipmc", "sweep", "run", str(cfg), "--no-progress"],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    store = tmp_path / "d.sqlite"
    try:
        deadline = time.monotonic() + 120
        while rows(store) < 4 and time.monotonic() < deadline and driver.poll() is None:
            time.sleep(0.05)
        assert rows(store) >= 4, driver.stderr.read() if driver.poll() is not None else ""
        workers = {p for p in _descendants(driver.pid) if _alive(p)}
        assert len(workers) >= 2, workers
        driver.send_signal(signal.SIGKILL)
        driver.wait(30)
    finally:
        if driver.poll() is None:
            driver.kill()
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.05)
    assert not [p for p in workers if _alive(p)], "LocalCluster workers outlived the driver"


def test_basin_on_dask_equals_serial(cluster, tmp_path):
    """poincare.basin through the Dask executor: the table of the serial run, point for point.

    q1⁺ = 1.5 q1 + u with |u| ≤ 0.5 under LQR is recoverable iff |q1| < 0.5/(1.5 − 1) = 1
    (closed form), the reference for the serial table."""
    from _closed_form_basin import GRID, XS, closed_form_case
    from _closed_form_basin import KW as kw
    from ipmc.poincare import basin

    c, _ = cluster
    m, ctrl = closed_form_case()
    serial = basin(m, ctrl, (0, 1), GRID, **kw)
    assert serial.converged[:, 2].tolist() == (np.abs(XS) < 1.0).tolist()
    on_dask = basin(
        m, ctrl, (0, 1), GRID, scheduler=c.scheduler_address, store=tmp_path / "b.sqlite", **kw
    )
    for a in ("converged", "fell", "steps"):
        assert np.array_equal(getattr(on_dask, a), getattr(serial, a))
