"""Open-loop basin of the experimental walker: serial vs the sweep engine's process pool.

Run as ``python bench/basin.py [--grid 200] [--n-steps 30] [--workers 2] [--repeat 3]``.
Serial and parallel runs are interleaved (so a change of machine load hits both); the ratio
parallel / serial is reported per pair with the median and the spread, and the tables are
checked equal point for point. Target (issue 15): ≤ 1/1.7 ≈ 0.59 on 2 workers at 200 × 200.

Second part (``--strides N``, issue 15's "≥ 3× fewer seconds per point than today on one
core"): the cost of one stride-map iteration on this tree's batch path (``step_many``) against
the per-point path (``step`` in a Python loop) of this tree and of the tree the issue was
measured on (``--baseline-rev``, exported with ``git archive``), on the same N starts, each in
a fresh process, interleaved, repeated. A basin evaluates the same strides per start on every
path, so the per-stride ratio is the per-point ratio. CPU time (``time.process_time``) is
printed beside wall time: on a shared machine it is the steadier of the two.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _timing import ROOT, export_tree

from ipmc import poincare as pc
from ipmc.walker.feedback import CHAPTER_COMPONENTS, chapter_experimental_map, design_feedback

# one stride from each of N starts near the experimental gait, per-point and (if the tree has
# it) batched; prints {"per_point": [cpu_s, wall_s], "batch": [cpu_s, wall_s] | null} per stride
_STRIDES = """
import json, sys, time
import numpy as np
from ipmc.walker.feedback import chapter_experimental_map, design_feedback
n = int(sys.argv[1])
d = design_feedback(chapter_experimental_map(), limit_steps=5)
m, lim = d.stride_map, d.limits.limits
rng = np.random.default_rng(0)
Q = np.tile(d.q_star, (n, 1))
Q[:, 0] += rng.uniform(-lim[0], lim[0], n)
Q[:, 1] += rng.uniform(-lim[1], lim[1], n)
u = float(np.ravel(d.open_loop.u_star)[0])
m.step(Q[0], u)
out = {}
c0, w0 = time.process_time(), time.perf_counter()
ref = [m.step(q, u) for q in Q]
out["per_point"] = [(time.process_time() - c0) / n, (time.perf_counter() - w0) / n]
out["batch"] = None
if hasattr(m, "step_many"):
    m.step_many(Q[:2])
    c0, w0 = time.process_time(), time.perf_counter()
    nxt, fell = m.step_many(Q, np.full((n, 1), u))
    out["batch"] = [(time.process_time() - c0) / n, (time.perf_counter() - w0) / n]
    same = all((r is None) == bool(f) for r, f in zip(ref, fell))
    same = same and all(r is None or np.allclose(r, x) for r, x in zip(ref, nxt))
    out["batch_equals_per_point"] = bool(same)
