"""Typed events: the journal's mappings at the edge, the same event back inside; and the
declarative checks (diflux.core.schema) that name the key and what is wrong."""

from __future__ import annotations

import json

import pytest

from diflux.core import schema
from diflux.core.vocabulary import MarkPhase
from diflux.errors import InputError
from diflux.guidance.events import (
    BlunderEvent,
    FinishEvent,
    MarkEvent,
    NoteEvent,
    ReadingEvent,
    RedoEvent,
    SessionEvent,
    SkipEvent,
    StatusEvent,
    parse_event,
)
from diflux.guidance.measurement import SessionConfig
from diflux.guidance.scheme import adjust_s_scheme

T = "2026-05-04T09:00:00.000Z"
EVENTS = [
    SessionEvent(SessionConfig(station="NGK", entry_unit="gon"), adjust_s_scheme(67.5), {"seed": 3}),
    MarkEvent(10.5, 90.0, MarkPhase.BEFORE, T),
    ReadingEvent(3, 4, "5", T, 225.8, 70.0, -1.01, 0.12, 3, "fluxgate", None, {"h": 19000.0, "f": 49210.5}),
    ReadingEvent(9, 6, "6a (redo)", T, 171.9, 70.0, -0.5, redo_of=7),
    RedoEvent(7),
    SkipEvent(2),
    StatusEvent("fluxgate", "stale", "no data for 2 s"),
    BlunderEvent(7, {"blunder": "misread", "true_hz": 171.88, "true_v": 70.0}),
    FinishEvent(),
    NoteEvent("wind from the west"),
]


@pytest.mark.parametrize("event", EVENTS, ids=[type(e).__name__ for e in EVENTS])
def test_round_trip_through_json(event):
    mapping = json.loads(json.dumps(event.as_dict()))
    assert mapping["type"] == event.type
    back = parse_event({"seq": 12, "logged": T, **mapping})  # the journal's own keys are ignored
    assert back == event


def test_unknown_types_are_none_and_bad_values_one_message():
    assert parse_event({"type": "from-a-newer-version", "x": 1}) is None
    with pytest.raises(InputError, match="'position' 'two' is not a whole number"):
        parse_event({"type": "skip", "position": "two"})
    with pytest.raises(InputError, match="'time' '2026-05-04 09:00' has no time zone"):
        parse_event({"type": "mark", "hz": 1, "v": 90, "phase": "before", "time": "2026-05-04 09:00"})
    with pytest.raises(InputError, match="'aux' .* must map names to numbers"):
        parse_event(
            {"type": "reading", "id": 1, "position": 0, "time": T, "hz": 1, "v": 90, "s": 0, "aux": []}
        )


def test_schema_names_the_place_key_and_fix():
    sch = schema.Schema(
        (
            schema.Key("n", schema.integer("n", 1, 9), schema.REQUIRED),
            schema.Key("f", schema.number("f", 0.0, 1e5, "nT"), 50000.0),
            schema.Key("mode", schema.choice("mode", ("fast", "slow")), "fast"),
        ),
        example="{n: 3}",
    )
    assert sch.load({"n": 3}, "x.yaml") == {"n": 3, "f": 50000.0, "mode": "fast"}
    cases = [
        ([], "x.yaml: row 2: must be a mapping like {n: 3}"),
        ({"n": 3, "colour": 1}, "x.yaml: row 2: unknown key 'colour'"),
        ({}, "x.yaml: row 2: 'n' is missing"),
        ({"n": True}, "x.yaml: row 2: n must be a whole number, not True"),
        ({"n": 3, "f": 2e5}, "x.yaml: row 2: f = 200000 nT is out of range (0 to 100000)"),
        ({"n": 3, "f": float("nan")}, "x.yaml: row 2: f must be a finite number (nT), not nan"),
        ({"n": 3, "mode": "x" * 500}, "x.yaml: row 2: mode must be 'fast' or 'slow', not 'xxxx"),
    ]
    for data, message in cases:
        with pytest.raises(InputError) as info:
            sch.load(data, "x.yaml", "row 2")
        assert str(info.value).startswith(message)
        assert len(str(info.value)) < 200  # a long value is cut, not echoed in full
