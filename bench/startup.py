"""Benchmark: start-up of the ``ipmc`` command line, as ratios within one run (issue 15).

Every time is the wall time of a fresh ``python`` process; contenders are interleaved so
that load on the machine hits them alike, and each is repeated (medians and min–max spread
are printed).

* ``baseline``: ``python -c "import numpy, scipy.linalg"`` — the floor any scientific CLI pays.
* ``ipmc --help`` (target ≤ 2× the baseline).
* warm ``ipmc walk --preset goswami --slope-deg 3 --drive passive --find-gait --json``
  (numba cache filled; target ≤ 4× the baseline).
* cold-cache compile time: the same walk and a short ``ipmc swim`` with ``NUMBA_CACHE_DIR``
  pointed at an empty folder, minus the warm runs that follow on the cache they filled — for
  this tree and, in the same run, for an older tree (``--baseline-rev``, default the commit
  before the start-up work), exported with ``git archive`` into a temporary folder. The two
  trees alternate (one pair per ``--cold-repeat``), wall and CPU time (user + system) are both
  printed, and the ratio is the median of the pairs' ratios: this machine's speed drifts by up
  to 2× over minutes, which a ratio of two separate medians would take for a difference.
* "warm" means as after an install: the numba cache filled *and* the bytecode written (the
  untimed first run of each tree writes ``__pycache__`` even under
  ``PYTHONDONTWRITEBYTECODE``; ``--no-write-bytecode`` keeps the caller's setting, so a tree
  without ``__pycache__`` is then compiled from source on every run).
* optionally (``--warm-rev REV``) the warm walk of an older tree, interleaved with the others,
  so a start-up change is judged against its parent in one run.

Run: ``python bench/startup.py [--repeat 5] [--cold-repeat 2] [--baseline-rev REV]
[--warm-rev REV] [--no-write-bytecode]`` (``--cold-repeat 0`` skips the cold-cache runs).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _timing import ROOT, export_tree

BASELINE = [sys.executable, "-c", "import numpy, scipy.linalg"]
HELP = [sys.executable, "-m", "ipmc", "--help"]
WALK = [sys.executable, "-m", "ipmc", "walk", "--preset", "goswami", "--slope-deg", "3"]
WALK += ["--drive", "passive", "--find-gait", "--json"]
SWIM = [sys.executable, "-m", "ipmc", "swim", "--duration", "2", "--json"]
WRITE_BYTECODE = {"fill": True}  # the untimed filling runs write __pycache__


def run(cmd: list[str], src: Path, cache: str | None = None, *, fill: bool = False) -> float:
    """Wall time [s] of one process running ``cmd`` with ``src`` first on the path.

    ``fill``: an untimed run that fills the caches (it writes bytecode unless told not to).
    """
    env = dict(os.environ, PYTHONPATH=str(src))
    env.pop("NUMBA_CACHE_DIR", None)
    if fill and WRITE_BYTECODE["fill"]:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = cache
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd[2:])} failed: {proc.stderr.strip()[-400:]}")
    return dt


def stats(xs: list[float]) -> str:
    return f"median {statistics.median(xs):6.3f} s  (min {min(xs):.3f}, max {max(xs):.3f}, n={len(xs)})"


def _timed(cmd: list[str], src: Path, cache: str) -> tuple[float, float]:
    """(wall, CPU) [s] of one process; CPU is its user + system time."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = run(cmd, src, cache)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def cold_compile(src: Path) -> tuple[float, float]:
    """Compile time (wall, CPU) [s] of the walk + swim commands: their cold-cache runs minus
    the warm runs that follow on the cache the cold ones filled."""
    with tempfile.TemporaryDirectory(prefix="ipmc-cold-") as cache:
        cold = [_timed(c, src, cache) for c in (WALK, SWIM)]
        warm = [_timed(c, src, cache) for c in (WALK, SWIM)]
    return tuple(sum(c[k] for c in cold) - sum(w[k] for w in warm) for k in (0, 1))


def main(
    repeat: int = 5,
    cold_repeat: int = 2,
    baseline_rev: str | None = "a90c182",
    warm_rev: str | None = None,
) -> dict:
    with tempfile.TemporaryDirectory(prefix="ipmc-warm-") as tmp:
        old_src = export_tree(warm_rev, Path(tmp)) if warm_rev else None
        return _main(repeat, cold_repeat, baseline_rev, warm_rev, old_src)


