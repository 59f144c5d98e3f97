"""``summary.json`` and the self-contained ``report.html`` of a reproduction run."""

from __future__ import annotations

import base64
import html
import math
import time
from collections.abc import Sequence
from pathlib import Path

import ipmc
from ipmc._json import dumps
from ipmc.actuator.physics.source import ION_MODELS, NOT_APPLICABLE
from ipmc.figures.registry import BOTH_ROUTES, REGISTRY, FigureRecord

__all__ = ["ion_models", "mixed_ion_routes", "write_report", "write_summary"]

#: The ion route of a record written before routes were recorded.
NOT_RECORDED = "not recorded"
_ROUTE_TEXT = {
    "estimated": "estimated — Na+ is Eq. (8.1), Cs+ and TEA+ the estimated ions.toml models "
    "(time stretch, gain, decay-free branch).",
    "physics": "physics — every ion is IonModel.from_physics (Chen–Tan PNP film: Na+ film "
    "parameters fitted to Eq. (8.1), Cs+/TEA+ from their literature ion parameters; files in "
    "ions/).",
    NOT_APPLICABLE: "not applicable — this figure builds no per-ion model (the Na+ Eq. (8.1) "
    "unit only, or no actuator).",
    BOTH_ROUTES: "both — the figure compares the estimated and the physics ions itself.",
    NOT_RECORDED: "not recorded — written by an ipmc that did not record the ion route (it "
    "had only the estimated one).",
}


def ion_models(records: Sequence[FigureRecord]) -> dict[str, str]:
    """Each figure's ion route (``estimated``, ``physics``, ``not applicable``, …).

    A record written before routes were recorded says ``not recorded``.
    """
    return {r.id: r.ion_model or NOT_RECORDED for r in records}


def mixed_ion_routes(records: Sequence[FigureRecord]) -> dict[str, list[str]]:
    """Route → figures, over the figures that follow a route, when more than one route occurs.

    Empty when every routed figure in the folder used the same route (the honest case for
    comparing them); otherwise the report warns and lists them.
    """
    by: dict[str, list[str]] = {}
    for r in records:
        spec = REGISTRY.get(r.id)
        routed_before = not r.ion_model and spec is not None and spec.ions == "route"
        if r.ion_model in ION_MODELS or routed_before:
            by.setdefault(r.ion_model or NOT_RECORDED, []).append(r.id)
    return by if len(by) > 1 else {}


def write_summary(
    out_dir: Path,
    records: Sequence[FigureRecord],
    *,
    quick: bool,
    ion_model: str = "estimated",
) -> Path:
    """Write ``summary.json``: per figure its title, claim, verdict and key numbers.

    ``records`` are every figure in the folder (see
    :func:`~ipmc.figures.registry.load_records`); ``quick`` and ``ion_model`` are this run's
    settings, each figure's own are in its entry (``ion_model``). ``ion_models`` lists the
    route of every figure, ``mixed_ion_models`` the routed figures by route when the folder
    mixes routes (empty otherwise).
    """
    doc = {
        "ipmc_version": ipmc.__version__,
        "quick": quick,
        "ion_model": ion_model,
        "ion_models": ion_models(records),
        "mixed_ion_models": mixed_ion_routes(records),
        "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "figures": {r.id: r.to_json() for r in records},
        "failed": [r.id for r in records if not r.ok],
    }
    path = out_dir / "summary.json"
    path.write_text(dumps(doc), encoding="utf-8")
    return path


_CSS = """
body{font-family:system-ui,sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;color:#222}
h1{font-size:1.6em} h2{font-size:1.2em;margin-top:2em;border-bottom:1px solid #ccc}
.claim{background:#f4f4f8;padding:.6em 1em;border-left:4px solid #88a}
.verdict{font-weight:bold} .v-reproduced{color:#176b2c} .v-differs{color:#a33}
.v-reproduced-qualitatively{color:#8a6d00} .v-new{color:#345} .v-failed{color:#a00}
table{border-collapse:collapse;font-size:.9em;margin:.5em 0}
td,th{border:1px solid #ddd;padding:.2em .5em;text-align:left} th{background:#f4f4f8}
td.num{text-align:right;font-variant-numeric:tabular-nums}
img{max-width:100%} pre{white-space:pre-wrap;background:#fee;padding:.5em}
"""


#: Unit suffixes of key names (longest first) and how the report's header writes them.
UNIT_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_mol_per_m3", "mol/m³"),
    ("_j_per_m", "J/m"),
    ("_m_per_s", "m/s"),
    ("_m_per_v", "m/V"),
    ("_n_per_v", "N/V"),
    ("_v_per_m_s", "V/(m·s)"),
    ("_rad_s", "rad/s"),
    ("_rad_per_s", "rad/s"),
    ("_percent", "%"),
    ("_pct", "%"),
    ("_deg", "°"),
    ("_rad", "rad"),
    ("_min", "min"),
    ("_hz", "Hz"),
    ("_ohm", "Ω"),
    ("_mm", "mm"),
    ("_ms", "ms"),
    ("_ma", "mA"),
    ("_mw", "mW"),
    ("_kg", "kg"),
    ("_s", "s"),
    ("_m", "m"),
    ("_n", "N"),
    ("_w", "W"),
    ("_j", "J"),
    ("_v", "V"),
    ("_a", "A"),
)


