"""Executors that evaluate sweep points: serial, local processes, Dask distributed.

All three run the same worker-side function, :func:`evaluate_point`, which calls the point
function, catches whatever it raises (the point is then recorded with ``status="error"``),
checks that it returned a dict of scalars and times it. So the table a sweep produces does
not depend on the executor (only ``duration_s`` does). Results come back to the driving
process, which alone writes the store.

- ``"serial"``: in this process, one point after another (no pickling; any callable).
- ``"processes"`` (default): :class:`concurrent.futures.ProcessPoolExecutor` with
  ``workers`` processes (default: the CPUs this process may use). Worker processes ignore
  SIGINT, so Ctrl-C reaches only the driver, which cancels what is queued and terminates
  the workers.
- ``"dask"``: :mod:`distributed` (imported only here, only when asked for). With
  ``scheduler="tcp://host:port"`` it connects to an existing cluster; without, it starts a
  :class:`~distributed.LocalCluster` of ``workers`` single-threaded worker processes on the
  loopback interface and closes it afterwards. A point whose worker dies is rescheduled by
  the Dask scheduler on another worker; a point that kills workers repeatedly is recorded as
  an error (``KilledWorker``).

Examples
--------
>>> from ipmc.sweep.executors import evaluate_point
>>> from ipmc.sweep.demo import square
>>> rec = evaluate_point(square, {"x": 3.0}, "h", 0)
>>> rec.status, dict(rec.metrics)
('ok', {'y': 9.0})
>>> evaluate_point(square, {"x": "a"}, "h", 0).error
"TypeError: can't multiply sequence by non-int of type 'str'"
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import itertools
import logging
import math
import multiprocessing
import os
import pickle
import signal
import sys
import threading
import time
import traceback
import uuid
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

import numpy as np

from ipmc.errors import IPMCError, MissingDependencyError, ParameterError
from ipmc.sweep.store import RESERVED_COLUMNS, PointRecord

__all__ = [
    "EXECUTORS",
    "DaskExecutor",
    "ProcessExecutor",
    "SerialExecutor",
    "OversubscribeWarning",
    "default_workers",
    "die_with_parent",
    "evaluate_point",
    "make_executor",
    "resolve_workers",
]

log = logging.getLogger(__name__)

EXECUTORS = ("serial", "processes", "dask")

Task = tuple[str, int, dict]  # (point hash, grid index, point)


def default_workers() -> int:
    """The number of CPUs this process may run on (at least 1).

    Examples
    --------
    >>> default_workers() >= 1
    True
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def _version() -> str:
    import ipmc

    return ipmc.__version__


def _clean_metrics(out: object, point: Mapping[str, object]) -> tuple[dict, str]:
    """Check the point function's return value; return (metrics, status)."""
    if not isinstance(out, Mapping):
        raise TypeError(
            f"the point function must return a dict of scalars, got {type(out).__name__}"
        )
    metrics: dict[str, object] = {}
    status = "ok"
    for key, value in out.items():
        if not isinstance(key, str) or not key:
            raise TypeError(f"metric names must be non-empty strings, got {key!r}")
        if isinstance(value, np.generic):
            value = value.item()
        if key == "status":
            if not isinstance(value, str) or not value:
                raise TypeError(
                    f"the 'status' a point returns must be a non-empty str, got {value!r}"
                )
            status = value
            continue
        if key in RESERVED_COLUMNS:
            raise TypeError(f"metric name {key!r} is reserved for the store's own columns")
        if key in point:
            raise TypeError(f"metric name {key!r} is also a parameter name")
        if value is not None and not isinstance(value, bool | int | float | str):
            raise TypeError(
                f"metric {key!r} must be a scalar (int, float, bool, str or None), got "
                f"{type(value).__name__}"
            )
        if isinstance(value, float) and not math.isfinite(value):
            value = float(value)  # NaN / inf are kept (JSON text NaN, Infinity)
        metrics[key] = value
    return metrics, status


