"""``ipmc identify …``: subspace identification from a data file, or a demo (chapter §8.3)."""

from __future__ import annotations

from pathlib import Path

import typer

from ipmc.cli._common import echo_json, err_console, info, write_run_json


def register(app: typer.Typer) -> None:
    app.command("identify")(identify)


def _status(message: str):
    """A spinner on stderr (terminal only), with one BLAS thread if threadpoolctl is installed
    (the factorisations are small; threads only contend, docs/identify.md §2)."""
    import contextlib

    stack = contextlib.ExitStack()
    try:
        from threadpoolctl import threadpool_limits

        stack.enter_context(threadpool_limits(1))
    except ImportError:
        pass
    if err_console.is_terminal:
        stack.enter_context(err_console.status(message))
    return stack


def _continuous(model):
    """(num, den, poles) of the d2c'd, trimmed model, or None if d2c is impossible."""
    import numpy as np

    from ipmc.errors import IdentificationError
    from ipmc.identify import d2c, ss2tf, trim_coefficients

    if model.ninputs != 1 or model.noutputs != 1:
        return None
    try:
        num, den = ss2tf(d2c(model))
    except IdentificationError as exc:
        info(f"[yellow]no continuous model:[/yellow] {exc}")
        return None
    import control

    tf = trim_coefficients(control.tf(num, den))
    return tf, np.roots(den)