def _main(repeat, cold_repeat, baseline_rev, warm_rev, old_src: Path | None) -> dict:
    src = ROOT / "src"
    for cmd in (HELP, WALK, SWIM):  # fill the numba and bytecode caches of this tree
        run(cmd, src, fill=True)
    if old_src is not None:
        run(HELP, old_src, fill=True)
        run(WALK, old_src, fill=True)
    print(f"bytecode written by the filling runs: {WRITE_BYTECODE['fill']}")
    times: dict[str, list[float]] = {"baseline": [], "help": [], "walk": [], "swim": []}
    if old_src is not None:
        times["walk_old"] = []
    for _ in range(repeat):  # interleaved
        times["baseline"].append(run(BASELINE, src))
        times["help"].append(run(HELP, src))
        times["walk"].append(run(WALK, src))
        if old_src is not None:
            times["walk_old"].append(run(WALK, old_src))
        times["swim"].append(run(SWIM, src))
    med = {k: statistics.median(v) for k, v in times.items()}
    base = med["baseline"]
    print(f"baseline  import numpy, scipy.linalg   {stats(times['baseline'])}")
    print(f"ipmc --help                            {stats(times['help'])}")
    print(f"warm walk --find-gait --json           {stats(times['walk'])}")
    print(f"warm swim --duration 2 --json          {stats(times['swim'])}")
    help_ratios = [h / b for h, b in zip(times["help"], times["baseline"], strict=True)]
    walk_ratios = [w / b for w, b in zip(times["walk"], times["baseline"], strict=True)]
    print(
        f"ratio --help / baseline  {med['help'] / base:5.2f}×  "
        f"(pairwise {min(help_ratios):.2f}–{max(help_ratios):.2f}; target ≤ 2)"
    )
    print(
        f"ratio walk / baseline    {med['walk'] / base:5.2f}×  "
        f"(pairwise {min(walk_ratios):.2f}–{max(walk_ratios):.2f}; target ≤ 4)"
    )
    result = {"help_ratio": med["help"] / base, "walk_ratio": med["walk"] / base}
    if old_src is not None:
        old_ratios = [w / b for w, b in zip(times["walk_old"], times["baseline"], strict=True)]
        print(f"warm walk, {warm_rev:28s} {stats(times['walk_old'])}")
        print(
            f"ratio walk {warm_rev} / baseline {med['walk_old'] / base:5.2f}×  "
            f"(pairwise {min(old_ratios):.2f}–{max(old_ratios):.2f})"
        )
        result["walk_old_ratio"] = med["walk_old"] / base
    if cold_repeat > 0:
        trees = {"this tree": src}
        with tempfile.TemporaryDirectory(prefix="ipmc-base-") as tmp:
            if baseline_rev:
                base_src = export_tree(baseline_rev, Path(tmp))
                if base_src is not None:
                    run(WALK, base_src, fill=True)  # bytecode of the old tree
                    run(SWIM, base_src, fill=True)
                    trees[baseline_rev] = base_src
            comp: dict[str, list[tuple[float, float]]] = {k: [] for k in trees}
            for _ in range(cold_repeat):  # interleaved pairs
                for name, tree in trees.items():
                    comp[name].append(cold_compile(tree))
        for name, v in comp.items():
            wall, cpu = [x[0] for x in v], [x[1] for x in v]
            print(f"cold compile, {name:24s} wall {stats(wall)}")
            print(f"{'':38s} CPU  {stats(cpu)}")
        result["cold_compile_s"] = statistics.median(x[0] for x in comp["this tree"])
        if len(trees) == 2:
            for k, unit in ((0, "wall"), (1, "CPU")):
                r = [
                    a[k] / b[k] for a, b in zip(comp["this tree"], comp[baseline_rev], strict=True)
                ]
                print(
                    f"ratio cold compile this / {baseline_rev} ({unit}): median of pairs "
                    f"{statistics.median(r):5.2f}× (range {min(r):.2f}–{max(r):.2f}; target ≤ 0.5)"
                )
                result[f"cold_compile_ratio_{unit.lower()}"] = statistics.median(r)
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--cold-repeat", type=int, default=2)
    parser.add_argument("--baseline-rev", default="a90c182", help="'' to skip the old tree")
    parser.add_argument(
        "--warm-rev", default="", help="also time the warm walk of this older tree (interleaved)"
    )
    parser.add_argument(
        "--no-write-bytecode",
        action="store_true",
        help="the filling runs keep the caller's PYTHONDONTWRITEBYTECODE",
    )
    args = parser.parse_args()
    WRITE_BYTECODE["fill"] = not args.no_write_bytecode
    main(args.repeat, args.cold_repeat, args.baseline_rev or None, args.warm_rev or None)
