"""Legacy DI files to sessions, ready to evaluate: the io readers, then the mark-face check.

The readers in :mod:`diflux.io` parse (and import nothing above ``io``); settling the mark
faces against the expected field evaluates the set, so it happens here, after parsing
(:func:`diflux.evaluation.facecheck.settle_mark_faces`).  These are the calls the import
command, the batch and the tests use; each returns what the reader always returned, the
session(s) with their warnings.
"""

from __future__ import annotations

from pathlib import Path

from diflux.evaluation.facecheck import settle_mark_faces
from diflux.io.magpy_di import MagpyDI, magpy_set
from diflux.io.series import FieldSeries
from diflux.io.usgs_json import parse_usgs_sets, read_usgs_sets
from diflux.io.xlsm import read_xlsm_set

__all__ = ["magpy_to_session", "parse_usgs_json", "read_usgs_json", "read_xlsm"]

Expected = tuple[float, float] | None


def magpy_to_session(
    di: MagpyDI,
    variometer: FieldSeries | None = None,
    scalar: FieldSeries | None = None,
    station: str | dict | None = None,
    expected_field: Expected = None,
    margin_s: float = 60.0,
) -> tuple[dict, list[str]]:
    """A MagPy DI file as ``(session, warnings)``; see :func:`diflux.io.magpy_di.magpy_set`
    (``margin_s`` in seconds) and :func:`settle_mark_faces`."""
    parsed = magpy_set(
        di,
        variometer=variometer,
        scalar=scalar,
        station=station,
        expected_field=expected_field,
        margin_s=margin_s,
    )
    return settle_mark_faces(parsed)


def read_usgs_json(
    path: str | Path, station: str | None = None, expected_field: Expected = None
) -> list[tuple[dict, list[str]]]:
    """A web-absolutes JSON file: one ``(session, warnings)`` per reading (DI set)."""
    return [settle_mark_faces(p) for p in read_usgs_sets(path, station, expected_field)]


def parse_usgs_json(
    text: str, src: str = "<usgs-json>", station: str | None = None, expected_field: Expected = None
) -> list[tuple[dict, list[str]]]:
    """Web-absolutes JSON text; see :func:`read_usgs_json`."""
    return [settle_mark_faces(p) for p in parse_usgs_sets(text, src, station, expected_field)]


def read_xlsm(
    path: str | Path, station: str | None = None, expected_field: Expected = None
) -> tuple[dict, list[str]]:
    """A residual-method spreadsheet as ``(session, warnings)`` (needs openpyxl)."""
    return settle_mark_faces(read_xlsm_set(path, station, expected_field))
