"""diflux.core.schema: the parsers the session file needs (angles in their unit, times, numbers
as text, keys left out) and the messages that name the key and the fix."""

from __future__ import annotations

import pytest

from diflux.core import schema
from diflux.core.time import parse_seconds
from diflux.errors import InputError


@pytest.mark.parametrize(
    "unit, value, degrees",
    [
        ("deg", 359.5, 359.5),
        ("deg", 0, 0.0),
        ("gon", 400, 360.0),
        ("gon", 200.0, 180.0),
        ("gon", "100", 90.0),
        ("dms", "250°11'16\"", 250 + 11 / 60 + 16 / 3600),
        ("dms", 12.5, 12.5),
    ],
)
def test_angle_in_its_unit_is_degrees(unit, value, degrees):
    assert schema.angle("hz", unit)(value) == pytest.approx(degrees, abs=1e-12)


@pytest.mark.parametrize(
    "unit, value, message",
    [
        ("deg", 360.5, "hz = 360.5 is out of range 0 .. 360 deg"),
        ("gon", 400.5, "hz = 400.5 is out of range 0 .. 400 gon"),
        ("deg", -0.1, "hz = -0.1 is out of range 0 .. 360 deg"),
        ("deg", True, "hz = True is not an angle"),
        ("deg", [1], "hz = [1] is not an angle"),
        ("deg", float("nan"), "hz: nan is not a finite angle"),
        ("gon", "abc", "hz: 'abc' is not a number of gon"),
    ],
)
def test_bad_angle_says_why(unit, value, message):
    with pytest.raises(schema.Invalid) as info:
        schema.angle("hz", unit)(value)
    assert str(info.value) == message


def test_number_as_text_only_when_allowed():
    quoted = schema.number("s", -10, 10, "nT", text_ok=True)
    assert quoted("1.5") == 1.5 and quoted(2) == 2.0
    with pytest.raises(schema.Invalid, match=r"s must be a finite number \(nT\), not 'nan'"):
        quoted("nan")
    with pytest.raises(schema.Invalid, match=r"s must be a number \(nT\), not '1.5'"):
        schema.number("s", -10, 10, "nT")("1.5")
    with pytest.raises(schema.Invalid, match=r"s = 11 nT is out of range \(-10 to 10\)"):
        quoted("11")


def test_converted_time_names_the_value_and_the_form():
    parse = schema.converted("time", parse_seconds, "ISO 8601")
    assert parse("1970-01-01T00:01:00Z") == 60.0
    with pytest.raises(schema.Invalid, match="time 'yesterday' is not ISO 8601"):
        parse("yesterday")


def test_omitted_keys_and_hints_for_unknown_ones():
    sch = schema.Schema(
        (
            schema.Key("keep_all", schema.flag("keep_all"), schema.OMIT),
            schema.Key("alpha", schema.number("alpha", 0, 1), 0.5),
            schema.Key("rows", schema.raw_list("rows"), schema.REQUIRED),
        )
    )
    assert sch.load({"rows": [1]}, "x.yaml") == {"alpha": 0.5, "rows": [1]}  # keep_all left out
    cases = [
        ({"rows": [1], "keep_al": True}, "x.yaml: ev: unknown key 'keep_al' (did you mean 'keep_all'?)"),
        ({"rows": [1], "a1": 1, "b2": 2}, "x.yaml: ev: unknown keys 'a1', 'b2'"),
        ({"rows": []}, "x.yaml: ev: 'rows' must be a non-empty list"),
        ({"rows": [1], "keep_all": "no"}, "x.yaml: ev: keep_all = 'no' must be true or false"),
        ([1], "x.yaml: ev: must be a mapping, not [1]"),
    ]
    for data, message in cases:
        with pytest.raises(InputError) as info:
            sch.load(data, "x.yaml", "ev")
        assert str(info.value) == message


def test_choice_lists_every_option():
    with pytest.raises(schema.Invalid) as info:
        schema.choice("fluxgate_scale", ("auto", "fixed", "estimate"))("x")
    assert str(info.value) == "fluxgate_scale must be 'auto', 'fixed' or 'estimate', not 'x'"