def split_unit(key: str) -> tuple[str, str]:
    """Name and unit of a key: ``"peak_displacement_m"`` → ``("peak displacement", "m")``.

    The unit is the first unit token after the first word (longest match), so qualifiers that
    follow it become a parenthesis: ``"peak_current_a_still_10min"`` →
    ``("peak current (still, 10min)", "A")``. No unit token → unit ``""``.
    """
    tokens = key.split("_")
    low = [t.lower() for t in tokens]
    units = sorted(
        ((suffix.strip("_").split("_"), unit) for suffix, unit in UNIT_SUFFIXES),
        key=lambda x: -len(x[0]),
    )
    for i in range(1, len(tokens)):
        for unit_tokens, unit in units:
            if low[i : i + len(unit_tokens)] == unit_tokens:
                name = " ".join(tokens[:i])
                rest = tokens[i + len(unit_tokens) :]
                return (f"{name} ({', '.join(rest)})" if rest else name), unit
    return key.replace("_", " "), ""


def fmt_number(v: object, digits: int = 4) -> str:
    """A value for a report cell: floats to ``digits`` significant digits, lists item-wise."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if v is None:
        return "—"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        if v == 0.0:
            return "0"
        return f"{v:.{digits}g}"
    if isinstance(v, (list, tuple)):
        items = [fmt_number(x, digits) for x in v[:8]]
        more = f", … ({len(v)} in all)" if len(v) > 8 else ""
        return ", ".join(items) + more
    return str(v)


def _flatten(numbers: dict, prefix: str = "") -> list[tuple[str, object]]:
    rows: list[tuple[str, object]] = []
    for k, v in numbers.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            rows += _flatten(v, key + " / ")
        else:
            rows.append((key, v))
    return rows


def _numbers_table(numbers: dict) -> str:
    """An HTML table quantity | value | unit, numbers rounded to 4 significant digits."""
    if not numbers:
        return ""
    rows = []
    for key, value in _flatten(numbers):
        *path, leaf = key.split(" / ")
        name, unit = split_unit(leaf)
        label = " / ".join([*(p.replace("_", " ") for p in path), name])
        num = isinstance(value, (int, float)) and not isinstance(value, bool)
        cls = " class='num'" if num else ""
        rows.append(
            f"<tr><td>{html.escape(label)}</td><td{cls}>{html.escape(fmt_number(value))}</td>"
            f"<td>{html.escape(unit)}</td></tr>"
        )
    return (
        "<table class='numbers'><thead><tr><th>quantity</th><th>our model</th>"
        "<th>unit</th></tr></thead><tbody>" + "".join(rows) + "</tbody></table>"
    )


def provenance_rows() -> list[dict[str, str]]:
    """Every estimated or quoted parameter of the models, with its provenance."""
    from ipmc.actuator import provenance_table
    from ipmc.doping import kinetics
    from ipmc.swimmer import SwimmerParams

    rows = list(provenance_table())
    swimmer = SwimmerParams.chapter()
    units = {
        "link_lengths": "m",
        "total_mass": "kg",
        "fin_depth": "m",
        "ribbon_*": "m",
        "modulus": "Pa",
        "free_length": "m",
        "joint_damping": "N·m·s/rad",
        "moment_at_ref": "N·m",
    }
    for name, source in swimmer.provenance:
        value = getattr(swimmer, name, None) if not name.endswith("*") else None
        rows.append(
            {
                "group": "swimmer",
                "parameter": name,
                "value": "" if value is None else fmt_number(value),
                "unit": units.get(name, ""),
                "provenance": source,
            }
        )
    rows += [
        {
            "group": "redoping",
            "parameter": "k_still",
            "value": f"{kinetics.DEFAULT_K_STILL:.4g}",
            "unit": "1/s",
            "provenance": "estimate: 1/360 min^-1 (design.md §9)",
        },
        {
            "group": "redoping",
            "parameter": "exercise_gain",
            "value": f"{kinetics.DEFAULT_EXERCISE_GAIN:g}",
            "unit": "1",
            "provenance": "chapter: §8.6.1, still film at 180 min = exercised film at 30 min",
        },
        {
            "group": "redoping",
            "parameter": "bath concentration",
            "value": f"{kinetics.REFERENCE_CONCENTRATION:g}",
            "unit": "mol/m^3",
            "provenance": "estimate: the chapter does not give the Na2SO4 concentration",
        },
    ]
    return rows


def _provenance_section() -> str:
    cols = ("group", "parameter", "value", "unit", "provenance")
    rows = "".join(
        "<tr>" + "".join(f"<td>{html.escape(r[k])}</td>" for k in cols) + "</tr>"
        for r in provenance_rows()
    )
    return (
        "<h2 id='parameters'>Parameters and their provenance</h2>"
        "<p>Walker, servo and identification choices are documented with their provenance in "
        "docs/walker.md, docs/servo.md and docs/identify.md.</p>"
        "<table><tr>" + "".join(f"<th>{c}</th>" for c in cols) + f"</tr>{rows}</table>"
    )


def _mixed_note(records: Sequence[FigureRecord], quick: bool) -> str:
    other = [r.id for r in records if r.quick is not None and r.quick != quick]
    if not other:
        return ""
    kind = "full" if quick else "quick"
    return (
        f"<p><b>Note:</b> {len(other)} figure(s) come from an earlier {kind} run in this folder: "
        + ", ".join(html.escape(i) for i in other)
        + ".</p>"
    )


def _ion_note(records: Sequence[FigureRecord]) -> str:
    mixed = mixed_ion_routes(records)
    if not mixed:
        return ""
    return (
        "<p class='mixed'><b>Warning — mixed ion routes:</b> the per-ion figures in this "
        "folder were not all computed with the same counterion models, so compare them with "
        "care: "
        + "; ".join(
            f"{html.escape(route)}: {', '.join(html.escape(i) for i in ids)}"
            for route, ids in mixed.items()
        )
        + ". Rerun them with one <code>--ion-model</code> to make them comparable.</p>"
    )


def _ion_line(r: FigureRecord) -> str:
    text = _ROUTE_TEXT.get(r.ion_model or NOT_RECORDED, r.ion_model)
    return f"<p class='ions'><b>Ion models:</b> {html.escape(text)}</p>"


def write_report(
    out_dir: Path,
    records: Sequence[FigureRecord],
    *,
    quick: bool,
    ion_model: str = "estimated",
) -> Path:
    """Write ``report.html``: one section per figure, images embedded (no external files).

    Each section states the figure's ion route (``Ion models: …``); a folder whose per-ion
    figures mix routes (a partial run with another ``--ion-model``) gets a warning listing
    them. ``ion_model`` is this run's route.
    """
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<title>ipmc reproduction report</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>Robotic Application of IPMC Actuators with Redoping Capability — reproduction</h1>",
        f"<p>ipmc {html.escape(ipmc.__version__)}; "
        + ("<b>quick</b> run (coarser sweeps, shorter horizons)" if quick else "full run")
        + f"; {sum(r.ok for r in records)} of {len(records)} figures produced.</p>",
        _mixed_note(records, quick),
        f"<p>Per-ion figures of this run: <b>{html.escape(ion_model)}</b> ion models "
        "(<code>--ion-model</code>); each figure says which it used.</p>",
        _ion_note(records),
        "<h2>Methods</h2><p>Every figure is computed from the chapter's own model (Eq. 8.1 for the "
        "Na<sup>+</sup> unit) and from estimated parameters where the chapter prints none; the "
        "parameter table at the end gives each value's provenance. Identification data are "
        "synthetic (the chapter's model plus a static nonlinearity plus noise, seeded). The "
        "verdict line says whether the chapter's claim is reproduced, reproduced qualitatively, "
        "or differs, and why.</p>",
        "<ul>"
        + "".join(f"<li><a href='#{r.id}'>{r.id}</a>: {html.escape(r.title)}</li>" for r in records)
        + "</ul>",
    ]
    for r in records:
        verdict = r.verdict if r.ok else "failed"
        parts.append(f"<h2 id='{r.id}'>{r.id} — {html.escape(r.title)}</h2>")
        parts.append(f"<p class='claim'><b>Chapter:</b> {html.escape(r.claim)}</p>")
        png = out_dir / f"{r.id}.png"
        if r.ok and png.exists():
            data = base64.b64encode(png.read_bytes()).decode("ascii")
            parts.append(f"<img alt='{r.id}' src='data:image/png;base64,{data}'>")
        css = "v-" + verdict.replace(" ", "-")
        parts.append(f"<p class='verdict {css}'>Verdict: {html.escape(verdict)}</p>")
        parts.append(_ion_line(r))
        if r.note:
            parts.append(f"<p>{html.escape(r.note)}</p>")
        if r.ok:
            parts.append(_numbers_table(r.numbers))
            when = f"; computed {html.escape(r.time_utc)}" if r.time_utc else ""
            parts.append(
                f"<p><small>Data: {', '.join(html.escape(f) for f in r.files)}; "
                f"{r.seconds:.1f} s{when}</small></p>"
            )
        else:
            parts.append(f"<pre>{html.escape(r.error)}</pre>")
    parts.append(_provenance_section())
    parts.append("</body></html>")
    path = out_dir / "report.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
