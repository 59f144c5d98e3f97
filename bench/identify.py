"""Benchmark of ``ipmc.identify.n4sid`` (issue 3), ratios against baselines run in this process.

SISO, the chapter's P2 (Eq. 8.1) sampled at 1 kHz, PRBS input (hold 20), 30 dB output noise,
N = 50 000, horizons 100 and 200, one BLAS thread. Compared with

(a) a plain NumPy implementation of the same method (PO-MOESP): the block-Hankel matrix
    is formed explicitly (2s(m+p) × (N − 2s + 1)) and its R factor taken with
    ``numpy.linalg.qr``; SVD, A, C as in ipmc; B and x0 by the same least-squares fit;
(b) SLICOT's IB01AD (MOESP, Cholesky algorithm) + IB01BD (A, C) + IB01CD (B, x0) from the
    ``ctrlsys`` wheel, when it is installed (``pip install ctrlsys``; skipped otherwise).

Reported: median wall time of each (repeats), ratios, and the fit on fresh noise-free
validation data (must agree within 0.05 points).

``--records`` (issue 13): every real record in ``../shared/data/sysid`` (SOURCES.md there), first
two thirds, each mean removed, horizon 20, orders 2–8: time ipmc/SLICOT (median of the repeats,
interleaved) and the validation fit on the last third (initial state estimated, MATLAB
``compare``) of both. ``--synthetic``: a 2-input, 1-output order-4 plant, N = 1e4 … 1e6,
horizons 20, 100, 200. ``--memory``: peak resident memory above the loaded data, N = 1e6,
2 inputs, horizon 100, each method in a fresh process.

Run: ``python bench/identify.py [--repeats 7] [--records] [--synthetic] [--memory]``.
"""

# ruff: noqa: E402
from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy is imported

import argparse
import json
import subprocess
import sys
from functools import partial
from pathlib import Path

import numpy as np
import scipy.linalg as sla
from _timing import median_time

from ipmc import _lti
from ipmc.actuator import unit
from ipmc.identify import _sim, fit_percent, load_table, n4sid, prbs, tf_coeffs
from ipmc.identify._slicot import moesp as slicot_moesp
from ipmc.identify.subspace import _fit_bdx0

try:
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
except ImportError:
    pass

DT = 1e-3
ORDER = 4


def data(n: int, seed: int):
    A, B, C, D = _lti.realize(*tf_coeffs(unit("Na").P2))
    Ad, Bd = _lti.zoh(A, B, DT)
    u = prbs(n, hold=20, amplitude=1e-3, seed=seed)
    y0 = _sim.dsim(Ad, Bd, C, D, u)[:, 0]
    rng = np.random.default_rng(seed + 100)
    y = y0 + rng.standard_normal(n) * np.sqrt(np.mean(y0**2)) / 10 ** (30 / 20)
    uv = prbs(n, hold=20, amplitude=1e-3, seed=seed + 1000)
    yv = _sim.dsim(Ad, Bd, C, D, uv)[:, 0]
    return u, y, uv, yv


def plain_qr_moesp(u: np.ndarray, y: np.ndarray, s: int, n: int):
    """PO-MOESP with an explicit Hankel matrix and numpy's QR (the textbook implementation)."""
    su, sy = np.sqrt(np.mean(u**2)), np.sqrt(np.mean(y**2))
    us, ys = u / su, y / sy
    N = u.size
    M = N - 2 * s + 1

    def hankel(w: np.ndarray, first: int) -> np.ndarray:
        return np.lib.stride_tricks.sliding_window_view(w, M)[first : first + s]

    H = np.vstack([hankel(us, s), hankel(us, 0), hankel(ys, 0), hankel(ys, s)])  # Uf Up Yp Yf
    R = np.linalg.qr(H.T, mode="r")
    L = R.T
    L42 = L[3 * s :, s : 3 * s]
    Um, sv, _ = np.linalg.svd(L42, full_matrices=False)
    Gam = Um[:, :n] * np.sqrt(sv[:n])
    C = Gam[:1]
    A = np.linalg.lstsq(Gam[:-1], Gam[1:], rcond=None)[0]
    B, D, x0, _ = _fit_bdx0(A, C, us[:, None], ys[:, None], False)
    return A, B / su, C * sy, D, None