def identify(
    data: Path | None = typer.Argument(
        None,
        help="Text table (whitespace- or comma-separated, with or without a header, as DaISy "
        "and most loggers write) or MATLAB .mat file with the record.",
    ),
    input_col: list[str] | None = typer.Option(
        None, "--input", help="Input column (name or 0-based index) or .mat variable; repeatable."
    ),
    output_col: list[str] | None = typer.Option(
        None, "--output", help="Output column (name or 0-based index) or .mat variable; repeatable."
    ),
    time_col: str = typer.Option(
        "time_s", "--time", help="Time column/variable [s] (used if present)."
    ),
    dt: float | None = typer.Option(
        None, "--dt", help="Sample time [s] if there is no time column."
    ),
    order: int | None = typer.Option(None, "--order", help="Model order (default: automatic)."),
    horizon: str = typer.Option("auto", "--horizon", help="Block rows, or 'auto'."),
    weighting: str = typer.Option("moesp", help="moesp, cva or n4sid."),
    feedthrough: bool = typer.Option(False, help="Estimate a direct term D."),
    detrend: str = typer.Option(
        "mean",
        "--detrend",
        help="Remove each channel's mean or straight line first: none, mean or linear. The "
        "removed offsets are in the summary and the saved model.",
    ),
    enforce_stability: bool = typer.Option(
        False, help="Reflect unstable poles into the unit circle (default: keep them)."
    ),
    out: Path | None = typer.Option(None, "--out", help="Write the model as JSON here."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    demo: bool = typer.Option(
        False, "--demo", help="Identify the chapter's model from synthetic data."
    ),
    samples: int = typer.Option(20_000, help="Demo: samples per experiment."),
    seed: int = typer.Option(0, help="Demo: seed of the synthetic data."),
) -> None:
    """Identify a discrete state-space model (N4SID/MOESP) from input-output data.

    With --demo: synthetic voltage and load experiments on the chapter's Eq. (8.1) model
    (30 dB noise), the §8.3.1 procedure, and the identified P1, P2 against the chapter's.
    """
    if demo:
        _demo(samples, seed, out, json_out)
        return
    if data is None:
        raise typer.BadParameter("give a DATA file (CSV or .mat) or --demo", param_hint="DATA")
    if not input_col or not output_col:
        raise typer.BadParameter("--input and --output are required with a data file")
    from ipmc.errors import ParameterError
    from ipmc.identify import load_mat, load_table, n4sid, save_model

    if detrend not in ("none", "mean", "linear"):
        raise ParameterError(f"--detrend must be none, mean or linear, got {detrend!r}")
    if data.suffix.lower() == ".mat":
        rec = load_mat(
            data,
            input=input_col,
            output=output_col,
            time=time_col if time_col != "time_s" else None,
            dt=dt,
        )
    else:
        rec = load_table(
            data,
            input=input_col,
            output=output_col,
            time=time_col if time_col != "time_s" else None,
            dt=dt,
        )
    if horizon == "auto":
        h: int | str = "auto"
    else:
        try:
            h = int(horizon)
        except ValueError:
            raise ParameterError(
                f"--horizon must be an integer or 'auto', got {horizon!r}"
            ) from None
    with _status(f"identifying from {rec.n_samples} samples …"):
        res = n4sid(
            rec.u,
            rec.y,
            rec.dt,
            order=order,
            horizon=h,
            weighting=weighting,
            feedthrough=feedthrough,
            detrend=detrend,
            enforce_stability=enforce_stability,
        )
    summary = {
        **res.summary(),
        "order_reason": res.order_reason,
        "horizon_reason": res.horizon_reason,
        "source": str(data),
        "inputs": list(rec.input_names),
        "outputs": list(rec.output_names),
    }
    cont = _continuous(res.model)
    models = {"discrete": res.model}
    if cont is not None:
        tf, poles = cont
        import numpy as np

        summary["continuous_num"] = [float(c) for c in np.atleast_1d(np.squeeze(tf.num[0][0]))]
        summary["continuous_den"] = [float(c) for c in np.atleast_1d(np.squeeze(tf.den[0][0]))]
        summary["continuous_poles"] = [str(complex(p)) for p in poles]
        models["continuous"] = tf
    params = {
        "data": str(data),
        "input": input_col,
        "output": output_col,
        "order": order,
        "horizon": horizon,
        "weighting": weighting,
        "feedthrough": feedthrough,
        "detrend": detrend,
        "enforce_stability": enforce_stability,
    }
    if out is not None:
        save_model(
            out,
            models,
            provenance={
                "command": "ipmc identify",
                **params,
                "fit_percent": summary["fit_percent"],
                "order": res.order,
                "horizon_used": res.horizon,
                "u_offset": summary["u_offset"],
                "y_offset": summary["y_offset"],
                "offsets_note": "the models map u − u_offset to y − y_offset (data units)",
            },
        )
        write_run_json(out.parent, "identify", params, name=out.stem)
        info(f"model written to {out}")
    if json_out:
        echo_json(summary)
    else:
        for k, v in summary.items():
            typer.echo(f"{k:18s} {v:.6g}" if isinstance(v, float) else f"{k:18s} {v}")


def _demo(samples: int, seed: int, out: Path | None, json_out: bool) -> None:
    import numpy as np

    from ipmc.actuator import unit
    from ipmc.identify import identify_actuator, save_model, synthetic_experiment, tf_coeffs

    with _status("generating synthetic experiments and identifying …"):
        volt = synthetic_experiment("voltage", samples, seed=seed)
        load = synthetic_experiment("load", samples, seed=seed + 1)
        ident = identify_actuator(volt, load)
    ref = unit("Na")
    rows = {}
    for name, got, want in (("P1", ident.P1, ref.P1), ("P2", ident.P2, ref.P2)):
        gn, gd = tf_coeffs(got)
        wn, wd = tf_coeffs(want)
        rows[name] = {
            "num_identified": gn.tolist(),
            "num_chapter": wn.tolist(),
            "den_identified": gd.tolist(),
            "den_chapter": wd.tolist(),
            "dc_identified": float(np.real(got.dcgain())),
            "dc_chapter": float(want.dcgain()),
        }
    summary = {**ident.summary(), "p1_method": ident.p1_method, "models": rows, "data": volt.source}
    if out is not None:
        save_model(out, ident)
        write_run_json(
            out.parent, "identify --demo", {"samples": samples}, seed=seed, name=out.stem
        )
        info(f"model written to {out}")
    if json_out:
        echo_json(summary)
        return
    typer.echo(f"synthetic data: {volt.source}; {samples} samples per experiment")
    typer.echo(
        f"P2 relative degree {ident.relative_degree_before} → "
        f"{ident.relative_degree_after} after trimming (chapter: 1 → 2)"
    )
    for name, r in rows.items():
        typer.echo(
            f"{name} DC gain  identified {r['dc_identified']:.5g}  chapter {r['dc_chapter']:.5g}"
        )
        typer.echo(
            f"  num identified {np.array2string(np.array(r['num_identified']), precision=4)}"
        )
        typer.echo(f"  num chapter    {np.array2string(np.array(r['num_chapter']), precision=4)}")
        typer.echo(
            f"  den identified {np.array2string(np.array(r['den_identified']), precision=4)}"
        )
        typer.echo(f"  den chapter    {np.array2string(np.array(r['den_chapter']), precision=4)}")
    typer.echo(
        f"fit on estimation data: P {summary['fit_P_percent']:.2f} %, "
        f"P2 {summary['fit_P2_percent']:.2f} % (30 dB noise caps it near 96.8 %)"
    )
