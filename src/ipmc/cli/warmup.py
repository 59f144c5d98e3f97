"""``ipmc warmup``: compile every numba kernel once per install (issue: CLI start-up).

numba compiles a kernel the first time it runs and caches the machine code
(``cache=True``; where, see :mod:`ipmc._numba_cache`). A fresh install therefore pays the
compilation on its first real command. :func:`warmup` runs tiny simulations through the
*public* API of every numba user — the walker (passive, clocked and state-switched drives,
both couplings, the stride map), the swimmer (strip theory, Stokes RFT, the prescribed
stroke) and the identification (``n4sid``'s compiled Gram sums and modal regressor) — so it
keeps covering every kernel whatever their internals become. The three families share no
kernel, so on a machine with more than one CPU they compile in parallel processes (each
family in one process: tasks of a family reuse each other's kernels).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import typer

from ipmc.cli._common import echo_json, echo_summary, info

__all__ = ["WarmupResult", "warmup"]


@dataclass(frozen=True, slots=True, kw_only=True)
class WarmupResult:
    """Outcome of :func:`warmup`.

    Attributes
    ----------
    seconds : dict of str to float
        Wall time of each warm-up task [s] (compilation or cache load included).
    failed : dict of str to str
        Tasks that raised, with their one-line error.
    cache_dir : str
        Where numba caches them (``NUMBA_CACHE_DIR`` or "beside the sources").
    """

    seconds: dict[str, float] = field(default_factory=dict)
    failed: dict[str, str] = field(default_factory=dict)
    cache_dir: str = ""

    def summary(self) -> dict:
        """JSON-ready figures: total and per-task seconds, the number of failed tasks."""
        return {
            "total_s": round(sum(self.seconds.values()), 3),
            **{f"{k}_s": round(v, 3) for k, v in self.seconds.items()},
            "n_failed_tasks": len(self.failed),
            "cache_dir": self.cache_dir,
        }


def _walker_tasks() -> list[tuple[str, Callable[[], object]]]:
    def passive() -> None:
        from ipmc.walker import Passive, WalkerParams, find_gait, simulate_walk

        p = WalkerParams.goswami()
        simulate_walk(p, None, Passive(), n_steps=1)
        find_gait(p, None, Passive())

    def driven(coupling: str) -> Callable[[], None]:
        def run() -> None:
            from ipmc.actuator import LinearActuator
            from ipmc.walker import SquareWave, StanceAngleSwitch, WalkerParams, simulate_walk

            p = WalkerParams.chapter()
            act = LinearActuator(ion="Na", n_parallel=4, n_series=3)
            simulate_walk(
                p, act, SquareWave(period=0.44, amplitude=2.5), n_steps=1, coupling=coupling
            )
            simulate_walk(
                p, act, StanceAngleSwitch(angle=0.0, amplitude=2.5), n_steps=1, coupling=coupling
            )

        return run

    return [
        ("walker_passive", passive),
        ("walker_full", driven("full")),
        ("walker_impedance", driven("impedance")),
    ]


def _swimmer_tasks() -> list[tuple[str, Callable[[], object]]]:
    def swim(fluid: str) -> Callable[[], None]:
        def run() -> None:
            from ipmc.swimmer import SquareWave, StokesRFT, StripTheory, simulate_swim

            f = StripTheory() if fluid == "strip" else StokesRFT()
            simulate_swim(
                drive=SquareWave(amplitude=2.5, period=1.0, phase_deg=90.0),
                duration=0.05,
                fluid=f,
                output_dt=0.01,
            )

        return run

    def stroke() -> None:
        from ipmc.swimmer import simulate_stroke

        simulate_stroke(cycles=1, steps_per_cycle=40)

    return [
        ("swimmer_strip", swim("strip")),
        ("swimmer_stokes", swim("stokes")),
        ("swimmer_stroke", stroke),
    ]


def _identify_tasks() -> list[tuple[str, Callable[[], object]]]:
    def subspace() -> None:
        # a short SISO record reaches n4sid's compiled Gram sums, gather and direct
        # regressor; a blockwise fit (small chunks) the modal filter of long records
        import numpy as np

        from ipmc.identify import _sim, n4sid

        u = np.random.default_rng(0).standard_normal(300)
        y = np.r_[0.0, 0.5 * u[:-1]]
        res = n4sid(u, y, dt=0.1, order=1, horizon=5)
        A, _, C, _ = res.matrices
        _sim.fit_bdx0(A, C, u[:, None], y[:, None], False, chunk=100)

    return [("identify_n4sid", subspace)]


#: the task families, longest first (cold compile on 2 cores: swimmer ≈ 16 s, walker ≈ 11 s,
#: identification ≈ 3 s); they share no kernel, so they may compile in parallel processes
FAMILIES: dict[str, Callable[[], list[tuple[str, Callable[[], object]]]]] = {
    "swimmer": _swimmer_tasks,
    "walker": _walker_tasks,
    "identify": _identify_tasks,
}


def _run_tasks(
    tasks: list[tuple[str, Callable[[], object]]],
    progress: Callable[[str, int, int], None] | None = None,
    first: int = 0,
    n_tasks: int = 0,
) -> tuple[dict[str, float], dict[str, str]]:
    seconds: dict[str, float] = {}
    failed: dict[str, str] = {}
    for i, (name, task) in enumerate(tasks):
        if progress is not None:
            progress(name, first + i, n_tasks)
        t0 = time.perf_counter()
        try:
            task()
        except Exception as exc:  # noqa: BLE001 - a warm-up task that fails is reported
            failed[name] = f"{type(exc).__name__}: {exc}".splitlines()[0]
        seconds[name] = time.perf_counter() - t0
    return seconds, failed


def _run_family(family: str) -> tuple[dict[str, float], dict[str, str]]:
    """One family's tasks in this (worker) process."""
    return _run_tasks(FAMILIES[family]())