def evaluate_point(
    fn: Callable[..., Mapping], point: dict, point_hash: str, idx: int
) -> PointRecord:
    """Run ``fn(**point)`` and package its outcome; an exception becomes an error record.

    ``KeyboardInterrupt`` and ``SystemExit`` are not caught (Ctrl-C stops a serial sweep).

    Examples
    --------
    >>> from ipmc.sweep.demo import inverse
    >>> rec = evaluate_point(inverse, {"x": 0.0}, "h", 7)
    >>> rec.status, rec.idx, rec.error
    ('error', 7, 'ZeroDivisionError: float division by zero')
    """
    t0 = time.perf_counter()
    try:
        metrics, status = _clean_metrics(fn(**point), point)
        error = tb = ""
    except Exception as exc:  # noqa: BLE001 - a failing point is a result, the sweep goes on
        metrics, status = {}, "error"
        error = f"{type(exc).__name__}: {exc}"
        tb = traceback.format_exc()
    return PointRecord(
        point_hash=point_hash,
        idx=idx,
        params=point,
        metrics=metrics,
        status=status,
        error=error,
        traceback=tb,
        duration_s=time.perf_counter() - t0,
        ipmc_version=_version(),
    )


def _evaluate_batch(fn: Callable[..., Mapping], tasks: Sequence[Task]) -> list[PointRecord]:
    # run in a worker: the JSON text the store keeps is encoded here, in parallel, not by
    # the driver
    out = []
    for h, i, p in tasks:
        rec = evaluate_point(fn, p, h, i)
        params_json, metrics_json = rec.encoded()
        out.append(dataclasses.replace(rec, params_json=params_json, metrics_json=metrics_json))
    return out


# -- limits and worker lifetime ---------------------------------------------------------------


class OversubscribeWarning(UserWarning):
    """More workers were asked for than this process has CPUs (capped, or run as asked)."""


def resolve_workers(
    workers: int | None, oversubscribe: bool = False, *, what: str = "workers"
) -> int:
    """Validate a worker count and cap it at the CPUs this process may use.

    Parameters
    ----------
    workers : int or None
        Requested worker processes (≥ 1); None: :func:`default_workers`.
    oversubscribe : bool
        Run more workers than CPUs if asked for (an :class:`OversubscribeWarning` says so);
        otherwise a larger count is capped at the CPU count (with the same warning).
    what : str
        Name of the parameter in messages (``"--workers"`` at the command line).

    Returns
    -------
    int
        The number of workers to start.

    Raises
    ------
    ParameterError
        ``workers`` is not an integer ≥ 1.

    Examples
    --------
    >>> resolve_workers(1)
    1
    >>> import warnings
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore")
    ...     resolve_workers(10_000) == default_workers()
    True
    >>> resolve_workers(0)
    Traceback (most recent call last):
    ...
    ipmc.errors.ParameterError: workers must be an integer ≥ 1, got 0
    """
    cpus = default_workers()
    if workers is None:
        return cpus
    if isinstance(workers, bool) or not isinstance(workers, int | np.integer) or workers < 1:
        raise ParameterError(f"{what} must be an integer ≥ 1, got {workers!r}")
    workers = int(workers)
    if workers > cpus:
        if oversubscribe:
            warnings.warn(
                f"{what}={workers} on {cpus} CPU(s): oversubscribed as asked (each worker gets "
                f"about {cpus / workers:.2g} of a CPU)",
                OversubscribeWarning,
                stacklevel=2,
            )
        else:
            warnings.warn(
                f"{what}={workers} is more than the {cpus} CPU(s) this process may use; using "
                f"{cpus} (pass --oversubscribe / oversubscribe=True to start {workers})",
                OversubscribeWarning,
                stacklevel=2,
            )
            workers = cpus
    return workers


_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _watch_parent(parent: int, period_s: float) -> None:
    while True:
        time.sleep(period_s)
        if os.getppid() != parent:
            os._exit(1)


