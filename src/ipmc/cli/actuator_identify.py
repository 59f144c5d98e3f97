"""``ipmc actuator identify``: a measured film from two experiments to an ion-model file.

Runs the chapter's §8.3.1 procedure (:func:`ipmc.identify.identify_actuator`) on a voltage
experiment and a load experiment, and writes the result as an ion-model file
(:meth:`ipmc.actuator.IonModel.to_file`) that every ``--ion`` option accepts.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import typer

from ipmc.cli._common import echo_json, info

HOLDOUT = 1.0 / 3.0


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def identify_film(
    voltage: Path = typer.Option(
        ..., "--voltage", help="Voltage experiment: time, voltage [V], displacement [m] table."
    ),
    load: Path = typer.Option(
        ...,
        "--load",
        help="Load experiment: time, load [N] (positive resisting contraction), "
        "displacement [m] table.",
    ),
    name: str = typer.Option(..., "--name", help="Name of the new ion model (film)."),
    out: Path = typer.Option(..., "--out", help="Ion-model file to write (.toml or .json)."),
    time_col: str = typer.Option("time_s", "--time", help="Time column [s] of both tables."),
    input_col: list[str] | None = typer.Option(
        None,
        "--input",
        help="Input column(s): once for both tables, or twice (voltage table, load table). "
        "Default voltage_v, load_n.",
    ),
    output_col: str = typer.Option(
        "displacement_m", "--output", help="Displacement column [m] of both tables."
    ),
    current_col: str = typer.Option(
        "current_a",
        "--current",
        help="Current column [A] of the voltage table; if present, the film circuit is fitted.",
    ),
    hammerstein: bool = typer.Option(
        False,
        "--hammerstein",
        help="Also fit a static map at P2's input (chapter §8.3.3) on the load experiment and "
        "record its held-out fit against the linear P2 in the provenance (needs a multi-level "
        "load record, not binary PRBS).",
    ),
    horizon: str = typer.Option(
        "auto", "--horizon", help="Subspace horizon (block rows) of every fit, or 'auto'."
    ),
    label: str = typer.Option("", help="Human-readable label (default: the name)."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Identify a film from a voltage and a load experiment and write an ion-model file.

    The file (schema of the built-in ions' entries, with provenance: source files and their
    SHA-256, sample time, orders, fits on the held-out last third, date, ipmc version) is
    accepted wherever an ion is: ``ipmc actuator step --ion film.toml``, ``ipmc walk --ion
    film.toml``, ``ipmc swim``, ``ipmc servo``, sweep grids.
    """
    import time

    import ipmc
    from ipmc.errors import ParameterError
    from ipmc.identify import fit_circuit, identify_actuator, load_table
    from ipmc.identify.metrics import fit_percent

    if out.suffix.lower() not in (".toml", ".json"):
        raise ParameterError(f"--out must end in .toml or .json, got {str(out)!r}")
    ins = list(input_col or [])
    if len(ins) > 2:
        raise ParameterError(f"--input is given {len(ins)} times; give it once or twice")
    v_in = ins[0] if ins else "voltage_v"
    f_in = ins[-1] if len(ins) == 2 else (ins[0] if ins else "load_n")
    tcol = time_col
    vrec = load_table(voltage, input=v_in, output=output_col, time=tcol)
    frec = load_table(load, input=f_in, output=output_col, time=tcol)
    current = None
    try:
        current = load_table(voltage, input=v_in, output=current_col, time=tcol)
    except ipmc.errors.DataError:
        current = None
    if horizon == "auto":
        h: int | str = "auto"
    else:
        try:
            h = int(horizon)
        except ValueError:
            raise ParameterError(
                f"--horizon must be an integer or 'auto', got {horizon!r}"
            ) from None
    ident = identify_actuator(vrec, frec, horizon=h)
    # Held-out fits: the procedure again on the first two thirds of each record, scored on the
    # last third (free-run simulation from the initial state estimated on that third).
    fits = {}
    v_est, v_val = vrec.split(1.0 - HOLDOUT)
    f_est, f_val = frec.split(1.0 - HOLDOUT)
    ho = identify_actuator(v_est, f_est, horizon=h)
    for key, sys, rec in (("P", ho.P, v_val), ("P2", ho.P2, f_val)):
        fits[key] = _holdout_fit(sys, rec, fit_percent)
    prov = {
        "identified_by": "ipmc actuator identify (chapter §8.3.1 procedure, identify_actuator)",
        "voltage_data": f"{voltage.name} (sha256 {_sha256(voltage)})",
        "load_data": f"{load.name} (sha256 {_sha256(load)})",
        "dt_s": repr(vrec.dt),
        "order_P": str(ident.result_P.order),
        "order_P2": str(ident.result_P2.order),
        "horizon_P": str(ident.result_P.horizon),
        "horizon_P2": str(ident.result_P2.horizon),
        "horizon_option": horizon,
        "p1_method": ident.p1_method,
        "fit_P_holdout_percent": f"{fits['P']:.4f}",
        "fit_P2_holdout_percent": f"{fits['P2']:.4f}",
        "holdout": "each model refitted on the first 2/3 of its record, fit on the last 1/3",
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "ipmc_version": ipmc.__version__,
    }
    circuit = None
    if current is not None:
        circuit = fit_circuit(current.u[:, 0], current.y[:, 0], current.dt)
        prov["current_data"] = f"{voltage.name} column {current_col}"
    if hammerstein:
        prov.update(_hammerstein_fits(ho, f_est, f_val))
    model = ident.to_ion(name, label=label, circuit=circuit, provenance=prov)
    path = model.to_file(out)
    info(f"ion model {name!r} written to {path}")
    summary = {
        **ident.summary(),
        "name": name,
        "file": str(path),
        "fit_P_holdout_percent": fits["P"],
        "fit_P2_holdout_percent": fits["P2"],
        "circuit_measured": circuit is not None,
    }
    for k in ("order_P", "order_P2", "relative_degree_P2_before", "relative_degree_P2_after"):
        summary[k] = int(summary[k])
    summary["p1_filtered"] = bool(summary["p1_filtered"])
    if json_out:
        echo_json(summary)
    else:
        for k, v in summary.items():
            typer.echo(f"{k:28s} {v:.6g}" if isinstance(v, float) else f"{k:28s} {v}")


