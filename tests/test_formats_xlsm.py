"""USGS/DMI residual spreadsheet: a workbook laid out like the USGS sheets, filled from DED."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from diflux import evaluate
from diflux.errors import InputError
from diflux.evaluation.legacy import read_xlsm
from diflux.io.xlsm import CELLS_D, CELLS_I

openpyxl = pytest.importorskip("openpyxl", reason="optional dependency openpyxl not installed")

USGS = Path(__file__).resolve().parent / "data" / "usgs"


def _need(p: Path) -> Path:
    if not p.exists():
        pytest.skip(f"reference data {p} not present (tests/data)")
    return p


def _hhmmss(t: str) -> int:
    return int(t[11:13]) * 10000 + int(t[14:16]) * 100 + int(t[17:19])


def _workbook(ded: dict, path: Path, dms: bool = False, mark_up_right: bool = True) -> Path:
    wb = openpyxl.Workbook()
    ms = wb.active
    ms.title = "measurement"
    cs = wb.create_sheet("constants")
    calc = wb.create_sheet("calculations")
    wb.create_sheet("Summary")
    t0 = ded["readings"][0]["time"]
    ms["A8"], ms["B8"], ms["C8"], ms["F8"] = "DED", int(t0[:4]), int(t0[5:7] + t0[8:10]), 1
    cs["F6"] = ded["mark"]["azimuth"]
    calc["I24"] = 0.0

    def ang(x: float):
        if not dms:
            return x
        d = int(x)
        m = (x - d) * 60
        return f"{d} {int(m)} {round((m - int(m)) * 60, 6)}"

    marks = ded["mark"]["readings"]
    up = [m["hz"] for m in marks if (m["v"] > 180) == mark_up_right]
    down = [m["hz"] for m in marks if (m["v"] > 180) != mark_up_right]
    for ref, v in zip(["A13", "B13", "A31", "B31"], up, strict=True):
        ms[ref] = ang(v)
    for ref, v in zip(["C13", "D13", "C31", "D31"], down, strict=True):
        ms[ref] = ang(v)
    var = {s["time"]: s for s in ded["variometer"]["samples"]}
    sca = {s["time"]: s["f"] for s in ded["scalar"]["samples"]}
    rd = ded["readings"]
    for (row, label), r in zip(CELLS_D, rd[:8], strict=True):
        assert r["label"] == label
        v = var[r["time"]]
        ms[f"B{row}"], ms[f"C{row}"], ms[f"E{row}"] = _hhmmss(r["time"]), ang(r["hz"]), r["s"]
        ms[f"F{row}"], ms[f"G{row}"], ms[f"H{row}"] = v["h"], v["e"], v["z"]
    ms["C37"] = ang(rd[8]["hz"])
    for k, ((row, label), r) in enumerate(zip(CELLS_I, rd[8:], strict=True)):
        assert r["label"] == label
        v = var[r["time"]]
        ms[f"B{row}"], ms[f"D{row}"], ms[f"E{row}"] = _hhmmss(r["time"]), ang(r["v"]), r["s"]
        o = 50 + k
        ms[f"B{o}"], ms[f"C{o}"], ms[f"D{o}"], ms[f"E{o}"] = sca[r["time"]], v["h"], v["e"], v["z"]
    wb.save(path)
    return path


@pytest.mark.parametrize("dms", [False, True])
def test_ded_sheet_reproduces_the_session(tmp_path: Path, dms: bool):
    name = "DED-20140952243"
    ded = json.loads(_need(USGS / f"{name}.session.json").read_text())
    exp = json.loads((USGS / f"{name}.expected.json").read_text())
    s, warnings = read_xlsm(_workbook(ded, tmp_path / f"{name}.xlsm", dms=dms))
    assert not warnings
    got = sorted((m["v"], m["hz"]) for m in s["mark"]["readings"])
    want = sorted((m["v"], m["hz"]) for m in ded["mark"]["readings"])
    assert [v for v, _ in got] == [v for v, _ in want]
    assert [h for _, h in got] == pytest.approx([h for _, h in want], abs=1e-7)
    r = evaluate(s).as_dict()
    assert r["baseline"]["H"] == pytest.approx(exp["H_baseline_nT"], abs=0.6)
    assert r["baseline"]["Z"] == pytest.approx(exp["Z_baseline_nT"], abs=0.3)
    assert r["baseline"]["D"] * 60 == pytest.approx(exp["D_baseline_min"], abs=0.05)


def test_mark_up_the_other_way_round_is_decided_by_the_field(tmp_path: Path):
    ded = json.loads(_need(USGS / "DED-20140952243.session.json").read_text())
    s, warnings = read_xlsm(_workbook(ded, tmp_path / "x.xlsm", mark_up_right=False))
    assert any("mark faces swapped" in w for w in warnings)
    assert evaluate(s).D == pytest.approx(evaluate(ded).D, abs=1e-9)


def test_not_a_residual_sheet(tmp_path: Path):
    wb = openpyxl.Workbook()
    wb.save(tmp_path / "other.xlsx")
    with pytest.raises(InputError, match="no 'measurement' sheet"):
        read_xlsm(tmp_path / "other.xlsx")
    (tmp_path / "junk.xlsm").write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(InputError, match="junk.xlsm"):
        read_xlsm(tmp_path / "junk.xlsm")


@pytest.mark.parametrize("cell", ["076000", "235960", "-1", "inf", "7:42", 250000])
def test_a_bad_time_cell_names_the_row(tmp_path: Path, cell):
    """Times are HHMMSS numbers (core/time's seconds_of_hhmmss); a bad one is one message."""
    ded = json.loads(_need(USGS / "DED-20140952243.session.json").read_text())
    path = _workbook(ded, tmp_path / "x.xlsm")
    wb = openpyxl.load_workbook(path)
    row = CELLS_D[2][0]
    wb["measurement"][f"B{row}"] = cell
    wb.save(path)
    with pytest.raises(InputError, match=rf"measurement!row {row}: time {cell!r} is not HHMMSS"):
        read_xlsm(path)


def test_a_time_cell_is_on_the_day_of_the_sheet(tmp_path: Path):
    """B8 2016, C8 229 (MMDD) and readings at 74200, 74201 are 2016-02-29T07:42:00Z, ...:01Z."""
    ded = json.loads(_need(USGS / "DED-20140952243.session.json").read_text())
    path = _workbook(ded, tmp_path / "x.xlsm")
    wb = openpyxl.load_workbook(path)
    ms = wb["measurement"]
    ms["B8"], ms["C8"] = 2016, 229
    for k, (row, _) in enumerate(CELLS_D):
        ms[f"B{row}"] = 74200 + k
    wb.save(path)
    s, _ = read_xlsm(path)
    assert [r["time"] for r in s["readings"][:2]] == ["2016-02-29T07:42:00Z", "2016-02-29T07:42:01Z"]
