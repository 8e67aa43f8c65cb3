"""The one time module: POSIX seconds UTC inside, ISO 8601 with Z at the edges (values by hand)."""

from __future__ import annotations

from datetime import UTC, date, datetime, timedelta, timezone

import numpy as np
import pytest
from diflux.drivers import base

from diflux.core import time as dtime
from diflux.guidance import config
from diflux.io import series, session

# 2018-08-29T07:42:00Z: 17772 days after 1970-01-01 (48 years, 12 leap days, 240 days of 2018)
T0 = 17772 * 86400.0 + 7 * 3600 + 42 * 60


def test_day_count_of_the_example_by_hand() -> None:
    assert (date(2018, 8, 29) - date(1970, 1, 1)).days == 17772
    assert dtime.parse_seconds("2018-08-29T07:42:00Z") == T0


@pytest.mark.parametrize(
    "text",
    ["2018-08-29T07:42:00Z", "2018-08-29T07:42:00z", "2018-08-29 07:42:00", "2018-08-29T09:42:00+02:00"],
)
def test_parse_seconds_zone_forms(text: str) -> None:
    assert dtime.parse_seconds(text) == T0


def test_parse_seconds_datetimes_and_dates() -> None:
    assert dtime.parse_seconds(datetime(2018, 8, 29, 7, 42)) == T0  # naive: UTC
    cest = timezone(timedelta(hours=2))
    assert dtime.parse_seconds(datetime(2018, 8, 29, 9, 42, tzinfo=cest)) == T0
    assert dtime.parse_seconds(date(2018, 8, 29)) == 17772 * 86400.0


@pytest.mark.parametrize("bad", ["yesterday", "2018-13-01T00:00:00Z", 12, None])
def test_parse_seconds_bad_names_the_value(bad) -> None:
    with pytest.raises(ValueError, match="ISO 8601"):
        dtime.parse_seconds(bad)


def test_format_iso_seconds_and_milliseconds() -> None:
    assert dtime.format_iso(T0) == "2018-08-29T07:42:00Z"
    assert dtime.format_iso(T0 + 0.25) == "2018-08-29T07:42:00.250Z"
    assert dtime.format_iso(T0, timespec="milliseconds") == "2018-08-29T07:42:00.000Z"
    assert dtime.format_iso(datetime(2018, 8, 29, 7, 42, tzinfo=UTC)) == "2018-08-29T07:42:00Z"
    assert dtime.iso_day(T0) == "2018-08-29"


def test_datetime64_round_trip() -> None:
    t64 = np.array(["2018-08-29T07:42:00.000", "2018-08-29T07:42:00.500"], dtype="datetime64[ms]")
    secs = dtime.seconds_from_datetime64(t64)
    assert secs.tolist() == [T0, T0 + 0.5]
    assert np.array_equal(dtime.datetime64_from_seconds(secs), t64)
    assert dtime.iso_datetime64_array(t64) == ["2018-08-29T07:42:00Z", "2018-08-29T07:42:00.500Z"]
    assert dtime.iso_datetime64(t64[1]) == "2018-08-29T07:42:00.500Z"
    assert dtime.parse_datetime64("2018-08-29T07:42:00.500Z") == t64[1]
    assert np.isnan(dtime.seconds_from_datetime64(np.array(["NaT"], dtype="datetime64[ms]")))[0]
    with pytest.raises(ValueError, match="UTC"):
        dtime.parse_datetime64("2018-08-29T09:42:00+02:00")


def test_seconds_from_iso_array_fast_path_and_refusals() -> None:
    got = dtime.seconds_from_iso_array(("2018-08-29T07:42:00Z", "2018-08-29T07:43:00.5Z"))
    assert got.tolist() == [T0, T0 + 60.5]
    assert dtime.seconds_from_iso_array(("2018-08-29T07:42:00+00:00",)) is None  # slow path names it
    assert dtime.seconds_from_iso_array(("2018-08-29T07:42:00",)) is None


def test_old_names_are_the_one_implementation() -> None:
    """The helpers kept under their old names elsewhere are this module's functions."""
    assert session.format_time is dtime.format_iso
    assert series.parse_time is dtime.parse_datetime64
    assert series.iso_time is dtime.iso_datetime64
    assert config.parse_iso is dtime.parse_iso_datetime
    assert base.timestamp is dtime.seconds_from_datetime
    assert base.utc_from_timestamp is dtime.utc_datetime
    assert config.iso(T0) == "2018-08-29T07:42:00.000Z"
    assert session.parse_time("2018-08-29T07:42:00Z", "s.json", "reading 0") == T0