def ipmc_n4sid(u: np.ndarray, y: np.ndarray, s: int, n: int):
    m = n4sid(u, y, DT, order=n, horizon=s, enforce_stability=False).model
    return m.A, m.B, m.C, m.D, None


SYSID = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "sysid"
RECORDS = {  # file, inputs, outputs, dt [s] (SOURCES.md)
    "dryer": ("dryer.dat", 0, 1, 0.08),
    "robot_arm": ("robot_arm.dat", 0, 1, 1.0),
    "exchanger": ("exchanger.dat", 1, 2, 1.0),
    "winding": ("winding.dat", [0, 1, 2, 3, 4], [5, 6], 0.1),
    "glassfurnace": ("glassfurnace.dat", [1, 2, 3], [4, 5, 6, 7, 8, 9], 1.0),
    "tanks": ("tanque.csv", "uEst", "yEst", 4.0),
    "silverbox": ("SNLS80mV.csv", "V1", "V2", 1 / 610.35),
}


def record_segments(name: str):
    fname, inp, out, dt = RECORDS[name]
    if name == "tanks":
        est = load_table(SYSID / fname, input="uEst", output="yEst", dt=dt)
        val = load_table(SYSID / fname, input="uVal", output="yVal", dt=dt)
        parts = est.u, est.y, val.u, val.y
    else:
        rec = load_table(SYSID / fname, input=inp, output=out, dt=dt)
        k = 2 * rec.n_samples // 3
        parts = rec.u[:k], rec.y[:k], rec.u[k:], rec.y[k:]
    return tuple(a - a.mean(axis=0) for a in parts)


def compare_fit(A, B, C, D, u, y) -> float:
    """Mean over outputs of MATLAB compare's fit (x0 estimated on the record)."""
    A, B, C, D = (np.asarray(M, float) for M in (A, B, C, D))
    y0 = _sim.dsim(A, B, C, D, u)
    O = _sim.free_response(A, C, u.shape[0]).reshape(-1, A.shape[0])
    x0 = np.linalg.lstsq(O, (y - y0).T.reshape(-1), rcond=None)[0]
    ys = y0 + (O @ x0).reshape(C.shape[0], -1).T
    return float(np.mean(fit_percent(y, ys)))


def interleaved(fa, fb, repeats: int) -> tuple[float, float, object, object]:
    """Median and minimum times of fa and fb called alternately (load hits both alike).

    Returns (median a, median b, result a, result b); the minima are printed by the caller
    through ``interleaved.last_min``, and the ratios ``t_a/t_b`` of each adjacent pair (the
    statistic least touched by a slow drift of the machine's load) through
    ``interleaved.last_pairs``.
    """
    import time

    ta, tb = [], []
    ra = fa()
    rb = fb()
    for _ in range(repeats):
        t0 = time.perf_counter()
        ra = fa()
        t1 = time.perf_counter()
        rb = fb()
        t2 = time.perf_counter()
        ta.append(t1 - t0)
        tb.append(t2 - t1)
    interleaved.last_min = (min(ta), min(tb))
    interleaved.last_pairs = np.asarray(ta) / np.asarray(tb)
    return float(np.median(ta)), float(np.median(tb)), ra, rb


def ipmc_mats(u, y, s, n):
    m = n4sid(u, y, 1.0, order=n, horizon=s, enforce_stability=False).model
    return m.A, m.B, m.C, m.D


