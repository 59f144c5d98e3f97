"""``ipmc gait-control``: LQR walking control on the Poincaré map (chapter §8.4.2.2–8.4.2.3)."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from ipmc.cli._common import check_outputs, echo_json, info, write_outputs
from ipmc.errors import ParameterError

DISTURB_HELP = (
    "Disturbance (repeatable): 'initial:DQ1[,DQ2,DQ3]' initial deviation [rad, rad/s, rad/s]; "
    "'push:K:DQ1,DQ2,DQ3' added to the section state after step K; 'slope-deg:X' the plant "
    "walks on a slope of X° (the controller keeps the level-ground design); "
    "'mismatch:FIELD=FACTOR' a plant parameter (m_leg, m_hip, a, b, r_hip) times FACTOR."
)

_MISMATCH_FIELDS = ("m_leg", "m_hip", "a", "b", "r_hip")  # as walker.feedback.perturbed_plant


def register(app: typer.Typer) -> None:
    app.command("gait-control")(gait_control)


def _floats(text: str, what: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ParameterError(f"{what}: expected comma-separated numbers, got {text!r}") from None


def parse_disturbances(items: list[str]) -> dict:
    """Parse ``--disturb`` items into initial deviation, pushes, slope [rad] and mismatches.

    Examples
    --------
    >>> d = parse_disturbances(["initial:0.002", "push:5:0,0.05,0", "slope-deg:0.5"])
    >>> d["initial"], d["pushes"][0].at_step, round(d["slope"], 6)
    ([0.002], 5, 0.008727)
    """
    from ipmc.poincare import Push

    out: dict = {"initial": None, "pushes": [], "slope": 0.0, "mismatch": {}}
    for item in items:
        kind, _, rest = item.partition(":")
        if kind == "initial":
            out["initial"] = _floats(rest, "--disturb initial")
        elif kind == "push":
            k, _, vals = rest.partition(":")
            try:
                step = int(k)
            except ValueError:
                raise ParameterError(
                    f"--disturb push: step must be an integer, got {k!r}"
                ) from None
            dq = _floats(vals, "--disturb push")
            out["pushes"].append((step, dq))
        elif kind == "slope-deg":
            v = _floats(rest, "--disturb slope-deg")
            if len(v) != 1 or not 0.0 <= v[0] < 90.0:
                raise ParameterError(
                    f"--disturb slope-deg must be one value in [0, 90) °, got {rest!r}"
                )
            out["slope"] = math.radians(v[0])
        elif kind == "mismatch":
            name, _, fac = rest.partition("=")
            if name not in _MISMATCH_FIELDS:
                raise ParameterError(
                    f"--disturb mismatch field must be one of {', '.join(_MISMATCH_FIELDS)}, "
                    f"got {name!r}"
                )
            v = _floats(fac, "--disturb mismatch")
            if len(v) != 1 or not v[0] > 0:
                raise ParameterError(f"--disturb mismatch factor must be > 0, got {fac!r}")
            out["mismatch"][name] = v[0]
        else:
            raise ParameterError(
                f"--disturb kind must be initial, push, slope-deg or mismatch; got {item!r}"
            )
    pushes = []
    for step, dq in out["pushes"]:
        pushes.append(Push(at_step=step, dq=dq))
    out["pushes"] = pushes
    return out


def _finite(name: str):
    """Typer callback: refuse NaN / ±inf for a float option (one clear line)."""

    def check(value: float | None) -> float | None:
        if value is not None and not math.isfinite(value):
            raise typer.BadParameter(f"{name} must be a finite number, got {value!r}")
        return value

    return check


def gait_control(
    preset: str = typer.Option("chapter-experimental", help="Walker preset."),
    r: float = typer.Option(
        1.0, "--r", help="LQR input weight r [1/V²] (chapter: 1.0).", callback=_finite("--r")
    ),
    disturb: list[str] = typer.Option([], "--disturb", help=DISTURB_HELP),
    basin: int = typer.Option(0, "--basin", help="Also compute basins on an N × N grid (0: no)."),
    controller: list[str] = typer.Option(
        ["lqr"],
        "--controller",
        help="Controller(s) whose basins are computed (repeatable or comma-separated): "
        "lqr, gated-lqr (LQR only inside its sampled validity region), mpc (receding horizon "
        "on the nonlinear stride map; its basin contains the open-loop and the controllable "
        "basin).",
    ),
    inputs: str = typer.Option(
        "amplitude",
        "--inputs",
        help="Per-step inputs: amplitude, or amplitude+angle (the switching angle too).",
    ),
    depth: int = typer.Option(
        2,
        "--depth",
        min=0,
        help="Corrective steps K searched for the controllable basin, and the receding "
        "horizon's corrective steps H = max(K, 1).",
    ),
    workers: int | None = typer.Option(
        None, "--workers", min=1, help="Worker processes of the basin sweep (default: serial)."
    ),
    scheduler: str | None = typer.Option(
        None, "--scheduler", help="Dask scheduler address (tcp://host:port) for the basins."
    ),
    store: Path | None = typer.Option(
        None, "--store", help="Result store for the basins (resumable; one file per basin)."
    ),
    steps: int = typer.Option(300, "--steps", help="Steps of the open-loop and LQR runs."),
    tol: float = typer.Option(
        1e-3, help="Convergence threshold on |δq| (chapter's 3 states).", callback=_finite("--tol")
    ),
    coupling: str = typer.Option("full", help="Actuator coupling: full or impedance."),
    du_max: float | None = typer.Option(
        None,
        "--du-max",
        help="Limit the feedback to |u − u*| ≤ DU_MAX [V] (default: ±3 V only).",
        callback=_finite("--du-max"),
    ),
    plot: Path | None = typer.Option(None, help="Write a PNG of δq1 per step here."),
    csv: Path | None = typer.Option(None, help="Write the per-step table here (CSV)."),
    json_out: bool = typer.Option(False, "--json", help="Print the results as JSON."),
) -> None:
    """Design an LQR on the walker's return map; compare it with the open loop (and basins)."""
    from ipmc.walker.feedback import gait_control_study

    if basin < 0 or basin == 1:
        raise ParameterError(f"--basin must be 0 (off) or ≥ 2, got {basin}")
    check_outputs(csv=csv, plot=plot)
    controllers = [c.strip() for item in controller for c in item.split(",") if c.strip()]
    dist = parse_disturbances(list(disturb))
    study = gait_control_study(
        preset,
        r=r,
        coupling=coupling,
        inputs=inputs,
        du_max=du_max,
        dq0=dist["initial"],
        pushes=dist["pushes"],
        slope=dist["slope"],
        mismatch=dist["mismatch"],
        n_steps=steps,
        tol=tol,
        basin_grid=basin,
        controllers=controllers,
        depth=depth,
        workers=workers,
        scheduler=scheduler,
        store=None if store is None else str(store),
    )
    result = study.summary()
    params = {
        "preset": preset,
        "r": r,
        "disturb": list(disturb),
        "basin": basin,
        "controller": controllers,
        "inputs": inputs,
        "depth": depth,
        "workers": workers,
        "steps": steps,
        "tol": tol,
        "coupling": coupling,
        "du_max_v": du_max,
    }
    write_outputs(
        "gait-control",
        params,
        csv=csv,
        table=study.to_pandas,
        plot=plot,
        figure=lambda: study.plot().figure,
    )
    if json_out:
        echo_json(result)
        return
    for key, value in result.items():
        if isinstance(value, (int, float, bool, str)) or value is None:
            typer.echo(f"{key:34s} {value}")
    if result["fell_lqr"] or result["fell_open"]:
        info(f"fell: open loop {result['fell_open']}, LQR {result['fell_lqr']}")