# --------------------------------------------------------------------------- by hand: leap days
# 2016-02-29T00:00:00Z: 46 years after 1970 with 11 leap days (1972 ... 2012) is 16801 days to
# 2016-01-01, then 31 (January) + 28 days: day 16860.
LEAP = 16860 * 86400.0


def test_leap_day_by_hand() -> None:
    assert 46 * 365 + 11 + 31 + 28 == 16860
    assert dtime.parse_seconds("2016-02-29T12:00:00Z") == LEAP + 43200
    assert dtime.format_iso(LEAP + 43200) == "2016-02-29T12:00:00Z"
    assert dtime.parse_datetime64("2016-02-29") == np.datetime64(16860, "D")
    assert dtime.iso_day(LEAP + 86399.5) == "2016-02-29"
    assert dtime.iso_day(LEAP + 86400) == "2016-03-01"


def test_a_zone_offset_across_the_leap_day() -> None:
    """23:30 at UTC-1 on 29 February is 00:30 UTC on 1 March."""
    t = dtime.parse_seconds("2016-02-29T23:30:00-01:00")
    assert t == LEAP + 86400 + 1800
    assert dtime.format_iso(t) == "2016-03-01T00:30:00Z"


@pytest.mark.parametrize("day", ["2019-02-29", "2100-02-29", "1900-02-29", "2018-04-31", "2018-00-10"])
def test_impossible_days_are_refused_naming_them(day: str) -> None:
    with pytest.raises(ValueError, match=day):
        dtime.parse_datetime64(day)
    with pytest.raises(ValueError, match=day):
        dtime.parse_seconds(f"{day}T00:00:00Z")


def test_2000_was_a_leap_year() -> None:
    # 2000-02-29: 30 years with 7 leap days (1972 ... 1996) = 10957 days, + 31 + 28
    assert dtime.parse_datetime64("2000-02-29T00:00:00Z", "D") == np.datetime64(10957 + 59, "D")


@pytest.mark.parametrize(
    ("day", "number"),
    [("2016-01-01", 1), ("2016-03-01", 61), ("2016-12-31", 366), ("2018-03-01", 60), ("2018-12-31", 365)],
)
def test_day_of_year(day: str, number: int) -> None:
    assert dtime.day_of_year(np.datetime64(f"{day}T23:59:59", "ms")) == number


def test_day_of_year_of_an_array() -> None:
    t = np.array(["2016-02-29T12:00", "2017-01-01T00:00"], dtype="datetime64[s]")
    assert dtime.day_of_year(t).tolist() == [60, 1]


# --------------------------------------------------------------------------- round trips


@pytest.mark.parametrize(
    "text",
    ["2018-08-29T07:42:00Z", "2018-08-29T07:42:00.250Z", "2016-02-29T23:59:59.999Z", "1969-12-31T23:59:59Z"],
)
def test_text_seconds_text(text: str) -> None:
    assert dtime.format_iso(dtime.parse_seconds(text)) == text
    assert dtime.iso_datetime64(dtime.parse_datetime64(text)) == text


def test_seconds_text_seconds_to_the_millisecond() -> None:
    for k in range(-3, 4000, 7):
        t = T0 + k * 0.001
        assert dtime.parse_seconds(dtime.format_iso(t)) == pytest.approx(t, abs=1e-6)
        assert dtime.seconds_from_datetime64(dtime.datetime64_from_seconds(t)) == pytest.approx(t, abs=1e-6)


def test_before_1970_is_negative() -> None:
    assert dtime.parse_seconds("1969-12-31T23:59:59Z") == -1.0
    assert dtime.format_iso(-0.25) == "1969-12-31T23:59:59.750Z"


def test_format_iso_rounds_to_the_millisecond() -> None:
    """Half a millisecond below a whole second is that second, not the one before."""
    assert dtime.format_iso(T0 + 0.9996) == "2018-08-29T07:42:01Z"
    assert dtime.format_iso(T0 + 0.0004) == "2018-08-29T07:42:00Z"
    assert dtime.format_iso(T0 + 0.1236) == "2018-08-29T07:42:00.124Z"
    assert dtime.format_iso(T0 + 0.6, timespec="seconds") == "2018-08-29T07:42:01Z"
    assert dtime.format_iso(datetime(2018, 8, 29, 7, 42, 0, 999600)) == "2018-08-29T07:42:01Z"  # naive: UTC


# --------------------------------------------------------------------------- datetime64 from anything