def warmup(
    progress: Callable[[str, int, int], None] | None = None, *, workers: int | None = None
) -> WarmupResult:
    """Compile (or load from the cache) every numba kernel of ipmc.

    Parameters
    ----------
    progress : callable, optional
        Called as ``progress(task_name, index, n_tasks)``: before each task when it runs in
        this process (``workers=1``), as each task family finishes otherwise (``index`` is
        then the number of tasks done before it).
    workers : int, optional
        Processes to compile in (≥ 1; at most one per family, three). None (default): the
        CPUs this process may use. 1 compiles everything in this process.

    Returns
    -------
    WarmupResult
        Seconds per task and the tasks that failed (a worker process that died fails its
        family's tasks, with the reason).

    Raises
    ------
    ParameterError
        ``workers`` is not an integer ≥ 1.

    Examples
    --------
    >>> r = warmup(workers=1)  # doctest: +SKIP
    >>> r.failed  # doctest: +SKIP
    {}
    """
    import os

    from ipmc.sweep.executors import default_workers

    if workers is not None:
        from ipmc._validate import check_int

        workers = check_int("workers", workers, 1)
    n = min(default_workers() if workers is None else workers, len(FAMILIES))
    if n == 1:
        tasks = [t for make in FAMILIES.values() for t in make()]
        seconds, failed = _run_tasks(tasks, progress, 0, len(tasks))
    else:
        seconds, failed = _run_parallel(progress, n)
    return WarmupResult(
        seconds=seconds,
        failed=failed,
        cache_dir=os.environ.get("NUMBA_CACHE_DIR", "beside the sources (__pycache__)"),
    )


def _run_parallel(
    progress: Callable[[str, int, int], None] | None, n_workers: int
) -> tuple[dict[str, float], dict[str, str]]:
    """Each family in a worker process (spawned: a clean interpreter, no forked threads)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    names = {fam: [name for name, _ in make()] for fam, make in FAMILIES.items()}
    n_tasks = sum(len(v) for v in names.values())
    seconds: dict[str, float] = {}
    failed: dict[str, str] = {}
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx) as pool:
        futures = {pool.submit(_run_family, fam): fam for fam in FAMILIES}
        done = 0
        for fut in as_completed(futures):
            fam = futures[fut]
            try:
                sec, fail = fut.result()
            except Exception as exc:  # noqa: BLE001 - a dead worker fails its family
                why = f"worker process failed: {type(exc).__name__}: {exc}".splitlines()[0]
                sec, fail = dict.fromkeys(names[fam], 0.0), dict.fromkeys(names[fam], why)
            if progress is not None:
                for name in names[fam]:
                    progress(name, done, n_tasks)
                    done += 1
            seconds.update(sec)
            failed.update(fail)
    order = [name for fam in FAMILIES for name in names[fam]]
    return {k: seconds[k] for k in order}, {k: failed[k] for k in order if k in failed}


def print_progress(name: str, index: int, n_tasks: int) -> None:
    """The progress line of ``ipmc warmup`` / ``ipmc reproduce`` on stderr."""
    info(f"warm-up {index + 1}/{n_tasks}: numba kernels of {name}")


def register(app: typer.Typer) -> None:
    app.command("warmup")(warmup_command)


def warmup_command(
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress lines on stderr."),
    workers: int | None = typer.Option(
        None,
        "--workers",
        help="Processes to compile in (≥ 1, at most the CPU count; default: every CPU, at most 3).",
    ),
) -> None:
    """Compile every numba kernel once (cached per install; later runs start fast)."""
    from ipmc.cli._common import resolve_workers

    res = warmup(None if quiet else print_progress, workers=resolve_workers(workers))
    for name, message in res.failed.items():
        info(f"[yellow]warning:[/yellow] warm-up task {name} failed: {message}")
    if json_out:
        echo_json(res.summary())
    else:
        echo_summary(res.summary(), width=20)
    if res.failed:
        raise typer.Exit(1)