def die_with_parent(method: str = "auto", period_s: float = 0.5) -> None:
    """Make this (worker) process exit as soon as its parent process dies.

    Meant as a process-pool ``initializer`` (``ProcessPoolExecutor(initializer=
    die_with_parent)``), so that killing the driver (even with SIGKILL, which it cannot
    handle) never leaves workers running with parent PID 1.

    Parameters
    ----------
    method : {"auto", "signal", "watchdog"}
        ``"signal"``: Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (the kernel kills this process
        when the *thread* that forked it ends, so use it only where the parent forks from a
        thread that lives as long as the pool, as :class:`ProcessExecutor` does).
        ``"watchdog"``: a daemon thread that exits the process when ``os.getppid()`` changes
        (checked every ``period_s``). ``"auto"``: the signal on Linux, else the watchdog.
    period_s : float
        Polling period of the watchdog [s].

    Examples
    --------
    >>> from concurrent.futures import ProcessPoolExecutor
    >>> with ProcessPoolExecutor(1, initializer=die_with_parent) as pool:
    ...     pool.submit(abs, -2).result()
    2
    """
    if method not in ("auto", "signal", "watchdog"):
        raise ParameterError(f"method must be 'auto', 'signal' or 'watchdog', got {method!r}")
    parent = os.getppid()
    armed = False
    if method in ("auto", "signal") and sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
        except (OSError, AttributeError):  # pragma: no cover - no usable libc
            armed = False
    if os.getppid() != parent or parent == 1:  # the parent died before we were armed
        os._exit(1)
    if not armed:
        threading.Thread(
            target=_watch_parent, args=(parent, period_s), name="ipmc-die-with-parent", daemon=True
        ).start()


def _worker_init() -> None:
    # Ctrl-C goes to the whole foreground process group; only the driver handles it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()


# -- chunking -----------------------------------------------------------------------------------


