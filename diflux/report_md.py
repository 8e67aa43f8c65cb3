"""End-of-session outputs: session file (JSON), evaluation (JSON), Markdown report, PNG plot.

Angles in degrees (shown as D°M'S"), field values nT.  matplotlib is imported only when the plot
is drawn (Agg backend, safe in a worker thread).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from diflux.angles import format_dms
from diflux.measurement import Measurement, Solution, quality_verdict

SESSION_FILE = "session.json"
RESULT_FILE = "result.json"
REPORT_FILE = "report.md"
PLOT_FILE = "residuals.png"


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _dms(deg: float | None, std: float | None = None) -> str:
    if deg is None or not math.isfinite(deg):
        return "--"
    out = format_dms(deg)
    if std is not None and math.isfinite(std):
        out += f' ± {std * 3600:.1f}"'
    return out


def _num(v: float | None, fmt: str = ".1f", std: float | None = None) -> str:
    if v is None:
        return "--"
    out = format(v, fmt)
    if std is not None:
        out += f" ± {format(std, fmt)}"
    return out


def residual_plot(m: Measurement, sol: Solution, path: Path) -> Path:
    """Residual (nT) of every reading against its geographic azimuth (deg); superseded
    readings grey, flagged ones red.  Returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    rows = {int(r["index"]): r for r in sol.result.get("readings", [])}
    fig = Figure(figsize=(7, 3.6), dpi=100)
    ax = fig.add_subplot(1, 1, 1)
    for k, r in enumerate(m.readings):
        row = rows.get(k)
        if row is None or row.get("residual") is None:
            continue
        az = row.get("azimuth")
        x = az if az is not None else k
        colour = "0.6" if not r.active else ("tab:red" if r.id in sol.flagged else "tab:blue")
        ax.plot([x], [row["residual"]], "o", color=colour)
        ax.annotate(r.label, (x, row["residual"]), fontsize=7, xytext=(3, 3),
                    textcoords="offset points")  # fmt: skip
    ax.axhline(0.0, color="0.3", lw=0.8)
    sig = sol.result.get("sigma_s")
    if sig:
        for y in (-2 * sig, 2 * sig):
            ax.axhline(y, color="0.7", lw=0.8, ls="--")
    ax.set_xlabel("azimuth of the telescope (deg)")
    ax.set_ylabel("residual (nT)")
    ax.set_title(f"{m.config.station_code}: residuals (grey: superseded, red: flagged)")
    fig.tight_layout()
    fig.savefig(path)
    return path


def markdown(m: Measurement, sol: Solution, score: dict[str, Any] | None = None,
             plot_name: str | None = PLOT_FILE) -> str:  # fmt: skip
    """The report a person reads."""
    c, r = m.config, sol.result
    std = r.get("std") or {}
    lines = [f"# DI-flux session {c.station_code}", ""]
    first = m.readings[0].time if m.readings else "--"
    lines += [
        f"- observer: {c.observer or '--'}, pillar: {c.pillar or '--'}, "
        f"theodolite: {c.theodolite or '--'}, fluxgate: {c.fluxgate or '--'}",
        f"- scheme: {m.scheme.name if m.scheme else '--'}"
        + (f" (alpha {m.scheme.alpha:g} deg)" if m.scheme and m.scheme.alpha else ""),
        f"- first reading: {first}, reference time: {r.get('reference_time', '--')}",
        f"- readings: {len(m.active_readings)} used of {len(m.readings)} taken "
        f"({len(m.readings) - len(m.active_readings)} superseded by a redo)",
        f"- verdict: **{quality_verdict(sol)}**",
        "",
    ]
    if not sol.ok:
        lines += [f"No solution: {sol.message}", ""]
    else:
        lines += [
            "## Absolute values",
            "",
            "| | value | std |",
            "|---|---|---|",
            f'| D | {_dms(r.get("D"))} | {_num((std.get("D") or 0) * 3600)}" |',
            f'| I | {_dms(r.get("I"))} | {_num((std.get("I") or 0) * 3600)}" |',
            f"| F | {_num(r.get('F'))} nT | |",
            f"| H | {_num(r.get('H'))} nT | {_num(std.get('H'))} nT |",
            f"| Z | {_num(r.get('Z'))} nT | {_num(std.get('Z'))} nT |",
            "",
            "## Instrument",
            "",
            f"- delta {_num((r.get('delta') or 0) * 60, '.2f', (std.get('delta') or 0) * 60)}', "
            f"epsilon {_num((r.get('epsilon') or 0) * 60, '.2f', (std.get('epsilon') or 0) * 60)}'",
            f"- S offset {_num(r.get('s_offset'), '.2f', std.get('s_offset'))} nT, "
            f"sigma_S {_num(r.get('sigma_s'), '.2f')} nT",
            "",
        ]
        bl = r.get("baseline")
        if bl:
            bs = bl.get("std") or {}
            lines += ["## Base values", ""]
            if bl.get("orientation") == "HEZ":
                lines += [
                    f"- HB {_num(bl.get('H'), '.2f', bs.get('H'))} nT",
                    f"- DB {_dms(bl.get('D'), bs.get('D'))}",
                    f"- ZB {_num(bl.get('Z'), '.2f', bs.get('Z'))} nT",
                ]
            else:
                lines += [f"- {k}B {_num(bl.get(k), '.2f', bs.get(k))} nT" for k in "XYZ"]
            lines.append("")
    lines += [
        "## Readings",
        "",
        "| # | position | time (UTC) | Hz | V | S nT | residual nT | note |",
        "|---|---|---|---|---|---|---|---|",
    ]
    rows = {int(x["index"]): x for x in r.get("readings", [])}
    for k, rd in enumerate(m.readings):
        row = rows.get(k, {})
        res = row.get("residual")
        note = ""
        if not rd.active:
            note = f"superseded by {rd.superseded_by}"
        elif rd.id in sol.flagged:
            note = sol.flagged[rd.id]
        lines.append(
            f"| {rd.id} | {rd.label} | {rd.time} | {rd.hz:.4f} | {rd.v:.4f} | {rd.s:.2f} | "
            f"{'' if res is None else f'{res:+.2f}'} | {note} |"
        )
    lines.append("")
    if plot_name:
        lines += [f"![residuals]({plot_name})", ""]
    warns = r.get("warnings") or []
    if warns:
        lines += ["## Warnings", ""] + [f"- {w}" for w in warns] + [""]
    if score:
        lines += ["## Training score", ""]
        lines += [f"- {k}: {v}" for k, v in score.items()] + [""]
    return "\n".join(lines)


def write_outputs(
    m: Measurement, sol: Solution, out_dir: str | Path, score: dict[str, Any] | None = None
) -> dict[str, Path]:
    """Write the session file, the evaluation, the plot and the report into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "session": out / SESSION_FILE,
        "result": out / RESULT_FILE,
        "report": out / REPORT_FILE,
    }
    _write_atomic(paths["session"], json.dumps(m.to_session_mapping(), indent=1) + "\n")
    result = dict(sol.result)
    if score:
        result["training"] = score
    _write_atomic(paths["result"], json.dumps(result, indent=1) + "\n")
    plot = None
    if sol.ok:
        paths["plot"] = residual_plot(m, sol, out / PLOT_FILE)
        plot = PLOT_FILE
    _write_atomic(paths["report"], markdown(m, sol, score, plot))
    return paths