def test_parse_datetime64_from_texts_datetimes_dates() -> None:
    want = np.datetime64("2018-08-29T07:42:00.000")
    cest = timezone(timedelta(hours=2))
    for value in (
        "2018-08-29T07:42:00Z",
        "2018-08-29T07:42:00z",
        "2018-08-29 07:42:00",
        " 2018-08-29T07:42:00+00:00 ",
        datetime(2018, 8, 29, 7, 42),
        datetime(2018, 8, 29, 9, 42, tzinfo=cest),
        np.datetime64("2018-08-29T07:42", "m"),
    ):
        assert dtime.parse_datetime64(value) == want, value
    assert dtime.parse_datetime64(date(2018, 8, 29), "s") == np.datetime64(17772 * 86400, "s")
    assert dtime.parse_datetime64("2018-08-29T07:42:00.7Z", "s") == np.datetime64(int(T0), "s")


@pytest.mark.parametrize(
    ("bad", "why"),
    [
        ("", "is not an ISO 8601 time"),
        ("now", "is not an ISO 8601 time"),
        ("today", "is not an ISO 8601 time"),
        ("NaT", "is not an ISO 8601 time"),
        ("29.08.2018", "is not an ISO 8601 time"),
        (17772, "is not an ISO 8601 time"),
        (None, "is not an ISO 8601 time"),
        ("2018-08-29T09:42:00+02:00", "not with another zone offset"),
        ("2018-08-29T02:42:00-05:00", "not with another zone offset"),
    ],
)
def test_parse_datetime64_refuses_naming_the_value(bad, why: str) -> None:
    with pytest.raises(ValueError, match=why) as err:
        dtime.parse_datetime64(bad)
    assert repr(bad) in str(err.value)


def test_nat_and_non_finite_seconds_are_refused() -> None:
    with pytest.raises(ValueError, match="NaT"):
        dtime.parse_datetime64(np.datetime64("NaT"))
    for bad in (float("nan"), float("inf"), 1e16, np.array([T0, np.nan])):
        with pytest.raises(ValueError, match="is not a time"):
            dtime.datetime64_from_seconds(bad)


def test_the_one_pass_parse_leaves_numpy_words_to_the_named_parse() -> None:
    for bad in ("nowZ", "Z", "NaTZ", "todayZ", "2018-08-29T06:42:00-01:00Z"):
        assert dtime.seconds_from_iso_array(("2018-08-29T07:42:00Z", bad)) is None
        with pytest.raises(ValueError, match="ISO 8601"):
            dtime.parse_seconds(bad)


# --------------------------------------------------------------------------- times of day


@pytest.mark.parametrize(
    ("text", "seconds"),
    [
        ("074200", 27720.0),
        ("74200", 27720.0),
        ("074200.5", 27720.5),
        ("235959.99", 86399.99),
        ("000000", 0.0),
    ],
)
def test_seconds_of_hhmmss(text: str, seconds: float) -> None:
    assert dtime.seconds_of_hhmmss(text) == pytest.approx(seconds, abs=1e-9)


def test_hours_counted_on_past_midnight() -> None:
    """GSM-19 410356 is 17:03:56 on the second day (41 - 24 = 17)."""
    assert dtime.seconds_of_hhmmss("410356", wrap_days=True) == 17 * 3600 + 3 * 60 + 56
    with pytest.raises(ValueError, match="invalid time of day '410356'"):
        dtime.seconds_of_hhmmss("410356")


@pytest.mark.parametrize(
    ("bad", "why"),
    [
        ("076000", "invalid time of day"),
        ("075960", "invalid time of day"),
        ("240000", "invalid time of day"),
        ("0742", "is not HHMMSS"),
        ("07:42:00", "is not HHMMSS"),
        ("-74200", "is not HHMMSS"),
        ("074200.x", "is not HHMMSS"),
        ("\uff10\uff17\uff14\uff12\uff10\uff10", "is not HHMMSS"),  # full-width digits
    ],
)
def test_seconds_of_hhmmss_refuses_naming_the_text(bad: str, why: str) -> None:
    with pytest.raises(ValueError, match=why) as err:
        dtime.seconds_of_hhmmss(bad)
    assert repr(bad) in str(err.value)


def test_nearest_time_of_day_across_midnight() -> None:
    midnight = 17772 * 86400.0  # 2018-08-29T00:00:00Z
    assert dtime.nearest_time_of_day(86399.9, midnight + 0.1) == pytest.approx(midnight - 0.1)
    assert dtime.nearest_time_of_day(0.2, midnight - 0.1) == pytest.approx(midnight + 0.2)
    assert dtime.nearest_time_of_day(27720.0, T0 + 3.0) == T0
    # 23:59:59 read at 07:42 is 7 h 42 min 1 s back, not 16 h 17 min 59 s ahead
    assert dtime.nearest_time_of_day(86399.0, T0) == midnight - 1.0