def bench_records(repeats: int) -> None:
    if not SYSID.is_dir():
        print(f"records: {SYSID} not found, skipped")
        return
    print("\nreal records (../shared/data/sysid), horizon 20, fit on the last third [%]")
    print("ratio: median over the interleaved pairs of t ipmc / t SLICOT, [q25, q75] beside it")
    print(f"{'record':>12} {'N est':>6} {'m×p':>4} {'order':>5} {'ipmc':>8} {'SLICOT':>8} "
          f"{'t ipmc':>9} {'t SLICOT':>9} {'ratio':>6} {'q25':>5} {'q75':>5}")  # fmt: skip
    worst, totals = 0.0, {}
    for name in RECORDS:
        ue, ye, uv, yv = record_segments(name)
        for n in range(2, 9):
            ti, ts, mi, ms = interleaved(
                partial(ipmc_mats, ue, ye, 20, n), partial(slicot_moesp, ue, ye, 20, n), repeats
            )
            fi, fs = compare_fit(*mi, uv, yv), compare_fit(*ms[:4], uv, yv)
            q25, med, q75 = np.percentile(interleaved.last_pairs, [25, 50, 75])
            worst = max(worst, med)
            a, b = totals.get(name, (0.0, 0.0))
            totals[name] = (a + ti, b + ts)
            print(f"{name:>12} {ue.shape[0]:6d} {ue.shape[1]}×{ye.shape[1]:<2d} {n:5d} {fi:8.2f} "
                  f"{fs:8.2f} {ti * 1e3:8.2f}m {ts * 1e3:8.2f}m {med:6.2f} {q25:5.2f} {q75:5.2f}")  # fmt: skip
    print(
        "per record, orders 2-8 together (sum of median times): ipmc/SLICOT "
        + ", ".join(f"{k} {a / b:.2f}" for k, (a, b) in totals.items())
    )
    print(f"worst per-order time ratio ipmc/SLICOT on the records: {worst:.2f}")


def synthetic_2in(N: int, seed: int = 0):
    plant = np.random.default_rng(0)  # the same plant for every record
    A = np.diag([0.97, 0.9, 0.7, 0.5])
    A[0, 1] = 0.1
    B = plant.standard_normal((4, 2))
    C = plant.standard_normal((1, 4))
    u = np.column_stack([prbs(N, hold=5, seed=seed + 1), prbs(N, hold=7, seed=seed + 2)])
    y0 = _sim.dsim(A, B, C, np.zeros((1, 2)), u)
    y = y0 + 0.05 * y0.std() * np.random.default_rng(seed + 3).standard_normal(y0.shape)
    return u, y