print(json.dumps(out))
"""


def _strides(src: Path, n: int) -> dict:
    # one core: BLAS and numba threads pinned (an idle BLAS thread spinning would add CPU time)
    pin = {k: "1" for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_NUM_THREADS="1", **pin)
    proc = subprocess.run(
        [sys.executable, "-c", _STRIDES, str(n)], env=env, capture_output=True, text=True
    )
    if proc.returncode != 0:
        raise SystemExit(f"stride bench failed in {src}: {proc.stderr.strip()[-400:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def stride_bench(n: int, repeat: int, baseline_rev: str | None) -> None:
    """Per-stride cost: batch vs per-point, this tree vs ``baseline_rev`` (see the docstring)."""
    with tempfile.TemporaryDirectory(prefix="ipmc-basin-") as tmp:
        old = export_tree(baseline_rev, Path(tmp)) if baseline_rev else None
        rows: dict[str, list[list[float]]] = {"batch": [], "per_point": [], "old_per_point": []}
        equal = True
        for _ in range(repeat):
            new = _strides(ROOT / "src", n)
            rows["batch"].append(new["batch"])
            rows["per_point"].append(new["per_point"])
            equal = equal and new.get("batch_equals_per_point", False)
            if old is not None:
                rows["old_per_point"].append(_strides(old, n)["per_point"])
    load = os.getloadavg()
    print(
        f"\nper stride, {n} starts near the gait, {repeat} interleaved repeats "
        f"(load {load[0]:.1f}); batch equals per-point: {'yes' if equal else 'NO'}"
    )
    for name, v in rows.items():
        if v:
            cpu = [1e6 * x[0] for x in v]
            wall = [1e6 * x[1] for x in v]
            print(
                f"    {name:14s} cpu {statistics.median(cpu):8.1f} µs (min {min(cpu):.1f}, "
                f"max {max(cpu):.1f})  wall {statistics.median(wall):8.1f} µs"
            )
    for base in ("per_point", "old_per_point"):
        if rows[base]:
            for k, unit in ((0, "cpu"), (1, "wall")):
                r = [b[k] / a[k] for a, b in zip(rows["batch"], rows[base], strict=True)]
                print(
                    f"    {base} / batch ({unit}): median {statistics.median(r):.2f}×, "
                    f"range {min(r):.2f}–{max(r):.2f}× (target ≥ 3×)"
                )


class _PerPoint:
    """The stride map without ``step_many``: the basin's per-point path."""

    def __init__(self, m):
        self.m, self.state_names = m, m.state_names

    def step(self, q, u):
        return self.m.step(q, u)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=200, help="grid points per axis")
    ap.add_argument("--n-steps", type=int, default=30, help="steps per start (basin's default)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved serial/parallel pairs")
    ap.add_argument(
        "--strides", type=int, default=400, help="starts of the per-stride part (0: skip)"
    )
    ap.add_argument("--baseline-rev", default="a90c182", help="tree the issue was measured on")
    ap.add_argument("--skip-basin", action="store_true", help="run the per-stride part only")
    ap.add_argument(
        "--skip-per-point",
        action="store_true",
        help="do not time the serial per-point path of the basin (the slowest part)",
    )
    a = ap.parse_args()
    if a.strides > 0:
        stride_bench(a.strides, a.repeat, a.baseline_rev)
    if a.skip_basin:
        return
    d = design_feedback(chapter_experimental_map(), limit_steps=5)
    lim = d.limits.limits
    kw = dict(
        q_star=d.q_star,
        half_width=(2 * lim[0], 2 * lim[1]),
        n_steps=a.n_steps,
        tol=1e-3,
        components=CHAPTER_COMPONENTS,
    )
    g = (a.grid, a.grid)
    pc.basin(d.stride_map, d.open_loop, (0, 1), (3, 3), **kw)  # compile / warm caches
    ratios, ts, tp, tpp = [], [], [], []
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        bs = pc.basin(d.stride_map, d.open_loop, (0, 1), g, **kw)
        t1 = time.perf_counter()
        bp = pc.basin(
            d.stride_map, d.open_loop, (0, 1), g, executor="processes", workers=a.workers, **kw
        )
        t2 = time.perf_counter()
        for f in ("converged", "fell", "steps"):
            assert np.array_equal(getattr(bs, f), getattr(bp, f)), f
        ts.append(t1 - t0)
        tp.append(t2 - t1)
        ratios.append((t2 - t1) / (t1 - t0))
        if hasattr(d.stride_map, "step_many") and not a.skip_per_point:
            t3 = time.perf_counter()
            bpp = pc.basin(_PerPoint(d.stride_map), d.open_loop, (0, 1), g, **kw)
            tpp.append(time.perf_counter() - t3)
            assert np.array_equal(bpp.converged, bs.converged)
    n = a.grid * a.grid
    load = os.getloadavg()
    print(f"grid {a.grid}×{a.grid} ({n} starts), n_steps {a.n_steps}, workers {a.workers}")
    print(f"load average (1, 5, 15 min) at the end: {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    print(
        f"serial   median {statistics.median(ts):.2f} s ({1e3 * statistics.median(ts) / n:.3f} ms/start)"
    )
    print(f"parallel median {statistics.median(tp):.2f} s")
    print(
        f"ratio parallel/serial: median {statistics.median(ratios):.3f}, "
        f"range {min(ratios):.3f}–{max(ratios):.3f} (target ≤ {1 / 1.7:.3f})"
    )
    print(f"tables equal point for point: yes; basin fraction {bs.fraction:.4f}")
    if tpp:
        print(
            f"serial per-point path (no step_many) median {statistics.median(tpp):.2f} s: "
            f"batch speed-up {statistics.median(tpp) / statistics.median(ts):.2f}×"
        )


if __name__ == "__main__":
    main()