class _Chunker:
    """Cut a stream of tasks into chunks whose size adapts to the measured point time.

    With a fixed ``batch`` every chunk has that size. Otherwise the first ``probe`` chunks
    (default ``2 × workers``) hold one point each; then a chunk holds about ``target_s`` of
    work (from the mean
    ``duration_s`` of the points seen so far), at most ``n_total / (4 × workers)`` points (so
    the last chunks still spread over every worker) and at most ``max_chunk``. With
    ``n_total`` known, a chunk also holds at most ``remaining / (2 × workers)`` points
    (guided self-scheduling, Polychronopoulos & Kuck 1987): chunks shrink towards one point
    as the grid runs out, so no worker idles while another finishes a large last chunk.

    Examples
    --------
    >>> c = _Chunker(iter(range(40)), n_workers=2, n_total=40, probe=2)
    >>> sizes = [len(c.next()) for _ in range(2)]
    >>> c.observe([PointRecord(point_hash="h", idx=i, params={}, metrics={}, status="ok",
    ...                        duration_s=0.05) for i in range(2)])
    >>> sizes + [len(ch) for ch in iter(c.next, [])]
    [1, 1, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 1, 1, 1, 1, 1, 1]
    """

    def __init__(
        self,
        tasks: Iterable[Task],
        *,
        n_workers: int,
        n_total: int | None = None,
        batch: int | None = None,
        target_s: float = 0.1,
        probe: int | None = None,
        max_chunk: int = 2048,
    ) -> None:
        self._it = iter(tasks)
        self.batch = batch
        self.n_workers = max(1, n_workers)
        self.cap = max(1, min(max_chunk, math.ceil((n_total or 1) / (4 * self.n_workers))))
        self.target_s = target_s
        self.probe = 2 * self.n_workers if probe is None else probe
        self._sum_s = 0.0
        self._n = 0
        self._issued = 0
        self._n_total = n_total
        self._points_issued = 0

    def observe(self, records: Sequence[PointRecord]) -> None:
        for r in records:
            self._sum_s += r.duration_s
        self._n += len(records)

    def size(self) -> int:
        if self.batch is not None:
            return self.batch
        if self._n == 0 or self._issued < self.probe:
            return 1
        mean = self._sum_s / self._n
        want = self.cap if mean <= 0 else int(self.target_s / mean)
        if self._n_total is not None:
            want = min(want, (self._n_total - self._points_issued) // (2 * self.n_workers))
        return max(1, min(self.cap, want))

    def next(self) -> list[Task]:
        chunk = list(itertools.islice(self._it, self.size()))
        if chunk:
            self._issued += 1
            self._points_issued += len(chunk)
        return chunk


class SerialExecutor:
    """Evaluate points one after another in this process.

    Examples
    --------
    >>> from ipmc.sweep.demo import square
    >>> with SerialExecutor() as ex:
    ...     [r.metrics["y"] for r in ex.run(square, [("a", 0, {"x": 2}), ("b", 1, {"x": 3})])]
    [4, 9]
    """

    name = "serial"

    def __init__(self) -> None:
        self.n_workers = 1

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def check(self, fn: Callable[..., Mapping]) -> None:
        """Any callable runs in this process (nothing to check).

        Examples
        --------
        >>> SerialExecutor().check(lambda x: {"y": x})
        """

    def run_chunks(
        self, fn: Callable[..., Mapping], tasks: Iterable[Task], *, n_total: int | None = None
    ) -> Iterator[list[PointRecord]]:
        """Yield the records in lists of the points finished within about 0.1 s, in order.

        Examples
        --------
        >>> from ipmc.sweep.demo import square
        >>> [len(c) for c in SerialExecutor().run_chunks(square, [("a", 0, {"x": 2})])]
        [1]
        """
        out: list[PointRecord] = []
        t_flush = time.perf_counter() + 0.1
        try:
            for h, i, p in tasks:
                out.append(evaluate_point(fn, p, h, i))
                if time.perf_counter() >= t_flush or len(out) >= 4096:
                    yield out
                    out = []
                    t_flush = time.perf_counter() + 0.1
        except (KeyboardInterrupt, SystemExit):
            if out:  # Ctrl-C: hand over what is finished, then stop
                done, out = out, []
                yield done
            raise
        if out:
            yield out

    def run(self, fn: Callable[..., Mapping], tasks: Iterable[Task]) -> Iterator[PointRecord]:
        """Yield one record per task, in order (see the class example)."""
        for h, i, p in tasks:
            yield evaluate_point(fn, p, h, i)


def _mp_context(method: str | None) -> multiprocessing.context.BaseContext:
    methods = multiprocessing.get_all_start_methods()
    if method is None:
        # fork is cheapest, but forking a process that runs other threads can deadlock.
        if "fork" in methods and threading.active_count() == 1:
            method = "fork"
        elif "forkserver" in methods:
            method = "forkserver"
        else:
            method = "spawn"
    if method not in methods:
        raise ParameterError(f"mp_context must be one of {methods}, got {method!r}")
    return multiprocessing.get_context(method)


class ProcessExecutor:
    """Evaluate points in a pool of local worker processes.

    Points go to the workers in chunks (:class:`_Chunker`: one point per chunk at first,
    then about 0.1 s of work per chunk), at most ``2 × workers`` chunks in flight, so a grid
    of any size streams through in bounded memory. Workers ignore SIGINT and die with the
    driver (:func:`die_with_parent`).

    Parameters
    ----------
    workers : int or None
        Number of processes (None: :func:`default_workers`).
    batch : int or None
        Points per chunk; None (default) adapts it to the measured point time.
    mp_context : str or None
        ``"fork"``, ``"forkserver"`` or ``"spawn"``; None picks ``fork`` when this process
        runs no other thread, else ``forkserver``.

    Examples
    --------
    >>> from ipmc.sweep.demo import square
    >>> with ProcessExecutor(2) as ex:
    ...     sorted(r.metrics["y"] for r in ex.run(square, [(str(k), k, {"x": k}) for k in range(4)]))
    [0, 1, 4, 9]
    """

    name = "processes"

    def __init__(
        self,
        workers: int | None = None,
        *,
        batch: int | None = None,
        mp_context: str | None = None,
    ):
        self.n_workers = workers or default_workers()
        self.batch = batch
        self._method = mp_context
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> ProcessExecutor:
        # the pool starts in run(), when the point function (and its module) is known
        return self

    def _start(self, fn: Callable[..., Mapping]) -> ProcessPoolExecutor:
        ctx = _mp_context(self._method)
        module = getattr(fn, "__module__", None)
        if ctx.get_start_method() == "forkserver" and module and module != "__main__":
            # workers fork from a server that has imported the point function's module once
            # (no effect if this process's fork server is already running)
            ctx.set_forkserver_preload(["ipmc.sweep.executors", module])
        self._pool = ProcessPoolExecutor(
            max_workers=self.n_workers, mp_context=ctx, initializer=_worker_init
        )
        return self._pool

    def __exit__(self, exc_type: object, *exc: object) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if exc_type is None:
            pool.shutdown(wait=True)
            return
        # Interrupted or failed: drop the queue and stop the workers now.
        processes = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.terminate()
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.join(timeout=5)

    def check(self, fn: Callable[..., Mapping]) -> None:
        """Refuse a point function that cannot be pickled (lambdas, local functions).

        Examples
        --------
        >>> ProcessExecutor(1).check(lambda x: {"y": x})
        Traceback (most recent call last):
        ...
        ipmc.errors.ParameterError: the point function ... cannot be sent to worker processes ...
        """
        try:
            pickle.dumps(fn)
        except Exception as exc:  # noqa: BLE001
            raise ParameterError(
                f"the point function {fn!r} cannot be sent to worker processes ({exc}); define "
                "it at module level in an importable module, or use executor='serial'"
            ) from None

    def run_chunks(
        self, fn: Callable[..., Mapping], tasks: Iterable[Task], *, n_total: int | None = None
    ) -> Iterator[list[PointRecord]]:
        """Yield the records chunk by chunk, in completion order.

        ``n_total`` (the number of tasks, if known) bounds the chunk size so that the last
        chunks still spread over every worker.

        Examples
        --------
        >>> from ipmc.sweep.demo import square
        >>> with ProcessExecutor(1) as ex:
        ...     sum(len(c) for c in ex.run_chunks(square, [(str(k), k, {"x": k}) for k in range(5)]))
        5
        """
        self.check(fn)
        pool = self._pool if self._pool is not None else self._start(fn)
        chunker = _Chunker(tasks, n_workers=self.n_workers, n_total=n_total, batch=self.batch)
        max_in_flight = 2 * self.n_workers
        pending: set = set()
        while len(pending) < max_in_flight and (chunk := chunker.next()):
            pending.add(pool.submit(_evaluate_batch, fn, chunk))
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                try:
                    records = fut.result()
                except BrokenProcessPool as exc:
                    raise IPMCError(
                        f"a worker process died unexpectedly ({exc}): a point crashed its process "
                        "(e.g. out of memory; executor='dask' records such a point as an "
                        "error) or the workers cannot import the point function's module; the "
                        "points finished so far are stored, re-run the sweep to resume"
                    ) from None
                except Exception as exc:  # noqa: BLE001 - the point function's own are caught
                    raise IPMCError(
                        f"worker processes could not run the point function {fn!r} "
                        f"({type(exc).__name__}: {exc}); is its module importable in a fresh "
                        "process? The points finished so far are stored"
                    ) from exc
                chunker.observe(records)
                yield records
                while len(pending) < max_in_flight and (chunk := chunker.next()):
                    pending.add(pool.submit(_evaluate_batch, fn, chunk))

    def run(self, fn: Callable[..., Mapping], tasks: Iterable[Task]) -> Iterator[PointRecord]:
        """Yield one record per task, in completion order (see the class example)."""
        for records in self.run_chunks(fn, tasks):
            yield from records


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise MissingDependencyError(
            "executor='dask' needs dask.distributed: pip install 'ipmc[dask]'"
        ) from None
    return distributed


LOCAL_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False}
"""Dask configuration of the LocalCluster a :class:`DaskExecutor` starts (see docs/sweep.md for
a remote cluster: ``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False``)."""