def bench_synthetic(repeats: int) -> None:
    print("\nsynthetic 2 inputs, 1 output, order 4 (5 % noise); fit on fresh data [%]")
    print(
        f"{'N':>8} {'horizon':>7} {'ipmc':>8} {'SLICOT':>8} {'t ipmc':>9} {'t SLICOT':>9} {'ratio':>6}"
    )
    uv, yv = synthetic_2in(20_000, seed=7)
    for N in (10_000, 100_000, 1_000_000):
        u, y = synthetic_2in(N)
        for s in (20, 100, 200):
            rep = repeats if N < 1_000_000 else max(1, repeats // 3)
            ti, ts, mi, ms = interleaved(
                partial(ipmc_mats, u, y, s, 4), partial(slicot_moesp, u, y, s, 4), rep
            )
            fi, fs = compare_fit(*mi, uv, yv), compare_fit(*ms[:4], uv, yv)
            mn = interleaved.last_min[0] / interleaved.last_min[1]
            print(
                f"{N:8d} {s:7d} {fi:8.3f} {fs:8.3f} {ti:8.3f}s {ts:8.3f}s {ti / ts:6.2f} {mn:9.2f}"
            )


_MEM_CHILD = """
import os, sys, json
for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[v] = "1"
import numpy as np, scipy.linalg, scipy.signal, scipy.fft
from threadpoolctl import threadpool_limits
threadpool_limits(1)
from ipmc.identify import n4sid
from ipmc.identify._slicot import moesp
d = np.load(sys.argv[2])
u, y = d["u"], d["y"]
n4sid(u[:5000], y[:5000], 1.0, order=4, horizon=20); moesp(u[:5000], y[:5000], 20, 4)
def status_kib(key):
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) for l in fh if l.startswith(key + ":"))
# Reset the peak (VmHWM) to the current resident set (Linux: 5 > clear_refs), so that the
# peak measured below is the call's own and not that of the loading above.
with open("/proc/self/clear_refs", "w") as fh:
    fh.write("5")
before = status_kib("VmRSS")
if sys.argv[1] == "ipmc":
    n4sid(u, y, 1.0, order=4, horizon=int(sys.argv[3]))
else:
    moesp(u, y, int(sys.argv[3]), 4)
after = status_kib("VmHWM")
print(json.dumps({"peak_above_data_mib": (after - before) / 1024}))
"""


def bench_memory(tmp: Path, horizon: int = 100) -> None:
    u, y = synthetic_2in(1_000_000)
    f = tmp / "ident_mem.npz"
    np.savez(f, u=u, y=y)
    print(f"\npeak memory above the loaded data, N = 1e6, 2 inputs, horizon {horizon}")
    res = {}
    for who in ("ipmc", "slicot"):
        out = subprocess.run(
            [sys.executable, "-c", _MEM_CHILD, who, str(f), str(horizon)],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        res[who] = json.loads(out.stdout.strip().splitlines()[-1])["peak_above_data_mib"]
        print(f"{who:>8}: {res[who]:8.1f} MiB")
    print(f"ratio ipmc/SLICOT: {res['ipmc'] / max(res['slicot'], 1e-9):.2f}")
    f.unlink()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=50_000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--plain-repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--records", action="store_true", help="the real records (issue 13)")
    ap.add_argument("--synthetic", action="store_true", help="2-input synthetic, N = 1e4 … 1e6")
    ap.add_argument("--memory", action="store_true", help="peak memory at N = 1e6")
    ap.add_argument("--skip-siso", action="store_true", help="skip the SISO P2 benchmark")
    args = ap.parse_args()
    if args.records:
        bench_records(args.repeats)
    if args.synthetic:
        bench_synthetic(args.repeats)
    if args.memory:
        import tempfile

        bench_memory(Path(tempfile.mkdtemp()))
    if args.skip_siso:
        return
    try:
        import ctrlsys  # noqa: F401

        have_slicot = True
    except ImportError:
        have_slicot = False
        print("ctrlsys not installed: SLICOT comparison skipped (pip install ctrlsys)")
    u, y, uv, yv = data(args.samples, args.seed)
    sla.cholesky(np.eye(3))  # warm-up
    ipmc_n4sid(u[:5000], y[:5000], 20, ORDER)

    def fit(mats) -> float:
        A, B, C, D = (np.asarray(M, float) for M in mats[:4])
        return float(fit_percent(yv, _sim.dsim(A, B, C, D, uv)[:, 0]))

    print(f"N = {args.samples}, order {ORDER}, one BLAS thread, median of {args.repeats} runs")
    print(f"{'horizon':>7} {'method':>14} {'time [s]':>10} {'fit [%]':>9} {'ratio':>22}")
    for s in (100, 200):
        t_i, m_i = median_time(partial(ipmc_n4sid, u, y, s, ORDER), args.repeats, warmup=False)
        t_q, m_q = median_time(
            partial(plain_qr_moesp, u, y, s, ORDER), args.plain_repeats, warmup=False
        )
        f_i, f_q = fit(m_i), fit(m_q)
        print(f"{s:7d} {'ipmc':>14} {t_i:10.4f} {f_i:9.4f}")
        print(
            f"{s:7d} {'numpy QR':>14} {t_q:10.4f} {f_q:9.4f} {'QR/ipmc = ' + format(t_q / t_i, '.1f') + 'x':>22}"
        )
        if have_slicot:
            t_s, m_s = median_time(
                partial(slicot_moesp, u, y, s, ORDER), args.repeats, warmup=False
            )
            f_s = fit(m_s)
            print(
                f"{s:7d} {'SLICOT IB01':>14} {t_s:10.4f} {f_s:9.4f} {'ipmc/SLICOT = ' + format(t_i / t_s, '.2f') + 'x':>22}"
            )
            print(
                f"{'':7s} {'':14s} {'':10s} {'':9s} {'Δfit ipmc−SLICOT = ' + format(f_i - f_s, '+.4f'):>22}"
            )
        print(
            f"{'':7s} {'':14s} {'':10s} {'':9s} {'Δfit ipmc−QR = ' + format(f_i - f_q, '+.4f'):>22}"
        )


if __name__ == "__main__":
    main()
