"""Identify a real measured record: the DaISy laboratory hair dryer (or any table you give).
=========================================================================================

    python examples/identify_real_record.py [PATH]     # writes identify_real_record.png

PATH defaults to ``../shared/data/sysid/dryer.dat`` (heater voltage → outlet air temperature,
1000 samples at 0.08 s, whitespace-separated, no header; DaISy 96-006, see SOURCES.md there).
The workflow of docs/identify.md "Real records": load the table, remove each segment's mean,
identify on the first two thirds with the order chosen on held-out data, validate on the last
third (MATLAB ``compare``: initial state estimated), print the fit and the poles, and plot the
measured against the simulated output. The record is read where it is, never copied.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ipmc.identify import load_table, n4sid

# The public records sit beside the project (../shared/data/sysid from its root); look for them
# from the project root, from examples/ (the docs gallery runs there) and beside this file (the
# test suite runs examples from a temporary folder; a gallery run defines no __file__).
RECORD = Path("shared") / "data" / "sysid" / "dryer.dat"
here = [Path(__file__).resolve().parents[1]] if "__file__" in globals() else []
candidates = [Path("..") / RECORD, Path("../..") / RECORD, *(h.parent / RECORD for h in here)]
default = next((c for c in candidates if c.exists()), candidates[0])
path = Path(sys.argv[1]) if len(sys.argv) > 1 else default


def identify_and_plot(path: Path) -> None:
    """Identify the record at ``path`` and plot the validation third."""
    rec = load_table(path, input=0, output=1, dt=0.08)  # columns u, y (SOURCES.md)
    est, val = rec.split(2 / 3)
    est, off = est.detrend("mean")
    val, _ = val.detrend("mean")
    res = n4sid(est, order=None, horizon="auto")
    fit, ysim = res.compare(val.u, val.y)  # x0 estimated on the validation segment
    poles = np.linalg.eigvals(res.model.A)
    print(f"record {path.name}: {rec.n_samples} samples, dt = {rec.dt:g} s")
    print(f"removed means: input {off['u_offset'][0]:.4g}, output {off['y_offset'][0]:.4g}")
    print(f"order {res.order}, horizon {res.horizon}")
    print(f"  why: {res.order_reason.split(' (at horizon')[0]}")
    print(f"validation fit on the last third: {float(fit):.2f} %")
    print("poles (z):", ", ".join(f"{p:.4f}" for p in poles))
    print(f"spectral radius {np.max(np.abs(poles)):.4f} (stable: {np.max(np.abs(poles)) < 1})")

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(val.time, val.y[:, 0], lw=1, label="measured (mean removed)")
    ax.plot(val.time, ysim[:, 0], lw=1, label=f"simulated, order {res.order} ({float(fit):.1f} %)")
    ax.set_xlabel("time in the validation segment [s]")
    ax.set_ylabel("outlet temperature [a.u.]")
    ax.legend()
    fig.tight_layout()
    fig.savefig("identify_real_record.png", dpi=120)
    print("wrote identify_real_record.png")


# No record: say so and stop normally. Not sys.exit: the docs gallery runs this file inside
# Sphinx, where SystemExit ended the whole build, silently and with status 0.
if path.exists():
    identify_and_plot(path)
else:
    print(f"no record at {path}: give a whitespace- or comma-separated table as PATH")
