"""IBFV 2.00 (BLV): writer layout, round trip, tolerant reader, bad input (fuzzed)."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from diflux.core.time import parse_seconds
from diflux.errors import InputError
from diflux.io.blv import (
    Blv,
    BlvObserved,
    BlvSet,
    adopt_linear,
    blv_from_results,
    format_blv,
    parse_blv,
)


def _results():
    """Three evaluated sets as a BLV file takes them (HEZ base values, D in degrees), one of 2017."""
    return [
        BlvSet(parse_seconds("2018-08-29T07:42:00Z"), "HEZ", (25.34, 4.2497335, -19.34), 21031.7, 48622.8),
        BlvSet(parse_seconds("2018-03-01T10:00:00Z"), "HEZ", (24.0, 4.25, -18.0), 21035.1, 48624.8),
        BlvSet(parse_seconds("2017-12-31T10:00:00Z"), "HEZ", (0.0, 0.0, 0.0), 1.0, 1.0),
    ]


def test_writer_layout_and_round_trip():
    blv = blv_from_results(_results(), "WIC", year=2018)
    text = format_blv(blv)
    lines = text.split("\r\n")
    assert lines[0] == "HDZF 21033 48624 WIC 2018"
    # observed section sorted by day, 43 characters a line, D in minutes of arc
    assert lines[1] == "060     24.00    255.00    -18.00  88888.00"  # scalar baseline not observed
    assert lines[2] == "241     25.34    254.98    -19.34  88888.00"
    assert all(len(x) == 43 for x in lines[1:3]) and lines[3] == "*"
    adopted = lines[4 : 4 + 365]
    assert all(len(x) == 53 for x in adopted)
    assert adopted[0].startswith("001     24.00") and adopted[0].endswith(" 888.00 c")
    assert adopted[-1].startswith("365     25.34")
    i = 4 + 365
    assert lines[i] == "*" and lines[i + 1] == "Comments:"
    assert all(len(x) <= 53 for x in lines[i + 2 :])
    back = parse_blv(text, "w.blv")
    assert back.components == "HDZF" and back.station == "WIC" and back.year == 2018
    assert [(o.day, o.a, o.b, o.z) for o in back.observed] == [
        (60, 24.0, 255.0, -18.0),
        (241, 25.34, 254.98, -19.34),
    ]
    assert math.isnan(back.observed[0].s)
    assert len(back.adopted) == 365 and math.isnan(back.adopted[0].delta_f)
    assert back.comments[0].startswith("Adopted baseline: linear")


def test_linear_adoption_between_days():
    obs = [BlvObserved(10, 1.0, 2.0, 3.0), BlvObserved(20, 11.0, 2.0, 3.0), BlvObserved(20, 13.0, 2.0, 3.0)]
    ad = {a.day: a for a in adopt_linear(obs, 2020)}
    assert len(ad) == 366
    assert ad[1].a == 1.0 and ad[15].a == pytest.approx(6.5) and ad[300].a == 12.0
    assert math.isnan(ad[5].s)


REAL_WORLD = """XYZF 21000 48600 NGK 2019

100  20001.10   -1200.55  43000.10  99999.00
 35  20000.50   -1200.00  43000.00     -0.80
100  20001.30   -1200.45  43000.20  99999.00
*
001  20000.00   -1200.00  43000.00  99999.00  888.00 c
002  20000.00   -1200.00  43000.00  99999.00  999.00 d
*
Baseline adopted by hand.
Pier A, GSM90.
"""


def test_reader_accepts_real_world_deviations():
    """Unsorted days, two sets on one day, blank lines, no 'Comments:' keyword."""
    b = parse_blv(REAL_WORLD.replace("\n", "\r\n"), "ngk2019.blv")
    assert b.components == "XYZF" and b.year == 2019
    assert [o.day for o in b.observed] == [100, 35, 100]
    assert [o.day for o in b.observed_sorted()] == [35, 100, 100]
    assert b.observed[1].s == -0.8 and math.isnan(b.observed[0].s)
    assert b.adopted[1].flag == "d" and math.isnan(b.adopted[1].delta_f)
    assert b.comments == ["Baseline adopted by hand.", "Pier A, GSM90."]
    # no second separator before the comments either
    b2 = parse_blv(REAL_WORLD.replace("*\nBaseline", "Comments:\nBaseline"), "x.blv")
    assert b2.comments == ["Baseline adopted by hand.", "Pier A, GSM90."]


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty"),
        ("HDZF 21000 WIC 2018\n", "header"),
        ("ABCD 21000 48600 WIC 2018\n", "unknown components"),
        ("HDZF 21000 48600 WIC 2018\n400 1 2 3 4\n", "day of year 400"),
        ("HDZF 21000 48600 WIC 2018\n100 1 x 3 4\n", "line 2"),
        ("HDZF 21000 48600 WIC 2018\n100 1 2\n", "needs"),
        ("HDZF 21000 48600 WIC 2018\n*\n001 1 2 3 4 5 q\n", "flag"),
    ],
)
def test_bad_input_names_file_and_line(text, message):
    with pytest.raises(InputError) as err:
        parse_blv(text, "bad.blv")
    assert str(err.value).startswith("bad.blv") and message in str(err.value)


def test_from_results_needs_base_values_and_one_orientation():
    with pytest.raises(InputError, match="base values"):
        blv_from_results([], "WIC")
    mixed = [*_results()[:1], BlvSet(parse_seconds("2018-05-01T00:00:00Z"), "XYZ", (1.0, 2.0, 3.0))]
    with pytest.raises(InputError, match="mixed"):
        blv_from_results(mixed, "WIC")


def test_xyz_and_no_adoption():
    res = [BlvSet(parse_seconds("2019-02-01T00:00:00Z"), "XYZ", (10.0, -5.5, 1.25), 2.0, 3.0)]
    b = parse_blv(format_blv(blv_from_results(res, "ngk", adopt="none")), "x")
    assert b.components == "XYZF" and b.station == "NGK"
    assert (b.observed[0].a, b.observed[0].b) == (10.0, -5.5)
    assert all(math.isnan(a.a) for a in b.adopted)


_VALID = format_blv(
    Blv(
        "HDZF",
        21000,
        48600,
        "WIC",
        2018,
        observed=[BlvObserved(5, 1, 2, 3)],
        adopted=adopt_linear([BlvObserved(5, 1, 2, 3)], 2018)[:3],
    )
)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cut=st.integers(0, len(_VALID)), pos=st.integers(0, len(_VALID) - 1), junk=st.text(max_size=10))
def test_fuzz_only_input_errors(cut, pos, junk):
    for t in (_VALID[:cut], _VALID[:pos] + junk + _VALID[pos + 1 :]):
        try:
            b = parse_blv(t, "fuzz.blv")
        except InputError as err:
            assert str(err).startswith("fuzz.blv")
        else:
            assert b.year >= 1800
