"""The typed result as the output tables take it: a results-table row and a BLV set.

:func:`result_row` is one row of :mod:`diflux.io.results_csv` (CSV or JSON lines), :func:`blv_set`
one observed set of :mod:`diflux.io.blv`.  Both read the :class:`EvaluationResult` by attribute;
the writers of :mod:`diflux.io` serialise (that layer does not know the result type).
Degrees and nT throughout, as in the result.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from diflux.core.time import format_iso
from diflux.evaluation.results import EvaluationResult
from diflux.io.blv import BlvSet
from diflux.io.results_csv import VALUES, cell, session_columns

__all__ = ["result_row", "blv_set"]


def result_row(
    source: str,
    result: EvaluationResult,
    set_name: str = "",
    session: Mapping | None = None,
    notes: Iterable[str] = (),
) -> dict[str, Any]:
    """The results-table row of an evaluated set (columns :data:`diflux.io.results_csv.COLUMNS`).

    ``session`` (the session mapping) gives the station, pillar and instruments columns;
    ``notes`` (each once) go before the result's warnings."""
    a, ins, b = result.absolute, result.instrument, result.baseline
    values = (a.D, a.I, a.F, a.H, a.Z, ins.delta, ins.epsilon, ins.s_offset, ins.sigma_s)
    std = {"D": a.std_D, "I": a.std_I, "delta": ins.std_delta, "epsilon": ins.std_epsilon}
    std["s_offset"] = ins.std_s_offset
    row: dict[str, Any] = {
        "source": source,
        "set": set_name,
        "status": result.status.value,
        "reference_time": format_iso(result.session.reference_time),
        **{k: cell(v) for k, v in zip(VALUES, values, strict=True)},
        "iterations": result.solve.iterations,
        **{f"std_{k}": cell(v) for k, v in std.items()},
        "baseline_orientation": str(b.orientation) if b is not None else "",
        "n_readings": len(result.readings),
        "n_used": sum(1 for r in result.readings if r.used),
        "warnings": " | ".join([*dict.fromkeys(notes), *result.warnings]),
        "error": "",
        **session_columns(session),
    }
    for i in range(3):
        row[f"baseline_{i + 1}"] = cell(b.values[i]) if b is not None else ""
        row[f"std_baseline_{i + 1}"] = cell(b.std[i]) if b is not None else ""
    return row


def blv_set(result: EvaluationResult) -> BlvSet | None:
    """The set a BLV file takes of an evaluation (its base values, H and F); None without
    base values (no variometer data)."""
    b = result.baseline
    if b is None:
        return None
    values = (float(b.values[0]), float(b.values[1]), float(b.values[2]))
    return BlvSet(result.session.reference_time, str(b.orientation), values, float(result.H), float(result.F))