def _die_with_parent_on_worker() -> int:
    """Run on each worker of a LocalCluster we started: exit when this driver dies."""
    die_with_parent("watchdog")
    return os.getpid()


class DaskExecutor:
    """Evaluate points on a Dask cluster (an existing one, or a LocalCluster of our own).

    Points are submitted in chunks (one point per worker at first, then about 0.25 s of work
    each), at most ``2 × workers + 2`` chunks in flight
    (back-pressure: a grid of 10⁷ points streams), and consumed as they complete
    (``distributed.as_completed(..., with_results=True)``). A chunk whose worker dies is
    recomputed by the scheduler on another worker; a chunk that keeps killing workers
    (``KilledWorker``) is split into single points, run one at a time, and a point that
    still kills its worker is recorded as an error. The workers of a LocalCluster started here exit if this
    process dies, and the cluster is closed on every exit path.

    Parameters
    ----------
    workers : int or None
        Worker processes of the LocalCluster started when ``scheduler`` is None
        (None: :func:`default_workers`); ignored for an existing cluster.
    scheduler : str or None
        Address of a running scheduler, e.g. ``"tcp://10.0.0.5:8786"``.
    timeout : float
        Seconds to wait for the scheduler (or for the LocalCluster to start).
    batch : int or None
        Points per chunk; None (default) adapts it to the measured point time.

    Examples
    --------
    >>> ex = DaskExecutor(2)  # doctest: +SKIP
    >>> with ex:  # starts a 2-worker LocalCluster on 127.0.0.1  # doctest: +SKIP
    ...     recs = list(ex.run(square, [("a", 0, {"x": 3})]))
    """

    name = "dask"

    def __init__(
        self,
        workers: int | None = None,
        *,
        scheduler: str | None = None,
        timeout: float = 20.0,
        batch: int | None = None,
    ):
        self._distributed = _import_distributed()
        if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
            raise ParameterError(
                f"scheduler must be an address like 'tcp://host:8786', got {scheduler!r}"
            )
        self.scheduler = scheduler
        self.n_workers = workers or default_workers()
        self.timeout = timeout
        self.batch = batch
        self.client = None
        self._cluster = None

    def check(self, fn: Callable[..., Mapping]) -> None:
        """Dask pickles with cloudpickle, which handles lambdas and local functions.

        Examples
        --------
        >>> DaskExecutor(1).check(lambda x: {"y": x})  # needs dask.distributed installed
        """

    def __enter__(self) -> DaskExecutor:
        d = self._distributed
        if self.scheduler is not None:
            try:
                self.client = d.Client(self.scheduler, timeout=self.timeout)
            except (OSError, TimeoutError, ValueError) as exc:
                raise ParameterError(
                    f"cannot reach the Dask scheduler at {self.scheduler!r} within "
                    f"{self.timeout:g} s: {exc}"
                ) from None
            n = sum(w.get("nthreads", 1) for w in self.client.scheduler_info()["workers"].values())
            self.n_workers = max(1, n)
            return self
        import dask

        try:
            # the workers' statistical profiler samples every 10 ms and slows pure-Python
            # point functions; our own cluster has no dashboard to show it anyway
            with warnings.catch_warnings(), dask.config.set(LOCAL_CLUSTER_CONFIG):
                # the scheduler's small HTTP server moves to a free port when 8787 is taken
                warnings.filterwarnings("ignore", message=r"Port \d+ is already in use")
                self._cluster = d.LocalCluster(
                    n_workers=self.n_workers,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    protocol="tcp",
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                    timeout=self.timeout,
                )
            self.client = d.Client(self._cluster, timeout=self.timeout)
            # our workers must not outlive this process (SIGKILL of the driver included)
            self.client.register_plugin(_die_with_parent_plugin(), name="ipmc-die-with-parent")
        except BaseException:
            self.__exit__(None)
            raise
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        client, cluster = self.client, self._cluster
        self.client = self._cluster = None
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=self.timeout)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=self.timeout)

    def _killed(self, exc: BaseException) -> bool:
        return isinstance(exc, self._distributed.KilledWorker)

    def run_chunks(
        self, fn: Callable[..., Mapping], tasks: Iterable[Task], *, n_total: int | None = None
    ) -> Iterator[list[PointRecord]]:
        """Yield the records chunk by chunk, in completion order.

        Examples
        --------
        >>> with DaskExecutor(1) as ex:  # doctest: +SKIP
        ...     [len(c) for c in ex.run_chunks(square, [("a", 0, {"x": 3})])]
        [1]
        """
        d = self._distributed
        client = self.client
        if client is None:
            raise IPMCError("use the DaskExecutor as a context manager (with ex: ...)")
        token = uuid.uuid4().hex[:12]
        serial = itertools.count()
        # a Dask task costs ~1 ms of scheduler time, often in this very process (LocalCluster):
        # aim at 0.25 s of work per chunk, after one single-point probe per worker
        chunker = _Chunker(
            tasks,
            n_workers=self.n_workers,
            n_total=n_total,
            batch=self.batch,
            target_s=0.25,
            probe=self.n_workers,
        )
        max_in_flight = 2 * self.n_workers + 2
        live: dict = {}  # future key -> (future, chunk, solo)
        solo_queue: list[Task] = []  # points of a chunk that killed workers, retried one by one
        ac = d.as_completed([], with_results=True, raise_errors=False)

        def submit(chunk: list[Task], solo: bool) -> None:
            fut = client.submit(
                _evaluate_packed,
                fn,
                _Packed(chunk),  # opaque: Dask would walk every point looking for futures
                key=f"ipmc-chunk-{token}-{next(serial)}",
                pure=False,
            )
            live[fut.key] = (fut, chunk, solo)
            ac.add(fut)

        def refill() -> None:
            # suspects (points of a chunk that kept killing workers) run one at a time, so
            # that a point queued beside the culprit on its worker is not blamed for it
            if solo_queue and not any(solo for _, _, solo in live.values()):
                submit([solo_queue.pop(0)], True)
            while len(live) < max_in_flight:
                chunk = chunker.next()
                if not chunk:
                    return
                submit(chunk, False)

        try:
            refill()
            while live or solo_queue:
                if not live:
                    refill()
                    continue
                fut, result = next(ac)
                _, chunk, solo = live.pop(fut.key)
                if fut.status == "error" or isinstance(result, BaseException):
                    exc = result if isinstance(result, BaseException) else fut.exception()
                    if not self._killed(exc):
                        raise IPMCError(
                            f"the Dask workers could not run the point function {fn!r} "
                            f"({type(exc).__name__}: {exc}); is ipmc (and the function's module) "
                            "installed on every worker? The points finished so far are stored"
                        ) from exc
                    if solo or len(chunk) == 1:  # this point kills workers: record, go on
                        h, i, p = chunk[0]
                        records = [
                            PointRecord(
                                point_hash=h,
                                idx=i,
                                params=p,
                                metrics={},
                                status="error",
                                error=f"{type(exc).__name__}: {exc}",
                                ipmc_version=_version(),
                            )
                        ]
                    else:  # find the culprit: its chunk-mates are retried one by one
                        solo_queue.extend(chunk)
                        records = []
                else:
                    records = result
                fut.release()
                if records:
                    chunker.observe(records)
                    yield records
                refill()
        finally:
            if live:
                with contextlib.suppress(Exception):
                    client.cancel([f for f, _, _ in live.values()])

    def run(self, fn: Callable[..., Mapping], tasks: Iterable[Task]) -> Iterator[PointRecord]:
        """Yield one record per task, in completion order (see the class example)."""
        for records in self.run_chunks(fn, tasks):
            yield from records