def _holdout_fit(sys: object, rec: object, fit_percent, u: object = None) -> float:
    """Fit [%] of ``sys`` on ``rec`` (input ``u``, default ``rec.u``), initial state by least squares."""
    import numpy as np

    from ipmc.identify import _sim

    A, B, C, D = _sim.discrete_matrices(sys, rec.dt)
    y0 = _sim.dsim(A, B, C, D, rec.u if u is None else u)
    O = _sim.free_response(A, C, rec.n_samples).reshape(-1, A.shape[0])
    x0, *_ = np.linalg.lstsq(O, (rec.y - y0).T.reshape(-1), rcond=None)
    return float(fit_percent(rec.y[:, 0], y0[:, 0] + O @ x0))


def _hammerstein_fits(ho, f_est, f_val) -> dict[str, str]:
    """The static map at P2's input fitted on ``f_est``, scored on ``f_val`` like the linear P2."""
    from ipmc.identify import Hammerstein
    from ipmc.identify.metrics import fit_percent

    h = Hammerstein(linear=ho.P2).fit(f_est.u[:, 0], f_est.y[:, 0], f_est.dt)
    v = h.nonlinearity(f_val.u[:, 0])
    fit = _holdout_fit(h.linear_, f_val, fit_percent, u=v)
    return {
        "hammerstein_P2_holdout_percent": f"{fit:.4f}",
        "hammerstein_note": "static map at P2's input fitted on the load record's first 2/3 "
        "(P2 fixed), scored on the last 1/3 like the linear P2 (initial state by least "
        "squares); the ion model itself is the linear P1, P2",
    }
