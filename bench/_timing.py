"""Helpers shared by the benchmark scripts (run as ``python bench/<name>.py``)."""

from __future__ import annotations

import statistics
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def export_tree(rev: str, dest: Path) -> Path | None:
    """``git archive REV src`` into ``dest``; returns the ``src`` folder or None (said why)."""
    try:
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", rev, "src"], capture_output=True, check=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"baseline tree {rev!r} unavailable ({exc}); its comparison is skipped")
        return None
    return dest / "src"


def median_time(fn: Callable[[], object], repeat: int = 5, *, warmup: bool = True):
    """Median wall time [s] of ``repeat`` calls of ``fn`` and the last call's result.

    With ``warmup`` one untimed call runs first (JIT compilation, caches).
    """
    out = fn() if warmup else None
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out