class _Packed:
    """A chunk of tasks that Dask ships as one object (it does not parse its contents)."""

    __slots__ = ("tasks",)

    def __init__(self, tasks: list[Task]) -> None:
        self.tasks = tasks

    def __reduce__(self):
        return (_Packed, (self.tasks,))


def _evaluate_packed(fn: Callable[..., Mapping], packed: _Packed) -> list[PointRecord]:
    return _evaluate_batch(fn, packed.tasks)


def _die_with_parent_plugin():
    """A worker plugin (built on first use: ``distributed`` is imported only for Dask) that
    makes every worker of our LocalCluster, also one a nanny restarts, die with this process."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class DieWithParent(WorkerPlugin):
        name = "ipmc-die-with-parent"

        def setup(self, worker) -> None:
            _die_with_parent_on_worker()

    return DieWithParent()


def make_executor(
    executor: str | None = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    timeout: float = 20.0,
    batch: int | None = None,
    oversubscribe: bool = False,
):
    """Build the executor named ``executor`` (None: ``"dask"`` if a scheduler is given, else
    ``"processes"``).

    ``workers`` is checked and capped by :func:`resolve_workers` (unless ``oversubscribe``).

    Parameters
    ----------
    executor : {"serial", "processes", "dask"} or None, default None
        Executor kind; None picks ``"dask"`` when ``scheduler`` is given, else ``"processes"``.
    workers : int or None, default None
        Worker processes (≥ 1) for ``"processes"`` or for a Dask LocalCluster started here;
        None: :func:`default_workers`. Ignored by ``"serial"`` and by an existing Dask cluster.
    scheduler : str or None, default None
        Address of a running Dask scheduler (e.g. ``"tcp://10.0.0.5:8786"``); needs
        ``executor="dask"`` (or None). None with ``"dask"`` starts a LocalCluster.
    timeout : float, default 20.0
        Seconds to wait for the Dask scheduler or LocalCluster to come up (Dask only).
    batch : int or None, default None
        Points per chunk sent to a worker (≥ 1); None adapts it to the measured point time.
        Ignored by ``"serial"``.
    oversubscribe : bool, default False
        Allow more workers than the CPUs this process may use (with an
        :class:`OversubscribeWarning`); otherwise a larger count is capped at the CPU count.

    Returns
    -------
    SerialExecutor, ProcessExecutor or DaskExecutor
        The executor: use it as a context manager and call ``run(fn, tasks)`` (this is what
        :func:`~ipmc.sweep.run_sweep` does with the executor it names).

    Raises
    ------
    ParameterError
        An unknown ``executor``, ``workers`` or ``batch`` not an integer ≥ 1, or a
        ``scheduler`` with an executor other than ``"dask"``.

    Examples
    --------
    >>> make_executor("serial").name
    'serial'
    >>> make_executor("threads")
    Traceback (most recent call last):
    ...
    ipmc.errors.ParameterError: executor must be one of 'serial', 'processes', 'dask'; got 'threads'
    """
    if executor is None:
        executor = "dask" if scheduler is not None else "processes"
    if executor not in EXECUTORS:
        raise ParameterError(
            f"executor must be one of {', '.join(map(repr, EXECUTORS))}; got {executor!r}"
        )
    if workers is not None:
        workers = resolve_workers(workers, oversubscribe)
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int) or batch < 1):
        raise ParameterError(f"batch must be an integer ≥ 1 or None (adaptive), got {batch!r}")
    if scheduler is not None and executor != "dask":
        raise ParameterError(
            f"scheduler={scheduler!r} needs executor='dask' (got executor={executor!r})"
        )
    if executor == "serial":
        return SerialExecutor()
    if executor == "processes":
        return ProcessExecutor(workers, batch=batch)
    return DaskExecutor(workers, scheduler=scheduler, timeout=timeout, batch=batch)
